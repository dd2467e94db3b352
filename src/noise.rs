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
