//! `revctl simulate`: runs a scenario's stack of tasks and writes the
//! trajectory in the recording format.

use std::io::Write;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use revctl::recording::write_recording;
use revctl::sot::{simulate, PinvSettings, Simulation};

use crate::cli::SimulateArgs;
use revctl::load;

/// A simulated scenario: the loaded files, the simulation, and its joint
/// trajectory with the requested noise.
pub struct Generated {
    pub loaded: load::LoadedScenario,
    pub sim: Simulation,
    pub q: Vec<Vec<f64>>,
    pub duration: f64,
    /// For a sequence file: each phase's start time and stack.
    pub phases: Option<Vec<(f64, Vec<String>)>>,
}

/// The emulated sensors of `--noise` and `--quantize` on the joint angles
/// (noise first: the encoder reads the noisy angle); their recording
/// metadata.
fn sensors(model: &revctl::model::Model, q: &mut [Vec<f64>], args: &SimulateArgs) {
    if let Some(sigma) = args.noise {
        let first = if model.has_free_flyer() { 7 } else { 0 };
        revctl::noise::add_joint_noise(q, first, sigma, args.seed);
    }
    if let Some(bits) = args.quantize {
        revctl::noise::quantize_joints(model, q, bits as u32);
    }
}

/// The error for a motion that is not physical.
fn unphysical(path: &Path, e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!(
        "file {}: the motion is not physical: {e} (--allow-unphysical writes it anyway)",
        path.display()
    )
}

/// A sequence file simulated: its phases, as a `Generated` whose scenario
/// has an empty stack.
fn generate_sequence(path: &Path, args: &SimulateArgs) -> Result<Generated> {
    let (robot, pool, mut seq) = load::sequence(path)?;
    let ctx = || format!("file {}", path.display());
    anyhow::ensure!(
        args.duration.is_none(),
        "file {}: --duration does not apply to a sequence (its phases set it)",
        path.display()
    );
    if let Some(dt) = args.dt {
        seq.set_dt(dt)
            .with_context(|| format!("file {} with --dt {dt}", path.display()))?;
    }
    let q0 = robot.posture(&seq.posture).with_context(ctx)?.to_vec();
    let s = revctl::sot::simulate_sequence(&robot.model, &pool, &seq, &q0, PinvSettings::default())
        .with_context(ctx)?;
    if !args.allow_unphysical {
        revctl::sot::check_sequence(&robot.model, &s).map_err(|e| unphysical(path, e))?;
    }
    let mut q = s.q.clone();
    sensors(&robot.model, &mut q, args);
    let scenario = revctl::sot::Scenario {
        name: seq.name.clone(),
        description: seq.description.clone(),
        pool: seq.pool.clone(),
        robot: seq.robot.clone(),
        posture: seq.posture.clone(),
        duration: seq.duration,
        dt: seq.dt,
        stack: Vec::new(),
    };
    let sim = Simulation {
        times: s.times,
        q: s.q,
        qdot: s.qdot,
        reports: Vec::new(),
        error_norms: Vec::new(),
        max_errors: Vec::new(),
        targets: Vec::new(),
        final_features: Vec::new(),
        contact_placement: s.contact_placement,
    };
    Ok(Generated {
        loaded: load::LoadedScenario {
            robot,
            pool,
            scenario,
        },
        sim,
        q,
        duration: seq.duration,
        phases: Some(s.phases),
    })
}

/// Loads and simulates one scenario file with `args`' duration, period,
/// noise and quantisation; refuses a motion that is not physical unless
/// `--allow-unphysical`.
pub fn generate(path: &Path, args: &SimulateArgs) -> Result<Generated> {
    if revctl::sot::is_sequence(&load::read_text(path)?) {
        return generate_sequence(path, args);
    }
    let mut l = load::scenario(path)?;
    if args.duration.is_some() || args.dt.is_some() {
        let flags = [("--duration", args.duration), ("--dt", args.dt)]
            .iter()
            .filter_map(|(f, v)| v.map(|v| format!("{f} {v}")))
            .collect::<Vec<_>>()
            .join(" ");
        l.scenario
            .set_timing(args.duration, args.dt)
            .with_context(|| format!("file {} with {flags}", path.display()))?;
    }
    let (robot, pool, sc) = (&l.robot, &l.pool, &l.scenario);
    let model = &robot.model;
    let q0 = robot
        .posture(&sc.posture)
        .with_context(|| format!("file {}", path.display()))?;
    let duration = sc.duration;
    let sim = simulate(model, pool, sc, q0, duration, PinvSettings::default())
        .with_context(|| format!("file {}", path.display()))?;
    if !args.allow_unphysical {
        revctl::sot::check_simulation(model, sc, &sim).map_err(|e| unphysical(path, e))?;
    }
    let mut q = sim.q.clone();
    sensors(model, &mut q, args);
    Ok(Generated {
        loaded: l,
        sim,
        q,
        duration,
        phases: None,
    })
}

