//! A task sequence live, end to end with the real binaries over iceoryx2:
//! `revctl simulate --scenario config/scenarios/seq_reach_release.toml
//! --publish --rate 200` → `revctld` → `revctl watch --json`. For each
//! phase the hypothesis must reach the phase's stack within 300 ms of the
//! switch (target 150 ms) and then hold it, without flicker, until the next
//! phase. The measured delays are printed (`--nocapture`).
//!
//! Motion time of a hypothesis, exactly: the controller stamps sample k at
//! `start + k·5 ms` (its schedule on CLOCK_MONOTONIC, not the publication
//! time), and the hypothesis carries `accepted`, the samples the daemon had
//! taken when it ran the selection, whose newest is the one of `stamp_ns`.
//! With one session, no drop and no rejection (checked) sample k is the
//! (k+1)-th accepted, so the first hypothesis gives sample 0's stamp:
//! `origin = stamp_ns − (accepted − 1)·5 ms`, and every hypothesis' time is
//! `(stamp_ns − origin)/1e9`, checked against `(accepted − 1)·dt` for all.
//! The delay is that motion time − the phase's start (the newest sample
//! the hypothesis used); the delay as `watch` sees it adds the pipeline
//! latency (its arrival − that sample's scheduled stamp).
#![cfg(feature = "cli")]

mod stream_support;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::time::Duration;

use serde_json::Value;
use stream_support::{active, serial, Env, REVCTL};

const SCENARIO: &str = "seq_reach_release";
/// `--rate 200`: the stamp period (ns); the scenario's dt is 5 ms too.
const PERIOD_NS: u64 = 5_000_000;
/// The bound and target on the switch delay (s).
const BOUND_S: f64 = 0.300;
const TARGET_S: f64 = 0.150;

fn scenario_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("config/scenarios")
        .join(format!("{SCENARIO}.toml"))
}

/// The phases `(start s, stack sorted)` from the `# phases:` comment of
/// the recording `revctl simulate --out` writes, and the sample count.
fn phases(env: &Env) -> (Vec<(f64, Vec<String>)>, usize) {
    let csv = env.dir.join("sequence.csv");
    let out = env
        .command(REVCTL)
        .args(["simulate", "--scenario"])
        .arg(scenario_path())
        .arg("--out")
        .arg(&csv)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "simulate --out: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let line = text
        .lines()
        .find_map(|l| l.strip_prefix("# phases:"))
        .expect("a `# phases:` line");
    let phases: Vec<(f64, Vec<String>)> = line
        .split(';')
        .map(|p| {
            let (at, stack) = p.trim().split_once('=').expect("at=stack");
            let mut stack: Vec<String> = stack.split('+').map(|s| s.trim().to_owned()).collect();
            stack.sort();
            (at.trim().parse().expect("phase time"), stack)
        })
        .collect();
    assert!(phases.len() >= 2, "a sequence: {line}");
    assert!(phases.windows(2).all(|w| w[0].0 < w[1].0), "{line}");
    let samples = text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .count()
        - 1; // the header row
    (phases, samples)
}

/// iceoryx2's files of this test: the static configs of the services named
/// `<prefix>/…` (their hashes name the shared memory) and the nodes of the
/// processes `pids`. Under iceoryx2's default root, `/tmp/iceoryx2`, and
/// `/dev/shm`; other tests' and daemons' files are left out.
struct Iox {
    hashes: BTreeSet<String>,
}

const IOX_ROOT: &str = "/tmp/iceoryx2";

impl Iox {
    fn service_hashes(prefix: &str) -> BTreeSet<String> {
        let mut hashes = BTreeSet::new();
        let Ok(dir) = std::fs::read_dir(Path::new(IOX_ROOT).join("services")) else {
            return hashes;
        };
        for e in dir.flatten() {
            let Ok(text) = std::fs::read_to_string(e.path()) else {
                continue;
            };
            if text.contains(&format!("service_name = \"{prefix}/")) {
                if let Some(h) = text.lines().find_map(|l| l.strip_prefix("service_hash = ")) {
                    hashes.insert(h.trim().trim_matches('"').to_owned());
                }
            }
        }
        hashes
    }

