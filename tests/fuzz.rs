//! Issue 13: the readers fuzzed on stable Rust (proptest), bounded in time:
//! the recording parser, the pool, scenario, sequence, robot and daemon
//! TOML readers. (The wire decoder, the daemon's validation of a
//! `JointState` of arbitrary bytes, is fuzzed in `daemon/src/ingest.rs`.)
//!
//! Properties: no panic; either a value or an error; a value is usable (a
//! pool evaluates, a scenario's numbers are in range, a recording's cells
//! are finite and in range); and the recording, which has a writer, reads
//! back what was written: parse → write → parse gives the same value.
//!
//! Inputs are the shipped files with random edits (values replaced by
//! NaN, infinities, huge, tiny and negative numbers, wrong types, strings;
//! lines dropped, repeated, cut; bytes inserted) and arbitrary text.
//! `REVCTL_FUZZ_CASES` sets the cases per target (default [`CASES`]).

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use revctl::config::DaemonConfig;
use revctl::limits;
use revctl::recording::{write_recording, Recording};
use revctl::robot::{Robot, HRP2_TOML, HRP2_URDF};
use revctl::sot::{Scenario, Sequence};
use revctl::task::{Evaluator, Pool};

/// Cases per target.
const CASES: u32 = 10_000;

fn cases(default: u32) -> u32 {
    std::env::var("REVCTL_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

/// Runs `test` on `n` inputs of `strategy` (`test` says whether the input
/// was accepted), and prints how many, how many accepted, and how long.
fn fuzz<S: Strategy>(name: &str, n: u32, strategy: S, test: impl Fn(S::Value) -> bool) {
    let t0 = std::time::Instant::now();
    let accepted = std::sync::atomic::AtomicUsize::new(0);
    let mut runner = TestRunner::new(Config {
        cases: n,
        failure_persistence: Some(Box::new(
            proptest::test_runner::FileFailurePersistence::Direct("proptest-regressions/fuzz.txt"),
        )),
        ..Config::default()
    });
    runner
        .run(&strategy, |v| {
            if test(v) {
                accepted.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    let accepted = accepted.into_inner();
    eprintln!(
        "fuzz {name}: {n} cases ({accepted} accepted) in {:.2} s",
        t0.elapsed().as_secs_f64()
    );
    // The mutations must leave some inputs valid, or the properties of an
    // accepted value are never exercised.
    assert!(accepted > 0, "{name}: no input accepted");
}

// ------------------------------------------------------------ mutations

/// A TOML value a hostile user might write.
fn toml_value() -> impl Strategy<Value = String> {
    let float = proptest::num::f64::ANY.prop_map(|x| {
        if x.is_nan() {
            "nan".to_owned()
        } else if x.is_infinite() {
            if x > 0.0 { "inf" } else { "-inf" }.to_owned()
        } else {
            format!("{x:?}")
        }
    });
    let special = prop::sample::select(vec![
        "nan",
        "-nan",
        "inf",
        "-inf",
        "1e300",
        "-1e300",
        "1e-300",
        "0",
        "-0.0",
        "0.0",
        "-1",
        "1e9",
        "1000000000",
        "9223372036854775807",
        "-9223372036854775808",
        "1e12",
        "1e-12",
        "0.005",
        "3.0",
        "\"\"",
        "\"hold\"",
        "\"left_sole\"",
        "true",
        "[]",
        "{}",
        "[nan, 0.0, 1.0]",
        "[1e300, 0.0, 0.0]",
        "[0.0, 0.0]",
        "[1.0, 2.0, 3.0, 4.0]",
        "[\"a\", \"a\"]",
        "{ final_of = \"x.toml\" }",
        "{ position = [nan, 0.0, 0.0] }",
        "{ offset = [1e300, 0.0, 0.0] }",
        "{ quaternion = [0.0, 0.0, 0.0, 0.0] }",
        "{ rpy = [1e9, 0.0, 0.0] }",
        "[[1.0]]",
        "\"\u{feff}\"",
        "'''multi\nline'''",
    ])
    .prop_map(str::to_owned);
    let int = any::<i64>().prop_map(|i| i.to_string());
    let string = "[a-z_/ ]{0,12}".prop_map(|s| format!("{s:?}"));
    let array = proptest::collection::vec(proptest::num::f64::ANY, 0..5).prop_map(|v| {
        let items: Vec<String> = v
            .iter()
            .map(|x| {
                if x.is_nan() {
                    "nan".to_owned()
                } else if x.is_infinite() {
                    if *x > 0.0 { "inf" } else { "-inf" }.to_owned()
                } else {
                    format!("{x:?}")
                }
            })
            .collect();
        format!("[{}]", items.join(", "))
    });
    // Plausible numbers and vectors keep some inputs valid.
    let plausible = (-5.0f64..5.0).prop_map(|x| format!("{x:?}"));
    let vector = proptest::collection::vec(-2.0f64..2.0, 2..5).prop_map(|v| {
        let items: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
        format!("[{}]", items.join(", "))
    });
    prop_oneof![
        3 => special,
        2 => float,
        1 => int,
        1 => string,
        2 => array,
        2 => plausible,
        2 => vector,
    ]
}

/// One edit of a text.
#[derive(Debug, Clone)]
enum Edit {
    /// The value of line `n % lines` (after its `=`) replaced.
    Value(usize, String),
    /// Line removed.
    Drop(usize),
    /// Line repeated.
    Repeat(usize),
    /// Text inserted at a byte (moved to a char boundary).
    Insert(usize, String),
    /// Text cut at a byte.
    Cut(usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        8 => (any::<usize>(), toml_value()).prop_map(|(n, v)| Edit::Value(n, v)),
        1 => any::<usize>().prop_map(Edit::Drop),
        1 => any::<usize>().prop_map(Edit::Repeat),
        1 => (any::<usize>(), "[\\[\\]=\",#\n\u{feff}a-z0-9.]{1,6}").prop_map(|(n, s)| Edit::Insert(n, s)),
        1 => any::<usize>().prop_map(Edit::Cut),
    ]
}

fn apply(text: &str, edits: &[Edit]) -> String {
    let mut text = text.to_owned();
    for e in edits {
        let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
        if lines.is_empty() {
            lines.push(String::new());
        }
        let n = lines.len();
        match e {
            Edit::Value(k, v) => {
                // Prefer lines with a value.
                let with: Vec<usize> = (0..n).filter(|&i| lines[i].contains('=')).collect();
                let i = if with.is_empty() {
                    k % n
                } else {
                    with[k % with.len()]
                };
                let key = lines[i].split('=').next().unwrap_or("").to_owned();
                lines[i] = format!("{key}= {v}");
            }
            Edit::Drop(k) => {
                lines.remove(k % n);
            }
            Edit::Repeat(k) => {
                let l = lines[k % n].clone();
                lines.insert(k % n, l);
            }
            Edit::Insert(k, s) => {
                let t = lines.join("\n");
                let mut at = k % (t.len() + 1);
                while !t.is_char_boundary(at) {
                    at -= 1;
                }
                text = format!("{}{s}{}", &t[..at], &t[at..]);
                continue;
            }
            Edit::Cut(k) => {
                let t = lines.join("\n");
                let mut at = k % (t.len() + 1);
                while !t.is_char_boundary(at) {
                    at -= 1;
                }
                text = t[..at].to_owned();
                continue;
            }
        }
        text = lines.join("\n") + "\n";
    }
    text
}

/// A shipped file with 1–4 edits, or (one case in 8) arbitrary text.
fn mutated(base: &'static [&'static str]) -> impl Strategy<Value = String> {
    prop_oneof![
        7 => (0..base.len(), proptest::collection::vec(edit(), 1..5))
            .prop_map(move |(i, e)| apply(base[i], &e)),
        1 => "(?s).{0,200}",
    ]
}

fn robot() -> &'static Robot {
    static R: std::sync::OnceLock<Robot> = std::sync::OnceLock::new();
    R.get_or_init(Robot::hrp2)
}

fn pool() -> &'static Pool {
    static P: std::sync::OnceLock<Pool> = std::sync::OnceLock::new();
    P.get_or_init(|| Pool::humanoid(&robot().model).unwrap())
}

// ------------------------------------------------------------- TOML readers

const POOLS: &[&str] = &[revctl::task::HUMANOID_POOL];

#[test]
fn pool_reader() {
    let model = &robot().model;
    let q = robot().posture("half_sitting").unwrap().to_vec();
    fuzz("pool", cases(CASES), mutated(POOLS), |text| {
        let Ok(p) = Pool::from_toml(&text, model) else {
            return false;
        };
        assert!(!p.tasks.is_empty());
        for v in p.scene.values() {
            assert!(v.iter().all(|x| limits::POSITION.contains(*x)), "{v:?}");
        }
        // A pool that parses evaluates.
        let mut ev = Evaluator::new(model, &p);
        ev.update(model, &p, &q, &[]).unwrap();
        assert!(ev.stacked().iter().all(|x| x.is_finite()));
        true
    });
}

const SCENARIOS: &[&str] = &[
    include_str!("../config/scenarios/1a.toml"),
    include_str!("../config/scenarios/2a.toml"),
    include_str!("../config/scenarios/2b.toml"),
    include_str!("../config/scenarios/3a.toml"),
    include_str!("../config/scenarios/3b.toml"),
    include_str!("../config/scenarios/4a.toml"),
    include_str!("../config/scenarios/4b.toml"),
    include_str!("../config/scenarios/5a.toml"),
    include_str!("../config/scenarios/5b.toml"),
];

#[test]
fn scenario_reader() {
    fuzz("scenario", cases(CASES), mutated(SCENARIOS), |text| {
        let _ = Scenario::paths(&text);
        let Ok(s) = Scenario::from_toml(&text, pool()) else {
            return false;
        };
        let steps = revctl::sot::check_timing(s.header.duration, s.header.dt).unwrap();
        assert!(steps <= limits::STEPS.max as usize);
        for e in &s.stack {
            revctl::sot::check_gain(e.gain, s.header.dt).unwrap();
            if let Some(p) = e.point {
                assert!(p.iter().all(|x| limits::POSITION.contains(*x)));
            }
        }
        true
    });
}

const SEQUENCES: &[&str] = &[include_str!("../config/scenarios/seq_reach_release.toml")];

#[test]
fn sequence_reader() {
    fuzz("sequence", cases(CASES), mutated(SEQUENCES), |text| {
        let _ = revctl::sot::is_sequence(&text);
        let _ = Sequence::paths(&text);
        let Ok(s) = Sequence::from_toml(&text, pool()) else {
            return false;
        };
        let stacks = s.stacks().unwrap();
        assert_eq!(stacks.len(), s.phases.len());
        assert!(s.steps() <= limits::STEPS.max as usize);
        true
    });
}

const ROBOTS: &[&str] = &[HRP2_TOML];

#[test]
fn robot_reader() {
    fuzz("robot", cases(CASES), mutated(ROBOTS), |text| {
        if Robot::parse_toml(&text).is_err() {
            return false;
        }
        let Ok(r) = Robot::from_toml_and_urdf(&text, HRP2_URDF) else {
            return false;
        };
        for q in r.postures.values() {
            revctl::model::check_configuration(&r.model, q).unwrap();
            for (c, x) in q.iter().enumerate() {
                assert!(limits::coordinate_limit(&r.model, c).contains(*x));
            }
        }
        true
    });
}

const DAEMONS: &[&str] = &[revctl::config::DEFAULT_DAEMON_TOML];

#[test]
fn daemon_config_reader() {
    fuzz(
        "daemon.toml",
        cases(CASES),
        mutated(DAEMONS),
        |text| match DaemonConfig::from_toml(&text) {
            Ok(c) => {
                assert!(limits::WINDOW.contains(c.window.seconds));
                assert!(c.capacities.history <= limits::HISTORY.max as usize);
                assert!(c.capacities.subscriber_buffer <= limits::SUBSCRIBER_BUFFER.max as usize);
                true
            }
            Err(e) => {
                assert!(!e.to_string().contains('\n'), "{e}");
                false
            }
        },
    );
}

// ------------------------------------------------------------- recordings

/// A short recording of the shipped humanoid: 20 samples of a random
/// motion within the limits, with velocity columns.
fn base_recording() -> &'static str {
    static T: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    T.get_or_init(|| {
        let (times, q, v) = random_motion(7, 20, true);
        let meta = vec![("stack".to_owned(), "twofeet, com, right_grab".to_owned())];
        write_recording(&meta, &robot().model, &times, &q, v.as_deref())
    })
}

/// Times, configurations and optional velocities.
type Motion = (Vec<f64>, Vec<Vec<f64>>, Option<Vec<Vec<f64>>>);

/// Samples within the joint limits, uniform steps.
fn random_motion(seed: u64, n: usize, velocities: bool) -> Motion {
    let model = &robot().model;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let t0: f64 = rng.random_range(-100.0..100.0);
    let dt: f64 = rng.random_range(1e-4..0.1);
    let times: Vec<f64> = (0..n).map(|k| t0 + k as f64 * dt).collect();
    let q: Vec<Vec<f64>> = (0..n)
        .map(|_| revctl::model::random_configuration(model, 10.0, &mut || rng.random::<f64>()))
        .collect();
    let v = velocities.then(|| {
        (0..n)
            .map(|_| {
                (0..model.n_actuated())
                    .map(|_| rng.random_range(-100.0..100.0))
                    .collect()
            })
            .collect()
    });
    (times, q, v)
}

/// A cell a hostile user might write.
fn cell() -> impl Strategy<Value = String> {
    prop_oneof![
        3 => prop::sample::select(vec![
            "nan", "NaN", "inf", "-inf", "1e300", "-1e300", "1e-300", "", " ", "0x10", "1,5",
            "--1", "1e", "+0", "-0", "9e15", "\u{feff}0", "1_000",
        ])
        .prop_map(str::to_owned),
        3 => proptest::num::f64::ANY.prop_map(|x| format!("{x}")),
        1 => "[ -~]{0,8}",
    ]
}

/// One edit of a recording.
#[derive(Debug, Clone)]
enum RecEdit {
    /// Cell (row, column), both modulo, replaced.
    Cell(usize, usize, String),
    /// Time column of every row scaled.
    ScaleTime(f64),
    /// A text edit.
    Text(Edit),
    /// A byte-order mark in front.
    Bom,
    /// CRLF line ends.
    Crlf,
}

fn rec_edit() -> impl Strategy<Value = RecEdit> {
    prop_oneof![
        8 => (any::<usize>(), any::<usize>(), cell()).prop_map(|(r, c, s)| RecEdit::Cell(r, c, s)),
        1 => prop::sample::select(vec![1e-300, 1e-7, -1.0, 0.0, 1e300, f64::NAN]).prop_map(RecEdit::ScaleTime),
        2 => prop_oneof![
            any::<usize>().prop_map(Edit::Drop),
            any::<usize>().prop_map(Edit::Repeat),
            (any::<usize>(), "[,#:\nt.a-z0-9]{1,6}").prop_map(|(n, s)| Edit::Insert(n, s)),
            any::<usize>().prop_map(Edit::Cut),
        ]
        .prop_map(RecEdit::Text),
        1 => Just(RecEdit::Bom),
        1 => Just(RecEdit::Crlf),
    ]
}

fn apply_rec(text: &str, edits: &[RecEdit]) -> String {
    let mut text = text.to_owned();
    for e in edits {
        match e {
            RecEdit::Cell(r, c, s) => {
                let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
                let data: Vec<usize> = (0..lines.len())
                    .filter(|&i| !lines[i].starts_with('#'))
                    .collect();
                if data.is_empty() {
                    continue;
                }
                let i = data[r % data.len()];
                let mut cells: Vec<String> = lines[i].split(',').map(str::to_owned).collect();
                let k = c % cells.len();
                cells[k] = s.clone();
                lines[i] = cells.join(",");
                text = lines.join("\n") + "\n";
            }
            RecEdit::ScaleTime(f) => {
                let lines: Vec<String> = text
                    .lines()
                    .map(|l| {
                        let mut cells: Vec<String> = l.split(',').map(str::to_owned).collect();
                        if let Ok(t) = cells[0].parse::<f64>() {
                            cells[0] = format!("{:e}", t * f);
                        }
                        cells.join(",")
                    })
                    .collect();
                text = lines.join("\n") + "\n";
            }
            RecEdit::Text(e) => text = apply(&text, std::slice::from_ref(e)),
            RecEdit::Bom => text.insert(0, '\u{feff}'),
            RecEdit::Crlf => text = text.replace('\n', "\r\n"),
        }
    }
    text
}

/// The recogniser's input is finite and in range.
fn check_trajectory(t: &revctl::recording::Trajectory) {
    let model = &robot().model;
    for w in t.times.windows(2) {
        assert!(limits::SAMPLE_STEP.contains(w[1] - w[0]), "{w:?}");
    }
    for q in &t.q {
        revctl::model::check_configuration(model, q).unwrap();
        for (c, x) in q.iter().enumerate() {
            assert!(limits::coordinate_limit(model, c).contains(*x), "{c}: {x}");
        }
    }
    for v in t.qdot.iter().flatten() {
        assert!(v.iter().all(|x| limits::VELOCITY.contains(*x)), "{v:?}");
    }
}

#[test]
fn recording_reader() {
    let model = &robot().model;
    let strategy = prop_oneof![
        7 => proptest::collection::vec(rec_edit(), 1..5).prop_map(|e| apply_rec(base_recording(), &e)),
        1 => "(?s).{0,300}",
    ];
    fuzz("recording", cases(CASES), strategy, |text| {
        let Ok(rec) = Recording::parse(&text) else {
            return false;
        };
        assert_eq!(rec.rows.len(), rec.lines.len());
        let _ = rec.reference(pool());
        let Ok(t) = rec.trajectory(model) else {
            return false;
        };
        check_trajectory(&t);
        true
    });
}

#[test]
fn recording_round_trip() {
    let model = &robot().model;
    let meta = proptest::collection::vec(("[a-z_ ]{0,8}", "[ -~]{0,20}"), 0..4);
    let strategy = (any::<u64>(), 1usize..30, any::<bool>(), meta);
    fuzz(
        "recording round trip",
        cases(CASES / 4),
        strategy,
        |(seed, n, velocities, meta)| {
            let meta: Vec<(String, String)> = meta
                .into_iter()
                .map(|(k, v)| (k.trim().to_owned(), v.trim().to_owned()))
                .collect();
            let (times, q, v) = random_motion(seed, n, velocities);
            let text = write_recording(&meta, model, &times, &q, v.as_deref());
            let first = Recording::parse(&text).unwrap();
            assert_eq!(first.meta, meta);
            let t1 = first.trajectory(model).unwrap();
            check_trajectory(&t1);
            assert_eq!(t1.times, times);
            assert_eq!(t1.qdot, v);
            // parse → write → parse: the same trajectory.
            let again = write_recording(&first.meta, model, &t1.times, &t1.q, t1.qdot.as_deref());
            let second = Recording::parse(&again).unwrap();
            assert_eq!(second.meta, first.meta);
            assert_eq!(second.columns, first.columns);
            let t2 = second.trajectory(model).unwrap();
            assert_eq!(t2.times, t1.times);
            assert_eq!(t2.qdot, t1.qdot);
            for (a, b) in t1.q.iter().zip(&t2.q) {
                for (c, (x, y)) in a.iter().zip(b).enumerate() {
                    // Normalising a unit quaternion again may move its last bit.
                    let tol = if (3..7).contains(&c) {
                        4.0 * f64::EPSILON
                    } else {
                        0.0
                    };
                    assert!((x - y).abs() <= tol, "coordinate {c}: {x} != {y}");
                }
            }
            true
        },
    );
}
