//! The augmented null-space projector of eq. (4),
//! `Pᴬ ← Pᴬ − (Jᵢ Pᴬ)⁺ (Jᵢ Pᴬ)`, kept as an orthonormal basis `U` of the
//! row space of the selected tasks: `Pᴬ = I − U Uᵀ` (the same projector, with
//! `n × rank` numbers instead of `n × n` and cheaper updates).
//!
//! Singular values of `Jᵢ Pᴬ` at or below the absolute threshold are dropped
//! ([`super`]: a relative one re-inflates directions already projected out).

use nalgebra::{DMatrix, DVector};

use super::PinvSettings;

/// `Pᴬ = I − U Uᵀ` over n joints.
#[derive(Debug, Clone)]
pub struct Projector {
    u: DMatrix<f64>,
    rank: usize,
}

/// What adding a task gives: `A = J Pᴬ` (before the update) and the factors
/// of its pseudo-inverse `A⁺ = V Σ⁻¹ Wᵀ`.
#[derive(Debug, Clone)]
pub struct Added {
    /// New orthonormal directions (n × k).
    pub v: DMatrix<f64>,
    /// Inverse singular values (k).
    pub sigma_inv: DVector<f64>,
    /// Left singular vectors (m × k).
    pub w: DMatrix<f64>,
}

impl Added {
    /// `A⁺ y`.
    pub fn apply_pinv(&self, y: &DVector<f64>) -> DVector<f64> {
        let mut c = self.w.tr_mul(y);
        c.component_mul_assign(&self.sigma_inv);
        &self.v * c
    }

    /// Rank kept.
    pub fn rank(&self) -> usize {
        self.sigma_inv.len()
    }
}

impl Projector {
    /// The identity projector (nothing selected).
    pub fn new(n: usize) -> Self {
        Self {
            u: DMatrix::zeros(n, n),
            rank: 0,
        }
    }

    /// Rank of the selected tasks' row space.
    pub fn rank(&self) -> usize {
        self.rank
    }

    /// Keeps only the first `rank` directions (the first levels).
    pub fn truncate(&mut self, rank: usize) {
        self.rank = self.rank.min(rank);
    }

    /// `Pᴬ x`.
    pub fn project(&self, x: &DVector<f64>) -> DVector<f64> {
        let u = self.u.columns(0, self.rank);
        x - u * u.tr_mul(x)
    }

    /// `J Pᴬ` (m × n).
    pub fn project_rows(&self, j: &DMatrix<f64>) -> DMatrix<f64> {
        let u = self.u.columns(0, self.rank);
        j - (j * u) * u.transpose()
    }

    /// The explicit matrix `Pᴬ` (n × n), for checks.
    pub fn matrix(&self) -> DMatrix<f64> {
        let n = self.u.nrows();
        let u = self.u.columns(0, self.rank);
        DMatrix::identity(n, n) - u * u.transpose()
    }

    /// Eq. (4): adds the rows of `J` (m × n); returns `A = J Pᴬ`'s pseudo-inverse factors.
    pub fn add(&mut self, j: &DMatrix<f64>, settings: PinvSettings) -> Added {
        let a = self.project_rows(j);
        let aat = &a * a.transpose();
        let eig = aat.symmetric_eigen();
        let t2 = settings.threshold * settings.threshold;
        let keep: Vec<usize> = (0..eig.eigenvalues.len())
            .filter(|&k| eig.eigenvalues[k] > t2)
            .collect();
        let n = j.ncols();
        let m = j.nrows();
        let mut v = DMatrix::zeros(n, keep.len());
        let mut w = DMatrix::zeros(m, keep.len());
        let mut sigma_inv = DVector::zeros(keep.len());
        for (c, &k) in keep.iter().enumerate() {
            let s2 = eig.eigenvalues[k];
            let s = s2.sqrt();
            let wk = eig.eigenvectors.column(k);
            // right singular vector: Aᵀ w / σ (orthonormal, orthogonal to U)
            let vk = a.tr_mul(&wk) / s;
            v.set_column(c, &vk);
            w.set_column(c, &wk);
            sigma_inv[c] = s / (s2 + settings.damping * settings.damping);
        }
        for c in 0..keep.len() {
            if self.rank < n {
                self.u.set_column(self.rank, &v.column(c));
                self.rank += 1;
            }
        }
        Added { v, sigma_inv, w }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn matrix(rows: usize, cols: usize, seed: &[f64]) -> DMatrix<f64> {
        DMatrix::from_fn(rows, cols, |i, j| {
            seed[(i * cols + j) % seed.len()] * (1.0 + ((i * 7 + j * 3) % 5) as f64)
        })
    }

    proptest! {
        /// `P² = P`, `Pᵀ = P`, `Jᵢ P ≈ 0` for every added task, and the
        /// pseudo-inverse satisfies `A A⁺ A = A`.
        #[test]
        fn projector_identities(seed in proptest::collection::vec(-1.0f64..1.0, 40..80), dims in proptest::collection::vec(1usize..7, 1..4)) {
            let n = 12;
            let mut p = Projector::new(n);
            let mut added: Vec<DMatrix<f64>> = Vec::new();
            for (k, &m) in dims.iter().enumerate() {
                let shifted: Vec<f64> = seed.iter().skip(k * 5).chain(seed.iter()).copied().collect();
                let j = matrix(m, n, &shifted);
                let a = p.project_rows(&j);
                // a singular value near the rank threshold makes an
                // ill-conditioned direction: compare clear ranks only
                let t = PinvSettings::default().threshold;
                prop_assume!(a.singular_values().iter().all(|&x| x < t * 1e-3 || x > t * 1e3));
                let f = p.add(&j, PinvSettings::default());
                // A A⁺ A = A
                let mut apa = DMatrix::zeros(m, n);
                for c in 0..n {
                    let col = a.column(c).into_owned();
                    let back = f.apply_pinv(&col);
                    let _ = back;
                }
                let pinv = DMatrix::from_fn(n, m, |r, c| {
                    let mut e = DVector::zeros(m);
                    e[c] = 1.0;
                    f.apply_pinv(&e)[r]
                });
                apa.copy_from(&(&a * &pinv * &a));
                prop_assert!((apa - &a).norm() <= 1e-8 * (1.0 + a.norm()));
                added.push(j);
            }
            let pm = p.matrix();
            prop_assert!((&pm * &pm - &pm).norm() < 1e-9);
            prop_assert!((pm.transpose() - &pm).norm() < 1e-12);
            for j in &added {
                prop_assert!((j * &pm).norm() < 1e-6 * (1.0 + j.norm()));
            }
        }
    }
}
