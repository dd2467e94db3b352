//! The release test: is a task of the current hypothesis still following
//! its fitted behaviour (eq. 8, `e(t) = a e^(−λ t) + c`)?
//!
//! A task that is released stops driving its feature: the feature drifts
//! from where the task held it, as the tasks left move the robot. Under
//! noise the drift of the first tenths of a second is far below what a
//! velocity test sees, but it is a *mean* shift of the feature against the
//! model fitted before it, and a mean over `r` samples has the noise of one
//! sample divided by `r`.
//!
//! The model is fitted over the window's samples before the tail (the
//! whole window's fitted rate, a few others, or a constant for a task that
//! has converged: the least by Schwarz's criterion), its residuals give
//! the noise: their first differences its white part (`Cov(Δd)/2`, blind
//! to a smooth misfit), their scatter beyond that a smooth misfit, where
//! the behaviour does not describe the task to within its noise and there
//! is no test. The statistic is `μᵀ V⁻¹ μ`, `μ` the tail's mean deviation
//! from the model's prediction and `V` its variance: the white part over
//! `r` plus the prediction's own uncertainty (a linear regression on
//! `(1, φ)`, and on the rate's error `∂φ/∂λ` where the rate is an
//! estimate: a rate a few percent off bends the prediction over the tail
//! as a drift would). Under the null hypothesis it is about Hotelling's T²
//! with `m` dimensions, and `m` on average: the same test on the tail
//! before (validation) shows how well the model extrapolates this task,
//! and a statistic there beyond its usual range scales the tail's down.
//!
//! Nothing here knows the robot: the caller passes one task's fit signal
//! over the window.

use nalgebra::{DMatrix, DVector};

use crate::recognize::fit_moments::{self, decay_one};

#[cfg(doc)]
use crate::recognize::noise::chi_square_upper;

/// The grid rates' shapes over a window's times, the same for every task
/// of one release test.
pub struct Grid<'a> {
    t: &'a [f64],
    rates: Vec<f64>,
    /// Per grid rate, its decay per sample (rate-major).
    shapes: Vec<f64>,
}

impl<'a> Grid<'a> {
    /// The shapes of a few grid rates over the samples' times `t` (s),
    /// oldest first.
    pub fn new(t: &'a [f64]) -> Self {
        let rates: Vec<f64> = crate::recognize::fit_moments::rates()
            .iter()
            .step_by(3)
            .copied()
            .collect();
        let shapes = rates.iter().flat_map(|&lambda| decays(t, lambda)).collect();
        Self { t, rates, shapes }
    }
}

/// A rate's decay `e^(−λ (tₖ − t₀))` over the times `t`.
fn decays(t: &[f64], lambda: f64) -> impl Iterator<Item = f64> + '_ {
    let t0 = t.first().copied().unwrap_or(0.0);
    t.iter().map(move |&tk| decay_one(lambda * (tk - t0)))
}

/// A task's rate λ (1/s) for the release test's model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rate {
    /// Known exactly: the model's shapes are taken as they are (the
    /// tests' tracks, whose rate is given).
    #[cfg(test)]
    Known(f64),
    /// Fitted from the samples (the window's fit, or the gain the task was
    /// recognised with): the rate's error, and that of a grid rate the
    /// model chooses, is fitted before each tail and counted in the
    /// prediction's uncertainty.
    Estimated(f64),
}

