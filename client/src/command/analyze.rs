//! `revctl analyze`: reverse control on a recorded motion; prints the paper's
//! table (Reference, Detected, ∫‖q̇‖²dt, ∫‖Pq̇‖²dt) and every iteration.

use std::io::{IsTerminal, Write};
use std::time::Duration;

use anyhow::{Context, Result};
use revctl::recognize::{recognize, Settings};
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
    if args.live {
        return live(args);
    }
    let robot = load::robot(args.robot.as_deref(), false)?;
    let model = &robot.model;
    let pool = load::pool(args.pool.as_deref(), model)?;
    let file = format!("file {}", args.file.display());
    let loaded = crate::motion::load(&args.file, &args.bag, &robot, &pool)?;
    let (mut traj, reference) = (loaded.trajectory, loaded.reference);
    // a recording's lost rows filled as a bag's messages (a bag is already)
    let mut filled = None;
    if loaded.bag.is_none() {
        if let Some((t, timing)) = traj.fill_lost(model) {
            if timing.missing > timing.samples {
                anyhow::bail!(
                    "{file}: {} samples lost in {} gaps (longest step {:.3} ms) against {} kept: too few to fill",
                    timing.missing,
                    timing.gaps,
                    timing.longest_step * 1e3,
                    timing.samples
                );
            }
            traj = t;
            filled = Some(timing);
        }
    }
    let mut settings = Settings {
        epsilon: args.epsilon,
        smooth: args.smooth.and_then(|s| s.seconds()),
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
            "bag": loaded.bag.as_ref().map(crate::motion::report_json),
            "lost": filled.map(|t| json!({
                "gaps": t.gaps,
                "missing": t.missing,
                "longest_step": t.longest_step,
                "period": t.period,
                "resampled": traj.times.len(),
            })),
        });
        writeln!(w, "{}", serde_json::to_string(&out)?)?;
        return Ok(());
    }
    for line in loaded.bag.iter().flat_map(crate::motion::describe) {
        writeln!(w, "{}: {line}", args.file.display())?;
    }
    if let Some(t) = filled {
        writeln!(
            w,
            "{}: {} samples lost in {} gaps (longest step {:.3} ms): resampled by linear interpolation onto a uniform {:.3} ms grid ({} samples), as a bag's",
            args.file.display(),
            t.missing,
            t.gaps,
            t.longest_step * 1e3,
            t.period * 1e3,
            traj.times.len()
        )?;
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

/// `analyze --live`: the streaming recogniser over the recording, as
/// `revctld` with the configuration's `[window]` would run it.
fn live(args: AnalyzeArgs) -> Result<()> {
    let (cfg, origin) = match &args.config {
        Some(p) => revctl::ipc::load_config(Some(p))?,
        None => (
            revctl::config::DaemonConfig::default(),
            "built-in config/daemon.toml".to_owned(),
        ),
    };
    // The configuration's robot and pool, as the daemon serves them, unless
    // the command line names its own.
    let (robot, pool) = if cfg.robot.is_some() && args.robot.is_none() && args.pool.is_none() {
        let served = load::served(&cfg, args.config.as_deref())?;
        (served.robot, served.pool)
    } else {
        let robot = load::robot(args.robot.as_deref(), false)?;
        let pool = load::pool(args.pool.as_deref(), &robot.model)?;
        (robot, pool)
    };
    let model = &robot.model;
    let file = format!("file {}", args.file.display());
    // a recording keeps its lines (for errors) and its phases (for the score)
    let loaded = crate::motion::load(&args.file, &args.bag, &robot, &pool)?;
    let (traj, rec) = (loaded.trajectory, loaded.recording);
    let mut settings = cfg.window.stream_settings();
    if let Some(s) = args.smooth {
        settings.recognize.smooth = s.seconds();
    }
    if let Some(e) = args.epsilon {
        settings.recognize.epsilon = Some(e);
    }
    let tasks: Vec<String> = pool.tasks.iter().map(|t| t.name.clone()).collect();
    let phases = match rec.as_ref().and_then(|r| r.meta("phases")) {
        Some(p) => Some(
            revctl::timeline::parse_phases(p)
                .map_err(|e| anyhow::anyhow!("{file}: metadata 'phases': {e}"))?,
        ),
        None => None,
    };
    let spinner = spinner(traj.q.len());
    if args.no_velocities {
        settings.recognize.use_velocities = false;
    }
    let hyps = super::live::stream(
        model,
        pool,
        settings,
        &traj.times,
        &traj.q,
        traj.qdot.as_deref(),
    );
    if let Some(pb) = spinner {
        pb.finish_and_clear();
    }
    let streamed = hyps.map_err(|r| {
        let at = rec
            .as_ref()
            .and_then(|rec| rec.lines.get(r.index))
            .map_or(format!("sample {}", r.index + 1), |l| format!("line {l}"));
        anyhow::anyhow!("{file}, {at} (t = {} s): {}", r.t, r.error)
    })?;
    let (hyps, filled) = (&streamed.hypotheses, streamed.filled);
    let points = |i: usize| -> serde_json::Map<String, serde_json::Value> {
        streamed.gaze_points[i]
            .iter()
            .map(|(t, p)| (tasks[*t].clone(), json!([p.x, p.y, p.z])))
            .collect()
    };
    let stdout = std::io::stdout();
    let mut w = stdout.lock();
    if args.json {
        for (i, h) in hyps.iter().enumerate() {
            let names = super::live::names(h, &tasks);
            let per = |v: &[f64]| {
                names
                    .iter()
                    .zip(v)
                    .map(|(n, x)| (n.clone(), json!(x)))
                    .collect::<serde_json::Map<_, _>>()
            };
            let mut line = json!({
                "t": h.stamp,
                "window": [h.window.0, h.window.1],
                "active": names,
                "held": h.held,
                "switched": h.switched,
                "measured_velocities": h.measured,
                "lag": h.lag,
                "noise_sigma": h.noise_sigma,
                "gains": per(&h.gains),
                "residues": per(&h.residues),
                "samples": h.samples,
                "norm_initial": h.norm_initial,
                "norm_final": h.norm_final,
            });
            if !streamed.gaze_points[i].is_empty() {
                line["gaze_points"] = serde_json::Value::Object(points(i));
            }
            writeln!(w, "{line}")?;
        }
        return Ok(());
    }
    let smoothing = match settings.recognize.smooth {
        None => "auto".to_owned(),
        Some(s) => format!("{s} s"),
    };
    let epsilon = match settings.recognize.epsilon {
        None => "noise test".to_owned(),
        Some(e) => format!("{e} rad²/s"),
    };
    writeln!(
        w,
        "{}: {} samples streamed as revctld would ({origin}: window {} s, hop {}, smoothing {smoothing}, epsilon {epsilon})",
        args.file.display(),
        traj.times.len(),
        settings.window,
        settings.hop,
    )?;
    let mut changes = 0usize;
    let mut previous: Option<Vec<usize>> = None;
    for h in hyps {
        let mut set = h.active.clone();
        set.sort_unstable();
        if previous.as_ref() != Some(&set) {
            if previous.is_some() {
                changes += 1;
            }
            let names = super::live::names(h, &tasks);
            writeln!(
                w,
                "t {:>8.3} s  window [{:.3}, {:.3}] s  {}{}",
                h.stamp,
                h.window.0,
                h.window.1,
                if names.is_empty() {
                    "(none)".to_owned()
                } else {
                    names.join(", ")
                },
                if h.switched { "  (after a switch)" } else { "" }
            )?;
            previous = Some(set);
        }
    }
    let held = hyps.iter().filter(|h| h.held).count();
    let switched = hyps.iter().filter(|h| h.switched).count();
    let mut lags: Vec<f64> = hyps.iter().map(|h| h.lag).collect();
    lags.sort_by(f64::total_cmp);
    let lag = if lags.is_empty() {
        "no lag".to_owned()
    } else {
        format!(
            "lag p50 {:.1} ms, max {:.1} ms",
            1e3 * lags[(lags.len() - 1) / 2],
            1e3 * lags[lags.len() - 1]
        )
    };
    let motion = if hyps.last().is_some_and(|h| h.measured) {
        "measured velocities"
    } else {
        "differentiated angles"
    };
    let filled = if filled > 0 {
        format!(", {filled} lost samples filled")
    } else {
        String::new()
    };
    writeln!(
        w,
        "{} hypotheses ({held} held, {switched} after a switch), {changes} changes of the active set{filled}, noise sigma {:.2e} rad, {lag}, motion: {motion}",
        hyps.len(),
        hyps.last().map_or(0.0, |h| h.noise_sigma),
    )?;
    if let Some(last) = streamed.gaze_points.last().filter(|p| !p.is_empty()) {
        let list: Vec<String> = last
            .iter()
            .map(|(t, p)| format!("{} at ({:.3}, {:.3}, {:.3}) m", tasks[*t], p.x, p.y, p.z))
            .collect();
        writeln!(w, "gaze points estimated (last): {}", list.join(", "))?;
    }
    if let Some(phases) = phases {
        let grace = 0.15;
        let timeline: Vec<(f64, std::collections::BTreeSet<String>)> = hyps
            .iter()
            .map(|h| (h.stamp, super::live::names(h, &tasks).into_iter().collect()))
            .collect();
        let end = traj.times.last().copied().unwrap_or(0.0) + 1e-9;
        let scores = revctl::timeline::score(&phases, &timeline, end, grace);
        let s = revctl::timeline::summary(&scores);
        let delays: Vec<String> = scores
            .iter()
            .map(|p| {
                p.delay
                    .map_or("never".to_owned(), |d| format!("{:.0} ms", 1e3 * d))
            })
            .collect();
        writeln!(
            w,
            "against the recording's phases: {:.1}% right from {:.0} ms after each switch, delay per phase {}, flicker at most {}",
            100.0 * s.share,
            1e3 * grace,
            delays.join(" / "),
            s.flicker
        )?;
    }
    Ok(())
}
