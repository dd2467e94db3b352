//! The behaviour fit of eq. (8) for the exponential model
//! `ê(t) = a e^(−λ (t − t₀)) + c` (one rate λ shared by a task's
//! dimensions), on a fixed log-spaced grid of rates λ_g: the count, means
//! and centred co-moments of `φ = e^(−λ_g (t − t₀))` and of every task
//! coordinate `y_d`. At each grid rate the least-squares `a φ + c` and its
//! residual `C_yy − C_φy² / C_φφ` follow in closed form (variable
//! projection), and the best rate is refined by a parabola in log λ.
//!
//! The moments are what Algorithm 1 reads: the batch recogniser accumulates
//! them over a whole recording, the streaming one keeps them over its
//! sliding window (`window::fit_sums`, in blocks, for the removals); the
//! same moments give the same fit. They are centred and updated by
//! Welford's formulas, because raw sums (`Σy² − a Σφy − c Σy`) lose most
//! of their digits to cancellation when `φ` is nearly constant (slow rates,
//! short windows).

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

/// `e^(−λ_g x)`, 0 below e^(−300) (no subnormals).
pub fn decay(rates: &[f64; GRID], x: f64) -> [f64; GRID] {
    std::array::from_fn(|g| decay_one(rates[g] * x))
}

/// `e^(−e)`, 0 beyond e^(−300) (no subnormals).
pub fn decay_one(e: f64) -> f64 {
    if e > 300.0 {
        0.0
    } else {
        (-e).exp()
    }
}

/// Count, means and centred co-moments of one task (m dimensions) over a
/// set of samples.
#[derive(Debug)]
pub struct FitSums {
    m: usize,
    count: f64,
    /// Mean of φ, per rate.
    mx: [f64; GRID],
    /// `Σ (φ − mean φ)²`, per rate.
    cxx: [f64; GRID],
    /// `Σ (φ − mean φ)(y_d − mean y_d)`, per dimension and rate.
    cxy: Vec<[f64; GRID]>,
    /// Mean of y_d.
    my: Vec<f64>,
    /// `Σ (y_d − mean y_d)²`.
    cyy: Vec<f64>,
}

impl Clone for FitSums {
    fn clone(&self) -> Self {
        Self {
            m: self.m,
            count: self.count,
            mx: self.mx,
            cxx: self.cxx,
            cxy: self.cxy.clone(),
            my: self.my.clone(),
            cyy: self.cyy.clone(),
        }
    }

    /// In place: no allocation when the dimensions agree.
    fn clone_from(&mut self, source: &Self) {
        self.m = source.m;
        self.count = source.count;
        self.mx = source.mx;
        self.cxx = source.cxx;
        self.cxy.clone_from(&source.cxy);
        self.my.clone_from(&source.my);
        self.cyy.clone_from(&source.cyy);
    }
}

impl FitSums {
    /// Empty moments for an m-dimensional task.
    pub fn new(m: usize) -> Self {
        Self {
            m,
            count: 0.0,
            mx: [0.0; GRID],
            cxx: [0.0; GRID],
            cxy: vec![[0.0; GRID]; m],
            my: vec![0.0; m],
            cyy: vec![0.0; m],
        }
    }

    /// Clears the moments.
    pub fn clear(&mut self) {
        self.count = 0.0;
        self.mx = [0.0; GRID];
        self.cxx = [0.0; GRID];
        for c in &mut self.cxy {
            *c = [0.0; GRID];
        }
        self.my.fill(0.0);
        self.cyy.fill(0.0);
    }

    /// Samples counted.
    pub fn count(&self) -> f64 {
        self.count
    }

    /// Adds (`sign = 1`) or removes (`sign = −1`) a sample `y` whose `φ`
    /// values are `phi` (Welford).
    #[allow(clippy::needless_range_loop)] // the formulas index φ and y alike
    pub fn update(&mut self, phi: &[f64; GRID], y: &[f64], sign: f64) {
        let m = self.m.min(y.len());
        if sign > 0.0 {
            let n1 = self.count + 1.0;
            // C += (x − mean_old)(y − mean_new)
            let mut dx = [0.0; GRID];
            for g in 0..GRID {
                dx[g] = phi[g] - self.mx[g];
                self.mx[g] += dx[g] / n1;
                self.cxx[g] += dx[g] * (phi[g] - self.mx[g]);
            }
            for d in 0..m {
                let dy = y[d] - self.my[d];
                self.my[d] += dy / n1;
                let ry = y[d] - self.my[d];
                self.cyy[d] += dy * ry;
                for (c, dxg) in self.cxy[d].iter_mut().zip(&dx) {
                    *c += dxg * ry;
                }
            }
            self.count = n1;
        } else {
            let n1 = self.count - 1.0;
            if n1 < 1.0 {
                self.clear();
                return;
            }
            // C −= (x − mean_new)(y − mean_old)
            let mut dx = [0.0; GRID];
            for g in 0..GRID {
                let old = self.mx[g];
                self.mx[g] = old - (phi[g] - old) / n1;
                dx[g] = phi[g] - self.mx[g];
                self.cxx[g] = (self.cxx[g] - dx[g] * (phi[g] - old)).max(0.0);
            }
            for d in 0..m {
                let old = self.my[d];
                self.my[d] = old - (y[d] - old) / n1;
                let ry = y[d] - old;
                self.cyy[d] = (self.cyy[d] - (y[d] - self.my[d]) * ry).max(0.0);
                for (c, dxg) in self.cxy[d].iter_mut().zip(&dx) {
                    *c -= dxg * ry;
                }
            }
            self.count = n1;
        }
    }