    /// Everything of ours still on disk: a list of paths.
    fn residue(&self, prefix: &str, pids: &[u32]) -> Vec<String> {
        let mut left = Vec::new();
        for h in Iox::service_hashes(prefix) {
            left.push(format!("{IOX_ROOT}/services/iox2_{h}.service"));
        }
        let names = |dir: &Path| -> Vec<(PathBuf, String)> {
            std::fs::read_dir(dir)
                .map(|d| {
                    d.flatten()
                        .map(|e| (e.path(), e.file_name().to_string_lossy().into_owned()))
                        .collect()
                })
                .unwrap_or_default()
        };
        for dir in ["/dev/shm", &format!("{IOX_ROOT}/services")] {
            for (path, name) in names(Path::new(dir)) {
                if self.hashes.iter().any(|h| name.contains(h.as_str())) {
                    left.push(path.display().to_string());
                }
            }
        }
        for (path, _) in names(&Path::new(IOX_ROOT).join("nodes")) {
            let details =
                std::fs::read_to_string(path.join("iox2_node.details")).unwrap_or_default();
            if pids.iter().any(|p| {
                details
                    .lines()
                    .any(|l| l.trim() == format!("process = {p}"))
            }) {
                left.push(path.display().to_string());
            }
        }
        left.sort();
        left.dedup();
        left
    }
}

/// One hypothesis on the motion's clock.
struct At {
    /// Motion time of its newest sample (s).
    t: f64,
    stack: Vec<String>,
    latency_s: f64,
    seq: u64,
}

/// One phase's outcome.
struct PhaseResult {
    start: f64,
    stack: Vec<String>,
    /// Motion time of the first hypothesis on the stack (s), if any.
    reached: Option<f64>,
    /// Its latency (receipt by watch − its newest sample's stamp, s).
    latency_s: f64,
    /// Hypotheses in the phase from `reached` on, and those not on the stack.
    held: usize,
    flicker: Vec<(f64, Vec<String>)>,
}

fn analyse(hyps: &[At], phases: &[(f64, Vec<String>)]) -> Vec<PhaseResult> {
    // Half a sample of slack against rounding in `k·dt` versus the phase time.
    let eps = 0.5 * PERIOD_NS as f64 * 1e-9;
    phases
        .iter()
        .enumerate()
        .map(|(k, (start, stack))| {
            let end = phases.get(k + 1).map_or(f64::INFINITY, |p| p.0);
            let inside: Vec<&At> = hyps
                .iter()
                .filter(|h| h.t >= start - eps && h.t < end - eps)
                .collect();
            let first = inside.iter().position(|h| h.stack == *stack);
            let (reached, latency_s, held, flicker) = match first {
                Some(i) => {
                    let rest = &inside[i..];
                    let flicker = rest
                        .iter()
                        .filter(|h| h.stack != *stack)
                        .map(|h| (h.t, h.stack.clone()))
                        .collect();
                    (Some(inside[i].t), inside[i].latency_s, rest.len(), flicker)
                }
                None => (None, f64::NAN, 0, Vec::new()),
            };
            PhaseResult {
                start: *start,
                stack: stack.clone(),
                reached,
                latency_s,
                held,
                flicker,
            }
        })
        .collect()
}

/// The hypotheses as runs of one stack: `t0–t1 stack (n)`.
fn timeline(hyps: &[At]) -> String {
    let mut out = String::new();
    let mut i = 0;
    while i < hyps.len() {
        let mut j = i;
        while j + 1 < hyps.len() && hyps[j + 1].stack == hyps[i].stack {
            j += 1;
        }
        out.push_str(&format!(
            "    {:6.3}–{:6.3} s  {:>4}×  [{}]\n",
            hyps[i].t,
            hyps[j].t,
            j - i + 1,
            hyps[i].stack.join(", ")
        ));
        i = j + 1;
    }
    out
}

