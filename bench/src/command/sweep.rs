//! `revctl-bench sweep`: how the per-sample cost scales with the window
//! length, the pool size and the robot size (engine only, in-process), and
//! the end-to-end latency with the rate, up to the highest sustained rate
//! (live, through revctld).

use std::path::PathBuf;

use anyhow::{ensure, Context, Result};
use clap::ValueEnum;
use revctl::config::DaemonConfig;
use revctl::model::neutral;
use revctl::robot::Robot;
use revctl::task::Pool;
use revctl::window::StreamSettings;
use revctl_bench::engine::{time_stream, StreamTiming};
use revctl_bench::live::{self, wake_name, LivePlan};
use revctl_bench::machine::{pin_current_thread, provenance, Interfered, Interference};
use revctl_bench::motion::LoopedMotion;
use revctl_bench::pools::{chain_pool, chain_urdf, humanoid_pool_of_size, load_pool, talos_pool};
use revctl_bench::stats::{header, row, Percentiles};
use revctl_bench::talos_urdf;
use serde_json::{json, Map, Value};

use super::latency::MOTION_DT;
use super::{find_daemon, write_json, CpuArgs, ModeArg};

/// What to sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Sweep {
    /// Window length 0.25–4 s (paper motion, shipped pool).
    Window,
    /// Pool size 4–16 tasks (paper motion).
    Pool,
    /// Robot size: the humanoid, Talos, synthetic chains of 12–60 DOF.
    Robot,
    /// End to end through revctld at 200 Hz – 10 kHz.
    Rate,
    /// The highest rate revctld sustains without drops.
    MaxRate,
    /// All of the above.
    All,
}

/// `sweep` options.
#[derive(Debug, clap::Args)]
pub struct SweepArgs {
    /// What to sweep.
    #[arg(value_enum)]
    pub what: Sweep,
    /// Sample rate of the engine-only sweeps (Hz).
    #[arg(long, default_value_t = 1000.0)]
    pub rate: f64,
    /// Length of the engine-only sweeps' motion (s).
    #[arg(long, default_value_t = 12.0)]
    pub motion_seconds: f64,
    /// Window lengths (s) of the window sweep.
    #[arg(long, value_delimiter = ',', default_value = "0.25,0.5,1,2,4")]
    pub windows: Vec<f64>,
    /// Pool sizes of the pool sweep.
    #[arg(long, value_delimiter = ',', default_value = "4,6,9,12,16")]
    pub pools: Vec<usize>,
    /// Chain sizes (DOF) of the robot sweep.
    #[arg(long, value_delimiter = ',', default_value = "12,24,36,48,60")]
    pub chains: Vec<usize>,
    /// Rates (Hz) of the rate sweep.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "200,500,1000,2000,5000,10000"
    )]
    pub rates: Vec<f64>,
    /// Seconds measured per live run (rate sweep, each max-rate trial).
    #[arg(long, default_value_t = 5.0)]
    pub seconds: f64,
    /// Seconds sent before each live measurement.
    #[arg(long, default_value_t = 2.0)]
    pub warmup: f64,
    /// Wake-up mode of the live sweeps.
    #[arg(long, value_enum, default_value = "spin")]
    pub mode: ModeArg,
    /// Paper scenario of the engine sweeps and the live controller.
    #[arg(long, default_value = "2b")]
    pub scenario: String,
    /// revctld to run (default: next to this executable, or $REVCTLD).
    #[arg(long, value_name = "PATH")]
    pub daemon: Option<PathBuf>,
    /// Also write the results, commit, machine and settings to FILE as JSON.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    #[command(flatten)]
    pub cpus: CpuArgs,
}

struct EngineRow {
    label: String,
    fields: Map<String, Value>,
    timing: StreamTiming,
}

/// `time_stream`, with the CPU other processes took and the hypervisor
/// stole meanwhile (warned about above 5 % of a CPU), as the row's first
/// fields `other_processes_cpus`, `steal_cpus`.
fn timed(label: &str, run: impl FnOnce() -> StreamTiming) -> (StreamTiming, Map<String, Value>) {
    let i = Interference::start(&[]);
    let t = run();
    let got = i.end();
    if let Some(w) = got.and_then(|g| g.warning(label)) {
        eprintln!("{w}");
    }
    let (others, steal) = Interfered::json(got);
    let mut fields = Map::new();
    fields.insert("other_processes_cpus".into(), others);
    fields.insert("steal_cpus".into(), steal);
    (t, fields)
}

