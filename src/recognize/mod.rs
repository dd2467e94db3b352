//! Reverse control (paper §IV, Algorithm 1): which tasks of a pool explain a
//! joint trajectory, with their fitted parameters.
//!
//! Steps, one file each: velocities from configurations ([`velocity`]),
//! per-sample task Jacobians ([`samples`]), behaviour fitting, eq. (8)
//! ([`fit_exponential`]), projection eq. (4) with coupling compensation
//! eq. (9) and the stop criterion ([`select`]).
//!
//! A Gaze task whose pool gives no scene point gets its point estimated from
//! the motion: the point on the camera's optical axis at the last sample
//! (where the camera converges) whose depth best fits the behaviour model
//! at the first iteration.

pub mod fit_exponential;
pub mod projector;
pub mod samples;
pub mod select;
pub mod velocity;

use nalgebra::{DVector, Vector3};

use crate::model::{Model, ModelError};
use crate::recording::Trajectory;
use crate::sot::PinvSettings;
use crate::task::Pool;
use select::{select, Problem, SelectSettings};

/// Settings of the recogniser.
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    /// Absolute stop threshold on `∫‖P q̇‖² dt` (the paper's ε); `None`:
    /// relative, raised by the noise.
    pub epsilon: Option<f64>,
    /// Relative stop threshold: fraction of `∫‖q̇‖² dt`.
    pub epsilon_relative: f64,
    /// Multiple of the expected noise energy added to the threshold.
    pub noise_margin: f64,
    /// Savitzky–Golay window (s); `None`: chosen from the estimated noise.
    pub smooth: Option<f64>,
    /// Use the recording's velocity columns when it has them.
    pub use_velocities: bool,
    /// Projections.
    pub pinv: PinvSettings,
}

impl Settings {
    /// Checks the settings a user gives (`epsilon`, `smooth`) against
    /// their ranges ([`crate::limits::EPSILON`], [`crate::limits::SMOOTH`]).
    pub fn check(&self) -> Result<(), RecognizeError> {
        let bad = |field: &'static str, error| RecognizeError::Setting { field, error };
        if let Some(e) = self.epsilon {
            crate::limits::EPSILON
                .check(e)
                .map_err(|e| bad("epsilon", e))?;
        }
        if let Some(w) = self.smooth {
            crate::limits::SMOOTH
                .check(w)
                .map_err(|e| bad("smooth", e))?;
        }
        Ok(())
    }
}

/// The fewest samples the recogniser takes (a wider smoothing window needs more).
pub const MIN_SAMPLES: usize = 5;

impl Default for Settings {
    fn default() -> Self {
        Self {
            epsilon: None,
            epsilon_relative: 1e-3,
            noise_margin: 3.0,
            smooth: None,
            use_velocities: true,
            pinv: PinvSettings {
                threshold: 1e-5,
                damping: 0.0,
            },
        }
    }
}

/// Why recognition could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RecognizeError {
    /// Kinematics refused a sample.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A setting out of its range.
    #[error("setting '{field}': {error}")]
    Setting {
        /// `epsilon` or `smooth`.
        field: &'static str,
        /// The value and its range.
        error: crate::limits::OutOfRange,
    },
    /// Fewer samples than [`MIN_SAMPLES`].
    #[error("{got} samples: the recogniser needs at least {MIN_SAMPLES}")]
    TooFew {
        /// Samples given.
        got: usize,
    },
    /// Too few samples for the smoothing window.
    #[error("{got} samples, the smoother (window {window} samples) needs at least {needed}")]
    TooShort {
        /// Samples given.
        got: usize,
        /// Smoother window.
        window: usize,
        /// Needed.
        needed: usize,
    },
    /// Sampling not uniform.
    #[error("sample period varies from {min} s to {max} s: resample to a uniform period")]
    NonUniform {
        /// Smallest period.
        min: f64,
        /// Largest period.
        max: f64,
    },
}

