//! The live recogniser offline, with the release binaries: `revctl analyze
//! --live` over the shipped sequence (every JSON line's fields, never silent,
//! every phase recognised in time), the configuration's `[window]` and the
//! flags reaching the stream through one path, `evaluate --live`'s report,
//! and the usage errors.
#![cfg(feature = "cli")]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use revctl::recording::Recording;
use revctl::timeline::{self, TaskSet};
use serde_json::Value;

const REVCTL: &str = env!("CARGO_BIN_EXE_revctl");
const SEQ: &str = "config/scenarios/seq_reach_release.toml";

fn run(args: &[&str]) -> Output {
    Command::new(REVCTL)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .output()
        .expect("revctl runs")
}

fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "exit {:?}: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout.clone()).unwrap()
}

/// Exit code 2, one line on stderr naming every word.
fn usage_error(args: &[&str], words: &[&str]) {
    let out = run(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
    assert!(err.starts_with("revctl: error: "), "{args:?}: {err}");
    for w in words {
        assert!(err.contains(w), "{args:?}: '{w}' not in {err}");
    }
}

fn dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = std::env::temp_dir().join(format!("revctl-live-cli-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    })
}

/// The clean shipped sequence, simulated once.
fn clean_csv() -> &'static Path {
    static P: OnceLock<PathBuf> = OnceLock::new();
    P.get_or_init(|| {
        let p = dir().join("seq.csv");
        ok(&run(&[
            "simulate",
            "--scenario",
            SEQ,
            "-q",
            "--out",
            p.to_str().unwrap(),
        ]));
        p
    })
}

fn lines(text: &str) -> Vec<Value> {
    text.lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect()
}

fn live_json(extra: &[&str]) -> Vec<Value> {
    let csv = clean_csv().to_str().unwrap();
    let mut args = vec!["analyze", csv, "--live", "--json"];
    args.extend_from_slice(extra);
    lines(&ok(&run(&args)))
}

#[test]
fn analyze_live_json_on_the_clean_sequence_is_complete_and_right() {
    let text = std::fs::read_to_string(clean_csv()).unwrap();
    let rec = Recording::parse(&text).unwrap();
    let times: Vec<f64> = rec.rows.iter().map(|r| r[0]).collect();
    let phases = timeline::parse_phases(rec.meta("phases").expect("a phases line")).unwrap();
    assert_eq!(phases.len(), 3);
    let pool: TaskSet = phases.iter().flat_map(|p| p.1.iter().cloned()).collect();
    let hyps = live_json(&[]);
    assert!(
        hyps.len() as f64 >= 0.9 * times.len() as f64,
        "{} hypotheses for {} samples",
        hyps.len(),
        times.len()
    );
    let mut previous = f64::NEG_INFINITY;
    let mut timeline_ = Vec::new();
    for h in &hyps {
        let t = h["t"].as_f64().expect("t");
        assert!(t > previous, "t not increasing: {h}");
        previous = t;
        // (serde_json's float parsing may be off by one unit in the last place)
        assert!(
            times.iter().any(|&x| (x - t).abs() < 1e-12),
            "t {t} is no sample's time: {h}"
        );
        let w = h["window"].as_array().expect("window");
        assert_eq!(w.len(), 2, "{h}");
        let (w0, w1) = (w[0].as_f64().unwrap(), w[1].as_f64().unwrap());
        assert!(w0 <= w1 && w1 <= t, "{h}");
        let lag = h["lag"].as_f64().expect("lag");
        assert!((lag - (t - w1)).abs() < 1e-9, "{h}");
        assert!(h["held"].is_boolean() && h["switched"].is_boolean(), "{h}");
        assert!(
            h["noise_sigma"].as_f64().expect("noise_sigma") >= 0.0,
            "{h}"
        );
        assert!(h["samples"].as_u64().expect("samples") >= 1, "{h}");
        let active: Vec<String> = h["active"]
            .as_array()
            .expect("active")
            .iter()
            .map(|x| x.as_str().expect("a task name").to_owned())
            .collect();
        let gains = h["gains"].as_object().expect("gains by name");
        let set: TaskSet = active.iter().cloned().collect();
        assert_eq!(set.len(), active.len(), "{h}");
        assert_eq!(gains.keys().cloned().collect::<TaskSet>(), set, "{h}");
        assert!(gains.values().all(|g| g.as_f64().is_some()), "{h}");
        timeline_.push((t, set));
    }
    // Only tasks of the sequence's stacks are ever reported on clean data.
    let reported: TaskSet = timeline_
        .iter()
        .flat_map(|(_, s)| s.iter().cloned())
        .collect();
    assert!(reported.is_subset(&pool), "{reported:?}");
    let end = times.last().unwrap() + 1e-9;
    let scores = timeline::score(&phases, &timeline_, end, 0.15);
    let s = timeline::summary(&scores);
    for p in &scores {
        let d = p
            .delay
            .unwrap_or_else(|| panic!("phase never right: {p:?}"));
        assert!(d <= 0.15 + 1e-9, "{p:?}");
    }
    assert!(s.share >= 0.98, "{s:?}");
    assert!(s.flicker <= 1, "{s:?}");

    // The text form names the same changes and scores the phases.
    let text = ok(&run(&["analyze", clean_csv().to_str().unwrap(), "--live"]));
    let changes = timeline_.windows(2).filter(|w| w[0].1 != w[1].1).count();
    assert!(
        text.contains(&format!("{} hypotheses", hyps.len())),
        "{text}"
    );
    assert!(
        text.contains(&format!("{changes} changes of the active set")),
        "{text}"
    );
    assert!(text.contains("against the recording's phases: "), "{text}");
    assert_eq!(
        text.lines().filter(|l| l.starts_with("t ")).count(),
        changes + 1,
        "{text}"
    );
}

#[test]
fn the_window_configuration_and_the_flags_reach_the_stream_alike() {
    let default = live_json(&[]);
    // The lag of the hypotheses that are not held (a held one keeps its
    // window while its stamp advances).
    let max_lag = |h: &[Value]| {
        h.iter()
            .filter(|x| x["held"] == false)
            .map(|x| x["lag"].as_f64().unwrap())
            .fold(0.0, f64::max)
    };
    // A fixed 0.1 s window: a half-width of 10 samples at 200 Hz.
    let cfg = dir().join("smooth.toml");
    let text =
        revctl::config::DEFAULT_DAEMON_TOML.replace("smoothing = \"auto\"", "smoothing = 0.1");
    assert!(text.contains("smoothing = 0.1"));
    std::fs::write(&cfg, text).unwrap();
    let cfg = cfg.to_str().unwrap();
    let by_config = live_json(&["--config", cfg]);
    let by_flag = live_json(&["--smooth", "0.1"]);
    assert_eq!(by_config, by_flag);
    assert!(
        (max_lag(&by_flag) - 0.05).abs() < 1e-9,
        "{}",
        max_lag(&by_flag)
    );
    assert!(max_lag(&default) < 0.05 - 1e-9, "{}", max_lag(&default));
    // --smooth auto overrides the configuration's width.
    assert_eq!(live_json(&["--config", cfg, "--smooth", "auto"]), default);
    // An epsilon in the configuration is the flag's.
    let cfg2 = dir().join("eps.toml");
    let text = revctl::config::DEFAULT_DAEMON_TOML.replace("# epsilon = 0.07", "epsilon = 0.07");
    std::fs::write(&cfg2, text).unwrap();
    assert_eq!(
        live_json(&["--config", cfg2.to_str().unwrap()]),
        live_json(&["--epsilon", "0.07"])
    );
}

/// A recording with `v.` columns (the commanded velocities, with 1 mrad
/// on its angles) streams its velocities as measured ones (one period of
/// lag; the angles' smoothing lags 40 ms); `--no-velocities` and
/// `window.velocities = false` give the recording without the columns'
/// hypotheses.
#[test]
fn velocity_columns_reach_the_stream_unless_turned_off() {
    let simulate = |name: &str, velocities: bool| {
        let p = dir().join(name);
        let mut args = vec!["simulate", "--scenario", SEQ, "-q", "--noise", "0.001"];
        if velocities {
            args.push("--velocities");
        }
        args.extend(["--seed", "1", "--out", p.to_str().unwrap()]);
        ok(&run(&args));
        p
    };
    let with_v = simulate("seq_v.csv", true);
    let angles_only = simulate("seq_nov.csv", false);
    let csv = with_v.to_str().unwrap();
    let live = |file: &str, extra: &[&str]| {
        let mut args = vec!["analyze", file, "--live", "--json"];
        args.extend_from_slice(extra);
        lines(&ok(&run(&args)))
    };
    let measured = live(csv, &[]);
    assert!(!measured.is_empty());
    for h in &measured {
        let lag = h["lag"].as_f64().unwrap();
        assert!((lag - 0.005).abs() < 1e-9, "one period: {h}");
        assert_eq!(h["measured_velocities"], true, "{h}");
    }
    let angles = live(angles_only.to_str().unwrap(), &[]);
    assert!(angles.iter().all(|h| h["measured_velocities"] == false));
    assert!(angles.iter().any(|h| h["lag"].as_f64() > Some(0.03)));
    assert_eq!(live(csv, &["--no-velocities"]), angles);
    let cfg = dir().join("novel.toml");
    let text =
        revctl::config::DEFAULT_DAEMON_TOML.replace("velocities = true", "velocities = false");
    assert!(text.contains("velocities = false"));
    std::fs::write(&cfg, text).unwrap();
    assert_eq!(live(csv, &["--config", cfg.to_str().unwrap()]), angles);
    // the text summary names the source
    let text = ok(&run(&["analyze", csv, "--live"]));
    assert!(text.contains("motion: measured velocities"), "{text}");
    let text = ok(&run(&["analyze", csv, "--live", "--no-velocities"]));
    assert!(text.contains("motion: differentiated angles"), "{text}");
}

#[test]
fn analyze_live_bad_usage_is_one_line_and_exit_2() {
    let csv = clean_csv().to_str().unwrap();
    usage_error(&["analyze", csv, "--config", "x.toml"], &["--live"]);
    usage_error(
        &["analyze", csv, "--live", "--plot", "d"],
        &["--plot", "--live"],
    );
    usage_error(
        &["analyze", csv, "--live", "--smooth", "fast"],
        &["--smooth", "auto"],
    );
    usage_error(
        &["analyze", csv, "--live", "--smooth", "inf"],
        &["--smooth", "[0, 10] s"],
    );
    usage_error(&["analyze", csv, "--live", "--epsilon=-1"], &["--epsilon"]);
    usage_error(&["analyze", "no-such.csv", "--live"], &["no-such.csv"]);
    let bad = dir().join("bad.toml");
    std::fs::write(
        &bad,
        revctl::config::DEFAULT_DAEMON_TOML.replace("smoothing = \"auto\"", "smoothing = 11"),
    )
    .unwrap();
    usage_error(
        &["analyze", csv, "--live", "--config", bad.to_str().unwrap()],
        &["window.smoothing", "[0, 10] s"],
    );
    usage_error(&["evaluate", "--random-sequences", "2"], &["--live"]);
    usage_error(&["evaluate", "--live", "--random", "2"], &["--random"]);
    usage_error(&["evaluate", "--quantize", "12"], &["--live"]);
    usage_error(&["evaluate", "--live", "--quantize", "2"], &["--quantize"]);
    usage_error(&["evaluate", "--live", "--dt", "1"], &["--dt"]);
    usage_error(&["evaluate", "--velocity-noise", "0.01"], &["--live"]);
    usage_error(
        &["simulate", "--scenario", SEQ, "--velocity-noise", "0.01"],
        &["--velocities"],
    );
    usage_error(
        &[
            "simulate",
            "--scenario",
            SEQ,
            "--velocities",
            "--velocity-noise=-1",
        ],
        &["--velocity-noise"],
    );
}

#[test]
fn evaluate_live_reports_every_condition_and_agrees_with_analyze_live() {
    let out = ok(&run(&[
        "evaluate",
        "--live",
        "--noise",
        "0",
        "0.001",
        "--seeds",
        "1",
        "--quantize",
        "14",
        "--random-sequences",
        "1",
        "--gaze-unknown",
        "--json",
    ]));
    let v: Value = serde_json::from_str(out.trim()).expect("one JSON object");
    let rows = v["conditions"].as_array().unwrap();
    // σ = 0, 1 mrad, 14 bits, each with the gaze point known and unknown.
    assert_eq!(rows.len(), 6, "{rows:?}");
    for r in rows {
        assert_eq!(r["runs"], 2, "{r}");
        assert_eq!(r["errors"], 0, "{r}");
        let share = r["share_right"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&share), "{r}");
        assert!(r["hypotheses_per_s"].as_f64().unwrap() > 100.0, "{r}");
        let grace = r["grace_s"].as_f64().unwrap();
        assert_eq!(grace, 0.15, "{r}");
    }
    let cases = v["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 2);
    assert_eq!(cases[0]["name"], "seq_reach_release");
    assert_eq!(cases[1]["name"], "random-seq-0");
    let phases = cases[1]["phases"].as_array().unwrap();
    assert!((3..=4).contains(&phases.len()), "{phases:?}");
    for w in phases.windows(2) {
        let d = w[1]["t"].as_f64().unwrap() - w[0]["t"].as_f64().unwrap();
        assert!(d >= 1.5 - 1e-9, "{phases:?}");
    }
    // The clean run of the shipped sequence is the one analyze --live scores.
    let runs = v["runs"].as_array().unwrap();
    let clean = runs
        .iter()
        .find(|r| {
            r["case"] == "seq_reach_release"
                && r["sigma"] == 0.0
                && r["quantize"].is_null()
                && r["pool"] == "gaze known"
        })
        .expect("the clean run");
    let hyps = live_json(&[]);
    assert_eq!(clean["hypotheses"].as_u64().unwrap(), hyps.len() as u64);
    let text = std::fs::read_to_string(clean_csv()).unwrap();
    let rec = Recording::parse(&text).unwrap();
    let phases = timeline::parse_phases(rec.meta("phases").unwrap()).unwrap();
    let tl: Vec<(f64, TaskSet)> = hyps
        .iter()
        .map(|h| {
            (
                h["t"].as_f64().unwrap(),
                h["active"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_str().unwrap().to_owned())
                    .collect(),
            )
        })
        .collect();
    let end = rec.rows.last().unwrap()[0] + 1e-9;
    let scores = timeline::score(&phases, &tl, end, 0.15);
    let share = timeline::summary(&scores).share;
    assert!(
        (clean["share_right"].as_f64().unwrap() - share).abs() < 1e-12,
        "{clean}"
    );
    let delays: Vec<Option<f64>> = scores.iter().map(|p| p.delay).collect();
    let theirs: Vec<Option<f64>> = clean["delays_s"]
        .as_array()
        .unwrap()
        .iter()
        .map(Value::as_f64)
        .collect();
    assert_eq!(delays.len(), theirs.len());
    for (a, b) in delays.iter().zip(&theirs) {
        assert!(
            a.zip(*b).is_some_and(|(a, b)| (a - b).abs() < 1e-9),
            "{delays:?} vs {theirs:?}"
        );
    }
}

/// `analyze --live --json` with a pool whose gaze gives no scene point
/// reports the point the stream estimated (`gaze_points`, by task name):
/// on motion 3a at 1 mrad, where the head looks at the shipped pool's
/// `object` while the right hand reaches, the last hypothesis is the
/// stack and the point is within 5 cm of `object` (1.3, −0.6, 0.6) m
/// (1 cm measured); with the point given there is no `gaze_points`.
#[test]
fn analyze_live_reports_the_gaze_point_it_estimated() {
    let csv = dir().join("3a.csv");
    ok(&run(&[
        "simulate",
        "--scenario",
        "config/scenarios/3a.toml",
        "--noise",
        "0.001",
        "--seed",
        "2",
        "-q",
        "--out",
        csv.to_str().unwrap(),
    ]));
    let text = std::fs::read_to_string("config/pools/humanoid.toml").unwrap();
    let unknown = text.replace("point = \"object\"\n", "");
    assert_ne!(unknown, text, "the gaze's point removed");
    let pool = dir().join("no-point.toml");
    std::fs::write(&pool, unknown).unwrap();
    let stack = |v: &Value| -> TaskSet {
        v["active"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_str().unwrap().to_owned())
            .collect()
    };
    let want: TaskSet = ["twofeet", "com", "gaze", "right_grab"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let args = ["analyze", csv.to_str().unwrap(), "--live", "--json"];
    let estimated = lines(&ok(&run(
        &[&args[..], &["--pool", pool.to_str().unwrap()]].concat()
    )));
    let last = estimated.last().unwrap();
    assert_eq!(stack(last), want, "{last}");
    let p: Vec<f64> = last["gaze_points"]["gaze"]
        .as_array()
        .unwrap_or_else(|| panic!("no gaze point: {last}"))
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let d = ((p[0] - 1.3).powi(2) + (p[1] + 0.6).powi(2) + (p[2] - 0.6).powi(2)).sqrt();
    assert!(d < 0.05, "point {p:?}, {d} m from object");
    let known = lines(&ok(&run(&args)));
    assert!(known.iter().all(|v| v.get("gaze_points").is_none()));
    assert_eq!(stack(known.last().unwrap()), want);
}
