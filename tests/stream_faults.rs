//! Bad input to the live pipeline, with the real binaries over iceoryx2:
//! faulty samples are rejected and counted by reason while the daemon keeps
//! serving, a late one is taken and the slots it skipped filled (and
//! counted); a malformed daemon.toml is refused naming the key; a second
//! daemon on the same services is refused; no daemon → `status` exit 1.
#![cfg(feature = "cli")]

mod stream_support;

use std::time::Duration;

use stream_support::{serial, Env, REVCTL, REVCTLD};

#[test]
fn faulty_samples_are_rejected_by_reason_and_the_daemon_keeps_serving() {
    let _serial = serial();
    let env = Env::new("faults", |t| t);
    let mut daemon = env.daemon_up("revctld.log");
    for fault in ["nan", "nq", "layout", "backwards", "quaternion", "late"] {
        env.inject(fault);
    }
    // 6 injections × (10 good + 1 faulty or late + 10 good).
    let s = env.status_until(Duration::from_secs(5), "every injected sample seen", |s| {
        s["accepted"].as_u64().unwrap() + s["rejected"]["total"].as_u64().unwrap() == 126
    });
    let r = &s["rejected"];
    assert_eq!(
        (&r["nan"], &r["nq"], &r["layout"], &r["time"], &r["other"]),
        (&1.into(), &1.into(), &1.into(), &1.into(), &1.into()),
        "{s}"
    );
    assert_eq!(s["accepted"], 121, "{s}");
    assert_eq!(s["dropped"], 0, "{s}");
    // the slot of each rejected sample (the good one after it comes two
    // periods after the one before) and the late sample's two
    assert_eq!(s["filled"], 5 + 2, "{s}");
    // Keeps serving: a real motion afterwards is recognised.
    let mut c = env.controller("1a", &[]);
    assert!(c.wait_for(Duration::from_secs(60)).expect("ends").success());
    env.status_until(Duration::from_secs(5), "the motion after the faults", |x| {
        x["accepted"].as_u64() > Some(600) && x["hypotheses"].as_u64() > Some(100)
    });
    assert!(daemon.alive());
    let log = daemon.log_text();
    for reason in ["nan", "nq", "layout", "time", "other"] {
        assert!(
            log.contains(&format!("reason={reason}")),
            "log names {reason}: {log}"
        );
    }
}

#[test]
fn malformed_daemon_toml_is_refused_naming_the_key() {
    let _serial = serial();
    for (edit, key) in [
        (("seconds = 1.0", "seconds = \"long\""), "window.seconds"),
        (("hop = 1", "hop = 1\nhopp = 2"), "hopp"),
        (("wake = \"event\"", "wake = \"sleep\""), "wake"),
        (
            ("subscriber_buffer = 256", "subscriber_buffer = 0"),
            "capacities.subscriber_buffer",
        ),
    ] {
        let env = Env::new("badconf", |t| t.replace(edit.0, edit.1));
        let out = env
            .command(REVCTLD)
            .arg("--config")
            .arg(&env.config)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{key}: {err}");
        assert!(err.contains(key), "names {key}: {err}");
        assert!(err.contains("daemon.toml"), "names the file: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    }
}

#[test]
fn second_daemon_on_the_same_services_is_refused() {
    let _serial = serial();
    let env = Env::new("two", |t| t);
    let mut first = env.daemon_up("revctld-1.log");
    let mut second = env.daemon("revctld-2.log");
    let status = second
        .wait_for(Duration::from_secs(10))
        .expect("refused quickly");
    assert_eq!(status.code(), Some(2));
    let log = second.log_text();
    assert!(log.contains("another revctld is already running"), "{log}");
    assert!(first.alive());
    assert!(env.status().is_some(), "the first one still answers");
}

#[test]
fn status_without_a_daemon_exits_1_with_a_message() {
    let _serial = serial();
    let env = Env::new("nodaemon", |t| t);
    let t0 = std::time::Instant::now();
    let out = env.command(REVCTL).args(["status"]).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no daemon answers"), "{err}");
    assert!(err.contains(&format!("{}/status", env.prefix)), "{err}");
    assert!(t0.elapsed() < Duration::from_secs(5));
}
