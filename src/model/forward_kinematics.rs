//! Forward kinematics: world placements of joints and frames, the world
//! motion of every velocity column, and subtree centres of mass — one pass
//! over the tree per configuration.

use nalgebra::{Matrix3, Matrix3xX, Matrix6xX, Vector3};

use super::configuration::check_configuration;
use super::se3::{axis_angle, quaternion_to_matrix};
use super::{Data, FrameId, JointKind, Model, ModelError, Se3};

/// `R · R_k(θ)` for a rotation about coordinate axis `k`: only the two
/// other columns of `R` mix.
#[inline]
fn rotate_about_column(r: &Matrix3<f64>, k: usize, theta: f64) -> Matrix3<f64> {
    let (s, c) = theta.sin_cos();
    let (a, b) = ((k + 1) % 3, (k + 2) % 3);
    let mut out = *r;
    let (ca, cb) = (r.column(a).into_owned(), r.column(b).into_owned());
    out.set_column(a, &(ca * c + cb * s));
    out.set_column(b, &(cb * c - ca * s));
    out
}

/// The result of [`forward_kinematics`]: the model evaluated at one
/// configuration. Frame Jacobians and the centre of mass are read from it, so
/// they cannot be asked for before the kinematics they need.
#[derive(Debug, Clone, Copy)]
pub struct Kinematics<'a> {
    pub(crate) model: &'a Model,
    pub(crate) data: &'a Data,
}

/// Evaluates the model at configuration `q` (size nq): placements of every
/// joint, world motion of every velocity column, subtree masses and centres.
///
/// Fails on a wrong size, a non-finite coordinate or a free-flyer quaternion
/// whose norm is off by more than 1e-6 (it is normalised otherwise).
pub fn forward_kinematics<'a>(
    model: &'a Model,
    data: &'a mut Data,
    q: &[f64],
) -> Result<Kinematics<'a>, ModelError> {
    check_configuration(model, q)?;
    data.q.copy_from_slice(q);
    for (i, joint) in model.joints.iter().enumerate().skip(1) {
        let parent = data.omi[joint.parent];
        let shape = model.shapes[i];
        let ref_placement = if shape.translation_only {
            Se3::new(
                parent.rotation,
                parent.rotation * joint.placement.translation + parent.translation,
            )
        } else {
            parent.compose(&joint.placement)
        };
        let qi = &mut data.q[joint.idx_q..joint.idx_q + joint.nq];
        let omi = match &joint.kind {
            JointKind::Universe => Se3::identity(),
            JointKind::FreeFlyer => {
                let n = (qi[3] * qi[3] + qi[4] * qi[4] + qi[5] * qi[5] + qi[6] * qi[6]).sqrt();
                for c in &mut qi[3..7] {
                    *c /= n;
                }
                let local = Se3::new(
                    quaternion_to_matrix(qi[3], qi[4], qi[5], qi[6]),
                    Vector3::new(qi[0], qi[1], qi[2]),
                );
                ref_placement.compose(&local)
            }
            JointKind::Revolute { axis } => {
                let r = if shape.axis < 3 {
                    rotate_about_column(&ref_placement.rotation, shape.axis, shape.sign * qi[0])
                } else {
                    ref_placement.rotation * axis_angle(axis, qi[0])
                };
                Se3::new(r, ref_placement.translation)
            }
            JointKind::Prismatic { axis } => Se3::new(
                ref_placement.rotation,
                ref_placement.translation + ref_placement.rotation * (axis * qi[0]),
            ),
        };
        data.omi[i] = omi;
        let p = omi.translation;
        let cols = &mut data.motion[joint.idx_v..joint.idx_v + joint.nv];
        match &joint.kind {
            JointKind::Universe => {}
            JointKind::FreeFlyer => {
                for k in 0..3 {
                    let e = omi.rotation.column(k).into_owned();
                    // local linear velocity: a pure translation along the base axis
                    cols[k] = (e, Vector3::zeros());
                    // local angular velocity: rotation about the base axis through the base origin
                    cols[k + 3] = (p.cross(&e), e);
                }
            }
            JointKind::Revolute { axis } => {
                let w = omi.rotation * axis;
                cols[0] = (p.cross(&w), w);
            }
            JointKind::Prismatic { axis } => {
                cols[0] = (omi.rotation * axis, Vector3::zeros());
            }
        }
    }
    // Subtree masses and mass moments, children before parents.
    // The universe's body (a fixed base's root link) does not count, as in Pinocchio.
    data.subtree_mass[0] = 0.0;
    data.subtree_moment[0] = Vector3::zeros();
    for i in (1..model.joints.len()).rev() {
        let body = &model.bodies[i];
        data.subtree_mass[i] = body.mass;
        data.subtree_moment[i] = data.omi[i].act(&body.com) * body.mass;
    }
    for i in (1..model.joints.len()).rev() {
        let parent = model.joints[i].parent;
        let (m, c) = (data.subtree_mass[i], data.subtree_moment[i]);
        data.subtree_mass[parent] += m;
        data.subtree_moment[parent] += c;
    }
    Ok(Kinematics { model, data })
}

impl<'a> Kinematics<'a> {
    /// The model evaluated.
    pub fn model(&self) -> &'a Model {
        self.model
    }

    /// The configuration evaluated (free-flyer quaternion normalised).
    pub fn q(&self) -> &'a [f64] {
        &self.data.q
    }

    /// World placement of joint `i`.
    pub fn joint_placement(&self, i: usize) -> &'a Se3 {
        &self.data.omi[i]
    }

    /// World placement of a frame.
    pub fn frame_placement(&self, frame: FrameId) -> Se3 {
        let f = self.model.frame(frame);
        self.data.omi[f.joint].compose(&f.placement)
    }

    /// Frame Jacobian, LOCAL_WORLD_ALIGNED, into a 6×nv matrix; see [`super::frame_jacobian`].
    pub fn frame_jacobian(&self, frame: FrameId, out: &mut Matrix6xX<f64>) {
        super::frame_jacobian::frame_jacobian(self, frame, out)
    }

    /// Jacobian of the world velocity of a point rigidly attached to joint
    /// `joint` and currently at world position `point`, into a 3×nv matrix.
    pub fn point_jacobian(&self, joint: usize, point: &Vector3<f64>, out: &mut Matrix3xX<f64>) {
        super::frame_jacobian::point_jacobian(self, joint, point, out)
    }

    /// Centre of mass of the whole robot, world frame.
    pub fn com(&self) -> Vector3<f64> {
        super::com::com(self)
    }

    /// Centre-of-mass Jacobian (3×nv), `ċ = J_com v`; see [`super::com`].
    pub fn com_jacobian(&self, out: &mut Matrix3xX<f64>) {
        super::com::com_jacobian(self, out)
    }
}
