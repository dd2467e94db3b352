//! `revctl evaluate`: the generator and the recogniser over a set of motions
//! (the scenario files, or random compatible stacks), clean and with joint
//! noise; prints exact-match rates (detected set = the stack as sets).
//!
//! Each motion is simulated once; every noise level and seed adds noise to a
//! copy of its joint angles (nothing else is recomputed) and recognises it
//! from positions alone, as `revctl simulate --noise … | revctl analyze`
//! would, without the round trip through text. Runs are spread over worker
//! threads; the output does not depend on how many.

use std::collections::BTreeSet;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{Context, Result};
use revctl::recognize::{recognize, Settings};
use revctl::recording::{write_recording, Trajectory};
use revctl::robot::Robot;
use revctl::sot::{simulate, PinvSettings, Scenario, Simulation};
use revctl::task::Pool;
use serde_json::{json, Map, Value};

use crate::cli::EvaluateArgs;
use crate::simulation::{noise_metadata, scenario_metadata};
use revctl::load;

/// A robot and pool that cases share.
struct RobotAndPool {
    robot: Robot,
    pool: Pool,
}

/// One motion of the set.
struct Case {
    /// Index of its robot and pool.
    robot_and_pool: usize,
    scenario: Scenario,
    sim: Simulation,
    /// Random cases: draws made.
    attempts: Option<usize>,
}

impl Case {
    fn name(&self) -> &str {
        &self.scenario.header.name
    }
    fn stack(&self) -> Vec<String> {
        self.scenario.stack.iter().map(|e| e.name.clone()).collect()
    }
}

/// One recognition: which case, noise level, seed.
#[derive(Clone, Copy)]
struct Job {
    case: usize,
    level: usize,
    seed: Option<u64>,
}

struct Outcome {
    exact: bool,
    detected: Vec<String>,
    implied: Vec<String>,
    order: Vec<String>,
    error: Option<String>,
}

/// Why random draws were redrawn: a count per reason, most frequent first
/// once [`Rejections::sort`]ed.
#[derive(Default)]
pub(super) struct Rejections(Vec<(String, usize)>);

impl Rejections {
    /// Counts one draw rejected for `reason`.
    pub(super) fn add(&mut self, reason: String) {
        match self.0.iter_mut().find(|(k, _)| *k == reason) {
            Some((_, n)) => *n += 1,
            None => self.0.push((reason, 1)),
        }
    }

    /// Most frequent first, then by name.
    pub(super) fn sort(&mut self) {
        self.0.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    }

    /// As JSON: `[{"reason", "draws"}]`.
    pub(super) fn json(&self) -> serde_json::Value {
        self.0
            .iter()
            .map(|(k, n)| json!({"reason": k, "draws": n}))
            .collect()
    }

    /// `" (rejected: joint limit 3, …)"`, or nothing.
    pub(super) fn suffix(&self) -> String {
        if self.0.is_empty() {
            return String::new();
        }
        let reasons: Vec<String> = self.0.iter().map(|(k, n)| format!("{k} {n}")).collect();
        format!(" (rejected: {})", reasons.join(", "))
    }
}

/// Runs `f(0..n)` over `threads` workers; results in index order.
pub(super) fn parallel<T: Send>(n: usize, threads: usize, f: impl Fn(usize) -> T + Sync) -> Vec<T> {
    let next = AtomicUsize::new(0);
    let out: Mutex<Vec<Option<T>>> = Mutex::new((0..n).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..threads.clamp(1, n.max(1)) {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= n {
                    break;
                }
                let r = f(i);
                out.lock().expect("no worker panicked")[i] = Some(r);
            });
        }
    });
    out.into_inner()
        .expect("no worker panicked")
        .into_iter()
        .map(|r| r.expect("every index ran"))
        .collect()
}

/// Every `*.toml` of `dir` whose file name passes `keep`, by file name
/// (the scenarios of `evaluate`, the sequences of `evaluate --live`).
pub(super) fn toml_files(dir: &Path, keep: impl Fn(&str) -> bool) -> Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("directory {}: cannot read", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension().is_some_and(|e| e == "toml")
                && p.file_name().and_then(|n| n.to_str()).is_some_and(&keep)
        })
        .collect();
    files.sort();
    Ok(files)
}

/// Worker threads: `--jobs`, else one per CPU available.
pub(super) fn worker_threads(jobs: Option<u64>) -> usize {
    jobs.map_or_else(
        || std::thread::available_parallelism().map_or(1, |n| n.get()),
        |n| n as usize,
    )
}

