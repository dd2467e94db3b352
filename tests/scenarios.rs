//! The paper's motions (config/scenarios/, Table I) as the stack-of-tasks
//! generator produces them: every level of the law achieved while it has full
//! rank, every driven task converged and every held task held, the contact
//! sole still, every joint within its limits; of the pairs that the paper
//! builds to look alike, 2a/2b and 3a/3b do, and 4a/4b, 5a/5b differ by the
//! neck that the minimum-norm gaze turns.
//!
//! The nine scenarios are loaded as `revctl simulate` does
//! (client/src/load.rs) and generated once, in order, by the first test that
//! needs them. Run with `--nocapture` to see the numbers.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::Instant;

use nalgebra::Vector3;
use revctl::model::se3::log3;
use revctl::model::{forward_kinematics, Data, Model};
use revctl::robot::Robot;
use revctl::sot::{resolve_targets, simulate, PinvSettings, Scenario, Simulation};
use revctl::task::{Pool, TaskKind};

const NAMES: [&str; 9] = ["1a", "2a", "2b", "3a", "3b", "4a", "4b", "5a", "5b"];

/// `‖J q̇ − ė*‖ / scale` allowed for a level with full rank.
const RESIDUAL: f64 = 1e-8;
/// Final error norm of a driven task, relative to its initial one.
const CONVERGED: f64 = 0.01;
/// An initial error at or below this is a held task ...
const HELD_INITIAL: f64 = 1e-9;
/// ... whose final error must stay at or below this.
const HELD_FINAL: f64 = 1e-6;
/// Contact sole drift allowed (m, rad).
const CONTACT: f64 = 1e-9;
/// `sqrt(Σ‖q_a − q_b‖²) / sqrt(Σ‖q_a − q_a(0)‖²)` below which a pair looks alike.
const ALIKE: f64 = 0.5;

struct Run {
    robot: Robot,
    pool: Pool,
    scenario: Scenario,
    sim: Simulation,
    /// Wall time to load, resolve and simulate (s).
    seconds: f64,
}

fn scenario_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("config/scenarios")
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Loads a scenario file as client/src/load.rs does: its header for the
/// robot and pool (relative to the file, else the shipped ones), the stack
/// against the pool, `final_of` targets resolved relative to the file.
fn load(path: &Path) -> (Robot, Pool, Scenario) {
    let text = read(path);
    let base = path.parent().unwrap().to_path_buf();
    let (robot_path, pool_path) =
        Scenario::paths(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let robot = match robot_path {
        None => Robot::hrp2(),
        Some(r) => {
            let p = base.join(r);
            let t = read(&p);
            if p.extension().is_some_and(|e| e == "toml") {
                let desc = Robot::parse_toml(&t).unwrap();
                let urdf = read(&p.parent().unwrap().join(&desc.urdf));
                Robot::from_toml_and_urdf(&t, &urdf).unwrap()
            } else {
                Robot::from_urdf(&t, true).unwrap()
            }
        }
    };
    let pool = match pool_path {
        None => Pool::humanoid(&robot.model).unwrap(),
        Some(p) => Pool::from_toml(&read(&base.join(p)), &robot.model).unwrap(),
    };
    let mut scenario =
        Scenario::from_toml(&text, &pool).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = |rel: &str| -> Result<String, String> {
        std::fs::read_to_string(base.join(rel))
            .map_err(|e| format!("cannot read {}: {e}", base.join(rel).display()))
    };
    resolve_targets(&robot, &pool, &mut scenario, &mut reader)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    (robot, pool, scenario)
}

fn generate(name: &str) -> Run {
    let started = Instant::now();
    let path = scenario_dir().join(format!("{name}.toml"));
    let (robot, pool, scenario) = load(&path);
    assert_eq!(scenario.header.name, name, "{}", path.display());
    let q0 = robot.posture(&scenario.header.posture).unwrap().to_vec();
    let sim = simulate(
        &robot.model,
        &pool,
        &scenario,
        &q0,
        scenario.header.duration,
        PinvSettings::default(),
    )
    .unwrap_or_else(|e| panic!("{name}: {e}"));
    Run {
        robot,
        pool,
        scenario,
        sim,
        seconds: started.elapsed().as_secs_f64(),
    }
}

/// All nine, generated once, one after the other; and the total wall time.
fn runs() -> &'static (Vec<Run>, f64) {
    static RUNS: OnceLock<(Vec<Run>, f64)> = OnceLock::new();
    RUNS.get_or_init(|| {
        let started = Instant::now();
        let runs: Vec<Run> = NAMES.iter().map(|n| generate(n)).collect();
        (runs, started.elapsed().as_secs_f64())
    })
}

