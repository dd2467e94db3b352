//! SVG figures of an analysis, like the paper's (`revctl analyze --plot DIR`):
//!
//! - `norm.svg`: `∫‖Pq̇‖²dt` before and after each projection, log scale,
//!   with the stop threshold ε (Fig. 6, 15);
//! - `fit_<k>_<task>.svg`: the selected task's observed task velocity
//!   against its fitted behaviour model, per dimension (Fig. 7, 9);
//! - `residues_<k>.svg`: every candidate's residue at iteration `k`, log
//!   scale, the selected one and the skipped ones marked (the engine keeps
//!   only the selected task's trajectories, so the candidates are compared
//!   by residue);
//! - `index.html`: all of them with one-line captions and the summary.
//!
//! Iterations are numbered from 1 as in the terminal output. Figures are
//! rendered to strings first, so a failed write names its file.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{anyhow, Context, Result};
use plotters::coord::ranged1d::SegmentValue;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use revctl::recognize::{Recognition, Step};
use revctl::task::{Pool, TaskKind};

const FONT: &str = "sans-serif";
/// Distinct line colours (one per task dimension).
const COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];
const BAR: RGBColor = RGBColor(70, 130, 180);
const BAR_LOW: RGBColor = RGBColor(60, 170, 90);
const CHOSEN: RGBColor = RGBColor(214, 39, 40);
const GREY: RGBColor = RGBColor(150, 150, 150);

/// One figure written: its file name and caption.
struct Figure {
    file: String,
    caption: String,
}

/// Writes the figures and `index.html` into `dir` (created if missing).
/// `file` is the analysed recording (for the titles); `pool` gives the
/// tasks' kinds (for the dimension names).
pub fn write(dir: &Path, file: &Path, r: &Recognition, pool: &Pool) -> Result<()> {
    write_all(dir, file, r, pool).with_context(|| format!("plots in {}", dir.display()))
}

