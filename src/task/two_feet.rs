//! `TwoFeet`: the right sole's placement relative to the left sole (6),
//! expressed in the left sole's frame — both feet flat relative to each other.

use nalgebra::{Matrix6xX, Vector3};

use super::{TaskEval, TaskFunction};
use crate::model::se3::skew;
use crate::model::{FrameId, Kinematics};

/// Relative placement `M_L⁻¹ M_R` of two frames.
#[derive(Debug, Clone)]
pub struct TwoFeet {
    /// Reference sole (the left one).
    pub left: FrameId,
    /// Moving sole (the right one).
    pub right: FrameId,
}

impl TaskFunction for TwoFeet {
    fn kind(&self) -> super::TaskKind {
        super::TaskKind::TwoFeet
    }

    /// `p = R_Lᵀ(p_R − p_L)`, `ṗ = R_Lᵀ(ṗ_R − ṗ_L + [p_R − p_L]× ω_L)`;
    /// `R = R_Lᵀ R_R`, angular velocity `R_Lᵀ(ω_R − ω_L)` (left-sole axes).
    fn evaluate(&self, kin: &Kinematics<'_>, scratch: &mut Matrix6xX<f64>, out: &mut TaskEval) {
        let ml = kin.frame_placement(self.left);
        let mr = kin.frame_placement(self.right);
        let rlt = ml.rotation.transpose();
        let d = mr.translation - ml.translation;
        out.feature.linear = rlt * d;
        out.feature.linear_dim = 3;
        out.feature.rotation = Some(rlt * mr.rotation);
        let split = |scratch: &Matrix6xX<f64>, c: usize| {
            let col = scratch.column(c);
            (
                Vector3::new(col[0], col[1], col[2]),
                Vector3::new(col[3], col[4], col[5]),
            )
        };
        // right sole (column by column, no temporary matrices)
        kin.frame_jacobian(self.right, scratch);
        for c in 0..scratch.ncols() {
            let (lin, ang) = split(scratch, c);
            out.j_lin.set_column(c, &(rlt * lin));
            out.j_ang.set_column(c, &(rlt * ang));
        }
        // minus left sole
        kin.frame_jacobian(self.left, scratch);
        let dx = skew(&d);
        for c in 0..scratch.ncols() {
            let (lin, ang) = split(scratch, c);
            let jl = out.j_lin.column(c) - rlt * (lin - dx * ang);
            let ja = out.j_ang.column(c) - rlt * ang;
            out.j_lin.set_column(c, &jl);
            out.j_ang.set_column(c, &ja);
        }
    }
}