fn run(name: &str) -> &'static Run {
    &runs().0[NAMES.iter().position(|n| *n == name).unwrap()]
}

fn frame_position(model: &Model, data: &mut Data, q: &[f64], frame: &str) -> Vector3<f64> {
    let id = model.frame_id(frame).unwrap();
    forward_kinematics(model, data, q)
        .unwrap()
        .frame_placement(id)
        .translation
}

// ---------------------------------------------------------------- checks

fn check_residuals(name: &str) {
    let r = run(name);
    assert_eq!(r.sim.reports.len() + 1, r.sim.q.len());
    let mut deficient = vec![0usize; r.scenario.stack.len()];
    let mut worst = vec![0.0f64; r.scenario.stack.len()];
    for (step, reports) in r.sim.reports.iter().enumerate() {
        for (k, (rep, e)) in reports.iter().zip(&r.scenario.stack).enumerate() {
            let dim = r.pool.tasks[e.task].dim;
            if rep.rank < dim {
                deficient[k] += 1;
                continue;
            }
            assert_eq!(rep.rank, dim);
            assert!(
                rep.residual <= RESIDUAL * rep.scale,
                "{name}: step {step} (t = {:.3} s), level {} '{}': |J qdot - e*| = {:.3e}, scale {:.3e}, relative {:.3e} > {RESIDUAL:e}",
                r.sim.times[step],
                k + 1,
                e.name,
                rep.residual,
                rep.scale,
                rep.residual / rep.scale
            );
            if rep.scale > 0.0 {
                worst[k] = worst[k].max(rep.residual / rep.scale);
            }
        }
    }
    for (k, e) in r.scenario.stack.iter().enumerate() {
        eprintln!(
            "{name}: level {} {:<12} worst residual/scale {:.1e}, rank-deficient steps {}/{}",
            k + 1,
            e.name,
            worst[k],
            deficient[k],
            r.sim.reports.len()
        );
    }
}

fn check_convergence(name: &str) {
    let r = run(name);
    let mut failures = Vec::new();
    for (k, e) in r.scenario.stack.iter().enumerate() {
        let (e0, e1) = r.sim.error_norms[k];
        eprintln!(
            "{name}: {:<12} gain {:<4} |e| {e0:.3e} -> {e1:.3e} (ratio {:.2e})",
            e.name,
            e.gain,
            if e0 > 0.0 { e1 / e0 } else { 0.0 }
        );
        if e0 > HELD_INITIAL {
            if e1.is_nan() || e1 >= CONVERGED * e0 {
                failures.push(format!(
                    "'{}' (gain {}): final error {e1:.3e} is {:.2}% of the initial {e0:.3e} (want < {}%)",
                    e.name,
                    e.gain,
                    100.0 * e1 / e0,
                    100.0 * CONVERGED
                ));
            }
        } else if e1.is_nan() || e1 > HELD_FINAL {
            failures.push(format!(
                "held '{}': final error {e1:.3e} > {HELD_FINAL:e}",
                e.name
            ));
        }
    }
    assert!(failures.is_empty(), "{name}: {}", failures.join("; "));
}