/// One iteration, reported.
#[derive(Debug, Clone)]
pub struct Step {
    /// Chosen pool task.
    pub task: String,
    /// Its normalised residue.
    pub residue: f64,
    /// Fitted gain λ.
    pub rate: f64,
    /// Target in task space: linear part `s(t₀) + a/λ`; orientation rows:
    /// the rotation still to go at t₀, `a/λ` (rotation vector, world axes).
    pub target: Vec<f64>,
    /// Fitted amplitudes.
    pub amplitude: Vec<f64>,
    /// Fitted offsets.
    pub offset: Vec<f64>,
    /// `∫‖P q̇‖² dt` after its projection.
    pub norm_after: f64,
    /// Every candidate: (task, residue or `None` if skipped, projected energy).
    pub candidates: Vec<(String, Option<f64>, f64)>,
    /// Observed task trajectory (dim × N).
    pub observed: Vec<Vec<f64>>,
    /// Fitted task trajectory (dim × N).
    pub fitted: Vec<Vec<f64>>,
}

/// What the recogniser found.
#[derive(Debug, Clone)]
pub struct Recognition {
    /// The minimal explanation: detected pool tasks (selection order), sub-tasks removed.
    pub detected: Vec<String>,
    /// Pool tasks implied by a detected one (Grab inside Screw, Gaze inside Head).
    pub implied: Vec<String>,
    /// Selected by the greedy loop but made unnecessary by the others (dropped
    /// from the minimal explanation).
    pub pruned: Vec<String>,
    /// The raw greedy order.
    pub order: Vec<String>,
    /// Iterations.
    pub steps: Vec<Step>,
    /// `∫‖q̇‖² dt`.
    pub norm_initial: f64,
    /// `∫‖P q̇‖² dt` after all projections.
    pub norm_final: f64,
    /// The stop threshold used at the end.
    pub epsilon: f64,
    /// Estimated joint-angle noise σ (rad).
    pub noise_sigma: f64,
    /// Smoother half-width (samples); 0 with velocity columns.
    pub smooth_half_width: usize,
    /// Samples trimmed at each edge.
    pub trimmed: usize,
    /// Samples used.
    pub samples: usize,
    /// Estimated scene points of Gaze tasks without one.
    pub gaze_points: Vec<(String, Vector3<f64>)>,
    /// Sample times used (s).
    pub times: Vec<f64>,
}

/// The smoothing window (s) for an estimated joint-angle noise σ (rad):
/// none for clean data, wider as the noise grows (measured on the paper
/// scenarios at 0.5–5 mrad, 200 Hz; README "Recognition under noise").
pub fn auto_window(sigma: f64) -> f64 {
    if sigma < 5e-5 {
        0.0
    } else if sigma < 1.5e-3 {
        0.3
    } else if sigma < 3e-3 {
        0.4
    } else {
        0.6
    }
}

