//! Sample timing of a bag and its resampling onto a uniform grid.
//!
//! A real bag's stamps are jittered (and messages may be lost); the
//! recogniser needs a uniform period. The rule (docs/mcap.md):
//!
//! 1. each stamp gets a slot `k`: the first 0, then the previous slot plus
//!    the step to it in nominal periods, rounded (at least 1; the nominal
//!    period is the median step), so a lost message leaves a slot free;
//! 2. the period `Δ` and offset `a` are the least-squares line `t ≈ a + kΔ`
//!    through (slot, stamp): a jitter that averages out does not bias it;
//! 3. the jitter is each stamp's distance to its slot's time `a + kΔ`, in
//!    periods (its largest and rms value are reported);
//! 4. if the largest is at most [`UNIFORM_JITTER`] and no slot is free, the
//!    samples are kept as they are, their times put on the grid `t₀ + jΔ`
//!    (so that the period is exactly uniform); otherwise every coordinate is
//!    interpolated linearly at `t₀ + jΔ`, `j = 0, 1, …` up to the last stamp
//!    (a free-flyer quaternion is normalised after).

/// The largest jitter (fraction of the period) of samples taken as uniform.
pub const UNIFORM_JITTER: f64 = 1e-6;

/// A step longer than this many nominal periods is a gap (lost messages).
pub const GAP_STEPS: f64 = 1.5;

/// The timing of a bag's samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    /// Samples read.
    pub samples: usize,
    /// The fitted period `Δ` (s).
    pub period: f64,
    /// Largest distance of a stamp to its slot, in periods.
    pub jitter_max: f64,
    /// Rms distance of the stamps to their slots, in periods.
    pub jitter_rms: f64,
    /// Steps longer than [`GAP_STEPS`] periods.
    pub gaps: usize,
    /// Slots without a sample (messages lost in the gaps).
    pub missing: usize,
    /// The longest step (s).
    pub longest_step: f64,
}

impl Timing {
    /// Whether the samples are kept as they are.
    pub fn is_uniform(&self) -> bool {
        self.jitter_max <= UNIFORM_JITTER && self.missing == 0
    }
}

/// The timing of increasing times `t` (at least two).
pub fn timing(t: &[f64]) -> Timing {
    let n = t.len();
    assert!(n >= 2, "timing needs two samples");
    let mut steps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    let longest_step = steps.iter().copied().fold(0.0, f64::max);
    steps.sort_by(f64::total_cmp);
    let nominal = steps[steps.len() / 2];
    let mut slots = Vec::with_capacity(n);
    let mut k = 0u64;
    slots.push(0u64);
    let mut gaps = 0;
    for w in t.windows(2) {
        let step = w[1] - w[0];
        if step > GAP_STEPS * nominal {
            gaps += 1;
        }
        k += slots_spanned(step, nominal) as u64;
        slots.push(k);
    }
    // least squares t ≈ a + kΔ, centred for accuracy
    let km = slots.iter().map(|&k| k as f64).sum::<f64>() / n as f64;
    let tm = t.iter().sum::<f64>() / n as f64;
    let (mut skt, mut skk) = (0.0, 0.0);
    for (&k, &ti) in slots.iter().zip(t) {
        let dk = k as f64 - km;
        skt += dk * (ti - tm);
        skk += dk * dk;
    }
    let period = skt / skk;
    let a = tm - km * period;
    let (mut max, mut sum2) = (0.0f64, 0.0);
    for (&k, &ti) in slots.iter().zip(t) {
        let d = (ti - (a + k as f64 * period)).abs() / period;
        max = max.max(d);
        sum2 += d * d;
    }
    Timing {
        samples: n,
        period,
        jitter_max: max,
        jitter_rms: (sum2 / n as f64).sqrt(),
        gaps,
        missing: (k as usize + 1) - n,
        longest_step,
    }
}

