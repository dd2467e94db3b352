//! Generator sequences (src/sot/sequence.rs): a stack that changes at phase
//! times. The shipped `config/scenarios/seq_reach_release.toml` simulates
//! with every active task following its behaviour in every phase, the
//! contact sole still and the joints in their limits; a task added later is
//! held or offset from its value when added; after the release the right
//! hand is no longer driven; a one-phase sequence is the scenario it copies;
//! bad sequences are refused naming the phase and the field.
//!
//! Run with `--nocapture` to see the numbers.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use nalgebra::{DVector, Vector3};
use revctl::model::se3::log3;
use revctl::model::{forward_kinematics, Data};
use revctl::robot::Robot;
use revctl::sot::{
    feature_at, is_sequence, resolve_sequence_targets, simulate, simulate_sequence, PinvSettings,
    Scenario, Sequence, SequenceError, SequenceSimulation, SimError,
};
use revctl::task::{Evaluator, Pool};

/// `‖J q̇ − ė*‖ / scale` allowed for a level with full rank.
const RESIDUAL: f64 = 1e-8;
/// Contact sole drift allowed (m, rad).
const CONTACT: f64 = 1e-9;

const SHIPPED: &str = "seq_reach_release";

struct Run {
    robot: Robot,
    pool: Pool,
    sequence: Sequence,
    sim: SequenceSimulation,
}

fn scenario_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("config/scenarios")
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Loads a sequence file as `revctl simulate` would: the header for robot
/// and pool (the shipped ones here), entries against the pool, `final_of`
/// targets resolved relative to the file.
fn load(path: &Path) -> (Robot, Pool, Sequence) {
    let text = read(path);
    assert!(is_sequence(&text), "{}: not a sequence", path.display());
    let (robot_path, pool_path) =
        Sequence::paths(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(robot_path.is_none() && pool_path.is_none());
    let robot = Robot::hrp2();
    let pool = Pool::humanoid(&robot.model).unwrap();
    let mut sequence =
        Sequence::from_toml(&text, &pool).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let base = path.parent().unwrap().to_path_buf();
    let mut reader = |rel: &str| -> Result<String, String> {
        std::fs::read_to_string(base.join(rel)).map_err(|e| e.to_string())
    };
    resolve_sequence_targets(&robot, &pool, &mut sequence, &mut reader)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    (robot, pool, sequence)
}

fn shipped() -> &'static Run {
    static RUN: OnceLock<Run> = OnceLock::new();
    RUN.get_or_init(|| {
        let (robot, pool, sequence) = load(&scenario_dir().join(format!("{SHIPPED}.toml")));
        assert_eq!(sequence.header.name, SHIPPED);
        let q0 = robot.posture(&sequence.header.posture).unwrap().to_vec();
        let sim = simulate_sequence(&robot.model, &pool, &sequence, &q0, PinvSettings::default())
            .unwrap_or_else(|e| panic!("{SHIPPED}: {e}"));
        Run {
            robot,
            pool,
            sequence,
            sim,
        }
    })
}

