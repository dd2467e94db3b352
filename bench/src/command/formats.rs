//! `revctl-bench analyze-formats`: `revctl analyze` on the same motion as a
//! recording (CSV) and as a ROS 2 bag (MCAP), both written by `revctl
//! simulate`; the time of each whole command (process start to exit, the
//! robot and pool loaded, the file read, recognised and printed) and of the
//! reading alone in-process (`Recording::parse` + `trajectory` against
//! `Bag::parse` + `motion`), and their ratio, against the limit of issue 15
//! (an MCAP file at most 1.2 × its CSV).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use revctl::bag::{Bag, Start, Topics};
use revctl::recording::Recording;
use revctl::robot::Robot;
use revctl::task::Pool;
use revctl_bench::machine::provenance;
use revctl_bench::repo_root;
use serde_json::json;

/// `revctl-bench analyze-formats`.
#[derive(Debug, clap::Args)]
pub struct FormatsArgs {
    /// Paper scenarios (config/scenarios/NAME.toml).
    #[arg(long, num_args = 1.., default_values_t = ["2b".to_owned(), "4a".to_owned()])]
    pub scenario: Vec<String>,
    /// Joint noise of the simulated motion (rad).
    #[arg(long, default_value_t = 0.001)]
    pub noise: f64,
    /// Runs of each command, CSV and bag alternating (median reported).
    #[arg(long, default_value_t = 15)]
    pub runs: usize,
    /// The ratio the bag may take (issue 15: 1.2); above it the exit code is 1.
    #[arg(long, default_value_t = 1.2)]
    pub limit: f64,
    /// revctl to run (default: next to this executable).
    #[arg(long)]
    pub revctl: Option<PathBuf>,
    /// Also write the numbers, git commit and machine to FILE as JSON.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Wall time of `revctl analyze FILE` (s); fails if the command does.
fn analyze(revctl: &Path, file: &Path) -> Result<f64> {
    let t0 = Instant::now();
    let out = Command::new(revctl)
        .arg("analyze")
        .arg(file)
        .output()
        .with_context(|| format!("cannot run {}", revctl.display()))?;
    let dt = t0.elapsed().as_secs_f64();
    if !out.status.success() {
        bail!(
            "revctl analyze {}: {}",
            file.display(),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    Ok(dt)
}

/// Median wall time (s) of `f` over `runs`, after one warm-up.
fn time_in_process(runs: usize, mut f: impl FnMut()) -> f64 {
    f();
    median(
        (0..runs)
            .map(|_| {
                let t0 = Instant::now();
                f();
                t0.elapsed().as_secs_f64()
            })
            .collect(),
    )
}

pub fn run(args: &FormatsArgs) -> Result<()> {
    let revctl = match &args.revctl {
        Some(p) => p.clone(),
        None => std::env::current_exe()
            .context("cannot locate this executable")?
            .with_file_name("revctl"),
    };
    if !revctl.is_file() {
        bail!(
            "no revctl at {} (cargo build --release; or --revctl PATH)",
            revctl.display()
        );
    }
    let dir = std::env::temp_dir().join(format!("revctl-bench-formats-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let robot = Robot::hrp2();
    let pool = Pool::humanoid(&robot.model)?;
    let start = robot.posture("half_sitting")?.to_vec();
    let mut rows = Vec::new();
    let mut worst: f64 = 0.0;
    println!(
        "{:<6} {:>8} {:>8} {:>12} {:>12} {:>7} {:>12} {:>12} {:>7}",
        "motion",
        "CSV KiB",
        "bag KiB",
        "CSV ms",
        "bag ms",
        "ratio",
        "read CSV ms",
        "read bag ms",
        "ratio"
    );
    for name in &args.scenario {
        let scenario = repo_root().join(format!("config/scenarios/{name}.toml"));
        let (csv, bag) = (
            dir.join(format!("{name}.csv")),
            dir.join(format!("{name}.mcap")),
        );
        for out in [&csv, &bag] {
            let o = Command::new(&revctl)
                .args([
                    "simulate",
                    "-q",
                    "--noise",
                    &args.noise.to_string(),
                    "--scenario",
                ])
                .arg(&scenario)
                .arg("--out")
                .arg(out)
                .output()?;
            if !o.status.success() {
                bail!("simulate {name}: {}", String::from_utf8_lossy(&o.stderr));
            }
        }
        // whole commands, alternating so that a change of load hits both
        let (mut tc, mut tb) = (Vec::new(), Vec::new());
        analyze(&revctl, &csv)?;
        analyze(&revctl, &bag)?;
        for _ in 0..args.runs {
            tc.push(analyze(&revctl, &csv)?);
            tb.push(analyze(&revctl, &bag)?);
        }
        let (mc, mb) = (median(tc), median(tb));
        // the reading alone
        let text = std::fs::read_to_string(&csv)?;
        let bytes = std::fs::read(&bag)?;
        let rc = time_in_process(args.runs, || {
            let rec = Recording::parse(&text).unwrap();
            std::hint::black_box(rec.trajectory(&robot.model).unwrap());
        });
        let rb = time_in_process(args.runs, || {
            let b = Bag::parse(&bytes, &Topics::default()).unwrap();
            let s = Start {
                name: "posture half_sitting",
                q: &start,
            };
            std::hint::black_box(b.motion(&robot.model, &pool, s, true).unwrap());
        });
        let ratio = mb / mc;
        worst = worst.max(ratio);
        let kib = |p: &Path| std::fs::metadata(p).map_or(0.0, |m| m.len() as f64 / 1024.0);
        println!(
            "{name:<6} {:>8.0} {:>8.0} {:>12.2} {:>12.2} {:>7.3} {:>12.3} {:>12.3} {:>7.3}",
            kib(&csv),
            kib(&bag),
            mc * 1e3,
            mb * 1e3,
            ratio,
            rc * 1e3,
            rb * 1e3,
            rb / rc
        );
        rows.push(json!({
            "scenario": name,
            "csv_bytes": std::fs::metadata(&csv)?.len(),
            "bag_bytes": std::fs::metadata(&bag)?.len(),
            "analyze_csv_s": mc,
            "analyze_bag_s": mb,
            "ratio": ratio,
            "read_csv_s": rc,
            "read_bag_s": rb,
            "read_ratio": rb / rc,
        }));
    }
    std::fs::remove_dir_all(&dir).ok();
    let verdict = worst <= args.limit;
    println!(
        "largest ratio bag / CSV of `revctl analyze`: {worst:.3} ({} the limit {})",
        if verdict { "within" } else { "ABOVE" },
        args.limit
    );
    if let Some(path) = &args.json {
        let mut v = provenance();
        v.insert("runs".into(), json!(args.runs));
        v.insert("noise".into(), json!(args.noise));
        v.insert("limit".into(), json!(args.limit));
        v.insert("results".into(), json!(rows));
        super::write_json(path, &serde_json::Value::Object(v))?;
    }
    if !verdict {
        std::process::exit(1);
    }
    Ok(())
}
