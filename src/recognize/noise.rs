//! The noise of the joint states, and what it becomes in the velocities
//! Algorithm 1 works on: the yardstick of every test of the selection
//! ([`super::select`]).
//!
//! - **Estimate.** Third differences remove the motion (`Δ³q = q‴ dt³`, 1e-7
//!   rad at 200 Hz) and keep the noise, of variance `20 σ²` for independent
//!   joint-angle noise of variance σ². The estimate is the mean square of
//!   `Δ³q` over the joints and samples, trimmed of its largest
//!   [`TRIM`] (the velocity jumps at task switches), corrected for the
//!   trimming as for Gaussian noise. A mean square, not a median: under
//!   encoder quantisation a joint that moves slowly shows a staircase,
//!   most of its differences are exactly 0 and a median would see no noise
//!   at all, while the mean square keeps the energy of the steps.
//!   [`NoiseHistogram`] holds the values in log-spaced bins, so that a
//!   sliding window adds and removes them in constant time and the batch
//!   and the stream compute the same estimate.
//! - **Velocities.** A linear derivative filter `q̇ₖ = Σⱼ wⱼ q̃ₖ₊ⱼ / dt`
//!   (Savitzky–Golay, a local parabola) passes noise of variance
//!   `σ² Σwⱼ² / dt²`, correlated over the filter's width ([`Filter`]).
//! - **Smoothing.** [`half_width`]: the shortest centred window whose
//!   velocity noise is at most [`VELOCITY_NOISE`], within a largest lag.

/// Share of the largest `|Δ³q|` values left out of the estimate.
pub const TRIM: f64 = 0.01;

/// Velocity noise (rad/s per joint) the smoothing rule aims at.
pub const VELOCITY_NOISE: f64 = 0.01;

/// Variance of `Δ³` of independent unit-variance noise: `1 + 9 + 9 + 1`.
const THIRD_DIFFERENCE_GAIN: f64 = 20.0;

/// Savitzky–Golay first-derivative weights for a centred window of
/// `2h + 1` samples, local line or parabola (the same weights):
/// `w_k = k / Σ k²`, `k = −h … h` (per sample: divide by dt).
pub fn savitzky_golay_weights(h: usize) -> Vec<f64> {
    let h = h as i64;
    let s: f64 = (-h..=h).map(|k| (k * k) as f64).sum();
    (-h..=h).map(|k| k as f64 / s).collect()
}

/// Degree of the local polynomial of the differentiator: a parabola. Its
/// centred weights are a line's (the least noise for the width); off
/// centre, at the edges of a recording or of a window restarted at a task
/// switch, the parabola keeps the curvature that a line would turn into a
/// lag.
pub const DEGREE: usize = 2;

/// What a linear velocity filter does to white joint-angle noise.
#[derive(Debug, Clone, PartialEq)]
pub struct Filter {
    /// Samples before the one it differentiates.
    pub before: usize,
    /// Samples after it: the filter's lag.
    pub after: usize,
    /// Its weights, offsets `−before … after` (per sample: divide by dt).
    pub weights: Vec<f64>,
    /// `Σ wⱼ²`: velocity noise variance `σ² gain / dt²`.
    pub gain: f64,
    /// `Σ_τ ρ(τ)²` over the lags of the filtered noise's autocorrelation
    /// ρ: a sum of N squared filtered values varies as much as a sum of
    /// `N / correlation` independent ones.
    pub correlation: f64,
}

impl Filter {
    /// The Savitzky–Golay differentiator: the derivative at offset 0 of the
    /// least-squares polynomial of degree `degree` (at most the window's
    /// width − 1) through offsets `−before … after`.
    pub fn savitzky_golay(degree: usize, before: usize, after: usize) -> Self {
        let width = before + after + 1;
        let degree = degree.min(width - 1).max(1);
        let scale = before.max(after).max(1) as f64;
        let u: Vec<f64> = (0..width)
            .map(|i| (i as f64 - before as f64) / scale)
            .collect();
        let p = degree + 1;
        // normal equations G c = e₁ of the fit in u = k / scale
        let g = nalgebra::DMatrix::from_fn(p, p, |i, j| {
            u.iter().map(|x| x.powi((i + j) as i32)).sum::<f64>()
        });
        let mut e1 = nalgebra::DVector::zeros(p);
        e1[1] = 1.0;
        let c = g
            .lu()
            .solve(&e1)
            .expect("the Gram matrix of distinct points is regular");
        let weights: Vec<f64> = u
            .iter()
            .map(|x| (0..p).map(|j| c[j] * x.powi(j as i32)).sum::<f64>() / scale)
            .collect();
        Self::from_weights(before, after, weights)
    }

