//! Running sums for fitting the exponential behaviour over a sliding window
//! in constant time per sample: on a fixed log-spaced grid of rates λ_g,
//! `Σφ`, `Σφ²`, `Σφ y_d`, `Σ y_d`, `Σ y_d²` with `φ = e^(−λ_g (t − t_ref))`.
//! The least-squares residual of `a e^(−λτ) + c` does not depend on where
//! the time origin is (the amplitude absorbs it), so the fit of eq. (8) at
//! every grid rate follows from the sums. `t_ref` is moved to the window
//! start now and then (a full recomputation, amortised) so that the sums
//! stay well conditioned.

/// Number of grid rates.
pub const GRID: usize = 28;
/// Smallest grid rate (1/s).
pub const RATE_MIN: f64 = 0.1;
/// Largest grid rate (1/s).
pub const RATE_MAX: f64 = 12.0;

/// The grid rates.
pub fn rates() -> [f64; GRID] {
    let (lo, hi) = (RATE_MIN.ln(), RATE_MAX.ln());
    std::array::from_fn(|g| (lo + (hi - lo) * g as f64 / (GRID - 1) as f64).exp())
}

/// Sums of one task (m dimensions).
#[derive(Debug, Clone)]
pub struct FitSums {
    m: usize,
    count: f64,
    s1: [f64; GRID],
    s11: [f64; GRID],
    s1y: Vec<[f64; GRID]>,
    sy: Vec<f64>,
    syy: Vec<f64>,
}

impl FitSums {
    /// Empty sums for an m-dimensional task.
    pub fn new(m: usize) -> Self {
        Self {
            m,
            count: 0.0,
            s1: [0.0; GRID],
            s11: [0.0; GRID],
            s1y: vec![[0.0; GRID]; m],
            sy: vec![0.0; m],
            syy: vec![0.0; m],
        }
    }

    /// Clears the sums.
    pub fn clear(&mut self) {
        *self = Self::new(self.m);
    }

    /// Adds (`sign = 1`) or removes (`sign = −1`) a sample `y` whose `φ`
    /// values are `phi`.
    pub fn update(&mut self, phi: &[f64; GRID], y: &[f64], sign: f64) {
        self.count += sign;
        for ((s1, s11), p) in self.s1.iter_mut().zip(self.s11.iter_mut()).zip(phi) {
            *s1 += sign * p;
            *s11 += sign * p * p;
        }
        for (d, &yd) in y.iter().enumerate().take(self.m) {
            self.sy[d] += sign * yd;
            self.syy[d] += sign * yd * yd;
            for (acc, p) in self.s1y[d].iter_mut().zip(phi) {
                *acc += sign * p * yd;
            }
        }
    }

    /// Best residual over the grid (sum of squares, unweighted) with a
    /// parabolic refinement of the rate in log λ: (residual, rate).
    pub fn best(&self, rates: &[f64; GRID]) -> (f64, f64) {
        let n = self.count;
        if n < 3.0 {
            return (f64::INFINITY, 0.0);
        }
        let mut res = [0.0; GRID];
        for (g, slot) in res.iter_mut().enumerate() {
            let (s11, s1) = (self.s11[g], self.s1[g]);
            let det = s11 * n - s1 * s1;
            let mut total = 0.0;
            for d in 0..self.m {
                let (s1y, sy) = (self.s1y[d][g], self.sy[d]);
                let (a, c) = if det > 1e-12 * s11 * n {
                    ((n * s1y - s1 * sy) / det, (s11 * sy - s1 * s1y) / det)
                } else {
                    (0.0, sy / n)
                };
                total += (self.syy[d] - a * s1y - c * sy).max(0.0);
            }
            *slot = total;
        }
        let (g, &r) = res
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(b.1))
            .expect("grid");
        let mut rate = rates[g];
        if g > 0 && g + 1 < GRID {
            let (a, b, c) = (res[g - 1], r, res[g + 1]);
            let denom = a - 2.0 * b + c;
            if denom > 0.0 {
                let shift = 0.5 * (a - c) / denom;
                let step = (rates[g + 1] / rates[g]).ln();
                rate = (rates[g].ln() + shift * step).exp();
            }
        }
        (r, rate)
    }
}