/// Runs reverse control on a trajectory.
pub fn recognize(
    model: &Model,
    pool: &Pool,
    traj: &Trajectory,
    settings: &Settings,
) -> Result<Recognition, RecognizeError> {
    settings.check()?;
    let nq = traj.q.len();
    if nq < MIN_SAMPLES {
        return Err(RecognizeError::TooFew { got: nq });
    }
    let periods: Vec<f64> = traj.times.windows(2).map(|w| w[1] - w[0]).collect();
    let dt = (traj.times[nq - 1] - traj.times[0]) / (nq - 1) as f64;
    let (pmin, pmax) = periods
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &p| (a.min(p), b.max(p)));
    if pmax - pmin > 0.01 * dt {
        return Err(RecognizeError::NonUniform {
            min: pmin,
            max: pmax,
        });
    }
    let first = if model.has_free_flyer() { 7 } else { 0 };
    let base = if model.has_free_flyer() { 6 } else { 0 };
    let sigma = velocity::estimate_noise(&traj.q, first);
    // Velocities: the recording's columns, or the smoothed Lie-group difference.
    let (h, qdot_full): (usize, Vec<Vec<f64>>) = match (&traj.qdot, settings.use_velocities) {
        (Some(v), true) => (
            0,
            v.iter()
                .map(|x| {
                    let mut f = vec![0.0; base];
                    f.extend_from_slice(x);
                    f
                })
                .collect(),
        ),
        _ => {
            let window = settings.smooth.unwrap_or_else(|| auto_window(sigma));
            // Saturating: a window far longer than the recording is
            // refused, not wrapped round.
            let h = ((window / dt / 2.0).round() as usize).max(1);
            let width = h.saturating_mul(2).saturating_add(1);
            if nq < width.saturating_add(2) {
                return Err(RecognizeError::TooShort {
                    got: nq,
                    window: width,
                    needed: width.saturating_add(2),
                });
            }
            (h, velocity::differentiate(model, &traj.q, dt, h)?)
        }
    };
    let trimmed = h;
    let used = trimmed..nq - trimmed;
    let q_used = &traj.q[used.clone()];
    let times: Vec<f64> = traj.times[used].to_vec();
    let tau: Vec<f64> = times.iter().map(|t| t - times[0]).collect();
    let qdot: Vec<DVector<f64>> = qdot_full
        .iter()
        .map(|v| DVector::from_column_slice(&v[base..]))
        .collect();
    let mut smp = samples::build_samples(model, pool, q_used)?;
    // Gaze points to estimate.
    let mut gaze_points = Vec::new();
    for (i, t) in pool.tasks.iter().enumerate() {
        if t.kind == "gaze" && !t.point_known {
            let p = estimate_gaze_point(&smp, i, &qdot, &tau, dt);
            for s in smp.iter_mut() {
                let (r, c, jc) = s.cameras[i].as_ref().expect("camera kept");
                let (j, uv) = samples::gaze_from_camera(r, c, jc, &p);
                s.jacobians[i] = j;
                s.features[i].linear = Vector3::new(uv[0], uv[1], 0.0);
            }
            gaze_points.push((t.name.clone(), p));
        }
    }
    let dims: Vec<usize> = pool.tasks.iter().map(|t| t.dim).collect();
    let enabled = vec![true; dims.len()];
    let smp_ref = &smp;
    let jac = move |k: usize, i: usize| &smp_ref[k].jacobians[i];
    let contains = |a: usize, b: usize| {
        pool.tasks[a]
            .contains
            .iter()
            .any(|c| *c == pool.tasks[b].name)
    };
    let problem = Problem {
        jacobian: &jac,
        dims: &dims,
        enabled: &enabled,
        contains: &contains,
        qdot: &qdot,
        tau: &tau,
        dt,
    };
    let n = qdot.first().map_or(0, |v| v.len());
    let norm_initial: f64 = qdot.iter().map(|v| v.norm_squared()).sum::<f64>() * dt;
    // Expected energy of the smoothed noise per remaining joint-space dimension.
    let w2: f64 = if h == 0 {
        0.0
    } else {
        velocity::savitzky_golay_weights(h)
            .iter()
            .map(|w| w * w)
            .sum()
    };
    let noise_per_dim = sigma * sigma * w2 / (dt * dt) * qdot.len() as f64 * dt;
    let eps = |rank: f64| match settings.epsilon {
        Some(e) => e,
        None => {
            settings.epsilon_relative * norm_initial
                + settings.noise_margin * noise_per_dim * (n as f64 - rank).max(0.0)
        }
    };
    let sel = select(
        &problem,
        SelectSettings {
            pinv: settings.pinv,
            skip_ratio: 1e-8,
            max_iterations: dims.len(),
        },
        &eps,
    );
    let mut steps = Vec::new();
    let mut rank = 0.0;
    for it in &sel.iterations {
        let t = &pool.tasks[it.task];
        let f0 = &smp[0].features[it.task];
        let target: Vec<f64> = (0..t.dim)
            .map(|d| {
                let go = it.fit.amplitude[d] / it.fit.rate;
                if d < f0.linear_dim {
                    f0.linear[d] + go
                } else {
                    go
                }
            })
            .collect();
        let fitted = (0..t.dim)
            .map(|d| {
                tau.iter()
                    .map(|&x| fit_exponential::evaluate(&it.fit, d, x))
                    .collect()
            })
            .collect();
        steps.push(Step {
            task: t.name.clone(),
            residue: it.score,
            rate: it.fit.rate,
            target,
            amplitude: it.fit.amplitude.clone(),
            offset: it.fit.offset.clone(),
            norm_after: it.norm_after,
            candidates: it
                .candidates
                .iter()
                .map(|c| (pool.tasks[c.task].name.clone(), c.score, c.projected_energy))
                .collect(),
            observed: it.observed.clone(),
            fitted,
        });
        rank += t.dim as f64;
    }
    let order: Vec<String> = steps.iter().map(|s| s.task.clone()).collect();
    // The minimal explanation: tasks the others make unnecessary are dropped.
    let selected: Vec<usize> = sel.iterations.iter().map(|it| it.task).collect();
    let converged = sel.norm_final < eps(rank.min(n as f64));
    let (kept, dropped) = if converged {
        select::prune(&problem, &selected, settings.pinv, &eps)
    } else {
        (selected.clone(), Vec::new())
    };
    let kept: Vec<String> = kept.iter().map(|&i| pool.tasks[i].name.clone()).collect();
    let pruned: Vec<String> = dropped
        .iter()
        .map(|&i| pool.tasks[i].name.clone())
        .collect();
    let contained = |name: &str| {
        kept.iter().any(|o| {
            pool.task(o)
                .is_some_and(|t| t.contains.iter().any(|c| c == name))
        })
    };
    let detected: Vec<String> = kept.iter().filter(|o| !contained(o)).cloned().collect();
    let mut implied: Vec<String> = Vec::new();
    for d in &detected {
        for c in &pool.task(d).expect("pool task").contains {
            if !implied.contains(c) {
                implied.push(c.clone());
            }
        }
    }
    Ok(Recognition {
        detected,
        implied,
        pruned,
        order,
        steps,
        norm_initial: sel.norm_initial,
        norm_final: sel.norm_final,
        epsilon: eps(rank.min(n as f64)),
        noise_sigma: sigma,
        smooth_half_width: h,
        trimmed,
        samples: qdot.len(),
        gaze_points,
        times,
    })
}

