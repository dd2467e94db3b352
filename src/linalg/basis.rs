//! The per-sample projector chain of eq. (4), `Pᴬ ← Pᴬ − (Jᵢ Pᴬ)⁺ (Jᵢ Pᴬ)`,
//! kept as an orthonormal basis `U` of the selected rows (`Pᴬ = I − U Uᵀ`)
//! on flat slices, without allocating once the buffers have grown: the
//! flat, allocation-free form of [`super::Projector::add`], with
//! the same absolute singular-value threshold.
//!
//! Layouts: a task's rows are row-major (`m × n`, one contiguous row per
//! task coordinate); the basis is direction-major (`rank × n`).

use super::symmetric_eigen::{symmetric_eigen, MAX_DIM};

/// `a · b`, four independent partial sums (the additions pipeline and
/// vectorise; a single running sum would wait on each one).
#[inline]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    let len = a.len().min(b.len());
    let (a, b) = (&a[..len], &b[..len]);
    let mut acc = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for i in 0..4 {
            acc[i] += x[i] * y[i];
        }
    }
    let tail: f64 = ra.iter().zip(rb).map(|(x, y)| x * y).sum();
    (acc[0] + acc[2]) + (acc[1] + acc[3]) + tail
}

/// `y += α x`.
#[inline]
pub fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

/// Eq. (4): appends to `basis` (rank × n, orthonormal) the directions of
/// `A = J Pᴬ`'s row space, `J` = `rows` (m × n, row-major), whose singular
/// values are above `threshold` (`vₖ = Aᵀ wₖ / σₖ` from the eigenvectors
/// `wₖ` of `A Aᵀ`); at most `n` directions in all. `a` is scratch.
/// Returns how many directions were added.
pub fn add_rows(
    basis: &mut Vec<f64>,
    n: usize,
    rows: &[f64],
    threshold: f64,
    a: &mut Vec<f64>,
) -> usize {
    let m = rows.len() / n;
    let rank = basis.len() / n;
    a.clear();
    a.extend_from_slice(rows);
    // A = J (I − U Uᵀ), one basis direction at a time (modified Gram–Schmidt)
    for ai in a.chunks_exact_mut(n) {
        for u in basis.chunks_exact(n) {
            let d = dot(ai, u);
            axpy(-d, u, ai);
        }
    }
    if m == 0 {
        return 0;
    }
    // Well-conditioned (the common case): Gram–Schmidt among the projected
    // rows, `A = L Q`, gives an orthonormal basis of the same row space, so
    // the same `Pᴬ`; it is kept when every singular value is surely above
    // the threshold, `σ_min(A) = σ_min(L) ≥ 1 / ‖L⁻¹‖_F`, and far enough
    // from the largest for Gram–Schmidt to stay orthogonal.
    if rank + m <= n {
        let start = basis.len();
        basis.extend_from_slice(a);
        if let Some(sigma_min) = orthonormalize(&mut basis[start..], n, m) {
            let largest = a.iter().map(|x| x * x).sum::<f64>().sqrt();
            if sigma_min > threshold && sigma_min > WELL_CONDITIONED * largest {
                return m;
            }
        }
        basis.truncate(start);
    }
    // Otherwise the singular values themselves: `A Aᵀ = W Σ² Wᵀ`.
    let mut g = [0.0; MAX_DIM * MAX_DIM];
    for i in 0..m {
        for j in i..m {
            let d = dot(&a[i * n..(i + 1) * n], &a[j * n..(j + 1) * n]);
            g[i * m + j] = d;
            g[j * m + i] = d;
        }
    }
    let (mut values, mut vectors) = ([0.0; MAX_DIM], [0.0; MAX_DIM * MAX_DIM]);
    symmetric_eigen(&mut g, m, &mut values, &mut vectors);
    let t2 = threshold * threshold;
    let mut added = 0;
    for k in 0..m {
        let s2 = values[k];
        if s2 > t2 && rank + added < n {
            let s = s2.sqrt();
            let start = basis.len();
            basis.resize(start + n, 0.0);
            let v = &mut basis[start..];
            for i in 0..m {
                axpy(vectors[i * m + k] / s, &a[i * n..(i + 1) * n], v);
            }
            added += 1;
        }
    }
    added
}