    /// The centred differentiator of half-width `h ≥ 1`, of degree
    /// [`DEGREE`] (for h = 1: the central difference).
    pub fn centred(h: usize) -> Self {
        let h = h.max(1);
        Self::savitzky_golay(DEGREE, h, h)
    }

    /// Velocities measured, not differentiated: white noise of their own.
    pub fn measured() -> Self {
        Self::from_weights(0, 0, vec![1.0])
    }

    /// Half-width of a centred filter (its lag).
    pub fn half_width(&self) -> usize {
        self.after
    }

    fn from_weights(before: usize, after: usize, weights: Vec<f64>) -> Self {
        let gain: f64 = weights.iter().map(|w| w * w).sum();
        let n = weights.len();
        let rho = |lag: usize| -> f64 {
            weights[..n - lag]
                .iter()
                .zip(&weights[lag..])
                .map(|(a, b)| a * b)
                .sum::<f64>()
                / gain
        };
        let correlation = 1.0 + 2.0 * (1..n).map(|l| rho(l).powi(2)).sum::<f64>();
        Self {
            before,
            after,
            weights,
            gain,
            correlation,
        }
    }

    /// `Σⱼ wⱼ xⱼ / dt` over the window's samples `x` (oldest first).
    pub fn apply(&self, x: &[&[f64]], dt: f64, out: &mut [f64]) {
        out.fill(0.0);
        for (w, xk) in self.weights.iter().zip(x) {
            for (o, v) in out.iter_mut().zip(xk.iter()) {
                *o += w / dt * v;
            }
        }
    }
}