/// The release statistics of one task over its window, one per tail.
///
/// `grid`: the samples' times (s), oldest first, with the grid rates'
/// shapes over them (made once for the tasks of one test); `y`: their fit
/// signal, `m` coordinates per sample, sample-major; `rate`: the task's
/// rate λ (the window's fitted one, or the gain the task was
/// recognised with once the robot has converged), one candidate of the
/// model before a tail (with a few grid rates, and a constant: the least
/// by Schwarz's criterion); `tails`:
/// samples at the end to test; `correlated`: a variance per coordinate
/// that a mean does not average down (an encoder's rounding of slow
/// joints, a staircase); `z`: the normal deviate of the test's false-alarm
/// probability. Per tail: the statistic and its limit (the upper quantile
/// of Hotelling's T², the noise being estimated from the samples before
/// the tail); `None` when the part before it is too short to estimate the
/// noise (fewer than twice the tail, or [`MIN_DOF`] beyond `m`).
pub fn statistics(
    grid: &Grid,
    y: &[f64],
    m: usize,
    rate: Rate,
    tails: &[usize],
    correlated: f64,
    z: f64,
) -> Vec<Option<(f64, f64)>> {
    let (rate, rate_estimated) = match rate {
        #[cfg(test)]
        Rate::Known(r) => (r, false),
        Rate::Estimated(r) => (r, true),
    };
    let t = grid.t;
    let n = t.len();
    if m == 0 || n == 0 || y.len() != n * m {
        return vec![None; tails.len()];
    }
    let mut rates = vec![rate.max(0.0)];
    rates.extend_from_slice(&grid.rates);
    let r = rates.len();
    // each rate's shape per sample (rate-major): the running sums' and
    // every tail statistic's
    let mut shapes: Vec<f64> = Vec::with_capacity(r * n);
    shapes.extend(decays(t, rates[0]));
    shapes.extend_from_slice(&grid.shapes);
    let y0 = &y[..m];
    // running sums over the samples before each tail: per rate Σφ, Σφ²,
    // per rate and coordinate Σφ y; per coordinate Σ y, Σ y²; Σ |Δy|²
    let width = r * (2 + m) + 2 * m + 1;
    let mut sums = vec![0.0; width];
    // before each tail, and before the validation tail ahead of it
    let mut at: Vec<(usize, Vec<f64>)> = tails
        .iter()
        .filter(|&&tail| tail > 0 && 2 * tail <= n)
        .flat_map(|&tail| [(n - tail, Vec::new()), (n - 2 * tail, Vec::new())])
        .collect();
    at.sort_by_key(|a| a.0);
    at.dedup_by_key(|a| a.0);
    let mut next = 0;
    for k in 0..=n {
        while next < at.len() && at[next].0 == k {
            at[next].1 = sums.clone();
            next += 1;
        }
        if k == n {
            break;
        }
        let yk = &y[k * m..(k + 1) * m];
        for g in 0..r {
            let p = shapes[g * n + k];
            let b = g * (2 + m);
            sums[b] += p;
            sums[b + 1] += p * p;
            for d in 0..m {
                sums[b + 2 + d] += p * (yk[d] - y0[d]);
            }
        }
        let b = r * (2 + m);
        for d in 0..m {
            let v = yk[d] - y0[d];
            sums[b + d] += v;
            sums[b + m + d] += v * v;
        }
        if k > 0 {
            sums[b + 2 * m] += (0..m)
                .map(|d| (yk[d] - y[(k - 1) * m + d]).powi(2))
                .sum::<f64>();
        }
    }
    // a rate (the task's, or the grid's the model chose) is an estimate
    // inside the grid's range; at its edges it stands for a line (0.1) or a
    // step (12), not an exponential's rate
    let (lo, hi) = (fit_moments::RATE_MIN, fit_moments::RATE_MAX);
    let estimated =
        |g: usize| rate_estimated && rates[g] > lo * (1.0 + 1e-9) && rates[g] < hi * (1.0 - 1e-9);
    // the test of the `tail` samples ending at `len`: statistic and limit
    let test = |len: usize, tail: usize| -> Option<(f64, f64)> {
        let nb = len - tail;
        // the white noise is estimated from first differences (about
        // two thirds as efficient as independent samples)
        let nu = 2.0 * (nb as f64 - 3.0) / 3.0;
        if nu < (m + MIN_DOF) as f64 {
            return None;
        }
        let y = &y[..len * m];
        let shape = |g: usize| &shapes[g * n..g * n + len];
        let s = &at.iter().find(|a| a.0 == nb)?.1;
        let model = choose(s, r, m, nb);
        let statistic = tail_statistic(
            y,
            m,
            nb,
            model.map(shape),
            model.is_some_and(estimated),
            correlated,
        )?;
        let limit = hotelling_upper(m as f64, nu, z);
        if model.is_some_and(|g| rates[g] == rates[0]) || statistic <= limit {
            return Some((statistic, limit));
        }
        // a converging task's slow motion is not worth its parameters
        // before the tail and carries on in it: a release must also
        // leave the whole window's behaviour, at a lower confidence
        let fitted = tail_statistic(y, m, nb, Some(shape(0)), estimated(0), correlated)?;
        let confirm = hotelling_upper(m as f64, nu, z - CONFIRM_MARGIN);
        Some(if fitted > confirm {
            (statistic, limit)
        } else {
            (fitted * limit / confirm, limit)
        })
    };
    tails
        .iter()
        .map(|&tail| {
            if tail == 0 || 3 * tail > n {
                return None;
            }
            // validation: the same test on the tail before, where the task
            // was still under its behaviour; a model that extrapolates
            // worse than the noise says there (a misfit hidden under the
            // noise, growing away from the fit) scales the statistic down
            let (statistic, limit) = test(n, tail)?;
            let (validation, at_z) = test(n - tail, tail)?;
            let usual = at_z * hotelling_upper(m as f64, 1e9, VALIDATION_Z)
                / hotelling_upper(m as f64, 1e9, z);
            Some((statistic / (validation / usual).max(1.0), limit))
        })
        .collect()
}

