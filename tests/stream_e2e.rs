//! End to end over iceoryx2 with the real binaries: the example controller
//! (`revctl simulate --publish`) → `revctld` → `revctl watch --json` /
//! `revctl status --json`; restarts of either side; a controller far faster
//! than the daemon.
#![cfg(feature = "cli")]

mod stream_support;

use std::time::{Duration, Instant};

use revctl::ipc::now_ns;
use stream_support::{active, serial, stack_2b, Env};

#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "an unoptimised daemon cannot keep up with 200 Hz: cargo test --release"
)]
fn scenario_2b_at_200_hz_ends_on_2bs_stack() {
    let _serial = serial();
    let env = Env::new("2b", |t| t);
    let mut daemon = env.daemon_up("revctld.log");
    let watch = env.watch();
    std::thread::sleep(Duration::from_millis(300));
    let mut controller = env.controller("2b", &["--rate", "200"]);
    let status = controller
        .wait_for(Duration::from_secs(60))
        .expect("controller ends");
    assert!(status.success(), "controller: {}", controller.log_text());
    let s = env.status_until(Duration::from_secs(5), "all 601 samples accepted", |s| {
        s["accepted"] == 601
    });
    std::thread::sleep(Duration::from_millis(300));
    let hyps = watch.hypotheses();
    assert!(hyps.len() >= 20, "{} hypotheses", hyps.len());
    let last: Vec<Vec<String>> = hyps[hyps.len() - 20..]
        .iter()
        .map(|(_, v)| active(v))
        .collect();
    let hits = last.iter().filter(|a| **a == stack_2b()).count();
    assert!(hits >= 18, "last 20 hypotheses: {last:?}");
    assert_eq!(s["rejected"]["total"], 0, "{s}");
    assert_eq!(s["dropped"], 0, "{s}");
    assert_eq!(s["sessions"], 1, "{s}");
    assert_eq!(active(&s), stack_2b(), "status' current hypothesis");
    assert!(s["latency_us"]["p50"].as_f64().unwrap() > 0.0, "{s}");
    for (_, h) in &hyps {
        let w = h["window"].as_array().unwrap();
        assert!(w[0].as_u64() <= w[1].as_u64() && w[1].as_u64() <= h["stamp_ns"].as_u64());
        assert!(h["latency_us"].as_f64().unwrap() >= 0.0);
        // The smoothing lag, from the wire's stamps.
        let lag = (h["stamp_ns"].as_u64().unwrap() - w[1].as_u64().unwrap()) as f64 * 1e-9;
        let shown = h["lag"].as_f64().unwrap();
        assert!((shown - lag).abs() < 1e-12, "lag {shown} vs {lag}: {h}");
        assert!((0.0..0.2).contains(&shown), "{h}");
    }
    assert!(daemon.alive());
    assert!(daemon.terminate().success(), "{}", daemon.log_text());
}

#[test]
fn controller_killed_and_restarted_resumes_within_a_second() {
    let _serial = serial();
    let env = Env::new("ctl-restart", |t| t);
    let mut daemon = env.daemon_up("revctld.log");
    let watch = env.watch();
    let mut c1 = env.controller("2b", &["--loop"]);
    env.status_until(Duration::from_secs(30), "first controller streaming", |s| {
        s["accepted"].as_u64() > Some(100) && s["hypotheses"].as_u64() > Some(10)
    });
    c1.sigkill();
    let killed_ns = now_ns();
    let _c2 = env.controller("2b", &["--loop"]);
    // The first sample of the new controller: a second session.
    let s = env.status_until(Duration::from_secs(30), "second session", |s| {
        s["sessions"] == 2
    });
    let session_seen = Instant::now();
    let (at, h) = watch.until(
        Duration::from_secs(5),
        "hypothesis of the new session",
        |h| h["window"][0].as_u64() > Some(killed_ns),
    );
    let resumed = at.saturating_duration_since(session_seen);
    assert!(
        resumed < Duration::from_secs(1),
        "first hypothesis {resumed:?} after the new session's first sample: {h}"
    );
    assert!(s["rejected"]["total"] == 0, "{s}");
    assert!(daemon.alive(), "{}", daemon.log_text());
}

#[test]
fn daemon_killed_and_restarted_needs_no_cleanup_and_watch_reconnects() {
    let _serial = serial();
    let env = Env::new("d-restart", |t| t);
    let mut d1 = env.daemon_up("revctld-1.log");
    let watch = env.watch();
    let _controller = env.controller("2b", &["--loop"]);
    watch.until(
        Duration::from_secs(30),
        "hypotheses from the first daemon",
        |_| true,
    );
    let s1 = env.status().expect("first daemon answers");
    d1.sigkill();
    let killed_ns = now_ns();
    // Same services, no manual cleanup: the dead daemon's resources are
    // removed by the new one.
    let mut d2 = env.daemon_up("revctld-2.log");
    let s2 = env.status().expect("second daemon answers");
    assert_ne!(s1["pid"], s2["pid"]);
    // The same `watch` process, never restarted, gets the new daemon's hypotheses.
    watch.until(
        Duration::from_secs(10),
        "hypothesis from the second daemon",
        |h| {
            h["stamp_ns"].as_u64() > Some(killed_ns)
                && h["accepted"].as_u64() < s1["accepted"].as_u64()
        },
    );
    assert!(d2.alive());
    assert!(d2.terminate().success(), "{}", d2.log_text());
}

#[test]
fn controller_faster_than_the_daemon_counts_drops_and_keeps_going() {
    let _serial = serial();
    // A 4-sample subscriber buffer and a controller publishing as fast as it can.
    let env = Env::new("overflow", |t| {
        t.replace("subscriber_buffer = 256", "subscriber_buffer = 4")
    });
    let mut daemon = env.daemon_up("revctld.log");
    // Samples overwritten before the daemon's first one are not seen as
    // gaps; every later loss is: received + dropped ≤ 601 per run. A daemon
    // not scheduled until the controller is done sees only the buffer's last
    // samples, no gap: that run shows nothing, and the controller runs again
    // (a new session each time).
    let seen =
        |s: &serde_json::Value| s["accepted"].as_u64().unwrap() + s["dropped"].as_u64().unwrap();
    let mut runs = 0u64;
    let s = loop {
        runs += 1;
        let mut controller = env.controller("2b", &["--rate", "0"]);
        assert!(controller
            .wait_for(Duration::from_secs(60))
            .expect("ends")
            .success());
        let mut s = env.status().expect("status");
        loop {
            std::thread::sleep(Duration::from_millis(200));
            let next = env.status().expect("status");
            if seen(&next) == seen(&s) {
                break;
            }
            s = next;
        }
        assert!(seen(&s) <= 601 * runs, "{s}");
        assert!(
            s["accepted"].as_u64() >= Some(4 * runs),
            "at least a buffer's worth per run: {s}"
        );
        assert_eq!(s["rejected"]["total"], 0, "{s}");
        if s["dropped"].as_u64() > Some(0) || runs == 5 {
            break s;
        }
    };
    assert!(s["dropped"].as_u64() > Some(0), "in {runs} runs: {s}");
    // Still serving: a normal run afterwards is fully accepted.
    let mut again = env.controller("1a", &[]);
    assert!(again
        .wait_for(Duration::from_secs(60))
        .expect("ends")
        .success());
    env.status_until(Duration::from_secs(5), "second run accepted", |x| {
        x["sessions"].as_u64() == Some(runs + 1) && x["accepted"].as_u64() > s["accepted"].as_u64()
    });
    assert!(daemon.alive(), "{}", daemon.log_text());
}