/// Every `*.toml` of `dir` whose name has no `seq`, by file name.
fn scenario_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let files = toml_files(dir, |n| !n.contains("seq"))?;
    anyhow::ensure!(
        !files.is_empty(),
        "directory {}: no scenario (*.toml) files",
        dir.display()
    );
    Ok(files)
}

fn sigma_key(sigma: f64) -> String {
    format!("{sigma}")
}

/// A stack entry's target, for the report.
fn describe_target(e: &revctl::sot::Entry) -> Value {
    use revctl::sot::{LinearSpec, RotationSpec, Target};
    match &e.target {
        Target::Hold => json!("hold"),
        Target::Fixed(_) => json!("fixed"),
        Target::FinalOf(p) => json!({ "final_of": p }),
        Target::Spec { linear, rotation } => {
            let mut m = Map::new();
            match linear {
                Some(LinearSpec::Absolute(v)) => {
                    m.insert("position".into(), json!([v.x, v.y, v.z]));
                }
                Some(LinearSpec::Offset(v)) => {
                    m.insert("offset".into(), json!([v.x, v.y, v.z]));
                }
                None => {}
            }
            match rotation {
                Some(RotationSpec::Absolute(r)) => {
                    let w = revctl::model::se3::log3(r);
                    m.insert("rotation_vector".into(), json!([w.x, w.y, w.z]));
                }
                Some(RotationSpec::Relative(r)) => {
                    let w = revctl::model::se3::log3(r);
                    m.insert("rotate_vector".into(), json!([w.x, w.y, w.z]));
                }
                None => {}
            }
            Value::Object(m)
        }
    }
}