/// The stop test of one task, one per tail: has the motion `y` that only
/// the task explains stopped, where its behaviour says it goes on?
///
/// `y` (`m` coordinates per sample, sample-major, over the samples' times)
/// is the task's motion outside the rows of the other tasks of the
/// hypothesis, summed from the window's start (`Σ Jₖ N₍A∖k₎ Δq`); `pred`
/// is what the hypothesis says it is, the same sum of `(vₖ − Jₖ J₍A∖k₎⁺
/// v₍A∖k₎) dt`, every task's velocity `v` from its fitted behaviour (eq.
/// 8): the task keeps its own feature on its behaviour against what the
/// others' motion does to it. The others' motion is the same whether the
/// task is active or not (its motion is in their null space); a released
/// task's `y` stops: from the last sample before the tail it stays where
/// it was, while `pred` goes on by `d_t`.
///
/// `r = y − pred` is still under the hypothesis: a line (the fits' small
/// errors) fitted to the samples before the tail, its first differences
/// the white noise `W` (`Cov(Δr)/2`). The statistic is the tail's
/// deviation from that line along the stop, `s = −Σ d_tᵀ W⁻¹ (r_t − r̂_t) /
/// √V`, `V` its variance (the noise over the tail, the line's estimation
/// error, and `correlated`, a variance per coordinate that the tail does
/// not average down): a standard normal deviate under the hypothesis, `D/√V`
/// for a stop (`D = Σ d_tᵀ W⁻¹ d_t`). The limit is `z` plus [`STOP_MISFIT`]
/// of `D/√V`: the behaviours are fitted, and a model off by a part of
/// the motion is off by that part of a stop.
///
/// Per tail: the statistic over its limit, and how well a stop explains
/// the tail (the normal deviate of `Σ (r_t − r̂_t + d_t)ᵀ W⁻¹ (…)` against
/// its χ²: another task's release moves this task's motion too, but not
/// by its stop); `None` when the part before the tail is too short for the
/// noise, or nothing moves.
pub fn stop_statistics(
    t: &[f64],
    y: &[f64],
    pred: &[f64],
    m: usize,
    tails: &[usize],
    correlated: f64,
    z: f64,
) -> Vec<Option<(f64, f64)>> {
    let n = t.len();
    if m == 0 || n == 0 || y.len() != n * m || pred.len() != n * m {
        return vec![None; tails.len()];
    }
    let residual: Vec<f64> = y.iter().zip(pred).map(|(a, b)| a - b).collect();
    tails
        .iter()
        .map(|&tail| {
            if tail == 0 || 3 * tail > n {
                return None;
            }
            let nb = n - tail;
            let nu = 2.0 * (nb as f64 - 3.0) / 3.0;
            if nu < (m + MIN_DOF) as f64 {
                return None;
            }
            stop_statistic(t, &residual, pred, m, nb, correlated, z)
        })
        .collect()
}

