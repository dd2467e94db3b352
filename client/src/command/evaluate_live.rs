//! `revctl evaluate --live`: sequences (stacks that change over time)
//! streamed through the live recogniser as `revctld` runs it (the driver of
//! `analyze --live`, [`super::live::stream`]), clean, with joint noise and
//! under encoder quantisation; each run's hypothesis timeline is scored
//! against the sequence's phases ([`revctl::timeline`]).
//!
//! The set: every `seq*.toml` of `--scenarios`, and `--random-sequences N`
//! drawn by [`revctl::sot::random_sequence`]. Each is simulated once (at
//! `--dt` if given); every condition and seed adds noise to a copy of its
//! joint angles, as `revctl simulate --noise … --quantize …` then `revctl
//! analyze --live` would, without the round trip through text. With
//! `--gaze-unknown` every run is also made with the pool's gaze scene
//! points removed (the recogniser estimates them); the motion is the same.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use revctl::model::Model;
use revctl::robot::Robot;
use revctl::sot::PinvSettings;
use revctl::task::Pool;
use revctl::timeline::{self, PhaseScore, TaskSet};
use revctl::window::StreamSettings;
use serde_json::{json, Value};

use super::evaluate::{parallel, toml_files, worker_threads, Rejections};
use crate::cli::EvaluateArgs;
use revctl::load;

/// Right hypotheses are counted from this long after each switch ...
pub const GRACE: f64 = 0.15;
/// ... and from this long at noise levels of at least [`GRACE_NOISE`].
pub const GRACE_NOISY: f64 = 0.30;
/// The noise level (rad) from which [`GRACE_NOISY`] applies.
pub const GRACE_NOISE: f64 = 0.005;

/// A robot and the text of its pool (a pool is made per run: a stream owns its pool).
struct RobotAndPoolText {
    robot: Robot,
    pool_text: String,
}

/// One sequence of the set, simulated.
struct Case {
    name: String,
    context: usize,
    times: Vec<f64>,
    q: Vec<Vec<f64>>,
    /// The commanded joint velocities (the measured-velocity conditions').
    qdot: Vec<Vec<f64>>,
    phases: Vec<(f64, TaskSet)>,
    /// Random sequences: draws made.
    attempts: Option<usize>,
}

/// A sensor condition: noise σ, or a quantisation or a stamp jitter
/// (a fraction of the period) at σ = 0; with `velocity`, the samples carry
/// the commanded velocities with that noise (rad/s), as measured ones.
#[derive(Clone, Copy, PartialEq)]
struct Condition {
    sigma: f64,
    bits: Option<u32>,
    jitter: f64,
    velocity: Option<f64>,
}

impl Condition {
    fn label(&self) -> String {
        let sensor = match self.bits {
            Some(b) => format!("{b} bits"),
            None if self.jitter > 0.0 => format!("jitter {}", self.jitter),
            None => format!("σ={}", self.sigma),
        };
        match self.velocity {
            Some(v) => format!("{sensor} v={v}"),
            None => sensor,
        }
    }
    /// Whether its runs draw from a seed (noise or jitter).
    fn seeded(&self) -> bool {
        self.sigma > 0.0 || self.jitter > 0.0 || self.velocity.is_some_and(|v| v > 0.0)
    }
    fn grace(&self) -> f64 {
        if self.sigma >= GRACE_NOISE - 1e-12 {
            GRACE_NOISY
        } else {
            GRACE
        }
    }
}

/// Which pool recognises: the sequence's, or it without gaze points.
const VARIANTS: [&str; 2] = ["gaze known", "gaze unknown"];

#[derive(Clone, Copy)]
struct Job {
    case: usize,
    condition: usize,
    seed: Option<u64>,
    variant: usize,
}

struct Outcome {
    scores: Vec<PhaseScore>,
    hypotheses: usize,
    error: Option<String>,
}

/// The pool text with every gaze task's `point` removed.
fn without_gaze_points(text: &str) -> Result<String> {
    let mut t: toml::Table = toml::from_str(text).context("pool TOML")?;
    if let Some(toml::Value::Array(tasks)) = t.get_mut("task") {
        for task in tasks.iter_mut() {
            if let toml::Value::Table(task) = task {
                if task.get("kind").and_then(|k| k.as_str()) == Some("gaze") {
                    task.remove("point");
                }
            }
        }
    }
    Ok(toml::to_string(&t)?)
}

