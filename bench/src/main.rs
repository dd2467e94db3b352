//! `revctl-bench`: benchmark harness. `cargo run --release -p revctl-bench -- --help`.
//!
//! Subcommands (what each number means: bench/README.md):
//! - `latency`: end to end through the real revctld, the transport floor
//!   and the daemon's stages, percentiles from hdrhistogram;
//! - `sweep`: scaling in window length, pool size, robot size, rate, and
//!   the highest sustained rate;
//! - `compare-pinocchio`: revctl's per-configuration kinematics time against
//!   Pinocchio's, both measured in the same run;
//! - `analyze-throughput`: samples per second of the batch recogniser;
//! - `analyze-formats`: `revctl analyze` on a ROS 2 bag against the same
//!   motion as a recording (CSV).

mod command;

use std::path::PathBuf;
use std::process::{Command, ExitCode};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use revctl_bench::machine::{command_output, cpu_model};
use revctl_bench::{reference_python, repo_root, Workload};
use serde_json::{json, Value};

/// revctl benchmark harness.
#[derive(Debug, Parser)]
#[command(name = "revctl-bench", about)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Latency of live recognition at a rate: end to end through the real
    /// target/release/revctld (controller → daemon → hypothesis
    /// subscriber), the transport floor (the same samples echoed back
    /// without the engine) and the daemon's stages timed in-process;
    /// p50/p90/p99/p99.9/max and drops of each.
    Latency(command::latency::LatencyArgs),
    /// Scaling sweeps: window length, pool size, robot size (engine only,
    /// in-process), rate and the highest sustained rate (live, through revctld).
    Sweep(command::sweep::SweepArgs),
    /// The transport floor's echo process (started by `latency`).
    #[command(hide = true)]
    Echo(command::EchoArgs),
    /// Time revctl's per-configuration kinematics (FK + frame placements +
    /// frame Jacobians + CoM + CoM Jacobian) on the shipped humanoid and on
    /// Talos, then Pinocchio's for the same set (scripts/pinocchio_timing.py),
    /// and print both with their ratio.
    ComparePinocchio(CompareArgs),
    /// Samples per second of the batch recogniser (`revctl analyze`'s engine)
    /// on a 3 s, 200 Hz paper motion with the 9-task pool, one thread.
    AnalyzeThroughput(ThroughputArgs),
    /// `revctl analyze` on the same motions as a recording (CSV) and as a
    /// ROS 2 bag (MCAP): the time of each, and of the reading alone; exit
    /// code 1 if the bag takes more than `--limit` times the CSV.
    AnalyzeFormats(command::formats::FormatsArgs),
}

#[derive(Debug, clap::Args)]
struct ThroughputArgs {
    /// Paper scenario.
    #[arg(long, default_value = "2b")]
    scenario: String,
    /// Joint noise (rad).
    #[arg(long, default_value_t = 0.001)]
    noise: f64,
    /// Timed runs (median reported).
    #[arg(long, default_value_t = 20)]
    runs: usize,
}

