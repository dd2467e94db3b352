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
