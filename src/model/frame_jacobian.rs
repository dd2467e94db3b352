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
    let buf = out.as_mut_slice();
    buf.fill(0.0);
    for &k in &model.supports[f.joint] {
        let (v0, w) = &kin.data.motion[k];
        // column-major storage: column k is buf[6k..6k+6]
        let col = &mut buf[6 * k..6 * k + 6];
        col[0] = v0.x + w.y * p.z - w.z * p.y;
        col[1] = v0.y + w.z * p.x - w.x * p.z;
        col[2] = v0.z + w.x * p.y - w.y * p.x;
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

/// Frame Jacobians against central finite differences through `integrate`,
/// and the fixtures the other model tests share (a small test URDF, a
/// deterministic random generator, finite-difference helpers). The module is
/// `pub(crate)` only so that the tests of `com`, `configuration` and `urdf`
/// can use these fixtures.
#[cfg(test)]
pub(crate) mod tests {
    use nalgebra::{Matrix3xX, Matrix6xX, Vector3, Vector6};

    use crate::model::se3::log3;
    use crate::model::{
        forward_kinematics, integrate, random_configuration, Data, FrameId, FrameKind, Model, Se3,
    };

    /// A small robot with every supported joint type: revolute about an
    /// unaligned axis, prismatic along an unaligned axis, continuous, fixed
    /// joints carrying a massive link (`tool`, `marker`) and a massless one
    /// (`sensor`), two branches, inertials with rotated origins.
    /// Depth-first, name-sorted order: a_branch, j_rev, j_pri, j_cont.
    pub(crate) const TEST_URDF: &str = r#"<?xml version="1.0"?>
<robot name="testbot">
  <link name="base">
    <inertial>
      <origin xyz="0.01 -0.02 0.03" rpy="0.1 0.2 0.3"/>
      <mass value="2.0"/>
      <inertia ixx="0.02" ixy="0.001" ixz="-0.002" iyy="0.03" iyz="0.0015" izz="0.025"/>
    </inertial>
  </link>
  <link name="l1">
    <inertial>
      <origin xyz="0.05 0.01 -0.02" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.012" iyz="0" izz="0.008"/>
    </inertial>
  </link>
  <link name="l2">
    <inertial>
      <origin xyz="0.1 0 0.02" rpy="0 0.5 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.005" iyz="0" izz="0.006"/>
    </inertial>
  </link>
  <link name="l3">
    <inertial>
      <origin xyz="0 0.03 0.04" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <link name="tool">
    <inertial>
      <origin xyz="0.02 0 0.01" rpy="0.3 0 0.2"/>
      <mass value="0.3"/>
      <inertia ixx="0.001" ixy="0.0001" ixz="0" iyy="0.0012" iyz="0" izz="0.0009"/>
    </inertial>
  </link>
  <link name="b1">
    <inertial>
      <origin xyz="0 0.08 -0.03" rpy="0 0 0"/>
      <mass value="0.7"/>
      <inertia ixx="0.003" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.003"/>
    </inertial>
  </link>
  <link name="sensor"/>
  <link name="marker">
    <inertial>
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0005"/>
    </inertial>
  </link>
  <joint name="j_rev" type="revolute">
    <parent link="base"/>
    <child link="l1"/>
    <origin xyz="0.1 0.0 0.2" rpy="0.3 -0.2 0.5"/>
    <axis xyz="0.3 -0.5 0.8"/>
    <limit lower="-2" upper="2" effort="10" velocity="3"/>
  </joint>
  <joint name="j_pri" type="prismatic">
    <parent link="l1"/>
    <child link="l2"/>
    <origin xyz="0 0.15 0.1" rpy="-0.4 0.1 0.2"/>
    <axis xyz="1 1 0"/>
    <limit lower="-0.3" upper="0.4" effort="10" velocity="1"/>
  </joint>
  <joint name="j_cont" type="continuous">
    <parent link="l2"/>
    <child link="l3"/>
    <origin xyz="0.2 0 0" rpy="0 0.7 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <joint name="f_tool" type="fixed">
    <parent link="l3"/>
    <child link="tool"/>
    <origin xyz="0.05 0.02 -0.1" rpy="0.2 0.3 -0.1"/>
  </joint>
  <joint name="a_branch" type="revolute">
    <parent link="base"/>
    <child link="b1"/>
    <origin xyz="-0.1 0.1 0" rpy="0 0 0.4"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1" upper="1.5" effort="10" velocity="2"/>
  </joint>
  <joint name="f_sensor" type="fixed">
    <parent link="b1"/>
    <child link="sensor"/>
    <origin xyz="0 0.05 0.1" rpy="1.0 0 0"/>
  </joint>
  <joint name="f_marker" type="fixed">
    <parent link="base"/>
    <child link="marker"/>
    <origin xyz="0 0 -0.05" rpy="0 0 0"/>
  </joint>
</robot>
"#;

    /// The model of [`TEST_URDF`].
    pub(crate) fn test_model(free_flyer: bool) -> Model {
        Model::from_urdf_str(TEST_URDF, free_flyer).expect("the test URDF is valid")
    }

    /// The shipped humanoid's model (free-flyer).
    pub(crate) fn hrp2() -> Model {
        crate::robot::Robot::hrp2().model
    }

    /// Every model the finite-difference tests run on.
    pub(crate) fn all_models() -> Vec<(&'static str, Model)> {
        vec![
            ("hrp2", hrp2()),
            ("testbot+free-flyer", test_model(true)),
            ("testbot fixed base", test_model(false)),
        ]
    }

    /// xorshift64* — deterministic, no dependency.
    pub(crate) struct Rng(u64);

    impl Rng {
        pub(crate) fn new(seed: u64) -> Self {
            Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
        }

        /// Uniform in [0, 1).
        pub(crate) fn uniform(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            let x = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
            (x >> 11) as f64 / (1u64 << 53) as f64
        }

        /// Uniform in [-scale, scale).
        pub(crate) fn symmetric(&mut self, scale: f64) -> f64 {
            (2.0 * self.uniform() - 1.0) * scale
        }

        /// `n` values uniform in [-scale, scale).
        pub(crate) fn vector(&mut self, n: usize, scale: f64) -> Vec<f64> {
            (0..n).map(|_| self.symmetric(scale)).collect()
        }

        /// A random configuration (joints within limits, continuous joints
        /// and base position within ±1.5, uniform base orientation).
        pub(crate) fn configuration(&mut self, model: &Model) -> Vec<f64> {
            random_configuration(model, 1.5, &mut || self.uniform())
        }
    }

    /// Finite-difference step.
    pub(crate) const H: f64 = 1e-6;
    /// Required relative accuracy of a Jacobian against finite differences.
    pub(crate) const FD_TOLERANCE: f64 = 1e-6;
    /// Denominator floor of the relative error, for (near-)zero columns.
    pub(crate) const FD_FLOOR: f64 = 1e-3;

    /// `q ⊕ t·dir`.
    pub(crate) fn step(model: &Model, q: &[f64], dir: &[f64], t: f64) -> Vec<f64> {
        let v: Vec<f64> = dir.iter().map(|x| x * t).collect();
        let mut out = vec![0.0; model.nq];
        integrate(model, q, &v, &mut out).expect("integrate");
        out
    }

    /// The `k`-th velocity basis vector.
    pub(crate) fn basis(model: &Model, k: usize) -> Vec<f64> {
        let mut e = vec![0.0; model.nv];
        e[k] = 1.0;
        e
    }

    /// World placement of every frame at `q`.
    pub(crate) fn frame_placements(model: &Model, q: &[f64]) -> Vec<Se3> {
        let mut data = Data::new(model);
        let kin = forward_kinematics(model, &mut data, q).expect("forward kinematics");
        (0..model.frames.len())
            .map(|i| kin.frame_placement(FrameId(i)))
            .collect()
    }

    /// Centre of mass at `q`.
    pub(crate) fn com_at(model: &Model, q: &[f64]) -> Vector3<f64> {
        let mut data = Data::new(model);
        forward_kinematics(model, &mut data, q)
            .expect("forward kinematics")
            .com()
    }

    /// Central-difference frame velocity `[ṗ; ω]` (world origin velocity of
    /// the frame origin, world angular velocity) from the placements at
    /// `+h` and `-h`.
    pub(crate) fn fd_twist(plus: &Se3, minus: &Se3, h: f64) -> Vector6<f64> {
        let lin = (plus.translation - minus.translation) / (2.0 * h);
        let ang = log3(&(plus.rotation * minus.rotation.transpose())) / (2.0 * h);
        Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
    }

    /// `‖fd − exact‖ / max(‖exact‖, FD_FLOOR)`.
    pub(crate) fn rel_err(fd: &[f64], exact: &[f64]) -> f64 {
        let diff: f64 = fd
            .iter()
            .zip(exact)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt();
        let norm = exact.iter().map(|x| x * x).sum::<f64>().sqrt();
        diff / norm.max(FD_FLOOR)
    }

    /// The worst error seen and where.
    #[derive(Default)]
    pub(crate) struct Worst {
        pub(crate) value: f64,
        pub(crate) at: String,
    }

    impl Worst {
        pub(crate) fn record(&mut self, value: f64, at: impl FnOnce() -> String) {
            assert!(value.is_finite(), "non-finite error at {}", at());
            if value > self.value {
                self.value = value;
                self.at = at();
            }
        }

        /// Prints the worst error (visible with `--nocapture`) and checks it.
        pub(crate) fn check(&self, what: &str) {
            println!(
                "{what}: worst relative error {:.3e} at {}",
                self.value, self.at
            );
            assert!(
                self.value <= FD_TOLERANCE,
                "{what}: relative error {:.3e} > {FD_TOLERANCE:e} at {}",
                self.value,
                self.at
            );
        }
    }

    /// Frame Jacobians of every frame at `q`.
    fn jacobians(model: &Model, q: &[f64]) -> Vec<Matrix6xX<f64>> {
        let mut data = Data::new(model);
        let kin = forward_kinematics(model, &mut data, q).expect("forward kinematics");
        (0..model.frames.len())
            .map(|i| {
                let mut j = Matrix6xX::zeros(model.nv);
                kin.frame_jacobian(FrameId(i), &mut j);
                j
            })
            .collect()
    }

    #[test]
    fn frame_jacobians_match_finite_differences_along_each_axis() {
        let mut rng = Rng::new(1);
        for (name, model) in all_models() {
            let mut worst = Worst::default();
            for sample in 0..4 {
                let q = rng.configuration(&model);
                let js = jacobians(&model, &q);
                for k in 0..model.nv {
                    let e = basis(&model, k);
                    let plus = frame_placements(&model, &step(&model, &q, &e, H));
                    let minus = frame_placements(&model, &step(&model, &q, &e, -H));
                    for (f, j) in js.iter().enumerate() {
                        let fd = fd_twist(&plus[f], &minus[f], H);
                        let col = j.column(k);
                        worst.record(rel_err(fd.as_slice(), col.as_slice()), || {
                            format!(
                                "{name} sample {sample} frame {} column {k}",
                                model.frames[f].name
                            )
                        });
                    }
                }
            }
            worst.check(&format!("frame Jacobian columns, {name}"));
        }
    }

    #[test]
    fn frame_jacobian_times_v_is_the_frame_velocity() {
        let mut rng = Rng::new(2);
        for (name, model) in all_models() {
            let mut worst = Worst::default();
            for sample in 0..8 {
                let q = rng.configuration(&model);
                let v = rng.vector(model.nv, 1.0);
                let js = jacobians(&model, &q);
                let plus = frame_placements(&model, &step(&model, &q, &v, H));
                let minus = frame_placements(&model, &step(&model, &q, &v, -H));
                let v = nalgebra::DVector::from_column_slice(&v);
                for (f, j) in js.iter().enumerate() {
                    let fd = fd_twist(&plus[f], &minus[f], H);
                    let jv = j * &v;
                    worst.record(rel_err(fd.as_slice(), jv.as_slice()), || {
                        format!("{name} sample {sample} frame {}", model.frames[f].name)
                    });
                }
            }
            worst.check(&format!("J v against the frame velocity, {name}"));
        }
    }

    #[test]
    fn frame_jacobian_columns_vanish_outside_the_support() {
        let mut rng = Rng::new(3);
        for (_, model) in all_models() {
            let q = rng.configuration(&model);
            let js = jacobians(&model, &q);
            for (f, j) in js.iter().enumerate() {
                let support = &model.supports[model.frames[f].joint];
                for k in 0..model.nv {
                    if !support.contains(&k) {
                        assert!(j.column(k).iter().all(|x| *x == 0.0));
                    }
                }
            }
        }
    }

    #[test]
    fn point_jacobian_is_the_linear_part_of_the_frame_jacobian() {
        let mut rng = Rng::new(4);
        for (_, model) in all_models() {
            let q = rng.configuration(&model);
            let js = jacobians(&model, &q);
            let placements = frame_placements(&model, &q);
            let mut data = Data::new(&model);
            let kin = forward_kinematics(&model, &mut data, &q).unwrap();
            let mut jp = Matrix3xX::zeros(model.nv);
            for (f, j) in js.iter().enumerate() {
                let frame = &model.frames[f];
                kin.point_jacobian(frame.joint, &placements[f].translation, &mut jp);
                assert!(
                    (&jp - j.fixed_rows::<3>(0)).norm() < 1e-12,
                    "{}",
                    frame.name
                );
            }
        }
    }

    #[test]
    fn free_flyer_columns_are_local_world_aligned() {
        // At the root joint frame, a unit local linear (angular) velocity
        // along base axis i moves (turns) the base along (about) R e_i.
        let model = test_model(true);
        let mut rng = Rng::new(5);
        let q = rng.configuration(&model);
        let mut data = Data::new(&model);
        let kin = forward_kinematics(&model, &mut data, &q).unwrap();
        let root = model.frame_id("root_joint").unwrap();
        assert_eq!(model.frame(root).kind, FrameKind::Joint);
        let r = kin.frame_placement(root).rotation;
        let mut j = Matrix6xX::zeros(model.nv);
        kin.frame_jacobian(root, &mut j);
        assert!((j.fixed_view::<3, 3>(0, 0) - r).norm() < 1e-15);
        assert!(j.fixed_view::<3, 3>(3, 0).norm() == 0.0);
        assert!(j.fixed_view::<3, 3>(0, 3).norm() < 1e-15);
        assert!((j.fixed_view::<3, 3>(3, 3) - r).norm() < 1e-15);
    }
}