fn analyze_throughput(args: &ThroughputArgs) -> anyhow::Result<()> {
    let f = revctl_bench::recognize_fixture::Fixture::new(&args.scenario, args.noise);
    let samples = f.traj.q.len();
    let _ = f.run();
    let mut times: Vec<f64> = (0..args.runs)
        .map(|_| {
            let t = std::time::Instant::now();
            std::hint::black_box(f.run());
            t.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    let med = times[times.len() / 2];
    println!(
        "analyze {} (noise {} rad): {} samples, median {:.2} ms, min {:.2} ms -> {:.0} samples/s",
        args.scenario,
        args.noise,
        samples,
        med * 1e3,
        times[0] * 1e3,
        samples as f64 / med
    );
    Ok(())
}

#[derive(Debug, clap::Args)]
struct CompareArgs {
    /// Also write the numbers, git commit and machine to FILE as JSON.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Configurations per timed repetition.
    #[arg(long, default_value_t = 20_000, value_parser = clap::value_parser!(u64).range(1..))]
    iters: u64,
    /// Timed repetitions (median and min are reported).
    #[arg(long, default_value_t = 7, value_parser = clap::value_parser!(u64).range(1..))]
    reps: u64,
    /// CPU both measurements are pinned to (default: the last allowed one).
    #[arg(long)]
    cpu: Option<usize>,
    /// Do not pin to a CPU.
    #[arg(long, conflicts_with = "cpu")]
    no_pin: bool,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let res = match cli.command {
        Cmd::ComparePinocchio(args) => compare_pinocchio(&args),
        Cmd::AnalyzeThroughput(args) => analyze_throughput(&args),
        Cmd::AnalyzeFormats(args) => command::formats::run(&args),
        Cmd::Latency(args) => command::latency::run(&args),
        Cmd::Sweep(args) => command::sweep::run(&args),
        Cmd::Echo(args) => revctl_bench::live::echo::run(&args.config, &args.service),
    };
    match res {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("revctl-bench: error: {e:#}");
            ExitCode::from(2)
        }
    }
}

/// Median and minimum, in µs per configuration, of the timed repetitions.
#[derive(Debug, Clone, Copy)]
struct Timing {
    median_us: f64,
    min_us: f64,
}

/// The quantities timed, with the key of each in pinocchio_timing.py's JSON.
const QUANTITIES: [(&str, &str); 3] = [
    ("fk_frames", "fk_frames_us"),
    ("jacobians", "jacobians_us"),
    ("total", "total_us"),
];

fn run_quantity(w: &Workload, quantity: &str, buf: &mut revctl_bench::Buffers, k: usize) {
    let q = w.q(k);
    match quantity {
        "fk_frames" => w.fk_frames(buf, q),
        "jacobians" => w.jacobians(buf, q),
        _ => w.total(buf, q),
    }
}

/// Times `quantity` on `w`: a warm-up pass, then `reps` timed loops over
/// `iters` configurations (cycling through the pool), each loop timed as a
/// whole with `Instant`.
fn time_quantity(w: &Workload, quantity: &str, iters: u64, reps: u64) -> Timing {
    let mut buf = w.buffers();
    let iters = iters as usize;
    for k in 0..iters.max(1000) {
        run_quantity(w, quantity, &mut buf, k);
    }
    let mut us: Vec<f64> = (0..reps)
        .map(|_| {
            let t0 = Instant::now();
            for k in 0..iters {
                run_quantity(w, quantity, &mut buf, k);
            }
            t0.elapsed().as_secs_f64() * 1e6 / iters as f64
        })
        .collect();
    us.sort_by(f64::total_cmp);
    let n = us.len();
    let median_us = if n % 2 == 1 {
        us[n / 2]
    } else {
        0.5 * (us[n / 2 - 1] + us[n / 2])
    };
    Timing {
        median_us,
        min_us: us[0],
    }
}

/// Pins the current thread to `cpu`, or to the last allowed CPU; returns the
/// CPU pinned to, if any.
fn pin(args: &CompareArgs) -> Result<Option<usize>> {
    if args.no_pin {
        return Ok(None);
    }
    let cores = core_affinity::get_core_ids().unwrap_or_default();
    let id = match args.cpu {
        Some(c) => {
            if !cores.is_empty() && !cores.iter().any(|k| k.id == c) {
                bail!(
                    "--cpu {c}: not an allowed CPU (allowed: {})",
                    cores
                        .iter()
                        .map(|k| k.id.to_string())
                        .collect::<Vec<_>>()
                        .join(", ")
                );
            }
            c
        }
        None => match cores.iter().map(|k| k.id).max() {
            Some(c) => c,
            None => {
                eprintln!("note: cannot list the CPUs; not pinned");
                return Ok(None);
            }
        },
    };
    if core_affinity::set_for_current(core_affinity::CoreId { id }) {
        Ok(Some(id))
    } else {
        eprintln!("note: cannot pin to CPU {id}; not pinned");
        Ok(None)
    }
}

/// Runs scripts/pinocchio_timing.py --json; its `{robot: {..._us}}` object.
fn pinocchio_timings(args: &CompareArgs, cpu: Option<usize>) -> Result<Value> {
    let python = reference_python()?;
    let script = repo_root().join("scripts").join("pinocchio_timing.py");
    let mut cmd = Command::new(&python);
    cmd.arg(&script)
        .arg("--json")
        .arg("--skip-missing")
        .args(["--iters", &args.iters.to_string()])
        .args(["--reps", &args.reps.to_string()])
        .current_dir(repo_root())
        .stderr(std::process::Stdio::inherit());
    if let Some(c) = cpu {
        cmd.args(["--cpu", &c.to_string()]);
    }
    eprintln!(
        "timing Pinocchio: {} {} --json ...",
        python.display(),
        script.display()
    );
    let out = cmd
        .output()
        .with_context(|| format!("cannot run {}", python.display()))?;
    if !out.status.success() {
        bail!("{} failed ({})", script.display(), out.status);
    }
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout
        .lines()
        .rev()
        .find(|l| l.trim_start().starts_with('{'))
        .with_context(|| format!("{} printed no JSON", script.display()))?;
    serde_json::from_str(line).with_context(|| format!("{}: bad JSON output", script.display()))
}

fn compare_pinocchio(args: &CompareArgs) -> Result<()> {
    // Before pinning: afterwards the process sees one CPU.
    let nproc = std::thread::available_parallelism().ok().map(|n| n.get());
    let cpu = pin(args)?;
    match cpu {
        Some(c) => eprintln!("pinned to CPU {c}"),
        None => eprintln!("not pinned"),
    }
    let workloads = Workload::all();

    // Ours first, then Pinocchio's, in the same run and on the same CPU.
    let mut ours = Vec::new();
    for w in &workloads {
        let times: Vec<Timing> = QUANTITIES
            .iter()
            .map(|(q, _)| {
                eprintln!(
                    "timing revctl: {} {q}, {} reps x {} configurations",
                    w.name, args.reps, args.iters
                );
                time_quantity(w, q, args.iters, args.reps)
            })
            .collect();
        ours.push(times);
    }
    let pin_json = pinocchio_timings(args, cpu)?;

    let pin_us = |robot: &str, key: &str| {
        pin_json
            .get(robot)
            .and_then(|r| r.get(key))
            .and_then(Value::as_f64)
    };
    println!(
        "per configuration, µs: revctl median (min) of {} reps x {} configurations; Pinocchio net median (scripts/pinocchio_timing.py)",
        args.reps, args.iters
    );
    println!(
        "{:<6} {:<10} {:>4} {:>4} {:>7} {:>10} {:>10} {:>13} {:>8}",
        "robot", "quantity", "nq", "nv", "frames", "revctl", "(min)", "Pinocchio", "ratio"
    );
    let mut robots_json = serde_json::Map::new();
    for (w, times) in workloads.iter().zip(&ours) {
        let mut qjson = serde_json::Map::new();
        for ((quantity, key), t) in QUANTITIES.iter().zip(times) {
            let p = pin_us(&w.name, key);
            let ratio = p.map(|p| p / t.median_us);
            println!(
                "{:<6} {:<10} {:>4} {:>4} {:>7} {:>10.3} {:>10.3} {:>13} {:>8}",
                w.name,
                quantity,
                w.model.nq,
                w.model.nv,
                w.frames.len(),
                t.median_us,
                t.min_us,
                p.map_or("-".to_owned(), |p| format!("{p:.3}")),
                ratio.map_or("-".to_owned(), |r| format!("{r:.2}")),
            );
            qjson.insert(
                (*quantity).to_owned(),
                json!({
                    "revctl_us": t.median_us,
                    "revctl_min_us": t.min_us,
                    "pinocchio_us": p,
                    "ratio": ratio,
                }),
            );
        }
        robots_json.insert(
            w.name.clone(),
            json!({
                "nq": w.model.nq,
                "nv": w.model.nv,
                "frames": w.frames.len(),
                "model_frames": w.model.frames.len(),
                "quantities": qjson,
            }),
        );
    }
    println!("ratio = Pinocchio / revctl (> 1: revctl is faster)");

    if let Some(path) = &args.json {
        let dirty = command_output("git", &["status", "--porcelain"]).map(|s| !s.is_empty());
        let out = json!({
            "git_commit": command_output("git", &["rev-parse", "HEAD"]),
            "git_dirty": dirty,
            "machine": {
                "uname": command_output("uname", &["-a"]),
                "nproc": nproc,
                "cpu_model": cpu_model(),
                "pinned_cpu": cpu,
            },
            "iters": args.iters,
            "reps": args.reps,
            "robots": robots_json,
            "pinocchio_raw": pin_json,
        });
        let text = serde_json::to_string_pretty(&out)? + "\n";
        std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}
