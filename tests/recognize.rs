//! The recogniser on the nine paper motions (paper Tables II–VI): exact
//! detection on clean data, with velocity columns and with velocities
//! differentiated from positions; each projection decreases the motion norm.

use std::path::Path;

use revctl::recognize::{recognize, Settings};
use revctl::recording::{Recording, RecordingError, Trajectory};
use revctl::robot::Robot;
use revctl::sot::{resolve_targets, simulate, PinvSettings, Scenario};
use revctl::task::Pool;

const MOTIONS: [&str; 9] = ["1a", "2a", "2b", "3a", "3b", "4a", "4b", "5a", "5b"];

fn run(name: &str) -> (Robot, Pool, Vec<String>, Trajectory) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/scenarios");
    let robot = Robot::hrp2();
    let pool = Pool::humanoid(&robot.model).unwrap();
    let text = std::fs::read_to_string(dir.join(format!("{name}.toml"))).unwrap();
    let mut sc = Scenario::from_toml(&text, &pool).unwrap();
    let mut read = |p: &str| std::fs::read_to_string(dir.join(p)).map_err(|e| e.to_string());
    resolve_targets(&robot, &pool, &mut sc, &mut read).unwrap();
    let q0 = robot.posture(&sc.header.posture).unwrap().to_vec();
    let sim = simulate(
        &robot.model,
        &pool,
        &sc,
        &q0,
        sc.header.duration,
        PinvSettings::default(),
    )
    .unwrap();
    let stack = sc.stack.iter().map(|e| e.name.clone()).collect();
    let traj = Trajectory {
        times: sim.times,
        q: sim.q,
        qdot: Some(sim.qdot),
    };
    (robot, pool, stack, traj)
}

/// [`run`] under 1 mrad of joint noise (seed 5), the velocity columns
/// dropped: the angles differentiated, as from an encoder.
fn run_noisy(name: &str) -> (Robot, Pool, Vec<String>, Trajectory) {
    let (robot, pool, stack, mut traj) = run(name);
    traj.qdot = None;
    revctl::noise::add_joint_noise(&mut traj.q, 7, 1e-3, 5);
    (robot, pool, stack, traj)
}

fn sorted(mut v: Vec<String>) -> Vec<String> {
    v.sort();
    v
}

#[test]
fn clean_paper_motions_are_recognised_exactly() {
    for name in MOTIONS {
        let (robot, pool, stack, traj) = run(name);
        for use_velocities in [true, false] {
            let settings = Settings {
                use_velocities,
                ..Settings::default()
            };
            let r = recognize(&robot.model, &pool, &traj, &settings).unwrap();
            assert_eq!(
                sorted(r.detected.clone()),
                sorted(stack.clone()),
                "motion {name}, velocity columns {use_velocities}: order {:?}",
                r.order
            );
            let ratio = r.norm_final / r.norm_initial;
            assert!(ratio < 0.01, "motion {name}: residual motion {ratio}");
            eprintln!("{name} (velocities {use_velocities}): ∫|q̇|² {:.4}, ∫|Pq̇|² {:.2e} ({:.1e}), order {:?}", r.norm_initial, r.norm_final, ratio, r.order);
            // each projection strictly decreases the motion norm (paper Fig. 6)
            let mut previous = r.norm_initial;
            for s in &r.steps {
                assert!(
                    s.norm_after < previous,
                    "motion {name}: {} did not decrease the norm",
                    s.task
                );
                previous = s.norm_after;
            }
        }
    }
}

/// The minimal explanation exchanges: on motion 4b's first second under
/// 1 mrad (seed 2, as `revctl simulate --noise 0.001 --seed 2`) the greedy
/// order takes the head, the right hand and the chest for what the CoM
/// task does (it holds the body while the left hand turns); one task that
/// makes three unnecessary is the smaller explanation.
#[test]
fn an_exchange_puts_the_com_for_what_three_small_tasks_stood_for() {
    let (robot, pool, stack, mut traj) = run("4b");
    traj.qdot = None;
    let keep = traj.times.iter().filter(|&&t| t <= 1.0 + 1e-9).count();
    traj.times.truncate(keep);
    traj.q.truncate(keep);
    revctl::noise::add_joint_noise(&mut traj.q, robot.model.actuated_idx_q(), 1e-3, 2);
    let r = recognize(&robot.model, &pool, &traj, &Settings::default()).unwrap();
    assert_eq!(
        sorted(r.detected.clone()),
        sorted(stack),
        "order {:?}",
        r.order
    );
    for gone in ["head", "chest", "right_grab"] {
        assert!(
            r.order.contains(&gone.to_owned()) && r.pruned.contains(&gone.to_owned()),
            "{gone}: selected {:?}, pruned {:?}",
            r.order,
            r.pruned
        );
    }
}

