//! The prioritised stack-of-tasks law, paper eq. (3):
//! `q̇ᵢ = q̇ᵢ₋₁ + (Jᵢ Pᵢ₋₁ᴬ)⁺ (ė*ᵢ − Jᵢ q̇ᵢ₋₁)`, `q̇₀ = 0`, with the augmented
//! null-space projector `Pᵢᴬ = Pᵢ₋₁ᴬ − (Jᵢ Pᵢ₋₁ᴬ)⁺ (Jᵢ Pᵢ₋₁ᴬ)`, `P₀ᴬ = I`
//! over the actuated joints (the contact already eliminated the free-flyer).

use nalgebra::{DMatrix, DVector};

use crate::linalg::{pseudo_inverse, PinvSettings};

/// One level of the stack at one instant: the task's Jacobian over the
/// actuated joints and its desired rate.
#[derive(Debug, Clone)]
pub struct Level<'a> {
    /// Task Jacobian `Jᵢ` (mᵢ × n).
    pub jacobian: &'a DMatrix<f64>,
    /// Desired rate `ė*ᵢ` (mᵢ).
    pub desired: &'a [f64],
}

/// What the law achieved for one level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LevelReport {
    /// Rank of `Jᵢ Pᵢ₋₁ᴬ` kept by the threshold (< mᵢ: the task is in conflict).
    pub rank: usize,
    /// `‖Jᵢ q̇ − ė*ᵢ‖` with the final `q̇`.
    pub residual: f64,
    /// Scale for the residual: `‖ė*ᵢ‖ + ‖Jᵢ‖_F ‖q̇‖`.
    pub scale: f64,
}

