//! `revctl simulate`: runs a scenario's stack of tasks (or a sequence's
//! phases) and writes the trajectory in the recording format, or as a ROS 2
//! bag when `--out` ends in `.mcap` (joint states, the free-flyer's pose,
//! the recording's metadata: docs/mcap.md). With `--publish` it is the
//! example controller instead (`publish.rs`).

use std::io::Write;
use std::time::Instant;

use anyhow::{Context, Result};
use revctl::recording::write_recording;

use crate::cli::SimulateArgs;
use crate::simulation::{generate, Program};

pub fn run(args: SimulateArgs) -> Result<()> {
    anyhow::ensure!(
        args.scenario.len() == 1,
        "several --scenario files need --publish (a file or stdout holds one trajectory)"
    );
    let started = Instant::now();
    let g = generate(&args.scenario[0], &args)?;
    let model = &g.robot.model;
    let meta = g.metadata(&args);
    let qdot = args.velocities.then_some(&g.qdot[..]);
    match &args.out {
        Some(p) if crate::motion::is_bag(p) => {
            let bytes = revctl::bag::write_trajectory(&meta, model, &g.stamps, &g.q, qdot)
                .with_context(|| format!("file {}", p.display()))?;
            std::fs::write(p, bytes)
                .with_context(|| format!("file {}: cannot write", p.display()))?
        }
        Some(p) => std::fs::write(p, write_recording(&meta, model, &g.stamps, &g.q, qdot))
            .with_context(|| format!("file {}: cannot write", p.display()))?,
        None => std::io::stdout()
            .lock()
            .write_all(write_recording(&meta, model, &g.stamps, &g.q, qdot).as_bytes())?,
    }
    if !args.quiet {
        let mut err = std::io::stderr().lock();
        writeln!(
            err,
            "scenario {}: {} samples, {:.2} s, dt {} s, generated in {:.1} ms",
            g.name(),
            g.stamps.len(),
            g.duration(),
            g.dt(),
            started.elapsed().as_secs_f64() * 1e3
        )?;
        if let Program::Scenario(sc, sim) = &g.program {
            for (k, e) in sc.stack.iter().enumerate() {
                let worst = sim
                    .reports
                    .iter()
                    .map(|r| r[k].residual / r[k].scale.max(1e-300))
                    .fold(0.0, f64::max);
                let min_rank = sim.reports.iter().map(|r| r[k].rank).min().unwrap_or(0);
                let (e0, e1) = sim.error_norms[k];
                writeln!(err, "  {:<12} gain {:<5} |e| {:.3e} -> {:.3e}   max |J qdot - e*|/scale {:.1e}   min rank {}/{}", e.name, e.gain, e0, e1, worst, min_rank, g.pool.tasks[e.task].dim)?;
            }
        }
    }
    Ok(())
}