/// Below this ratio of `σ_min` to `‖A‖_F`, the eigen-decomposition decides.
const WELL_CONDITIONED: f64 = 1e-4;

/// Modified Gram–Schmidt on the `m` rows of `q` (m × n, row-major), in
/// place: `A = L Q`. Returns a lower bound of `σ_min(A)`, `1 / ‖L⁻¹‖_F`, or
/// `None` if a row vanished.
fn orthonormalize(q: &mut [f64], n: usize, m: usize) -> Option<f64> {
    let mut l = [0.0; MAX_DIM * MAX_DIM];
    for i in 0..m {
        let (done, rest) = q.split_at_mut(i * n);
        let qi = &mut rest[..n];
        for j in 0..i {
            let qj = &done[j * n..(j + 1) * n];
            let d = dot(qi, qj);
            l[i * m + j] = d;
            axpy(-d, qj, qi);
        }
        let norm = dot(qi, qi).sqrt();
        if norm.is_nan() || norm <= 0.0 {
            return None;
        }
        l[i * m + i] = norm;
        for x in qi.iter_mut() {
            *x /= norm;
        }
    }
    // ‖L⁻¹‖_F by forward substitution, column by column
    let mut inv2 = 0.0;
    for c in 0..m {
        let mut x = [0.0; MAX_DIM];
        for i in c..m {
            let mut v = if i == c { 1.0 } else { 0.0 };
            for j in c..i {
                v -= l[i * m + j] * x[j];
            }
            x[i] = v / l[i * m + i];
            inv2 += x[i] * x[i];
        }
    }
    Some(1.0 / inv2.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::{PinvSettings, Projector};
    use nalgebra::DMatrix;
    use proptest::prelude::*;

    proptest! {
        /// The flat basis spans what `Projector` spans: the same `Pᴬ`, the
        /// same ranks, level by level.
        #[test]
        fn basis_matches_projector(seed in proptest::collection::vec(-1.0f64..1.0, 40..80), dims in proptest::collection::vec(1usize..7, 1..5)) {
            let n = 12;
            let mut p = Projector::new(n);
            let mut basis = Vec::new();
            let mut scratch = Vec::new();
            for (k, &m) in dims.iter().enumerate() {
                let j = DMatrix::from_fn(m, n, |r, c| seed[(k * 5 + r * n + c * 3) % seed.len()] * (1.0 + ((r * 7 + c * 3) % 5) as f64));
                let rows: Vec<f64> = (0..m).flat_map(|r| (0..n).map(move |c| (r, c))).map(|(r, c)| j[(r, c)]).collect();
                let settings = PinvSettings::default();
                // a direction near the rank threshold is kept or dropped by
                // round-off, differently by the two methods, and its
                // projector is ill-conditioned: compare clear cases only
                let projected = &j * p.matrix();
                let sv = projected.singular_values();
                prop_assume!(sv.iter().all(|&x| x < settings.threshold * 1e-3 || x > settings.threshold * 1e3));
                let added = add_rows(&mut basis, n, &rows, settings.threshold, &mut scratch);
                let theirs = p.add(&j, settings).rank();
                prop_assert_eq!(added, theirs);
                let u = DMatrix::from_fn(n, basis.len() / n, |r, c| basis[c * n + r]);
                let ours = DMatrix::identity(n, n) - &u * u.transpose();
                // `Projector` goes through the eigenvectors of `A Aᵀ`, whose
                // error grows with the square of A's condition number
                let kept: Vec<f64> = sv.iter().copied().filter(|&x| x > settings.threshold).collect();
                let cond = kept.iter().copied().fold(0.0, f64::max)
                    / kept.iter().copied().fold(f64::INFINITY, f64::min);
                let tolerance = if kept.is_empty() { 1e-9 } else { 1e-9f64.max(1e-14 * cond * cond) };
                let err = (ours - p.matrix()).norm();
                prop_assert!(err < tolerance, "level {}: {} against {}", k, err, tolerance);
            }
        }
    }
}
