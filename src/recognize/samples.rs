//! Per-sample quantities of a trajectory for every pool task: the velocity
//! Jacobian over the actuated joints and the feature value. A Gaze task with
//! no scene point keeps its camera's placement and Jacobian instead, for the
//! point to be estimated.

use nalgebra::{DMatrix, Matrix3, Vector3};

use crate::model::se3::log3;
use crate::model::{Model, ModelError};
use crate::task::{Evaluator, Feature, Pool, TaskKind};

/// A camera's rotation, position and reduced 6×n Jacobian.
pub type Camera = (Matrix3<f64>, Vector3<f64>, DMatrix<f64>);

/// One sample's task quantities.
#[derive(Debug, Clone)]
pub struct Sample {
    /// Per pool task: velocity Jacobian (dim × n).
    pub jacobians: Vec<DMatrix<f64>>,
    /// Per pool task: feature.
    pub features: Vec<Feature>,
    /// Per pool task with an unknown gaze point: the camera.
    pub cameras: Vec<Option<Camera>>,
}

/// Evaluates every pool task at every configuration.
pub fn build_samples(
    model: &Model,
    pool: &Pool,
    q: &[Vec<f64>],
) -> Result<Vec<Sample>, ModelError> {
    let mut ev = Evaluator::new(model, pool);
    let n = ev.n();
    let mut jc = nalgebra::Matrix6xX::zeros(model.nv);
    let mut full = DMatrix::zeros(6, model.nv);
    let mut data = crate::model::Data::new(model);
    let mut out = Vec::with_capacity(q.len());
    for qk in q {
        ev.update(model, pool, qk, &[])?;
        let mut cameras = vec![None; pool.tasks.len()];
        let needs_camera = pool
            .tasks
            .iter()
            .any(|t| t.kind == TaskKind::Gaze && !t.point_known);
        if needs_camera {
            let kin = crate::model::forward_kinematics(model, &mut data, qk)?;
            for (i, t) in pool.tasks.iter().enumerate() {
                if t.kind == TaskKind::Gaze && !t.point_known {
                    let f = t.frames()[0];
                    let m = kin.frame_placement(f);
                    kin.frame_jacobian(f, &mut jc);
                    full.copy_from(&jc);
                    let mut red = DMatrix::zeros(6, n);
                    crate::task::contact::reduce_jacobian(&full, ev.elimination(), &mut red);
                    cameras[i] = Some((m.rotation, m.translation, red));
                }
            }
        }
        out.push(Sample {
            jacobians: (0..pool.tasks.len())
                .map(|i| ev.velocity_jacobian(i).clone())
                .collect(),
            features: (0..pool.tasks.len()).map(|i| *ev.feature(i)).collect(),
            cameras,
        });
    }
    Ok(out)
}

/// The Gaze Jacobian (2 × n) and image point of world point `p` for a camera
/// at `(r, c)` with reduced Jacobian `jc` (6 × n); see `task::Gaze`.
pub fn gaze_from_camera(
    r: &Matrix3<f64>,
    c: &Vector3<f64>,
    jc: &DMatrix<f64>,
    p: &Vector3<f64>,
) -> (DMatrix<f64>, [f64; 2]) {
    let (a, b, [u, v]) = crate::task::image_point(r, c, p);
    let n = jc.ncols();
    let mut j = DMatrix::zeros(2, n);
    for k in 0..n {
        let lin = Vector3::new(jc[(0, k)], jc[(1, k)], jc[(2, k)]);
        let ang = Vector3::new(jc[(3, k)], jc[(4, k)], jc[(5, k)]);
        let col = a * lin + b * ang;
        j[(0, k)] = col.x;
        j[(1, k)] = col.y;
    }
    (j, [u, v])
}

/// A task's fit signal (eq. 8 in the task space itself, the integral of
/// `êᵢ = Jᵢ q̇`): its linear coordinates, then the rotation vector
/// `log₃(R R_refᵀ)` (world axes) from a `reference` orientation of the
/// same task. An orientation driven along a geodesic at an exponential
/// rate (what the tasks' controllers do) keeps its axis, so its rotation
/// vector from any point of the path is exponential too.
pub fn fit_signal(feature: &Feature, reference: &Feature, out: &mut [f64]) {
    let k = feature.linear_dim;
    out[..k].copy_from_slice(&feature.linear.as_slice()[..k]);
    if let (Some(r), Some(r0)) = (feature.rotation, reference.rotation) {
        let w = log3(&(r * r0.transpose()));
        out[k..k + 3].copy_from_slice(w.as_slice());
    }
}
