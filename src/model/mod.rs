//! Rigid-body model of a robot: an immutable kinematic tree ([`Model`]) and a
//! per-sample workspace ([`Data`]), after Pinocchio's Model/Data split.
//!
//! Conventions are Pinocchio's (see docs/architecture.md):
//! - configuration `q` (size [`Model::nq`]): free-flyer `[x y z qx qy qz qw]`
//!   then one coordinate per 1-DOF joint in depth-first URDF order, siblings
//!   sorted by joint name (the order urdfdom, hence Pinocchio, visits them);
//! - velocity `v` (size [`Model::nv`]): free-flyer linear then angular velocity
//!   in the base's local frame, then joint rates;
//! - frame Jacobians LOCAL_WORLD_ALIGNED (origin at the frame, world axes),
//!   rows `[linear; angular]`; centre-of-mass Jacobian `ċ = J_com v`.
//!
//! Joint 0 is the fixed "universe", as in Pinocchio; with a free-flyer, joint
//! 1 is `root_joint`. Joints are stored parents first.

mod com;
mod configuration;
mod data;
mod error;
mod forward_kinematics;
mod frame_jacobian;
pub mod se3;
mod urdf;

pub use configuration::{
    check_configuration, check_joint_velocities, difference, integrate, neutral, normalize,
    random_configuration, QUATERNION_NORM_TOLERANCE,
};
pub use data::Data;
pub use error::ModelError;
pub use forward_kinematics::{forward_kinematics, Kinematics};
pub use se3::Se3;
pub use urdf::{MAX_URDF_BYTES, MAX_URDF_DEPTH, MAX_URDF_LINKS};

use nalgebra::{Matrix3, Vector3};

/// Index of a joint in [`Model::joints`].
pub type JointIndex = usize;

/// Index of a frame in [`Model::frames`], obtained from [`Model::frame_id`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct FrameId(pub usize);

/// The motion a joint allows relative to its parent.
#[derive(Debug, Clone, PartialEq)]
pub enum JointKind {
    /// The fixed world, joint 0 (no coordinate).
    Universe,
    /// Free-flyer root: SE(3), 7 coordinates (position, quaternion x y z w), 6 velocities.
    FreeFlyer,
    /// Rotation about a unit axis of the joint frame (URDF revolute and continuous).
    Revolute {
        /// Unit axis in the joint frame.
        axis: Vector3<f64>,
    },
    /// Translation along a unit axis of the joint frame.
    Prismatic {
        /// Unit axis in the joint frame.
        axis: Vector3<f64>,
    },
}

/// The shape of a joint for fast forward kinematics: whether its placement
/// is a pure translation and which coordinate axis (if any) it moves along.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct JointShape {
    /// The placement's rotation is the identity.
    pub translation_only: bool,
    /// 0, 1, 2 for an axis along x, y, z (sign in `sign`); 3 otherwise.
    pub axis: usize,
    /// Sign of the aligned axis.
    pub sign: f64,
}

impl JointShape {
    fn of(j: &Joint) -> Self {
        let translation_only = j.placement.rotation == Matrix3::identity();
        let (axis, sign) = match &j.kind {
            JointKind::Revolute { axis } | JointKind::Prismatic { axis } => {
                let mut found = (3, 1.0);
                for k in 0..3 {
                    let others = (0..3).filter(|&o| o != k).all(|o| axis[o] == 0.0);
                    if others && axis[k].abs() == 1.0 {
                        found = (k, axis[k]);
                    }
                }
                found
            }
            _ => (3, 1.0),
        };
        Self {
            translation_only,
            axis,
            sign,
        }
    }
}

/// One joint of the tree.
#[derive(Debug, Clone)]
pub struct Joint {
    /// Joint name (URDF name; `root_joint` for the free-flyer).
    pub name: String,
    /// Motion allowed.
    pub kind: JointKind,
    /// Parent joint (joint 0 is its own parent).
    pub parent: JointIndex,
    /// Placement of the joint frame in the parent joint's frame at zero motion.
    pub placement: Se3,
    /// First coordinate in `q`.
    pub idx_q: usize,
    /// First coordinate in `v`.
    pub idx_v: usize,
    /// Number of configuration coordinates.
    pub nq: usize,
    /// Number of velocity coordinates.
    pub nv: usize,
}

/// Mass properties of the body carried by a joint (its child link, plus the
/// links merged into it through fixed joints).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Body {
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the joint frame.
    pub com: Vector3<f64>,
    /// Rotational inertia about the centre of mass, joint-frame axes.
    pub inertia: Matrix3<f64>,
}

