//! Issue 15: the bag reader fuzzed on stable Rust (proptest, in the style of
//! tests/fuzz.rs): `Bag::parse` then `Bag::motion` on mutated and truncated
//! MCAP files. Properties: no panic; either a value or an error; a motion
//! that is accepted has the robot's coordinates, finite and in range, at
//! increasing times on a uniform grid.
//!
//! Seeds: bags of a short motion of the shipped humanoid written by revctl
//! (zstd chunks, a base-pose topic) and, so that mutations reach the CDR
//! decoder rather than the decompressor, written without compression or
//! chunks by the `mcap` crate directly. Mutations: truncation, bit flips,
//! bytes overwritten with extreme lengths and counts, spans inserted,
//! deleted and repeated. `REVCTL_FUZZ_CASES` sets the cases (default
//! [`CASES`]).

use std::collections::BTreeMap;

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use revctl::bag::ros2::{self, Header, JointState, Time};
use revctl::bag::{write_trajectory, Bag, Start, Topics, BASE_POSE_TOPIC};
use revctl::limits;
use revctl::model::Model;
use revctl::robot::Robot;
use revctl::task::Pool;

/// Cases of the fuzz run.
const CASES: u32 = 20_000;

fn cases() -> u32 {
    std::env::var("REVCTL_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(CASES)
}

/// A short motion of the robot from its half-sitting posture: times, q.
fn motion(robot: &Robot, samples: usize) -> (Vec<f64>, Vec<Vec<f64>>) {
    let q0 = robot.posture("half_sitting").unwrap().to_vec();
    let times: Vec<f64> = (0..samples).map(|k| k as f64 * 0.005).collect();
    let q = times
        .iter()
        .map(|&t| {
            let mut q = q0.clone();
            for (j, x) in q.iter_mut().enumerate().skip(7) {
                *x += 0.1 * (t * (1.0 + j as f64 * 0.1)).sin();
            }
            q
        })
        .collect();
    (times, q)
}

/// The same motion's joint states, no compression, no chunks.
fn plain_bag(model: &Model, times: &[f64], q: &[Vec<f64>]) -> Vec<u8> {
    let options = mcap::WriteOptions::new()
        .compression(None)
        .use_chunks(false)
        .profile("ros2");
    let mut w = mcap::Writer::with_options(std::io::Cursor::new(Vec::new()), options).unwrap();
    let schema = w
        .add_schema(
            ros2::JOINT_STATE,
            "ros2msg",
            ros2::JOINT_STATE_DEFINITION.as_bytes(),
        )
        .unwrap();
    let channel = w
        .add_channel(schema, "/joint_states", "cdr", &BTreeMap::new())
        .unwrap();
    for (k, (t, qk)) in times.iter().zip(q).enumerate() {
        let ns = 1_700_000_000_000_000_000i64 + (t * 1e9) as i64;
        let m = JointState {
            header: Header {
                stamp: Time::from_ns(ns),
                frame_id: String::new(),
            },
            name: model.coordinate_names[7..].to_vec(),
            position: qk[7..].to_vec(),
            velocity: vec![0.0; model.nq - 7],
            effort: Vec::new(),
        };
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: k as u32,
            log_time: ns as u64,
            publish_time: ns as u64,
        };
        w.write_to_known_channel(&header, &ros2::encode(&m))
            .unwrap();
    }
    w.finish().unwrap();
    w.into_inner().into_inner()
}

