//! Algorithm 1 (paper §IV): greedy task selection by fitting, projection
//! and coupling compensation, until the motion is explained.
//!
//! Per iteration, with `A` the tasks selected so far:
//! - candidate `i`'s observed trajectory, eq. (9): `êᵢ = Jᵢ Pᴬ q̇ + Jᵢ Jᴬ⁺ ê_A`
//!   with `ê_A` the *fitted* models of the selected tasks (with the observed
//!   ones it would reduce to `Jᵢ q̇`, DESIGN.md);
//! - its score: the residue of the behaviour fit (eq. 8) normalised by the
//!   motion that would appear in its space, `∫‖Jᵢ Pᴬ q̇‖²` (equal to eq. 8's
//!   denominator at the first iteration; a held task shows only once the
//!   others are projected out); a candidate with no projected motion left is
//!   skipped;
//! - the best joins `A`; projection, eq. (4): `Pᴬ ← Pᴬ − (Jᵢ Pᴬ)⁺ (Jᵢ Pᴬ)`;
//! - stop when `∫‖Pᴬ q̇‖² dt < ε`.

use nalgebra::{DMatrix, DVector};

use super::fit_exponential::{evaluate, fit_exponential, ExponentialFit};
use super::projector::Projector;
use crate::sot::PinvSettings;

/// One candidate's score at one iteration.
#[derive(Debug, Clone, PartialEq)]
pub struct CandidateScore {
    /// Pool task index.
    pub task: usize,
    /// Normalised residue, `None` if skipped (no projected motion).
    pub score: Option<f64>,
    /// `∫‖Jᵢ Pᴬ q̇‖² dt`.
    pub projected_energy: f64,
    /// Fitted rate.
    pub rate: f64,
}

/// One iteration of the selection.
#[derive(Debug, Clone)]
pub struct Iteration {
    /// Selected pool task.
    pub task: usize,
    /// Its score.
    pub score: f64,
    /// Its fit.
    pub fit: ExponentialFit,
    /// Observed trajectory `êᵢ` (dim × N) of the selected task.
    pub observed: Vec<Vec<f64>>,
    /// `∫‖Pᴬ q̇‖² dt` after projecting it out.
    pub norm_after: f64,
    /// Every candidate's score at this iteration.
    pub candidates: Vec<CandidateScore>,
}

/// Inputs of the selection, all over the same N samples.
pub struct Problem<'a> {
    /// Per sample, per pool task: velocity Jacobian (dim × n).
    pub jacobian: &'a dyn Fn(usize, usize) -> &'a DMatrix<f64>,
    /// Task dimensions.
    pub dims: &'a [usize],
    /// Which pool tasks are candidates.
    pub enabled: &'a [bool],
    /// Whether task `a` contains task `b` as a sub-task.
    pub contains: &'a dyn Fn(usize, usize) -> bool,
    /// Actuated joint velocities per sample.
    pub qdot: &'a [DVector<f64>],
    /// Seconds since the first sample.
    pub tau: &'a [f64],
    /// Sample period.
    pub dt: f64,
}

/// Settings of the selection.
#[derive(Debug, Clone, Copy)]
pub struct SelectSettings {
    /// Pseudo-inverse settings for the projections.
    pub pinv: PinvSettings,
    /// A candidate is skipped when its projected energy is below this
    /// fraction of what an isotropic motion of the same size would show.
    pub skip_ratio: f64,
    /// At most this many iterations.
    pub max_iterations: usize,
}

/// The result of the loop.
#[derive(Debug, Clone)]
pub struct Selection {
    /// Iterations in order.
    pub iterations: Vec<Iteration>,
    /// `∫‖q̇‖² dt`.
    pub norm_initial: f64,
    /// `∫‖Pᴬ q̇‖² dt` at the end.
    pub norm_final: f64,
}

fn energy(v: &[DVector<f64>], dt: f64) -> f64 {
    v.iter().map(|x| x.norm_squared()).sum::<f64>() * dt
}

