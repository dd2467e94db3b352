//! Issue 15: ROS 2 bags (MCAP) in `revctl analyze`, made by an independent
//! writer — Python's `mcap` and `mcap-ros2-support` (scripts/bag_tool.py,
//! in the reference venv of scripts/setup-venv.sh) — from the recordings
//! `revctl simulate` writes: the bag of a paper motion gives the tasks its
//! CSV gives; shuffled joint order, extra joints, jittered stamps, a base
//! pose topic and unstamped messages make no difference; a bag that cannot
//! be the motion is one line of error and exit code 2. And the bags that
//! `revctl simulate --out FILE.mcap` writes are read back by the Python
//! reader with the recording's values, bit for bit.
#![cfg(feature = "cli")]

mod venv_support;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;
use venv_support::{python, ROOT};

const REVCTL: &str = env!("CARGO_BIN_EXE_revctl");

/// The nine motions of the paper's Table I.
const PAPER: [&str; 9] = ["1a", "2a", "2b", "3a", "3b", "4a", "4b", "5a", "5b"];

/// A temporary directory, removed unless the test fails.
struct Dir(PathBuf);

impl Dir {
    fn new(name: &str) -> Dir {
        let d = std::env::temp_dir().join(format!("revctl-bag-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        Dir(d)
    }

    fn join(&self, f: &str) -> PathBuf {
        self.0.join(f)
    }
}

impl Drop for Dir {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            std::fs::remove_dir_all(&self.0).ok();
        }
    }
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn revctl(args: &[&str]) -> Output {
    Command::new(REVCTL)
        .args(args)
        .current_dir(ROOT)
        .output()
        .expect("run revctl")
}

/// `revctl simulate` of a paper scenario into `out` (CSV or bag by extension).
fn simulate(scenario: &str, out: &Path) {
    let path = Path::new(ROOT).join(format!("config/scenarios/{scenario}.toml"));
    let o = revctl(&[
        "simulate",
        "-q",
        "--scenario",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        o.status.success(),
        "simulate {scenario}: {}",
        text(&o.stderr)
    );
}

/// `scripts/bag_tool.py ARGS` with the venv's Python; its stdout.
fn bag_tool(args: &[&str]) -> String {
    let o = Command::new(python())
        .arg(Path::new(ROOT).join("scripts/bag_tool.py"))
        .args(args)
        .output()
        .expect("run bag_tool.py");
    assert!(
        o.status.success(),
        "bag_tool.py {args:?}: {}",
        text(&o.stderr)
    );
    text(&o.stdout)
}

/// A Python-made bag of `csv` with `extra` options of `bag_tool.py write`.
fn python_bag(csv: &Path, out: &Path, extra: &[&str]) {
    let mut args = vec!["write", csv.to_str().unwrap(), out.to_str().unwrap()];
    args.extend_from_slice(extra);
    bag_tool(&args);
}

/// `revctl analyze --json FILE ARGS`.
fn analyze(file: &Path, args: &[&str]) -> Value {
    let mut a = vec!["analyze", "--json", file.to_str().unwrap()];
    a.extend_from_slice(args);
    let o = revctl(&a);
    assert!(
        o.status.success(),
        "analyze {}: {}",
        file.display(),
        text(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).expect("analyze JSON")
}

fn detected(v: &Value) -> Vec<String> {
    let mut d: Vec<String> = v["detected"]
        .as_array()
        .expect("detected")
        .iter()
        .map(|x| x.as_str().unwrap().to_owned())
        .collect();
    d.sort();
    d
}

/// The recognition's numbers, which must agree between two readings of
/// the same motion: the motion norms and every step's task and residue.
fn numbers(v: &Value) -> Vec<(String, f64)> {
    let mut out = vec![
        (
            "norm_initial".to_owned(),
            v["norm_initial"].as_f64().unwrap(),
        ),
        ("norm_final".to_owned(), v["norm_final"].as_f64().unwrap()),
    ];
    for s in v["steps"].as_array().unwrap() {
        out.push((
            s["task"].as_str().unwrap().to_owned(),
            s["residue"].as_f64().unwrap(),
        ));
    }
    out
}

/// Equal within `tol` relative (or `tol` absolute near 0), same tasks in order.
fn assert_close(a: &[(String, f64)], b: &[(String, f64)], tol: f64, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: {a:?} vs {b:?}");
    for ((ta, xa), (tb, xb)) in a.iter().zip(b) {
        assert_eq!(ta, tb, "{what}: {a:?} vs {b:?}");
        assert!(
            (xa - xb).abs() <= tol * xa.abs().max(xb.abs()).max(1.0),
            "{what}: {ta} {xa} vs {xb}"
        );
    }
}

/// `revctl analyze` refuses the file: exit code 2, one line on stderr
/// containing every one of `words`.
fn refused(args: &[&str], words: &[&str]) -> String {
    let o = revctl(args);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(o.stdout.is_empty(), "{args:?}: stdout {}", text(&o.stdout));
    assert_eq!(err.lines().count(), 1, "{args:?}: not one line: {err}");
    assert!(err.starts_with("revctl: error: "), "{err}");
    for w in words {
        assert!(err.contains(w), "{args:?}: no '{w}' in {err}");
    }
    err
}

#[test]
fn the_nine_paper_motions_give_the_same_tasks_from_a_bag_as_from_their_csv() {
    let dir = Dir::new("paper");
    for m in PAPER {
        let csv = dir.join(&format!("{m}.csv"));
        let bag = dir.join(&format!("{m}.mcap"));
        simulate(m, &csv);
        python_bag(&csv, &bag, &[]);
        let from_csv = analyze(&csv, &[]);
        let from_bag = analyze(&bag, &[]);
        assert_eq!(detected(&from_bag), detected(&from_csv), "motion {m}");
        // a uniform bag is read as it is: the same numbers, the free-flyer
        // placed where the generator had it
        let r = &from_bag["bag"];
        assert_eq!(r["stamps"], "header", "{m}: {r}");
        assert!(r["resampled"].is_null(), "{m}: {r}");
        assert_eq!(r["free_flyer"]["source"], "placed", "{m}: {r}");
        assert_eq!(r["messages"], csv_columns(&csv).1.len(), "{m}");
        assert_close(&numbers(&from_bag), &numbers(&from_csv), 1e-9, m);
        // and live: the stream gives the same timeline from both
        let live = |f: &Path| -> Vec<(f64, Vec<String>)> {
            let o = revctl(&["analyze", "--live", "--json", f.to_str().unwrap()]);
            assert!(
                o.status.success(),
                "analyze --live {}: {}",
                f.display(),
                text(&o.stderr)
            );
            text(&o.stdout)
                .lines()
                .map(|l| {
                    let v: Value = serde_json::from_str(l).expect("a JSON line");
                    let mut names: Vec<String> = v["active"]
                        .as_array()
                        .expect("active")
                        .iter()
                        .map(|x| x.as_str().expect("a name").to_owned())
                        .collect();
                    names.sort();
                    (v["t"].as_f64().expect("t"), names)
                })
                .collect()
        };
        let (a, b) = (live(&csv), live(&bag));
        assert!(!a.is_empty(), "{m}: no live hypothesis");
        assert_eq!(
            a.len(),
            b.len(),
            "{m}: live hypotheses from the CSV and the bag"
        );
        for (x, y) in a.iter().zip(&b) {
            assert!(
                (x.0 - y.0).abs() < 1e-9 && x.1 == y.1,
                "{m}: live {x:?} from the CSV, {y:?} from the bag"
            );
        }
        let mut want = detected(&from_csv);
        want.sort();
        assert_eq!(
            a.last().unwrap().1,
            want,
            "{m}: the last live hypothesis and analyze's"
        );
    }
}

#[test]
fn shuffled_joint_order_and_extra_joints_make_no_difference() {
    let dir = Dir::new("shuffle");
    for m in ["2b", "4a"] {
        let csv = dir.join(&format!("{m}.csv"));
        simulate(m, &csv);
        let plain = dir.join(&format!("{m}.mcap"));
        let mixed = dir.join(&format!("{m}-mixed.mcap"));
        python_bag(&csv, &plain, &[]);
        python_bag(&csv, &mixed, &["--shuffle", "7", "--extra", "3"]);
        let a = analyze(&plain, &[]);
        let b = analyze(&mixed, &[]);
        // the same values reach the recogniser: the very same numbers
        assert_eq!(numbers(&a), numbers(&b), "motion {m}");
        assert_eq!(detected(&a), detected(&b), "motion {m}");
        assert_eq!(
            b["bag"]["ignored"],
            serde_json::json!(["extra_joint_0", "extra_joint_1", "extra_joint_2"]),
            "{m}: {}",
            b["bag"]
        );
        assert_eq!(a["bag"]["ignored"], serde_json::json!([]));
    }
}

#[test]
fn stamps_jittered_by_a_tenth_of_the_period_are_resampled_and_give_the_same_tasks() {
    let dir = Dir::new("jitter");
    for (k, m) in PAPER.iter().enumerate() {
        let csv = dir.join(&format!("{m}.csv"));
        let bag = dir.join(&format!("{m}.mcap"));
        simulate(m, &csv);
        let seed = (k + 1).to_string();
        python_bag(&csv, &bag, &["--jitter", "0.1", "--seed", &seed]);
        let from_csv = analyze(&csv, &[]);
        let from_bag = analyze(&bag, &[]);
        assert_eq!(detected(&from_bag), detected(&from_csv), "motion {m}");
        let r = &from_bag["bag"];
        let jitter = r["jitter_max"].as_f64().unwrap();
        // uniform in ±0.1 periods: the largest of 600 is near 0.1 (the
        // fitted grid may sit a little off the true one)
        assert!(jitter > 0.08 && jitter < 0.12, "{m}: jitter {jitter}");
        let messages = r["messages"].as_u64().unwrap();
        let grid = r["resampled"].as_u64().expect("resampled");
        assert!(
            messages.abs_diff(grid) <= 1,
            "{m}: {messages} messages, grid {grid}"
        );
        let period = r["period"].as_f64().unwrap();
        assert!((period - 0.005).abs() < 5e-6, "{m}: period {period}");
    }
}

#[test]
fn a_base_pose_topic_gives_the_recorded_free_flyer() {
    let dir = Dir::new("base");
    let csv = dir.join("4a.csv");
    simulate("4a", &csv);
    let from_csv = analyze(&csv, &[]);
    for (kind, topic) in [("pose", "/base_pose"), ("odometry", "/odom")] {
        let bag = dir.join(&format!("4a-{kind}.mcap"));
        python_bag(&csv, &bag, &["--base", kind, topic]);
        let with = analyze(&bag, &["--base-topic", topic]);
        let ff = &with["bag"]["free_flyer"];
        assert_eq!(ff["source"], "topic", "{ff}");
        assert_eq!(ff["topic"], topic, "{ff}");
        assert_eq!(ff["poses"], 601, "{ff}");
        assert_eq!(detected(&with), detected(&from_csv), "{kind}");
        assert_close(&numbers(&with), &numbers(&from_csv), 1e-9, kind);
        // without the flag: placed, and the pose topic is pointed out
        let without = analyze(&bag, &[]);
        assert_eq!(without["bag"]["free_flyer"]["source"], "placed");
        assert_eq!(without["bag"]["pose_topics"], serde_json::json!([topic]));
    }
}

#[test]
fn unstamped_joint_states_are_timed_by_their_log_time() {
    let dir = Dir::new("unstamped");
    let csv = dir.join("3a.csv");
    let bag = dir.join("3a.mcap");
    simulate("3a", &csv);
    python_bag(&csv, &bag, &["--no-stamps", "--compression", "none"]);
    let v = analyze(&bag, &[]);
    assert_eq!(v["bag"]["stamps"], "log_time");
    assert_eq!(detected(&v), detected(&analyze(&csv, &[])));
    let o = revctl(&["analyze", bag.to_str().unwrap()]);
    assert!(
        text(&o.stdout).contains("stamps from the log time (601 messages have no header.stamp)"),
        "{}",
        text(&o.stdout)
    );
}

#[test]
fn bags_that_cannot_be_the_motion_are_one_line_of_error_and_exit_code_2() {
    let dir = Dir::new("errors");
    let csv = dir.join("2b.csv");
    simulate("2b", &csv);
    let at = |f: &str| dir.join(f).to_str().unwrap().to_owned();

    python_bag(
        &csv,
        &dir.join("missing.mcap"),
        &["--drop", "RARM_JOINT3", "--drop", "HEAD_JOINT1"],
    );
    refused(
        &["analyze", &at("missing.mcap")],
        &[
            "message 1 of topic '/joint_states' lacks 2 of the 30 joints of robot",
            "HEAD_JOINT1",
            "RARM_JOINT3",
        ],
    );

    python_bag(&csv, &dir.join("whole.mcap"), &[]);
    let bytes = std::fs::read(dir.join("whole.mcap")).unwrap();
    for cut in [bytes.len() * 3 / 5, bytes.len() - 3, 5] {
        std::fs::write(dir.join("cut.mcap"), &bytes[..cut]).unwrap();
        refused(
            &["analyze", &at("cut.mcap")],
            &["cut.mcap", "not a readable MCAP file"],
        );
    }

    refused(
        &[
            "analyze",
            &at("whole.mcap"),
            "--topic",
            "/robot/joint_states",
        ],
        &[
            "no topic '/robot/joint_states' in the bag",
            "/joint_states (sensor_msgs/msg/JointState)",
        ],
    );

    python_bag(&csv, &dir.join("string.mcap"), &["--wrong-type"]);
    refused(
        &["analyze", &at("string.mcap")],
        &["topic '/joint_states' carries std_msgs/msg/String, not sensor_msgs/msg/JointState"],
    );

    python_bag(&csv, &dir.join("empty.mcap"), &["--empty-positions", "17"]);
    refused(
        &["analyze", &at("empty.mcap")],
        &["message 17 of topic '/joint_states' has an empty position array"],
    );

    python_bag(
        &csv,
        &dir.join("other.mcap"),
        &["--other-topic", "/chatter"],
    );
    refused(
        &["analyze", &at("other.mcap"), "--base-topic", "/chatter"],
        &["topic '/chatter' carries std_msgs/msg/String, not geometry_msgs/msg/PoseStamped or nav_msgs/msg/Odometry"],
    );
    refused(
        &["analyze", &at("other.mcap"), "--base-topic", "/odom"],
        &[
            "no topic '/odom' in the bag",
            "/chatter (std_msgs/msg/String)",
        ],
    );

    refused(
        &["analyze", csv.to_str().unwrap(), "--topic", "/joint_states"],
        &["--topic and --base-topic apply to ROS 2 bags (.mcap) only"],
    );
    std::fs::write(dir.join("text.mcap"), "t,a\n0,1\n").unwrap();
    refused(
        &["analyze", &at("text.mcap")],
        &["not a readable MCAP file"],
    );
}

/// The recording's values by column.
fn csv_columns(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let rec = revctl::recording::Recording::parse(&text).unwrap();
    (rec.columns, rec.rows)
}

#[test]
fn bags_of_simulate_read_back_in_python_with_the_recordings_values_bit_for_bit() {
    let dir = Dir::new("simulate");
    let csv = dir.join("5a.csv");
    let bag = dir.join("5a.mcap");
    simulate("5a", &csv);
    simulate("5a", &bag);
    let v: Value = serde_json::from_str(&bag_tool(&["dump", bag.to_str().unwrap()])).unwrap();
    let (columns, rows) = csv_columns(&csv);
    let js = v["joint_states"].as_array().unwrap();
    let poses = v["base_poses"].as_array().unwrap();
    assert_eq!(js.len(), rows.len());
    assert_eq!(poses.len(), rows.len());
    for (k, (m, row)) in js.iter().zip(&rows).enumerate() {
        let stamp = m["stamp_ns"].as_i64().unwrap();
        assert_eq!(stamp, (row[0] * 1e9).round() as i64, "sample {k}");
        for (name, x) in m["name"]
            .as_array()
            .unwrap()
            .iter()
            .zip(m["position_bits"].as_array().unwrap())
        {
            let c = columns
                .iter()
                .position(|c| c == name.as_str().unwrap())
                .unwrap();
            assert_eq!(x.as_u64().unwrap(), row[c].to_bits(), "sample {k}, {name}");
        }
        assert_eq!(m["name"].as_array().unwrap().len(), columns.len() - 8);
        let pose = poses[k]["pose_bits"].as_array().unwrap();
        for (i, x) in pose.iter().enumerate() {
            assert_eq!(
                x.as_u64().unwrap(),
                row[1 + i].to_bits(),
                "sample {k}, root {i}"
            );
        }
        assert_eq!(poses[k]["frame_id"], "world");
    }
    let meta = &v["metadata"]["revctl"];
    assert_eq!(meta["scenario"], "5a", "{meta}");
    assert_eq!(
        v["channels"]["/joint_states"]["schema"],
        "sensor_msgs/msg/JointState"
    );
    assert_eq!(v["channels"]["/joint_states"]["schema_encoding"], "ros2msg");
    // and revctl reads its own bag with the metadata's reference stack
    let o = revctl(&["analyze", bag.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        text(&o.stdout).contains("match: detected = reference"),
        "{}",
        text(&o.stdout)
    );
}
