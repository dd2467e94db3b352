//! Joint motions fed to the recogniser by the harness: a paper scenario
//! simulated by the stack of tasks (`recognize_fixture`), or random smooth
//! joint motions for robots without scenarios. A [`LoopedMotion`] is sampled at
//! any time by linear interpolation, and loops.

use revctl::model::{neutral, normalize, Model};

use crate::recognize_fixture::Fixture;
use crate::SplitMix64;

/// Configurations on a uniform time grid, from 0, played in a loop.
#[derive(Debug, Clone)]
pub struct LoopedMotion {
    /// What it is (`paper 2b`, `random smooth`).
    pub label: String,
    /// Grid step (s).
    pub dt: f64,
    /// One configuration (nq) per step.
    pub q: Vec<Vec<f64>>,
    /// The tasks that generated it (a paper scenario's stack), if known.
    pub stack: Vec<String>,
}

impl LoopedMotion {
    /// Paper scenario `name` on the shipped humanoid, simulated with control
    /// period `dt / stretch` and played with step `dt`: `stretch` > 1 slows
    /// the motion down (every gain divided by `stretch`), so that it lasts
    /// `stretch` × the scenario's duration.
    pub fn paper(name: &str, dt: f64, stretch: f64) -> LoopedMotion {
        let f = Fixture::with_dt(name, 0.0, Some(dt / stretch));
        LoopedMotion {
            label: if stretch == 1.0 {
                format!("paper {name}")
            } else {
                format!("paper {name} slowed ×{stretch}")
            },
            dt,
            q: f.traj.q,
            stack: f.stack,
        }
    }

    /// Paper scenario `name` slowed down to last about `seconds` (never
    /// sped up), played with step `dt`: [`LoopedMotion::paper`] with
    /// `stretch = max(1, seconds / duration)`.
    pub fn paper_lasting(name: &str, dt: f64, seconds: f64) -> LoopedMotion {
        let duration = scenario_duration(name);
        LoopedMotion::paper(name, dt, (seconds / duration).max(1.0))
    }

    /// A random smooth motion of every actuated coordinate around `q0`:
    /// each is `q0 + Σ₃ a sin(2π f t + φ)`, a ∈ [0.02, 0.12] rad,
    /// f ∈ [0.1, 0.6] Hz, φ uniform; the free-flyer stays where `q0` has it.
    /// Sampled every `dt` for `seconds`; seeded.
    pub fn random_smooth(
        model: &Model,
        q0: Option<&[f64]>,
        seconds: f64,
        dt: f64,
        seed: u64,
    ) -> LoopedMotion {
        let mut rng = SplitMix64::new(seed);
        let q0: Vec<f64> = q0.map_or_else(|| neutral(model), <[f64]>::to_vec);
        let first = model.actuated_idx_q();
        let waves: Vec<[(f64, f64, f64); 3]> = (first..model.nq)
            .map(|_| {
                std::array::from_fn(|_| {
                    let a = 0.02 + 0.10 * rng.uniform();
                    let f = 0.1 + 0.5 * rng.uniform();
                    let phi = std::f64::consts::TAU * rng.uniform();
                    (a, f, phi)
                })
            })
            .collect();
        let steps = (seconds / dt).round().max(2.0) as usize;
        let q = (0..steps)
            .map(|k| {
                let t = k as f64 * dt;
                let mut q = q0.clone();
                for (i, w) in waves.iter().enumerate() {
                    q[first + i] += w
                        .iter()
                        .map(|(a, f, phi)| a * (std::f64::consts::TAU * f * t + phi).sin())
                        .sum::<f64>();
                }
                q
            })
            .collect();
        LoopedMotion {
            label: "random smooth".into(),
            dt,
            q,
            stack: Vec::new(),
        }
    }

    /// Duration of one pass (s): the motion loops after it.
    pub fn period(&self) -> f64 {
        self.q.len() as f64 * self.dt
    }

    /// The configuration at time `t` (s, looping), interpolated linearly
    /// between grid points, free-flyer quaternion renormalised, into `out`.
    /// The last grid point is followed by the first: a loop is a jump.
    pub fn sample_into(&self, model: &Model, t: f64, out: &mut [f64]) {
        let n = self.q.len();
        let x = (t / self.dt).max(0.0);
        let k = x.floor();
        let a = x - k;
        let i = (k as usize) % n;
        let (q0, q1) = (&self.q[i], &self.q[(i + 1) % n]);
        if i + 1 == n {
            out.copy_from_slice(q0);
            return;
        }
        for ((o, x0), x1) in out.iter_mut().zip(q0).zip(q1) {
            *o = x0 + a * (x1 - x0);
        }
        normalize(model, out);
    }
}

/// The `duration` of config/scenarios/`name`.toml (s).
pub fn scenario_duration(name: &str) -> f64 {
    let path = crate::repo_root()
        .join("config/scenarios")
        .join(format!("{name}.toml"));
    let text = std::fs::read_to_string(&path).expect("scenario file");
    let t: toml::Table = text.parse().expect("scenario TOML");
    t.get("duration")
        .and_then(|v| v.as_float().or(v.as_integer().map(|i| i as f64)))
        .expect("scenario duration")
}

#[cfg(test)]
mod tests {
    use super::*;
    use revctl::robot::Robot;

    #[test]
    fn interpolation_hits_grid_points_and_loops() {
        let robot = Robot::hrp2();
        let m = LoopedMotion::random_smooth(&robot.model, None, 1.0, 0.01, 3);
        let mut out = vec![0.0; robot.model.nq];
        m.sample_into(&robot.model, 0.3, &mut out);
        for (a, b) in out.iter().zip(&m.q[30]) {
            assert!((a - b).abs() < 1e-12);
        }
        m.sample_into(&robot.model, m.period() + 0.3, &mut out);
        for (a, b) in out.iter().zip(&m.q[30]) {
            assert!((a - b).abs() < 1e-9);
        }
        m.sample_into(&robot.model, 0.305, &mut out);
        for ((a, b), c) in out.iter().zip(&m.q[30]).zip(&m.q[31]) {
            assert!((a - 0.5 * (b + c)).abs() < 1e-9);
        }
    }
}