/// Runs Algorithm 1; `epsilon(rank)` is the stop threshold given the mean
/// rank of the selected tasks' projection.
pub fn select(
    p: &Problem<'_>,
    settings: SelectSettings,
    epsilon: &dyn Fn(f64) -> f64,
) -> Selection {
    let nsamp = p.qdot.len();
    let n = p.qdot.first().map_or(0, |v| v.len());
    let mut proj: Vec<Projector> = vec![Projector::new(n); nsamp];
    let mut r: Vec<DVector<f64>> = p.qdot.to_vec();
    let mut x: Vec<DVector<f64>> = vec![DVector::zeros(n); nsamp];
    let mut selected: Vec<usize> = Vec::new();
    let mut rank_sum = 0.0;
    let norm_initial = energy(p.qdot, p.dt);
    let mut norm = norm_initial;
    let mut iterations = Vec::new();
    assert!(
        p.dims.iter().all(|&m| m <= 6),
        "task dimensions are at most 6"
    );
    let jnorm: Vec<Vec<f64>> = (0..p.dims.len())
        .map(|task| {
            (0..nsamp)
                .map(|k| (p.jacobian)(k, task).norm_squared())
                .collect()
        })
        .collect();
    while norm >= epsilon(rank_sum) && iterations.len() < settings.max_iterations {
        let mut best: Option<(f64, usize, ExponentialFit, Vec<Vec<f64>>)> = None;
        let mut candidates = Vec::new();
        for (task, jnorm_task) in jnorm.iter().enumerate() {
            if !p.enabled[task] || selected.contains(&task) {
                continue;
            }
            let m = p.dims[task];
            let mut y = vec![vec![0.0; nsamp]; m];
            let (mut den, mut iso) = (0.0, 0.0);
            for k in 0..nsamp {
                let j = (p.jacobian)(k, task);
                // J r and J x without allocating (column-major J: m × n)
                let (mut jr, mut jx) = ([0.0f64; 6], [0.0f64; 6]);
                let js = j.as_slice();
                let (rk, xk) = (r[k].as_slice(), x[k].as_slice());
                for c in 0..n {
                    let col = &js[c * m..c * m + m];
                    let (rc, xc) = (rk[c], xk[c]);
                    for d in 0..m {
                        jr[d] += col[d] * rc;
                        jx[d] += col[d] * xc;
                    }
                }
                den += jr[..m].iter().map(|v| v * v).sum::<f64>();
                iso += jnorm_task[k] / n as f64 * r[k].norm_squared();
                for d in 0..m {
                    y[d][k] = jr[d] + jx[d];
                }
            }
            den *= p.dt;
            iso *= p.dt;
            if den <= settings.skip_ratio * iso || den <= 0.0 {
                candidates.push(CandidateScore {
                    task,
                    score: None,
                    projected_energy: den,
                    rate: 0.0,
                });
                continue;
            }
            let rows: Vec<&[f64]> = y.iter().map(|v| v.as_slice()).collect();
            let fit = fit_exponential(p.tau, &rows, p.dt);
            let score = fit.residual / den;
            candidates.push(CandidateScore {
                task,
                score: Some(score),
                projected_energy: den,
                rate: fit.rate,
            });
            if best.as_ref().is_none_or(|b| score < b.0) {
                best = Some((score, task, fit, y));
            }
        }
        let Some((mut score, mut task, mut fit, mut observed)) = best else {
            break;
        };
        // A task and its sub-tasks form a family (Screw ⊃ Grab): when the
        // family wins, its smallest member that still beats every other
        // candidate is taken first; the larger one must then explain its
        // extra rows on its own at a later iteration.
        let others = candidates
            .iter()
            .filter(|c| c.task != task && !(p.contains)(task, c.task))
            .filter_map(|c| c.score)
            .fold(f64::INFINITY, f64::min);
        if let Some(sub) = candidates
            .iter()
            .filter(|c| (p.contains)(task, c.task))
            .filter(|c| c.score.is_some_and(|s| s < others))
            .min_by(|a, b| {
                p.dims[a.task].cmp(&p.dims[b.task]).then(
                    a.score
                        .partial_cmp(&b.score)
                        .unwrap_or(std::cmp::Ordering::Equal),
                )
            })
        {
            let (sub_task, sub_score) = (sub.task, sub.score.expect("scored"));
            let m = p.dims[sub_task];
            let mut y = vec![vec![0.0; nsamp]; m];
            for k in 0..nsamp {
                let j = (p.jacobian)(k, sub_task);
                let e = j * (&r[k] + &x[k]);
                for d in 0..m {
                    y[d][k] = e[d];
                }
            }
            let rows: Vec<&[f64]> = y.iter().map(|v| v.as_slice()).collect();
            fit = fit_exponential(p.tau, &rows, p.dt);
            observed = y;
            score = sub_score;
            task = sub_task;
        }
        // eq. (4) and the compensation term of eq. (9), per sample
        let m = p.dims[task];
        let mut rank_total = 0usize;
        for k in 0..nsamp {
            let j = (p.jacobian)(k, task);
            let added = proj[k].add(j, settings.pinv);
            rank_total += added.rank();
            let fitted = DVector::from_fn(m, |d, _| evaluate(&fit, d, p.tau[k]));
            let dx = added.apply_pinv(&(fitted - j * &x[k]));
            x[k] += dx;
            r[k] = proj[k].project(&p.qdot[k]);
        }
        rank_sum += rank_total as f64 / nsamp.max(1) as f64;
        norm = energy(&r, p.dt);
        selected.push(task);
        iterations.push(Iteration {
            task,
            score,
            fit,
            observed,
            norm_after: norm,
            candidates,
        });
    }
    Selection {
        iterations,
        norm_initial,
        norm_final: norm,
    }
}

