//! The Python examples (examples/python/, iceoryx2 from PyPI in the
//! reference venv: scripts/setup-venv.sh) against the real revctld: the
//! controller publishes a recording (layout from the daemon's description,
//! or from `revctld --print-layout`), the listener prints the hypotheses
//! with the daemon's task names.
#![cfg(feature = "cli")]

mod stream_support;
mod venv_support;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use stream_support::{serial, Env, Proc, REVCTL, REVCTLD};

fn example(env: &Env, script: &str) -> Command {
    let mut c = env.command(venv_support::python().to_str().unwrap());
    c.arg(
        Path::new(venv_support::ROOT)
            .join("examples/python")
            .join(script),
    );
    c
}

/// Motion 2b simulated into `env`'s directory as `name`, with `extra`
/// simulate arguments.
fn record_2b(env: &Env, name: &str, extra: &[&str]) -> std::path::PathBuf {
    let recording = env.dir.join(name);
    let out = env
        .command(REVCTL)
        .args(["simulate", "-q", "--scenario"])
        .arg(Path::new(venv_support::ROOT).join("config/scenarios/2b.toml"))
        .args(extra)
        .arg("--out")
        .arg(&recording)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    recording
}

/// controller.py publishes `recording` (with `extra` arguments), and ends well.
fn publish(env: &Env, recording: &Path, extra: &[&str]) {
    let out = example(env, "controller.py")
        .arg(recording)
        .args(extra)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "controller.py: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn python_controller_feeds_revctld_and_the_listener_names_the_tasks() {
    let _serial = serial();
    let env = Env::new("python", |t| t);
    let recording = record_2b(&env, "2b.csv", &[]);
    let mut daemon = env.daemon_up("revctld.log");
    let log = env.dir.join("listener.log");
    let listener = example(&env, "listener.py")
        .args(["--count", "20"])
        .stdout(std::fs::File::create(&log).unwrap())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let mut listener = Proc {
        child: listener,
        log: Some(log),
    };
    std::thread::sleep(Duration::from_millis(500));

    publish(&env, &recording, &[]);
    let s = env.status_until(Duration::from_secs(5), "every sample accepted", |s| {
        s["accepted"] == 601
    });
    assert_eq!(s["rejected"]["total"], 0, "{s}");
    assert_eq!(s["sessions"], 1, "{s}");
    let status = listener
        .wait_for(Duration::from_secs(10))
        .expect("listener.py stops after 20 hypotheses");
    assert!(status.success(), "listener.py: {}", listener.log_text());
    let lines = listener.log_text();
    let pool = [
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
    assert_eq!(lines.lines().count(), 20, "{lines}");
    for line in lines.lines() {
        let (_, tasks) = line.split_once(": ").expect("'seq samples: tasks'");
        assert!(
            tasks.split(' ').all(|t| pool.contains(&t)),
            "names from the pool: {line}"
        );
    }

    // The layout from `revctld --print-layout` instead of the description:
    // a second session of the same motion.
    let layout = env.dir.join("layout.txt");
    let out = env.command(REVCTLD).arg("--print-layout").output().unwrap();
    std::fs::write(&layout, &out.stdout).unwrap();
    publish(&env, &recording, &["--layout", layout.to_str().unwrap()]);
    let s = env.status_until(Duration::from_secs(5), "the second run", |s| {
        s["accepted"] == 1202
    });
    assert_eq!(s["rejected"]["total"], 0, "{s}");
    assert!(s["hypotheses"].as_u64() > Some(20), "{s}");
    assert!(daemon.terminate().success(), "{}", daemon.log_text());
}

/// A recording with velocity columns: controller.py sends them with
/// `FLAG_VELOCITIES`, and the daemon's hypotheses describe the motion up to
/// the sample before the newest (the velocities' own lag) where on the
/// angles alone, at 1 mrad, they lag by the smoothing (40 ms at 200 Hz).
#[test]
fn python_controller_sends_measured_velocities() {
    let _serial = serial();
    let env = Env::new("python-v", |t| t);
    let recording = record_2b(
        &env,
        "2b-v.csv",
        &[
            "--noise",
            "0.001",
            "--velocities",
            "--velocity-noise",
            "0.005",
            "--seed",
            "1",
        ],
    );
    let mut daemon = env.daemon_up("revctld.log");
    let mut watch = env.watch();
    std::thread::sleep(Duration::from_millis(500));
    publish(&env, &recording, &[]);
    let s = env.status_until(Duration::from_secs(5), "every sample accepted", |s| {
        s["accepted"] == 601
    });
    assert_eq!(s["rejected"]["total"], 0, "{s}");
    std::thread::sleep(Duration::from_millis(300));
    let hyps: Vec<serde_json::Value> = watch.hypotheses().into_iter().map(|(_, v)| v).collect();
    watch.proc.terminate();
    assert!(hyps.len() > 100, "{} hypotheses", hyps.len());
    // a lag of one sample: the window ends after the newest sample, and at
    // or after the sample the hypothesis before described (the stamps are
    // send times, time.sleep pacing: compared with each other, not with a
    // period, so that a stalled controller does not fail the test)
    let stamp = |h: &serde_json::Value| h["stamp_ns"].as_u64().unwrap();
    let end = |h: &serde_json::Value| h["window"][1].as_u64().unwrap();
    for h in &hyps {
        assert!(end(h) < stamp(h), "no lag: {h}");
        assert_eq!(h["measured_velocities"], true, "{h}");
    }
    for w in hyps.windows(2) {
        assert!(
            end(&w[1]) >= stamp(&w[0]),
            "more than one sample's lag: {} then {}",
            w[0],
            w[1]
        );
    }
    let last = stream_support::active(hyps.last().unwrap());
    assert_eq!(
        last,
        ["com", "left_grab", "right_grab", "twofeet"],
        "{:?}",
        hyps.last()
    );
    assert!(daemon.terminate().success(), "{}", daemon.log_text());
}