#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "an unoptimised daemon cannot keep up with 200 Hz: cargo test --release"
)]
fn sequence_at_200_hz_follows_each_phase_within_300_ms_without_flicker() {
    follow_the_sequence("sequence", &["--rate", "200"]);
}

/// The same controller sending the velocities it commands with each
/// sample (`FLAG_VELOCITIES`), read as a sensor reads them (0.005 rad/s of
/// noise, less than the smoothed angles' 0.0099), and 1 mrad on its angles: the daemon takes them as the motion.
#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "an unoptimised daemon cannot keep up with 200 Hz: cargo test --release"
)]
fn measured_velocities_at_200_hz_follow_each_phase() {
    let raw = follow_the_sequence(
        "velocities",
        &[
            "--rate",
            "200",
            "--velocities",
            "--velocity-noise",
            "0.005",
            "--noise",
            "0.001",
            "--seed",
            "1",
        ],
    );
    // each hypothesis describes the motion up to one sample before its
    // newest: the velocities' own, not smoothed angles (half a window)
    for v in &raw {
        let lag = v["stamp_ns"].as_u64().unwrap() - v["window"][1].as_u64().unwrap();
        assert_eq!(lag, PERIOD_NS, "{v}");
        assert_eq!(v["measured_velocities"], true, "{v}");
    }
}

