//! The batch form of the selection's [`Evidence`]: every statistic summed
//! over the samples of a whole recording.
//!
//! - **Projections before smoothing.** The motion is a sequence of
//!   increments (joint velocity over one sample period: a forward
//!   difference, or a measured velocity), each projected with the
//!   projector of its own sample (eq. 4, [`crate::linalg::Projector`]):
//!   what a stack of tasks commands at a sample lies in that sample's row
//!   space, so its projection vanishes exactly. The projected increments
//!   are then smoothed ([`super::velocity`]: the differentiator's weights
//!   on differences). Smoothing first and projecting after would mix
//!   increments of neighbouring samples, whose row spaces have turned, and
//!   leave a residue growing with the window (1e-3 to 3e-3 of `∫‖q̇‖²` on
//!   the fastest random stacks at 20–40 ms windows, measured).
//! - A level sums `‖Pᴬ q̇‖²`, `tr Pᴬ`, and per candidate `‖Jᵢ Pᴬ q̇‖²` and
//!   `tr(Jᵢ Pᴬ Jᵢᵀ) = ‖Jᵢ‖² − ‖Jᵢ U‖²`, each sample's noise exposure
//!   weighted by its differentiator's noise (larger at the edges).
//! - The fits (eq. 8) of each task's feature trajectory (the integral of
//!   `êᵢ = Jᵢ q̇`, eq. 9, [`super::select`]) are made once per task, on the
//!   grid moments of [`super::fit_moments`], the same moments the stream
//!   keeps over its window.
//! - Subsets (the minimal explanation and its exchanges) are projected
//!   afresh, the same way, once per task list.

use std::collections::HashMap;

use nalgebra::{DMatrix, DVector};

use super::fit_moments::{rates, FitSums, GridFit, GRID};
use super::noise::NoiseModel;
use super::select::{CandidateStats, Evidence, LevelStats};
use super::velocity::Output;
use crate::linalg::{PinvSettings, Projector};

/// A recording as the selection reads it.
#[derive(Debug, Clone, Copy)]
pub struct SampledMotion<'a> {
    /// Per sample: every pool task's velocity Jacobian (dim × n).
    pub jacobians: &'a [Vec<DMatrix<f64>>],
    /// Per increment `j`: the joint velocity from sample `j` (its
    /// projector and Jacobians are sample `j`'s).
    pub increments: &'a [DVector<f64>],
    /// The samples the statistics are over, each with its smoothing of
    /// the increments.
    pub outputs: &'a [Output],
    /// Per output: every task's fit signal, stacked in pool order
    /// ([`super::samples::fit_signal`]).
    pub signals: &'a [Vec<f64>],
    /// Per output: its time (s).
    pub times: &'a [f64],
    /// The sample period (s).
    pub dt: f64,
}

/// One level of the current prefix.
struct Level {
    stats: LevelStats,
    candidates: Vec<CandidateStats>,
}

/// The batch evidence.
pub struct BatchEvidence<'a> {
    motion: SampledMotion<'a>,
    dims: Vec<usize>,
    contains: &'a dyn Fn(usize, usize) -> bool,
    noise: NoiseModel,
    pinv: PinvSettings,
    /// Per output: its velocity noise variance relative to the model's.
    weights: Vec<f64>,
    /// Per task, per sample: `‖Jᵢ‖²_F`.
    jnorm: Vec<Vec<f64>>,
    /// Per task: the fit moments, their best fit and `∫ tr(Jᵢ Jᵢᵀ) dt`.
    fits: Vec<(FitSums, Option<GridFit>, f64)>,
    /// The prefix whose levels are built, its levels (index 0: nothing
    /// selected), and per sample the projector and `‖Jᵢ U‖²` of its last
    /// level.
    prefix: Vec<usize>,
    levels: Vec<Level>,
    projectors: Vec<Projector>,
    ju2: Vec<Vec<f64>>,
    /// The subsets' motion, by task list, once projected (the minimal
    /// explanation's trials ask for many of them again).
    subsets: HashMap<Vec<usize>, LevelStats>,
}

