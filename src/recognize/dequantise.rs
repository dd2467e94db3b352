//! Encoder quantisation undone, causally, before anything is
//! differentiated or fitted (both recognisers).
//!
//! A quantised joint that moves slowly reads as a staircase: it stands
//! still between steps and jumps by its quantum δ. Differentiated, the
//! staircase gives zero velocity between steps and a spike at each, an
//! error as large as the motion itself and correlated over the filter's
//! width: on `seq_reach_release` at 12 bits, while the hands move, 1.3–3
//! times the energy of white noise of variance `δ²/12` (smoothing
//! half-width 4 to 10), concentrated in the directions the motion takes,
//! where the selection's noise model expects white noise. The jumps
//! themselves are exact, though: between the two samples of a step the
//! angle crossed the boundary halfway between the two levels. The
//! dequantiser places the angle on the line through the last two
//! boundaries crossed (the encoder's *edge timing*; a boundary crossed
//! back and forth, a noisy angle near it, counts at its latest crossing),
//! extrapolated past the last one and kept within the current level's cell
//! (`±δ/2`, where the angle is known to be). It uses no sample after the
//! one it corrects, so the stream does it as each sample arrives and the
//! batch gives the same values. Over the whole of `seq_reach_release` it
//! takes the velocity error from 0.91 to 0.20 times that white noise's
//! energy at 12 bits, from 0.84 to 0.37 at 14 bits; the noise model keeps
//! the encoder's `δ²/12` ([`super::noise::with_quantisation`]), an upper
//! bound from then on. Under noise that dithers the encoder
//! ([`super::noise::dithered`]) it would make things worse (1.3 times at 12
//! bits and 1 mrad), and it is not done.
//!
//! A joint counts as quantised once [`Quantisation::quantum`] finds its
//! lattice; until then, and for any other joint, the angle is left as it
//! was measured.

use std::collections::VecDeque;

use super::noise::{dithered, third_differences, Quantisation};

/// Per joint: the level last measured and the last two crossings.
#[derive(Debug, Clone, Copy, Default)]
struct Joint {
    level: f64,
    /// `(time, angle)` of the crossings, oldest first.
    crossings: [(f64, f64); 2],
    count: u8,
}

/// A step smaller than this (rad) is no step (rounding of the recording).
const STILL: f64 = 1e-12;

/// Measured samples kept: the four of a third difference.
const HISTORY: usize = 4;

/// The causal dequantiser of a sequence of joint-angle vectors.
#[derive(Debug, Clone, Default)]
pub struct Dequantiser {
    quantisation: Quantisation,
    /// The quanta are given ([`Dequantiser::knowing`]), not learnt.
    known: bool,
    joints: Vec<Joint>,
    /// The newest measured samples (oldest first), as they came.
    measured: VecDeque<Vec<f64>>,
    last_t: Option<f64>,
}

impl Dequantiser {
    /// A dequantiser that takes the quanta of `quantisation` (found over a
    /// whole recording) from the first sample on, instead of learning them.
    pub fn knowing(quantisation: Quantisation) -> Self {
        Self {
            quantisation,
            known: true,
            ..Self::default()
        }
    }

    /// Takes the joint angles `q` measured at `t` (s, increasing) and
    /// replaces, in place, those of quantised joints by their estimate;
    /// `noise`: the joint-angle noise of the third differences (rad), asked
    /// for once a joint shows a quantum. A joint whose encoder that noise
    /// dithers ([`dithered`]) is left as measured: its rounding is white,
    /// and its crossings' timing is the noise's.
    pub fn push(&mut self, t: f64, q: &mut [f64], noise: impl FnOnce() -> f64) {
        let mut noise = Some(noise);
        let mut sigma = None;
        let mut m = if self.measured.len() == HISTORY {
            self.measured.pop_front().expect("full")
        } else {
            Vec::new()
        };
        m.clear();
        m.extend_from_slice(q);
        if let Some(prev) = self.measured.back().filter(|_| !self.known) {
            self.quantisation.observe(prev, &m);
        }
        if self.joints.len() != q.len() || self.last_t.is_none() {
            self.joints = m
                .iter()
                .map(|&level| Joint {
                    level,
                    ..Joint::default()
                })
                .collect();
        } else if let Some(prev_t) = self.last_t {
            for (j, (joint, x)) in self.joints.iter_mut().zip(q.iter_mut()).enumerate() {
                let measured = *x;
                if (measured - joint.level).abs() > STILL {
                    // the angle crossed the boundary between the levels
                    // between the two samples; crossed back and forth (a
                    // noisy angle near a boundary), the boundary's
                    // crossing is the latest
                    let crossing = (0.5 * (prev_t + t), 0.5 * (joint.level + measured));
                    if joint.count > 0 && (crossing.1 - joint.crossings[1].1).abs() <= STILL {
                        joint.crossings[1].0 = crossing.0;
                    } else {
                        joint.crossings = [joint.crossings[1], crossing];
                        joint.count = (joint.count + 1).min(2);
                    }
                    joint.level = measured;
                }
                let Some(quantum) = self.quantisation.quantum(j) else {
                    continue;
                };
                let sigma = *sigma.get_or_insert_with(|| noise.take().map_or(0.0, |f| f()));
                if dithered(quantum, sigma) {
                    continue;
                }
                if joint.count == 0 {
                    continue;
                }
                let [(t0, v0), (t1, v1)] = joint.crossings;
                let slope = if joint.count == 2 && t1 > t0 {
                    (v1 - v0) / (t1 - t0)
                } else {
                    0.0
                };
                let half = 0.5 * quantum;
                *x = (v1 + slope * (t - t1)).clamp(measured - half, measured + half);
            }
        }
        self.measured.push_back(m);
        self.last_t = Some(t);
    }

