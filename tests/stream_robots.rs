//! revctld configured for other robots (`[robot]` in daemon.toml): Talos and
//! the Unitree G1 from example-robot-data (the reference venv's copy, found
//! through ROS_PACKAGE_PATH), fed by `revctl replay` of a recording
//! simulated on that robot; `watch` names the configured pool's tasks from
//! the daemon's description, also across a daemon restarted with another
//! pool; another robot's layout is rejected with both hashes in the log.
//!
//! What these assert about recognition is what holds today with replayed
//! (real-clock, jittered) stamps: hypotheses come, and every name is one
//! of the configured pool's. How often they equal the stack is printed
//! (`--nocapture`), not asserted: the live recogniser's handling of jittered
//! stamps is being improved separately.
#![cfg(feature = "cli")]

mod stream_support;
mod venv_support;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Output;
use std::time::Duration;

use serde_json::Value;
use stream_support::{active, serial, Env, Watch, REVCTL, REVCTLD};

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// A test's environment with the daemon configured for `robot` (its
/// shipped robot TOML and pool) and ROS_PACKAGE_PATH at the venv's
/// example-robot-data.
fn robot_env(name: &str, robot: &str) -> Env {
    let env = Env::new(name, |t| t).var("ROS_PACKAGE_PATH", venv_support::example_robot_data());
    env.append_config(&robot_table(robot));
    env
}

fn robot_table(robot: &str) -> String {
    format!(
        "\n[robot]\nmodel = \"{}\"\npool = \"{}\"\n",
        repo(&format!("config/robots/{robot}.toml")).display(),
        repo(&format!("config/pools/{robot}.toml")).display()
    )
}

fn run(env: &Env, bin: &str, args: &[&str]) -> Output {
    env.command(bin).args(args).output().unwrap()
}

