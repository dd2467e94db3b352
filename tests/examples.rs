//! The Rust examples (examples/controller.rs, examples/listener.rs) against
//! the real revctld: the controller publishes motion 2b, the listener
//! prints the hypotheses with the daemon's task names. `cargo test` builds
//! the examples; a test run alone (`--test examples`) builds them first.
#![cfg(feature = "cli")]

mod stream_support;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use stream_support::{serial, Env, Proc};

/// `target/<profile>/examples/<name>`, built if it is not there.
fn example(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("the test's path");
    let profile = exe
        .parent()
        .and_then(Path::parent)
        .expect("target/<profile>/deps");
    let path = profile.join("examples").join(name);
    if !path.is_file() {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut c = Command::new(cargo);
        c.args(["build", "--example", name]);
        if profile.ends_with("release") {
            c.arg("--release");
        }
        let out = c.current_dir(env!("CARGO_MANIFEST_DIR")).output().unwrap();
        assert!(
            out.status.success(),
            "cargo build --example {name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    path
}

#[test]
fn rust_controller_feeds_revctld_and_the_listener_names_the_tasks() {
    let (controller, listener) = (example("controller"), example("listener"));
    let _serial = serial();
    let env = Env::new("examples", |t| t);
    let mut daemon = env.daemon_up("revctld.log");
    let log = env.dir.join("listener.log");
    let child = env
        .command(listener.to_str().unwrap())
        .args(["--count", "20"])
        .stdout(std::fs::File::create(&log).unwrap())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let mut listener = Proc {
        child,
        log: Some(log),
    };
    std::thread::sleep(Duration::from_millis(500));

    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/scenarios/2b.toml");
    let out = env
        .command(controller.to_str().unwrap())
        .arg(&scenario)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "controller: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        String::from_utf8_lossy(&out.stdout),
        "2b: 601 samples sent\n"
    );
    let s = env.status_until(Duration::from_secs(5), "every sample accepted", |s| {
        s["accepted"] == 601
    });
    assert_eq!(s["rejected"]["total"], 0, "{s}");
    assert_eq!(s["sessions"], 1, "{s}");

    let status = listener
        .wait_for(Duration::from_secs(10))
        .expect("the listener stops after 20 hypotheses");
    assert!(status.success(), "listener: {}", listener.log_text());
    let lines = listener.log_text();
    assert_eq!(lines.lines().count(), 20, "{lines}");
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
    for line in lines.lines() {
        let (_, tasks) = line.split_once(": ").expect("'seq samples: tasks'");
        assert!(
            tasks.split(' ').all(|t| pool.contains(&t)),
            "names from the pool: {line}"
        );
    }
    assert!(daemon.terminate().success(), "{}", daemon.log_text());
}