impl Body {
    /// A body without mass.
    pub fn zero() -> Self {
        Self {
            mass: 0.0,
            com: Vector3::zeros(),
            inertia: Matrix3::zeros(),
        }
    }

    /// The two bodies lumped together (parallel-axis theorem).
    pub fn merged(&self, other: &Body) -> Body {
        let mass = self.mass + other.mass;
        if mass <= 0.0 {
            return Body::zero();
        }
        let com = (self.com * self.mass + other.com * other.mass) / mass;
        let shift = |b: &Body| {
            let d = b.com - com;
            b.inertia + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * b.mass
        };
        Body {
            mass,
            com,
            inertia: shift(self) + shift(other),
        }
    }

    /// The same body seen from a frame in which its own frame sits at `placement`.
    pub fn transformed(&self, placement: &Se3) -> Body {
        let r = placement.rotation;
        Body {
            mass: self.mass,
            com: placement.act(&self.com),
            inertia: r * self.inertia * r.transpose(),
        }
    }
}

/// What a frame marks, as Pinocchio's frame types.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameKind {
    /// The frame of a moving joint.
    Joint,
    /// The frame of a fixed joint (merged into its parent body).
    FixedJoint,
    /// The frame of a link.
    Body,
}

/// A named frame rigidly attached to a joint.
#[derive(Debug, Clone)]
pub struct Frame {
    /// Frame name (link or joint name).
    pub name: String,
    /// Joint the frame moves with.
    pub joint: JointIndex,
    /// Placement in that joint's frame.
    pub placement: Se3,
    /// What the frame marks.
    pub kind: FrameKind,
}

/// The immutable kinematic tree of a robot.
#[derive(Debug, Clone)]
pub struct Model {
    /// Robot name (URDF `<robot name>`).
    pub name: String,
    /// Joints, parents before children; joint 0 is the universe.
    pub joints: Vec<Joint>,
    /// The body carried by each joint (same indexing as `joints`).
    pub bodies: Vec<Body>,
    /// Frames: for each link a body frame, for each joint a joint frame.
    pub frames: Vec<Frame>,
    /// Configuration size.
    pub nq: usize,
    /// Velocity size.
    pub nv: usize,
    /// Lower position limit per configuration coordinate.
    pub lower_limit: Vec<f64>,
    /// Upper position limit per configuration coordinate.
    pub upper_limit: Vec<f64>,
    /// Velocity limit per velocity coordinate (∞ where none).
    pub velocity_limit: Vec<f64>,
    /// Name of every configuration coordinate in model order
    /// (`root.x … root.qw`, then joint names).
    pub coordinate_names: Vec<String>,
    /// For each joint, the velocity columns of itself and its ancestors.
    pub supports: Vec<Vec<usize>>,
    /// For each velocity column, the joint it belongs to.
    pub column_joint: Vec<JointIndex>,
    /// Per joint: precomputed shape of its placement and axis, for fast
    /// forward kinematics.
    pub(crate) shapes: Vec<JointShape>,
    /// Total mass of the moving bodies (a fixed base's root link excluded, as Pinocchio).
    pub total_mass: f64,
}

impl Model {
    /// Whether joint 1 is a free-flyer.
    pub fn has_free_flyer(&self) -> bool {
        self.joints
            .get(1)
            .is_some_and(|j| j.kind == JointKind::FreeFlyer)
    }

    /// The id of the first frame with this name (as Pinocchio's `getFrameId`).
    pub fn frame_id(&self, name: &str) -> Result<FrameId, ModelError> {
        self.frames
            .iter()
            .position(|f| f.name == name)
            .map(FrameId)
            .ok_or_else(|| ModelError::UnknownFrame {
                frame: name.to_owned(),
            })
    }

    /// The frame of an id.
    pub fn frame(&self, id: FrameId) -> &Frame {
        &self.frames[id.0]
    }

    /// Index of a joint by name.
    pub fn joint_index(&self, name: &str) -> Option<JointIndex> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Index in `q` of a coordinate by name.
    pub fn coordinate_index(&self, name: &str) -> Option<usize> {
        self.coordinate_names.iter().position(|c| c == name)
    }

    /// Index in `q` of the first actuated coordinate: 7 after a free-flyer
    /// (`x y z qx qy qz qw`), else 0 (Pinocchio's `idx_q` of the first
    /// joint after the root). The actuated joints are `q[actuated_idx_q()..]`.
    pub fn actuated_idx_q(&self) -> usize {
        if self.has_free_flyer() {
            7
        } else {
            0
        }
    }