/// [`stop_statistics`]' statistic over its limit for the tail after `nb`
/// samples, `residual` the observation less the prediction.
fn stop_statistic(
    t: &[f64],
    residual: &[f64],
    pred: &[f64],
    m: usize,
    nb: usize,
    correlated: f64,
    z: f64,
) -> Option<(f64, f64)> {
    let n = t.len();
    let r = |k: usize, d: usize| residual[k * m + d];
    // the line before the tail, per coordinate: r = α + β (t − t̄)
    let nbf = nb as f64;
    let Line {
        mean_x: mean_t,
        cxx: ctt,
        mean_y: alpha,
        slope: beta,
        varies,
    } = Line::fit(|k| t[k], residual, m, nb);
    if !varies {
        return None;
    }
    let deviation = |k: usize, d: usize| r(k, d) - alpha[d] - beta[d] * (t[k] - mean_t);
    // the white noise: first differences of the deviations before the tail
    let mut white = DMatrix::<f64>::zeros(m, m);
    let mut step = vec![0.0; m];
    for k in 1..nb {
        for (d, s) in step.iter_mut().enumerate() {
            *s = deviation(k, d) - deviation(k - 1, d);
        }
        for j in 0..m {
            for i in j..m {
                white[(i, j)] += step[i] * step[j];
            }
        }
    }
    for j in 0..m {
        for i in j + 1..m {
            white[(j, i)] = white[(i, j)];
        }
    }
    white /= 2.0 * (nbf - 1.0);
    for d in 0..m {
        white[(d, d)] += RESOLUTION * RESOLUTION;
    }
    let chol = white.clone().cholesky()?;
    // Σ d_tᵀ W⁻¹ (r_t − r̂_t), D, and the sums of W⁻¹ d_t (plain and
    // times t − t̄) that the line's estimation error enters by
    let (mut num, mut big_d, mut still) = (0.0, 0.0, 0.0);
    let mut g = DVector::<f64>::zeros(m);
    let mut h = DVector::<f64>::zeros(m);
    let mut motion = DVector::<f64>::zeros(m);
    let mut dev = DVector::<f64>::zeros(m);
    let (mut w, mut rest, mut solved) = (
        DVector::<f64>::zeros(m),
        DVector::<f64>::zeros(m),
        DVector::<f64>::zeros(m),
    );
    for k in nb..n {
        for d in 0..m {
            motion[d] = pred[k * m + d] - pred[(nb - 1) * m + d];
            dev[d] = deviation(k, d);
            // the tail with the stop taken out
            rest[d] = dev[d] + motion[d];
        }
        w.copy_from(&motion);
        chol.solve_mut(&mut w);
        solved.copy_from(&rest);
        chol.solve_mut(&mut solved);
        still += rest.dot(&solved);
        num += w.dot(&dev);
        big_d += w.dot(&motion);
        h.axpy(t[k] - mean_t, &w, 1.0);
        g += &w;
    }
    if big_d <= 0.0 || !big_d.is_finite() {
        return None;
    }
    let estimation = g.dot(&(&white * &g)) / nbf + h.dot(&(&white * &h)) / ctt;
    let v = big_d + estimation + correlated.max(0.0) * g.dot(&g);
    let (s, e) = (-num / v.sqrt(), big_d / v.sqrt());
    let limit = z + STOP_MISFIT * e;
    let dof = (m * (n - nb)) as f64;
    let fit = (still - dof) / (2.0 * dof).sqrt();
    (s.is_finite() && limit.is_finite()).then_some((s / limit, fit))
}

/// A task's behaviour (eq. 8, `c + a e^(−λ (t − t₀))`, `t₀` the first of
/// the samples' times) fitted at rate `λ` to its feature `y` (`m`
/// coordinates per sample), given its decay `phi` = `e^(−λ (t − t₀))` at
/// the samples: the amplitude `a`, per coordinate.
pub fn amplitude(phi: &[f64], y: &[f64], m: usize) -> Vec<f64> {
    Line::fit(|k| phi[k], y, m, phi.len()).slope
}

/// The least-squares line of each of `m` coordinates (sample-major) on a
/// regressor `x`, over the first samples.
struct Line {
    mean_x: f64,
    /// `Σ (x − x̄)²`.
    cxx: f64,
    mean_y: Vec<f64>,
    /// Per coordinate; 0 where `x` hardly varies.
    slope: Vec<f64>,
    /// Whether `x` varies: `Σ (x − x̄)² > 10⁻¹² count`.
    varies: bool,
}

impl Line {
    /// The line over the first `count` samples of `y`, `x(k)` the
    /// regressor of sample `k`.
    fn fit(x: impl Fn(usize) -> f64, y: &[f64], m: usize, count: usize) -> Self {
        let nf = count as f64;
        let mean_x = (0..count).map(&x).sum::<f64>() / nf;
        let cxx: f64 = (0..count).map(|k| (x(k) - mean_x).powi(2)).sum();
        let varies = cxx > 1e-12 * nf;
        // sample by sample, every coordinate at once
        let rows = || y.chunks_exact(m.max(1)).take(count);
        let mut mean_y = vec![0.0; m];
        for row in rows() {
            for (s, v) in mean_y.iter_mut().zip(row) {
                *s += v;
            }
        }
        mean_y.iter_mut().for_each(|s| *s /= nf);
        let mut slope = vec![0.0; m];
        if varies {
            for (k, row) in rows().enumerate() {
                let dx = x(k) - mean_x;
                for ((s, v), mean) in slope.iter_mut().zip(row).zip(&mean_y) {
                    *s += dx * (v - mean);
                }
            }
            slope.iter_mut().for_each(|s| *s /= cxx);
        }
        Self {
            mean_x,
            cxx,
            mean_y,
            slope,
            varies,
        }
    }
}

/// The part of a stop within which the fitted behaviours may miss the
/// motion, in a stop test.
const STOP_MISFIT: f64 = 0.5;