pub fn run(args: SimulateArgs) -> Result<()> {
    if args.publish {
        return super::publish::simulate_and_publish(&args);
    }
    anyhow::ensure!(
        args.scenario.len() == 1,
        "several --scenario files need --publish (a file or stdout holds one trajectory)"
    );
    let started = Instant::now();
    let Generated {
        loaded: l,
        sim,
        q,
        duration,
        phases,
    } = generate(&args.scenario[0], &args)?;
    let (robot, pool, sc) = (&l.robot, &l.pool, &l.scenario);
    let model = &robot.model;
    let mut meta = vec![
        ("robot".to_owned(), model.name.clone()),
        ("scenario".to_owned(), sc.name.clone()),
        (
            "stack".to_owned(),
            sc.stack
                .iter()
                .map(|e| e.name.clone())
                .collect::<Vec<_>>()
                .join(", "),
        ),
        (
            "gains".to_owned(),
            sc.stack
                .iter()
                .map(|e| format!("{}={}", e.name, e.gain))
                .collect::<Vec<_>>()
                .join(", "),
        ),
        ("dt".to_owned(), sc.dt.to_string()),
    ];
    for e in &sc.stack {
        if let Some(p) = e.point {
            meta.push((
                "scene".to_owned(),
                format!("{}=[{}, {}, {}]", e.name, p.x, p.y, p.z),
            ));
        }
    }
    if phases.is_some() {
        meta.retain(|(k, _)| k != "stack" && k != "gains");
    }
    if let Some(phases) = &phases {
        let text: Vec<String> = phases
            .iter()
            .map(|(t, s)| format!("{t}={}", s.join("+")))
            .collect();
        meta.push(("phases".to_owned(), text.join("; ")));
    }
    if let Some(sigma) = args.noise {
        meta.push((
            "noise".to_owned(),
            format!("sigma={sigma} rad, seed={}", args.seed),
        ));
    }
    if let Some(bits) = args.quantize {
        meta.push((
            "quantize".to_owned(),
            format!(
                "{bits} bits per turn (step {:.3e} rad)",
                std::f64::consts::TAU / 2f64.powi(bits as i32)
            ),
        ));
    }
    let text = write_recording(
        &meta,
        model,
        &sim.times,
        &q,
        args.velocities.then_some(sim.qdot.as_slice()),
    );
    match &args.out {
        Some(p) => std::fs::write(p, text)
            .with_context(|| format!("file {}: cannot write", p.display()))?,
        None => std::io::stdout().lock().write_all(text.as_bytes())?,
    }
    if !args.quiet {
        let mut err = std::io::stderr().lock();
        writeln!(
            err,
            "scenario {}: {} samples, {:.2} s, dt {} s, generated in {:.1} ms",
            sc.name,
            sim.times.len(),
            duration,
            sc.dt,
            started.elapsed().as_secs_f64() * 1e3
        )?;
        for (k, e) in sc.stack.iter().enumerate() {
            let worst = sim
                .reports
                .iter()
                .map(|r| r[k].residual / r[k].scale.max(1e-300))
                .fold(0.0, f64::max);
            let min_rank = sim.reports.iter().map(|r| r[k].rank).min().unwrap_or(0);
            let (e0, e1) = sim.error_norms[k];
            writeln!(err, "  {:<12} gain {:<5} |e| {:.3e} -> {:.3e}   max |J qdot - e*|/scale {:.1e}   min rank {}/{}", e.name, e.gain, e0, e1, worst, min_rank, pool.tasks[e.task].dim)?;
        }
    }
    Ok(())
}
