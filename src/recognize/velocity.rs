//! Joint velocities from recorded configurations: the Lie-group difference
//! of successive samples, smoothed by a Savitzky–Golay differentiator
//! (local quadratic fit) for noisy data; `half_width` samples are trimmed at
//! each edge.

use crate::model::{difference, Model, ModelError};

/// Savitzky–Golay first-derivative weights for a centred window of
/// `2h + 1` samples, quadratic fit (equal to the linear fit's): `w_k = k / Σ k²`.
pub fn savitzky_golay_weights(h: usize) -> Vec<f64> {
    let h = h as i64;
    let s: f64 = (-h..=h).map(|k| (k * k) as f64).sum();
    (-h..=h).map(|k| k as f64 / s).collect()
}

/// Velocities (nv each) at samples `h..N−h` of `q`, for sample period `dt`.
///
/// Joint rates (a vector space): `v_j = Σ_k w_k q_{j+k} / dt`, the
/// Savitzky–Golay derivative. Free-flyer velocity (SE(3)): the Lie-group
/// difference of the two samples around `j`, `(q_{j+1} ⊖ q_{j−1}) / 2dt`.
pub fn differentiate(
    model: &Model,
    q: &[Vec<f64>],
    dt: f64,
    h: usize,
) -> Result<Vec<Vec<f64>>, ModelError> {
    let h = h.max(1);
    let w = savitzky_golay_weights(h);
    let n = q.len();
    let free_flyer = model.has_free_flyer();
    let (first_q, first_v) = if free_flyer { (7, 6) } else { (0, 0) };
    let mut out = Vec::with_capacity(n.saturating_sub(2 * h));
    let mut d = vec![0.0; model.nv];
    for j in h..n.saturating_sub(h) {
        let mut v = vec![0.0; model.nv];
        if free_flyer {
            difference(model, &q[j - 1], &q[j + 1], &mut d)?;
            for i in 0..6 {
                v[i] = d[i] / (2.0 * dt);
            }
        }
        for (k, wk) in w.iter().enumerate() {
            if *wk == 0.0 {
                continue;
            }
            let qk = &q[j + k - h][first_q..];
            for (vi, x) in v[first_v..].iter_mut().zip(qk) {
                *vi += wk * x / dt;
            }
        }
        out.push(v);
    }
    Ok(out)
}

/// Noise standard deviation of joint angles estimated from second
/// differences (robust: median absolute deviation), `σ = 1.4826 MAD / √6`.
pub fn estimate_noise(q: &[Vec<f64>], first: usize) -> f64 {
    let mut d2: Vec<f64> = Vec::new();
    for w in q.windows(3) {
        let (a, b, c) = (&w[0][first..], &w[1][first..], &w[2][first..]);
        d2.extend(
            a.iter()
                .zip(b)
                .zip(c)
                .map(|((x, y), z)| (z - 2.0 * y + x).abs()),
        );
    }
    if d2.is_empty() {
        return 0.0;
    }
    let mid = d2.len() / 2;
    d2.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
    1.4826 * d2[mid] / 6f64.sqrt()
}