/// The upper quantile at the normal deviate `z` of Hotelling's T² of `m`
/// dimensions with a covariance estimated on `nu` degrees of freedom:
/// `m ν / (ν − m + 1) · F(m, ν − m + 1)`, the F quantile by Paulson's
/// cube-root approximation (solved for F). Without estimation error
/// (`ν → ∞`) it is the χ² quantile of [`chi_square_upper`].
pub fn hotelling_upper(m: f64, nu: f64, z: f64) -> f64 {
    let d2 = nu - m + 1.0;
    let (c, e) = (2.0 / (9.0 * m), 2.0 / (9.0 * d2));
    let (a, b) = (1.0 - e, 1.0 - c);
    let q = a * a - z * z * e;
    if d2 <= 0.0 || q <= 0.0 {
        return f64::INFINITY;
    }
    let disc = (a * b).powi(2) - q * (b * b - z * z * c);
    let u = (a * b + disc.max(0.0).sqrt()) / q;
    m * nu / d2 * u.powi(3)
}

/// How much lower the normal deviate of the confirmation by the window's
/// fitted behaviour is.
const CONFIRM_MARGIN: f64 = 2.0;

/// The normal deviate of the validation's usual range: beyond it, the
/// model extrapolates this task worse than the noise says.
const VALIDATION_Z: f64 = 2.0;

/// Degrees of freedom of the noise estimate beyond the task's dimensions
/// for a test (Hotelling's T² has a long tail below).
const MIN_DOF: usize = 12;

/// The model before a tail, from the running sums `s` over `r` rates:
/// `None` for a constant, or a rate's index.
fn choose(s: &[f64], r: usize, m: usize, nb: usize) -> Option<usize> {
    let nbf = nb as f64;
    let b = r * (2 + m);
    let cyy: f64 = (0..m)
        .map(|d| s[b + m + d] - s[b + d] * s[b + d] / nbf)
        .sum();
    // the noise per coordinate: half the mean square of the first differences
    let noise = (s[b + 2 * m] / (2.0 * (nbf - 1.0) * m as f64)).max(f64::MIN_POSITIVE);
    // Schwarz's criterion: the residual against the noise, plus ln(n) per parameter
    let criterion = |rss: f64, params: usize| rss / noise + params as f64 * nbf.ln();
    let mut best = (criterion(cyy, m), None);
    for g in 0..r {
        let o = g * (2 + m);
        let cpp = s[o + 1] - s[o] * s[o] / nbf;
        if cpp <= 1e-12 * nbf {
            continue;
        }
        let explained: f64 = (0..m)
            .map(|d| {
                let cpy = s[o + 2 + d] - s[o] * s[b + d] / nbf;
                cpy * cpy / cpp
            })
            .sum();
        let c = criterion((cyy - explained).max(0.0), 2 * m + 1);
        if c < best.0 {
            best = (c, Some(g));
        }
    }
    best.1
}