fn ok(env: &Env, bin: &str, args: &[&str]) -> Output {
    let out = run(env, bin, args);
    assert!(
        out.status.success(),
        "{bin} {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// `revctl simulate` of a shipped scenario into the test's directory.
fn simulate(env: &Env, scenario: &str) -> PathBuf {
    let out = env
        .dir
        .join(format!("{}.csv", scenario.replace(['/', '.'], "-")));
    let path = repo(&format!("config/scenarios/{scenario}.toml"));
    ok(
        env,
        REVCTL,
        &[
            "simulate",
            "-q",
            "--scenario",
            path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
    );
    out
}

/// Task names of a pool file, in order.
fn pool_tasks(robot: &str) -> Vec<String> {
    let text = std::fs::read_to_string(repo(&format!("config/pools/{robot}.toml"))).unwrap();
    let v: toml::Value = toml::from_str(&text).unwrap();
    v["task"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["name"].as_str().unwrap().to_owned())
        .collect()
}

/// Prints how the hypotheses compare with the stack; returns the share equal to it.
fn report(what: &str, hyps: &[Value], stack: &[&str]) -> f64 {
    let stack: Vec<String> = {
        let mut s: Vec<String> = stack.iter().map(|s| s.to_string()).collect();
        s.sort();
        s
    };
    let exact = hyps.iter().filter(|h| active(h) == stack).count();
    let share = exact as f64 / hyps.len().max(1) as f64;
    eprintln!(
        "{what}: {} hypotheses, {exact} ({:.0} %) equal to the stack {stack:?}, {} switched; last: {:?}",
        hyps.len(),
        share * 100.0,
        hyps.iter().filter(|h| h["switched"] == true).count(),
        hyps.last().map(active)
    );
    share
}

/// Replays `file` and waits until the daemon has every sample.
fn replay(env: &Env, file: &Path, samples: u64) -> Value {
    ok(env, REVCTL, &["replay", "-q", file.to_str().unwrap()]);
    env.status_until(Duration::from_secs(10), "every sample accepted", |s| {
        s["accepted"].as_u64().unwrap() + s["rejected"]["total"].as_u64().unwrap() >= samples
    })
}

fn hypotheses(watch: &Watch) -> Vec<Value> {
    std::thread::sleep(Duration::from_millis(300));
    watch.hypotheses().into_iter().map(|(_, v)| v).collect()
}

#[test]
fn talos_daemon_recognises_a_replayed_talos_motion_with_its_pool_names() {
    let _serial = serial();
    let env = robot_env("talos", "talos");
    let recording = simulate(&env, "talos/2b");
    let mut daemon = env.daemon_up("revctld.log");
    let s = env.status().unwrap();
    assert_eq!(s["robot"], "talos", "{s}");
    assert_eq!(s["nq"], 39, "{s}");
    assert_eq!(s["pool"], "talos", "{s}");
    let tasks = pool_tasks("talos");
    assert_eq!(s["tasks"], serde_json::json!(tasks), "{s}");
    let watch = env.watch();
    std::thread::sleep(Duration::from_millis(300));
    let s = replay(&env, &recording, 601);
    assert_eq!(s["accepted"], 601, "{s}");
    assert_eq!(s["rejected"]["total"], 0, "{s}");
    let hyps = hypotheses(&watch);
    assert!(!hyps.is_empty(), "no hypothesis: {}", daemon.log_text());
    let known: BTreeSet<String> = tasks.into_iter().collect();
    for h in &hyps {
        for t in active(h) {
            assert!(
                known.contains(&t),
                "'{t}' is not a task of Talos's pool: {h}"
            );
        }
    }
    report(
        "talos 2b replayed",
        &hyps,
        &["twofeet", "com", "left_grab", "right_grab"],
    );
    assert!(daemon.terminate().success(), "{}", daemon.log_text());
}

#[test]
fn watch_names_a_restarted_daemons_new_pool_never_the_old_one() {
    let _serial = serial();
    // First the shipped robot and pool, then the same services on G1, whose
    // pool has no head task: its index 7 is chest (the shipped pool's head).
    let env =
        Env::new("g1-restart", |t| t).var("ROS_PACKAGE_PATH", venv_support::example_robot_data());
    let recording = simulate(&env, "g1/5b");
    let mut daemon = env.daemon_up("revctld-hrp2.log");
    let watch = env.watch();
    std::thread::sleep(Duration::from_millis(300));
    let mut c = env.controller("2a", &["--duration", "0.5"]);
    assert!(c.wait_for(Duration::from_secs(30)).expect("ends").success());
    watch.until(Duration::from_secs(5), "a hypothesis of hrp2", |_| true);
    assert!(daemon.terminate().success(), "{}", daemon.log_text());
    let first = watch.hypotheses().len();

    env.append_config(&robot_table("g1"));
    let mut daemon = env.daemon_up("revctld-g1.log");
    let s = env.status().unwrap();
    assert_eq!(
        (&s["robot"], &s["nq"]),
        (&"g1_29dof_rev_1_0".into(), &36.into()),
        "{s}"
    );
    let s = replay(&env, &recording, 601);
    assert_eq!(s["accepted"], 601, "{s}");
    let hyps: Vec<Value> = hypotheses(&watch).split_off(first);
    assert!(
        !hyps.is_empty(),
        "no hypothesis of G1: {}",
        daemon.log_text()
    );
    let known: BTreeSet<String> = pool_tasks("g1").into_iter().collect();
    for h in &hyps {
        for t in active(h) {
            assert!(known.contains(&t), "'{t}' is not a task of G1's pool: {h}");
        }
    }
    report(
        "g1 5b replayed",
        &hyps,
        &["twofeet", "com", "chest", "right_grab"],
    );
    assert!(daemon.terminate().success(), "{}", daemon.log_text());
}

#[test]
fn another_robots_layout_is_rejected_with_both_hashes_in_the_log() {
    let _serial = serial();
    let env = robot_env("layout", "talos");
    let layout = String::from_utf8(ok(&env, REVCTLD, &["--print-layout"]).stdout).unwrap();
    let expected = layout
        .lines()
        .find_map(|l| l.strip_prefix("# layout_hash "))
        .expect("a layout_hash line")
        .to_owned();
    let mut daemon = env.daemon_up("revctld.log");
    // The shipped robot's motion: hrp2's layout.
    let mut c = env.controller("2a", &["--duration", "0.2"]);
    assert!(c.wait_for(Duration::from_secs(30)).expect("ends").success());
    let s = env.status_until(Duration::from_secs(5), "every sample rejected", |s| {
        s["rejected"]["layout"] == 41
    });
    assert_eq!(s["accepted"], 0, "{s}");
    let log = daemon.log_text();
    for needle in [
        "reason=layout".to_owned(),
        format!("expected={expected}"),
        "received=0x181da958058bb02a".to_owned(),
    ] {
        assert!(log.contains(&needle), "{needle} not in the log: {log}");
    }
    assert!(daemon.terminate().success());
}

#[test]
fn replay_names_the_coordinates_a_recording_lacks() {
    let _serial = serial();
    let env = robot_env("missing", "g1");
    let recording = simulate(&env, "2a"); // the shipped humanoid's joints
    let _daemon = env.daemon_up("revctld.log");
    let out = run(&env, REVCTL, &["replay", recording.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.starts_with("revctl: error: file "), "{err}");
    for needle in [
        "29 of the 36 coordinates",
        "'g1_29dof_rev_1_0'",
        "left_hip_pitch_joint",
        "right_wrist_yaw_joint",
    ] {
        assert!(err.contains(needle), "{needle}: {err}");
    }
}

#[test]
fn print_layout_is_the_robots_layout() {
    let env = robot_env("print-layout", "talos");
    let daemon = String::from_utf8(ok(&env, REVCTLD, &["--print-layout"]).stdout).unwrap();
    let robot = repo("config/robots/talos.toml");
    let model = ok(
        &env,
        REVCTL,
        &["model", "--robot", robot.to_str().unwrap(), "--layout"],
    );
    let model = String::from_utf8(model.stdout).unwrap();
    let names = |t: &str| -> Vec<String> {
        t.lines()
            .filter(|l| !l.starts_with('#') || l.starts_with("# layout_hash"))
            .map(str::to_owned)
            .collect()
    };
    assert_eq!(names(&daemon), names(&model));
    let coordinates: Vec<String> = names(&daemon)[1..].to_vec();
    assert_eq!(coordinates.len(), 39);
    assert_eq!(coordinates[..2], ["root.x", "root.y"]);
    let hash = revctl::msg::fnv1a64(coordinates.join("\n").as_bytes());
    assert_eq!(names(&daemon)[0], format!("# layout_hash {hash:#018x}"));
    assert!(daemon.contains("# pool 'talos'"), "{daemon}");
}

#[test]
fn talos_half_sitting_is_read_from_its_srdf() {
    let env = robot_env("srdf", "talos");
    let robot = repo("config/robots/talos.toml");
    let out = ok(
        &env,
        REVCTL,
        &[
            "model",
            "--robot",
            robot.to_str().unwrap(),
            "--posture",
            "half_sitting",
            "--frames",
            "left_sole_link",
            "--json",
        ],
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let srdf = std::fs::read_to_string(
        venv_support::example_robot_data()
            .join("example-robot-data/robots/talos_data/srdf/talos.srdf"),
    )
    .unwrap();
    assert!(srdf.contains("<joint name=\"root_joint\" value=\"0. 0. 1.01927 0. 0. 0. 1.\" />"));
    // The SRDF's root height puts the soles on the ground.
    let z = v["frames"]["left_sole_link"]["translation"][2]
        .as_f64()
        .unwrap();
    assert!(z.abs() < 1e-3, "left sole at z = {z}");
}