/// The smoothing rule (both recognisers): the smallest half-width whose
/// centred differentiator ([`Filter::centred`]) has a velocity noise
/// `σ √gain / dt` of at most [`VELOCITY_NOISE`], for joint-angle noise
/// `sigma` (rad) and period `dt` (s); at least 1, and at most `max_lag / dt`
/// samples (`max_lag` in s).
pub fn half_width(sigma: f64, dt: f64, max_lag: f64) -> usize {
    let cap = ((max_lag / dt).floor() as usize).max(1);
    if !(sigma > 0.0 && dt > 0.0) {
        return 1;
    }
    let noisy = |h: usize| sigma * Filter::centred(h).gain.sqrt() / dt > VELOCITY_NOISE;
    // the noise falls with h: bisection on [1, cap]
    if !noisy(1) {
        return 1;
    }
    let (mut lo, mut hi) = (1usize, cap);
    if noisy(hi) {
        return cap;
    }
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        if noisy(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

/// Log-spaced bins: 8 per octave, from 2⁻⁴⁰ (1e-12) to 2⁸.
const SUB_BITS: u32 = 3;
const LOWEST_EXPONENT: i64 = -40;
const OCTAVES: usize = 48;
const BINS: usize = OCTAVES << SUB_BITS;

/// The bin of `|x|` (0 for 0 and below the range, the last above it).
fn bin(x: f64) -> usize {
    let bits = x.abs().to_bits();
    // exponent and the top SUB_BITS of the mantissa: ⌊8 log2|x|⌋ + const
    let key = (bits >> (52 - SUB_BITS)) as i64 - ((1023 + LOWEST_EXPONENT) << SUB_BITS);
    key.clamp(0, BINS as i64 - 1) as usize
}

/// Encoder quantisation found in the joint angles: per joint, the smallest
/// non-zero step seen, and whether every step is a whole multiple of it (a
/// lattice). A slow joint of a quantised encoder mostly stands still
/// between steps, so its third differences are mostly zero and
/// [`NoiseHistogram`]'s trimmed mean square misses the rounding error; a
/// joint on a lattice of quantum `δ` carries `δ²/12` of it (uniform).
#[derive(Debug, Clone, Default)]
pub struct Quantisation {
    /// Per joint: the quantum candidate, steps on its lattice, steps seen,
    /// samples without a step.
    joints: Vec<(f64, u32, u32, u32)>,
}

/// Steps a joint must have shown, all on one lattice, to count as
/// quantised (a smooth motion's steps are no multiples of one another:
/// five by chance, to 10⁻³ of the smallest, is beyond belief).
const LATTICE_STEPS: u32 = 5;

/// Samples it must have stood still besides (a constant-speed motion is a
/// lattice of its step too, but never stands still).
const STILL_SAMPLES: u32 = 20;

impl Quantisation {
    /// Accounts the step from `prev` to `next` (joint angles).
    pub fn observe(&mut self, prev: &[f64], next: &[f64]) {
        if self.joints.len() != prev.len() {
            self.joints = vec![(0.0, 0, 0, 0); prev.len()];
        }
        for ((a, b), j) in prev.iter().zip(next).zip(self.joints.iter_mut()) {
            let d = (b - a).abs();
            if !d.is_finite() {
                continue;
            }
            if d <= 1e-12 {
                j.3 = j.3.saturating_add(1);
                continue;
            }
            if j.0 == 0.0 || d < j.0 * (1.0 - 1e-6) {
                // a smaller step: a new candidate; on a lattice the old
                // steps are multiples of it only if it divides the old one
                let on = j.0 != 0.0 && on_lattice(j.0, d);
                let (hits, steps) = if on { (j.1 + 1, j.2 + 1) } else { (1, 1) };
                *j = (d, hits, steps, j.3);
            } else {
                j.1 = j.1.saturating_add(on_lattice(d, j.0) as u32);
                j.2 = j.2.saturating_add(1);
            }
        }
    }

    /// The rounding error's variance per joint (rad²), `δ²/12` averaged
    /// over the joints on a lattice. A joint that shows none either stands
    /// still (its rounding is a constant, no noise) or moves too fast to
    /// stand still between steps (its rounding is white, and the third
    /// differences see it); the joints that do are those where the motion
    /// and its projections are, and an average over every joint would
    /// spread their rounding over the still ones.
    pub fn variance(&self) -> f64 {
        self.variance_above(0.0)
    }

    /// The same over the joints whose quantum the noise `noise` (rad) does
    /// not dither ([`Quantisation::dithered`]): the rounding that is not
    /// white.
    pub fn variance_above(&self, noise: f64) -> f64 {
        let (sum, count) = (0..self.joints.len())
            .filter_map(|j| self.quantum(j))
            .filter(|&q| !dithered(q, noise))
            .fold((0.0, 0usize), |(s, c), q| (s + q * q / 12.0, c + 1));
        if count == 0 {
            0.0
        } else {
            sum / count as f64
        }
    }

    /// Joint `j`'s encoder quantum (rad), once its steps show one: at least
    /// [`LATTICE_STEPS`] steps, all on one lattice, and [`STILL_SAMPLES`]
    /// samples standing still.
    pub fn quantum(&self, j: usize) -> Option<f64> {
        let &(q, hits, steps, still) = self.joints.get(j)?;
        (steps >= LATTICE_STEPS && hits == steps && still >= STILL_SAMPLES).then_some(q)
    }

    /// Forgets everything.
    pub fn clear(&mut self) {
        self.joints.clear();
    }
}

/// The third differences `q₃ − 3q₂ + 3q₁ − q₀` of four samples, per
/// coordinate.
pub fn third_differences<'a>(q: [&'a [f64]; 4]) -> impl Iterator<Item = f64> + 'a {
    q[0].iter()
        .zip(q[1])
        .zip(q[2])
        .zip(q[3])
        .map(|(((a, b), c), d)| d - 3.0 * c + 3.0 * b - a)
}

/// Whether white joint-angle noise `noise` (rad) dithers an encoder of
/// quantum `quantum`: a quantum below twice the noise. The rounding error
/// is then white and independent of the angle (Widrow), one more white
/// noise; above it, a slow joint's rounding is a staircase.
pub fn dithered(quantum: f64, noise: f64) -> bool {
    quantum <= 2.0 * noise
}