impl<'a> BatchEvidence<'a> {
    /// The evidence of `motion` for tasks of dimensions `dims`;
    /// `contains(a, b)`: task `a` contains task `b`; `weights[k]`: output
    /// `k`'s velocity noise variance relative to `noise`'s.
    pub fn new(
        motion: SampledMotion<'a>,
        dims: Vec<usize>,
        contains: &'a dyn Fn(usize, usize) -> bool,
        noise: NoiseModel,
        weights: &[f64],
        pinv: PinvSettings,
    ) -> Self {
        let nsamp = motion.jacobians.len();
        let n = motion.increments.first().map_or(0, |v| v.len());
        let k = dims.len();
        let jnorm: Vec<Vec<f64>> = (0..k)
            .map(|i| {
                motion
                    .jacobians
                    .iter()
                    .map(|s| s[i].norm_squared())
                    .collect()
            })
            .collect();
        let grid = rates();
        let t0 = motion.times.first().copied().unwrap_or(0.0);
        let mut offset = 0;
        let fits = (0..k)
            .map(|i| {
                let mut sums = FitSums::new(dims[i]);
                let rows = offset..offset + dims[i];
                offset += dims[i];
                sums.accumulate(
                    &grid,
                    t0,
                    motion
                        .signals
                        .iter()
                        .zip(motion.times)
                        .map(|(y, &t)| (t, &y[rows.clone()])),
                );
                let fit = sums.fit(&grid);
                let trace = motion
                    .outputs
                    .iter()
                    .map(|o| jnorm[i][o.sample])
                    .sum::<f64>()
                    * motion.dt;
                (sums, fit, trace)
            })
            .collect();
        let mut me = Self {
            motion,
            dims,
            contains,
            noise,
            pinv,
            weights: weights.to_vec(),
            jnorm,
            fits,
            prefix: Vec::new(),
            subsets: HashMap::new(),
            levels: Vec::new(),
            projectors: vec![Projector::new(n); nsamp],
            ju2: vec![vec![0.0; nsamp]; k],
        };
        me.restart();
        me
    }

    /// Task `i`'s fit moments and best grid fit.
    pub fn fit(&self, i: usize) -> (&FitSums, Option<GridFit>) {
        (&self.fits[i].0, self.fits[i].1)
    }

    /// The grid of the fits.
    pub fn rates(&self) -> [f64; GRID] {
        rates()
    }

    /// Back to level 0.
    fn restart(&mut self) {
        let n = self.joints();
        self.prefix.clear();
        self.projectors
            .iter_mut()
            .for_each(|p| *p = Projector::new(n));
        self.ju2.iter_mut().for_each(|v| v.fill(0.0));
        self.levels.clear();
        let level = self.measure();
        self.levels.push(level);
    }

    /// The statistics of the projectors as they are.
    fn measure(&self) -> Level {
        let m = self.motion;
        let k = self.dims.len();
        let n = self.joints() as f64;
        // projected increments and their images in every task space
        let projected: Vec<DVector<f64>> = m
            .increments
            .iter()
            .enumerate()
            .map(|(j, u)| self.projectors[j].project(u))
            .collect();
        let images: Vec<Vec<DVector<f64>>> = projected
            .iter()
            .enumerate()
            .map(|(j, p)| (0..k).map(|i| &m.jacobians[j][i] * p).collect())
            .collect();
        let (mut energy, mut free, mut rank) = (0.0, 0.0, 0.0);
        let mut candidates = vec![CandidateStats::default(); k];
        let mut r = DVector::zeros(n as usize);
        let mut z: Vec<DVector<f64>> = self.dims.iter().map(|&d| DVector::zeros(d)).collect();
        for (o, &w) in m.outputs.iter().zip(&self.weights) {
            r.fill(0.0);
            z.iter_mut().for_each(|v| v.fill(0.0));
            for (c, j) in o.kernel.iter().zip(o.first..) {
                r.axpy(*c, &projected[j], 1.0);
                for (zi, im) in z.iter_mut().zip(&images[j]) {
                    zi.axpy(*c, im, 1.0);
                }
            }
            let s = o.sample;
            let p = &self.projectors[s];
            let r2 = r.norm_squared();
            energy += r2;
            free += w * (n - p.rank() as f64);
            rank += p.rank() as f64;
            for (i, c) in candidates.iter_mut().enumerate() {
                c.projected += z[i].norm_squared();
                c.projected_trace += w * (self.jnorm[i][s] - self.ju2[i][s]);
                c.isotropic += self.jnorm[i][s] / n.max(1.0) * r2;
            }
        }
        let dt = m.dt;
        for (i, c) in candidates.iter_mut().enumerate() {
            c.projected *= dt;
            c.projected_trace *= dt;
            c.isotropic *= dt;
            let (_, fit, trace) = &self.fits[i];
            c.residual = fit.map_or(f64::INFINITY, |f| f.residual * dt);
            c.residual_trace = *trace;
            c.rate = fit.map_or(0.0, |f| f.rate);
        }
        Level {
            stats: LevelStats {
                energy: energy * dt,
                free: free * dt,
                rank: rank / m.outputs.len().max(1) as f64,
            },
            candidates,
        }
    }

