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

/// `Ok` if `what` has the `expected` length, else a size mismatch naming it.
fn check_size(what: &'static str, expected: usize, got: usize) -> Result<(), ModelError> {
    if got != expected {
        return Err(ModelError::SizeMismatch {
            what,
            expected,
            got,
        });
    }
    Ok(())
}

/// Checks size, finiteness and unit quaternions of a configuration.
pub fn check_configuration(model: &Model, q: &[f64]) -> Result<(), ModelError> {
    check_size("configuration", model.nq, q.len())?;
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
    check_size("velocity", model.nv, v.len())?;
    check_finite(model, "velocity", v, false)
}

/// Checks size and finiteness of the actuated joints' velocities (the
/// model's velocity after the free-flyer, `nv − actuated_idx_v` values);
/// an error names the joint.
pub fn check_joint_velocities(model: &Model, v: &[f64]) -> Result<(), ModelError> {
    let first = model.actuated_idx_v();
    check_size("joint velocity", model.nv - first, v.len())?;
    if let Some((index, &value)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(ModelError::NonFinite {
            what: "joint velocity",
            index,
            coordinate: velocity_name(model, first + index),
            value,
        });
    }
    Ok(())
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
    check_size("output configuration", model.nq, out.len())?;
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
    check_size("output velocity", model.nv, out.len())?;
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

#[cfg(test)]
mod tests {
    use nalgebra::{Matrix3, Vector3};

    use super::*;
    use crate::model::frame_jacobian::tests::{all_models, hrp2, test_model, Rng};
    use crate::model::se3::axis_angle;
    use crate::model::{forward_kinematics, Data};

    fn norm(x: &[f64]) -> f64 {
        x.iter().map(|a| a * a).sum::<f64>().sqrt()
    }

    fn dist(a: &[f64], b: &[f64]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y) * (x - y))
            .sum::<f64>()
            .sqrt()
    }

    fn integrated(model: &Model, q: &[f64], v: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; model.nq];
        integrate(model, q, v, &mut out).unwrap();
        out
    }

    fn differenced(model: &Model, q0: &[f64], q1: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; model.nv];
        difference(model, q0, q1, &mut out).unwrap();
        out
    }

    /// A random velocity whose free-flyer angular part has norm `angular`
    /// and whose other components are uniform in ±`scale`.
    fn random_velocity(model: &Model, rng: &mut Rng, scale: f64, angular: f64) -> Vec<f64> {
        let mut v = rng.vector(model.nv, scale);
        if model.has_free_flyer() {
            let w = Vector3::new(rng.symmetric(1.0), rng.symmetric(1.0), rng.symmetric(1.0))
                .normalize()
                * angular;
            v[3..6].copy_from_slice(w.as_slice());
        }
        v
    }

    /// Configurations equal up to the sign of the free-flyer quaternion.
    fn same_configuration(model: &Model, a: &[f64], b: &[f64], tol: f64) -> bool {
        if !model.has_free_flyer() {
            return dist(a, b) <= tol;
        }
        let flipped: Vec<f64> = b
            .iter()
            .enumerate()
            .map(|(i, x)| if (3..7).contains(&i) { -x } else { *x })
            .collect();
        dist(a, b) <= tol || dist(a, &flipped) <= tol
    }

    #[test]
    fn difference_inverts_integrate() {
        let mut rng = Rng::new(21);
        let mut worst: f64 = 0.0;
        for (name, model) in all_models() {
            for _ in 0..200 {
                let q = rng.configuration(&model);
                // base rotations up to 2 rad, other components up to ±2
                let angular = 0.05 + 1.95 * rng.uniform();
                let v = random_velocity(&model, &mut rng, 2.0, angular);
                let q1 = integrated(&model, &q, &v);
                let back = differenced(&model, &q, &q1);
                let err = dist(&back, &v) / norm(&v);
                worst = worst.max(err);
                assert!(
                    err < 1e-12,
                    "{name}: |difference(q, q ⊕ v) − v| / |v| = {err:e}"
                );
            }
        }
        println!("difference ∘ integrate: worst relative error {worst:.3e}");
    }

    /// Small base rotations (|ω| from 1e-8 to 1e-2 rad) with a unit linear
    /// velocity: the round trip must be as accurate as for large ones.
    ///
    /// Fails: `se3::log6` (through `so3_left_jacobian_inverse`) loses about
    /// half the digits just above its Taylor switch `SMALL_ANGLE = 1e-4`:
    /// `(1 − θ sin θ / (2 (1 − cos θ))) / θ²` cancels catastrophically, giving
    /// an error ~2e-9 on the linear part at |ω| = 1.01e-4 (the same bug makes
    /// `se3::tests::exp_log_round_trip_so3_and_se3` fail).
    #[test]
    fn difference_inverts_integrate_for_small_base_rotations() {
        let model = test_model(true);
        let mut rng = Rng::new(22);
        for angular in [1e-8, 1e-6, 0.99e-4, 1.01e-4, 2e-4, 5e-4, 1e-3, 3e-3, 1e-2] {
            for _ in 0..20 {
                let q = rng.configuration(&model);
                let mut v = random_velocity(&model, &mut rng, 1.0, angular);
                let lin = Vector3::new(v[0], v[1], v[2]).normalize();
                v[0..3].copy_from_slice(lin.as_slice());
                let back = differenced(&model, &q, &integrated(&model, &q, &v));
                let err = dist(&back, &v) / norm(&v);
                assert!(err < 1e-12, "|ω| = {angular:e}: relative error {err:e}");
            }
        }
    }

    #[test]
    fn integrate_inverts_difference_up_to_quaternion_sign() {
        let mut rng = Rng::new(23);
        for (name, model) in all_models() {
            for _ in 0..200 {
                let q0 = rng.configuration(&model);
                let q1 = rng.configuration(&model);
                let v = differenced(&model, &q0, &q1);
                let back = integrated(&model, &q0, &v);
                assert!(
                    same_configuration(&model, &back, &q1, 1e-9),
                    "{name}: q0 ⊕ (q1 ⊖ q0) = {back:?}, q1 = {q1:?}"
                );
            }
        }
    }

    #[test]
    fn difference_of_a_configuration_with_itself_is_zero() {
        let mut rng = Rng::new(24);
        for (name, model) in all_models() {
            for _ in 0..50 {
                let q = rng.configuration(&model);
                let d = differenced(&model, &q, &q);
                assert!(norm(&d) < 1e-14, "{name}: {d:?}");
            }
            let q = neutral(&model);
            assert!(differenced(&model, &q, &q).iter().all(|x| *x == 0.0));
        }
    }

    #[test]
    fn integrate_of_zero_is_the_identity_and_joints_add() {
        let mut rng = Rng::new(25);
        for (name, model) in all_models() {
            let q = rng.configuration(&model);
            let zero = vec![0.0; model.nv];
            assert!(
                same_configuration(&model, &integrated(&model, &q, &zero), &q, 1e-15),
                "{name}"
            );
            let v = rng.vector(model.nv, 1.0);
            let q1 = integrated(&model, &q, &v);
            let first = if model.has_free_flyer() { 1 } else { 0 };
            for j in &model.joints[first + 1..] {
                assert_eq!(q1[j.idx_q], q[j.idx_q] + v[j.idx_v], "{name} {}", j.name);
            }
        }
    }

    fn base(q: &[f64]) -> (Matrix3<f64>, Vector3<f64>) {
        (
            quaternion_to_matrix(q[3], q[4], q[5], q[6]),
            Vector3::new(q[0], q[1], q[2]),
        )
    }

    #[test]
    fn free_flyer_velocity_is_in_the_base_local_frame() {
        // Pinocchio's convention: q ⊕ v = M · exp6(v), v in the base frame.
        let model = test_model(true);
        let mut rng = Rng::new(26);
        for _ in 0..20 {
            let q = rng.configuration(&model);
            let (r0, p0) = base(&q);
            for axis in 0..3 {
                // pure local linear velocity: along the base's own rotated axis
                let d = 0.7;
                let mut v = vec![0.0; model.nv];
                v[axis] = d;
                let (r1, p1) = base(&integrated(&model, &q, &v));
                assert!((p1 - (p0 + r0.column(axis) * d)).norm() < 1e-14);
                assert!((r1 - r0).norm() < 1e-14);
                // pure local angular velocity: R1 = R0 · exp(θ e_axis), base origin fixed
                let theta = 1.3;
                let mut v = vec![0.0; model.nv];
                v[3 + axis] = theta;
                let (r1, p1) = base(&integrated(&model, &q, &v));
                let e = Vector3::ith(axis, 1.0);
                assert!((r1 - r0 * axis_angle(&e, theta)).norm() < 1e-14);
                assert!((p1 - p0).norm() < 1e-14);
            }
            // screw motion: local linear x with local angular z moves the base
            // origin on a circle of radius |v|/|ω| in the base's xy plane
            let (vx, wz) = (0.4, std::f64::consts::FRAC_PI_2);
            let mut v = vec![0.0; model.nv];
            v[0] = vx;
            v[5] = wz;
            let (_, p1) = base(&integrated(&model, &q, &v));
            let radius = vx / wz;
            let local = Vector3::new(radius * wz.sin(), radius * (1.0 - wz.cos()), 0.0);
            assert!((p1 - (p0 + r0 * local)).norm() < 1e-14);
        }
    }

    #[test]
    fn integrate_keeps_the_quaternion_hemisphere_and_unit_norm() {
        let model = test_model(true);
        let mut rng = Rng::new(27);
        for _ in 0..100 {
            let q = rng.configuration(&model);
            let v = random_velocity(&model, &mut rng, 0.1, 0.1);
            let q1 = integrated(&model, &q, &v);
            let dot: f64 = (3..7).map(|i| q[i] * q1[i]).sum();
            assert!(dot > 0.0);
            assert!((norm(&q1[3..7]) - 1.0).abs() < 1e-15);
        }
    }

    #[test]
    fn neutral_and_random_configurations_are_valid() {
        let model = hrp2();
        let q = neutral(&model);
        assert_eq!(q.len(), model.nq);
        assert_eq!(q[6], 1.0);
        assert!(q.iter().enumerate().all(|(i, x)| i == 6 || *x == 0.0));
        let mut rng = Rng::new(28);
        for _ in 0..100 {
            let q = rng.configuration(&model);
            check_configuration(&model, &q).unwrap();
            for (i, x) in q.iter().enumerate().skip(7) {
                assert!(model.lower_limit[i] <= *x && *x <= model.upper_limit[i]);
            }
            assert!(q[0..3].iter().all(|x| x.abs() <= 1.5));
        }
        let fixed = test_model(false);
        assert_eq!(neutral(&fixed), vec![0.0; fixed.nq]);
    }

    #[test]
    fn normalize_makes_quaternions_unit() {
        let model = test_model(true);
        let mut q = neutral(&model);
        q[3..7].copy_from_slice(&[1.0, 2.0, -2.0, 4.0]);
        normalize(&model, &mut q);
        assert_eq!(&q[3..7], &[0.2, 0.4, -0.4, 0.8]);
    }

    #[test]
    fn configuration_of_the_wrong_length_is_refused() {
        let model = hrp2();
        let mut data = Data::new(&model);
        for len in [0, model.nq - 1, model.nq + 1] {
            let q = vec![0.0; len];
            let err = forward_kinematics(&model, &mut data, &q).unwrap_err();
            assert_eq!(
                err,
                ModelError::SizeMismatch {
                    what: "configuration",
                    expected: 37,
                    got: len
                }
            );
            assert_eq!(
                err.to_string(),
                format!("configuration has {len} values, the model needs 37")
            );
        }
        let q = neutral(&model);
        let mut out = vec![0.0; model.nq];
        assert!(matches!(
            integrate(&model, &q, &[0.0; 35], &mut out),
            Err(ModelError::SizeMismatch {
                what: "velocity",
                expected: 36,
                got: 35
            })
        ));
        assert!(matches!(
            integrate(&model, &q, &[0.0; 36], &mut [0.0; 36]),
            Err(ModelError::SizeMismatch {
                what: "output configuration",
                ..
            })
        ));
        assert!(matches!(
            integrate(&model, &q[1..], &[0.0; 36], &mut out),
            Err(ModelError::SizeMismatch {
                what: "configuration",
                ..
            })
        ));
        let mut dv = vec![0.0; model.nv];
        assert!(matches!(
            difference(&model, &q, &q[1..], &mut dv),
            Err(ModelError::SizeMismatch {
                what: "configuration",
                got: 36,
                ..
            })
        ));
        assert!(matches!(
            difference(&model, &q, &q, &mut [0.0; 37]),
            Err(ModelError::SizeMismatch {
                what: "output velocity",
                ..
            })
        ));
    }

    #[test]
    fn non_finite_coordinates_are_refused_and_named() {
        let model = hrp2();
        let mut data = Data::new(&model);
        let i = model.coordinate_index("LARM_JOINT3").unwrap();
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut q = neutral(&model);
            q[i] = bad;
            match forward_kinematics(&model, &mut data, &q) {
                Err(ModelError::NonFinite {
                    what: "configuration",
                    index,
                    coordinate,
                    value,
                }) => {
                    assert_eq!(index, i);
                    assert_eq!(coordinate, "LARM_JOINT3");
                    assert!(value.is_nan() == bad.is_nan());
                }
                other => panic!("{other:?}"),
            }
        }
        // NaN in the quaternion is reported as non-finite, naming it
        let mut q = neutral(&model);
        q[5] = f64::NAN;
        assert!(matches!(
            forward_kinematics(&model, &mut data, &q),
            Err(ModelError::NonFinite { index: 5, ref coordinate, .. }) if coordinate == "root.qz"
        ));
        // NaN in a velocity names the velocity coordinate
        let q = neutral(&model);
        let mut v = vec![0.0; model.nv];
        v[4] = f64::NAN;
        let mut out = vec![0.0; model.nq];
        assert!(matches!(
            integrate(&model, &q, &v, &mut out),
            Err(ModelError::NonFinite { what: "velocity", index: 4, ref coordinate, .. })
                if coordinate == "root.wy"
        ));
        v[4] = 0.0;
        let k = model.joints[model.joint_index("HEAD_JOINT1").unwrap()].idx_v;
        v[k] = f64::INFINITY;
        assert!(matches!(
            integrate(&model, &q, &v, &mut out),
            Err(ModelError::NonFinite { what: "velocity", ref coordinate, .. })
                if coordinate == "HEAD_JOINT1"
        ));
        let mut q1 = neutral(&model);
        q1[0] = f64::NAN;
        let mut dv = vec![0.0; model.nv];
        assert!(matches!(
            difference(&model, &q, &q1, &mut dv),
            Err(ModelError::NonFinite { index: 0, .. })
        ));
    }

    #[test]
    fn non_unit_quaternions_are_refused_within_tolerance_normalised() {
        let model = hrp2();
        let mut data = Data::new(&model);
        for scale in [0.0, 0.5, 1.0 + 2.0 * QUATERNION_NORM_TOLERANCE, 2.0] {
            let mut q = neutral(&model);
            q[3..7].copy_from_slice(&[0.5 * scale, 0.5 * scale, -0.5 * scale, 0.5 * scale]);
            match forward_kinematics(&model, &mut data, &q) {
                Err(ModelError::NonUnitQuaternion { joint, norm }) => {
                    assert_eq!(joint, "root_joint");
                    assert!((norm - scale).abs() < 1e-12);
                }
                other => panic!("scale {scale}: {other:?}"),
            }
            let mut out = vec![0.0; model.nq];
            assert!(matches!(
                integrate(&model, &q, &vec![0.0; model.nv], &mut out),
                Err(ModelError::NonUnitQuaternion { .. })
            ));
            let mut dv = vec![0.0; model.nv];
            assert!(matches!(
                difference(&model, &neutral(&model), &q, &mut dv),
                Err(ModelError::NonUnitQuaternion { .. })
            ));
        }
        // slightly off: accepted and normalised
        let mut q = neutral(&model);
        q[6] = 1.0 + 0.5 * QUATERNION_NORM_TOLERANCE;
        let kin = forward_kinematics(&model, &mut data, &q).unwrap();
        assert_eq!(kin.q()[6], 1.0);
    }

    #[test]
    fn models_without_free_flyer_have_a_vector_space_configuration() {
        let model = test_model(false);
        assert_eq!((model.nq, model.nv), (4, 4));
        let mut rng = Rng::new(29);
        let q0 = rng.configuration(&model);
        let q1 = rng.configuration(&model);
        let d = differenced(&model, &q0, &q1);
        for i in 0..4 {
            assert_eq!(d[i], q1[i] - q0[i]);
        }
    }

    #[test]
    fn every_model_round_trips_through_neutral() {
        for (name, model) in all_models() {
            let q = neutral(&model);
            check_configuration(&model, &q).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
    }
}