fn check_contact(name: &str) {
    let r = run(name);
    let model = &r.robot.model;
    let sole = model.frame_id("left_sole").unwrap();
    let mut data = Data::new(model);
    let start = forward_kinematics(model, &mut data, &r.sim.q[0])
        .unwrap()
        .frame_placement(sole);
    if let Some(c) = &r.sim.contact_placement {
        assert!((c.translation - start.translation).norm() <= CONTACT);
    }
    let (mut dp, mut dr) = (0.0f64, 0.0f64);
    for (q, t) in r.sim.q.iter().zip(&r.sim.times) {
        let m = forward_kinematics(model, &mut data, q)
            .unwrap()
            .frame_placement(sole);
        let p = (m.translation - start.translation).norm();
        let a = log3(&(m.rotation * start.rotation.transpose())).norm();
        assert!(
            p <= CONTACT && a <= CONTACT,
            "{name}: at t = {t:.3} s the left sole moved {p:.3e} m, {a:.3e} rad"
        );
        dp = dp.max(p);
        dr = dr.max(a);
    }
    eprintln!("{name}: left sole drift at most {dp:.1e} m, {dr:.1e} rad");
}

fn check_limits(name: &str) {
    let r = run(name);
    let model = &r.robot.model;
    let first = model.actuated_idx_q();
    let mut violations: Vec<String> = Vec::new();
    for j in first..model.nq {
        let (lo, hi) = (model.lower_limit[j], model.upper_limit[j]);
        let (mut worst, mut at) = (0.0f64, 0.0);
        for (q, t) in r.sim.q.iter().zip(&r.sim.times) {
            let out = (lo - q[j]).max(q[j] - hi);
            if out > worst {
                (worst, at) = (out, *t);
            }
        }
        if worst > 0.0 {
            let start = r.sim.q[0][j];
            violations.push(format!(
                "{} leaves [{lo}, {hi}] by {worst:.4} rad (worst at t = {at:.3} s; start {start:.4})",
                model.coordinate_names[j]
            ));
        }
    }
    assert!(violations.is_empty(), "{name}: {}", violations.join("; "));
}

mod residuals {
    #[test]
    fn s1a() {
        super::check_residuals("1a")
    }
    #[test]
    fn s2a() {
        super::check_residuals("2a")
    }
    #[test]
    fn s2b() {
        super::check_residuals("2b")
    }
    #[test]
    fn s3a() {
        super::check_residuals("3a")
    }
    #[test]
    fn s3b() {
        super::check_residuals("3b")
    }
    #[test]
    fn s4a() {
        super::check_residuals("4a")
    }
    #[test]
    fn s4b() {
        super::check_residuals("4b")
    }
    #[test]
    fn s5a() {
        super::check_residuals("5a")
    }
    #[test]
    fn s5b() {
        super::check_residuals("5b")
    }
}

mod convergence {
    #[test]
    fn s1a() {
        super::check_convergence("1a")
    }
    #[test]
    fn s2a() {
        super::check_convergence("2a")
    }
    #[test]
    fn s2b() {
        super::check_convergence("2b")
    }
    #[test]
    fn s3a() {
        super::check_convergence("3a")
    }
    #[test]
    fn s3b() {
        super::check_convergence("3b")
    }
    #[test]
    fn s4a() {
        super::check_convergence("4a")
    }
    #[test]
    fn s4b() {
        super::check_convergence("4b")
    }
    #[test]
    fn s5a() {
        super::check_convergence("5a")
    }
    #[test]
    fn s5b() {
        super::check_convergence("5b")
    }
}

