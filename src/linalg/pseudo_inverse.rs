//! Pseudo-inverse of a wide matrix with an absolute singular-value threshold,
//! optionally damped.
//!
//! For `A` (m × n, m ≤ n typically) with `A Aᵀ = U Σ² Uᵀ`,
//! `A⁺ = Aᵀ U diag(1/σ²) Uᵀ` over the singular values `σ > threshold`
//! (damped: `σ² + μ²` instead of `σ²`). The threshold is absolute: a relative
//! one re-inflates directions already projected out ([`super`]).

use nalgebra::DMatrix;

/// Settings of [`pseudo_inverse`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinvSettings {
    /// Singular values at or below this are treated as zero.
    pub threshold: f64,
    /// Damping μ (0: exact pseudo-inverse).
    pub damping: f64,
}

impl Default for PinvSettings {
    fn default() -> Self {
        Self {
            threshold: super::SINGULAR_VALUE_THRESHOLD,
            damping: 0.0,
        }
    }
}

/// Writes `A⁺` (n × m) into `out` and returns the rank kept.
pub fn pseudo_inverse(a: &DMatrix<f64>, settings: PinvSettings, out: &mut DMatrix<f64>) -> usize {
    let m = a.nrows();
    let aat = a * a.transpose();
    let eig = aat.symmetric_eigen();
    let mut scaled = eig.eigenvectors.clone();
    let mut rank = 0;
    let t2 = settings.threshold * settings.threshold;
    for k in 0..m {
        let s2 = eig.eigenvalues[k];
        let inv = if s2 > t2 {
            rank += 1;
            1.0 / (s2 + settings.damping * settings.damping)
        } else {
            0.0
        };
        scaled.column_mut(k).scale_mut(inv);
    }
    // A⁺ = Aᵀ U diag(inv) Uᵀ
    let core = scaled * eig.eigenvectors.transpose();
    out.gemm(1.0, &a.transpose(), &core, 0.0);
    rank
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn penrose_conditions() {
        let a = DMatrix::from_fn(3, 7, |i, j| {
            (((i * 31 + j * 17) % 23) as f64 * 0.1).cos() + (i * j) as f64 * 0.1
        });
        let mut p = DMatrix::zeros(7, 3);
        let svd = a.clone().svd(false, false);
        assert_eq!(
            pseudo_inverse(&a, PinvSettings::default(), &mut p),
            3,
            "{:?}",
            svd.singular_values
        );
        assert!((&a * &p * &a - &a).norm() < 1e-12);
        assert!((&p * &a * &p - &p).norm() < 1e-12);
        assert!(((&a * &p).transpose() - &a * &p).norm() < 1e-12);
        assert!(((&p * &a).transpose() - &p * &a).norm() < 1e-12);
    }

    #[test]
    fn rank_deficient_is_thresholded() {
        let mut a = DMatrix::from_fn(3, 6, |i, j| ((i + 2 * j) as f64).cos());
        let r0 = a.row(0).into_owned();
        a.row_mut(2).copy_from(&(r0 * 2.0));
        let mut p = DMatrix::zeros(6, 3);
        assert_eq!(pseudo_inverse(&a, PinvSettings::default(), &mut p), 2);
        assert!((&a * &p * &a - &a).norm() < 1e-10);
    }
}