/// `simulate --publish` with `controller` arguments → `revctld` →
/// `watch --json`: every phase reached within [`BOUND_S`], no flicker;
/// the hypotheses as watch printed them.
fn follow_the_sequence(name: &str, controller: &[&str]) -> Vec<Value> {
    let _serial = serial();
    let env = Env::new(name, |t| t);
    let (phases, samples) = phases(&env);

    // Every child is a `Proc`: SIGTERM (then SIGKILL) and waited on when
    // dropped, also when an assertion below panics.
    let mut daemon = env.daemon_up("revctld.log");
    let iox = Iox {
        hashes: Iox::service_hashes(&env.prefix),
    };
    let mut watch = env.watch();
    // The watcher's subscriber connected before the first hypothesis.
    std::thread::sleep(Duration::from_millis(300));
    let mut controller = env.controller(SCENARIO, controller);
    let status = controller
        .wait_for(Duration::from_secs(60))
        .expect("controller ends");
    assert!(status.success(), "controller: {}", controller.log_text());
    let s = env.status_until(
        Duration::from_secs(5),
        &format!("all {samples} samples accepted"),
        |s| s["accepted"].as_u64() >= Some(samples as u64),
    );
    // The last hypotheses reach the watcher.
    let hypotheses = s["hypotheses"].as_u64().unwrap();
    let t0 = std::time::Instant::now();
    while (watch.hypotheses().len() as u64) < hypotheses && t0.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(100));
    let raw: Vec<Value> = watch.hypotheses().into_iter().map(|(_, v)| v).collect();

    // Stop everything now, then look for iceoryx2 residue, then judge.
    let pids = [
        daemon.child.id(),
        watch.proc.child.id(),
        controller.child.id(),
    ];
    watch.proc.terminate();
    let daemon_exit = daemon.terminate();
    let daemon_log = daemon.log_text();
    assert!(daemon_exit.success(), "revctld: {daemon_log}");
    assert!(!iox.hashes.is_empty(), "the daemon's services were seen");
    let residue = iox.residue(&env.prefix, &pids);
    assert!(residue.is_empty(), "iceoryx2 residue: {residue:?}");
    eprintln!(
        "iceoryx2: {} services of `{}/…` seen while running, no file of them or of the 3 processes left",
        iox.hashes.len(),
        env.prefix
    );

    assert_eq!(s["accepted"], samples as u64, "{s}");
    assert_eq!(s["dropped"], 0, "{s}");
    assert_eq!(s["rejected"]["total"], 0, "{s}");
    assert_eq!(s["sessions"], 1, "{s}");
    assert!(raw.len() > 100, "{} hypotheses", raw.len());
    assert_eq!(
        raw.len() as u64,
        hypotheses,
        "watch saw every hypothesis the daemon published"
    );

    // Sample 0's stamp, from the first hypothesis; every other must agree.
    let u = |v: &Value, k: &str| v[k].as_u64().unwrap_or_else(|| panic!("{k}: {v}"));
    let origin = u(&raw[0], "stamp_ns") - (u(&raw[0], "accepted") - 1) * PERIOD_NS;
    let mut hyps = Vec::with_capacity(raw.len());
    for (i, v) in raw.iter().enumerate() {
        let stamp = u(v, "stamp_ns");
        let k = u(v, "accepted") - 1;
        assert_eq!(stamp - origin, k * PERIOD_NS, "sample {k}'s stamp: {v}");
        assert_eq!(u(v, "seq"), u(&raw[0], "seq") + i as u64, "no gap: {v}");
        let w = v["window"].as_array().unwrap();
        let (w0, w1) = (w[0].as_u64().unwrap(), w[1].as_u64().unwrap());
        assert!(origin <= w0 && w0 <= w1 && w1 <= stamp, "{v}");
        hyps.push(At {
            t: (stamp - origin) as f64 * 1e-9,
            stack: active(v),
            latency_s: v["latency_us"].as_f64().unwrap() * 1e-6,
            seq: u(v, "seq"),
        });
    }

    let results = analyse(&hyps, &phases);
    let mut report = format!(
        "{SCENARIO} at 200 Hz: {} hypotheses (seq {}–{}), {} samples, first at t = {:.3} s \
         (window from {:.3} s), switches flagged at t = {:?}\n",
        hyps.len(),
        hyps[0].seq,
        hyps[hyps.len() - 1].seq,
        samples,
        hyps[0].t,
        (raw[0]["window"][0].as_u64().unwrap() as f64 - origin as f64) * 1e-9,
        raw.iter()
            .zip(&hyps)
            .filter(|(v, _)| v["switched"] == true)
            .map(|(_, h)| (h.t * 1000.0).round() / 1000.0)
            .collect::<Vec<_>>(),
    );
    for r in &results {
        match r.reached {
            Some(at) => report.push_str(&format!(
                "  phase {:.1} s [{}]: delay {:.0} ms (motion time of the newest sample used), \
                 {:.1} ms as watch got it (+{:.1} ms latency); then {} hypotheses, {} off the stack\n",
                r.start,
                r.stack.join(", "),
                (at - r.start) * 1e3,
                (at - r.start + r.latency_s) * 1e3,
                r.latency_s * 1e3,
                r.held,
                r.flicker.len()
            )),
            None => report.push_str(&format!(
                "  phase {:.1} s [{}]: never reached\n",
                r.start,
                r.stack.join(", ")
            )),
        }
    }
    report.push_str("  timeline (motion time of the newest sample):\n");
    report.push_str(&timeline(&hyps));
    eprintln!("{report}");
    for r in &results {
        let stack = r.stack.join("+");
        let at = r
            .reached
            .unwrap_or_else(|| panic!("phase {} s [{stack}] never reached\n{report}", r.start));
        let delay = at - r.start;
        assert!(
            delay <= BOUND_S,
            "phase {} s [{stack}]: delay {:.0} ms > {:.0} ms (target {:.0} ms)\n{report}",
            r.start,
            delay * 1e3,
            BOUND_S * 1e3,
            TARGET_S * 1e3
        );
        assert!(
            delay + r.latency_s <= BOUND_S,
            "phase {} s [{stack}]: {:.0} ms until watch got it\n{report}",
            r.start,
            (delay + r.latency_s) * 1e3
        );
        assert!(
            r.flicker.is_empty(),
            "phase {} s [{stack}]: flicker after reaching it at {at:.3} s: {:?}\n{report}",
            r.start,
            r.flicker
        );
    }
    assert!(
        daemon_log.contains("controller session starts"),
        "{daemon_log}"
    );
    raw
}
