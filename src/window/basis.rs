//! The per-sample projector chain of eq. (4), `Pᴬ ← Pᴬ − (Jᵢ Pᴬ)⁺ (Jᵢ Pᴬ)`,
//! kept as an orthonormal basis `U` of the selected rows (`Pᴬ = I − U Uᵀ`)
//! on flat slices, without allocating once the buffers have grown: the
//! streaming form of [`crate::recognize::projector::Projector::add`], with
//! the same absolute singular-value threshold.
//!
//! Layouts: a task's rows are row-major (`m × n`, one contiguous row per
//! task coordinate); the basis is direction-major (`rank × n`).

/// Largest task dimension (three linear coordinates and an orientation).
pub const MAX_DIM: usize = 6;

/// `a · b`, four independent partial sums (the additions pipeline and
/// vectorise; a single running sum would wait on each one).
#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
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

#[inline]
pub(crate) fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

/// Eigen-decomposition of a symmetric `m × m` matrix (`m ≤ MAX_DIM`) by
/// cyclic Jacobi rotations. `a` (row-major, the first `m²` entries) is
/// overwritten; eigenvalues go to `values`, eigenvectors to the columns of
/// `vectors` (row-major: `vectors[i·m + k]` is component `i` of vector `k`).
pub fn symmetric_eigen(
    a: &mut [f64; MAX_DIM * MAX_DIM],
    m: usize,
    values: &mut [f64; MAX_DIM],
    vectors: &mut [f64; MAX_DIM * MAX_DIM],
) {
    assert!(m <= MAX_DIM, "task dimension {m} > {MAX_DIM}");
    for i in 0..m {
        for j in 0..m {
            vectors[i * m + j] = if i == j { 1.0 } else { 0.0 };
        }
    }
    for _sweep in 0..60 {
        let (mut off, mut diag) = (0.0, 0.0);
        for i in 0..m {
            diag += a[i * m + i] * a[i * m + i];
            for j in i + 1..m {
                off += a[i * m + j] * a[i * m + j];
            }
        }
        if off <= 1e-32 * diag || off == 0.0 {
            break;
        }
        for p in 0..m {
            for q in p + 1..m {
                let apq = a[p * m + q];
                if apq == 0.0 {
                    continue;
                }
                let theta = (a[q * m + q] - a[p * m + p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..m {
                    let (akp, akq) = (a[k * m + p], a[k * m + q]);
                    a[k * m + p] = c * akp - s * akq;
                    a[k * m + q] = s * akp + c * akq;
                }
                for k in 0..m {
                    let (apk, aqk) = (a[p * m + k], a[q * m + k]);
                    a[p * m + k] = c * apk - s * aqk;
                    a[q * m + k] = s * apk + c * aqk;
                }
                for k in 0..m {
                    let (vkp, vkq) = (vectors[k * m + p], vectors[k * m + q]);
                    vectors[k * m + p] = c * vkp - s * vkq;
                    vectors[k * m + q] = s * vkp + c * vkq;
                }
            }
        }
    }
    for (i, v) in values.iter_mut().enumerate().take(m) {
        *v = a[i * m + i];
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
    use crate::recognize::projector::Projector;
    use crate::sot::PinvSettings;
    use nalgebra::DMatrix;
    use proptest::prelude::*;

    proptest! {
        /// Jacobi against nalgebra's symmetric eigen-decomposition: the same
        /// spectrum, and `A v = λ v` for every pair.
        #[test]
        fn eigen_matches_nalgebra(m in 1usize..=6, seed in proptest::collection::vec(-1.0f64..1.0, 36)) {
            let b = DMatrix::from_fn(m, m, |i, j| seed[i * 6 + j]);
            let s = &b * b.transpose();
            let mut a = [0.0; 36];
            for i in 0..m { for j in 0..m { a[i * m + j] = s[(i, j)]; } }
            let (mut values, mut vectors) = ([0.0; 6], [0.0; 36]);
            symmetric_eigen(&mut a, m, &mut values, &mut vectors);
            let mut ours: Vec<f64> = values[..m].to_vec();
            let mut theirs: Vec<f64> = s.clone().symmetric_eigen().eigenvalues.iter().copied().collect();
            ours.sort_by(f64::total_cmp);
            theirs.sort_by(f64::total_cmp);
            let scale = 1.0 + s.norm();
            for (x, y) in ours.iter().zip(&theirs) {
                prop_assert!((x - y).abs() <= 1e-12 * scale, "{x} vs {y}");
            }
            for k in 0..m {
                let v = nalgebra::DVector::from_fn(m, |i, _| vectors[i * m + k]);
                prop_assert!((v.norm() - 1.0).abs() < 1e-12);
                prop_assert!((&s * &v - &v * values[k]).norm() <= 1e-12 * scale);
            }
        }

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
                let added = add_rows(&mut basis, n, &rows, settings.threshold, &mut scratch);
                let theirs = p.add(&j, settings).rank();
                prop_assert_eq!(added, theirs);
                let u = DMatrix::from_fn(n, basis.len() / n, |r, c| basis[c * n + r]);
                let ours = DMatrix::identity(n, n) - &u * u.transpose();
                prop_assert!((ours - p.matrix()).norm() < 1e-9);
            }
        }
    }
}
