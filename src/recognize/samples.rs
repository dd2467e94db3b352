//! Per-sample quantities of a trajectory for every pool task: the velocity
//! Jacobian over the actuated joints and the feature value. A Gaze task with
//! no scene point keeps its camera's placement and Jacobian instead, for the
//! point to be estimated.
//!
//! **Where the Jacobians are made.** The increment from sample `k`
//! (`q̃ₖ₊₁ − q̃ₖ`) is projected with sample `k`'s projector (eq. 4). Made at
//! the noisy `q̃ₖ = qₖ + nₖ`, that projector's error `δP(nₖ)` is correlated
//! with the `−nₖ` in the increment: the projected velocity gets a bias
//! `E[δP(nₖ) nₖ]/dt` of order `σ² ‖∂P/∂q‖/dt`, which no smoothing removes and
//! which grows with the rate (at 1 kHz, 5 mrad it exceeds what a stack's
//! release leaves). So the Jacobians (not the features) are made at
//! [`jacobian_configuration`], `qₖ` predicted from the samples before it
//! alone (a straight line through the last [`JACOBIAN_HISTORY`], taken at
//! `k`): its noise is independent of `nₖ` and `nₖ₊₁`, so
//! `E[δP · (nₖ₊₁ − nₖ)] = 0`; its variance is 0.61 σ² and, on a smooth
//! motion, its error `7.5 dt² q̈` (0.19 mrad at 200 Hz and 1 rad/s²). Being
//! causal, it lets the stream make a sample's Jacobians and projectors as
//! soon as the sample arrives, between samples (the mean of `k − 1`, `k`
//! and `k + 1`, as unbiased, had to wait for the next sample, on its push
//! path).

use nalgebra::{DMatrix, Matrix3, Vector3};

use crate::model::se3::log3;
use crate::model::{Model, ModelError};
use crate::task::{Evaluator, Feature, Pool};

/// A camera at one sample: its rotation and position at the sample's
/// configuration (the feature's), and at its [`jacobian_configuration`] its
/// rotation, position and reduced 6×n Jacobian (the Jacobians').
#[derive(Debug, Clone)]
pub struct Camera {
    /// Rotation at the sample's configuration.
    pub rotation: Matrix3<f64>,
    /// Position at the sample's configuration.
    pub position: Vector3<f64>,
    /// Rotation, position and reduced Jacobian at the Jacobian configuration.
    pub at: (Matrix3<f64>, Vector3<f64>, DMatrix<f64>),
}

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

/// Samples before a sample that its [`jacobian_configuration`] is
/// predicted from (at most).
pub const JACOBIAN_HISTORY: usize = 8;

/// The configuration sample `q`'s Jacobians are made at (see the module
/// doc), written to `out`: the least-squares straight line through the
/// samples before it, `before(1)` (the one just before), `before(2)`, …
/// (up to [`JACOBIAN_HISTORY`] of those that exist), evaluated at `q`'s
/// index; the one sample before if there is one only, `q` itself if none
/// (a recording's or session's first sample). The free-flyer's quaternion
/// is normalised.
pub fn jacobian_configuration<'a>(
    model: &Model,
    q: &[f64],
    before: impl Fn(usize) -> Option<&'a [f64]>,
    out: &mut Vec<f64>,
) {
    let mut m = 0;
    while m < JACOBIAN_HISTORY && before(m + 1).is_some() {
        m += 1;
    }
    out.clear();
    match m {
        0 => out.extend_from_slice(q),
        1 => out.extend_from_slice(before(1).expect("one")),
        _ => {
            out.resize(q.len(), 0.0);
            // sample k − j at abscissa −j: the line's value at 0 is
            // Σ wⱼ q̃ₖ₋ⱼ, wⱼ = 1/m + (0 − x̄)(xⱼ − x̄)/Sxx
            let mf = m as f64;
            let xbar = -(mf + 1.0) / 2.0;
            let sxx = mf * (mf * mf - 1.0) / 12.0;
            for j in 1..=m {
                let w = 1.0 / mf - xbar * (-(j as f64) - xbar) / sxx;
                for (o, x) in out.iter_mut().zip(before(j).expect("within m")) {
                    *o += w * x;
                }
            }
        }
    }
    crate::model::normalize(model, out);
}

