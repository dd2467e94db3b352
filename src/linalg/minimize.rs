//! Bounded minimisation. In one dimension: a uniform grid, then
//! golden-section search on the bracket around the best grid point. The
//! grid guards against the local minima of non-convex scores (the rate of
//! an exponential fit, the depth of a gaze point); the golden section
//! refines within one grid step. In a few dimensions: Nelder and Mead's
//! simplex from a start the caller found (a gaze point's three
//! coordinates, whose score's valley is narrow and curved).

/// `(√5 − 1) / 2`.
const GOLDEN: f64 = 0.618_033_988_749_894_9;

/// Minimises `f` on `[lo, hi]`: `grid + 1` evenly spaced points, then at most
/// `iterations` golden-section steps on `[best − step, best + step]` (clamped
/// to the interval), stopping once the bracket is narrower than `tol`.
/// Returns `(x, f(x))`, the best point seen.
pub fn grid_golden(
    mut f: impl FnMut(f64) -> f64,
    lo: f64,
    hi: f64,
    grid: usize,
    iterations: usize,
    tol: f64,
) -> (f64, f64) {
    let grid = grid.max(1);
    let step = (hi - lo) / grid as f64;
    let mut best = (lo, f(lo));
    for k in 1..=grid {
        let x = lo + step * k as f64;
        let v = f(x);
        if v < best.1 {
            best = (x, v);
        }
    }
    let (mut a, mut b) = ((best.0 - step).max(lo), (best.0 + step).min(hi));
    let mut x1 = b - GOLDEN * (b - a);
    let mut x2 = a + GOLDEN * (b - a);
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..iterations {
        if b - a < tol {
            break;
        }
        if f1 < f2 {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - GOLDEN * (b - a);
            f1 = f(x1);
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + GOLDEN * (b - a);
            f2 = f(x2);
        }
    }
    for (x, v) in [(x1, f1), (x2, f2)] {
        if v < best.1 {
            best = (x, v);
        }
    }
    best
}

/// Minimises `f` over `N` coordinates by Nelder and Mead's simplex (the
/// standard coefficients: reflection 1, expansion 2, contraction ½,
/// shrink ½), from `start` with a first simplex of one `scale` step along
/// each coordinate, for at most `evaluations` evaluations or until the
/// simplex's values differ by less than `tol`. Returns the best point seen
/// and its value.
pub fn nelder_mead<const N: usize>(
    mut f: impl FnMut(&[f64; N]) -> f64,
    start: [f64; N],
    scale: [f64; N],
    evaluations: usize,
    tol: f64,
) -> ([f64; N], f64) {
    let mut simplex: Vec<([f64; N], f64)> = Vec::with_capacity(N + 1);
    simplex.push((start, f(&start)));
    for i in 0..N {
        let mut x = start;
        x[i] += scale[i];
        simplex.push((x, f(&x)));
    }
    let mut used = N + 1;
    let along = |a: &[f64; N], b: &[f64; N], t: f64| -> [f64; N] {
        std::array::from_fn(|i| a[i] + t * (b[i] - a[i]))
    };
    while used < evaluations {
        simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
        if (simplex[N].1 - simplex[0].1).abs() <= tol {
            break;
        }
        let centroid: [f64; N] =
            std::array::from_fn(|i| simplex[..N].iter().map(|p| p.0[i]).sum::<f64>() / N as f64);
        let worst = simplex[N];
        let reflected = along(&centroid, &worst.0, -1.0);
        let fr = f(&reflected);
        used += 1;
        if fr < simplex[0].1 {
            let expanded = along(&centroid, &worst.0, -2.0);
            let fe = f(&expanded);
            used += 1;
            simplex[N] = if fe < fr {
                (expanded, fe)
            } else {
                (reflected, fr)
            };
        } else if fr < simplex[N - 1].1 {
            simplex[N] = (reflected, fr);
        } else {
            let (towards, fw) = if fr < worst.1 { (reflected, fr) } else { worst };
            let contracted = along(&centroid, &towards, 0.5);
            let fc = f(&contracted);
            used += 1;
            if fc < fw {
                simplex[N] = (contracted, fc);
            } else {
                let best = simplex[0].0;
                for p in simplex.iter_mut().skip(1) {
                    p.0 = along(&best, &p.0, 0.5);
                    p.1 = f(&p.0);
                }
                used += N;
            }
        }
    }
    simplex
        .into_iter()
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .expect("N + 1 points")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_simplex_follows_a_curved_valley() {
        // Rosenbrock's function: minimum 0 at (1, 1), at the end of a
        // narrow parabolic valley
        let f = |x: &[f64; 2]| (1.0 - x[0]).powi(2) + 100.0 * (x[1] - x[0] * x[0]).powi(2);
        let (x, v) = nelder_mead(f, [-1.2, 1.0], [0.1, 0.1], 2000, 1e-14);
        assert!(v < 1e-8, "{v} at {x:?}");
        assert!(
            (x[0] - 1.0).abs() < 1e-3 && (x[1] - 1.0).abs() < 1e-3,
            "{x:?}"
        );
    }

    #[test]
    fn finds_the_minimum_of_a_parabola() {
        let (x, v) = grid_golden(|x| (x - 0.3) * (x - 0.3) + 1.0, -2.0, 5.0, 8, 60, 1e-10);
        assert!((x - 0.3).abs() < 1e-6, "{x}");
        assert!((v - 1.0).abs() < 1e-12);
    }

    #[test]
    fn the_grid_picks_the_deeper_of_two_minima() {
        // minima near −1 (depth 0.5) and 2 (depth 0): the grid sees both
        let f = |x: f64| ((x + 1.0).powi(2) + 0.5).min((x - 2.0).powi(2));
        let (x, _) = grid_golden(f, -3.0, 3.0, 12, 60, 1e-10);
        assert!((x - 2.0).abs() < 1e-6, "{x}");
    }

    #[test]
    fn a_minimum_at_the_bound_is_kept() {
        let (x, _) = grid_golden(|x| x, 1.0, 2.0, 4, 40, 1e-12);
        assert_eq!(x, 1.0);
    }
}