mod contact_sole_still {
    #[test]
    fn s1a() {
        super::check_contact("1a")
    }
    #[test]
    fn s2a() {
        super::check_contact("2a")
    }
    #[test]
    fn s2b() {
        super::check_contact("2b")
    }
    #[test]
    fn s3a() {
        super::check_contact("3a")
    }
    #[test]
    fn s3b() {
        super::check_contact("3b")
    }
    #[test]
    fn s4a() {
        super::check_contact("4a")
    }
    #[test]
    fn s4b() {
        super::check_contact("4b")
    }
    #[test]
    fn s5a() {
        super::check_contact("5a")
    }
    #[test]
    fn s5b() {
        super::check_contact("5b")
    }
}

mod joint_limits {
    #[test]
    fn s1a() {
        super::check_limits("1a")
    }
    #[test]
    fn s2a() {
        super::check_limits("2a")
    }
    #[test]
    fn s2b() {
        super::check_limits("2b")
    }
    #[test]
    fn s3a() {
        super::check_limits("3a")
    }
    #[test]
    fn s3b() {
        super::check_limits("3b")
    }
    #[test]
    fn s4a() {
        super::check_limits("4a")
    }
    #[test]
    fn s4b() {
        super::check_limits("4b")
    }
    #[test]
    fn s5a() {
        super::check_limits("5a")
    }
    #[test]
    fn s5b() {
        super::check_limits("5b")
    }
}

// ---------------------------------------------------------------- pairs

/// How alike two motions are.
struct Likeness {
    /// `sqrt(Σ‖q_a − q_b‖²) / sqrt(Σ‖q_a − q_a(0)‖²)` over the actuated joints.
    relative: f64,
    /// The share of `Σ‖q_a − q_b‖²` in the joints whose names start with
    /// `HEAD` (the neck).
    neck_share: f64,
}

/// Prints how alike two motions are: the relative joint-space distance
/// between their trajectories, and where it comes from.
fn compare(a: &str, b: &str) -> Likeness {
    let (ra, rb) = (run(a), run(b));
    let model = &ra.robot.model;
    assert_eq!(model.nq, rb.robot.model.nq);
    assert_eq!(
        ra.sim.q.len(),
        rb.sim.q.len(),
        "{a} and {b} have different sample counts"
    );
    let first = model.actuated_idx_q();
    let (qa_end, qb_end) = (ra.sim.q.last().unwrap(), rb.sim.q.last().unwrap());
    let (mut max_joint, mut joint) = (0.0f64, first);
    for j in first..model.nq {
        let d = (qa_end[j] - qb_end[j]).abs();
        if d > max_joint {
            (max_joint, joint) = (d, j);
        }
    }
    let mut data = Data::new(model);
    let mut frames = String::new();
    for f in ["left_hand", "right_hand", "head"] {
        let pa = frame_position(model, &mut data, qa_end, f);
        let pb = frame_position(model, &mut data, qb_end, f);
        frames += &format!("  {f} {:.4} m", (pa - pb).norm());
    }
    let qa0 = &ra.sim.q[0];
    let (mut between, mut motion) = (0.0, 0.0);
    for (qa, qb) in ra.sim.q.iter().zip(&rb.sim.q) {
        for j in first..model.nq {
            between += (qa[j] - qb[j]).powi(2);
            motion += (qa[j] - qa0[j]).powi(2);
        }
    }
    let relative = between.sqrt() / motion.sqrt();
    // where the distance comes from, by limb
    let mut groups = String::new();
    let mut neck_share = 0.0;
    for g in ["RLEG", "LLEG", "CHEST", "HEAD", "RARM", "LARM"] {
        let mut d = 0.0;
        for (qa, qb) in ra.sim.q.iter().zip(&rb.sim.q) {
            for j in first..model.nq {
                if model.coordinate_names[j].starts_with(g) {
                    d += (qa[j] - qb[j]).powi(2);
                }
            }
        }
        let share = d / between.max(f64::MIN_POSITIVE);
        if g == "HEAD" {
            neck_share = share;
        }
        groups += &format!(" {g} {:.0}%", 100.0 * share);
    }
    eprintln!(
        "pair {a}/{b}: final posture: max |q_a - q_b| {max_joint:.4} rad ({}); position differences:{frames}; trajectory distance / motion {relative:.3} (share of the distance²:{groups})",
        model.coordinate_names[joint]
    );
    assert!(motion > 0.0, "{a} does not move");
    Likeness {
        relative,
        neck_share,
    }
}

