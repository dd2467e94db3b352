//! `revctl analyze`: reverse control on a recorded motion; prints the paper's
//! table (Reference, Detected, ∫‖q̇‖²dt, ∫‖Pq̇‖²dt) and every iteration.

use std::io::{IsTerminal, Write};
use std::time::Duration;

use anyhow::{Context, Result};
use revctl::recognize::{recognize, Settings};
use revctl::recording::Recording;
use serde_json::json;

use crate::cli::AnalyzeArgs;
use revctl::load;

/// Recordings longer than this get a spinner while the engine runs.
const SPINNER_SAMPLES: usize = 2000;

/// A spinner on stderr while `recognize()` runs (it has no progress
/// callback), for long recordings when stderr is a terminal.
fn spinner(samples: usize) -> Option<indicatif::ProgressBar> {
    if samples <= SPINNER_SAMPLES || !std::io::stderr().is_terminal() {
        return None;
    }
    let pb = indicatif::ProgressBar::new_spinner();
    pb.set_message(format!("recognising tasks in {samples} samples…"));
    pb.enable_steady_tick(Duration::from_millis(100));
    Some(pb)
}

pub fn run(args: AnalyzeArgs) -> Result<()> {
    let robot = load::robot(args.robot.as_deref(), false)?;
    let model = &robot.model;
    let pool = load::pool(args.pool.as_deref(), model)?;
    let file = format!("file {}", args.file.display());
    let text = load::read_text(&args.file)?;
    let rec = Recording::parse(&text).with_context(|| file.clone())?;
    let traj = rec.trajectory(model).with_context(|| file.clone())?;
    let reference = rec.reference(&pool).with_context(|| file.clone())?;
    let mut settings = Settings {
        epsilon: args.epsilon,
        smooth: args.smooth,
        ..Settings::default()
    };
    if args.no_velocities {
        settings.use_velocities = false;
    }
    let spinner = spinner(traj.q.len());
    let r = recognize(model, &pool, &traj, &settings);
    if let Some(pb) = spinner {
        pb.finish_and_clear();
    }
    let r = r.with_context(|| file.clone())?;
    if let Some(dir) = &args.plot {
        crate::plot::write(dir, &args.file, &r, &pool)?;
    }
    let stdout = std::io::stdout();
    let mut w = stdout.lock();
    if args.json {
        let steps: Vec<_> = r
            .steps
            .iter()
            .map(|s| {
                json!({
                    "task": s.task,
                    "residue": s.residue,
                    "gain": s.rate,
                    "target": s.target,
                    "amplitude": s.amplitude,
                    "offset": s.offset,
                    "norm_after": s.norm_after,
                    "candidates": s.candidates.iter().map(|(t, res, en)| json!({"task": t, "residue": res, "projected_energy": en})).collect::<Vec<_>>(),
                })
            })
            .collect();
        let out = json!({
            "file": args.file.display().to_string(),
            "detected": r.detected,
            "implied": r.implied,
            "pruned": r.pruned,
            "order": r.order,
            "reference": reference,
            "norm_initial": r.norm_initial,
            "norm_final": r.norm_final,
            "epsilon": r.epsilon,
            "noise_sigma": r.noise_sigma,
            "smooth_half_width": r.smooth_half_width,
            "trimmed_samples": r.trimmed,
            "samples": r.samples,
            "gaze_points": r.gaze_points.iter().map(|(n, p)| json!({"task": n, "point": [p.x, p.y, p.z]})).collect::<Vec<_>>(),
            "steps": steps,
        });
        writeln!(w, "{}", serde_json::to_string(&out)?)?;
        return Ok(());
    }
    writeln!(
        w,
        "{}: {} samples used ({} trimmed at each edge), noise sigma {:.2e} rad, epsilon {:.3e}",
        args.file.display(),
        r.samples,
        r.trimmed,
        r.noise_sigma,
        r.epsilon
    )?;
    for (k, s) in r.steps.iter().enumerate() {
        writeln!(
            w,
            "iteration {}: {} (residue {:.3e}, gain {:.3}), norm after {:.6}",
            k + 1,
            s.task,
            s.residue,
            s.rate,
            s.norm_after
        )?;
        for (t, res, en) in &s.candidates {
            let mark = if *t == s.task { "*" } else { " " };
            match res {
                Some(x) => writeln!(
                    w,
                    "   {mark} {t:<12} residue {x:.3e}   projected energy {en:.3e}"
                )?,
                None => writeln!(
                    w,
                    "   {mark} {t:<12} skipped (no projected motion: {en:.1e})"
                )?,
            }
        }
    }
    writeln!(w)?;
    let mut ref_sorted = reference.clone().unwrap_or_default();
    ref_sorted.sort();
    let mut det_sorted = r.detected.clone();
    det_sorted.sort();
    writeln!(
        w,
        "{:<14}{:<14}{:>14}{:>14}",
        "Reference", "Detected", "∫|q̇|²dt", "∫|Pq̇|²dt"
    )?;
    let rows = ref_sorted.len().max(det_sorted.len()).max(1);
    for i in 0..rows {
        let a = ref_sorted
            .get(i)
            .map(String::as_str)
            .unwrap_or(if reference.is_none() && i == 0 {
                "(none)"
            } else {
                ""
            });
        let b = det_sorted.get(i).map(String::as_str).unwrap_or("");
        if i == 0 {
            writeln!(
                w,
                "{a:<14}{b:<14}{:>14.6}{:>14.6}",
                r.norm_initial, r.norm_final
            )?;
        } else {
            writeln!(w, "{a:<14}{b:<14}")?;
        }
    }
    if !r.implied.is_empty() {
        writeln!(w, "implied sub-tasks: {}", r.implied.join(", "))?;
    }
    if let Some(reference) = reference {
        let mut a = reference.clone();
        a.sort();
        writeln!(
            w,
            "{}",
            if a == det_sorted {
                "match: detected = reference"
            } else {
                "MISMATCH: detected != reference"
            }
        )?;
    }
    Ok(())
}