/// One edit of the bytes.
#[derive(Debug, Clone)]
enum Edit {
    /// Cut at this fraction of the length.
    Truncate(f64),
    /// Flip bit `bit` of the byte at this fraction.
    Flip(f64, u8),
    /// Overwrite with these bytes at this fraction (extreme lengths, counts).
    Overwrite(f64, Vec<u8>),
    /// Insert bytes.
    Insert(f64, Vec<u8>),
    /// Delete `n` bytes.
    Delete(f64, usize),
    /// Repeat the `n` bytes at this fraction.
    Repeat(f64, usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    let at = 0.0..1.0f64;
    let extreme = prop::sample::select(vec![
        vec![0xff; 4],
        vec![0xff; 8],
        vec![0; 4],
        vec![0; 8],
        0x7fff_ffffu32.to_le_bytes().to_vec(),
        1000u32.to_le_bytes().to_vec(),
        f64::NAN.to_le_bytes().to_vec(),
        1e300f64.to_le_bytes().to_vec(),
        vec![0x00, 0x07, 0x00, 0x00],
    ]);
    prop_oneof![
        at.clone().prop_map(Edit::Truncate),
        (at.clone(), 0u8..8).prop_map(|(a, b)| Edit::Flip(a, b)),
        (at.clone(), extreme).prop_map(|(a, v)| Edit::Overwrite(a, v)),
        (at.clone(), prop::collection::vec(any::<u8>(), 1..16))
            .prop_map(|(a, v)| Edit::Insert(a, v)),
        (at.clone(), 1usize..64).prop_map(|(a, n)| Edit::Delete(a, n)),
        (at, 1usize..256).prop_map(|(a, n)| Edit::Repeat(a, n)),
    ]
}

fn apply(mut b: Vec<u8>, edits: &[Edit]) -> Vec<u8> {
    let pos = |b: &Vec<u8>, f: f64| ((b.len() as f64 * f) as usize).min(b.len());
    for e in edits {
        match e {
            Edit::Truncate(f) => {
                let p = pos(&b, *f);
                b.truncate(p);
            }
            Edit::Flip(f, bit) => {
                let p = pos(&b, *f);
                if p < b.len() {
                    b[p] ^= 1 << bit;
                }
            }
            Edit::Overwrite(f, v) => {
                let p = pos(&b, *f);
                for (i, x) in v.iter().enumerate() {
                    if let Some(y) = b.get_mut(p + i) {
                        *y = *x;
                    }
                }
            }
            Edit::Insert(f, v) => {
                let p = pos(&b, *f);
                b.splice(p..p, v.iter().copied());
            }
            Edit::Delete(f, n) => {
                let p = pos(&b, *f);
                let e = (p + n).min(b.len());
                b.drain(p..e);
            }
            Edit::Repeat(f, n) => {
                let p = pos(&b, *f);
                let e = (p + n).min(b.len());
                let span: Vec<u8> = b[p..e].to_vec();
                b.splice(e..e, span);
            }
        }
    }
    b
}

/// Reads the bytes as a motion; whether it was accepted. Panics (the
/// property failing) if an accepted motion is not usable.
fn read(bytes: &[u8], base: bool, model: &Model, pool: &Pool, start: &[f64]) -> bool {
    let topics = Topics {
        base: base.then(|| BASE_POSE_TOPIC.to_owned()),
        ..Topics::default()
    };
    let bag = match Bag::parse(bytes, &topics) {
        Ok(b) => b,
        Err(e) => {
            assert!(!e.to_string().is_empty());
            return false;
        }
    };
    let m = match bag.motion(
        model,
        pool,
        Start {
            name: "posture",
            q: start,
        },
        true,
    ) {
        Ok(m) => m,
        Err(e) => {
            assert!(!e.to_string().is_empty());
            return false;
        }
    };
    let t = &m.trajectory;
    assert!(t.times.len() >= 2 && t.times.len() == t.q.len());
    assert!(t.times.windows(2).all(|w| w[1] > w[0]), "times increase");
    let steps: Vec<f64> = t.times.windows(2).map(|w| w[1] - w[0]).collect();
    let (lo, hi) = steps
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &s| (a.min(s), b.max(s)));
    assert!(
        hi - lo <= 1e-6 * hi.max(1e-9) + 1e-12,
        "uniform grid: {lo} .. {hi}"
    );
    for q in &t.q {
        assert_eq!(q.len(), model.nq);
        for (c, x) in q.iter().enumerate() {
            assert!(x.is_finite(), "coordinate {c}: {x}");
            if c >= 7 {
                assert!(
                    limits::coordinate_limit(model, c).contains(*x),
                    "coordinate {c}: {x}"
                );
            }
        }
        let norm = q[3..7].iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!((norm - 1.0).abs() < 1e-9, "quaternion norm {norm}");
    }
    if let Some(v) = &t.qdot {
        assert!(v.iter().flatten().all(|x| limits::VELOCITY.contains(*x)));
    }
    true
}

#[test]
fn the_bag_reader_takes_mutated_and_truncated_files_without_panicking() {
    let robot = Robot::hrp2();
    let model = &robot.model;
    let pool = Pool::humanoid(model).unwrap();
    let start = robot.posture("half_sitting").unwrap().to_vec();
    let (times, q) = motion(&robot, 40);
    let meta = vec![("stack".to_owned(), "com, twofeet".to_owned())];
    let seeds: Vec<(Vec<u8>, bool)> = vec![
        (
            write_trajectory(&meta, model, &times, &q, None).unwrap(),
            true,
        ),
        (
            write_trajectory(&meta, model, &times, &q, None).unwrap(),
            false,
        ),
        (plain_bag(model, &times, &q), false),
    ];
    // the seeds themselves are read, with the motion they hold
    for (bytes, base) in &seeds {
        assert!(read(bytes, *base, model, &pool, &start));
    }

    let t0 = std::time::Instant::now();
    let accepted = std::sync::atomic::AtomicUsize::new(0);
    let n = cases();
    let mut runner = TestRunner::new(Config {
        cases: n,
        failure_persistence: Some(Box::new(
            proptest::test_runner::FileFailurePersistence::Direct(
                "proptest-regressions/bag_fuzz.txt",
            ),
        )),
        ..Config::default()
    });
    let strategy = (0..seeds.len(), prop::collection::vec(edit(), 1..4));
    runner
        .run(&strategy, |(seed, edits)| {
            let (bytes, base) = &seeds[seed];
            if read(&apply(bytes.clone(), &edits), *base, model, &pool, &start) {
                accepted.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("bag reader: {e}"));
    let accepted = accepted.into_inner();
    eprintln!(
        "fuzz bag reader: {n} cases ({accepted} accepted) in {:.2} s",
        t0.elapsed().as_secs_f64()
    );
    assert!(
        accepted > 0,
        "no mutated bag accepted: the properties of a value never ran"
    );
    assert!(
        (accepted as u32) < n,
        "every mutated bag accepted: the mutations do nothing"
    );
}