/// Samples used by [`residual_energy`]: at most about this many, evenly spaced.
const PRUNE_SAMPLES: usize = 100;

/// `∫‖P^S q̇‖² dt` and the mean rank of `J_S` for a subset `S` of the pool's
/// tasks, projected in the given order (eq. 4); the integral is estimated on
/// at most about [`PRUNE_SAMPLES`] evenly spaced samples.
pub fn residual_energy(p: &Problem<'_>, subset: &[usize], pinv: PinvSettings) -> (f64, f64) {
    let n = p.qdot.first().map_or(0, |v| v.len());
    let stride = p.qdot.len().div_ceil(PRUNE_SAMPLES).max(1);
    let mut energy = 0.0;
    let mut rank = 0usize;
    let mut used = 0usize;
    for (k, qd) in p.qdot.iter().enumerate().step_by(stride) {
        used += 1;
        let mut proj = Projector::new(n);
        for &task in subset {
            proj.add((p.jacobian)(k, task), pinv);
        }
        rank += proj.rank();
        energy += proj.project(qd).norm_squared();
    }
    let scale = p.qdot.len() as f64 / used.max(1) as f64;
    (energy * scale * p.dt, rank as f64 / used.max(1) as f64)
}

/// The minimal explanation: drops, one at a time, the selected task whose
/// removal leaves the least unexplained motion, while what is left stays
/// below the stop threshold (a task picked on noise early in the greedy
/// order is not needed once the true ones are in). Returns the kept tasks
/// in selection order and the dropped ones.
pub fn prune(
    p: &Problem<'_>,
    selected: &[usize],
    pinv: PinvSettings,
    epsilon: &dyn Fn(f64) -> f64,
) -> (Vec<usize>, Vec<usize>) {
    let mut kept = selected.to_vec();
    let mut dropped = Vec::new();
    while kept.len() > 1 {
        let best = (0..kept.len())
            .map(|i| {
                let rest: Vec<usize> = kept
                    .iter()
                    .enumerate()
                    .filter(|(j, _)| *j != i)
                    .map(|(_, &t)| t)
                    .collect();
                let (e, r) = residual_energy(p, &rest, pinv);
                (i, e, r)
            })
            .min_by(|a, b| a.1.total_cmp(&b.1));
        match best {
            Some((i, e, r)) if e < epsilon(r) => dropped.push(kept.remove(i)),
            _ => break,
        }
    }
    (kept, dropped)
}