/// Evaluates every pool task along a trajectory: the features at each
/// configuration `q[k]`, the Jacobians (and an unknown-point Gaze's camera
/// Jacobian) at `at[k]`, its [`jacobian_configuration`] (both with the
/// free-flyer placed).
pub fn build_samples(
    model: &Model,
    pool: &Pool,
    q: &[Vec<f64>],
    at: &[Vec<f64>],
) -> Result<Vec<Sample>, ModelError> {
    let mut ev = Evaluator::new(model, pool);
    let n = ev.n();
    let mut data = crate::model::Data::new(model);
    let mut out = Vec::with_capacity(q.len());
    let gazes = pool.gazes_without_point();
    for (qk, ak) in q.iter().zip(at) {
        ev.update(model, pool, qk, &[])?;
        let features: Vec<Feature> = (0..pool.tasks.len()).map(|i| *ev.feature(i)).collect();
        ev.update(model, pool, ak, &[])?;
        let mut cameras = vec![None; pool.tasks.len()];
        for &i in &gazes {
            let f = pool.tasks[i].frames()[0];
            cameras[i] = Some(camera(model, &mut data, f, qk, ak, ev.elimination(), n)?);
        }
        out.push(Sample {
            jacobians: (0..pool.tasks.len())
                .map(|i| ev.velocity_jacobian(i).clone())
                .collect(),
            features,
            cameras,
        });
    }
    Ok(out)
}

/// Camera `frame` at a sample: placed at the sample's configuration `q`
/// and at its Jacobian configuration `at` (both with the free-flyer
/// placed), with its Jacobian there reduced to the evaluator's `n`
/// coordinates by `elimination` (the evaluator's at `at`).
pub fn camera(
    model: &Model,
    data: &mut crate::model::Data,
    frame: crate::model::FrameId,
    q: &[f64],
    at: &[f64],
    elimination: &DMatrix<f64>,
    n: usize,
) -> Result<Camera, ModelError> {
    let eye = crate::model::forward_kinematics(model, data, q)?.frame_placement(frame);
    let kin = crate::model::forward_kinematics(model, data, at)?;
    let m = kin.frame_placement(frame);
    let mut jc = nalgebra::Matrix6xX::zeros(model.nv);
    kin.frame_jacobian(frame, &mut jc);
    let full = DMatrix::from_column_slice(6, model.nv, jc.as_slice());
    let mut red = DMatrix::zeros(6, n);
    crate::task::contact::reduce_jacobian(&full, elimination, &mut red);
    Ok(Camera {
        rotation: eye.rotation,
        position: eye.translation,
        at: (m.rotation, m.translation, red),
    })
}

/// The Gaze Jacobian (2 × n) and image point of world point `p` for
/// `camera`: the Jacobian at its Jacobian configuration, the point at its
/// own; see `task::Gaze`.
pub fn gaze_from_camera(camera: &Camera, p: &Vector3<f64>) -> (DMatrix<f64>, [f64; 2]) {
    let (_, _, uv) = crate::task::image_point(&camera.rotation, &camera.position, p);
    let (r, c, jc) = &camera.at;
    let (a, b, _) = crate::task::image_point(r, c, p);
    let n = jc.ncols();
    let mut j = DMatrix::zeros(2, n);
    for k in 0..n {
        let lin = Vector3::new(jc[(0, k)], jc[(1, k)], jc[(2, k)]);
        let ang = Vector3::new(jc[(3, k)], jc[(4, k)], jc[(5, k)]);
        let col = a * lin + b * ang;
        j[(0, k)] = col.x;
        j[(1, k)] = col.y;
    }
    (j, uv)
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