/// Solves eq. (3) for the levels in priority order (highest first); writes
/// `q̇` (n) and returns one report per level.
pub fn solve_stack(
    levels: &[Level<'_>],
    n: usize,
    settings: PinvSettings,
    qdot: &mut DVector<f64>,
) -> Vec<LevelReport> {
    let mut p = DMatrix::<f64>::identity(n, n);
    qdot.fill(0.0);
    let mut ranks = Vec::with_capacity(levels.len());
    for level in levels {
        let j = level.jacobian;
        let m = j.nrows();
        let a = j * &p;
        let mut ainv = DMatrix::zeros(n, m);
        let rank = pseudo_inverse(&a, settings, &mut ainv);
        let err = DVector::from_column_slice(level.desired) - j * &*qdot;
        *qdot += &ainv * err;
        p -= &ainv * &a;
        ranks.push(rank);
    }
    levels
        .iter()
        .zip(ranks)
        .map(|(level, rank)| {
            let achieved = level.jacobian * &*qdot;
            let desired = DVector::from_column_slice(level.desired);
            LevelReport {
                rank,
                residual: (achieved - &desired).norm(),
                scale: desired.norm() + level.jacobian.norm() * qdot.norm(),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use nalgebra::{DMatrix, DVector};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::StandardNormal;

    use super::*;

    const N: usize = 12;
    const TRIALS: usize = 200;

    fn gaussian(rng: &mut ChaCha8Rng, m: usize, n: usize) -> DMatrix<f64> {
        DMatrix::from_fn(m, n, |_, _| rng.sample(StandardNormal))
    }

    /// Random level sizes: three, each in `1..=max`, with the total in `total`.
    fn dims(
        rng: &mut ChaCha8Rng,
        max: usize,
        total: std::ops::RangeInclusive<usize>,
    ) -> Vec<usize> {
        loop {
            let d: Vec<usize> = (0..3).map(|_| rng.random_range(1..=max)).collect();
            if total.contains(&d.iter().sum()) {
                return d;
            }
        }
    }

    /// The rows of `js` stacked.
    fn stacked(js: &[DMatrix<f64>]) -> DMatrix<f64> {
        let rows = js.iter().map(|j| j.nrows()).sum();
        let mut a = DMatrix::zeros(rows, N);
        let mut r = 0;
        for j in js {
            a.rows_mut(r, j.nrows()).copy_from(j);
            r += j.nrows();
        }
        a
    }

    /// Orthogonal projector onto the null space of `a`, from nalgebra's SVD
    /// (independent of this module's pseudo-inverse).
    fn null_projector(a: &DMatrix<f64>) -> DMatrix<f64> {
        let mut p = DMatrix::identity(N, N);
        if a.nrows() == 0 {
            return p;
        }
        let svd = a.clone().svd(false, true);
        let vt = svd.v_t.expect("v_t requested");
        let smax = svd.singular_values.max();
        for (k, s) in svd.singular_values.iter().enumerate() {
            if *s > 1e-9 * smax {
                let v = vt.row(k).transpose();
                p -= &v * v.transpose();
            }
        }
        p
    }

    struct Stack {
        js: Vec<DMatrix<f64>>,
        es: Vec<Vec<f64>>,
    }

    impl Stack {
        fn random(rng: &mut ChaCha8Rng, dims: &[usize]) -> Stack {
            Stack {
                js: dims.iter().map(|&m| gaussian(rng, m, N)).collect(),
                es: dims
                    .iter()
                    .map(|&m| (0..m).map(|_| rng.sample(StandardNormal)).collect())
                    .collect(),
            }
        }

        /// `solve_stack` on the first `k` levels.
        fn solve(&self, k: usize) -> (DVector<f64>, Vec<LevelReport>) {
            let levels: Vec<Level<'_>> = self.js[..k]
                .iter()
                .zip(&self.es[..k])
                .map(|(j, e)| Level {
                    jacobian: j,
                    desired: e,
                })
                .collect();
            let mut qdot = DVector::from_element(N, f64::NAN);
            let reports = solve_stack(&levels, N, PinvSettings::default(), &mut qdot);
            assert_eq!(reports.len(), k);
            (qdot, reports)
        }

        /// `‖Jᵢ q̇ − ė*ᵢ‖ / (‖ė*ᵢ‖ + ‖Jᵢ‖ ‖q̇‖)`, recomputed.
        fn relative_residual(&self, i: usize, qdot: &DVector<f64>) -> f64 {
            let e = DVector::from_column_slice(&self.es[i]);
            (&self.js[i] * qdot - &e).norm() / (e.norm() + self.js[i].norm() * qdot.norm())
        }
    }

    #[test]
    fn every_level_is_exact_when_the_total_rank_fits() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut worst = 0.0f64;
        for trial in 0..TRIALS {
            let d = dims(&mut rng, 6, 3..=N);
            let s = Stack::random(&mut rng, &d);
            let (qdot, reports) = s.solve(3);
            for (i, r) in reports.iter().enumerate() {
                assert_eq!(r.rank, d[i], "trial {trial} {d:?}: level {i} rank");
                let rel = s.relative_residual(i, &qdot);
                worst = worst.max(rel);
                assert!(
                    rel <= 1e-10,
                    "trial {trial} {d:?}: level {i} residual {rel:.3e}"
                );
                assert!(
                    r.residual <= 1e-10 * r.scale,
                    "trial {trial} {d:?}: level {i} reports residual {:.3e}, scale {:.3e}",
                    r.residual,
                    r.scale
                );
                assert!((r.residual / r.scale - rel).abs() <= 1e-12);
            }
            // All levels feasible: the prioritised solution is the minimum-norm
            // solution of the stacked system, i.e. (being exact) it lies in the
            // row space of the stacked Jacobians.
            let off = null_projector(&stacked(&s.js)) * &qdot;
            assert!(
                off.norm() <= 1e-10 * qdot.norm(),
                "trial {trial} {d:?}: not the minimum-norm solution ({:.3e} of q̇ in the stacked null space)",
                off.norm() / qdot.norm()
            );
        }
        eprintln!("worst relative residual over {TRIALS} feasible stacks: {worst:.2e}");
    }

    #[test]
    fn the_top_priority_stays_exact_when_levels_conflict() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for trial in 0..TRIALS {
            let d = dims(&mut rng, N, N + 1..=3 * N);
            let s = Stack::random(&mut rng, &d);
            let (qdot, reports) = s.solve(3);
            let rel = s.relative_residual(0, &qdot);
            assert!(
                rel <= 1e-10,
                "trial {trial} {d:?}: top level residual {rel:.3e}"
            );
            assert!(reports[0].residual <= 1e-10 * reports[0].scale);
            // Each level keeps what the higher ones leave: exact while the
            // rows fit, then a least-squares fit in the remaining freedom,
            // then nothing.
            let mut used = 0;
            for i in 0..3 {
                let free = N - used;
                assert_eq!(
                    reports[i].rank,
                    d[i].min(free),
                    "trial {trial} {d:?}: level {i} rank"
                );
                if d[i] <= free {
                    let rel = s.relative_residual(i, &qdot);
                    assert!(
                        rel <= 1e-10,
                        "trial {trial} {d:?}: level {i} residual {rel:.3e}"
                    );
                } else if free > 0 {
                    // normal equations of min ‖Jᵢ (q̇ + N z) − ė*ᵢ‖ over z: (Jᵢ N)ᵀ r = 0
                    let nproj = null_projector(&stacked(&s.js[..i]));
                    let r = &s.js[i] * &qdot - DVector::from_column_slice(&s.es[i]);
                    let g = (&s.js[i] * &nproj).transpose() * &r;
                    assert!(
                        g.norm() <= 1e-9 * s.js[i].norm() * r.norm(),
                        "trial {trial} {d:?}: level {i} is not a least-squares fit in the null space of the levels above: gradient {:.3e}",
                        g.norm()
                    );
                }
                used = (used + d[i]).min(N);
            }
            assert_eq!(used, N);
        }
    }

    #[test]
    fn augmented_projector_identities() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let settings = PinvSettings::default();
        for trial in 0..TRIALS {
            let d = if trial % 2 == 0 {
                dims(&mut rng, 6, 3..=N)
            } else {
                dims(&mut rng, N, N + 1..=3 * N)
            };
            let s = Stack::random(&mut rng, &d);
            let mut p = DMatrix::<f64>::identity(N, N);
            let mut rank = 0;
            let (mut previous, _) = s.solve(0);
            assert_eq!(previous, DVector::zeros(N));
            for i in 0..3 {
                // Pᵢ = Pᵢ₋₁ − (Jᵢ Pᵢ₋₁)⁺ (Jᵢ Pᵢ₋₁), as in solve_stack
                let a = &s.js[i] * &p;
                let mut ainv = DMatrix::zeros(N, d[i]);
                let r = pseudo_inverse(&a, settings, &mut ainv);
                // (Jᵢ Pᵢ₋₁)⁺ maps into the freedom the levels above leave
                for k in 0..i {
                    let x = &s.js[k] * &ainv;
                    assert!(
                        x.norm() <= 1e-10 * s.js[k].norm() * ainv.norm().max(1.0),
                        "trial {trial}: J_{k} (J_{i} P)^+ = {:.3e}",
                        x.norm()
                    );
                }
                p -= &ainv * &a;
                rank += r;
                let what = format!("trial {trial} {d:?}: P_{i}");
                assert!((&p - p.transpose()).norm() <= 1e-10, "{what} not symmetric");
                assert!((&p * &p - &p).norm() <= 1e-10, "{what} not idempotent");
                assert!(
                    (p.trace() - (N - rank) as f64).abs() <= 1e-9,
                    "{what}: trace {} but n − rank = {}",
                    p.trace(),
                    N - rank
                );
                for k in 0..=i {
                    let jp = &s.js[k] * &p;
                    assert!(
                        jp.norm() <= 1e-10 * s.js[k].norm(),
                        "{what}: |J_{k} P| = {:.3e}",
                        jp.norm()
                    );
                }
                let exact = null_projector(&stacked(&s.js[..=i]));
                assert!(
                    (&p - &exact).norm() <= 1e-9,
                    "{what} is not the projector onto the null space of J_0..J_{i}: {:.3e}",
                    (&p - &exact).norm()
                );
                // adding level i moves q̇ only within the freedom of the levels above
                let (qdot, reports) = s.solve(i + 1);
                assert_eq!(reports[i].rank, r, "{what}: reported rank");
                let delta = &qdot - &previous;
                let above = if i == 0 {
                    DMatrix::identity(N, N)
                } else {
                    null_projector(&stacked(&s.js[..i]))
                };
                assert!(
                    (&above * &delta - &delta).norm() <= 1e-9 * delta.norm().max(1.0),
                    "{what}: level {i} disturbs the levels above"
                );
                previous = qdot;
            }
            if d.iter().sum::<usize>() >= N {
                assert!(
                    p.norm() <= 1e-9,
                    "trial {trial} {d:?}: no freedom should be left"
                );
            }
        }
    }
}
