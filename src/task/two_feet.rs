//! `TwoFeet`: the right sole's placement relative to the left sole (6),
//! expressed in the left sole's frame — both feet flat relative to each other.

use nalgebra::Matrix6xX;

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
    fn kind(&self) -> &'static str {
        "two_feet"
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
        // right sole
        kin.frame_jacobian(self.right, scratch);
        out.j_lin.copy_from(&(rlt * scratch.fixed_rows::<3>(0)));
        out.j_ang.copy_from(&(rlt * scratch.fixed_rows::<3>(3)));
        // minus left sole
        kin.frame_jacobian(self.left, scratch);
        let lin_l = scratch.fixed_rows::<3>(0) - skew(&d) * scratch.fixed_rows::<3>(3);
        out.j_lin -= rlt * lin_l;
        out.j_ang -= rlt * scratch.fixed_rows::<3>(3);
    }
}
