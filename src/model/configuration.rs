//! The configuration space as a Lie group: `integrate(q, v) = q ⊕ v` and
//! `difference(q0, q1) = q1 ⊖ q0`, SE(3) for the free-flyer (exponential and
//! logarithm, velocity in the base's local frame), vector space otherwise —
//! Pinocchio's `integrate` and `difference`.

use nalgebra::{Vector3, Vector6};

use super::se3::{exp6, log6, matrix_to_quaternion, quaternion_to_matrix};
use super::{JointKind, Model, ModelError, Se3};

/// Tolerance on the norm of a free-flyer quaternion given as input.
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-6;

pub(crate) fn check_finite(
    model: &Model,
    what: &'static str,
    x: &[f64],
    names: bool,
) -> Result<(), ModelError> {
    if let Some((index, &value)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        let coordinate = if names {
            model.coordinate_names[index].clone()
        } else {
            velocity_name(model, index)
        };
        return Err(ModelError::NonFinite {
            what,
            index,
            coordinate,
            value,
        });
    }
    Ok(())
}

fn velocity_name(model: &Model, index: usize) -> String {
    let j = &model.joints[model.column_joint[index]];
    match j.kind {
        JointKind::FreeFlyer => [
            "root.vx", "root.vy", "root.vz", "root.wx", "root.wy", "root.wz",
        ][index - j.idx_v]
            .into(),
        _ => j.name.clone(),
    }
}

/// Checks size, finiteness and unit quaternions of a configuration.
pub(crate) fn check_configuration(model: &Model, q: &[f64]) -> Result<(), ModelError> {
    if q.len() != model.nq {
        return Err(ModelError::SizeMismatch {
            what: "configuration",
            expected: model.nq,
            got: q.len(),
        });
    }
    check_finite(model, "configuration", q, true)?;
    for j in &model.joints {
        if j.kind == JointKind::FreeFlyer {
            let qq = &q[j.idx_q + 3..j.idx_q + 7];
            let norm = qq.iter().map(|x| x * x).sum::<f64>().sqrt();
            if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
                return Err(ModelError::NonUnitQuaternion {
                    joint: j.name.clone(),
                    norm,
                });
            }
        }
    }
    Ok(())
}

fn check_velocity(model: &Model, v: &[f64]) -> Result<(), ModelError> {
    if v.len() != model.nv {
        return Err(ModelError::SizeMismatch {
            what: "velocity",
            expected: model.nv,
            got: v.len(),
        });
    }
    check_finite(model, "velocity", v, false)
}

/// The neutral configuration: free-flyer at the origin with identity
/// orientation, every joint at 0.
pub fn neutral(model: &Model) -> Vec<f64> {
    let mut q = vec![0.0; model.nq];
    for j in &model.joints {
        if j.kind == JointKind::FreeFlyer {
            q[j.idx_q + 6] = 1.0;
        }
    }
    q
}

/// Normalises every free-flyer quaternion of `q` in place.
pub fn normalize(model: &Model, q: &mut [f64]) {
    for j in &model.joints {
        if j.kind == JointKind::FreeFlyer {
            let qq = &mut q[j.idx_q + 3..j.idx_q + 7];
            let n = qq.iter().map(|x| x * x).sum::<f64>().sqrt();
            qq.iter_mut().for_each(|x| *x /= n);
        }
    }
}

fn free_flyer_placement(qi: &[f64]) -> Se3 {
    Se3::new(
        quaternion_to_matrix(qi[3], qi[4], qi[5], qi[6]),
        Vector3::new(qi[0], qi[1], qi[2]),
    )
}

