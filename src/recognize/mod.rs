//! Reverse control (paper §IV, Algorithm 1): which tasks of a pool explain a
//! joint trajectory, with their fitted parameters.
//!
//! Steps, one file each: the noise of the joint states and the smoothing
//! rule ([`noise`]), velocities from configurations ([`velocity`]),
//! per-sample task Jacobians ([`samples`]), behaviour fitting, eq. (8), on a
//! grid of rates ([`fit_moments`]; refined for the report by
//! [`fit_exponential`]), and the selection core, eq. (4), (8), (9) with the
//! stop and significance tests and the minimal explanation ([`select`]),
//! fed here by the whole recording ([`batch`]) and live by
//! `crate::window::Stream`.
//!
//! A Gaze task whose pool gives no scene point gets its point estimated from
//! the motion: the point on the camera's optical axis at the last sample
//! (where the camera converges) whose depth best fits the behaviour model
//! at the first iteration.

pub mod batch;
pub mod dequantise;
pub mod fit_exponential;
pub mod fit_moments;
pub mod noise;
pub mod samples;
pub mod select;
pub mod velocity;

use nalgebra::{DMatrix, DVector, Vector3};

use crate::linalg::minimize::grid_golden;
use crate::linalg::PinvSettings;
use crate::model::{Model, ModelError};
use crate::recording::Trajectory;
use crate::task::Pool;
use batch::BatchEvidence;
use noise::{Filter, NoiseHistogram, NoiseModel};
use select::{select, SelectSettings};

/// Settings of the recogniser (batch and stream alike).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Absolute stop threshold on `∫‖P q̇‖² dt` (the paper's ε); `None`:
    /// the noise test of [`select`].
    pub epsilon: Option<f64>,
    /// Numerical floor of the stop test: fraction of `∫‖q̇‖² dt`.
    pub epsilon_relative: f64,
    /// Significance of the noise tests, in standard deviations.
    pub confidence: f64,
    /// Savitzky–Golay window (s); `None`: chosen from the estimated noise
    /// ([`noise::half_width`]).
    pub smooth: Option<f64>,
    /// Largest smoothing lag the automatic choice may take (s): the
    /// half-window. The stream's latency bound; the batch's bias bound.
    pub max_lag: f64,
    /// Use measured velocities (a recording's `v.` columns, a joint state's
    /// velocities) when there are some.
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
        let s = SelectSettings::default();
        Self {
            epsilon: s.epsilon,
            epsilon_relative: s.epsilon_relative,
            confidence: s.confidence,
            smooth: None,
            max_lag: MAX_LAG,
            use_velocities: true,
            pinv: PinvSettings::default(),
        }
    }
}

impl Settings {
    /// The selection's settings.
    pub fn select(&self) -> SelectSettings {
        SelectSettings {
            epsilon: self.epsilon,
            epsilon_relative: self.epsilon_relative,
            confidence: self.confidence,
            ..SelectSettings::default()
        }
    }

    /// Whether measured velocities of noise `sigma_v` (rad/s, white) are
    /// the motion, rather than the joint angles (noise `sigma`, rad)
    /// differentiated at period `dt`: with [`Settings::use_velocities`],
    /// when they are at most as noisy as the differentiator's output at the
    /// half-width it would use ([`Settings::half_width`]), `σ √Σw² / dt`.
    /// Velocities noisier than what the angles give would only lose.
    pub fn prefer_measured(&self, sigma_v: f64, sigma: f64, dt: f64) -> bool {
        let filter = Filter::centred(self.half_width(sigma, dt));
        self.use_velocities && sigma_v <= sigma * filter.gain.sqrt() / dt
    }

    /// The smoothing half-width for joint-angle noise `sigma` at period
    /// `dt`: the given window, or the rule within [`Settings::max_lag`].
    pub fn half_width(&self, sigma: f64, dt: f64) -> usize {
        match self.smooth {
            Some(w) => ((w / dt / 2.0).round() as usize).max(1),
            None => noise::half_width(sigma, dt, self.max_lag),
        }
    }
}