/// The Gaze point on the last optical axis whose depth best fits the behaviour.
fn estimate_gaze_point(
    smp: &[samples::Sample],
    task: usize,
    qdot: &[DVector<f64>],
    tau: &[f64],
    dt: f64,
) -> Vector3<f64> {
    let (r, c, _) = smp
        .last()
        .and_then(|s| s.cameras[task].clone())
        .expect("camera kept");
    let axis = r.column(2).into_owned();
    let score = |depth: f64| -> f64 {
        let p = c + axis * depth;
        let mut y = vec![vec![0.0; qdot.len()]; 2];
        let mut den = 0.0;
        for (k, s) in smp.iter().enumerate() {
            let (rk, ck, jk) = s.cameras[task].as_ref().expect("camera kept");
            let (j, _) = samples::gaze_from_camera(rk, ck, jk, &p);
            let e = j * &qdot[k];
            den += e.norm_squared();
            y[0][k] = e[0];
            y[1][k] = e[1];
        }
        let rows: Vec<&[f64]> = y.iter().map(|v| v.as_slice()).collect();
        let fit = fit_exponential::fit_exponential(tau, &rows, dt);
        if den > 0.0 {
            fit.residual / (den * dt)
        } else {
            f64::INFINITY
        }
    };
    let (lo, hi) = (0.2f64.ln(), 20f64.ln());
    let mut best = (f64::INFINITY, lo);
    const GRID: usize = 16;
    for k in 0..=GRID {
        let x = lo + (hi - lo) * k as f64 / GRID as f64;
        let s = score(x.exp());
        if s < best.0 {
            best = (s, x);
        }
    }
    let step = (hi - lo) / GRID as f64;
    let (mut a, mut b) = (best.1 - step, best.1 + step);
    let g = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..30 {
        let x1 = b - g * (b - a);
        let x2 = a + g * (b - a);
        if score(x1.exp()) < score(x2.exp()) {
            b = x2
        } else {
            a = x1
        }
    }
    c + axis * (0.5 * (a + b)).exp()
}