    /// Adds a task's rows to every sample's projector.
    fn push(&mut self, task: usize) {
        for (s, p) in self.projectors.iter_mut().enumerate() {
            let added = p.add(&self.motion.jacobians[s][task], self.pinv);
            for (i, ju) in self.ju2.iter_mut().enumerate() {
                ju[s] += (&self.motion.jacobians[s][i] * &added.v).norm_squared();
            }
        }
        self.prefix.push(task);
        let level = self.measure();
        self.levels.push(level);
    }

    /// Builds the levels of `prefix`.
    fn reach(&mut self, prefix: &[usize]) {
        let common = self
            .prefix
            .iter()
            .zip(prefix)
            .take_while(|(a, b)| a == b)
            .count();
        if common < self.prefix.len() {
            self.restart();
        }
        for &t in &prefix[self.prefix.len()..] {
            self.push(t);
        }
    }
}

impl Evidence for BatchEvidence<'_> {
    fn dims(&self) -> &[usize] {
        &self.dims
    }

    fn contains(&self, a: usize, b: usize) -> bool {
        (self.contains)(a, b)
    }

    fn joints(&self) -> usize {
        self.motion.increments.first().map_or(0, |v| v.len())
    }

    fn noise(&self) -> NoiseModel {
        self.noise
    }

    fn level(&mut self, prefix: &[usize]) -> Option<LevelStats> {
        self.reach(prefix);
        Some(self.levels[prefix.len()].stats)
    }

    fn candidates(&mut self, prefix: &[usize], out: &mut Vec<CandidateStats>) {
        self.reach(prefix);
        out.clear();
        out.extend_from_slice(&self.levels[prefix.len()].candidates);
    }

    fn subset(&mut self, tasks: &[usize]) -> Option<LevelStats> {
        if let Some(&l) = self.subsets.get(tasks) {
            return Some(l);
        }
        let m = self.motion;
        let n = self.joints();
        // every sample's projector of the subset, its increment projected
        let projectors: Vec<Projector> = m
            .jacobians
            .iter()
            .map(|jac| {
                let mut p = Projector::new(n);
                for &t in tasks {
                    p.add(&jac[t], self.pinv);
                }
                p
            })
            .collect();
        let projected: Vec<DVector<f64>> = m
            .increments
            .iter()
            .enumerate()
            .map(|(j, u)| projectors[j].project(u))
            .collect();
        let (mut energy, mut free, mut rank) = (0.0, 0.0, 0.0);
        let mut r = DVector::zeros(n);
        for (o, &w) in m.outputs.iter().zip(&self.weights) {
            r.fill(0.0);
            for (c, j) in o.kernel.iter().zip(o.first..) {
                r.axpy(*c, &projected[j], 1.0);
            }
            let p = &projectors[o.sample];
            energy += r.norm_squared();
            free += w * (n - p.rank()) as f64;
            rank += p.rank() as f64;
        }
        let l = LevelStats {
            energy: energy * m.dt,
            free: free * m.dt,
            rank: rank / m.outputs.len().max(1) as f64,
        };
        self.subsets.insert(tasks.to_vec(), l);
        Some(l)
    }
}
