//! Issue 15, end to end over iceoryx2 with the real binaries: a bag made by
//! Python's `mcap-ros2-support` is replayed into `revctld` (`revctl replay
//! FILE.mcap`) while `revctl record` writes what the daemon sees and says;
//! Python's MCAP reader (scripts/bag_tool.py dump) then reads the recording:
//! its joint states are the replayed values bit for bit, its hypotheses
//! validate against the JSON schema in the file and are those `revctl
//! watch` received, its metadata names the daemon's robot; and `revctl
//! analyze` reads it back.
#![cfg(feature = "cli")]

mod stream_support;
mod venv_support;

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use serde_json::Value;
use stream_support::{serial, Env, Proc, REVCTL};
use venv_support::{python, ROOT};

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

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

fn dump(bag: &Path) -> Value {
    serde_json::from_str(&bag_tool(&["dump", bag.to_str().unwrap()])).expect("dump JSON")
}

/// Each joint's positions over the messages, by name (bits).
fn by_joint(v: &Value) -> std::collections::BTreeMap<String, Vec<u64>> {
    let mut out = std::collections::BTreeMap::<String, Vec<u64>>::new();
    for m in v["joint_states"].as_array().unwrap() {
        let names = m["name"].as_array().unwrap();
        let bits = m["position_bits"].as_array().unwrap();
        assert_eq!(names.len(), bits.len());
        for (n, b) in names.iter().zip(bits) {
            out.entry(n.as_str().unwrap().to_owned())
                .or_default()
                .push(b.as_u64().unwrap());
        }
    }
    out
}

#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "an unoptimised daemon cannot keep up with 200 Hz: cargo test --release"
)]
fn a_bag_replayed_into_the_daemon_is_recorded_and_read_back_by_another_mcap_reader() {
    let _serial = serial();
    let env = Env::new("record", |t| t);
    let csv = env.dir.join("2b.csv");
    let source = env.dir.join("2b.mcap");
    let recorded = env.dir.join("recorded.mcap");
    let o = env
        .command(REVCTL)
        .args(["simulate", "-q", "--scenario"])
        .arg(Path::new(ROOT).join("config/scenarios/2b.toml"))
        .arg("--out")
        .arg(&csv)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    // shuffled joints and extra ones: the replay sends the robot's order
    bag_tool(&[
        "write",
        csv.to_str().unwrap(),
        source.to_str().unwrap(),
        "--shuffle",
        "5",
        "--extra",
        "2",
    ]);

    let mut daemon = env.daemon_up("revctld.log");
    let watch = env.watch();
    let mut child = env
        .command(REVCTL)
        .arg("record")
        .arg(&recorded)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start revctl record");
    let (tx, rx) = mpsc::channel();
    let stderr = child.stderr.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            tx.send(line).ok();
        }
    });
    let mut record = Proc { child, log: None };
    let started = rx
        .recv_timeout(Duration::from_secs(10))
        .expect("revctl record says it records");
    assert!(started.contains("recording robot hrp2"), "{started}");

    let o = env
        .command(REVCTL)
        .arg("replay")
        .arg(&source)
        .output()
        .unwrap();
    assert!(o.status.success(), "replay: {}", text(&o.stderr));
    let said = text(&o.stderr);
    assert!(said.contains("replayed 601 samples"), "{said}");
    assert!(
        said.contains("2 joints not in the robot, ignored: extra_joint_0, extra_joint_1"),
        "{said}"
    );
    env.status_until(Duration::from_secs(5), "all 601 samples accepted", |s| {
        s["accepted"] == 601
    });
    std::thread::sleep(Duration::from_millis(300));
    let status = record.terminate();
    assert!(status.success(), "record: {status}");
    let summary: Vec<String> = rx.try_iter().collect();
    let summary = summary.join("\n");
    assert!(summary.contains("601 joint states and"), "{summary}");

    let v = dump(&recorded);
    let src = dump(&source);
    // the joint states: the replayed values, bit for bit, in time order
    let js = v["joint_states"].as_array().unwrap();
    assert_eq!(js.len(), 601);
    let mut expected = by_joint(&src);
    expected.retain(|k, _| !k.starts_with("extra_joint"));
    assert_eq!(by_joint(&v), expected);
    let stamps: Vec<i64> = js.iter().map(|m| m["stamp_ns"].as_i64().unwrap()).collect();
    assert!(stamps.windows(2).all(|w| w[0] < w[1]));
    let logs: Vec<u64> = js.iter().map(|m| m["log_time"].as_u64().unwrap()).collect();
    assert!(logs.windows(2).all(|w| w[0] < w[1]));
    // the free-flyer the replay placed, where the generator had it
    let poses = v["base_poses"].as_array().unwrap();
    assert_eq!(poses.len(), 601);
    let rec = revctl::recording::Recording::parse(&std::fs::read_to_string(&csv).unwrap()).unwrap();
    for (p, row) in poses.iter().zip(&rec.rows) {
        for (i, b) in p["pose_bits"].as_array().unwrap().iter().enumerate() {
            let x = f64::from_bits(b.as_u64().unwrap());
            assert!(
                (x - row[1 + i]).abs() < 1e-9,
                "root {i}: {x} vs {}",
                row[1 + i]
            );
        }
    }

    // the hypotheses: valid against the file's schema (dump checks each),
    // and those watch received, name for name
    assert_eq!(v["hypothesis_schema"]["name"], "revctl.Hypothesis");
    let hyps = v["hypotheses"].as_array().unwrap();
    assert!(hyps.len() >= 20, "{} hypotheses", hyps.len());
    let watched = watch.hypotheses();
    let mut compared = 0;
    for h in hyps {
        let m = &h["message"];
        let tasks = m["tasks"].as_object().unwrap();
        assert_eq!(tasks.len(), 9, "{m}");
        let active: Vec<&str> = m["active"]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| a.as_str().unwrap())
            .collect();
        for (name, t) in tasks {
            assert_eq!(
                t["active"].as_bool().unwrap(),
                active.contains(&name.as_str()),
                "{m}"
            );
        }
        if let Some((_, w)) = watched.iter().find(|(_, w)| w["seq"] == m["seq"]) {
            assert_eq!(w["active"], m["active"], "seq {}", m["seq"]);
            assert_eq!(w["residues"], m["residues"], "seq {}", m["seq"]);
            assert_eq!(w["window"][0], m["window"]["start_ns"]);
            compared += 1;
        }
    }
    assert!(compared >= 20, "{compared} hypotheses also seen by watch");

    let meta = &v["metadata"]["revctl"];
    let o = env
        .command(REVCTL)
        .args(["model", "--layout", "--json"])
        .output()
        .unwrap();
    let layout: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(meta["layout_hash"], layout["layout_hash"], "{meta}");
    assert_eq!(meta["robot"], "hrp2");
    assert_eq!(meta["pool"], "humanoid");
    assert_eq!(meta["base_topic"], "/revctl/base_pose");

    // and revctl reads its recording back
    let o = env
        .command(REVCTL)
        .args(["analyze", "--json", "--base-topic", "/revctl/base_pose"])
        .arg(&recorded)
        .output()
        .unwrap();
    assert!(o.status.success(), "analyze: {}", text(&o.stderr));
    let a: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(a["bag"]["messages"], 601, "{}", a["bag"]);
    assert_eq!(a["bag"]["free_flyer"]["source"], "topic");
    assert!(daemon.terminate().success(), "{}", daemon.log_text());
}