/// Largest deviation of a sample step from the mean period, as a fraction
/// of it, that the recogniser takes as stamp jitter.
pub const STAMP_JITTER: f64 = 0.5;

/// Edge samples whose differentiator is noisier than this many times the
/// centred one are left out (the first and last few of a one-sided parabola).
pub const EDGE_GAIN: f64 = 4.0;

/// Default of [`Settings::max_lag`] (s).
pub const MAX_LAG: f64 = 0.15;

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
    #[error("sample period varies from {min} s to {max} s, more than half the mean period: resample to a uniform period")]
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
    /// Smoother half-width (samples); 0 with velocity columns (when used,
    /// [`Settings::prefer_measured`]).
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

/// The joint-angle noise of a trajectory's joints (not the free-flyer):
/// [`NoiseHistogram::sigma`] of every third difference.
fn third_difference_noise(q: &[Vec<f64>], first: usize) -> f64 {
    let mut h = NoiseHistogram::default();
    for w in q.windows(4) {
        h.update_third_differences(
            [
                &w[0][first..],
                &w[1][first..],
                &w[2][first..],
                &w[3][first..],
            ],
            1.0,
        );
    }
    h.sigma()
}

/// The encoder quantisation a trajectory's joints show.
fn quantisation(q: &[Vec<f64>], first: usize) -> noise::Quantisation {
    let mut quantisation = noise::Quantisation::default();
    for w in q.windows(2) {
        quantisation.observe(&w[0][first..], &w[1][first..]);
    }
    quantisation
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
    // stamps jittered around a fixed rate (a controller that stamps at send
    // time) are taken on the grid of their mean period, the jitter one more
    // noise; a step off by half a period or more (a gap, a repeat) is not
    if pmax > (1.0 + STAMP_JITTER) * dt || pmin < (1.0 - STAMP_JITTER) * dt {
        return Err(RecognizeError::NonUniform {
            min: pmin,
            max: pmax,
        });
    }
    let first = model.actuated_idx_q();
    let (white, quantisation) = (
        third_difference_noise(&traj.q, first),
        quantisation(&traj.q, first),
    );
    let sigma = noise::with_quantisation(white, &quantisation);
    // quantised joints put back between their steps ([`dequantise`]), as the stream does
    let q_estimated = dequantise::dequantised(&traj.times, &traj.q, first, &quantisation, white);
    // Velocities: the recording's columns if less noisy than the smoothed
    // increments, or these.
    let sigma_v = traj.qdot.as_deref().map(measured_velocity_noise);
    let measured = sigma_v.is_some_and(|s| settings.prefer_measured(s, sigma, dt));
    let (filter, increments, outputs): (Filter, Vec<DVector<f64>>, Vec<velocity::Output>) =
        match (&traj.qdot, measured) {
            (Some(v), true) => (
                Filter::measured(),
                v.iter().map(|x| DVector::from_column_slice(x)).collect(),
                velocity::measured(nq),
            ),
            _ => {
                let h = settings.half_width(sigma, dt);
                if nq < 2 * h + 1 {
                    return Err(RecognizeError::TooShort {
                        got: nq,
                        window: 2 * h + 1,
                        needed: 2 * h + 1,
                    });
                }
                (
                    Filter::centred(h),
                    velocity::increments(&q_estimated, first, dt),
                    velocity::smoothing(nq, h, EDGE_GAIN),
                )
            }
        };
    let h = filter.half_width();
    let (lo, hi) = (
        outputs.first().map_or(0, |o| o.sample),
        outputs.last().map_or(0, |o| o.sample + 1),
    );
    let qdot = velocity::velocities(&outputs, &increments);
    let times: Vec<f64> = outputs.iter().map(|o| traj.times[o.sample]).collect();
    let tau: Vec<f64> = times.iter().map(|t| t - times[0]).collect();
    // measured velocities: their own noise, from first differences
    let noise = NoiseModel::new(sigma, &filter, dt, outputs.len());
    let noise = if let (0, Some(sigma_v)) = (h, sigma_v) {
        NoiseModel {
            velocity: sigma_v * sigma_v,
            correlation: 1.0,
            ..noise
        }
    } else {
        noise
    };
    // each output's noise variance relative to the model's; the noisier
    // ones count for less in the energies' spread
    let weights: Vec<f64> = outputs.iter().map(|o| o.gain / filter.gain).collect();
    let noise = NoiseModel {
        samples: weights.iter().sum::<f64>().powi(2) / weights.iter().map(|w| w * w).sum::<f64>(),
        ..noise
    };
    let q_used = &q_estimated[..];
    // the free-flyer placed on the first contact, where it is at the first
    // sample (the velocities eliminate it through that contact, docs/algorithm.md)
    let mut data = crate::model::Data::new(model);
    let anchor = if model.has_free_flyer() && !pool.contacts.is_empty() {
        let c = pool.contacts[0].contact.frame;
        let kin = crate::model::forward_kinematics(model, &mut data, &q_used[0])?;
        Some(kin.frame_placement(c))
    } else {
        None
    };
    let mut place = |q: &mut Vec<f64>| match &anchor {
        Some(anchor) => crate::task::place_free_flyer(model, pool, &mut data, q, anchor),
        None => Ok(()),
    };
    let q_placed: Vec<Vec<f64>> = q_used
        .iter()
        .map(|q| {
            let mut q = q.clone();
            place(&mut q)?;
            Ok(q)
        })
        .collect::<Result<_, ModelError>>()?;
    // the Jacobians' configurations (predicted from the samples before,
    // [`samples::jacobian_configuration`]), placed likewise
    let at_placed: Vec<Vec<f64>> = (0..nq)
        .map(|k| {
            let mut a = Vec::new();
            samples::jacobian_configuration(
                model,
                &q_used[k],
                |j| k.checked_sub(j).map(|i| q_used[i].as_slice()),
                &mut a,
            );
            place(&mut a)?;
            Ok(a)
        })
        .collect::<Result<_, ModelError>>()?;
    let mut smp = samples::build_samples(model, pool, &q_placed, &at_placed)?;
    // Gaze points to estimate.
    let mut gaze_points = Vec::new();
    for i in pool.gazes_without_point() {
        let used: Vec<samples::Sample> = outputs.iter().map(|o| smp[o.sample].clone()).collect();
        let p = estimate_gaze_point(&used, i, &qdot, &tau, dt);
        for s in smp.iter_mut() {
            let camera = s.cameras[i].as_ref().expect("camera kept");
            let (j, uv) = samples::gaze_from_camera(camera, &p);
            s.jacobians[i] = j;
            s.features[i].linear = Vector3::new(uv[0], uv[1], 0.0);
        }
        gaze_points.push((pool.tasks[i].name.clone(), p));
    }
    let dims: Vec<usize> = pool.tasks.iter().map(|t| t.dim).collect();
    let contains = |a: usize, b: usize| {
        pool.tasks[a]
            .contains
            .iter()
            .any(|c| *c == pool.tasks[b].name)
    };
    let jacobians: Vec<Vec<DMatrix<f64>>> = smp.iter().map(|s| s.jacobians.clone()).collect();
    let rows: usize = dims.iter().sum();
    let reference = &smp[lo].features;
    let signals: Vec<Vec<f64>> = outputs
        .iter()
        .map(|o| {
            let mut y = vec![0.0; rows];
            let mut at = 0;
            for (i, f) in smp[o.sample].features.iter().enumerate() {
                samples::fit_signal(f, &reference[i], &mut y[at..at + dims[i]]);
                at += dims[i];
            }
            y
        })
        .collect();
    let motion = batch::SampledMotion {
        jacobians: &jacobians,
        increments: &increments,
        outputs: &outputs,
        signals: &signals,
        times: &times,
        dt,
    };
    let mut evidence = BatchEvidence::new(motion, dims, &contains, noise, &weights, settings.pinv);
    let sel = select(&mut evidence, &settings.select()).expect("the batch has every level");
    let mut steps = Vec::new();
    for it in &sel.iterations {
        let t = &pool.tasks[it.task];
        let m = t.dim;
        // the reported parameters: the continuous fit of the same trajectory
        let observed: Vec<Vec<f64>> = (0..m)
            .map(|d| {
                outputs
                    .iter()
                    .zip(&qdot)
                    .map(|(o, qd)| (&smp[o.sample].jacobians[it.task] * qd)[d])
                    .collect()
            })
            .collect();
        let rows: Vec<&[f64]> = observed.iter().map(|v| v.as_slice()).collect();
        let fit = fit_exponential::fit_exponential(&tau, &rows, dt);
        let f0 = &smp[lo].features[it.task];
        let target: Vec<f64> = (0..m)
            .map(|d| {
                let go = fit.amplitude[d] / fit.rate;
                if d < f0.linear_dim {
                    f0.linear[d] + go
                } else {
                    go
                }
            })
            .collect();
        let fitted = (0..m)
            .map(|d| {
                tau.iter()
                    .map(|&x| fit_exponential::evaluate(&fit, d, x))
                    .collect()
            })
            .collect();
        steps.push(Step {
            task: t.name.clone(),
            residue: it.score,
            rate: fit.rate,
            target,
            amplitude: fit.amplitude.clone(),
            offset: fit.offset.clone(),
            norm_after: it.energy_after,
            candidates: it
                .candidates
                .iter()
                .map(|c| (pool.tasks[c.task].name.clone(), c.score, c.stats.projected))
                .collect(),
            observed,
            fitted,
        });
    }
    let name = |i: &usize| pool.tasks[*i].name.clone();
    Ok(Recognition {
        detected: sel.detected.iter().map(name).collect(),
        implied: sel.implied.iter().map(name).collect(),
        pruned: sel.pruned.iter().map(name).collect(),
        order: steps.iter().map(|s| s.task.clone()).collect(),
        steps,
        norm_initial: sel.energy_initial,
        norm_final: sel.energy_final,
        epsilon: sel.threshold,
        noise_sigma: sigma,
        smooth_half_width: h,
        trimmed: lo.max(nq - hi),
        samples: qdot.len(),
        gaze_points,
        times,
    })
}

