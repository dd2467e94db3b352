//! Joint velocities from recorded configurations, for noisy data: the
//! Savitzky–Golay differentiator ([`super::noise::Filter`], a local
//! parabola) of the joint angles. Joint angles are a vector space, so the
//! velocity of an actuated joint is the filter applied to its coordinate;
//! the free-flyer's velocity is not needed (the recogniser works on the
//! actuated joints, the free-flyer eliminated through the contacts).
//!
//! The filter is applied to the *increments* `(qⱼ₊₁ − qⱼ) / dt`: with
//! `Σ wᵢ = 0`, `Σᵢ wᵢ qₛ₊ᵢ = Σⱼ cⱼ (qₛ₊ⱼ₊₁ − qₛ₊ⱼ)` for `cⱼ = −Σ_{i≤j} wᵢ`,
//! so that the recogniser can project each increment with its own
//! sample's projector before smoothing ([`super::batch`]).
//!
//! Every sample gets a velocity: the centred window where it fits, and
//! near the edges the window of the same width shifted inside the
//! recording (the same local parabola, differentiated off its centre),
//! which is noisier; samples whose filter passes more than `max_gain`
//! times the centred one's noise are left out.

use nalgebra::DVector;

use super::noise::{Filter, DEGREE};

/// One sample's velocity as a weighted sum of increments.
#[derive(Debug, Clone, PartialEq)]
pub struct Output {
    /// The sample (index into the recording).
    pub sample: usize,
    /// The first increment summed.
    pub first: usize,
    /// The weights of increments `first, first + 1, …`.
    pub kernel: Vec<f64>,
    /// The filter's noise gain `Σw²` (per dt²).
    pub gain: f64,
}

/// The differentiator's weights on the increments of its window.
pub fn increment_weights(filter: &Filter) -> Vec<f64> {
    let mut acc = 0.0;
    filter.weights[..filter.weights.len() - 1]
        .iter()
        .map(|w| {
            acc -= w;
            acc
        })
        .collect()
}

/// The outputs of `n` samples differentiated with half-width `h`
/// (`n ≥ 2h + 1`): every sample whose filter's gain is at most `max_gain`
/// times the centred filter's, over the `n − 1` forward increments.
pub fn smoothing(n: usize, h: usize, max_gain: f64) -> Vec<Output> {
    let h = h.max(1);
    let width = 2 * h;
    assert!(n > width, "{n} samples for a window of {}", width + 1);
    let centred = Filter::centred(h);
    let centred_weights = increment_weights(&centred);
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let start = k.saturating_sub(h).min(n - 1 - width);
        let before = k - start;
        let (gain, kernel) = if before == h {
            (centred.gain, centred_weights.clone())
        } else {
            let f = Filter::savitzky_golay(DEGREE, before, width - before);
            (f.gain, increment_weights(&f))
        };
        if gain <= max_gain * centred.gain {
            out.push(Output {
                sample: k,
                first: start,
                kernel,
                gain,
            });
        }
    }
    out
}

/// Outputs for measured velocities: each sample's own, unsmoothed.
pub fn measured(n: usize) -> Vec<Output> {
    (0..n)
        .map(|k| Output {
            sample: k,
            first: k,
            kernel: vec![1.0],
            gain: 1.0,
        })
        .collect()
}

/// The increments `(qⱼ₊₁ − qⱼ) / dt` of coordinates `first..`.
pub fn increments(q: &[Vec<f64>], first: usize, dt: f64) -> Vec<DVector<f64>> {
    q.windows(2)
        .map(|w| {
            DVector::from_iterator(
                w[0].len() - first,
                w[1][first..]
                    .iter()
                    .zip(&w[0][first..])
                    .map(|(b, a)| (b - a) / dt),
            )
        })
        .collect()
}

/// Velocities of the outputs: `Σⱼ cⱼ uⱼ` over the increments `u`.
pub fn velocities(outputs: &[Output], u: &[DVector<f64>]) -> Vec<DVector<f64>> {
    outputs
        .iter()
        .map(|o| {
            let mut v = DVector::zeros(u.first().map_or(0, |x| x.len()));
            for (c, j) in o.kernel.iter().zip(o.first..) {
                v.axpy(*c, &u[j], 1.0);
            }
            v
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parabolic_motions_are_differentiated_exactly_up_to_the_edges() {
        let dt = 0.01;
        let q: Vec<Vec<f64>> = (0..40)
            .map(|k| {
                let t = k as f64 * dt;
                vec![9.0, 1.0 + 0.5 * t - 2.0 * t * t, -t]
            })
            .collect();
        let outputs = smoothing(40, 6, f64::INFINITY);
        let v = velocities(&outputs, &increments(&q, 1, dt));
        assert_eq!(v.len(), 40);
        for (o, vk) in outputs.iter().zip(&v) {
            let t = o.sample as f64 * dt;
            assert!((vk[0] - (0.5 - 4.0 * t)).abs() < 1e-9, "{}", o.sample);
            assert!((vk[1] + 1.0).abs() < 1e-9);
        }
        // the edges are noisier than the centre, and can be left out
        assert!(outputs[0].gain > outputs[20].gain && outputs[39].gain > outputs[20].gain);
        assert_eq!(outputs[6].gain, outputs[20].gain);
        let kept = smoothing(40, 6, 4.0);
        assert!(kept.len() < 40 && kept.len() > 28);
    }
}
