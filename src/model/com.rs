//! Centre of mass and its Jacobian.
//!
//! `c = Σ mᵢ cᵢ / M`, and `ċ = J_com v` with column `k` of joint `j` equal to
//! `(m_sub,j v₀ₖ + ωₖ × Σ_sub,j mᵢ cᵢ) / M`: the velocity the column gives the
//! centre of mass of the subtree it moves, weighted by that subtree's share of
//! the mass (as Pinocchio's `jacobianCenterOfMass`).

use nalgebra::{Matrix3xX, Vector3};

use super::Kinematics;

/// Centre of mass, world frame.
pub fn com(kin: &Kinematics<'_>) -> Vector3<f64> {
    let m = kin.data.subtree_mass[0];
    if m > 0.0 {
        kin.data.subtree_moment[0] / m
    } else {
        Vector3::zeros()
    }
}

/// Writes the 3×nv centre-of-mass Jacobian into `out`.
pub fn com_jacobian(kin: &Kinematics<'_>, out: &mut Matrix3xX<f64>) {
    let model = kin.model;
    assert_eq!(out.ncols(), model.nv, "CoM Jacobian buffer must be 3×nv");
    let total = kin.data.subtree_mass[0];
    if total <= 0.0 {
        out.fill(0.0);
        return;
    }
    for (k, &j) in model.column_joint.iter().enumerate() {
        let (v0, w) = &kin.data.motion[k];
        let col = (v0 * kin.data.subtree_mass[j] + w.cross(&kin.data.subtree_moment[j])) / total;
        out.set_column(k, &col);
    }
}
