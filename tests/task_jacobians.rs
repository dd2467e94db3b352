//! Every task of the shipped pool on the shipped humanoid, over the actuated
//! joints (free-flyer eliminated through the left-sole contact, `v = S q̇`):
//! the exact error Jacobian `de/dq̇` and the velocity Jacobian against central
//! finite differences in joint space, where each perturbed configuration has
//! its free-flyer re-placed so that the contact sole stays where it was.

use nalgebra::{DMatrix, DVector, Matrix6xX, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use revctl::model::se3::{log3, rpy_to_matrix};
use revctl::model::{forward_kinematics, Data, Model, Se3};
use revctl::robot::Robot;
use revctl::sot::place_free_flyer;
use revctl::task::{Evaluator, Feature, Gaze, Pool, TaskFunction};

/// Finite-difference step (rad).
const H: f64 = 1e-6;
/// Relative Frobenius error allowed between a Jacobian and its finite differences.
const TOL_FD: f64 = 1e-6;
/// Random configurations tried.
const CONFIGS: usize = 24;
/// Scene point the Gaze task looks at.
const SCENE_POINT: [f64; 3] = [1.2, -0.4, 0.7];
/// The pool's tasks, in file order: all of them are checked.
const TASKS: [&str; 9] = [
    "com",
    "gaze",
    "twofeet",
    "left_grab",
    "right_grab",
    "left_screw",
    "right_screw",
    "head",
    "chest",
];

struct Setup {
    robot: Robot,
    pool: Pool,
    gaze: Gaze,
    gaze_index: usize,
    /// Left-sole placement at half-sitting: the contact every configuration keeps.
    contact: Se3,
    half_sitting: Vec<f64>,
    /// Per task: a target different from the half-sitting feature.
    targets: Vec<Feature>,
}

impl Setup {
    fn new() -> Setup {
        let robot = Robot::hrp2();
        let pool = Pool::humanoid(&robot.model).expect("shipped pool");
        let names: Vec<&str> = pool.tasks.iter().map(|t| t.name.as_str()).collect();
        assert_eq!(names, TASKS, "the pool changed: check every task here");
        let kinds: std::collections::BTreeSet<&str> =
            pool.tasks.iter().map(|t| t.kind.as_str()).collect();
        for k in ["com", "gaze", "two_feet", "grab", "screw", "head", "chest"] {
            assert!(kinds.contains(k), "no task of kind {k} in the pool");
        }
        assert_eq!(
            robot.model.frame(pool.contacts[0].contact.frame).name,
            "left_sole"
        );
        let gaze_index = pool.index("gaze").unwrap();
        let gaze = Gaze {
            camera: pool.tasks[gaze_index].frames()[0],
            point: Vector3::from(SCENE_POINT),
        };
        let half_sitting = robot.posture("half_sitting").unwrap().to_vec();
        let mut data = Data::new(&robot.model);
        let contact = forward_kinematics(&robot.model, &mut data, &half_sitting)
            .unwrap()
            .frame_placement(pool.contacts[0].contact.frame);
        let mut s = Setup {
            robot,
            pool,
            gaze,
            gaze_index,
            contact,
            half_sitting,
            targets: Vec::new(),
        };
        let mut ev = Evaluator::new(&s.robot.model, &s.pool);
        let q = s.half_sitting.clone();
        s.update(&mut ev, &q);
        let offset = Vector3::new(0.05, -0.04, 0.03);
        let turn = rpy_to_matrix([0.4, -0.3, 0.5]);
        s.targets = (0..s.pool.tasks.len())
            .map(|i| {
                let mut f = *ev.feature(i);
                for r in 0..f.linear_dim {
                    f.linear[r] += offset[r];
                }
                f.rotation = f.rotation.map(|r| turn * r);
                f
            })
            .collect();
        s
    }

    fn model(&self) -> &Model {
        &self.robot.model
    }

    /// Evaluates the pool at `q`, the Gaze task looking at the scene point.
    fn update(&self, ev: &mut Evaluator, q: &[f64]) {
        let mut ov: Vec<Option<&dyn TaskFunction>> = vec![None; self.pool.tasks.len()];
        ov[self.gaze_index] = Some(&self.gaze);
        ev.update(self.model(), &self.pool, q, &ov).unwrap();
    }

    /// Writes the free-flyer of `q` so that the left sole is at `self.contact`.
    fn place(&self, data: &mut Data, q: &mut [f64]) {
        place_free_flyer(self.model(), &self.pool, data, q, &self.contact).unwrap();
    }

    /// A configuration with every joint within its limits (and `H` inside
    /// them), near half-sitting, its free-flyer placed through the contact.
    fn random_configuration(&self, rng: &mut ChaCha8Rng, data: &mut Data) -> Vec<f64> {
        let m = self.model();
        let mut q = self.half_sitting.clone();
        let limits = m.lower_limit.iter().zip(&m.upper_limit).skip(7);
        for (x, (lo, hi)) in q.iter_mut().skip(7).zip(limits) {
            *x = (*x + rng.random_range(-0.35..0.35)).clamp(lo + 1e-3, hi - 1e-3);
        }
        self.place(data, &mut q);
        q
    }
}

fn rel(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).norm() / a.norm()
}

