//! The prioritised stack-of-tasks law, paper eq. (3):
//! `q̇ᵢ = q̇ᵢ₋₁ + (Jᵢ Pᵢ₋₁ᴬ)⁺ (ė*ᵢ − Jᵢ q̇ᵢ₋₁)`, `q̇₀ = 0`, with the augmented
//! null-space projector `Pᵢᴬ = Pᵢ₋₁ᴬ − (Jᵢ Pᵢ₋₁ᴬ)⁺ (Jᵢ Pᵢ₋₁ᴬ)`, `P₀ᴬ = I`
//! over the actuated joints (the contact already eliminated the free-flyer).

use nalgebra::{DMatrix, DVector};

use super::pseudo_inverse::{pseudo_inverse, PinvSettings};

/// One level of the stack at one instant: the task's Jacobian over the
/// actuated joints and its desired rate.
#[derive(Debug, Clone)]
pub struct Level<'a> {
    /// Task Jacobian `Jᵢ` (mᵢ × n).
    pub jacobian: &'a DMatrix<f64>,
    /// Desired rate `ė*ᵢ` (mᵢ).
    pub desired: &'a [f64],
}

/// What the law achieved for one level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LevelReport {
    /// Rank of `Jᵢ Pᵢ₋₁ᴬ` kept by the threshold (< mᵢ: the task is in conflict).
    pub rank: usize,
    /// `‖Jᵢ q̇ − ė*ᵢ‖` with the final `q̇`.
    pub residual: f64,
    /// Scale for the residual: `‖ė*ᵢ‖ + ‖Jᵢ‖_F ‖q̇‖`.
    pub scale: f64,
}

/// Solves eq. (3) for the levels in priority order (highest first); writes
/// `q̇` (n) and returns one report per level.
pub fn solve_stack(
    levels: &[Level<'_>],
    n: usize,
    settings: PinvSettings,
    qdot: &mut DVector<f64>,
) -> Vec<LevelReport> {
    let mut p = DMatrix::<f64>::identity(n, n);
    qdot.fill(0.0);
    let mut ranks = Vec::with_capacity(levels.len());
    for level in levels {
        let j = level.jacobian;
        let m = j.nrows();
        let a = j * &p;
        let mut ainv = DMatrix::zeros(n, m);
        let rank = pseudo_inverse(&a, settings, &mut ainv);
        let err = DVector::from_column_slice(level.desired) - j * &*qdot;
        *qdot += &ainv * err;
        p -= &ainv * &a;
        ranks.push(rank);
    }
    levels
        .iter()
        .zip(ranks)
        .map(|(level, rank)| {
            let achieved = level.jacobian * &*qdot;
            let desired = DVector::from_column_slice(level.desired);
            LevelReport {
                rank,
                residual: (achieved - &desired).norm(),
                scale: desired.norm() + level.jacobian.norm() * qdot.norm(),
            }
        })
        .collect()
}
