//! Fitting the exponential behaviour (paper eq. 8 with `p(t) = x1 e^(−x2 t) + x3`):
//! the task-space velocity `ê(t)` (m × N) modelled as `a_d e^(−λ τ) + c_d` per
//! dimension with one rate λ shared by the task's dimensions.
//!
//! Variable projection: at fixed λ the amplitudes and offsets are a linear
//! least-squares problem (a 2×2 solve per dimension); λ is found by a bounded
//! 1-D search over log λ ([`grid_golden`]: a grid, then golden section).

use crate::linalg::minimize::grid_golden;

/// Result of a fit.
#[derive(Debug, Clone, PartialEq)]
pub struct ExponentialFit {
    /// Rate λ (1/s).
    pub rate: f64,
    /// Amplitude per dimension.
    pub amplitude: Vec<f64>,
    /// Offset per dimension.
    pub offset: Vec<f64>,
    /// Sum over samples and dimensions of the squared misfit (times dt).
    pub residual: f64,
}

/// Search bounds of the rate.
pub const RATE_MIN: f64 = 0.05;
/// Search bounds of the rate.
pub const RATE_MAX: f64 = 60.0;

struct Sums {
    sy: Vec<f64>,
    syy: Vec<f64>,
}

/// Residual of the best (a, c) per dimension at rate `rate`; fills amplitude/offset if asked.
fn residual_at(
    tau: &[f64],
    y: &[&[f64]],
    sums: &Sums,
    rate: f64,
    phi: &mut [f64],
    coef: Option<(&mut [f64], &mut [f64])>,
) -> f64 {
    let n = tau.len() as f64;
    let (mut s11, mut s1) = (0.0, 0.0);
    // Uniform samples: e^(−λτ_k) = r^k (one multiplication per sample).
    let uniform = tau.len() > 2 && {
        let step = tau[1] - tau[0];
        (tau[tau.len() - 1] - tau[0] - step * (tau.len() - 1) as f64).abs()
            < 1e-9 * (1.0 + tau[tau.len() - 1])
    };
    if uniform {
        let ratio = (-rate * (tau[1] - tau[0])).exp();
        let mut p = (-rate * tau[0]).exp();
        for slot in phi.iter_mut() {
            *slot = p;
            s11 += p * p;
            s1 += p;
            p *= ratio;
        }
    } else {
        for (p, t) in phi.iter_mut().zip(tau) {
            *p = (-rate * t).exp();
            s11 += *p * *p;
            s1 += *p;
        }
    }
    let det = s11 * n - s1 * s1;
    let mut total = 0.0;
    let mut coef = coef;
    for (d, yd) in y.iter().enumerate() {
        let s1y: f64 = phi.iter().zip(yd.iter()).map(|(p, v)| p * v).sum();
        let sy = sums.sy[d];
        let (a, c) = if det > 1e-12 * s11 * n {
            ((n * s1y - s1 * sy) / det, (s11 * sy - s1 * s1y) / det)
        } else {
            (0.0, sy / n)
        };
        // ‖y − aφ − c‖² = Σy² − a Σφy − c Σy at the least-squares optimum
        let r = (sums.syy[d] - a * s1y - c * sy).max(0.0);
        total += r;
        if let Some((amp, off)) = coef.as_mut() {
            amp[d] = a;
            off[d] = c;
        }
    }
    total
}

/// Fits `a_d e^(−λ (t − t₀)) + c_d` to rows `y` sampled at times `tau`
/// (seconds since the first sample), each sample weighted by `dt`.
pub fn fit_exponential(tau: &[f64], y: &[&[f64]], dt: f64) -> ExponentialFit {
    let m = y.len();
    let sums = Sums {
        sy: y.iter().map(|r| r.iter().sum()).collect(),
        syy: y.iter().map(|r| r.iter().map(|v| v * v).sum()).collect(),
    };
    let mut phi = vec![0.0; tau.len()];
    // over log λ: 24 grid steps, then at most 40 golden-section steps to 1e-7
    let (x, _) = grid_golden(
        |x| residual_at(tau, y, &sums, x.exp(), &mut phi, None),
        RATE_MIN.ln(),
        RATE_MAX.ln(),
        24,
        40,
        1e-7,
    );
    let mut amplitude = vec![0.0; m];
    let mut offset = vec![0.0; m];
    let r = residual_at(
        tau,
        y,
        &sums,
        x.exp(),
        &mut phi,
        Some((&mut amplitude, &mut offset)),
    );
    ExponentialFit {
        rate: x.exp(),
        amplitude,
        offset,
        residual: r * dt,
    }
}

/// The fitted model's value at `tau` for dimension `d`.
pub fn evaluate(fit: &ExponentialFit, d: usize, tau: f64) -> f64 {
    fit.amplitude[d] * (-fit.rate * tau).exp() + fit.offset[d]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_rate_amplitudes_offsets() {
        let tau: Vec<f64> = (0..400).map(|k| k as f64 * 0.005).collect();
        let rows: Vec<Vec<f64>> = [(0.7, 0.01), (-0.3, 0.0), (0.05, -0.02)]
            .iter()
            .map(|(a, c)| tau.iter().map(|t| a * (-2.3 * t).exp() + c).collect())
            .collect();
        let y: Vec<&[f64]> = rows.iter().map(|r| r.as_slice()).collect();
        let fit = fit_exponential(&tau, &y, 0.005);
        assert!((fit.rate - 2.3).abs() < 1e-6, "{}", fit.rate);
        assert!((fit.amplitude[0] - 0.7).abs() < 1e-6);
        assert!((fit.offset[2] + 0.02).abs() < 1e-6);
        assert!(fit.residual < 1e-12);
    }

    #[test]
    fn a_non_exponential_leaves_a_residue() {
        let tau: Vec<f64> = (0..400).map(|k| k as f64 * 0.005).collect();
        let row: Vec<f64> = tau.iter().map(|t| (3.0 * t).sin()).collect();
        let fit = fit_exponential(&tau, &[row.as_slice()], 0.005);
        let energy: f64 = row.iter().map(|v| v * v).sum::<f64>() * 0.005;
        assert!(fit.residual > 0.05 * energy);
    }
}