/// The slots a step of `step` s spans at a nominal `period`: its periods,
/// rounded, at least 1 (more than one where messages were lost).
pub fn slots_spanned(step: f64, period: f64) -> usize {
    ((step / period).round() as usize).max(1)
}

/// The uniform grid `t₀ + jΔ` up to the last time.
pub fn grid(t: &[f64], period: f64) -> Vec<f64> {
    let (t0, t1) = (t[0], t[t.len() - 1]);
    let n = ((t1 - t0) / period + 1e-9).floor() as usize + 1;
    (0..n).map(|j| t0 + j as f64 * period).collect()
}

/// Values `x` (one vector per time of `t`) linearly interpolated at the
/// increasing times `at`, all within `[t₀, t_last]`.
pub fn interpolate(t: &[f64], x: &[Vec<f64>], at: &[f64]) -> Vec<Vec<f64>> {
    let mut out = Vec::with_capacity(at.len());
    let mut i = 0;
    for &s in at {
        while i + 2 < t.len() && t[i + 1] <= s {
            i += 1;
        }
        let (ta, tb) = (t[i], t[i + 1]);
        let w = ((s - ta) / (tb - ta)).clamp(0.0, 1.0);
        let (a, b) = (&x[i], &x[i + 1]);
        out.push(
            a.iter()
                .zip(b)
                .map(|(a, b)| {
                    if w == 0.0 {
                        *a
                    } else if w == 1.0 {
                        *b
                    } else {
                        a + w * (b - a)
                    }
                })
                .collect(),
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn uniform_times_are_uniform() {
        let t: Vec<f64> = (0..601).map(|k| k as f64 * 0.005).collect();
        let tm = timing(&t);
        assert!((tm.period - 0.005).abs() < 1e-15, "{tm:?}");
        assert!(tm.is_uniform(), "{tm:?}");
        assert_eq!((tm.gaps, tm.missing), (0, 0));
    }

    #[test]
    fn jitter_is_measured_against_the_fitted_grid() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let t: Vec<f64> = (0..600)
            .map(|k| 10.0 + k as f64 * 0.002 + rng.random_range(-0.1..0.1) * 0.002)
            .collect();
        let tm = timing(&t);
        assert!((tm.period - 0.002).abs() < 2e-6, "{tm:?}");
        assert!(tm.jitter_max > 0.08 && tm.jitter_max < 0.11, "{tm:?}");
        assert!(tm.jitter_rms > 0.04 && tm.jitter_rms < 0.07, "{tm:?}");
        assert!(!tm.is_uniform());
        let g = grid(&t, tm.period);
        assert!((g.len() as i64 - 600).abs() <= 1, "{}", g.len());
        assert!(*g.last().unwrap() <= t[599]);
    }

    #[test]
    fn lost_messages_leave_free_slots() {
        let t: Vec<f64> = (0..100)
            .filter(|k| !(40..43).contains(k))
            .map(|k| k as f64 * 0.01)
            .collect();
        let tm = timing(&t);
        assert_eq!((tm.gaps, tm.missing), (1, 3));
        assert!((tm.period - 0.01).abs() < 1e-12);
        assert!(tm.jitter_max < 1e-9);
        assert!(!tm.is_uniform());
        assert!((tm.longest_step - 0.04).abs() < 1e-12);
        assert_eq!(grid(&t, tm.period).len(), 100);
    }

    #[test]
    fn interpolation_is_exact_on_lines_and_at_the_samples() {
        let t = [0.0, 0.3, 1.0, 1.1];
        let x: Vec<Vec<f64>> = t.iter().map(|&s| vec![2.0 * s + 1.0, -s]).collect();
        let at = [0.0, 0.1, 0.3, 0.65, 1.1];
        let y = interpolate(&t, &x, &at);
        for (s, v) in at.iter().zip(&y) {
            assert!((v[0] - (2.0 * s + 1.0)).abs() < 1e-15);
            assert!((v[1] + s).abs() < 1e-15);
        }
        assert_eq!(y[0], x[0]);
        assert_eq!(y[2], x[1]);
    }
}
