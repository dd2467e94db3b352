//! One-dimensional bounded minimisation: a uniform grid, then golden-section
//! search on the bracket around the best grid point. The grid guards against
//! the local minima of non-convex scores (the rate of an exponential fit, the
//! depth of a gaze point); the golden section refines within one grid step.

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

#[cfg(test)]
mod tests {
    use super::*;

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
