//! `revctl-bench latency`: end to end, transport floor and stages in one run.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::{ensure, Context, Result};
use revctl::config::{DaemonConfig, Wake};
use revctl::robot::Robot;
use revctl::task::Pool;
use revctl::window::StreamSettings;
use revctl_bench::engine::{measure_stages, Replay, Stages};
use revctl_bench::live::{self, wake_name, LivePlan, StagePublisher};
use revctl_bench::machine::{pin_current_thread, provenance, Interfered};
use revctl_bench::motion::LoopedMotion;
use revctl_bench::pools::HUMANOID_POOL;
use revctl_bench::stats::{header, row, Percentiles};
use serde_json::{json, Map, Value};

use super::{find_daemon, write_json, CpuArgs, ModeArg};

/// Grid step of the simulated motion (s); sent samples interpolate it.
pub const MOTION_DT: f64 = 0.001;

/// `latency` options.
#[derive(Debug, clap::Args)]
pub struct LatencyArgs {
    /// Joint states per second sent by the controller.
    #[arg(long, default_value_t = 1000.0)]
    pub rate: f64,
    /// Seconds measured (after the warm-up), per measure.
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
    /// Seconds sent before measuring (window fill, connections).
    #[arg(long, default_value_t = 2.0)]
    pub warmup: f64,
    /// Wake-up mode of the daemon (and of the echo and the bench's receiver).
    #[arg(long, value_enum, default_value = "spin")]
    pub mode: ModeArg,
    /// Also write the results, commit, machine and settings to FILE as JSON.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Paper scenario played (looped) by the controller (config/scenarios).
    #[arg(long, default_value = "2b")]
    pub scenario: String,
    /// Window length of the daemon (s); default: config/daemon.toml's.
    #[arg(long)]
    pub window: Option<f64>,
    /// A hypothesis every HOP samples; default: config/daemon.toml's.
    #[arg(long)]
    pub hop: Option<usize>,
    /// revctld to run (default: next to this executable, or $REVCTLD).
    #[arg(long, value_name = "PATH")]
    pub daemon: Option<PathBuf>,
    /// Skip the in-process stage timings.
    #[arg(long)]
    pub no_stages: bool,
    #[command(flatten)]
    pub cpus: CpuArgs,
}

/// A thread busy-polling on a CPU until dropped (the bench's receiver in
/// spin mode, while the stages are timed).
struct Spinner {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Spinner {
    fn start(cpu: usize) -> Result<Spinner> {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let (tx, rx) = std::sync::mpsc::channel();
        let thread = std::thread::spawn(move || {
            tx.send(pin_current_thread(cpu)).ok();
            // As the bench's receiver: read the clock, poll, spin.
            while !flag.load(Ordering::Relaxed) {
                std::hint::black_box(revctl::ipc::now_ns());
                std::hint::spin_loop();
            }
        });
        rx.recv().context("the spinner thread")??;
        Ok(Spinner {
            stop,
            thread: Some(thread),
        })
    }
}

impl Drop for Spinner {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            t.join().ok();
        }
    }
}

/// Warns when other processes took, or the hypervisor stole, more than 5 %
/// of a CPU during a measured period; returns whether it warned.
pub fn warn_interference(what: &str, s: &Percentiles) -> bool {
    let get = |k: &str| s.extra.get(k).and_then(Value::as_f64);
    if let (Some(others), Some(steal)) = (get("other_processes_cpus"), get("steal_cpus")) {
        if let Some(w) = (Interfered { others, steal }).warning(what) {
            eprintln!("{w}");
            return true;
        }
    }
    false
}