/// Whether `d` is a whole multiple of `quantum` (to 10⁻³ of it).
fn on_lattice(d: f64, quantum: f64) -> bool {
    let r = d / quantum;
    (r - r.round()).abs() < 1e-3
}

/// The joint-angle noise: the larger of the third differences' estimate
/// (`sigma`) and the quantisation's rounding error.
pub fn with_quantisation(sigma: f64, q: &Quantisation) -> f64 {
    sigma.max(q.variance().sqrt())
}

/// `|Δ³q|` values in log-spaced bins (counts and sums of squares), added
/// and removed one at a time, for a trimmed mean square over a window.
#[derive(Debug, Clone)]
pub struct NoiseHistogram {
    counts: Vec<u64>,
    squares: Vec<f64>,
    total: u64,
}

impl Default for NoiseHistogram {
    fn default() -> Self {
        Self {
            counts: vec![0; BINS],
            squares: vec![0.0; BINS],
            total: 0,
        }
    }
}

impl NoiseHistogram {
    /// Forgets every value.
    pub fn clear(&mut self) {
        self.counts.fill(0);
        self.squares.fill(0.0);
        self.total = 0;
    }

    /// Adds (`sign > 0`) or removes a value.
    pub fn update(&mut self, x: f64, sign: f64) {
        if !x.is_finite() {
            return;
        }
        let b = bin(x);
        if sign > 0.0 {
            self.counts[b] += 1;
            self.squares[b] += x * x;
            self.total += 1;
        } else if self.counts[b] > 0 {
            self.counts[b] -= 1;
            self.squares[b] = if self.counts[b] == 0 {
                0.0
            } else {
                (self.squares[b] - x * x).max(0.0)
            };
            self.total -= 1;
        }
    }

    /// The third differences of joint `j` at the sample after `q0`:
    /// `q3 − 3 q2 + 3 q1 − q0`, one per coordinate, added or removed.
    pub fn update_third_differences(&mut self, q: [&[f64]; 4], sign: f64) {
        for x in third_differences(q) {
            self.update(x, sign);
        }
    }

    /// Values held.
    pub fn len(&self) -> u64 {
        self.total
    }

    /// Whether no value is held.
    pub fn is_empty(&self) -> bool {
        self.total == 0
    }

    /// The joint-angle noise σ (rad): the trimmed mean square of the
    /// values, over the third-difference gain, corrected for the trim.
    pub fn sigma(&self) -> f64 {
        if self.total == 0 {
            return 0.0;
        }
        let keep = ((1.0 - TRIM) * self.total as f64).ceil() as u64;
        let (mut n, mut sum) = (0u64, 0.0);
        for (&c, &s) in self.counts.iter().zip(&self.squares) {
            if n + c <= keep {
                n += c;
                sum += s;
            } else {
                // part of the bin, at its mean square
                let take = keep - n;
                if c > 0 {
                    sum += s * take as f64 / c as f64;
                }
                n += take;
                break;
            }
        }
        if n == 0 {
            return 0.0;
        }
        (sum / n as f64 / (THIRD_DIFFERENCE_GAIN * trimmed_share_of_trim())).sqrt()
    }
}

/// The noise σ_v (rad/s) of measured joint velocities from their third
/// differences in `differences`, as the angles' ([`NoiseHistogram::sigma`]:
/// white noise; a motion's own third difference is its jerk times dt³,
/// where a first difference would hold its acceleration times dt).
pub fn measured_velocity_sigma(differences: &NoiseHistogram) -> f64 {
    differences.sigma()
}

/// [`trimmed_share`] of [`TRIM`], computed once (its bisection costs 80
/// `erfc`s, and [`NoiseHistogram::sigma`] is on the stream's per-sample path).
fn trimmed_share_of_trim() -> f64 {
    static SHARE: std::sync::OnceLock<f64> = std::sync::OnceLock::new();
    *SHARE.get_or_init(|| trimmed_share(TRIM))
}