    /// The quantisation found so far.
    pub fn quantisation(&self) -> &Quantisation {
        &self.quantisation
    }

    /// The third difference of the newest four samples as measured
    /// (`q₃ − 3q₂ + 3q₁ − q₀`), into `out`; `false` with fewer samples.
    pub fn third_difference(&self, out: &mut Vec<f64>) -> bool {
        out.clear();
        if self.measured.len() < HISTORY {
            return false;
        }
        let m = &self.measured;
        out.extend(third_differences([&m[0], &m[1], &m[2], &m[3]]));
        true
    }

    /// Forgets everything (a new session) but quanta given.
    pub fn clear(&mut self) {
        if !self.known {
            self.quantisation.clear();
        }
        self.joints.clear();
        self.measured.clear();
        self.last_t = None;
    }
}

/// The joint angles of a trajectory (columns `first..` of each
/// configuration) dequantised from its first sample with the quanta and
/// the noise its whole length shows (`quantisation`, `noise`), the rest as
/// the stream does them.
pub fn dequantised(
    times: &[f64],
    q: &[Vec<f64>],
    first: usize,
    quantisation: &Quantisation,
    noise: f64,
) -> Vec<Vec<f64>> {
    let mut d = Dequantiser::knowing(quantisation.clone());
    q.iter()
        .zip(times)
        .map(|(x, &t)| {
            let mut x = x.clone();
            d.push(t, &mut x[first..], || noise);
            x
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `f` sampled every `dt` and rounded to a lattice of `quantum`.
    fn quantised(f: impl Fn(f64) -> f64, quantum: f64, n: usize, dt: f64) -> (Vec<f64>, Vec<f64>) {
        let times: Vec<f64> = (0..n).map(|i| i as f64 * dt).collect();
        let q = times
            .iter()
            .map(|&t| (f(t) / quantum).round() * quantum)
            .collect();
        (times, q)
    }

    fn run(times: &[f64], q: &[f64]) -> Vec<f64> {
        let mut d = Dequantiser::default();
        times
            .iter()
            .zip(q)
            .map(|(&t, &x)| {
                let mut v = [x];
                d.push(t, &mut v, || 0.0);
                v[0]
            })
            .collect()
    }

    #[test]
    fn a_slow_staircase_is_put_back_on_its_ramp() {
        let quantum = std::f64::consts::TAU / 4096.0;
        let dt = 0.005;
        // a joint approaching its target at 2/s from 0.1 rad away, then still
        let f = |t: f64| 0.3 - 0.1 * (-2.0 * t).exp();
        let (times, q) = quantised(f, quantum, 800, dt);
        let d = run(&times, &q);
        // once the lattice is known (20 steps and 20 still samples), the
        // dequantised angle is nearer the truth than the encoder's reading
        let start = 400;
        let err = |x: &[f64]| -> f64 {
            x[start..]
                .iter()
                .zip(&times[start..])
                .map(|(x, &t)| (x - f(t)).powi(2))
                .sum::<f64>()
        };
        let velocity_error = |x: &[f64]| -> f64 {
            (start..x.len() - 1)
                .map(|i| ((x[i + 1] - x[i]) - (f(times[i + 1]) - f(times[i]))).powi(2))
                .sum::<f64>()
        };
        assert!(err(&d) < 0.5 * err(&q), "{} vs {}", err(&d), err(&q));
        assert!(
            velocity_error(&d) < 0.2 * velocity_error(&q),
            "{} vs {}",
            velocity_error(&d),
            velocity_error(&q)
        );
        // and never leaves the cell the encoder reports
        for (x, y) in d.iter().zip(&q) {
            assert!((x - y).abs() <= 0.5 * quantum + 1e-15);
        }
    }

    #[test]
    fn an_encoder_the_noise_dithers_is_left_as_measured() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let quantum = std::f64::consts::TAU / 4096.0;
        let (noise, dt) = (1e-3, 0.005);
        let mut rng = rand::rngs::StdRng::seed_from_u64(5);
        let normal = Normal::new(0.0, noise).unwrap();
        let times: Vec<f64> = (0..400).map(|i| i as f64 * dt).collect();
        let q: Vec<f64> = times
            .iter()
            .map(|&t| ((0.1 * t + normal.sample(&mut rng)) / quantum).round() * quantum)
            .collect();
        let mut d = Dequantiser::default();
        let mut changed = 0;
        for (&t, &x) in times.iter().zip(&q) {
            let mut v = [x];
            d.push(t, &mut v, || noise);
            changed += usize::from(v[0] != x);
        }
        assert!(d.quantisation().quantum(0).is_some(), "its lattice is seen");
        assert_eq!(changed, 0);
    }

    #[test]
    fn angles_off_any_lattice_are_left_as_measured() {
        let dt = 0.005;
        let times: Vec<f64> = (0..500).map(|i| i as f64 * dt).collect();
        let q: Vec<f64> = times.iter().map(|t| (3.0 * t).sin() * 0.2).collect();
        assert_eq!(run(&times, &q), q);
    }
}