fn write_all(dir: &Path, file: &Path, r: &Recognition, pool: &Pool) -> Result<()> {
    std::fs::create_dir_all(dir).context("cannot create the directory")?;
    let name = file.file_name().map_or_else(
        || file.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    let mut figures = Vec::new();

    let svg = norm_svg(&name, r)?;
    figures.push(save(
        dir,
        "norm.svg".into(),
        svg,
        format!(
            "Motion norm ∫‖Pq̇‖²dt initially and after each projection (log scale); dashed: stop threshold ε = {}.",
            sci(r.epsilon)
        ),
    )?);
    for (i, s) in r.steps.iter().enumerate() {
        let k = i + 1;
        let kind = pool.task(&s.task).map(|t| t.kind);
        let svg = fit_svg(&name, k, s, kind, &r.times)?;
        figures.push(save(
            dir,
            format!("fit_{k}_{}.svg", file_safe(&s.task)),
            svg,
            format!(
                "Iteration {k}: {} selected; observed task velocity (wide light lines) vs fitted model (dark dashed), per dimension; r = {}, λ = {:.3} s⁻¹.",
                s.task,
                sci(s.residue),
                s.rate
            ),
        )?);
        let svg = residues_svg(&name, k, s)?;
        let skipped = s.candidates.iter().filter(|c| c.1.is_none()).count();
        figures.push(save(
            dir,
            format!("residues_{k}.svg"),
            svg,
            format!(
                "Iteration {k}: residues of all {} candidates (log scale), selected {} in red{}.",
                s.candidates.len(),
                s.task,
                if skipped > 0 {
                    format!(", {skipped} skipped for lack of projected motion")
                } else {
                    String::new()
                }
            ),
        )?);
    }
    let html = index_html(&name, r, &figures);
    let path = dir.join("index.html");
    std::fs::write(&path, html).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

fn save(dir: &Path, file: String, svg: String, caption: String) -> Result<Figure> {
    let path: PathBuf = dir.join(&file);
    std::fs::write(&path, svg).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(Figure { file, caption })
}

/// Drawing errors carry the backend's error type; keep their text.
fn draw_err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("drawing failed: {e}")
}

/// `9.92e-7`.
fn sci(x: f64) -> String {
    format!("{x:.2e}")
}

/// A value for a bar label: fixed for large ones, scientific for small ones.
fn short(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if x.abs() >= 1e-2 {
        format!("{x:.3}")
    } else {
        sci(x)
    }
}

/// A darker shade of a colour.
fn darker(c: RGBColor) -> RGBColor {
    let f = |x: u8| (f64::from(x) * 0.6) as u8;
    RGBColor(f(c.0), f(c.1), f(c.2))
}

/// A linear-axis tick label for an axis spanning `span`: fixed-point with
/// enough decimals, scientific for very small or large values, and an exact
/// `0` for the rounding noise around zero.
fn tick(v: f64, span: f64) -> String {
    if span <= 0.0 || !span.is_finite() {
        return sci(v);
    }
    if v.abs() < span * 1e-6 {
        return "0".into();
    }
    if (1e-3..1e4).contains(&span) {
        let decimals = (2.0 - span.log10().floor()).clamp(0.0, 6.0) as usize;
        format!("{v:.decimals$}")
    } else {
        sci(v)
    }
}

/// A task name usable in a file name.
fn file_safe(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Log-axis range covering the positive values, whole decades.
fn log_range(values: impl IntoIterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for v in values {
        if v.is_finite() && v > 0.0 {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if !lo.is_finite() {
        return (1e-3, 1.0);
    }
    let lo = 10f64.powf(lo.log10().floor() - 0.5);
    let hi = 10f64.powf(hi.log10().ceil() + 0.3).max(lo * 100.0);
    (lo, hi)
}

/// Names of a task's dimensions from its kind, and the y-axis unit.
fn dimension_names(kind: Option<TaskKind>, dim: usize) -> (Vec<String>, &'static str) {
    let named: (&[&str], &str) = match kind {
        Some(TaskKind::Com | TaskKind::Grab) => (&["x", "y", "z"], "m/s"),
        Some(TaskKind::Screw | TaskKind::Head | TaskKind::TwoFeet) => {
            (&["vx", "vy", "vz", "ωx", "ωy", "ωz"], "m/s, rad/s")
        }
        Some(TaskKind::Chest) => (&["ωx", "ωy", "ωz"], "rad/s"),
        Some(TaskKind::Gaze) => (&["u", "v"], "image plane, 1/s"),
        Some(TaskKind::Contact) | None => (&[], ""),
    };
    if named.0.len() == dim {
        (named.0.iter().map(|s| s.to_string()).collect(), named.1)
    } else {
        ((0..dim).map(|d| format!("e{d}")).collect(), "task units/s")
    }
}

/// Fig. 6 / 15: `∫‖Pq̇‖²dt` initially and after each projection.
fn norm_svg(name: &str, r: &Recognition) -> Result<String> {
    let mut values = vec![r.norm_initial];
    values.extend(r.steps.iter().map(|s| s.norm_after));
    let mut labels = vec!["0: initial".to_string()];
    labels.extend(
        r.steps
            .iter()
            .enumerate()
            .map(|(i, s)| format!("{}: {}", i + 1, s.task)),
    );
    let n = values.len() as i32;
    let (lo, hi) = log_range(values.iter().copied().chain([r.epsilon]));
    let hi = hi * 100.0; // headroom for the legend above the bars
    let detected = if r.detected.is_empty() {
        "nothing".to_string()
    } else {
        r.detected.join(", ")
    };
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (960, 560)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("{name}: motion norm after each projection — detected: {detected}"),
                (FONT, 22),
            )
            .margin(16)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d((0..n - 1).into_segmented(), (lo..hi).log_scale())
            .map_err(draw_err)?;
        let label_of = |v: &SegmentValue<i32>| match v {
            SegmentValue::CenterOf(k) => labels.get(*k as usize).cloned().unwrap_or_default(),
            _ => String::new(),
        };
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(values.len())
            .x_label_formatter(&label_of)
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .x_desc("iteration: task projected out (selection order)")
            .y_desc("∫‖Pq̇‖²dt (log scale)")
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .draw()
            .map_err(draw_err)?;
        let shown = |v: f64| v.max(lo);
        let above: Vec<(i32, f64)> = (0..n)
            .filter(|&k| values[k as usize] > r.epsilon)
            .map(|k| (k, shown(values[k as usize])))
            .collect();
        let below: Vec<(i32, f64)> = (0..n)
            .filter(|&k| values[k as usize] <= r.epsilon)
            .map(|k| (k, shown(values[k as usize])))
            .collect();
        chart
            .draw_series(
                Histogram::vertical(&chart)
                    .style(BAR.filled())
                    .margin(18)
                    .baseline(lo)
                    .data(above),
            )
            .map_err(draw_err)?
            .label("∫‖Pq̇‖²dt above ε: motion left to explain")
            .legend(|(x, y)| Rectangle::new([(x, y - 6), (x + 16, y + 6)], BAR.filled()));
        chart
            .draw_series(
                Histogram::vertical(&chart)
                    .style(BAR_LOW.filled())
                    .margin(18)
                    .baseline(lo)
                    .data(below),
            )
            .map_err(draw_err)?
            .label("∫‖Pq̇‖²dt below ε: motion explained, stop")
            .legend(|(x, y)| Rectangle::new([(x, y - 6), (x + 16, y + 6)], BAR_LOW.filled()));
        chart
            .draw_series(DashedLineSeries::new(
                [
                    (SegmentValue::Exact(0), r.epsilon),
                    (SegmentValue::Last, r.epsilon),
                ],
                8,
                5,
                BLACK.stroke_width(2),
            ))
            .map_err(draw_err)?
            .label(format!("stop threshold ε = {}", sci(r.epsilon)))
            .legend(|(x, y)| {
                DashedPathElement::new([(x, y), (x + 16, y)], 5, 3, BLACK.stroke_width(2))
            });
        chart
            .draw_series((0..n).map(|k| {
                let v = values[k as usize];
                Text::new(
                    short(v),
                    (SegmentValue::CenterOf(k), shown(v) * 1.15),
                    (FONT, 14)
                        .into_font()
                        .color(&BLACK)
                        .pos(Pos::new(HPos::Center, VPos::Bottom)),
                )
            }))
            .map_err(draw_err)?;
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .label_font((FONT, 14))
            .draw()
            .map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    Ok(out)
}

/// Fig. 7 / 9: observed vs fitted task velocity of the selected task.
fn fit_svg(
    name: &str,
    k: usize,
    s: &Step,
    kind: Option<TaskKind>,
    times: &[f64],
) -> Result<String> {
    let dim = s.observed.len();
    let (dims, unit) = dimension_names(kind, dim);
    let (t0, t1) = match (times.first(), times.last()) {
        (Some(&a), Some(&b)) if b > a => (a, b),
        (Some(&a), _) => (a, a + 1.0),
        _ => (0.0, 1.0),
    };
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for row in s.observed.iter().chain(&s.fitted) {
        for &v in row.iter().filter(|v| v.is_finite()) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if !lo.is_finite() {
        (lo, hi) = (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.06).max(1e-9 * (1.0 + lo.abs().max(hi.abs())));
    let (lo, hi) = (lo - pad, hi + pad);
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (960, 560)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let title = format!(
            "{name}, iteration {k}: {} — observed vs fitted (r = {}, λ = {:.3} s⁻¹)",
            s.task,
            sci(s.residue),
            s.rate
        );
        let body = root.titled(&title, (FONT, 22)).map_err(draw_err)?;
        let (plot_area, legend_area) = body.split_horizontally(800);
        let mut chart = ChartBuilder::on(&plot_area)
            .margin(12)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(t0..t1, lo..hi)
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .x_desc("time (s)")
            .y_desc(format!("task velocity ê ({unit})"))
            .x_label_formatter(&|v| format!("{v:.2}"))
            .y_label_formatter(&|v| tick(*v, hi - lo))
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .draw()
            .map_err(draw_err)?;
        for (d, row) in s.observed.iter().enumerate() {
            let c = COLOURS[d % COLOURS.len()];
            // Observed: a wide light band; fitted: a dark dashed line on
            // top, so a close fit shows as dashes inside the band.
            chart
                .draw_series(LineSeries::new(
                    times.iter().copied().zip(row.iter().copied()),
                    c.mix(0.45).stroke_width(6),
                ))
                .map_err(draw_err)?;
            if let Some(f) = s.fitted.get(d) {
                chart
                    .draw_series(DashedLineSeries::new(
                        times.iter().copied().zip(f.iter().copied()),
                        10,
                        6,
                        darker(c).stroke_width(2),
                    ))
                    .map_err(draw_err)?;
            }
        }
        // Legend beside the plot: colour per dimension, line style per curve.
        let lf = (FONT, 15).into_font().color(&BLACK);
        let mut y = 40;
        legend_area
            .draw(&Text::new("dimension", (10, y), lf.clone()))
            .map_err(draw_err)?;
        for (d, label) in dims.iter().enumerate() {
            y += 24;
            let c = COLOURS[d % COLOURS.len()];
            legend_area
                .draw(&PathElement::new(
                    [(10, y + 8), (40, y + 8)],
                    c.stroke_width(4),
                ))
                .map_err(draw_err)?;
            legend_area
                .draw(&Text::new(label.clone(), (48, y), lf.clone()))
                .map_err(draw_err)?;
        }
        y += 44;
        legend_area
            .draw(&PathElement::new(
                [(10, y + 8), (40, y + 8)],
                GREY.mix(0.6).stroke_width(6),
            ))
            .map_err(draw_err)?;
        legend_area
            .draw(&Text::new("observed", (48, y), lf.clone()))
            .map_err(draw_err)?;
        y += 24;
        legend_area
            .draw(&DashedPathElement::new(
                [(10, y + 8), (40, y + 8)],
                7,
                4,
                BLACK.stroke_width(2),
            ))
            .map_err(draw_err)?;
        legend_area
            .draw(&Text::new("fitted model", (48, y), lf.clone()))
            .map_err(draw_err)?;
        y += 20;
        legend_area
            .draw(&Text::new(
                "a·e^(−λt) + c",
                (48, y),
                (FONT, 13).into_font().color(&BLACK),
            ))
            .map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    Ok(out)
}

/// Every candidate's residue at one iteration, log scale.
fn residues_svg(name: &str, k: usize, s: &Step) -> Result<String> {
    let n = s.candidates.len().max(1) as i32;
    let (lo, hi) = log_range(s.candidates.iter().filter_map(|c| c.1));
    // Room for the value labels: the largest residue within 60% of the axis.
    let hi = (hi * 30.0).max(lo * (hi / lo).powf(1.0 / 0.6));
    let mut out = String::new();
    {
        let root =
            SVGBackend::with_string(&mut out, (960, 120 + 40 * n as u32)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!(
                    "{name}, iteration {k}: candidate residues — selected (red): {}",
                    s.task
                ),
                (FONT, 22),
            )
            .margin(16)
            .x_label_area_size(50)
            .y_label_area_size(120)
            .build_cartesian_2d((lo..hi).log_scale(), (0..n - 1).into_segmented())
            .map_err(draw_err)?;
        // Top row first: candidate i on row n-1-i.
        let row = |i: usize| n - 1 - i as i32;
        let label_of = |v: &SegmentValue<i32>| match v {
            SegmentValue::CenterOf(j) => s
                .candidates
                .get((n - 1 - j) as usize)
                .map(|c| c.0.clone())
                .unwrap_or_default(),
            _ => String::new(),
        };
        chart
            .configure_mesh()
            .disable_y_mesh()
            .y_labels(n as usize)
            .y_label_formatter(&label_of)
            .x_label_formatter(&|v| format!("{v:.0e}"))
            .x_desc("normalised residue r of the behaviour fit (log scale; lower fits better)")
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .draw()
            .map_err(draw_err)?;
        let bars = |chosen: bool| -> Vec<(i32, f64)> {
            s.candidates
                .iter()
                .enumerate()
                .filter(|(_, c)| (c.0 == s.task) == chosen)
                .filter_map(|(i, c)| c.1.map(|r| (row(i), r.max(lo))))
                .collect()
        };
        chart
            .draw_series(
                Histogram::horizontal(&chart)
                    .style(BAR.filled())
                    .margin(8)
                    .baseline(lo)
                    .data(bars(false)),
            )
            .map_err(draw_err)?;
        chart
            .draw_series(
                Histogram::horizontal(&chart)
                    .style(CHOSEN.filled())
                    .margin(8)
                    .baseline(lo)
                    .data(bars(true)),
            )
            .map_err(draw_err)?;
        let lf = |c: &RGBColor| {
            (FONT, 13)
                .into_font()
                .color(c)
                .pos(Pos::new(HPos::Left, VPos::Center))
        };
        chart
            .draw_series(s.candidates.iter().enumerate().map(|(i, c)| {
                let at = SegmentValue::CenterOf(row(i));
                match c.1 {
                    Some(r) => Text::new(
                        format!(
                            "r {}   (projected energy {}){}",
                            sci(r),
                            sci(c.2),
                            if c.0 == s.task { "  ◀ selected" } else { "" }
                        ),
                        (r.max(lo) * 1.2, at),
                        lf(if c.0 == s.task { &CHOSEN } else { &BLACK }),
                    ),
                    None => Text::new(
                        format!("skipped: no projected motion (energy {})", sci(c.2)),
                        (lo * 1.2, at),
                        lf(&GREY),
                    ),
                }
            }))
            .map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    Ok(out)
}

fn index_html(name: &str, r: &Recognition, figures: &[Figure]) -> String {
    let e = html_escape;
    let list = |v: &[String]| {
        if v.is_empty() {
            "none".to_string()
        } else {
            e(&v.join(", "))
        }
    };
    let mut h = String::new();
    let _ = writeln!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>revctl analyze: {}</title>",
        e(name)
    );
    h.push_str(
        "<style>body{font-family:sans-serif;max-width:1000px;margin:2em auto;padding:0 1em}\
         figure{margin:2em 0}img{max-width:100%;border:1px solid #ccc}\
         figcaption{margin-top:.4em;color:#333}td,th{padding:.2em .8em;text-align:left}</style>\n</head>\n<body>\n",
    );
    let _ = writeln!(h, "<h1>Reverse-control analysis of {}</h1>", e(name));
    let _ = writeln!(h, "<table>");
    let rows = [
        ("Detected tasks", list(&r.detected)),
        ("Selection order", list(&r.order)),
        ("Implied sub-tasks", list(&r.implied)),
        ("∫‖q̇‖²dt (initial)", format!("{:.6}", r.norm_initial)),
        ("∫‖Pq̇‖²dt (final)", format!("{:.6}", r.norm_final)),
        ("Stop threshold ε", sci(r.epsilon)),
        (
            "Samples",
            format!("{} ({} trimmed at each edge)", r.samples, r.trimmed),
        ),
        ("Noise σ", format!("{} rad", sci(r.noise_sigma))),
    ];
    for (k, v) in rows {
        let _ = writeln!(h, "<tr><th>{k}</th><td>{v}</td></tr>");
    }
    let _ = writeln!(h, "</table>");
    for f in figures {
        let _ = writeln!(
            h,
            "<figure>\n<img src=\"{0}\" alt=\"{0}\">\n<figcaption><b>{0}</b>: {1}</figcaption>\n</figure>",
            e(&f.file),
            e(&f.caption)
        );
    }
    h.push_str("</body>\n</html>\n");
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    fn recognition(steps: Vec<Step>) -> Recognition {
        Recognition {
            detected: steps.iter().map(|s| s.task.clone()).collect(),
            implied: vec![],
            pruned: vec![],
            order: steps.iter().map(|s| s.task.clone()).collect(),
            steps,
            norm_initial: 0.5,
            norm_final: 0.0,
            epsilon: 1e-3,
            noise_sigma: 0.0,
            smooth_half_width: 0,
            trimmed: 0,
            samples: 3,
            gaze_points: vec![],
            times: vec![0.0, 0.1, 0.2],
        }
    }

    fn step(task: &str, candidates: Vec<(String, Option<f64>, f64)>) -> Step {
        Step {
            task: task.into(),
            residue: 1e-6,
            rate: 2.0,
            target: vec![0.0; 3],
            amplitude: vec![0.0; 3],
            offset: vec![0.0; 3],
            norm_after: 0.0,
            candidates,
            observed: vec![vec![0.0; 3]; 3],
            fitted: vec![vec![0.0; 3]; 3],
        }
    }

    #[test]
    fn no_iteration_still_draws_the_norm() {
        let svg = norm_svg("still.csv", &recognition(vec![])).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("initial") && svg.contains("nothing"));
    }

    #[test]
    fn zero_norms_flat_trajectories_and_skipped_candidates_render() {
        let s = step(
            "a/b",
            vec![("a/b".into(), Some(1e-6), 1.0), ("c".into(), None, 1e-12)],
        );
        let r = recognition(vec![s]);
        let norm = norm_svg("x.csv", &r).unwrap();
        assert!(
            norm.contains("a/b") && norm.contains("\n0\n"),
            "zero norm labelled 0"
        );
        let fit = fit_svg("x.csv", 1, &r.steps[0], Some(TaskKind::Grab), &r.times).unwrap();
        assert!(fit.contains("a/b") && fit.contains("fitted"));
        let res = residues_svg("x.csv", 1, &r.steps[0]).unwrap();
        assert!(res.contains("skipped") && res.contains("selected"));
        let all_skipped = step("c", vec![("c".into(), None, 0.0)]);
        assert!(residues_svg("x.csv", 1, &all_skipped).is_ok());
        assert_eq!(file_safe("a/b c"), "a_b_c");
    }

    #[test]
    fn tick_labels() {
        assert_eq!(tick(-5.55e-17, 0.5), "0");
        assert_eq!(tick(0.15, 0.5), "0.150");
        assert_eq!(tick(2e-4, 3e-4), "2.00e-4");
        assert_eq!(dimension_names(Some(TaskKind::Gaze), 2).0, ["u", "v"]);
        assert_eq!(
            dimension_names(Some(TaskKind::Gaze), 3).0,
            ["e0", "e1", "e2"]
        );
    }
}