pub fn run(args: EvaluateArgs) -> Result<()> {
    if args.live {
        return super::evaluate_live::run(args);
    }
    let started = Instant::now();
    let mut levels: Vec<f64> = Vec::new();
    for &s in &args.noise {
        if !levels.contains(&s) {
            levels.push(s);
        }
    }
    anyhow::ensure!(
        args.seeds >= 1 || levels.iter().all(|&s| s == 0.0),
        "--seeds {} : at least one seed per noise level",
        args.seeds
    );
    let threads = worker_threads(args.jobs);
    if let Some(dir) = &args.dump_failures {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("directory {}: cannot create", dir.display()))?;
    }

    // The set: simulated once each.
    let mut shared: Vec<RobotAndPool> = Vec::new();
    let mut cases: Vec<Case> = Vec::new();
    let mut rejections = Rejections::default();
    let source;
    if let Some(count) = args.random {
        let count = count as usize;
        let robot = Robot::hrp2();
        let pool = Pool::humanoid(&robot.model).context("shipped pool")?;
        let drawn = parallel(count, threads, |i| {
            revctl::sot::random_case(&robot, &pool, args.seed, i)
        });
        for d in drawn {
            let d = d?;
            for r in &d.rejected {
                let key = match r {
                    revctl::sot::Rejection::JointLimit { joint, .. } => {
                        format!("{} {joint}", r.kind())
                    }
                    revctl::sot::Rejection::Rank { task, .. }
                    | revctl::sot::Rejection::NotConverged { task, .. }
                    | revctl::sot::Rejection::NotHeld { task, .. } => {
                        format!("{} {task}", r.kind())
                    }
                    _ => r.kind().to_owned(),
                };
                rejections.add(key);
            }
            cases.push(Case {
                robot_and_pool: 0,
                scenario: d.scenario,
                sim: d.simulation,
                attempts: Some(d.attempts),
            });
        }
        rejections.sort();
        shared.push(RobotAndPool { robot, pool });
        source = format!("{count} random stacks, seed {}", args.seed);
    } else {
        let files = scenario_files(&args.scenarios)?;
        let loaded = parallel(files.len(), threads, |i| -> Result<_> {
            let path = &files[i];
            let l = load::scenario(path)?;
            let q0 = l
                .robot
                .posture(&l.scenario.header.posture)
                .with_context(|| format!("file {}", path.display()))?;
            let sim = simulate(
                &l.robot.model,
                &l.pool,
                &l.scenario,
                q0,
                l.scenario.header.duration,
                PinvSettings::default(),
            )
            .with_context(|| format!("file {}", path.display()))?;
            revctl::sot::check_simulation(&l.robot.model, &l.scenario, &sim).map_err(|e| {
                anyhow::anyhow!("file {}: the motion is not physical: {e}", path.display())
            })?;
            Ok((l, sim))
        });
        for r in loaded {
            let (l, sim) = r?;
            shared.push(RobotAndPool {
                robot: l.robot,
                pool: l.pool,
            });
            cases.push(Case {
                robot_and_pool: shared.len() - 1,
                scenario: l.scenario,
                sim,
                attempts: None,
            });
        }
        source = format!("{} scenarios in {}", cases.len(), args.scenarios.display());
    }
    let generated = started.elapsed().as_secs_f64();

    // Every run.
    let mut jobs = Vec::new();
    for case in 0..cases.len() {
        for (level, &sigma) in levels.iter().enumerate() {
            if sigma == 0.0 {
                jobs.push(Job {
                    case,
                    level,
                    seed: None,
                });
            } else {
                for seed in 1..=args.seeds {
                    jobs.push(Job {
                        case,
                        level,
                        seed: Some(seed),
                    });
                }
            }
        }
    }
    let settings = Settings {
        epsilon: args.epsilon,
        smooth: args.smooth.and_then(|s| s.seconds()),
        ..Settings::default()
    };
    let recognition_started = Instant::now();
    let outcomes: Vec<Outcome> = parallel(jobs.len(), threads, |i| {
        let job = jobs[i];
        let case = &cases[job.case];
        let shared = &shared[case.robot_and_pool];
        let model = &shared.robot.model;
        let sigma = levels[job.level];
        let mut q = case.sim.q.clone();
        if let Some(seed) = job.seed {
            let first = model.actuated_idx_q();
            revctl::noise::add_joint_noise(&mut q, first, sigma, seed);
        }
        let traj = Trajectory {
            times: case.sim.times.clone(),
            q,
            qdot: None,
        };
        let stack: BTreeSet<String> = case.stack().into_iter().collect();
        let outcome = match recognize(model, &shared.pool, &traj, &settings) {
            Ok(r) => Outcome {
                exact: r.detected.iter().cloned().collect::<BTreeSet<_>>() == stack,
                detected: r.detected,
                implied: r.implied,
                order: r.order,
                error: None,
            },
            Err(e) => Outcome {
                exact: false,
                detected: Vec::new(),
                implied: Vec::new(),
                order: Vec::new(),
                error: Some(e.to_string()),
            },
        };
        if let (false, Some(dir)) = (outcome.exact, &args.dump_failures) {
            let mut meta = scenario_metadata(&model.name, &case.scenario);
            meta.extend(job.seed.map(|s| noise_metadata(sigma, s)));
            let text = write_recording(&meta, model, &traj.times, &traj.q, None);
            let path = dir.join(format!(
                "{}-sigma{}-seed{}.csv",
                case.name(),
                sigma_key(sigma),
                job.seed.unwrap_or(0)
            ));
            if let Err(e) = std::fs::write(&path, text) {
                eprintln!(
                    "revctl: warning: file {}: cannot write: {e}",
                    path.display()
                );
            }
        }
        outcome
    });
    let recognised = recognition_started.elapsed().as_secs_f64();

    // Tallies: [level][case] = (exact, runs).
    let mut tally = vec![vec![(0usize, 0usize); cases.len()]; levels.len()];
    for (job, o) in jobs.iter().zip(&outcomes) {
        let t = &mut tally[job.level][job.case];
        t.1 += 1;
        if o.exact {
            t.0 += 1;
        }
    }
    let totals: Vec<(usize, usize)> = tally
        .iter()
        .map(|row| row.iter().fold((0, 0), |(a, b), (x, y)| (a + x, b + y)))
        .collect();
    let failures: Vec<(&Job, &Outcome)> = jobs
        .iter()
        .zip(&outcomes)
        .filter(|(_, o)| !o.exact)
        .collect();
    let elapsed = started.elapsed().as_secs_f64();

    let stdout = std::io::stdout();
    let mut w = stdout.lock();
    if args.json {
        let mut rates = Map::new();
        let mut total = Map::new();
        for (l, &sigma) in levels.iter().enumerate() {
            let mut per = Map::new();
            for (c, case) in cases.iter().enumerate() {
                let (k, n) = tally[l][c];
                per.insert(case.name().to_owned(), json!({"exact": k, "runs": n}));
            }
            rates.insert(sigma_key(sigma), Value::Object(per));
            let (k, n) = totals[l];
            total.insert(sigma_key(sigma), json!({"exact": k, "runs": n}));
        }
        let fails: Vec<Value> = failures
            .iter()
            .map(|(job, o)| {
                let case = &cases[job.case];
                let reference = case.stack();
                let det: BTreeSet<&String> = o.detected.iter().collect();
                let refs: BTreeSet<&String> = reference.iter().collect();
                json!({
                    "scenario": case.name(),
                    "sigma": levels[job.level],
                    "seed": job.seed,
                    "detected": o.detected,
                    "reference": reference,
                    "missing": refs.difference(&det).collect::<Vec<_>>(),
                    "extra": det.difference(&refs).collect::<Vec<_>>(),
                    "implied": o.implied,
                    "order": o.order,
                    "error": o.error,
                })
            })
            .collect();
        let case_list: Vec<Value> = cases
            .iter()
            .map(|c| {
                json!({
                    "name": c.name(),
                    "stack": c.scenario.stack.iter().map(|e| json!({
                        "task": e.name,
                        "gain": e.gain,
                        "target": describe_target(e),
                        "point": e.point.map(|p| [p.x, p.y, p.z]),
                    })).collect::<Vec<_>>(),
                    "attempts": c.attempts,
                })
            })
            .collect();
        let out = json!({
            "source": source,
            "seeds": args.seeds,
            "random": args.random.map(|n| json!({"count": n, "seed": args.seed, "rejected": rejections.json()})),
            "rates": rates,
            "total": total,
            "failures": fails,
            "cases": case_list,
            "runs": jobs.len(),
            "threads": threads,
            "elapsed_s": elapsed,
            "simulation_s": generated,
            "recognition_s": recognised,
        });
        writeln!(w, "{}", serde_json::to_string(&out)?)?;
        return Ok(());
    }

    writeln!(
        w,
        "{source}; noise σ (rad) per column, {} seeds per σ > 0; exact = detected set equals the stack",
        args.seeds
    )?;
    if args.random.is_some() {
        let draws: usize = cases.iter().filter_map(|c| c.attempts).sum();
        writeln!(
            w,
            "{draws} draws for {} accepted stacks{}",
            cases.len(),
            rejections.suffix()
        )?;
    }
    let name_width = cases
        .iter()
        .map(|c| c.name().len())
        .max()
        .unwrap_or(0)
        .max(8);
    let cols: Vec<String> = levels
        .iter()
        .map(|s| format!("σ={}", sigma_key(*s)))
        .collect();
    let col_width = cols
        .iter()
        .map(|c| c.chars().count())
        .chain(totals.iter().map(|(k, n)| format!("{k}/{n}").len()))
        .max()
        .unwrap_or(0)
        + 2;
    write!(w, "{:<name_width$}", "scenario")?;
    for c in &cols {
        write!(w, "{:>col_width$}", c)?;
    }
    writeln!(w)?;
    let row =
        |w: &mut std::io::StdoutLock<'_>, name: &str, cells: Vec<(usize, usize)>| -> Result<()> {
            write!(w, "{name:<name_width$}")?;
            for (k, n) in cells {
                write!(w, "{:>col_width$}", format!("{k}/{n}"))?;
            }
            writeln!(w)?;
            Ok(())
        };
    for (c, case) in cases.iter().enumerate() {
        row(
            &mut w,
            case.name(),
            (0..levels.len()).map(|l| tally[l][c]).collect(),
        )?;
    }
    row(&mut w, "total", totals.clone())?;
    write!(w, "{:<name_width$}", "rate")?;
    for (k, n) in &totals {
        write!(
            w,
            "{:>col_width$}",
            format!("{:.1}%", 100.0 * *k as f64 / (*n).max(1) as f64)
        )?;
    }
    writeln!(w)?;
    writeln!(w)?;
    if failures.is_empty() {
        writeln!(w, "no failures")?;
    } else {
        writeln!(w, "failures ({}):", failures.len())?;
        for (job, o) in &failures {
            let case = &cases[job.case];
            let reference = case.stack();
            let seed = job.seed.map_or("-".to_owned(), |s| s.to_string());
            if let Some(e) = &o.error {
                writeln!(
                    w,
                    "  {:<name_width$} σ={:<8} seed {seed:>3}: error: {e}",
                    case.name(),
                    sigma_key(levels[job.level])
                )?;
                continue;
            }
            let det: BTreeSet<&String> = o.detected.iter().collect();
            let refs: BTreeSet<&String> = reference.iter().collect();
            let missing: Vec<&str> = refs.difference(&det).map(|s| s.as_str()).collect();
            let extra: Vec<&str> = det.difference(&refs).map(|s| s.as_str()).collect();
            writeln!(
                w,
                "  {:<name_width$} σ={:<8} seed {seed:>3}: detected [{}] vs reference [{}]; missing [{}], extra [{}]",
                case.name(),
                sigma_key(levels[job.level]),
                o.detected.join(", "),
                reference.join(", "),
                missing.join(", "),
                extra.join(", "),
            )?;
        }
    }
    writeln!(
        w,
        "elapsed {:.2} s ({} runs on {threads} threads; simulation {:.2} s, recognition {:.2} s)",
        elapsed,
        jobs.len(),
        generated,
        recognised
    )?;
    Ok(())
}