/// Feature-space difference `s(q₊) ⊖ s(q₋)` for the velocity Jacobian:
/// linear difference, then `log3(R₊ R₋ᵀ)` (world-aligned angular velocity × 2h).
fn feature_difference(plus: &Feature, minus: &Feature) -> Vec<f64> {
    let mut d: Vec<f64> = (0..plus.linear_dim)
        .map(|r| plus.linear[r] - minus.linear[r])
        .collect();
    if let (Some(a), Some(b)) = (plus.rotation, minus.rotation) {
        d.extend_from_slice(log3(&(a * b.transpose())).as_slice());
    }
    d
}

#[test]
fn error_and_velocity_jacobians_match_finite_differences() {
    let s = Setup::new();
    let m = s.model();
    let mut data = Data::new(m);
    let mut ev = Evaluator::new(m, &s.pool);
    let n = ev.n();
    assert_eq!(n, m.nv - 6);
    assert_eq!(n, m.nq - 7);
    let tasks = s.pool.tasks.len();
    let dims: Vec<usize> = s.pool.tasks.iter().map(|t| t.dim).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(20240611);
    let mut worst_err = vec![0.0f64; tasks];
    let mut worst_vel = vec![0.0f64; tasks];
    for c in 0..CONFIGS {
        let q = s.random_configuration(&mut rng, &mut data);
        s.update(&mut ev, &q);
        // exact Jacobians at q
        let mut e = Vec::new();
        let mut jac = Vec::new();
        let mut vel = Vec::new();
        for i in 0..tasks {
            let mut ei = vec![f64::NAN; dims[i]];
            let mut ji = DMatrix::from_element(dims[i], n, f64::NAN);
            ev.error_jacobian(i, &s.targets[i], &mut ei, &mut ji);
            let f = ev.feature(i);
            assert_eq!(f.dim(), dims[i], "task {}", TASKS[i]);
            let mut direct = vec![0.0; dims[i]];
            f.error(&s.targets[i], &mut direct);
            assert_eq!(ei, direct, "task {}: error_jacobian's e", TASKS[i]);
            if f.rotation.is_some() {
                let w = Vector3::from_column_slice(&ei[f.linear_dim..]);
                assert!(
                    w.norm() > 0.1 && w.norm() < 2.5,
                    "task {} config {c}: orientation error {} rad should be non-trivial and far from π",
                    TASKS[i],
                    w.norm()
                );
            }
            if TASKS[i] == "gaze" {
                let cam = forward_kinematics(m, &mut data, &q)
                    .unwrap()
                    .frame_placement(s.gaze.camera);
                let z = (cam.rotation.transpose() * (s.gaze.point - cam.translation)).z;
                assert!(
                    z > 0.2,
                    "config {c}: the scene point is not in front of the camera"
                );
            }
            assert!(ji.iter().all(|x| x.is_finite()), "task {}", TASKS[i]);
            e.push(ei);
            jac.push(ji);
            vel.push(ev.velocity_jacobian(i).clone());
        }
        // central differences over each actuated joint
        let mut fd_err: Vec<DMatrix<f64>> = dims.iter().map(|&d| DMatrix::zeros(d, n)).collect();
        let mut fd_vel = fd_err.clone();
        for k in 0..n {
            let mut side = |sign: f64| -> (Vec<Vec<f64>>, Vec<Feature>) {
                let mut qk = q.clone();
                qk[7 + k] += sign * H;
                s.place(&mut data, &mut qk);
                s.update(&mut ev, &qk);
                let errs = (0..tasks)
                    .map(|i| {
                        let mut ei = vec![0.0; dims[i]];
                        ev.feature(i).error(&s.targets[i], &mut ei);
                        ei
                    })
                    .collect();
                (errs, (0..tasks).map(|i| *ev.feature(i)).collect())
            };
            let (ep, fp) = side(1.0);
            let (em, fm) = side(-1.0);
            for i in 0..tasks {
                let dv = feature_difference(&fp[i], &fm[i]);
                for r in 0..dims[i] {
                    fd_err[i][(r, k)] = (ep[i][r] - em[i][r]) / (2.0 * H);
                    fd_vel[i][(r, k)] = dv[r] / (2.0 * H);
                }
            }
        }
        for i in 0..tasks {
            let re = rel(&jac[i], &fd_err[i]);
            let rv = rel(&vel[i], &fd_vel[i]);
            worst_err[i] = worst_err[i].max(re);
            worst_vel[i] = worst_vel[i].max(rv);
            assert!(
                re <= TOL_FD,
                "task {} config {c}: error Jacobian vs finite differences: relative error {re:.3e} (|J| = {:.3e})\nJ =\n{:.6}\nJ_fd =\n{:.6}",
                TASKS[i],
                jac[i].norm(),
                jac[i],
                fd_err[i]
            );
            assert!(
                rv <= TOL_FD,
                "task {} config {c}: velocity Jacobian vs finite differences: relative error {rv:.3e}",
                TASKS[i]
            );
            let f = ev.feature(i);
            if f.rotation.is_none() {
                let d = rel(&jac[i], &vel[i]);
                assert!(
                    d <= 1e-14,
                    "task {} (position only): velocity Jacobian differs from the error Jacobian by {d:.3e}",
                    TASKS[i]
                );
            } else {
                // with a non-trivial orientation error the two must differ
                assert!(
                    rel(&jac[i], &vel[i]) > 1e-3,
                    "task {}: the error Jacobian ignores the log's Jacobian",
                    TASKS[i]
                );
            }
        }
    }
    for i in 0..tasks {
        eprintln!(
            "{:<12} dim {}  worst relative error over {CONFIGS} configurations: de/dq {:.2e}, velocity {:.2e}",
            TASKS[i], dims[i], worst_err[i], worst_vel[i]
        );
    }
}