#[test]
fn screwing_implies_grabbing() {
    let (robot, pool, _, traj) = run("3b");
    let r = recognize(&robot.model, &pool, &traj, &Settings::default()).unwrap();
    assert!(r.detected.contains(&"right_screw".to_owned()));
    assert!(!r.detected.contains(&"right_grab".to_owned()));
    assert!(r.implied.contains(&"right_grab".to_owned()));
}

#[test]
fn fitted_gain_and_target_match_the_generator() {
    let (robot, pool, _, traj) = run("2a");
    let r = recognize(&robot.model, &pool, &traj, &Settings::default()).unwrap();
    let s = r.steps.iter().find(|s| s.task == "right_grab").unwrap();
    assert!((s.rate - 2.0).abs() < 0.05, "gain {}", s.rate);
    let want = [0.45, -0.35, 0.55];
    for (d, w) in want.iter().enumerate() {
        assert!((s.target[d] - w).abs() < 5e-3, "target {:?}", s.target);
    }
}

#[test]
fn bad_recordings_name_line_and_column() {
    let robot = Robot::hrp2();
    let (_, _, _, traj) = run("2a");
    let text = revctl::recording::write_recording(
        &[],
        &robot.model,
        &traj.times[..20],
        &traj.q[..20],
        None,
    );
    // missing joint column
    let missing = text.replacen(",RLEG_JOINT5", ",XLEG", 1);
    let e = Recording::parse(&missing)
        .unwrap()
        .trajectory(&robot.model)
        .unwrap_err();
    assert!(
        matches!(e, RecordingError::MissingColumn { ref column, .. } if column == "RLEG_JOINT5"),
        "{e}"
    );
    // non-numeric cell
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    lines[5] = lines[5].replacen(",0", ",abc", 1);
    let e = Recording::parse(&lines.join("\n")).unwrap_err();
    assert!(
        matches!(e, RecordingError::NotNumber { line: 6, .. }),
        "{e}"
    );
    // time not increasing
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let row4 = lines[4].clone();
    lines[6] = row4;
    let e = Recording::parse(&lines.join("\n")).unwrap_err();
    assert!(
        matches!(e, RecordingError::TimeNotIncreasing { line: 7, .. }),
        "{e}"
    );
    // NaN in a sample
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let mut cells: Vec<&str> = lines[8].split(',').collect();
    cells[12] = "NaN";
    lines[8] = cells.join(",");
    let e = Recording::parse(&lines.join("\n"))
        .unwrap()
        .trajectory(&robot.model)
        .unwrap_err();
    assert!(
        matches!(
            e,
            RecordingError::Cell {
                line: 9,
                column: 13,
                ..
            }
        ),
        "{e}"
    );
    // fewer samples than the smoother needs
    let short = Trajectory {
        times: traj.times[..5].to_vec(),
        q: traj.q[..5].to_vec(),
        qdot: None,
    };
    let pool = Pool::humanoid(&robot.model).unwrap();
    let e = recognize(
        &robot.model,
        &pool,
        &short,
        &Settings {
            smooth: Some(0.3),
            ..Settings::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("samples"), "{e}");
}

/// Stamps off the true sampling instant by up to 10 % of the period (a
/// controller that stamps at send time), on top of 1 mrad of joint noise:
/// the batch recogniser and the stream (its window holding the whole
/// motion, as the batch does), fed the same jittered samples, both find the
/// stack of the nine paper motions. A step of 1.6 periods (a lost
/// sample) is still refused by the batch, naming the periods.
#[test]
fn jittered_stamps_are_one_more_noise() {
    use rand::{Rng, SeedableRng};
    use revctl::window::{Stream, StreamSettings};
    for name in MOTIONS {
        let (robot, pool, stack, mut traj) = run_noisy(name);
        let dt = traj.times[1] - traj.times[0];
        let mut rng = rand::rngs::StdRng::seed_from_u64(9);
        for t in traj.times.iter_mut() {
            *t += rng.random_range(-0.1..0.1) * dt;
        }
        let r = recognize(&robot.model, &pool, &traj, &Settings::default()).unwrap();
        assert_eq!(
            sorted(r.detected.clone()),
            sorted(stack.clone()),
            "batch, motion {name}"
        );
        let mut s = Stream::new(
            robot.model.clone(),
            Pool::humanoid(&robot.model).unwrap(),
            StreamSettings {
                window: 3.5,
                ..StreamSettings::default()
            },
        );
        let mut last = None;
        for (t, q) in traj.times.iter().zip(&traj.q) {
            if let Some(h) = s.push(*t, q).unwrap() {
                last = Some(h);
            }
        }
        let h = last.expect("hypotheses");
        let names: Vec<String> = h
            .active
            .iter()
            .map(|&i| pool.tasks[i].name.clone())
            .collect();
        assert_eq!(
            sorted(names),
            sorted(stack.clone()),
            "stream, motion {name}: {} switches, last {h:?}",
            s.switches()
        );
    }
    let (robot, pool, _, mut traj) = run("2a");
    let dt = traj.times[1] - traj.times[0];
    for t in traj.times.iter_mut().skip(100) {
        *t += 0.6 * dt;
    }
    let e = recognize(&robot.model, &pool, &traj, &Settings::default()).unwrap_err();
    assert!(e.to_string().contains("sample period varies"), "{e}");
}

/// Rows lost from a recording (every 23rd sample, under 1 mrad of noise):
/// the recogniser refuses steps of two periods, and the trajectory with its
/// lost samples filled as a bag's are (`Trajectory::fill_lost`, what
/// `analyze` does with a recording) gives each motion's stack exactly.
#[test]
fn lost_rows_are_filled_as_a_bags_messages() {
    for name in MOTIONS {
        let (robot, pool, stack, traj) = run_noisy(name);
        let n = traj.times.len();
        let keep = |k: &usize| k % 23 != 11;
        let lost = Trajectory {
            times: (0..n).filter(keep).map(|k| traj.times[k]).collect(),
            q: (0..n).filter(keep).map(|k| traj.q[k].clone()).collect(),
            qdot: None,
        };
        let e = recognize(&robot.model, &pool, &lost, &Settings::default()).unwrap_err();
        assert!(
            e.to_string().contains("sample period varies"),
            "{name}: {e}"
        );
        let (filled, timing) = lost.fill_lost(&robot.model).expect("free slots");
        assert_eq!(timing.missing, n - lost.times.len(), "{name}");
        assert_eq!(filled.times.len(), n, "{name}");
        let r = recognize(&robot.model, &pool, &filled, &Settings::default()).unwrap();
        assert_eq!(sorted(r.detected.clone()), sorted(stack), "{name}");
    }
}

/// The nine motions read through 12- and 14-bit joint encoders (quanta of
/// 1.5 and 0.38 mrad), velocities differentiated from the angles: the
/// recogniser dequantises the slow joints' staircase
/// (src/recognize/dequantise.rs) and detects each stack exactly.
#[test]
fn quantised_paper_motions_are_recognised_exactly() {
    let mut misses = Vec::new();
    for bits in [12, 14] {
        for name in MOTIONS {
            let (robot, pool, stack, mut traj) = run(name);
            revctl::noise::quantize_joints(&robot.model, &mut traj.q, bits);
            let settings = Settings {
                use_velocities: false,
                ..Settings::default()
            };
            let r = recognize(&robot.model, &pool, &traj, &settings).unwrap();
            eprintln!("{bits} bits, {name}: {:?}", r.detected);
            if sorted(r.detected.clone()) != sorted(stack.clone()) {
                misses.push(format!(
                    "{bits} bits, {name}: {:?} for {stack:?}",
                    r.detected
                ));
            }
        }
    }
    assert!(misses.is_empty(), "{misses:#?}");
}