impl EngineRow {
    fn json(&self) -> Value {
        let mut m = self.fields.clone();
        m.insert(
            "sample".into(),
            self.timing.sample.summary(self.timing.rejected).to_json(),
        );
        m.insert("critical".into(), self.timing.critical.summary(0).to_json());
        m.insert(
            "selection".into(),
            self.timing.selection.summary(0).to_json(),
        );
        m.insert("switches".into(), json!(self.timing.switches));
        m.insert("held".into(), json!(self.timing.held));
        m.insert("mean_window_samples".into(), json!(self.timing.mean_window));
        Value::Object(m)
    }
}

fn print_engine(title: &str, rows: &[EngineRow]) {
    let width = 30;
    println!("\n{title}: Stream::push + selection + prepare per sample (crit: push + selection)");
    println!(
        "{}  {:>9} {:>9} {:>9} {:>9} {:>8} {:>8} {:>8}",
        header("", width),
        "crit p50",
        "crit p99",
        "sel p50",
        "sel p99",
        "switches",
        "held",
        "window"
    );
    for r in rows {
        let sel = r.timing.selection.summary(0);
        let crit = r.timing.critical.summary(0);
        println!(
            "{}  {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>8} {:>8} {:>8.0}",
            row(&r.label, width, &r.timing.sample.summary(r.timing.rejected)),
            crit.p50_us,
            crit.p99_us,
            sel.p50_us,
            sel.p99_us,
            r.timing.switches,
            r.timing.held,
            r.timing.mean_window
        );
    }
}