    /// `self ∪ other`, `other`'s `φ` first scaled by `s[g]` (Chan et al.).
    pub fn merge_scaled(&mut self, other: &FitSums, s: &[f64; GRID]) {
        let (na, nb) = (self.count, other.count);
        if nb == 0.0 {
            return;
        }
        let n = na + nb;
        let (wb, f) = (nb / n, na * nb / n);
        let mut dx = [0.0; GRID];
        for g in 0..GRID {
            let (mb, cb) = (other.mx[g] * s[g], other.cxx[g] * s[g] * s[g]);
            dx[g] = mb - self.mx[g];
            self.mx[g] += dx[g] * wb;
            self.cxx[g] += cb + dx[g] * dx[g] * f;
        }
        for d in 0..self.m {
            let dy = other.my[d] - self.my[d];
            self.my[d] += dy * wb;
            self.cyy[d] += other.cyy[d] + dy * dy * f;
            let fy = dy * f;
            for ((c, cb), (dxg, sg)) in self.cxy[d]
                .iter_mut()
                .zip(&other.cxy[d])
                .zip(dx.iter().zip(s))
            {
                *c += cb * sg + dxg * fy;
            }
        }
        self.count = n;
    }

    /// Residual (sum of squares) of the fit at grid rate `g`.
    #[cfg(test)]
    pub fn residual(&self, g: usize) -> f64 {
        self.residuals()[g]
    }

    /// Residuals (sums of squares) of the fits at every grid rate: per
    /// dimension `C_yy − C_φy² / C_φφ` (or `C_yy` when `φ` is constant).
    pub fn residuals(&self) -> [f64; GRID] {
        let n = self.count;
        // 1 / C_φφ where φ varies enough to fit, 0 otherwise
        let inv: [f64; GRID] = std::array::from_fn(|g| {
            let cxx = self.cxx[g];
            let s11 = cxx + n * self.mx[g] * self.mx[g];
            if cxx > 1e-12 * s11 {
                1.0 / cxx
            } else {
                0.0
            }
        });
        let mut res = [0.0; GRID];
        for (cxy, &cyy) in self.cxy.iter().zip(&self.cyy) {
            for ((r, c), i) in res.iter_mut().zip(cxy).zip(&inv) {
                *r += (cyy - c * c * i).max(0.0);
            }
        }
        res
    }
}

/// The best fit of one task on the grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridFit {
    /// Residual at the best grid rate: sum over samples and dimensions of
    /// the squared misfit (unweighted: times `dt` for eq. 8's integral).
    pub residual: f64,
    /// The rate, refined between grid rates by a parabola in log λ (1/s).
    pub rate: f64,
    /// Index of the best grid rate.
    pub grid: usize,
    /// The refinement, in grid steps from `grid` (−½ … ½).
    pub shift: f64,
}

impl FitSums {
    /// The best fit over the grid; `None` below 3 samples.
    pub fn fit(&self, rates: &[f64; GRID]) -> Option<GridFit> {
        if self.count < 3.0 {
            return None;
        }
        let res = self.residuals();
        let (g, &r) = res
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(b.1))
            .expect("grid");
        let mut shift = 0.0;
        if g > 0 && g + 1 < GRID {
            let (a, b, c) = (res[g - 1], r, res[g + 1]);
            let denom = a - 2.0 * b + c;
            if denom > 0.0 {
                shift = (0.5 * (a - c) / denom).clamp(-0.5, 0.5);
            }
        }
        let step = if g + 1 < GRID {
            (rates[g + 1] / rates[g]).ln()
        } else {
            (rates[g] / rates[g - 1]).ln()
        };
        Some(GridFit {
            residual: r,
            rate: (rates[g].ln() + shift * step).exp(),
            grid: g,
            shift,
        })
    }

    /// Amplitude `a` and offset `c` of dimension `d` at grid rate `g`
    /// (`φ` from the moments' origin): `a = C_φy / C_φφ`, `c = ȳ − a φ̄`.
    pub fn coefficients(&self, g: usize, d: usize) -> (f64, f64) {
        let cxx = self.cxx[g];
        let s11 = cxx + self.count * self.mx[g] * self.mx[g];
        let a = if cxx > 1e-12 * s11 {
            self.cxy[d][g] / cxx
        } else {
            0.0
        };
        (a, self.my[d] - a * self.mx[g])
    }

    /// As [`FitSums::coefficients`] at the refined rate of `fit`: each
    /// interpolated by a parabola through the three grid rates around it.
    pub fn coefficients_at(&self, fit: &GridFit, d: usize) -> (f64, f64) {
        let g = fit.grid.clamp(1, GRID - 2);
        let x = fit.shift + (fit.grid as f64 - g as f64);
        let (a0, c0) = self.coefficients(g - 1, d);
        let (a1, c1) = self.coefficients(g, d);
        let (a2, c2) = self.coefficients(g + 1, d);
        let lagrange = |y0: f64, y1: f64, y2: f64| {
            y1 + 0.5 * x * (y2 - y0) + 0.5 * x * x * (y2 - 2.0 * y1 + y0)
        };
        (lagrange(a0, a1, a2), lagrange(c0, c1, c2))
    }

    /// Accumulates the samples `(t, y)` of one task (`y` one slice of m
    /// coordinates per sample), `φ` from `t0`: the batch form of the
    /// streaming updates.
    pub fn accumulate<'a>(
        &mut self,
        rates: &[f64; GRID],
        t0: f64,
        samples: impl IntoIterator<Item = (f64, &'a [f64])>,
    ) {
        for (t, y) in samples {
            self.update(&decay(rates, t - t0), y, 1.0);
        }
    }
}
