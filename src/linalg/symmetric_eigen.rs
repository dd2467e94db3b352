//! Eigen-decomposition of the small symmetric matrices of the projector
//! chain (`A Aᵀ` of one task's projected rows, at most 6 × 6) by cyclic
//! Jacobi rotations, on fixed-size stack arrays (no allocation).

/// Largest task dimension (three linear coordinates and an orientation).
pub const MAX_DIM: usize = 6;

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

#[cfg(test)]
mod tests {
    use super::*;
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
    }
}