/// The pool text a sequence file names (or the shipped one).
fn pool_text_of(path: &Path) -> Result<String> {
    let text = load::read_text(path)?;
    let (_, pool) =
        revctl::sot::Sequence::paths(&text).with_context(|| format!("file {}", path.display()))?;
    match pool {
        None => Ok(revctl::task::HUMANOID_POOL.to_owned()),
        Some(p) => {
            let base = path.parent().unwrap_or(Path::new("."));
            load::read_text(&load::resolve(base, &p)?)
        }
    }
}

/// Every `seq*.toml` of `dir`, by name.
fn sequence_files(dir: &Path) -> Result<Vec<PathBuf>> {
    toml_files(dir, |n| n.starts_with("seq"))
}

fn as_sets(phases: &[(f64, Vec<String>)]) -> Vec<(f64, TaskSet)> {
    phases
        .iter()
        .map(|(t, s)| (*t, s.iter().cloned().collect()))
        .collect()
}

fn ms(x: Option<f64>) -> String {
    x.map_or("-".to_owned(), |d| format!("{:.0} ms", 1e3 * d))
}

pub fn run(args: EvaluateArgs) -> Result<()> {
    let started = Instant::now();
    let mut conditions: Vec<Condition> = Vec::new();
    for &sigma in &args.noise {
        let c = Condition {
            sigma,
            bits: None,
            jitter: 0.0,
            velocity: None,
        };
        if !conditions.contains(&c) {
            conditions.push(c);
        }
    }
    for &b in &args.quantize {
        let c = Condition {
            sigma: 0.0,
            bits: Some(b as u32),
            jitter: 0.0,
            velocity: None,
        };
        if !conditions.contains(&c) {
            conditions.push(c);
        }
    }
    for &jitter in args.jitter.iter().filter(|&&f| f > 0.0) {
        let c = Condition {
            sigma: 0.0,
            bits: None,
            jitter,
            velocity: None,
        };
        if !conditions.contains(&c) {
            conditions.push(c);
        }
    }
    // measured velocities: each level at each joint-angle noise level
    for &v in &args.velocity_noise {
        for &sigma in &args.noise {
            let c = Condition {
                sigma,
                bits: None,
                jitter: 0.0,
                velocity: Some(v),
            };
            if !conditions.contains(&c) {
                conditions.push(c);
            }
        }
    }
    anyhow::ensure!(
        args.seeds >= 1 || conditions.iter().all(|c| !c.seeded()),
        "--seeds {} : at least one seed per noise level",
        args.seeds
    );
    let threads = worker_threads(args.jobs);
    let (cfg, cfg_origin) = match &args.config {
        Some(p) => revctl::ipc::load_config(Some(p))?,
        None => (
            revctl::config::DaemonConfig::default(),
            "built-in config/daemon.toml".to_owned(),
        ),
    };
    let mut settings: StreamSettings = cfg.window.stream_settings();
    if let Some(s) = args.smooth {
        settings.recognize.smooth = s.seconds();
    }
    if let Some(e) = args.epsilon {
        settings.recognize.epsilon = Some(e);
    }

    // The set, simulated once each.
    let mut contexts: Vec<RobotAndPoolText> = Vec::new();
    let mut cases: Vec<Case> = Vec::new();
    let files = sequence_files(&args.scenarios)?;
    for path in &files {
        let (robot, pool, mut seq) = load::sequence(path)?;
        if let Some(dt) = args.dt {
            seq.set_dt(dt)
                .with_context(|| format!("file {} with --dt {dt}", path.display()))?;
        }
        let ctx = || format!("file {}", path.display());
        let q0 = robot
            .posture(&seq.header.posture)
            .with_context(ctx)?
            .to_vec();
        let sim =
            revctl::sot::simulate_sequence(&robot.model, &pool, &seq, &q0, PinvSettings::default())
                .with_context(ctx)?;
        revctl::sot::check_sequence(&robot.model, &sim).map_err(|e| {
            anyhow::anyhow!("file {}: the motion is not physical: {e}", path.display())
        })?;
        contexts.push(RobotAndPoolText {
            robot,
            pool_text: pool_text_of(path)?,
        });
        cases.push(Case {
            name: seq.header.name.clone(),
            context: contexts.len() - 1,
            times: sim.times,
            q: sim.q,
            qdot: sim.qdot,
            phases: as_sets(&sim.phases),
            attempts: None,
        });
    }
    let mut rejections = Rejections::default();
    if let Some(n) = args.random_sequences {
        let robot = Robot::hrp2();
        let pool = Pool::humanoid(&robot.model).context("shipped pool")?;
        let drawn = parallel(n as usize, threads, |i| {
            revctl::sot::random_sequence(&robot, &pool, args.seed, i, args.dt)
        });
        contexts.push(RobotAndPoolText {
            robot: robot.clone(),
            pool_text: revctl::task::HUMANOID_POOL.to_owned(),
        });
        for d in drawn {
            let d = d?;
            for r in &d.rejected {
                rejections.add(r.kind().to_owned());
            }
            cases.push(Case {
                name: d.sequence.header.name.clone(),
                context: contexts.len() - 1,
                times: d.simulation.times,
                q: d.simulation.q,
                qdot: d.simulation.qdot,
                phases: as_sets(&d.simulation.phases),
                attempts: Some(d.attempts),
            });
        }
        rejections.sort();
    }
    anyhow::ensure!(
        !cases.is_empty(),
        "directory {}: no sequence (seq*.toml) files, and no --random-sequences",
        args.scenarios.display()
    );
    let variants = if args.gaze_unknown { 2 } else { 1 };
    let mut pool_texts: Vec<[String; 2]> = Vec::new();
    for c in &contexts {
        let unknown = without_gaze_points(&c.pool_text)?;
        // Both must make pools on this robot.
        Pool::from_toml(&c.pool_text, &c.robot.model).context("pool")?;
        Pool::from_toml(&unknown, &c.robot.model).context("pool without gaze points")?;
        pool_texts.push([c.pool_text.clone(), unknown]);
    }
    let generated = started.elapsed().as_secs_f64();

    let mut jobs = Vec::new();
    for case in 0..cases.len() {
        for (condition, c) in conditions.iter().enumerate() {
            let seeds: Vec<Option<u64>> = if !c.seeded() {
                vec![None]
            } else {
                (1..=args.seeds).map(Some).collect()
            };
            for seed in seeds {
                for variant in 0..variants {
                    jobs.push(Job {
                        case,
                        condition,
                        seed,
                        variant,
                    });
                }
            }
        }
    }
    let streaming = Instant::now();
    let outcomes: Vec<Outcome> = parallel(jobs.len(), threads, |i| {
        let job = jobs[i];
        let case = &cases[job.case];
        let ctx = &contexts[case.context];
        let model: &Model = &ctx.robot.model;
        let c = conditions[job.condition];
        let mut q = case.q.clone();
        if let Some(seed) = job.seed {
            let first = model.actuated_idx_q();
            revctl::noise::add_joint_noise(&mut q, first, c.sigma, seed);
        }
        if let Some(bits) = c.bits {
            revctl::noise::quantize_joints(model, &mut q, bits);
        }
        // no jitter (or no seed, which means none): the stamps as simulated
        let stamps = revctl::noise::jitter_stamps(&case.times, c.jitter, job.seed.unwrap_or(0));
        let pool = match Pool::from_toml(&pool_texts[case.context][job.variant], model) {
            Ok(p) => p,
            Err(e) => {
                return Outcome {
                    scores: Vec::new(),
                    hypotheses: 0,
                    error: Some(e.to_string()),
                }
            }
        };
        let names: Vec<String> = pool.tasks.iter().map(|t| t.name.clone()).collect();
        let qdot = c.velocity.map(|sigma| {
            let mut v = case.qdot.clone();
            revctl::noise::add_velocity_noise(&mut v, sigma, job.seed.unwrap_or(0));
            v
        });
        match super::live::stream(model, pool, settings, &stamps, &q, qdot.as_deref()) {
            Ok(streamed) => {
                let hyps = streamed.hypotheses;
                let tl: Vec<(f64, TaskSet)> = hyps
                    .iter()
                    .map(|h| (h.stamp, super::live::names(h, &names).into_iter().collect()))
                    .collect();
                let end = stamps.last().copied().unwrap_or(0.0) + 1e-9;
                Outcome {
                    scores: timeline::score(&case.phases, &tl, end, c.grace()),
                    hypotheses: hyps.len(),
                    error: None,
                }
            }
            Err(r) => Outcome {
                scores: Vec::new(),
                hypotheses: 0,
                error: Some(format!("sample {} (t = {} s): {}", r.index, r.t, r.error)),
            },
        }
    });
    let streamed = streaming.elapsed().as_secs_f64();

    // Per condition and variant.
    struct Row {
        label: String,
        sigma: f64,
        bits: Option<u32>,
        jitter: f64,
        velocity: Option<f64>,
        variant: &'static str,
        grace: f64,
        runs: usize,
        right: usize,
        counted: usize,
        delays: Vec<f64>,
        missed: usize,
        switches: usize,
        start_delays: Vec<f64>,
        start_missed: usize,
        flicker_max: usize,
        hypotheses: usize,
        seconds: f64,
        errors: usize,
    }
    let mut rows: Vec<Row> = Vec::new();
    for (ci, c) in conditions.iter().enumerate() {
        for (v, variant) in VARIANTS.iter().enumerate().take(variants) {
            let mut r = Row {
                label: c.label(),
                sigma: c.sigma,
                bits: c.bits,
                jitter: c.jitter,
                velocity: c.velocity,
                variant,
                grace: c.grace(),
                runs: 0,
                right: 0,
                counted: 0,
                delays: Vec::new(),
                missed: 0,
                switches: 0,
                start_delays: Vec::new(),
                start_missed: 0,
                flicker_max: 0,
                hypotheses: 0,
                seconds: 0.0,
                errors: 0,
            };
            for (job, o) in jobs.iter().zip(&outcomes) {
                if job.condition != ci || job.variant != v {
                    continue;
                }
                let case = &cases[job.case];
                r.runs += 1;
                r.seconds += case.times.last().unwrap_or(&0.0) - case.times.first().unwrap_or(&0.0);
                if o.error.is_some() {
                    r.errors += 1;
                    r.switches += case.phases.len().saturating_sub(1);
                    r.missed += case.phases.len().saturating_sub(1);
                    r.start_missed += 1;
                    continue;
                }
                r.hypotheses += o.hypotheses;
                for (k, p) in o.scores.iter().enumerate() {
                    r.right += p.right;
                    r.counted += p.counted;
                    r.flicker_max = r.flicker_max.max(p.flicker);
                    match (k, p.delay) {
                        (0, Some(d)) => r.start_delays.push(d),
                        (0, None) => r.start_missed += 1,
                        (_, Some(d)) => {
                            r.switches += 1;
                            r.delays.push(d);
                        }
                        (_, None) => {
                            r.switches += 1;
                            r.missed += 1;
                        }
                    }
                }
            }
            rows.push(r);
        }
    }
    let share = |r: &Row| r.right as f64 / r.counted.max(1) as f64;
    // A missed switch makes the largest delay unbounded.
    let delay_max = |r: &Row| {
        if r.missed > 0 {
            None
        } else {
            timeline::quantile(&r.delays, 1.0)
        }
    };
    let start_max = |r: &Row| {
        if r.start_missed > 0 {
            None
        } else {
            timeline::quantile(&r.start_delays, 1.0)
        }
    };
    let smoothing = settings
        .recognize
        .smooth
        .map_or("auto".to_owned(), |s| format!("{s} s"));
    let epsilon = settings
        .recognize
        .epsilon
        .map_or("noise test".to_owned(), |e| format!("{e} rad²/s"));
    let mut source = Vec::new();
    if !files.is_empty() {
        source.push(format!(
            "{} sequence file(s) in {}",
            files.len(),
            args.scenarios.display()
        ));
    }
    if let Some(n) = args.random_sequences {
        source.push(format!("{n} random sequences, seed {}", args.seed));
    }
    let source = source.join(" and ");
    let dt = args
        .dt
        .map_or("the sequences'".to_owned(), |d| format!("{d} s"));
    let elapsed = started.elapsed().as_secs_f64();

    let stdout = std::io::stdout();
    let mut w = stdout.lock();
    if args.json {
        let rows_json: Vec<Value> = rows
            .iter()
            .map(|r| {
                json!({
                    "condition": r.label,
                    "sigma": r.sigma,
                    "quantize": r.bits,
                    "jitter": r.jitter,
                    "velocity_noise": r.velocity,
                    "pool": r.variant,
                    "grace_s": r.grace,
                    "runs": r.runs,
                    "errors": r.errors,
                    "right": r.right,
                    "counted": r.counted,
                    "share_right": share(r),
                    "switches": r.switches,
                    "missed": r.missed,
                    "delay_p50_s": timeline::quantile(&r.delays, 0.5),
                    "delay_max_s": delay_max(r),
                    "start_delay_max_s": start_max(r),
                    "start_missed": r.start_missed,
                    "flicker_max": r.flicker_max,
                    "hypotheses": r.hypotheses,
                    "hypotheses_per_s": r.hypotheses as f64 / r.seconds.max(1e-9),
                })
            })
            .collect();
        let runs_json: Vec<Value> = jobs
            .iter()
            .zip(&outcomes)
            .map(|(job, o)| {
                let c = conditions[job.condition];
                let s = timeline::summary(&o.scores);
                json!({
                    "case": cases[job.case].name,
                    "sigma": c.sigma,
                    "quantize": c.bits,
                    "jitter": c.jitter,
                    "velocity_noise": c.velocity,
                    "seed": job.seed,
                    "pool": VARIANTS[job.variant],
                    "share_right": s.share,
                    "delays_s": o.scores.iter().map(|p| p.delay).collect::<Vec<_>>(),
                    "flicker": o.scores.iter().map(|p| p.flicker).collect::<Vec<_>>(),
                    "hypotheses": o.hypotheses,
                    "error": o.error,
                })
            })
            .collect();
        let cases_json: Vec<Value> = cases
            .iter()
            .map(|c| {
                json!({
                    "name": c.name,
                    "phases": c.phases.iter().map(|(t, s)| json!({"t": t, "stack": s})).collect::<Vec<_>>(),
                    "samples": c.times.len(),
                    "attempts": c.attempts,
                })
            })
            .collect();
        let out = json!({
            "source": source,
            "config": cfg_origin,
            "settings": {
                "window_s": settings.window,
                "hop": settings.hop,
                "smoothing": smoothing,
                "epsilon": settings.recognize.epsilon,
            },
            "dt": args.dt,
            "seeds": args.seeds,
            "random_rejected": rejections.json(),
            "conditions": rows_json,
            "runs": runs_json,
            "cases": cases_json,
            "threads": threads,
            "elapsed_s": elapsed,
            "simulation_s": generated,
            "streaming_s": streamed,
        });
        writeln!(w, "{}", serde_json::to_string(&out)?)?;
        return Ok(());
    }
    writeln!(
        w,
        "{source}, dt {dt}, streamed as revctld would ({cfg_origin}: window {} s, hop {}, smoothing {smoothing}, epsilon {epsilon}); {} seeds per σ > 0",
        settings.window, settings.hop, args.seeds
    )?;
    if args.random_sequences.is_some() {
        let draws: usize = cases.iter().filter_map(|c| c.attempts).sum();
        let accepted = cases.iter().filter(|c| c.attempts.is_some()).count();
        writeln!(
            w,
            "{draws} draws for {accepted} accepted random sequences{}",
            rejections.suffix()
        )?;
    }
    writeln!(
        w,
        "right: hypotheses whose active set equals the phase's stack, counted from 150 ms after each switch ({} ms at σ ≥ {} mrad); delay: from a switch to the first right hypothesis (start: from the first sample); flicker: most changes of the set in a phase after its first right hypothesis",
        1e3 * GRACE_NOISY,
        1e3 * GRACE_NOISE
    )?;
    writeln!(
        w,
        "{:<12} {:<13} {:>5} {:>7} {:>10} {:>10} {:>7} {:>10} {:>8} {:>7}",
        "condition",
        "pool",
        "runs",
        "right",
        "delay p50",
        "delay max",
        "missed",
        "start max",
        "flicker",
        "hyp/s"
    )?;
    for r in &rows {
        writeln!(
            w,
            "{:<12} {:<13} {:>5} {:>6.1}% {:>10} {:>10} {:>7} {:>10} {:>8} {:>7.0}",
            r.label,
            r.variant,
            r.runs,
            100.0 * share(r),
            ms(timeline::quantile(&r.delays, 0.5)),
            if r.missed > 0 {
                "never".to_owned()
            } else {
                ms(delay_max(r))
            },
            format!("{}/{}", r.missed, r.switches),
            if r.start_missed > 0 {
                "never".to_owned()
            } else {
                ms(start_max(r))
            },
            r.flicker_max,
            r.hypotheses as f64 / r.seconds.max(1e-9),
        )?;
    }
    let errors: Vec<String> = jobs
        .iter()
        .zip(&outcomes)
        .filter_map(|(job, o)| {
            o.error.as_ref().map(|e| {
                format!(
                    "  {} {} seed {}: {e}",
                    cases[job.case].name,
                    conditions[job.condition].label(),
                    job.seed.map_or("-".to_owned(), |s| s.to_string())
                )
            })
        })
        .collect();
    if !errors.is_empty() {
        writeln!(w, "errors ({}):", errors.len())?;
        for e in errors {
            writeln!(w, "{e}")?;
        }
    }
    writeln!(
        w,
        "elapsed {elapsed:.2} s ({} runs on {threads} threads; simulation {generated:.2} s, streaming {streamed:.2} s)",
        jobs.len()
    )?;
    Ok(())
}
