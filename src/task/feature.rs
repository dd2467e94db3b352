//! What a task measures: a vector part (position, centre of mass, image
//! point) and optionally an orientation, with their Jacobians.

use nalgebra::{DMatrix, Matrix3, Matrix3xX, Vector3};

use crate::model::se3::log3;
pub use crate::model::se3::so3_left_jacobian_inverse;

/// The value of a task's feature `s(q)`: up to three linear coordinates and
/// an optional orientation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Feature {
    /// Linear part (only the first `linear_dim` entries are used).
    pub linear: Vector3<f64>,
    /// Number of linear coordinates (0, 2 or 3).
    pub linear_dim: usize,
    /// Orientation part, if the task has one.
    pub rotation: Option<Matrix3<f64>>,
}

impl Feature {
    /// Dimension of the task space.
    pub fn dim(&self) -> usize {
        self.linear_dim + if self.rotation.is_some() { 3 } else { 0 }
    }

    /// The task error `e = s ⊖ s*`: linear difference, then the rotation
    /// vector `log3(R R*ᵀ)` (world-aligned axes), so that `ė* = −λe` drives the
    /// orientation along the geodesic with an exactly exponential angular
    /// velocity (paper eq. 1).
    pub fn error(&self, target: &Feature, e: &mut [f64]) {
        let k = self.linear_dim;
        for (i, ei) in e.iter_mut().enumerate().take(k) {
            *ei = self.linear[i] - target.linear[i];
        }
        if let (Some(r), Some(rt)) = (self.rotation, target.rotation) {
            let w = log3(&(r * rt.transpose()));
            e[k..k + 3].copy_from_slice(w.as_slice());
        }
    }

    /// Flattens the feature into numbers: linear part, then the rotation
    /// matrix row by row.
    pub fn to_vec(&self) -> Vec<f64> {
        let mut v: Vec<f64> = self.linear.as_slice()[..self.linear_dim].to_vec();
        if let Some(r) = self.rotation {
            for i in 0..3 {
                for j in 0..3 {
                    v.push(r[(i, j)]);
                }
            }
        }
        v
    }
}

/// The feature of a task at one configuration with its Jacobians over the
/// full velocity `v` (nv columns): `ṡ_lin = J_lin v`, `ω = J_ang v`.
#[derive(Debug, Clone)]
pub struct TaskEval {
    /// Feature value.
    pub feature: Feature,
    /// Jacobian of the linear part (first `linear_dim` rows used).
    pub j_lin: Matrix3xX<f64>,
    /// Jacobian of the angular velocity of the orientation part.
    pub j_ang: Matrix3xX<f64>,
}

impl TaskEval {
    /// Buffers for a model with `nv` velocity coordinates.
    pub fn new(nv: usize) -> Self {
        Self {
            feature: Feature {
                linear: Vector3::zeros(),
                linear_dim: 0,
                rotation: None,
            },
            j_lin: Matrix3xX::zeros(nv),
            j_ang: Matrix3xX::zeros(nv),
        }
    }

    /// Task-velocity Jacobian (dim × nv), independent of the target: linear
    /// rows, then angular-velocity rows.
    pub fn velocity_jacobian(&self, out: &mut DMatrix<f64>) {
        let k = self.feature.linear_dim;
        for r in 0..k {
            out.row_mut(r).copy_from(&self.j_lin.row(r));
        }
        if self.feature.rotation.is_some() {
            for r in 0..3 {
                out.row_mut(k + r).copy_from(&self.j_ang.row(r));
            }
        }
    }

    /// The error `e` towards `target` and its exact Jacobian `de/dq`
    /// (dim × nv): angular rows are `J_l⁻¹(e_rot) J_ang`, `J_l` the left
    /// Jacobian of SO(3).
    pub fn error_jacobian(&self, target: &Feature, e: &mut [f64], jac: &mut DMatrix<f64>) {
        self.feature.error(target, e);
        self.velocity_jacobian(jac);
        let k = self.feature.linear_dim;
        if self.feature.rotation.is_some() {
            let w = Vector3::new(e[k], e[k + 1], e[k + 2]);
            let jl_inv = so3_left_jacobian_inverse(&w);
            let ang = jl_inv * &self.j_ang;
            for r in 0..3 {
                jac.row_mut(k + r).copy_from(&ang.row(r));
            }
        }
    }
}
