//! Emulated sensor noise: Gaussian noise on joint angles, deterministic for a
//! seed (ChaCha8), as motion capture + per-frame inverse kinematics gives.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Adds N(0, σ²) to every coordinate from `first` on, of every sample.
pub fn add_joint_noise(q: &mut [Vec<f64>], first: usize, sigma: f64, seed: u64) {
    if sigma <= 0.0 {
        return;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let normal = Normal::new(0.0, sigma).expect("sigma is positive and finite");
    for qk in q.iter_mut() {
        for x in &mut qk[first..] {
            *x += normal.sample(&mut rng);
        }
    }
}

/// Stamps off the sampling instants `times` by up to `fraction` of the
/// local sample period, uniformly (deterministic for a seed, independent
/// of [`add_joint_noise`]'s draws): a controller that stamps at send time,
/// not at its control tick. The angles stay those of the true instants.
/// `fraction` below 0.5 keeps the stamps increasing.
pub fn jitter_stamps(times: &[f64], fraction: f64, seed: u64) -> Vec<f64> {
    if fraction <= 0.0 || times.len() < 2 {
        return times.to_vec();
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ JITTER_STREAM);
    let uniform = rand_distr::Uniform::new_inclusive(-fraction, fraction)
        .expect("fraction is positive and finite");
    (0..times.len())
        .map(|k| {
            let period = if k + 1 < times.len() {
                times[k + 1] - times[k]
            } else {
                times[k] - times[k - 1]
            };
            times[k] + uniform.sample(&mut rng) * period
        })
        .collect()
}

/// Adds N(0, σ²) to every measured joint velocity (rad/s) of every sample,
/// a tachometer's or an estimator's noise (its draws are not the joint
/// angles' of the same seed).
pub fn add_velocity_noise(v: &mut [Vec<f64>], sigma: f64, seed: u64) {
    add_joint_noise(v, 0, sigma, seed ^ VELOCITY_STREAM);
}

/// Mixed into [`add_velocity_noise`]'s seed.
const VELOCITY_STREAM: u64 = 0xbb67_ae85_84ca_a73b;

/// Mixed into [`jitter_stamps`]' seed, so that its draws are not the joint
/// noise's of the same seed.
const JITTER_STREAM: u64 = 0x6a09_e667_f3bc_c908;

/// Rounds every revolute joint angle of every sample to the resolution of
/// an encoder of `bits` bits per turn (step `2π / 2^bits`, e.g. 12 bits:
/// 1.53 mrad), as a real joint encoder reads it; the free-flyer and
/// prismatic joints are left as they are. Apply after [`add_joint_noise`]:
/// the encoder sees the noisy angle.
pub fn quantize_joints(model: &crate::model::Model, q: &mut [Vec<f64>], bits: u32) {
    let step = std::f64::consts::TAU / 2f64.powi(bits as i32);
    let angles: Vec<usize> = model
        .joints
        .iter()
        .filter(|j| matches!(j.kind, crate::model::JointKind::Revolute { .. }))
        .map(|j| j.idx_q)
        .collect();
    for qk in q.iter_mut() {
        for &i in &angles {
            qk[i] = (qk[i] / step).round() * step;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::Robot;

    #[test]
    fn jittered_stamps_stay_within_their_share_of_the_period_and_increase() {
        let times: Vec<f64> = (0..2000).map(|k| k as f64 * 0.005).collect();
        let stamps = jitter_stamps(&times, 0.1, 3);
        assert_eq!(stamps.len(), times.len());
        let mut largest: f64 = 0.0;
        for (s, t) in stamps.iter().zip(&times) {
            let off = (s - t).abs();
            assert!(off <= 0.1 * 0.005 + 1e-15, "{s} from {t}");
            largest = largest.max(off);
        }
        assert!(
            largest > 0.09 * 0.005,
            "the draws span the range: {largest}"
        );
        assert!(stamps.windows(2).all(|w| w[1] > w[0]), "increasing");
        assert_eq!(stamps, jitter_stamps(&times, 0.1, 3), "deterministic");
        assert_ne!(stamps, jitter_stamps(&times, 0.1, 4), "seeded");
        assert_eq!(jitter_stamps(&times, 0.0, 3), times);
    }

    #[test]
    fn quantized_angles_are_multiples_of_the_step_and_within_half_a_step() {
        let robot = Robot::hrp2();
        let q0 = robot.posture("half_sitting").unwrap().to_vec();
        let mut q = vec![q0.clone(); 50];
        add_joint_noise(&mut q, 7, 0.01, 4);
        let noisy = q.clone();
        quantize_joints(&robot.model, &mut q, 12);
        let step = std::f64::consts::TAU / 4096.0;
        for (a, b) in q.iter().zip(&noisy) {
            assert_eq!(a[..7], b[..7], "the free-flyer is not quantised");
            for (x, y) in a[7..].iter().zip(&b[7..]) {
                assert!((x - y).abs() <= step / 2.0 + 1e-15, "{x} from {y}");
                let k = x / step;
                assert!(
                    (k - k.round()).abs() < 1e-9,
                    "{x} is not a multiple of {step}"
                );
            }
        }
        assert!(q.iter().zip(&noisy).any(|(a, b)| a != b));
    }
}