/// The statistic of the tail after `nb` samples of `y` (`m` coordinates per
/// sample), the model before it fitted with `shape`, a rate's decay per
/// sample (or `None`: a constant); `estimated`: the rate is an estimate,
/// whose error the prediction counts.
fn tail_statistic(
    y: &[f64],
    m: usize,
    nb: usize,
    shape: Option<&[f64]>,
    estimated: bool,
    correlated: f64,
) -> Option<f64> {
    let n = y.len() / m;
    let tail = n - nb;
    let phi = |k: usize| shape.map_or(0.0, |s| s[k]);
    // the fit before the tail: per coordinate y = c + a φ
    let fit = Line::fit(phi, y, m, nb);
    let (mean_phi, cpp) = (fit.mean_x, fit.cxx);
    let exponential = fit.varies;
    let a = fit.slope;
    let c: Vec<f64> = (0..m).map(|d| fit.mean_y[d] - a[d] * mean_phi).collect();
    let line = |k: usize, d: usize| y[k * m + d] - c[d] - a[d] * phi(k);
    // an estimated rate's error is, to first order, one more regressor,
    // ∂φ/∂λ ∝ (t − t₀) φ = −φ ln φ / λ: fitted too, made orthogonal to 1
    // and φ before the tail (its mean there and its slope on φ), so that
    // it adds its own leverage to the prediction's
    let psi = |k: usize| {
        let p = phi(k);
        if p > 0.0 {
            p * p.ln()
        } else {
            0.0
        }
    };
    // per sample, made once (the deviations below ask for it per
    // coordinate): empty unless the rate is an estimate
    let mut errors: Vec<f64> = Vec::new();
    if estimated && exponential {
        let mean = (0..nb).map(psi).sum::<f64>() / nb as f64;
        let slope = (0..nb)
            .map(|k| (psi(k) - mean) * (phi(k) - mean_phi))
            .sum::<f64>()
            / cpp;
        errors.extend((0..n).map(|k| psi(k) - mean - slope * (phi(k) - mean_phi)));
    }
    let rate_error = |k: usize| errors.get(k).copied().unwrap_or(0.0);
    let css: f64 = errors[..nb.min(errors.len())].iter().map(|x| x * x).sum();
    let rated = !errors.is_empty() && css > 1e-12 * nb as f64;
    let b: Vec<f64> = (0..m)
        .map(|d| {
            if rated {
                (0..nb).map(|k| line(k, d) * errors[k]).sum::<f64>() / css
            } else {
                0.0
            }
        })
        .collect();
    let deviation = |k: usize, d: usize| line(k, d) - b[d] * rate_error(k);
    // the residuals' scatter (its trace) and their first differences'
    // (the white part; symmetric, its lower triangle made)
    let mut scatter = vec![0.0; m];
    let mut white = DMatrix::<f64>::zeros(m, m);
    let mut prev = vec![0.0; m];
    let mut dev = vec![0.0; m];
    let mut step = vec![0.0; m];
    for k in 0..nb {
        for (d, x) in dev.iter_mut().enumerate() {
            *x = deviation(k, d);
        }
        for (s, x) in scatter.iter_mut().zip(&dev) {
            *s += x * x;
        }
        if k > 0 {
            for d in 0..m {
                step[d] = dev[d] - prev[d];
            }
            for j in 0..m {
                for i in j..m {
                    white[(i, j)] += step[i] * step[j];
                }
            }
        }
        prev.copy_from_slice(&dev);
    }
    for j in 0..m {
        for i in j + 1..m {
            white[(j, i)] = white[(i, j)];
        }
    }
    let dof = (nb - 1 - if exponential { 2 } else { 0 } - usize::from(rated)) as f64;
    white /= 2.0 * (nb - 1) as f64;
    // a smooth misfit (the scatter beyond the white part, by more than the
    // white part's own estimation error): the behaviour does not describe
    // the task here to within its noise (a lower-priority task is only
    // nearly exponential, and without noise its misfit shows), so a
    // deviation from it tells nothing of a release
    let (ts, tw) = (scatter.iter().map(|s| s / dof).sum::<f64>(), white.trace());
    if ts > tw * (1.0 + ESTIMATION_Z * (2.0 / (m * nb) as f64).sqrt()) {
        return None;
    }
    // the tail's mean deviation, and the prediction's leverage there
    let mut mu = DVector::<f64>::zeros(m);
    let (mut tail_phi, mut tail_rate) = (0.0, 0.0);
    for k in nb..n {
        tail_phi += phi(k);
        tail_rate += rate_error(k);
        for d in 0..m {
            mu[d] += deviation(k, d);
        }
    }
    mu /= tail as f64;
    tail_phi /= tail as f64;
    tail_rate /= tail as f64;
    let leverage = 1.0 / nb as f64
        + if exponential {
            (tail_phi - mean_phi).powi(2) / cpp
        } else {
            0.0
        }
        + if rated {
            tail_rate * tail_rate / css
        } else {
            0.0
        };
    // the model's own motion over the tail: a deviation within a small
    // part of it is the model's (exponential) shape, not a release
    let span = (phi(nb) - phi(n - 1)).abs() * a.iter().map(|x| x * x).sum::<f64>().sqrt();
    let floor = (MODEL_SHAPE * span).powi(2) + RESOLUTION * RESOLUTION;
    let mut v = white * (1.0 / tail as f64 + leverage);
    for d in 0..m {
        v[(d, d)] += correlated.max(0.0) + floor;
    }
    let chol = v.cholesky()?;
    let s = mu.dot(&chol.solve(&mu));
    s.is_finite().then_some(s)
}

/// The normal deviate at which the white noise's estimate is trusted: the
/// scatter beyond it by less counts as noise.
const ESTIMATION_Z: f64 = 3.0;

/// The share of the model's motion over the tail within which a tail's
/// deviation is its shape (a lower-priority task is only nearly
/// exponential), not a release.
const MODEL_SHAPE: f64 = 0.01;