/// The mean square of a standard Gaussian variable with its largest `p`
/// share of `|x|` removed, over the kept values (≈ 0.925 for p = 1 %).
fn trimmed_share(p: f64) -> f64 {
    // z with P(|x| > z) = p, by bisection on erfc
    let (mut lo, mut hi) = (0.0f64, 10.0f64);
    for _ in 0..80 {
        let z = 0.5 * (lo + hi);
        if erfc(z / std::f64::consts::SQRT_2) > p {
            lo = z;
        } else {
            hi = z;
        }
    }
    let z = 0.5 * (lo + hi);
    let density = (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt();
    // E[x²; |x| > z] = 2 (z φ(z) + Q(z)), Q(z) = p / 2
    (1.0 - 2.0 * (z * density + 0.5 * p)) / (1.0 - p)
}

/// The complementary error function (Numerical Recipes' `erfcc`, relative
/// error below 1.2e-7).
fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let r = t
        * (-z * z - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07
                                + t * (-1.135_203_98
                                    + t * (1.488_515_87
                                        + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
            .exp();
    if x >= 0.0 {
        r
    } else {
        2.0 - r
    }
}

/// The noise Algorithm 1 compares the motion against: per joint,
/// independent across joints, in the velocities (the energies of the
/// projections) and in the joint angles (the fits, made on the task
/// features, [`super::select`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseModel {
    /// Velocity noise variance per joint (rad²/s²).
    pub velocity: f64,
    /// Correlation length of the velocity noise ([`Filter::correlation`]).
    pub correlation: f64,
    /// Samples of the velocity sums (the effective number, when their noise
    /// varies from sample to sample).
    pub samples: f64,
    /// Joint-angle noise variance (rad²), white.
    pub position: f64,
    /// Samples of the fits.
    pub fit_samples: f64,
}

impl NoiseModel {
    /// For joint-angle noise `sigma` (rad), velocities through `filter` at
    /// period `dt`, over `samples` samples.
    pub fn new(sigma: f64, filter: &Filter, dt: f64, samples: usize) -> Self {
        Self {
            velocity: sigma * sigma * filter.gain / (dt * dt),
            correlation: filter.correlation,
            samples: samples as f64,
            position: sigma * sigma,
            fit_samples: samples as f64,
        }
    }

    /// Expected `∫‖A ν‖² dt` of the velocity noise ν through a linear map
    /// `A`, for `trace = ∫ tr(A Aᵀ) dt`.
    pub fn expected(&self, trace: f64) -> f64 {
        self.velocity * trace
    }

    /// Standard deviation of that energy when `A` spans about `dims`
    /// dimensions: `expected · √(2 correlation / (samples · dims))`.
    pub fn deviation(&self, trace: f64, dims: f64) -> f64 {
        self.expected(trace) * (2.0 * self.correlation / (self.samples * dims.max(1.0))).sqrt()
    }

    /// The energy that noise alone exceeds with the one-sided normal tail
    /// probability of `z` (z = 5: 3·10⁻⁷), for the energy of
    /// [`NoiseModel::expected`] and [`NoiseModel::deviation`]: a scaled χ²
    /// of matching mean and variance, [`chi_square_upper`].
    pub fn upper(&self, trace: f64, dims: f64, z: f64) -> f64 {
        chi_square_upper(self.expected(trace), self.deviation(trace, dims), z)
    }

    /// Expected residual of a fit with `params` parameters to `dims`
    /// coordinates `A δq` of the joint-angle noise δq alone, for
    /// `trace = ∫ tr(A Aᵀ) dt`: the fit takes `params` of the
    /// `dims · samples` noise values with it.
    pub fn fit_expected(&self, trace: f64, params: f64, dims: f64) -> f64 {
        let dof = dims * self.fit_samples;
        self.position * trace * (1.0 - params / dof.max(params)).max(0.0)
    }

    /// Standard deviation of that residual.
    pub fn fit_deviation(&self, trace: f64, dims: f64) -> f64 {
        self.position * trace * (2.0 / (self.fit_samples * dims.max(1.0))).sqrt()
    }
}

/// The upper quantile of a scaled χ² of mean `mean` and standard
/// deviation `sd` (ν = 2 mean²/sd² degrees of freedom) at the normal
/// deviate `z`, by Wilson and Hilferty's cube-root approximation:
/// `mean · (1 − 2/(9ν) + z √(2/(9ν)))³`. Sums of few squared noise values
/// (short windows, smoothed and so correlated samples) have a long right
/// tail that `mean + z sd` misses: tested at every sample, a test must hold
/// its false-alarm rate there.
pub fn chi_square_upper(mean: f64, sd: f64, z: f64) -> f64 {
    if mean.is_nan() || sd.is_nan() || mean <= 0.0 || sd <= 0.0 {
        return mean.max(0.0);
    }
    let nu = 2.0 * mean * mean / (sd * sd);
    let a = 2.0 / (9.0 * nu);
    mean * (1.0 - a + z * a.sqrt()).max(0.0).powi(3)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    #[test]
    fn quantised_joints_are_found_and_noisy_ones_are_not() {
        use rand::Rng;
        let step = std::f64::consts::TAU / 4096.0;
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let (mut quant, mut noisy) = (Quantisation::default(), Quantisation::default());
        let (mut prev_q, mut prev_n) = (vec![0.0; 3], vec![0.0; 3]);
        for k in 0..2000 {
            let t = k as f64 * 0.005;
            let truth = [0.3 * (t * 0.7).sin(), 0.1 * t, 0.5 * (t * 2.0).cos()];
            let q: Vec<f64> = truth.iter().map(|x| (x / step).round() * step).collect();
            let n: Vec<f64> = truth
                .iter()
                .map(|x| x + 1e-4 * rng.random_range(-1.0..1.0))
                .collect();
            if k > 0 {
                quant.observe(&prev_q, &q);
                noisy.observe(&prev_n, &n);
            }
            (prev_q, prev_n) = (q, n);
        }
        let want = step * step / 12.0;
        assert!(
            (quant.variance() - want).abs() < 1e-6 * want,
            "{} vs {want}",
            quant.variance()
        );
        assert_eq!(noisy.variance(), 0.0);
        // a clean smooth motion is on no lattice either
        let mut clean = Quantisation::default();
        for k in 1..2000 {
            let f = |k: usize| vec![0.3 * (k as f64 * 0.0035).sin(), 0.001 * k as f64];
            clean.observe(&f(k - 1), &f(k));
        }
        assert_eq!(clean.variance(), 0.0);
    }

    #[test]
    fn the_chi_square_upper_quantile_matches_tables() {
        // χ²(ν) has mean ν and sd √(2ν); upper quantiles (qchisq) at the
        // normal deviates of p = 0.05, 0.01, 1e-4
        for (nu, z, table) in [
            (1.0, 1.6449, 3.841),
            (10.0, 2.3263, 23.209),
            (36.0, 3.7190, 76.365),
        ] {
            let q = chi_square_upper(nu, (2.0 * nu).sqrt(), z);
            assert!((q - table).abs() / table < 0.03, "nu {nu}: {q} vs {table}");
            // the normal approximation is short of it
            assert!(nu + z * (2.0 * nu).sqrt() < table);
        }
        // with many degrees of freedom it tends to mean + z sd, plus the
        // skewness term (z² − 1)·2/3 of the Cornish–Fisher expansion
        let q = chi_square_upper(1e6, 2e6f64.sqrt(), 3.0);
        let cornish_fisher = 1e6 + 3.0 * 2e6f64.sqrt() + (9.0 - 1.0) * 2.0 / 3.0;
        assert!((q - cornish_fisher).abs() < 0.5, "{q} vs {cornish_fisher}");
    }

    #[test]
    fn the_bins_are_monotone_and_eight_per_octave() {
        let mut prev = 0;
        let mut x = 1e-11;
        while x < 100.0 {
            let b = bin(x);
            assert!(b >= prev);
            prev = b;
            x *= 1.01;
        }
        assert_eq!(bin(2.0) - bin(1.0), 8);
        assert_eq!(bin(0.0), 0);
        assert_eq!(bin(1e300), BINS - 1);
    }

    #[test]
    fn estimates_gaussian_noise_on_a_moving_signal() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for sigma in [1e-4, 1e-3, 5e-3] {
            let normal = Normal::new(0.0, sigma).unwrap();
            let q: Vec<Vec<f64>> = (0..600)
                .map(|k| {
                    let t = k as f64 * 0.005;
                    (0..20)
                        .map(|j| {
                            0.3 * (-(2.0 + j as f64 * 0.1) * t).exp() + normal.sample(&mut rng)
                        })
                        .collect()
                })
                .collect();
            let mut h = NoiseHistogram::default();
            for w in q.windows(4) {
                h.update_third_differences([&w[0], &w[1], &w[2], &w[3]], 1.0);
            }
            let est = h.sigma();
            assert!((est / sigma - 1.0).abs() < 0.03, "σ {sigma}: {est}");
            // removing every value again empties it
            for w in q.windows(4) {
                h.update_third_differences([&w[0], &w[1], &w[2], &w[3]], -1.0);
            }
            assert!(h.is_empty() && h.sigma() == 0.0);
        }
    }

    #[test]
    fn trimming_share_is_that_of_a_gaussian() {
        assert!(
            (trimmed_share(0.01) - 0.9247).abs() < 1e-3,
            "{}",
            trimmed_share(0.01)
        );
        assert!((trimmed_share(1e-9) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn savitzky_golay_weights_differentiate_polynomials() {
        // a line's weights are k / Σk²
        let line = Filter::savitzky_golay(1, 5, 5);
        for (w, v) in line.weights.iter().zip(savitzky_golay_weights(5)) {
            assert!((w - v).abs() < 1e-14);
        }
        // cubic, centred and lopsided: exact on cubics (derivative at 0)
        for (b, a) in [(6, 6), (9, 3), (0, 8), (8, 0)] {
            let f = Filter::savitzky_golay(3, b, a);
            let p = |k: f64| 0.3 - 1.2 * k + 0.05 * k * k + 0.004 * k * k * k;
            let d: f64 = f
                .weights
                .iter()
                .enumerate()
                .map(|(i, w)| w * p(i as f64 - b as f64))
                .sum();
            assert!((d + 1.2).abs() < 1e-10, "({b}, {a}): {d}");
        }
    }

    #[test]
    fn filter_gain_and_correlation() {
        let f = Filter::savitzky_golay(1, 5, 5);
        assert!((f.gain - 1.0 / 110.0).abs() < 1e-15);
        // a sum of squares of the filtered noise varies as predicted
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let normal = Normal::new(0.0, 1.0).unwrap();
        let (n, trials) = (400, 400);
        let mut sums = Vec::new();
        for _ in 0..trials {
            let x: Vec<f64> = (0..n + 10).map(|_| normal.sample(&mut rng)).collect();
            let s: f64 = x
                .windows(11)
                .map(|w| {
                    w.iter()
                        .zip(&f.weights)
                        .map(|(a, b)| a * b)
                        .sum::<f64>()
                        .powi(2)
                })
                .sum();
            sums.push(s);
        }
        let mean = sums.iter().sum::<f64>() / trials as f64;
        let var = sums.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / trials as f64;
        let model = NoiseModel {
            velocity: f.gain,
            correlation: f.correlation,
            samples: n as f64,
            position: 1.0,
            fit_samples: n as f64,
        };
        let expected = model.expected(n as f64);
        assert!((mean / expected - 1.0).abs() < 0.05, "{mean} vs {expected}");
        let dev = model.deviation(n as f64, 1.0);
        assert!(
            (var.sqrt() / dev - 1.0).abs() < 0.2,
            "{} vs {dev}",
            var.sqrt()
        );
    }

    #[test]
    fn half_width_follows_the_noise_within_the_lag() {
        assert_eq!(half_width(0.0, 0.005, 1.0), 1);
        let h = half_width(1e-3, 0.005, 1.0);
        assert!(1e-3 * Filter::centred(h).gain.sqrt() / 0.005 <= VELOCITY_NOISE);
        assert!(1e-3 * Filter::centred(h - 1).gain.sqrt() / 0.005 > VELOCITY_NOISE);
        assert_eq!(half_width(1e-2, 0.005, 0.05), 10);
    }
}