#[test]
fn elimination_keeps_the_contact_sole_still() {
    let s = Setup::new();
    let m = s.model();
    let mut data = Data::new(m);
    let mut ev = Evaluator::new(m, &s.pool);
    let n = ev.n();
    let sole = m.frame_id("left_sole").unwrap();
    let mut jc = Matrix6xX::zeros(m.nv);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut worst = 0.0f64;
    for c in 0..CONFIGS {
        let q = s.random_configuration(&mut rng, &mut data);
        s.update(&mut ev, &q);
        let kin = forward_kinematics(m, &mut data, &q).unwrap();
        // the free-flyer placement put the sole where it is at half-sitting
        let p = kin.frame_placement(sole);
        assert!((p.translation - s.contact.translation).norm() < 1e-12);
        assert!(log3(&(p.rotation * s.contact.rotation.transpose())).norm() < 1e-12);
        kin.frame_jacobian(sole, &mut jc);
        let k = ev.elimination();
        assert_eq!(k.shape(), (6, n));
        for _ in 0..4 {
            let qdot = DVector::from_fn(n, |_, _| rng.random_range(-1.0..1.0));
            let base = -(k * &qdot);
            let mut v = DVector::zeros(m.nv);
            v.rows_mut(0, 6).copy_from(&base);
            v.rows_mut(6, n).copy_from(&qdot);
            let sole_velocity = &jc * &v;
            let r = sole_velocity.norm() / (jc.norm() * v.norm());
            worst = worst.max(r);
            assert!(
                r <= 1e-12,
                "config {c}: the left sole moves at {sole_velocity} with v = [-K qdot; qdot] (relative {r:.3e})"
            );
        }
        // and the reduced contact Jacobian J_c S is zero
        let mut full = DMatrix::zeros(6, m.nv);
        full.copy_from(&jc);
        let mut reduced = DMatrix::zeros(6, n);
        revctl::task::contact::reduce_jacobian(&full, k, &mut reduced);
        assert!(
            reduced.norm() <= 1e-12 * jc.norm(),
            "config {c}: J_c S = {reduced}"
        );
    }
    eprintln!("worst |J_c [-K qdot; qdot]| / (|J_c| |v|) = {worst:.2e}");
}
