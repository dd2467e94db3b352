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

#[cfg(test)]
mod tests {
    use nalgebra::{DVector, Matrix3xX, Vector3};

    use crate::model::frame_jacobian::tests::{
        all_models, basis, com_at, rel_err, step, test_model, Rng, Worst, H,
    };
    use crate::model::{forward_kinematics, Data, Model};

    fn com_jacobian_at(model: &Model, q: &[f64]) -> Matrix3xX<f64> {
        let mut data = Data::new(model);
        let kin = forward_kinematics(model, &mut data, q).unwrap();
        let mut j = Matrix3xX::zeros(model.nv);
        kin.com_jacobian(&mut j);
        j
    }

    #[test]
    fn com_jacobian_matches_finite_differences_along_each_axis() {
        let mut rng = Rng::new(11);
        for (name, model) in all_models() {
            let mut worst = Worst::default();
            for sample in 0..6 {
                let q = rng.configuration(&model);
                let j = com_jacobian_at(&model, &q);
                for k in 0..model.nv {
                    let e = basis(&model, k);
                    let fd = (com_at(&model, &step(&model, &q, &e, H))
                        - com_at(&model, &step(&model, &q, &e, -H)))
                        / (2.0 * H);
                    worst.record(rel_err(fd.as_slice(), j.column(k).as_slice()), || {
                        format!("{name} sample {sample} column {k}")
                    });
                }
            }
            worst.check(&format!("CoM Jacobian columns, {name}"));
        }
    }

    #[test]
    fn com_jacobian_times_v_is_the_com_velocity() {
        let mut rng = Rng::new(12);
        for (name, model) in all_models() {
            let mut worst = Worst::default();
            for sample in 0..10 {
                let q = rng.configuration(&model);
                let v = rng.vector(model.nv, 1.0);
                let jv = com_jacobian_at(&model, &q) * DVector::from_column_slice(&v);
                let fd = (com_at(&model, &step(&model, &q, &v, H))
                    - com_at(&model, &step(&model, &q, &v, -H)))
                    / (2.0 * H);
                worst.record(rel_err(fd.as_slice(), jv.as_slice()), || {
                    format!("{name} sample {sample}")
                });
            }
            worst.check(&format!("J_com v against the CoM velocity, {name}"));
        }
    }

    #[test]
    fn com_is_the_mass_weighted_mean_of_the_bodies() {
        let mut rng = Rng::new(13);
        for (name, model) in all_models() {
            let q = rng.configuration(&model);
            let mut data = Data::new(&model);
            let kin = forward_kinematics(&model, &mut data, &q).unwrap();
            let mut moment = Vector3::zeros();
            let mut mass = 0.0;
            // the universe's body (a fixed base's root link) does not count, as in Pinocchio
            for (i, b) in model.bodies.iter().enumerate().skip(1) {
                moment += kin.joint_placement(i).act(&b.com) * b.mass;
                mass += b.mass;
            }
            assert!((mass - model.total_mass).abs() < 1e-12, "{name}");
            assert!((kin.com() - moment / mass).norm() < 1e-12, "{name}");
        }
    }

    #[test]
    fn free_flyer_linear_columns_of_the_com_jacobian_are_the_base_axes() {
        // Translating the whole robot along a base axis moves the CoM along
        // that axis at the same speed: J_com[:, 0..3] = R_base.
        let model = test_model(true);
        let mut rng = Rng::new(14);
        for _ in 0..5 {
            let q = rng.configuration(&model);
            let mut data = Data::new(&model);
            let kin = forward_kinematics(&model, &mut data, &q).unwrap();
            let r = kin.joint_placement(1).rotation;
            let mut j = Matrix3xX::zeros(model.nv);
            kin.com_jacobian(&mut j);
            assert!((j.fixed_columns::<3>(0) - r).norm() < 1e-14);
            // Turning about a base axis: ċ = ω × (c − p_base).
            let c = kin.com() - kin.joint_placement(1).translation;
            for a in 0..3 {
                let w = r.column(a).into_owned();
                assert!((j.column(3 + a) - w.cross(&c)).norm() < 1e-14);
            }
        }
    }

    #[test]
    fn massless_robot_has_zero_com_and_com_jacobian() {
        let urdf = r#"<robot name="ghost">
          <link name="a"/><link name="b"/>
          <joint name="j" type="revolute"><parent link="a"/><child link="b"/>
            <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
        </robot>"#;
        let model = Model::from_urdf_str(urdf, true).unwrap();
        let mut data = Data::new(&model);
        let q = crate::model::neutral(&model);
        let kin = forward_kinematics(&model, &mut data, &q).unwrap();
        assert_eq!(kin.com(), Vector3::zeros());
        let mut j = Matrix3xX::from_element(model.nv, 7.0);
        kin.com_jacobian(&mut j);
        assert!(j.iter().all(|x| *x == 0.0));
    }
}
