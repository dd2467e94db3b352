//! Frame and point Jacobians, LOCAL_WORLD_ALIGNED (Pinocchio's convention):
//! `[ṗ; ω] = J v` with `ṗ` the world velocity of the frame origin and `ω` the
//! world angular velocity, both in world axes.

use nalgebra::{Matrix3xX, Matrix6xX, Vector3};

use super::{FrameId, Kinematics};

/// Writes the 6×nv Jacobian of `frame` into `out` (rows linear, then angular).
///
/// Column `k` of a joint supporting the frame is `[v₀ₖ + ωₖ × p; ωₖ]`, where
/// `(v₀ₖ, ωₖ)` is the world twist of the column at the origin and `p` the
/// frame origin; other columns are zero.
pub fn frame_jacobian(kin: &Kinematics<'_>, frame: FrameId, out: &mut Matrix6xX<f64>) {
    let model = kin.model;
    assert_eq!(out.ncols(), model.nv, "frame Jacobian buffer must be 6×nv");
    let f = model.frame(frame);
    let p = kin.data.omi[f.joint].act(&f.placement.translation);
    out.fill(0.0);
    for &k in &model.supports[f.joint] {
        let (v0, w) = &kin.data.motion[k];
        let lin = v0 + w.cross(&p);
        let mut col = out.column_mut(k);
        col[0] = lin.x;
        col[1] = lin.y;
        col[2] = lin.z;
        col[3] = w.x;
        col[4] = w.y;
        col[5] = w.z;
    }
}

/// Writes the 3×nv Jacobian of the world velocity of a point attached to
/// `joint`, currently at world position `point`.
pub fn point_jacobian(
    kin: &Kinematics<'_>,
    joint: usize,
    point: &Vector3<f64>,
    out: &mut Matrix3xX<f64>,
) {
    let model = kin.model;
    assert_eq!(out.ncols(), model.nv, "point Jacobian buffer must be 3×nv");
    out.fill(0.0);
    for &k in &model.supports[joint] {
        let (v0, w) = &kin.data.motion[k];
        out.set_column(k, &(v0 + w.cross(point)));
    }
}