/// Noise of measured velocities: their third differences' trimmed spread,
/// pooled over the joints ([`noise::measured_velocity_sigma`], the
/// stream's rule).
fn measured_velocity_noise(qdot: &[Vec<f64>]) -> f64 {
    let mut h = noise::NoiseHistogram::default();
    for w in qdot.windows(4) {
        h.update_third_differences([&w[0], &w[1], &w[2], &w[3]], 1.0);
    }
    noise::measured_velocity_sigma(&h)
}

/// The Gaze point on the last optical axis whose depth best fits the behaviour.
fn estimate_gaze_point(
    smp: &[samples::Sample],
    task: usize,
    qdot: &[DVector<f64>],
    tau: &[f64],
    dt: f64,
) -> Vector3<f64> {
    let last = smp
        .last()
        .and_then(|s| s.cameras[task].clone())
        .expect("camera kept");
    let (c, axis) = (last.position, last.rotation.column(2).into_owned());
    let score = |depth: f64| -> f64 {
        let p = c + axis * depth;
        let mut y = vec![vec![0.0; qdot.len()]; 2];
        let mut den = 0.0;
        for (k, s) in smp.iter().enumerate() {
            let camera = s.cameras[task].as_ref().expect("camera kept");
            let (j, _) = samples::gaze_from_camera(camera, &p);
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
    // depth from 0.2 m to 20 m, searched in log depth
    let (x, _) = grid_golden(|x| score(x.exp()), 0.2f64.ln(), 20f64.ln(), 16, 30, 0.0);
    c + axis * x.exp()
}