fn names(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

// ------------------------------------------------------------ the shipped one

#[test]
fn the_stack_changes_at_the_phase_times() {
    let r = shipped();
    let sim = &r.sim;
    assert_eq!(
        sim.phases,
        vec![
            (0.0, names(&["twofeet", "com", "right_grab"])),
            (2.0, names(&["twofeet", "com", "right_grab", "left_grab"])),
            (4.0, names(&["twofeet", "com", "left_grab"])),
        ]
    );
    assert_eq!(sim.phases, r.sequence.stacks().unwrap());
    assert_eq!(sim.times.len(), 1201);
    assert_eq!(sim.q.len(), sim.times.len());
    assert_eq!(sim.qdot.len(), sim.times.len());
    assert_eq!(sim.reports.len() + 1, sim.times.len());
    assert!((sim.times.last().unwrap() - 6.0).abs() < 1e-12);
    assert_eq!(sim.phase_steps, vec![0, 400, 800]);
    for (k, &s) in sim.phase_steps.iter().enumerate() {
        assert!((sim.times[s] - sim.phases[k].0).abs() < 1e-12);
    }
    for (step, reports) in sim.reports.iter().enumerate() {
        let k = sim.phase_of(step);
        assert_eq!(
            reports.len(),
            sim.phases[k].1.len(),
            "step {step} (t = {:.3} s): {} levels, the stack of phase {} has {}",
            sim.times[step],
            reports.len(),
            k + 1,
            sim.phases[k].1.len()
        );
    }
    let spans: Vec<(&str, f64, Option<f64>)> = sim
        .spans
        .iter()
        .map(|s| (s.name.as_str(), s.added, s.removed))
        .collect();
    assert_eq!(
        spans,
        vec![
            ("twofeet", 0.0, None),
            ("com", 0.0, None),
            ("right_grab", 0.0, Some(4.0)),
            ("left_grab", 2.0, None),
        ]
    );
}

#[test]
fn every_active_task_follows_its_behaviour_in_every_phase() {
    let r = shipped();
    let sim = &r.sim;
    let mut worst = vec![vec![0.0f64; 4]; sim.phases.len()];
    let mut deficient = 0;
    for (step, reports) in sim.reports.iter().enumerate() {
        let k = sim.phase_of(step);
        for (level, (rep, name)) in reports.iter().zip(&sim.phases[k].1).enumerate() {
            let dim = r.pool.task(name).unwrap().dim;
            if rep.rank < dim {
                deficient += 1;
                continue;
            }
            assert!(
                rep.residual <= RESIDUAL * rep.scale,
                "step {step} (t = {:.3} s), phase {}, level {} '{name}': residual {:.3e}, scale {:.3e}",
                sim.times[step],
                k + 1,
                level + 1,
                rep.residual,
                rep.scale
            );
            if rep.scale > 0.0 {
                worst[k][level] = worst[k][level].max(rep.residual / rep.scale);
            }
        }
    }
    assert_eq!(deficient, 0, "rank-deficient levels in a feasible stack");
    for (k, (t, stack)) in sim.phases.iter().enumerate() {
        eprintln!(
            "phase {} from {t} s: {}",
            k + 1,
            stack
                .iter()
                .zip(&worst[k])
                .map(|(n, w)| format!("{n} {w:.1e}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    // Driven tasks converge (exp(−λ·2 s) = 1.8% at λ = 2 would be the bound
    // over 2 s; the right hand has 4 s, the left 4 s), held ones stay held.
    for s in &sim.spans {
        let (e0, e1) = s.error_norms;
        eprintln!(
            "{:<10} added {} s, removed {:?}: |e| {e0:.3e} -> {e1:.3e}",
            s.name, s.added, s.removed
        );
        match s.name.as_str() {
            "twofeet" | "com" => {
                assert!(e0 <= 1e-12, "{}: held, yet initial error {e0:.3e}", s.name);
                assert!(e1 <= 1e-6, "{}: held, final error {e1:.3e}", s.name);
            }
            _ => {
                assert!(e0 > 0.1, "{}: initial error {e0:.3e}", s.name);
                assert!(e1 <= 0.01 * e0, "{}: {e0:.3e} -> {e1:.3e}", s.name);
            }
        }
    }
}

#[test]
fn targets_are_taken_when_the_task_is_added() {
    let r = shipped();
    let sim = &r.sim;
    let model = &r.robot.model;
    let left = r.pool.index("left_grab").unwrap();
    let span = sim.spans.iter().find(|s| s.name == "left_grab").unwrap();
    let at2 = feature_at(model, &r.pool, &sim.q[400], left, None).unwrap();
    let at0 = feature_at(model, &r.pool, &sim.q[0], left, None).unwrap();
    let want = at2.linear + Vector3::new(-0.15, 0.10, 0.05);
    assert!(
        (span.target.linear - want).norm() <= 1e-12,
        "left_grab target {:?}, want its 2 s position + offset {:?}",
        span.target.linear,
        want
    );
    // The balance moved the left hand in the first phase (as in 2a), so the
    // value at 2 s is not the one at 0.
    assert!(
        (at2.linear - at0.linear).norm() > 0.01,
        "the left hand did not move before 2 s"
    );
    let com = r.pool.index("com").unwrap();
    let c0 = feature_at(model, &r.pool, &sim.q[0], com, None).unwrap();
    let span = sim.spans.iter().find(|s| s.name == "com").unwrap();
    assert!((span.target.linear - c0.linear).norm() <= 1e-12);
}

#[test]
fn the_contact_sole_does_not_move() {
    let r = shipped();
    let model = &r.robot.model;
    let sole = model.frame_id("left_sole").unwrap();
    let mut data = Data::new(model);
    let start = forward_kinematics(model, &mut data, &r.sim.q[0])
        .unwrap()
        .frame_placement(sole);
    let c = r.sim.contact_placement.as_ref().unwrap();
    assert!((c.translation - start.translation).norm() <= CONTACT);
    let (mut dp, mut dr) = (0.0f64, 0.0f64);
    for (q, t) in r.sim.q.iter().zip(&r.sim.times) {
        let m = forward_kinematics(model, &mut data, q)
            .unwrap()
            .frame_placement(sole);
        let p = (m.translation - start.translation).norm();
        let a = log3(&(m.rotation * start.rotation.transpose())).norm();
        assert!(
            p <= CONTACT && a <= CONTACT,
            "at t = {t:.3} s the left sole moved {p:.3e} m, {a:.3e} rad"
        );
        dp = dp.max(p);
        dr = dr.max(a);
    }
    eprintln!("left sole drift at most {dp:.1e} m, {dr:.1e} rad");
}

#[test]
fn no_joint_leaves_its_limits() {
    let r = shipped();
    let model = &r.robot.model;
    let first = model.actuated_idx_q();
    let mut violations = Vec::new();
    let mut margin = f64::INFINITY;
    for j in first..model.nq {
        let (lo, hi) = (model.lower_limit[j], model.upper_limit[j]);
        for (q, t) in r.sim.q.iter().zip(&r.sim.times) {
            margin = margin.min((q[j] - lo).min(hi - q[j]));
            if q[j] < lo || q[j] > hi {
                violations.push(format!(
                    "{} = {:.4} outside [{lo}, {hi}] at t = {t:.3} s",
                    model.coordinate_names[j], q[j]
                ));
                break;
            }
        }
    }
    assert!(violations.is_empty(), "{}", violations.join("; "));
    eprintln!("smallest joint-limit margin {margin:.3} rad");
}

/// After the release the right hand is no longer driven: the stack has no
/// right_grab, and the hand's velocity is no longer `−λ (p − p*)` towards
/// the old target (before 4 s it is, to the law's precision).
#[test]
fn after_the_release_the_right_hand_is_not_driven() {
    let r = shipped();
    let sim = &r.sim;
    for (t, stack) in &sim.phases {
        assert_eq!(
            stack.iter().any(|n| n == "right_grab"),
            *t < 4.0,
            "at {t} s: {stack:?}"
        );
    }
    let right = r.pool.index("right_grab").unwrap();
    let span = sim.spans.iter().find(|s| s.name == "right_grab").unwrap();
    let target = span.target.linear;
    let mut ev = Evaluator::new(&r.robot.model, &r.pool);
    // |ṗ + λ (p − p*)| / |λ (p − p*)| over a driven and a released stretch.
    let mut mismatch = |step: usize| {
        ev.update(&r.robot.model, &r.pool, &sim.q[step], &[])
            .unwrap();
        let p = ev.feature(right).linear;
        let v = ev.velocity_jacobian(right) * DVector::from_column_slice(&sim.qdot[step]);
        let want = -span.gain * (p - target);
        (Vector3::new(v[0], v[1], v[2]) - want).norm() / want.norm()
    };
    let driven = (700..800).map(&mut mismatch).fold(0.0f64, f64::max);
    let released: Vec<f64> = (800..1200).map(&mut mismatch).collect();
    let least = released.iter().cloned().fold(f64::INFINITY, f64::min);
    eprintln!(
        "right hand |v + λe|/|λe|: at most {driven:.1e} over 3.5–4 s (driven), at least {least:.2} over 4–6 s (released)"
    );
    assert!(driven <= 1e-6, "the right hand was not driven before 4 s");
    assert!(
        least >= 0.5,
        "after the release the right hand still moves as if driven (mismatch {least:.2e})"
    );
    // and its error does not keep decaying like exp(−2 t)
    let err = |step: usize| {
        let f = feature_at(&r.robot.model, &r.pool, &sim.q[step], right, None).unwrap();
        (f.linear - target).norm()
    };
    let (e4, e6) = (err(800), err(1200));
    eprintln!(
        "right hand error {e4:.2e} m at 4 s, {e6:.2e} m at 6 s (driven: ×{:.3})",
        (-4.0f64).exp()
    );
    assert!(
        e6 > 0.5 * e4,
        "the right hand error kept decaying: {e4:.3e} -> {e6:.3e}"
    );
}

// ------------------------------------------------------------ consistency

/// A one-phase sequence is the scenario it copies, sample for sample; and
/// the shipped sequence's first phase is motion 2a.
#[test]
fn a_one_phase_sequence_is_its_scenario() {
    let robot = Robot::hrp2();
    let pool = Pool::humanoid(&robot.model).unwrap();
    let scenario = Scenario::from_toml(&read(&scenario_dir().join("2a.toml")), &pool).unwrap();
    let q0 = robot.posture("half_sitting").unwrap().to_vec();
    let a = simulate(
        &robot.model,
        &pool,
        &scenario,
        &q0,
        1.0,
        PinvSettings::default(),
    )
    .unwrap();
    let text = r#"
name = "one"
duration = 1.0
[[phase]]
at = 0
add = [
    { task = "twofeet", gain = 3.0 },
    { task = "com", gain = 3.0 },
    { task = "right_grab", gain = 2.0, target = [0.45, -0.35, 0.55] },
]
"#;
    let seq = Sequence::from_toml(text, &pool).unwrap();
    let b = simulate_sequence(&robot.model, &pool, &seq, &q0, PinvSettings::default()).unwrap();
    assert_eq!(a.q.len(), b.q.len());
    let worst =
        a.q.iter()
            .zip(&b.q)
            .flat_map(|(x, y)| x.iter().zip(y).map(|(u, v)| (u - v).abs()))
            .fold(0.0f64, f64::max);
    assert!(
        worst <= 1e-12,
        "one-phase sequence differs from 2a by {worst:.3e}"
    );
    let r = shipped();
    let worst =
        a.q.iter()
            .zip(&r.sim.q)
            .flat_map(|(x, y)| x.iter().zip(y).map(|(u, v)| (u - v).abs()))
            .fold(0.0f64, f64::max);
    assert!(
        worst <= 1e-12,
        "the shipped sequence's first second differs from 2a by {worst:.3e}"
    );
}

/// A held task added later holds the value it has then; removing and
/// re-adding a task in one phase re-targets it (at the bottom of the stack).
#[test]
fn held_late_tasks_and_re_adding() {
    let robot = Robot::hrp2();
    let pool = Pool::humanoid(&robot.model).unwrap();
    let text = r#"
name = "late"
duration = 1.0
[[phase]]
at = 0
add = [
    { task = "twofeet" },
    { task = "com", gain = 3.0 },
    { task = "right_grab", target = [0.25, -0.50, 0.60] },
]
[[phase]]
at = 0.5
add = [{ task = "chest", target = "hold" }]
[[phase]]
at = 0.75
remove = ["com"]
add = [{ task = "com", target = { offset = [0.0, 0.0, -0.01] } }]
"#;
    let seq = Sequence::from_toml(text, &pool).unwrap();
    let q0 = robot.posture("half_sitting").unwrap().to_vec();
    let sim = simulate_sequence(&robot.model, &pool, &seq, &q0, PinvSettings::default()).unwrap();
    assert_eq!(
        sim.phases[2],
        (0.75, names(&["twofeet", "right_grab", "chest", "com"]))
    );
    let chest = pool.index("chest").unwrap();
    let span = sim.spans.iter().find(|s| s.name == "chest").unwrap();
    let at = feature_at(&robot.model, &pool, &sim.q[100], chest, None).unwrap();
    let start = feature_at(&robot.model, &pool, &sim.q[0], chest, None).unwrap();
    let (r, r_at, r_0) = (
        span.target.rotation.unwrap(),
        at.rotation.unwrap(),
        start.rotation.unwrap(),
    );
    assert!(log3(&(r * r_at.transpose())).norm() <= 1e-12);
    assert!(
        log3(&(r * r_0.transpose())).norm() > 1e-4,
        "the chest did not turn before 0.5 s: the test shows nothing"
    );
    assert!(span.error_norms.0 <= 1e-12 && span.error_norms.1 <= 1e-6);
    let com = pool.index("com").unwrap();
    let spans: Vec<_> = sim.spans.iter().filter(|s| s.name == "com").collect();
    assert_eq!(spans.len(), 2);
    assert_eq!(spans[0].removed, Some(0.75));
    let c = feature_at(&robot.model, &pool, &sim.q[150], com, None).unwrap();
    assert!((spans[1].target.linear - (c.linear + Vector3::new(0.0, 0.0, -0.01))).norm() <= 1e-12);
    for (step, reports) in sim.reports.iter().enumerate() {
        for rep in reports {
            assert!(rep.residual <= RESIDUAL * rep.scale, "step {step}");
        }
    }
}

#[test]
fn is_sequence_tells_the_shipped_files_apart() {
    let mut seen = 0;
    for entry in std::fs::read_dir(scenario_dir()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        assert_eq!(
            is_sequence(&read(&path)),
            name.contains("seq"),
            "{name}: sequences (and only they) have 'seq' in their name"
        );
        seen += 1;
    }
    assert!(seen >= 10);
    assert!(
        is_sequence("name = x\n[[phase]]\nat = 0\n"),
        "malformed, yet with a phase"
    );
    assert!(!is_sequence("name = \"x\"\n[[stack]]\ntask = \"com\"\n"));
}

// ------------------------------------------------------------ bad sequences

const HEAD: &str = "name = \"bad\"\nduration = 2.0\n";
const PHASE0: &str =
    "[[phase]]\nat = 0.0\nadd = [{ task = \"twofeet\" }, { task = \"right_grab\", target = [0.45, -0.35, 0.55] }]\n";

fn refused(body: &str) -> SequenceError {
    let robot = Robot::hrp2();
    let pool = Pool::humanoid(&robot.model).unwrap();
    let text = format!("{HEAD}{body}");
    Sequence::from_toml(&text, &pool).expect_err("the sequence must be refused")
}

fn assert_phase(e: &SequenceError, phase: usize, field: &str, words: &[&str]) {
    let message = e.to_string();
    match e {
        SequenceError::Phase {
            phase: p, field: f, ..
        }
        | SequenceError::Entry {
            phase: p, field: f, ..
        } => {
            assert_eq!((*p, *f), (phase, field), "{message}");
        }
        other => panic!("expected a phase error, got {other:?}"),
    }
    assert!(message.contains(&format!("phase {phase}")), "{message}");
    assert!(message.contains(&format!("'{field}'")), "{message}");
    for w in words {
        assert!(message.contains(w), "'{message}' does not mention {w}");
    }
    assert!(!message.contains('\n'), "'{message}' is not one line");
    eprintln!("{message}");
}

#[test]
fn first_phase_not_at_zero() {
    let e = refused("[[phase]]\nat = 0.5\nadd = [{ task = \"twofeet\" }]\n");
    assert_phase(&e, 1, "at", &["first phase", "0.5"]);
}

#[test]
fn phase_times_not_increasing() {
    let e = refused(&format!(
        "{PHASE0}[[phase]]\nat = 1.0\nremove = [\"right_grab\"]\n[[phase]]\nat = 1.0\nadd = [{{ task = \"com\" }}]\n"
    ));
    assert_phase(&e, 3, "at", &["phase 2", "increase"]);
    let e = refused(&format!(
        "{PHASE0}[[phase]]\nat = 1.0\nremove = [\"right_grab\"]\n[[phase]]\nat = 0.5\nadd = [{{ task = \"com\" }}]\n"
    ));
    assert_phase(&e, 3, "at", &["0.5"]);
}

#[test]
fn phase_after_the_end() {
    let e = refused(&format!(
        "{PHASE0}[[phase]]\nat = 2.5\nremove = [\"right_grab\"]\n"
    ));
    assert_phase(&e, 2, "at", &["duration 2"]);
}

#[test]
fn removing_a_task_not_active() {
    let e = refused(&format!(
        "{PHASE0}[[phase]]\nat = 1.0\nremove = [\"left_grab\"]\n"
    ));
    assert_phase(
        &e,
        2,
        "remove",
        &["'left_grab'", "not active", "twofeet, right_grab"],
    );
    let e = refused(&format!(
        "{PHASE0}[[phase]]\nat = 1.0\nremove = [\"left_kick\"]\n"
    ));
    assert_phase(&e, 2, "remove", &["'left_kick'", "pool"]);
    let e = refused(&format!(
        "{PHASE0}[[phase]]\nat = 0.5\nremove = [\"right_grab\"]\n[[phase]]\nat = 1.0\nremove = [\"right_grab\"]\n"
    ));
    assert_phase(&e, 3, "remove", &["'right_grab'", "not active"]);
}

#[test]
fn adding_a_task_twice() {
    let e = refused(&format!(
        "{PHASE0}[[phase]]\nat = 1.0\nadd = [{{ task = \"right_grab\", target = [0.3, -0.3, 0.6] }}]\n"
    ));
    assert_phase(
        &e,
        2,
        "task",
        &["'right_grab'", "already active", "phase 1"],
    );
    let e = refused(
        "[[phase]]\nat = 0.0\nadd = [{ task = \"com\" }, { task = \"twofeet\" }, { task = \"com\" }]\n",
    );
    assert_phase(&e, 1, "task", &["add entry 3", "'com'", "twice"]);
}

#[test]
fn bad_entries_name_phase_entry_and_field() {
    let e = refused(&format!(
        "{PHASE0}[[phase]]\nat = 1.0\nadd = [{{ task = \"left_grab\", target = [0.3, 0.2] }}]\n"
    ));
    assert_phase(&e, 2, "target", &["add entry 1", "'left_grab'", "3-vector"]);
    let e = refused(&format!(
        "{PHASE0}[[phase]]\nat = 1.0\nadd = [{{ task = \"left_grab\", target = {{ ofset = [0.1, 0.0, 0.0] }} }}]\n"
    ));
    assert_phase(&e, 2, "target", &["ofset"]);
    let e = refused(&format!(
        "{PHASE0}[[phase]]\nat = 1.0\nadd = [{{ task = \"left_grab\", gain = -1.0 }}]\n"
    ));
    assert_phase(&e, 2, "gain", &["-1"]);
    let e = refused(&format!(
        "{PHASE0}[[phase]]\nat = 1.0\nadd = [{{ task = \"left_kick\" }}]\n"
    ));
    assert_phase(&e, 2, "task", &["'left_kick'", "known"]);
    let e = refused(&format!("{PHASE0}[[phase]]\nat = 1.0\n"));
    assert_phase(&e, 2, "add", &["neither adds nor removes"]);
}

#[test]
fn schema_errors() {
    let e = refused(&format!(
        "{PHASE0}[[phase]]\nat = 1.0\nadd = [{{ task = \"com\", gian = 2.0 }}]\n"
    ));
    assert!(matches!(e, SequenceError::Toml(_)), "{e:?}");
    assert!(e.to_string().contains("gian"), "{e}");
    let e = refused(&format!("{PHASE0}[[phase]]\nat = 1.0\ndrop = [\"com\"]\n"));
    assert!(e.to_string().contains("drop"), "{e}");
    let robot = Robot::hrp2();
    let pool = Pool::humanoid(&robot.model).unwrap();
    let e = Sequence::from_toml("name = \"x\"\nduration = 1.0\n", &pool).unwrap_err();
    assert!(e.to_string().contains("phase"), "{e}");
    let e = Sequence::from_toml(
        "name = \"x\"\nduration = 1.0\ndt = 0.0\n[[phase]]\nat = 0\nadd = [{ task = \"com\" }]\n",
        &pool,
    )
    .unwrap_err();
    assert!(
        matches!(e, SequenceError::Field { field: "dt", .. }),
        "{e:?}"
    );
}

/// A sequence edited after parsing is checked again by the simulation.
#[test]
fn simulate_refuses_an_edited_invalid_sequence() {
    let robot = Robot::hrp2();
    let pool = Pool::humanoid(&robot.model).unwrap();
    let mut seq = Sequence::from_toml(&format!("{HEAD}{PHASE0}"), &pool).unwrap();
    seq.phases[0].at = 0.1;
    let q0 = robot.posture("half_sitting").unwrap().to_vec();
    let e = simulate_sequence(&robot.model, &pool, &seq, &q0, PinvSettings::default()).unwrap_err();
    assert!(
        matches!(&e, SimError::Sequence(m) if m.contains("phase 1")),
        "{e}"
    );
}

/// Scenarios and sequences share one file schema (header, then a body): a
/// sequence needs its phases and its duration, and a scenario's `[[stack]]`
/// in a sequence (or a sequence's `[[phase]]` in a scenario) is refused by
/// name, as is a field of neither.
#[test]
fn a_sequence_has_phases_and_a_duration_a_scenario_a_stack() {
    let robot = Robot::hrp2();
    let pool = Pool::humanoid(&robot.model).unwrap();
    let message = |r: Result<Sequence, SequenceError>| r.expect_err("refused").to_string();
    let m = message(Sequence::from_toml("name = \"bad\"\n", &pool));
    assert!(m.contains("missing field `phase`"), "{m}");
    let m = message(Sequence::from_toml(
        &format!("name = \"bad\"\n{PHASE0}"),
        &pool,
    ));
    assert!(m.contains("missing field `duration`"), "{m}");
    let m = message(Sequence::from_toml(
        &format!("{HEAD}[[stack]]\ntask = \"twofeet\"\n{PHASE0}"),
        &pool,
    ));
    assert!(m.contains("'stack'") && m.contains("scenario"), "{m}");
    let m = message(Sequence::from_toml(
        &format!("{HEAD}phases = 2\n{PHASE0}"),
        &pool,
    ));
    assert!(m.contains("unknown field `phases`"), "{m}");
    let scenario = |text: &str| {
        Scenario::from_toml(text, &pool)
            .expect_err("refused")
            .to_string()
    };
    let m = scenario("name = \"bad\"\n");
    assert!(m.contains("missing field `stack`"), "{m}");
    let m = scenario(&format!("{HEAD}[[stack]]\ntask = \"twofeet\"\n{PHASE0}"));
    assert!(m.contains("'phase'") && m.contains("sequence"), "{m}");
    // a scenario's duration has its default; a sequence's does not
    let s = Scenario::from_toml("name = \"ok\"\n[[stack]]\ntask = \"twofeet\"\n", &pool).unwrap();
    assert_eq!(s.header.duration, revctl::sot::DEFAULT_DURATION);
}