/// The smallest deviation that counts (m or rad), far below any sensor's
/// noise: without noise the residuals are round-off.
const RESOLUTION: f64 = 1e-6;

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    /// A 3-D feature converging at rate 2/s, 1 s at 200 Hz, with noise
    /// `sigma`; from `release` on it drifts at `drift` m/s along x.
    fn track(sigma: f64, release: Option<f64>, drift: f64, seed: u64) -> (Vec<f64>, Vec<f64>) {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let noise = Normal::new(0.0, sigma.max(1e-300)).expect("normal");
        let (mut t, mut y) = (Vec::new(), Vec::new());
        for k in 0..200 {
            let s = k as f64 * 0.005;
            t.push(s);
            let e = (-2.0 * s).exp();
            let off = release.map_or(0.0, |r| drift * (s - r).max(0.0));
            let n =
                |rng: &mut rand::rngs::StdRng| if sigma > 0.0 { noise.sample(rng) } else { 0.0 };
            y.push(0.3 + 0.05 * e + off + n(&mut rng));
            y.push(-0.2 - 0.02 * e + n(&mut rng));
            y.push(0.5 + 0.01 * e + n(&mut rng));
        }
        (t, y)
    }

    /// The statistic over its limit.
    fn one(t: &[f64], y: &[f64], tail: usize) -> Option<f64> {
        statistics(&Grid::new(t), y, 3, Rate::Known(2.0), &[tail], 0.0, 5.0)[0].map(|(s, l)| s / l)
    }

    fn threshold() -> f64 {
        1.0
    }

    #[test]
    fn hotelling_tends_to_chi_square_and_is_wider_on_few_samples() {
        let chi = crate::recognize::noise::chi_square_upper(3.0, 6f64.sqrt(), 5.0);
        let far = hotelling_upper(3.0, 1e7, 5.0);
        assert!((far / chi - 1.0).abs() < 0.02, "{far} against {chi}");
        // F(3, 20) at p = 0.001 is 8.10 (tables): T² = 3·22/20 · 8.10 = 26.7
        let t2 = hotelling_upper(3.0, 22.0, 3.09);
        assert!((t2 / 26.7 - 1.0).abs() < 0.05, "{t2}");
        assert!(hotelling_upper(6.0, 30.0, 5.0) > hotelling_upper(6.0, 300.0, 5.0));
        assert!(hotelling_upper(6.0, 5.0, 5.0).is_infinite());
    }

    #[test]
    fn noise_alone_stays_below_the_threshold() {
        let (mut worst, mut tests): (f64, usize) = (0.0, 0);
        for seed in 0..200 {
            let (t, y) = track(8e-4, None, 0.0, seed);
            for tail in [10, 20, 40] {
                // no test where the noise shows a misfit by chance (z = 3)
                if let Some(s) = one(&t, &y, tail) {
                    worst = worst.max(s);
                    tests += 1;
                }
            }
        }
        assert!(tests >= 590, "{tests} tests of 600");
        assert!(worst < threshold(), "worst {worst} against {}", threshold());
    }

    #[test]
    fn a_drift_of_a_few_noise_widths_is_seen_over_the_tail() {
        // 15 mm/s from 0.8 s: 3 mm at the end, against 0.8 mm of noise per
        // sample; the tail's mean is 1.5 mm, ten times its noise
        let mut seen = 0;
        for seed in 0..50 {
            let (t, y) = track(8e-4, Some(0.8), 1.5e-2, seed);
            let s = one(&t, &y, 40).expect("statistic");
            seen += usize::from(s > threshold());
        }
        assert!(seen >= 45, "seen in {seen} of 50");
        // with the rate estimated, as the stream's are, the prediction
        // counts its error and extrapolates less far: 15 mm/s is seen in
        // 21 of 50, 20 mm/s in 49
        let mut seen = 0;
        for seed in 0..50 {
            let (t, y) = track(8e-4, Some(0.8), 2e-2, seed);
            let stats = statistics(&Grid::new(&t), &y, 3, Rate::Estimated(2.0), &[40], 0.0, 5.0);
            let (s, l) = stats[0].expect("statistic");
            seen += usize::from(s > l);
        }
        assert!(seen >= 45, "estimated rate: seen in {seen} of 50");
    }

    #[test]
    fn a_rate_five_percent_off_is_no_release() {
        // a reach converging at 2/s (0.2 m), 1 s at 200 Hz, 0.8 mm of
        // noise, no release, the model's rate 2.1: taken as known, its
        // shape's error over the tail is beyond the noise for some seeds
        // (9 of 100); estimated, its error is fitted and counted
        let (mut known, mut estimated) = (0, 0);
        for seed in 0..100 {
            let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
            let noise = Normal::new(0.0, 8e-4).expect("normal");
            let t: Vec<f64> = (0..200).map(|k| k as f64 * 0.005).collect();
            let y: Vec<f64> = t
                .iter()
                .flat_map(|&s| {
                    let e = 0.2 * (-2.0 * s).exp();
                    [0.3 + e, -0.2 - 0.4 * e, 0.5 + 0.2 * e].map(|v| v + noise.sample(&mut rng))
                })
                .collect();
            let grid = Grid::new(&t);
            let alarm = |rate| {
                statistics(&grid, &y, 3, rate, &[10, 20, 40, 60], 0.0, 5.0)
                    .iter()
                    .flatten()
                    .any(|&(s, l)| s > l)
            };
            known += usize::from(alarm(Rate::Known(2.1)));
            estimated += usize::from(alarm(Rate::Estimated(2.1)));
        }
        assert!(known >= 3, "known rate: {known} of 100 released");
        assert_eq!(estimated, 0, "estimated rate: {estimated} of 100 released");
    }

    #[test]
    fn a_behaviour_that_misfits_beyond_the_noise_is_no_test() {
        // a feature that is not one exponential (two rates), without noise:
        // its misfit shows, and nothing is said of a release
        let t: Vec<f64> = (0..200).map(|k| k as f64 * 0.005).collect();
        let y: Vec<f64> = t
            .iter()
            .flat_map(|&s| {
                let e = 0.05 * (-2.0 * s).exp() + 0.002 * (-9.0 * s).exp();
                [0.3 + e, -0.2 - e, 0.5]
            })
            .collect();
        assert!(statistics(&Grid::new(&t), &y, 3, Rate::Known(2.0), &[20], 0.0, 5.0)[0].is_none());
        // with 1 mm of noise the misfit is hidden, and the test is made
        let mut rng = rand::rngs::StdRng::seed_from_u64(1);
        let noise = Normal::new(0.0, 1e-3).expect("normal");
        let noisy: Vec<f64> = y.iter().map(|v| v + noise.sample(&mut rng)).collect();
        let s = one(&t, &noisy, 20).expect("statistic");
        assert!(s < threshold(), "{s}");
    }

    /// A task's motion outside the others' rows, 1 s at 200 Hz: the
    /// hypothesis' prediction (a decaying 3-D motion, 30 mm/s at the start,
    /// 5 at the end) and the observation with noise `sigma` (anisotropic: one direction
    /// ten times quieter), which stops at `stop` if given.
    fn motion(sigma: f64, stop: Option<f64>, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let noise = Normal::new(0.0, 1.0).expect("normal");
        let (mut t, mut y, mut pred) = (Vec::new(), Vec::new(), Vec::new());
        let path = |s: f64| {
            let e = (1.0 - (-2.0 * s).exp()) / 2.0;
            [-0.03 * e, 0.036 * e, -0.018 * e]
        };
        for k in 0..200 {
            let s = k as f64 * 0.005;
            t.push(s);
            let p = path(s);
            let held = path(stop.map_or(s, |r| s.min(r)));
            let scale = [sigma, sigma, 0.1 * sigma];
            for d in 0..3 {
                pred.push(p[d]);
                y.push(held[d] + scale[d] * noise.sample(&mut rng));
            }
        }
        (t, y, pred)
    }

    /// Per tail tested: the statistic over its limit, and the stop's fit.
    fn stop_tests(t: &[f64], y: &[f64], pred: &[f64]) -> Vec<(f64, f64)> {
        stop_statistics(t, y, pred, 3, &[10, 20, 30, 40], 0.0, 5.0)
            .into_iter()
            .flatten()
            .collect()
    }

    #[test]
    fn a_motion_that_goes_on_as_predicted_is_no_stop() {
        let mut worst: f64 = 0.0;
        for seed in 0..200 {
            let (t, y, pred) = motion(8e-4, None, seed);
            let tests = stop_tests(&t, &y, &pred);
            assert_eq!(tests.len(), 4);
            worst = tests.iter().fold(worst, |w, &(ratio, _)| w.max(ratio));
        }
        assert!(worst < 1.0, "worst {worst}");
    }

    #[test]
    fn a_stop_is_seen_within_150_ms_and_fits() {
        // stopped 0.15 s before the end: the prediction goes on by about
        // 0.8 mm, against 0.8 mm of noise per sample (0.08 in the quiet
        // direction)
        let mut seen = 0;
        for seed in 0..50 {
            let (t, y, pred) = motion(8e-4, Some(0.85), seed);
            let tests = stop_tests(&t, &y, &pred);
            seen += usize::from(tests.iter().any(|&(ratio, fit)| ratio > 1.0 && fit < 3.0));
        }
        assert!(seen >= 45, "seen in {seen} of 50");
    }

    #[test]
    fn too_short_a_window_is_no_test() {
        let (t, y) = track(1e-3, None, 0.0, 0);
        let none = |t: &[f64], y: &[f64]| {
            statistics(&Grid::new(t), y, 3, Rate::Known(2.0), &[10], 0.0, 5.0)[0].is_none()
        };
        assert!(none(&t[..20], &y[..60]));
        assert!(none(&t, &y[..10]));
    }
}