/// `out = q ⊕ v`: the configuration reached from `q` after moving at constant
/// velocity `v` for unit time (free-flyer: `M · exp6(v)`).
pub fn integrate(model: &Model, q: &[f64], v: &[f64], out: &mut [f64]) -> Result<(), ModelError> {
    check_configuration(model, q)?;
    check_velocity(model, v)?;
    if out.len() != model.nq {
        return Err(ModelError::SizeMismatch {
            what: "output configuration",
            expected: model.nq,
            got: out.len(),
        });
    }
    for j in &model.joints {
        let (iq, iv) = (j.idx_q, j.idx_v);
        match j.kind {
            JointKind::Universe => {}
            JointKind::FreeFlyer => {
                let m0 = free_flyer_placement(&q[iq..iq + 7]);
                let nu = Vector6::from_column_slice(&v[iv..iv + 6]);
                let m1 = m0.compose(&exp6(&nu));
                let [x, y, z, w] = matrix_to_quaternion(&m1.rotation);
                // keep the hemisphere of the input quaternion, for continuity
                let dot = x * q[iq + 3] + y * q[iq + 4] + z * q[iq + 5] + w * q[iq + 6];
                let s = if dot < 0.0 { -1.0 } else { 1.0 };
                out[iq..iq + 3].copy_from_slice(m1.translation.as_slice());
                out[iq + 3..iq + 7].copy_from_slice(&[s * x, s * y, s * z, s * w]);
            }
            JointKind::Revolute { .. } | JointKind::Prismatic { .. } => {
                out[iq] = q[iq] + v[iv];
            }
        }
    }
    Ok(())
}

/// `out = q1 ⊖ q0`: the constant velocity that goes from `q0` to `q1` in unit
/// time (free-flyer: `log6(M0⁻¹ M1)`).
pub fn difference(
    model: &Model,
    q0: &[f64],
    q1: &[f64],
    out: &mut [f64],
) -> Result<(), ModelError> {
    check_configuration(model, q0)?;
    check_configuration(model, q1)?;
    if out.len() != model.nv {
        return Err(ModelError::SizeMismatch {
            what: "output velocity",
            expected: model.nv,
            got: out.len(),
        });
    }
    for j in &model.joints {
        let (iq, iv) = (j.idx_q, j.idx_v);
        match j.kind {
            JointKind::Universe => {}
            JointKind::FreeFlyer => {
                let m0 = free_flyer_placement(&q0[iq..iq + 7]);
                let m1 = free_flyer_placement(&q1[iq..iq + 7]);
                let nu = log6(&m0.inverse().compose(&m1));
                out[iv..iv + 6].copy_from_slice(nu.as_slice());
            }
            JointKind::Revolute { .. } | JointKind::Prismatic { .. } => {
                out[iv] = q1[iq] - q0[iq];
            }
        }
    }
    Ok(())
}

/// A random configuration: joints uniform within their limits (clamped to
/// ±`bound` where a limit is infinite), free-flyer position uniform in
/// ±`bound`, orientation uniform on SO(3). `uniform` draws from [0, 1).
pub fn random_configuration(
    model: &Model,
    bound: f64,
    uniform: &mut impl FnMut() -> f64,
) -> Vec<f64> {
    let mut q = neutral(model);
    for j in &model.joints {
        let iq = j.idx_q;
        match j.kind {
            JointKind::Universe => {}
            JointKind::FreeFlyer => {
                for c in &mut q[iq..iq + 3] {
                    *c = (2.0 * uniform() - 1.0) * bound;
                }
                // Shoemake's uniform quaternion
                let (u1, u2, u3) = (uniform(), uniform(), uniform());
                let tau = std::f64::consts::TAU;
                let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
                q[iq + 3] = a * (tau * u2).sin();
                q[iq + 4] = a * (tau * u2).cos();
                q[iq + 5] = b * (tau * u3).sin();
                q[iq + 6] = b * (tau * u3).cos();
            }
            JointKind::Revolute { .. } | JointKind::Prismatic { .. } => {
                let lo = model.lower_limit[iq].max(-bound);
                let hi = model.upper_limit[iq].min(bound);
                q[iq] = lo + (hi - lo) * uniform();
            }
        }
    }
    q
}