fn check_pair(a: &str, b: &str) {
    let relative = compare(a, b).relative;
    assert!(
        relative < ALIKE,
        "{a} and {b} should look alike: trajectory distance / motion = {relative:.3} (want < {ALIKE})"
    );
}

#[test]
fn pair_2a_2b_look_alike() {
    check_pair("2a", "2b")
}

#[test]
fn pair_3a_3b_look_alike() {
    check_pair("3a", "3b")
}

/// 4a and 5a look at a point with the minimum-norm solution of the gaze
/// task, which turns the neck; no task of 4b or 5b moves the neck. So these
/// pairs are not alike, and what tells them apart is the neck: should a
/// change make them alike, or move their difference elsewhere, this fails
/// (distance/motion 0.90 and 0.85 today, 59 % and 69 % of it in the neck).
#[test]
fn pairs_4_and_5_differ_by_the_neck_the_gaze_turns() {
    for (a, b) in [("4a", "4b"), ("5a", "5b")] {
        let l = compare(a, b);
        assert!(
            l.relative >= ALIKE,
            "{a}/{b} now look alike: distance/motion {:.3} < {ALIKE} (update the pair tests and docs/algorithm.md)",
            l.relative
        );
        assert!(
            l.neck_share > 0.5,
            "{a}/{b}: only {:.0} % of the distance is in the neck joints (want > 50 %)",
            100.0 * l.neck_share
        );
    }
}

#[test]
fn in_2a_balance_moves_the_left_hand() {
    let r = run("2a");
    assert!(
        r.scenario.stack.iter().all(|e| {
            let t = &r.pool.tasks[e.task];
            !t.name.starts_with("left_") && t.kind != TaskKind::Gaze && t.kind != TaskKind::Head
        }),
        "2a's stack drives the left hand"
    );
    let model = &r.robot.model;
    let mut data = Data::new(model);
    let start = frame_position(model, &mut data, &r.sim.q[0], "left_hand");
    let max = r
        .sim
        .q
        .iter()
        .map(|q| (frame_position(model, &mut data, q, "left_hand") - start).norm())
        .fold(0.0, f64::max);
    let end =
        (frame_position(model, &mut data, r.sim.q.last().unwrap(), "left_hand") - start).norm();
    eprintln!("2a: the left hand moves {end:.4} m (at most {max:.4} m) though no task drives it");
    assert!(
        end > 0.1,
        "2a: the left hand ends only {end:.4} m from its start (want > 0.1 m)"
    );
}

/// Each scenario gives `duration / dt + 1` samples, and all nine are
/// generated (loaded, `final_of` resolved, simulated) in well under the
/// bound: about 0.5 s in a release build; the bound is 20 times that (a
/// debug build, 20 times slower again, gets 20 times more).
#[test]
fn all_nine_are_generated_in_bounded_time() {
    let (runs, total) = runs();
    for (name, r) in NAMES.iter().zip(runs) {
        eprintln!(
            "{name}: {} samples, generated (load, resolve final_of, simulate) in {:.1} ms",
            r.sim.q.len(),
            r.seconds * 1e3
        );
        let steps = (r.scenario.header.duration / r.scenario.header.dt).round() as usize;
        assert_eq!(r.sim.q.len(), steps + 1, "{name}: samples");
    }
    eprintln!(
        "all 9 scenarios generated in {:.1} ms wall time",
        total * 1e3
    );
    let bound = if cfg!(debug_assertions) { 200.0 } else { 10.0 };
    assert!(
        *total < bound,
        "generating the nine took {total:.1} s (bound {bound} s)"
    );
}