/// The highest rate passing `ok`: from 1000 Hz, doubling while it passes
/// (up to 64 kHz) or halving while it fails (down to 125 Hz), then four
/// geometric bisection steps (rounded to 100 Hz) between the last passing
/// and the first failing rate. Returns (highest passing, lowest failing).
fn highest(
    run_at: &mut impl FnMut(f64) -> Result<Percentiles>,
    ok: &impl Fn(f64, &Percentiles) -> bool,
) -> Result<(Option<f64>, Option<f64>)> {
    let (mut good, mut bad) = (None, None);
    let mut rate: f64 = 1000.0;
    let up = ok(rate, &run_at(rate)?);
    if up {
        good = Some(rate);
        while rate < 64_000.0 {
            rate *= 2.0;
            if ok(rate, &run_at(rate)?) {
                good = Some(rate);
            } else {
                bad = Some(rate);
                break;
            }
        }
    } else {
        bad = Some(rate);
        while rate > 125.0 {
            rate /= 2.0;
            if ok(rate, &run_at(rate)?) {
                good = Some(rate);
                break;
            }
            bad = Some(rate);
        }
    }
    if let (Some(mut lo), Some(mut hi)) = (good, bad) {
        for _ in 0..4 {
            let mid = ((lo * hi).sqrt() / 100.0).round() * 100.0;
            if mid <= lo || mid >= hi {
                break;
            }
            if ok(mid, &run_at(mid)?) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        good = Some(lo);
        bad = Some(hi);
    }
    Ok((good, bad))
}

/// Runs `sweep`.
pub fn run(args: &SweepArgs) -> Result<()> {
    ensure!(
        args.rate > 0.0 && args.motion_seconds > 0.0,
        "--rate and --motion-seconds must be > 0"
    );
    revctl::ipc::init_iceoryx_log();
    let mut out: Map<String, Value> = provenance();
    let cpus = args.cpus.pair();
    let all = args.what == Sweep::All;
    let engine = all || matches!(args.what, Sweep::Window | Sweep::Pool | Sweep::Robot);
    out.insert(
        "settings".into(),
        json!({
            "engine_rate_hz": args.rate,
            "motion_seconds": args.motion_seconds,
            "paper_motion": format!(
                "paper {} slowed ×{}",
                args.scenario,
                (args.motion_seconds / revctl_bench::motion::scenario_duration(&args.scenario)).max(1.0)
            ),
            "live_seconds": args.seconds,
            "live_warmup_s": args.warmup,
            "live_mode": format!("{:?}", args.mode).to_lowercase(),
            "cpus": cpus.map(|(d, b)| json!({"daemon": d, "bench": b})),
        }),
    );
    if engine {
        if let Some((d, _)) = cpus {
            pin_current_thread(d)?;
        }
    }
    let samples = (args.motion_seconds * args.rate).round() as usize;
    // One engine row's timing: `samples` samples of `motion` at the sweep's
    // rate through a stream, recorded from sample `skip` on, with the CPU
    // other processes took meanwhile (`timed`).
    let time_row = |label: &str,
                    model: &revctl::model::Model,
                    pool: Pool,
                    settings: StreamSettings,
                    motion: &LoopedMotion,
                    skip: usize| {
        timed(label, || {
            time_stream(model, pool, settings, motion, args.rate, samples, skip)
        })
    };
    let paper =
        || LoopedMotion::paper_lasting(&args.scenario, 1.0 / args.rate, args.motion_seconds);
    let hrp2 = Robot::hrp2();

    if all || args.what == Sweep::Window {
        let motion = paper();
        let max_w = args.windows.iter().copied().fold(0.0, f64::max);
        let skip = ((max_w + 0.5) * args.rate).round() as usize;
        ensure!(
            skip < samples,
            "--motion-seconds must exceed the longest window + 0.5 s"
        );
        let mut rows = Vec::new();
        for &w in &args.windows {
            eprintln!("window {w} s …");
            let pool = Pool::humanoid(&hrp2.model)?;
            let settings = StreamSettings {
                window: w,
                ..StreamSettings::default()
            };
            let label = format!("window {w} s");
            let (timing, mut fields) = time_row(&label, &hrp2.model, pool, settings, &motion, skip);
            fields.insert("window_s".into(), json!(w));
            rows.push(EngineRow {
                label,
                fields,
                timing,
            });
        }
        print_engine(
            &format!(
                "window length ({}, 9 tasks, {} Hz)",
                motion.label, args.rate
            ),
            &rows,
        );
        if let (Some(a), Some(b)) = (rows.first(), rows.last()) {
            let (sa, sb) = (a.timing.sample.summary(0), b.timing.sample.summary(0));
            println!(
                "per-hop cost, {} vs {}: p50 ×{:.2}, p99 ×{:.2}",
                b.label,
                a.label,
                sb.p50_us / sa.p50_us,
                sb.p99_us / sa.p99_us
            );
        }
        out.insert(
            "window".into(),
            Value::Array(rows.iter().map(EngineRow::json).collect()),
        );
    }

    if all || args.what == Sweep::Pool {
        let motion = paper();
        let skip = ((DaemonConfig::default().window.seconds + 0.5) * args.rate).round() as usize;
        let mut rows = Vec::new();
        for &size in &args.pools {
            eprintln!("pool of {size} tasks …");
            let text = humanoid_pool_of_size(size, &motion.stack)?;
            let pool = load_pool(&text, &hrp2.model, &format!("{size} tasks"))?;
            let dims: usize = pool.tasks.iter().map(|t| t.dim).sum();
            let (timing, mut fields) = time_row(
                &format!("{size} tasks"),
                &hrp2.model,
                pool,
                StreamSettings::default(),
                &motion,
                skip,
            );
            fields.insert("tasks".into(), json!(size));
            fields.insert("task_rows".into(), json!(dims));
            rows.push(EngineRow {
                label: format!("{size} tasks ({dims} rows)"),
                fields,
                timing,
            });
        }
        print_engine(
            &format!("pool size ({}, window 1 s, {} Hz)", motion.label, args.rate),
            &rows,
        );
        out.insert(
            "pool".into(),
            Value::Array(rows.iter().map(EngineRow::json).collect()),
        );
    }

    if all || args.what == Sweep::Robot {
        let skip = ((DaemonConfig::default().window.seconds + 0.5) * args.rate).round() as usize;
        let no_switch = StreamSettings {
            detect_switches: false,
            ..StreamSettings::default()
        };
        let mut cases: Vec<(String, Robot, String, LoopedMotion, StreamSettings)> = Vec::new();
        cases.push((
            "hrp2".into(),
            hrp2.clone(),
            revctl_bench::pools::HUMANOID_POOL.into(),
            paper(),
            StreamSettings::default(),
        ));
        let half = hrp2.posture("half_sitting").ok().map(<[f64]>::to_vec);
        cases.push((
            "hrp2".into(),
            hrp2.clone(),
            revctl_bench::pools::HUMANOID_POOL.into(),
            LoopedMotion::random_smooth(
                &hrp2.model,
                half.as_deref(),
                args.motion_seconds,
                1.0 / args.rate,
                11,
            ),
            no_switch,
        ));
        match talos_urdf().and_then(|p| {
            let text = std::fs::read_to_string(&p).with_context(|| format!("{}", p.display()))?;
            Ok(Robot::from_urdf(&text, true)?)
        }) {
            Ok(talos) => {
                let m = LoopedMotion::random_smooth(
                    &talos.model,
                    None,
                    args.motion_seconds,
                    1.0 / args.rate,
                    12,
                );
                cases.push(("talos".into(), talos, talos_pool(), m, no_switch));
            }
            Err(e) => eprintln!("note: Talos skipped: {e:#}"),
        }
        for &dof in &args.chains {
            let chain = Robot::from_urdf(&chain_urdf(dof), false)?;
            let mut q0 = neutral(&chain.model);
            let mut rng = revctl_bench::SplitMix64::new(dof as u64);
            q0.iter_mut().for_each(|x| *x = 0.6 * (rng.uniform() - 0.5));
            let m = LoopedMotion::random_smooth(
                &chain.model,
                Some(&q0),
                args.motion_seconds,
                1.0 / args.rate,
                13,
            );
            cases.push((format!("chain{dof}"), chain, chain_pool(dof), m, no_switch));
        }
        let mut rows = Vec::new();
        for (name, robot, pool_text, motion, settings) in cases {
            eprintln!("robot {name}, {} …", motion.label);
            let pool = load_pool(&pool_text, &robot.model, &name)?;
            let dims: usize = pool.tasks.iter().map(|t| t.dim).sum();
            let n = robot.model.n_actuated();
            let tasks = pool.tasks.len();
            let (timing, mut fields) = time_row(&name, &robot.model, pool, settings, &motion, skip);
            fields.insert("robot".into(), json!(name));
            fields.insert("nq".into(), json!(robot.model.nq));
            fields.insert("actuated".into(), json!(n));
            fields.insert("tasks".into(), json!(tasks));
            fields.insert("task_rows".into(), json!(dims));
            fields.insert("motion".into(), json!(motion.label));
            fields.insert("detect_switches".into(), json!(settings.detect_switches));
            rows.push(EngineRow {
                label: format!(
                    "{name} n={n} ({})",
                    if motion.stack.is_empty() {
                        "random"
                    } else {
                        "paper"
                    }
                ),
                fields,
                timing,
            });
        }
        print_engine(
            &format!("robot size (9 tasks, window 1 s, {} Hz)", args.rate),
            &rows,
        );
        out.insert(
            "robot".into(),
            Value::Array(rows.iter().map(EngineRow::json).collect()),
        );
    }

    let live_sweep = all || matches!(args.what, Sweep::Rate | Sweep::MaxRate);
    if live_sweep {
        let daemon = find_daemon(args.daemon.as_deref())?;
        let robot = Robot::hrp2();
        let pool = Pool::humanoid(&robot.model)?;
        let motion = LoopedMotion::paper(&args.scenario, MOTION_DT, 1.0);
        let defaults = DaemonConfig::default();
        let wake = args.mode.wakes()[0];
        let trial = |rate: f64| -> Result<Percentiles> {
            let plan = LivePlan {
                rate,
                warmup: args.warmup,
                seconds: args.seconds,
                wake,
                cpus,
                window: defaults.window.seconds,
                hop: defaults.window.hop,
            };
            // A trial disturbed from outside (other processes, the
            // hypervisor, or the bench not keeping the rate) says nothing
            // about the daemon: it is run again, three times at most.
            let mut s = None;
            for attempt in 1..=3 {
                let got = live::end_to_end(&plan, &daemon, &robot.model, &pool, &motion)?.summary;
                let disturbed = super::latency::warn_interference(&format!("{rate} Hz"), &got)
                    || got
                        .extra
                        .get("achieved_rate_hz")
                        .and_then(Value::as_f64)
                        .is_some_and(|a| a < 0.97 * rate);
                let got = got.with("disturbed", disturbed).with("attempt", attempt);
                s = Some(got);
                if !disturbed {
                    break;
                }
            }
            Ok(s.expect("at least one attempt"))
        };
        if all || args.what == Sweep::Rate {
            let width = 12;
            let mut rows = Vec::new();
            let mut lines = Vec::new();
            for &rate in &args.rates {
                eprintln!("end to end at {rate} Hz ({}) …", wake_name(wake));
                let s = trial(rate)?;
                lines.push(row(&format!("{rate} Hz"), width, &s));
                let mut j = s.to_json();
                j["rate_hz"] = json!(rate);
                rows.push(j);
            }
            println!(
                "\nrate: end to end through revctld ({}, {} s each)",
                wake_name(wake),
                args.seconds
            );
            println!("{}", header("rate", width));
            lines.iter().for_each(|l| println!("{l}"));
            out.insert("rate".into(), Value::Array(rows));
        }
        if all || args.what == Sweep::MaxRate {
            // Every trial run once, kept by rate; both criteria are judged on them.
            let mut trials: Vec<(f64, Percentiles)> = Vec::new();
            let mut run_at = |rate: f64| -> Result<Percentiles> {
                if let Some((_, s)) = trials.iter().find(|(r, _)| *r == rate) {
                    return Ok(s.clone());
                }
                eprintln!("max rate: trying {rate:.0} Hz …");
                let s = trial(rate)?;
                trials.push((rate, s.clone()));
                Ok(s)
            };
            let kept_rate = |rate: f64, s: &Percentiles| {
                s.extra
                    .get("achieved_rate_hz")
                    .and_then(Value::as_f64)
                    .is_some_and(|a| a >= 0.97 * rate)
            };
            let count =
                |s: &Percentiles, k: &str| s.extra.get(k).and_then(Value::as_u64).unwrap_or(0);
            // No drops: every sample answered by its own hypothesis.
            let strict = |rate: f64, s: &Percentiles| s.drops == 0 && kept_rate(rate, s);
            // No loss: the daemon may batch samples, but loses none.
            let lossless = |rate: f64, s: &Percentiles| {
                kept_rate(rate, s)
                    && count(s, "dropped_at_daemon") == 0
                    && count(s, "unanswered") == 0
                    && count(s, "lost_hypotheses") == 0
            };
            let strict_r = highest(&mut run_at, &strict)?;
            let lossless_r = highest(&mut run_at, &lossless)?;
            let show = |r: (Option<f64>, Option<f64>)| {
                format!(
                    "{} (first failing: {})",
                    r.0.map_or("none ≥ 100 Hz".into(), |g| format!("{g:.0} Hz")),
                    r.1.map_or("none up to 64 kHz".into(), |b| format!("{b:.0} Hz")),
                )
            };
            println!(
                "\nhighest sustained rate ({}, {} s per trial): without drops {}; without loss {}",
                wake_name(wake),
                args.seconds,
                show(strict_r),
                show(lossless_r),
            );
            let trials_json: Vec<Value> = trials
                .iter()
                .map(|(r, s)| {
                    let mut j = s.to_json();
                    j["rate_hz"] = json!(r);
                    j["without_drops"] = json!(strict(*r, s));
                    j["without_loss"] = json!(lossless(*r, s));
                    j
                })
                .collect();
            out.insert(
                "max_rate".into(),
                json!({
                    "without_drops": {"sustained_hz": strict_r.0, "first_failing_hz": strict_r.1},
                    "without_loss": {"sustained_hz": lossless_r.0, "first_failing_hz": lossless_r.1},
                    "trials": trials_json,
                }),
            );
        }
    }

    if let Some(path) = &args.json {
        write_json(path, &Value::Object(out))?;
    }
    Ok(())
}
