//! A scenario or sequence file simulated, with the emulated sensors of
//! `--noise` and `--quantize`: what `revctl simulate` writes and `revctl
//! simulate --publish` sends; and the recording metadata of a scenario,
//! which `revctl evaluate` writes too.

use std::path::Path;

use anyhow::{Context, Result};
use revctl::load;
use revctl::model::Model;
use revctl::robot::Robot;
use revctl::sot::{simulate, PinvSettings, Scenario, Sequence, SequenceSimulation, Simulation};
use revctl::task::Pool;

use crate::cli::SimulateArgs;

/// The stack over time that was run, with what the generator reports.
pub enum Program {
    /// A scenario: one stack.
    Scenario(Scenario, Simulation),
    /// A sequence: phases adding and removing tasks.
    Sequence(Sequence, SequenceSimulation),
}

/// A simulated scenario or sequence file.
pub struct Generated {
    /// Its robot.
    pub robot: Robot,
    /// Its pool.
    pub pool: Pool,
    /// What ran.
    pub program: Program,
    /// The joint trajectory with the requested noise and quantisation.
    pub q: Vec<Vec<f64>>,
    /// The samples' stamps: their times, with the requested jitter.
    pub stamps: Vec<f64>,
    /// The commanded joint velocities with the requested velocity noise.
    pub qdot: Vec<Vec<f64>>,
}

impl Generated {
    /// The scenario's or sequence's name.
    pub fn name(&self) -> &str {
        match &self.program {
            Program::Scenario(s, _) => &s.header.name,
            Program::Sequence(s, _) => &s.header.name,
        }
    }

    /// Control period (s).
    pub fn dt(&self) -> f64 {
        match &self.program {
            Program::Scenario(s, _) => s.header.dt,
            Program::Sequence(s, _) => s.header.dt,
        }
    }

    /// Duration (s).
    pub fn duration(&self) -> f64 {
        match &self.program {
            Program::Scenario(s, _) => s.header.duration,
            Program::Sequence(s, _) => s.header.duration,
        }
    }

    /// The recording's metadata: robot, scenario, its stack (a sequence:
    /// its phases), dt, the sensors of `args`.
    pub fn metadata(&self, args: &SimulateArgs) -> Vec<(String, String)> {
        let model = &self.robot.model;
        let mut meta = match &self.program {
            Program::Scenario(sc, _) => scenario_metadata(&model.name, sc),
            Program::Sequence(seq, sim) => {
                let phases: Vec<String> = sim
                    .phases
                    .iter()
                    .map(|(t, s)| format!("{t}={}", s.join("+")))
                    .collect();
                vec![
                    ("robot".to_owned(), model.name.clone()),
                    ("scenario".to_owned(), seq.header.name.clone()),
                    ("dt".to_owned(), seq.header.dt.to_string()),
                    ("phases".to_owned(), phases.join("; ")),
                ]
            }
        };
        if let Some(sigma) = args.noise {
            meta.push(noise_metadata(sigma, args.seed));
        }
        if let Some(sigma) = args.velocity_noise {
            meta.push((
                "velocity_noise".to_owned(),
                format!("sigma={sigma} rad/s, seed={}", args.seed),
            ));
        }
        if let Some(f) = args.jitter {
            meta.push((
                "jitter".to_owned(),
                format!("up to {f} of the period, uniform, seed={}", args.seed),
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
        meta
    }
}

/// A scenario's recording metadata: robot, scenario, stack, gains, dt and
/// the Gaze scene points.
pub fn scenario_metadata(robot: &str, sc: &Scenario) -> Vec<(String, String)> {
    let mut meta = vec![
        ("robot".to_owned(), robot.to_owned()),
        ("scenario".to_owned(), sc.header.name.clone()),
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
        ("dt".to_owned(), sc.header.dt.to_string()),
    ];
    for e in &sc.stack {
        if let Some(p) = e.point {
            meta.push((
                "scene".to_owned(),
                format!("{}=[{}, {}, {}]", e.name, p.x, p.y, p.z),
            ));
        }
    }
    meta
}

/// The metadata line of joint noise.
pub fn noise_metadata(sigma: f64, seed: u64) -> (String, String) {
    (
        "noise".to_owned(),
        format!("sigma={sigma} rad, seed={seed}"),
    )
}

/// The emulated sensors of `--noise` and `--quantize` on the joint angles
/// (noise first: the encoder reads the noisy angle).
fn sensors(model: &Model, q: &mut [Vec<f64>], args: &SimulateArgs) {
    if let Some(sigma) = args.noise {
        revctl::noise::add_joint_noise(q, model.actuated_idx_q(), sigma, args.seed);
    }
    if let Some(bits) = args.quantize {
        revctl::noise::quantize_joints(model, q, bits as u32);
    }
}

/// The velocities of `--velocity-noise` on the commanded ones.
fn velocity_sensor(qdot: &[Vec<f64>], args: &SimulateArgs) -> Vec<Vec<f64>> {
    let mut v = qdot.to_vec();
    if let Some(sigma) = args.velocity_noise {
        revctl::noise::add_velocity_noise(&mut v, sigma, args.seed);
    }
    v
}

/// The stamps of `--jitter` on the sample times.
fn stamps(times: &[f64], args: &SimulateArgs) -> Vec<f64> {
    revctl::noise::jitter_stamps(times, args.jitter.unwrap_or(0.0), args.seed)
}

/// The error for a motion that is not physical.
fn unphysical(path: &Path, e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!(
        "file {}: the motion is not physical: {e} (--allow-unphysical writes it anyway)",
        path.display()
    )
}

/// A sequence file simulated with `args`' period and sensors.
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
    let q0 = robot
        .posture(&seq.header.posture)
        .with_context(ctx)?
        .to_vec();
    let s = revctl::sot::simulate_sequence(&robot.model, &pool, &seq, &q0, PinvSettings::default())
        .with_context(ctx)?;
    if !args.allow_unphysical {
        revctl::sot::check_sequence(&robot.model, &s).map_err(|e| unphysical(path, e))?;
    }
    let mut q = s.q.clone();
    sensors(&robot.model, &mut q, args);
    let stamps = stamps(&s.times, args);
    let qdot = velocity_sensor(&s.qdot, args);
    Ok(Generated {
        robot,
        pool,
        program: Program::Sequence(seq, s),
        q,
        stamps,
        qdot,
    })
}

/// Loads and simulates one scenario or sequence file with `args`'
/// duration, period, noise and quantisation; refuses a motion that is not
/// physical unless `--allow-unphysical`.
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
        .posture(&sc.header.posture)
        .with_context(|| format!("file {}", path.display()))?;
    let sim = simulate(
        model,
        pool,
        sc,
        q0,
        sc.header.duration,
        PinvSettings::default(),
    )
    .with_context(|| format!("file {}", path.display()))?;
    if !args.allow_unphysical {
        revctl::sot::check_simulation(model, sc, &sim).map_err(|e| unphysical(path, e))?;
    }
    let mut q = sim.q.clone();
    sensors(model, &mut q, args);
    let stamps = stamps(&sim.times, args);
    let qdot = velocity_sensor(&sim.qdot, args);
    Ok(Generated {
        robot: l.robot,
        pool: l.pool,
        program: Program::Scenario(l.scenario, sim),
        q,
        stamps,
        qdot,
    })
}