/// The stage histograms as summaries, with what each covers.
pub fn stage_summaries(s: &Stages) -> Vec<(&'static str, Percentiles, &'static str)> {
    vec![
        ("validation", s.validation.summary(s.rejected), "Stream::validate: time order + forward kinematics (finite, size, unit quaternion)"),
        ("kinematics", s.kinematics.summary(0), "Evaluator::update: forward kinematics, contact elimination, every task's Jacobian on the actuated joints (in prepare, for the next sample)"),
        ("cache_update", s.cache_update.summary(0), "Stream::push − validation: velocity, J q̇, energies of the cached levels, fit moments, running sums"),
        ("push", s.push.summary(s.rejected), "Stream::push as a whole (validation + cache update)"),
        ("prepare", s.prepare.summary(0), "Stream::prepare after publishing, off the latency path: next sample's kinematics, projector chain, J V, bounded rebuild, window slide, fit-block merge"),
        ("selection", s.selection.summary(0), "Stream::hypothesis: selection over the window (Algorithm 1 on the running sums), switch check"),
        ("publish", s.publish.summary(0), "msg::Hypothesis::encode + loan_uninit + write_payload + send"),
        ("notify", s.notify.summary(0), "Notifier::notify of the hypothesis event"),
    ]
}

/// Runs `latency`.
pub fn run(args: &LatencyArgs) -> Result<()> {
    ensure!(
        args.rate.is_finite() && args.rate > 0.0,
        "--rate {} is not a rate (Hz)",
        args.rate
    );
    ensure!(
        args.seconds > 0.0 && args.warmup >= 0.0,
        "--seconds must be > 0, --warmup ≥ 0"
    );
    revctl::ipc::init_iceoryx_log();
    let prov = provenance();
    let defaults = DaemonConfig::default();
    let window = args.window.unwrap_or(defaults.window.seconds);
    let hop = args.hop.unwrap_or(defaults.window.hop).max(1);
    let daemon = find_daemon(args.daemon.as_deref())?;
    let exe = std::env::current_exe().context("cannot locate this executable")?;
    let robot = Robot::hrp2();
    let pool = Pool::humanoid(&robot.model)?;
    let motion = LoopedMotion::paper(&args.scenario, MOTION_DT, 1.0);
    let cpus = args.cpus.pair();
    eprintln!(
        "latency: {} Hz, {} s measured after {} s warm-up, window {window} s, hop {hop}, motion {} ({:.1} s, looped), CPUs {}",
        args.rate,
        args.seconds,
        args.warmup,
        motion.label,
        motion.period(),
        cpus.map_or("not pinned".into(), |(d, b)| format!("daemon {d}, bench {b}")),
    );

    let mut stage_rows = Vec::new();
    let mut stage_info = Value::Null;
    if !args.no_stages {
        if let Some((d, _)) = cpus {
            pin_current_thread(d)?;
        }
        eprintln!(
            "stages: in-process, the same samples, CPU {}",
            cpus.map_or("any".into(), |c| c.0.to_string())
        );
        let publisher = StagePublisher::new(&robot.model, &pool)?;
        let settings = StreamSettings {
            window,
            ..StreamSettings::default()
        };
        let n = ((args.warmup + args.seconds) * args.rate).round() as usize;
        let skip = (args.warmup * args.rate).round() as usize;
        // Live in spin mode the bench's thread busy-polls on the other CPU,
        // and on this machine that slows the daemon's CPU down (shared
        // core resources): the stages are timed beside the same load.
        let beside = match (args.mode.wakes()[0], cpus) {
            (Wake::Spin, Some((_, b))) => Some(Spinner::start(b)?),
            _ => None,
        };
        let stage_beside = if beside.is_some() {
            "busy-polling thread"
        } else {
            "idle"
        };
        let stages = measure_stages(
            &robot.model,
            HUMANOID_POOL,
            settings,
            Replay {
                motion: &motion,
                rate: args.rate,
                samples: n,
                skip,
                paced: true,
            },
            |h, k| publisher.publish(h, k),
        )?;
        drop(beside);
        eprintln!(
            "stages: {} samples recorded, {} without a hypothesis (window short), {} window restarts at task switches",
            stages.push.len(),
            stages.no_hypothesis,
            stages.switches
        );
        stage_info = json!({
            "samples": stages.push.len(),
            "no_hypothesis": stages.no_hypothesis,
            "switches": stages.switches,
            "rejected": stages.rejected,
            "cpu": cpus.map(|c| c.0),
            "other_cpu": stage_beside,
        });
        stage_rows = stage_summaries(&stages);
    }

    let mut runs: Vec<(Wake, Percentiles, Percentiles)> = Vec::new();
    for wake in args.mode.wakes() {
        let plan = LivePlan {
            rate: args.rate,
            warmup: args.warmup,
            seconds: args.seconds,
            wake,
            cpus,
            window,
            hop,
        };
        eprintln!("transport floor ({}): echo process …", wake_name(wake));
        let floor = live::transport_floor(&plan, &exe, &robot.model, &motion)?;
        eprintln!("end to end ({}): {} …", wake_name(wake), daemon.display());
        let e2e = live::end_to_end(&plan, &daemon, &robot.model, &pool, &motion)?;
        runs.push((wake, e2e.summary, floor.summary));
    }

    let width = 22;
    println!("{}", header("measure", width));
    for (wake, e2e, floor) in &runs {
        println!(
            "{}",
            row(&format!("end_to_end ({})", wake_name(*wake)), width, e2e)
        );
        println!(
            "{}",
            row(&format!("transport ({})", wake_name(*wake)), width, floor)
        );
    }
    for (name, s, _) in &stage_rows {
        println!("{}", row(name, width, s));
    }
    for (wake, e2e, _) in &runs {
        if let Some(st) = e2e.extra.get("daemon_status").filter(|v| !v.is_null()) {
            let f = |k: &str| st.get(k).and_then(Value::as_f64).unwrap_or(f64::NAN);
            println!(
                "{}: revctld's own figures (last {} hypotheses): hop work p50 {:.1} µs, p99 {:.1} µs; stamp → published p50 {:.1} µs, p99 {:.1} µs",
                wake_name(*wake),
                f("over_hypotheses"),
                f("hop_p50_us"),
                f("hop_p99_us"),
                f("latency_p50_us"),
                f("latency_p99_us"),
            );
        }
    }
    for (wake, e2e, floor) in &runs {
        for (what, s) in [("end to end", e2e), ("transport floor", floor)] {
            warn_interference(&format!("{what} ({})", wake_name(*wake)), s);
        }
    }
    for (wake, e2e, floor) in &runs {
        println!(
            "{}: end-to-end p99 − floor p99 = {:.1} µs; skipped {}, unanswered {}, lost at the daemon {}, achieved rate {:.1} Hz",
            wake_name(*wake),
            e2e.p99_us - floor.p99_us,
            e2e.extra.get("skipped").unwrap_or(&Value::Null),
            e2e.extra.get("unanswered").unwrap_or(&Value::Null),
            e2e.extra.get("dropped_at_daemon").unwrap_or(&Value::Null),
            e2e.extra
                .get("achieved_rate_hz")
                .and_then(Value::as_f64)
                .unwrap_or(f64::NAN),
        );
    }

    if let Some(path) = &args.json {
        let mut out: Map<String, Value> = prov;
        out.insert(
            "settings".into(),
            json!({
                "rate_hz": args.rate,
                "seconds": args.seconds,
                "warmup_s": args.warmup,
                "mode": runs.iter().map(|r| wake_name(r.0)).collect::<Vec<_>>().join(","),
                "window_s": window,
                "hop": hop,
                "motion": motion.label,
                "robot": "hrp2",
                "pool": pool.name,
                "pool_tasks": pool.tasks.len(),
                "cpus": cpus.map(|(d, b)| json!({"daemon": d, "bench": b})),
                "daemon": daemon.display().to_string(),
            }),
        );
        if let [(_, e2e, floor)] = runs.as_slice() {
            out.insert("end_to_end".into(), e2e.to_json());
            out.insert("transport".into(), floor.to_json());
        } else {
            let by_mode = |pick: &dyn Fn(&(Wake, Percentiles, Percentiles)) -> Value| {
                Value::Object(
                    runs.iter()
                        .map(|r| (wake_name(r.0).to_owned(), pick(r)))
                        .collect(),
                )
            };
            out.insert("end_to_end".into(), by_mode(&|r| r.1.to_json()));
            out.insert("transport".into(), by_mode(&|r| r.2.to_json()));
        }
        out.insert("stages".into(), stage_info);
        for (name, s, covers) in &stage_rows {
            let mut j = s.to_json();
            j["covers"] = json!(covers);
            out.insert((*name).to_owned(), j);
        }
        write_json(path, &Value::Object(out))?;
    }
    Ok(())
}