    /// Index in `v` of the first actuated velocity: 6 after a free-flyer,
    /// else 0 (Pinocchio's `idx_v`).
    pub fn actuated_idx_v(&self) -> usize {
        if self.has_free_flyer() {
            6
        } else {
            0
        }
    }

    /// Number of actuated velocity coordinates (those after the free-flyer).
    pub fn n_actuated(&self) -> usize {
        self.nv - self.actuated_idx_v()
    }

    /// Reads a URDF document and builds its model, optionally with a
    /// free-flyer root joint.
    ///
    /// Only what kinematics and inertia depend on is read (links and their
    /// `<inertial>`, joints with their origin, axis, limits); every other
    /// element is skipped whatever it holds. Mimic joints are independent
    /// joints (Pinocchio's default). The text is at most [`MAX_URDF_BYTES`]
    /// long, nests elements at most [`MAX_URDF_DEPTH`] deep and has at most
    /// [`MAX_URDF_LINKS`] links and as many joints.
    pub fn from_urdf_str(text: &str, free_flyer: bool) -> Result<Model, ModelError> {
        urdf::build_str(text, free_flyer)
    }

    /// Completes the derived tables from joints, bodies and frames.
    pub(crate) fn finish(
        name: String,
        joints: Vec<Joint>,
        bodies: Vec<Body>,
        frames: Vec<Frame>,
        limits: Vec<(f64, f64, f64)>,
    ) -> Model {
        let nq = joints.iter().map(|j| j.nq).sum();
        let nv = joints.iter().map(|j| j.nv).sum();
        let mut lower_limit = Vec::with_capacity(nq);
        let mut upper_limit = Vec::with_capacity(nq);
        let mut velocity_limit = Vec::with_capacity(nv);
        let mut coordinate_names = Vec::with_capacity(nq);
        let mut column_joint = Vec::with_capacity(nv);
        let mut supports: Vec<Vec<usize>> = Vec::with_capacity(joints.len());
        for (i, j) in joints.iter().enumerate() {
            match j.kind {
                JointKind::Universe => {}
                JointKind::FreeFlyer => {
                    for c in ["x", "y", "z", "qx", "qy", "qz", "qw"] {
                        coordinate_names.push(format!("root.{c}"));
                    }
                    lower_limit.extend([f64::NEG_INFINITY; 3]);
                    upper_limit.extend([f64::INFINITY; 3]);
                    lower_limit.extend([-1.0; 4]);
                    upper_limit.extend([1.0; 4]);
                    velocity_limit.extend([f64::INFINITY; 6]);
                }
                JointKind::Revolute { .. } | JointKind::Prismatic { .. } => {
                    coordinate_names.push(j.name.clone());
                    let (lo, hi, vel) = limits[i];
                    lower_limit.push(lo);
                    upper_limit.push(hi);
                    velocity_limit.push(vel);
                }
            }
            column_joint.extend(std::iter::repeat_n(i, j.nv));
            let mut s = if i == 0 {
                Vec::new()
            } else {
                supports[j.parent].clone()
            };
            s.extend(j.idx_v..j.idx_v + j.nv);
            supports.push(s);
        }
        // The universe's body (a fixed base's root link) does not count, as in Pinocchio.
        let shapes = joints.iter().map(JointShape::of).collect();
        let total_mass = bodies.iter().skip(1).map(|b| b.mass).sum();
        Model {
            name,
            joints,
            bodies,
            frames,
            nq,
            nv,
            lower_limit,
            upper_limit,
            velocity_limit,
            coordinate_names,
            supports,
            column_joint,
            shapes,
            total_mass,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ARM: &str = r#"<robot name="arm">
      <link name="base"/><link name="l1"/><link name="l2"/>
      <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
        <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
        <axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
    </robot>"#;

    #[test]
    fn the_actuated_coordinates_follow_the_free_flyer() {
        let fixed = Model::from_urdf_str(ARM, false).unwrap();
        assert_eq!((fixed.actuated_idx_q(), fixed.actuated_idx_v()), (0, 0));
        assert_eq!(fixed.n_actuated(), 2);
        let floating = Model::from_urdf_str(ARM, true).unwrap();
        assert_eq!(
            (floating.actuated_idx_q(), floating.actuated_idx_v()),
            (7, 6)
        );
        assert_eq!(floating.n_actuated(), 2);
        assert_eq!(floating.nq - floating.actuated_idx_q(), 2);
        assert_eq!(floating.coordinate_names[floating.actuated_idx_q()], "j1");
    }
}
