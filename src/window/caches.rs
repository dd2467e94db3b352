//! The per-sample caches of the stream: raw samples (Jacobians, chains of
//! projectors, projected increments), outputs (smoothed terms per level),
//! the subsets the selection asks for, and the methods that build, extend,
//! slide and rebuild them.

use std::collections::VecDeque;

use super::fit_sums::GRID;
use super::levels::LevelTerms;
use super::Stream;
use crate::linalg::basis::{self, axpy, dot};
use crate::model::ModelError;
use crate::recognize::noise::{
    measured_velocity_sigma, third_differences, with_quantisation, Filter, NoiseHistogram, DEGREE,
};
use crate::recognize::samples::{camera, fit_signal, jacobian_configuration, Camera};
use crate::recognize::select::LevelStats;
use crate::recognize::velocity::increment_weights;
use crate::recognize::EDGE_GAIN;
use crate::task::place_free_flyer;

/// One raw sample and its caches.
#[derive(Debug, Clone, Default)]
pub(super) struct Raw {
    pub(super) t: f64,
    /// Configuration as received (normalised).
    pub(super) q: Vec<f64>,
    /// Its joints' third differences, once the sample is the fourth of four.
    pub(super) d3: Vec<f64>,
    /// Its measured joint velocities (n; empty without), and their third
    /// differences once it is the fourth of four with some (the measured
    /// velocities' noise estimate).
    pub(super) v: Vec<f64>,
    pub(super) dv: Vec<f64>,
    /// Whether the features, the Jacobians and the chain are made
    /// ([`Stream::evaluate`]).
    pub(super) evaluated: bool,
    /// Every task's `Jᵢ`, stacked in pool order, column-major (rows × n).
    pub(super) jac: Vec<f64>,
    /// Per task `‖Jᵢ‖²_F`.
    pub(super) jn2: Vec<f64>,
    /// Every task's feature (the reference of a segment that starts here).
    pub(super) features: Vec<crate::task::Feature>,
    /// Orthonormal basis of the selected rows, level by level (rank × n).
    pub(super) basis: Vec<f64>,
    /// Rank after each level (index 0: 0).
    pub(super) rank: Vec<usize>,
    /// `J v` for each basis direction (direction-major, rows each).
    pub(super) jv: Vec<f64>,
    /// Per level, per task `‖Jᵢ U_ℓ‖²` ((levels + 1) × tasks).
    pub(super) ju2: Vec<f64>,
    /// The increment to the next sample (n), once known: the angles'
    /// `(qⱼ₊₁ − qⱼ)/dt`, or with measured velocities the sample's own.
    pub(super) u: Vec<f64>,
    /// With measured velocities, the angles' increment to the next sample
    /// (n): the stop test sums the motion into angle changes, whose noise
    /// is the angles' (a sum of measured velocities walks).
    pub(super) w: Vec<f64>,
    /// Per level `P^{A_ℓ} u` (levels × n).
    pub(super) p: Vec<f64>,
    /// Per level `J P^{A_ℓ} u` (levels × rows).
    pub(super) z: Vec<f64>,
    /// Per Gaze task without a scene point ([`Stream::gazes`]), its camera:
    /// the Gaze's rows and feature at another point ([`gaze`](super::gaze)).
    pub(super) cameras: Vec<Camera>,
}

impl Raw {
    /// Adds (`sign > 0`) or removes its third differences, of the angles
    /// and of the measured velocities, in the noise histograms.
    fn count_noise(&self, angles: &mut NoiseHistogram, velocities: &mut NoiseHistogram, sign: f64) {
        for &x in &self.d3 {
            angles.update(x, sign);
        }
        for &x in &self.dv {
            velocities.update(x, sign);
        }
    }

    /// Levels of the chain built (0: nothing selected).
    pub(super) fn chain_levels(&self) -> usize {
        self.rank.len().saturating_sub(1)
    }

    /// Levels whose projected increment is known.
    pub(super) fn projected_levels(&self, n: usize) -> usize {
        self.p.len() / n.max(1)
    }

    /// Keeps the chain and projections up to level `level`.
    pub(super) fn truncate(&mut self, level: usize, n: usize, rows: usize, k: usize) {
        if self.rank.len() > level + 1 {
            self.rank.truncate(level + 1);
            let r = self.rank[level];
            self.basis.truncate(r * n);
            self.jv.truncate(r * rows);
            self.ju2.truncate((level + 1) * k);
        }
        self.p.truncate((level + 1) * n);
        self.z.truncate((level + 1) * rows);
    }
}

/// One output sample: its raw sample, smoothing and terms.
#[derive(Debug, Clone, Default)]
pub(super) struct Out {
    /// Absolute index of its raw sample.
    pub(super) raw: usize,
    pub(super) t: f64,
    /// Its noise variance relative to the centred filter's.
    pub(super) weight: f64,
    /// Where its kernel starts (absolute increment index) and which kernel.
    pub(super) first: usize,
    pub(super) before: usize,
    /// Per level terms.
    pub(super) levels: Vec<LevelTerms>,
    /// Fit signal and its `φ` in the fit moments.
    pub(super) y: Vec<f64>,
    pub(super) phi: [f64; GRID],
    /// Per task `‖Jᵢ‖²_F` (the fit's noise exposure).
    pub(super) jn2: Vec<f64>,
}

/// Scratch buffers.
#[derive(Debug, Clone, Default)]
pub(super) struct Scratch {
    pub(super) task: Vec<f64>,
    pub(super) rows: Vec<f64>,
    pub(super) r: Vec<f64>,
    pub(super) z: Vec<f64>,
    /// A Jacobian configuration.
    pub(super) at: Vec<f64>,
}

/// A raw sample as a subset sees it: basis (dropped once the increment is
/// projected), rank, its projected increment once known, and with measured
/// velocities its projected angle increment ([`Raw::w`], the stop test's).
pub(super) type SubsetRaw = (Vec<f64>, usize, Option<Vec<f64>>, Option<Vec<f64>>);

/// A subset of the pool's tasks whose motion left the minimal explanation
/// asks for ([`Evidence::subset`](crate::recognize::select::Evidence::subset)): kept over the window like a level,
/// each raw sample's projector of the subset and projected increment,
/// each output's smoothed energy.
#[derive(Debug, Clone, Default)]
pub(super) struct Subset {
    pub(super) tasks: Vec<usize>,
    /// Absolute raw index of `raws[0]`; per raw sample: basis, rank, and
    /// its projected increment once known.
    pub(super) raw_base: usize,
    pub(super) raws: VecDeque<Option<SubsetRaw>>,
    /// Per output (aligned with the stream's): its terms, once its
    /// kernel's raw samples are projected.
    pub(super) outs: VecDeque<Option<(f64, f64, f64)>>,
    /// Sums of the outputs' terms, and how many are in.
    pub(super) energy: f64,
    pub(super) free: f64,
    pub(super) rank: f64,
    pub(super) count: usize,
    /// Hypotheses since it was last asked for.
    pub(super) idle: usize,
    /// Whether a rebuild found every raw sample and output made: from then
    /// on it lacks only the newest ones, which a catch-up makes oldest
    /// first ([`Stream::subset_rebuild`]).
    pub(super) complete: bool,
    /// Registered by a selection run ahead, not asked for by a hop since
    /// (a hop that may make everything makes it).
    pub(super) ahead: bool,
}

/// Raw samples' caches of retired subsets freed per sample
/// ([`Stream::free_retired`]).
pub(super) const RETIRED_SHARE: usize = 256;

/// A subset asked for over at most this many outputs is made at once.
pub(super) const EAGER_OUTPUTS: usize = 64;

/// Cache units (one raw sample or output extended by one level, or made
/// for one subset) a call may make.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Budget {
    /// Everything missing.
    All,
    /// At most this many.
    Units(usize),
}

impl Budget {
    /// A setting's units (0: all).
    pub(super) fn units(n: usize) -> Self {
        if n == 0 {
            Budget::All
        } else {
            Budget::Units(n)
        }
    }

    /// Whether a call that spent `spent` units may make one more.
    fn allows(self, spent: usize) -> bool {
        match self {
            Budget::All => true,
            Budget::Units(n) => spent < n,
        }
    }

    /// What is left after `spent` units.
    fn after(self, spent: usize) -> Self {
        match self {
            Budget::All => Budget::All,
            Budget::Units(n) => Budget::Units(n.saturating_sub(spent)),
        }
    }
}

/// Subsets kept at most; one not asked for in this many hypotheses goes.
pub(super) const SUBSETS: usize = 96;
pub(super) const SUBSET_IDLE: usize = 50;

impl Stream {
    /// The joint-angle noise: third differences, or the encoder's rounding.
    pub(super) fn sigma(&self) -> f64 {
        with_quantisation(self.noise.sigma(), self.dequantiser.quantisation())
    }

    /// The third differences of the newest sample's joints, as measured,
    /// join the noise estimate (the oldest raw samples beyond the window
    /// leave it when they go).
    pub(super) fn account_noise(&mut self, newest: usize) {
        let i = newest - self.raw_base;
        let mut d3 = std::mem::take(&mut self.raws[i].d3);
        if self.dequantiser.third_difference(&mut d3) {
            for &x in &d3 {
                self.noise.update(x, 1.0);
            }
        }
        self.raws[i].d3 = d3;
        if i >= 3 && (i - 3..=i).all(|j| !self.raws[j].v.is_empty()) {
            let mut dv = std::mem::take(&mut self.raws[i].dv);
            dv.clear();
            let r = &self.raws;
            dv.extend(third_differences([
                &r[i - 3].v,
                &r[i - 2].v,
                &r[i - 1].v,
                &r[i].v,
            ]));
            for &x in &dv {
                self.velocity_noise.update(x, 1.0);
            }
            self.raws[i].dv = dv;
        }
    }

    /// The measured velocities' noise σ_v (rad/s), the batch's rule.
    pub(super) fn velocity_sigma(&self) -> f64 {
        measured_velocity_sigma(&self.velocity_noise)
    }

    /// Makes raw sample `abs`'s features, Jacobians and chain, if not yet:
    /// the features at its own configuration, the Jacobians at the sample
    /// predicted from the samples before it (both with the free-flyer
    /// placed, the batch's rule,
    /// [`jacobian_configuration`](crate::recognize::samples::jacobian_configuration):
    /// the increment to the next sample carries the sample's noise, which
    /// its projector must not). [`Stream::prepare`] does it between
    /// samples; otherwise the next sample's push does.
    pub(super) fn evaluate(&mut self, abs: usize) -> Result<(), ModelError> {
        let i = abs - self.raw_base;
        if self.raws[i].evaluated {
            return Ok(());
        }
        let mut q = std::mem::take(&mut self.raws[i].q);
        let result = self.update_evaluator(&mut q);
        self.raws[i].q = q;
        result?;
        let k = self.dims.len();
        let raw = &mut self.raws[i];
        raw.features.clear();
        raw.features.extend((0..k).map(|t| *self.ev.feature(t)));
        let mut at = std::mem::take(&mut self.scratch.at);
        let raws = &self.raws;
        jacobian_configuration(
            &self.model,
            &raws[i].q,
            |j| i.checked_sub(j).map(|p| raws[p].q.as_slice()),
            &mut at,
        );
        let result = self.update_evaluator(&mut at);
        self.scratch.at = at;
        result?;
        let rows = self.rows;
        if !self.gazes.is_empty() {
            self.cameras_of(i)?;
        }
        let raw = &mut self.raws[i];
        self.ev.take_stacked(&mut raw.jac);
        raw.jn2.clear();
        raw.jn2.resize(k, 0.0);
        for col in raw.jac.chunks_exact(rows.max(1)) {
            for (t, w) in self.offsets.windows(2).enumerate() {
                raw.jn2[t] += col[w[0]..w[1]].iter().map(|x| x * x).sum::<f64>();
            }
        }
        raw.ju2.clear();
        raw.ju2.resize(k, 0.0);
        raw.evaluated = true;
        // its chain for the cached order (the subsets' projectors are made
        // when they are caught up, [`Stream::subset_rebuild`])
        let order = self.order.clone();
        for &task in &order {
            self.extend_chain(abs, task);
        }
        Ok(())
    }

    /// Raw sample `i`'s (relative index) cameras of the Gaze tasks without
    /// a scene point, the evaluator at its Jacobian configuration
    /// (`self.scratch.at`).
    fn cameras_of(&mut self, i: usize) -> Result<(), ModelError> {
        let mut q = std::mem::take(&mut self.raws[i].q);
        let placed = self.place(&mut q);
        let q_placed = placed.map(|p| p.unwrap_or_else(|| q.clone()));
        self.raws[i].q = q;
        let q_placed = q_placed?;
        let mut at = std::mem::take(&mut self.scratch.at);
        let at_placed = self.place(&mut at).map(|p| p.unwrap_or_else(|| at.clone()));
        self.scratch.at = at;
        let at_placed = at_placed?;
        let mut cameras = std::mem::take(&mut self.raws[i].cameras);
        cameras.clear();
        for &task in &self.gazes {
            let frame = self.pool.tasks[task].frames()[0];
            cameras.push(camera(
                &self.model,
                &mut self.data,
                frame,
                &q_placed,
                &at_placed,
                self.ev.elimination(),
                self.n,
            )?);
        }
        self.raws[i].cameras = cameras;
        Ok(())
    }

    /// The task evaluator at `q`, the free-flyer placed ([`Stream::place`]).
    fn update_evaluator(&mut self, q: &mut [f64]) -> Result<(), ModelError> {
        let placed = self.place(q)?;
        let q = placed.as_deref().unwrap_or(q);
        self.ev.update(&self.model, &self.pool, q, &[])
    }

    /// `q` with the free-flyer placed so that the first contact is where
    /// it was at the session's first sample (`None`: nothing to place).
    pub(super) fn place(&mut self, q: &mut [f64]) -> Result<Option<Vec<f64>>, ModelError> {
        if !self.model.has_free_flyer() || self.pool.contacts.is_empty() {
            return Ok(None);
        }
        let frame = self.pool.contacts[0].contact.frame;
        if self.anchor.is_none() {
            let kin = crate::model::forward_kinematics(&self.model, &mut self.data, q)?;
            self.anchor = Some(kin.frame_placement(frame));
        }
        let mut placed = q.to_vec();
        let anchor = self.anchor.expect("anchor");
        place_free_flyer(
            &self.model,
            &self.pool,
            &mut self.data,
            &mut placed,
            &anchor,
        )?;
        Ok(Some(placed))
    }

    /// Adds one level (task `task`) to raw sample `abs`'s chain: the new
    /// basis directions (eq. 4), `J v` for them, `‖Jᵢ U‖²`, and its
    /// projected increment at the new level if the increment is known.
    pub(super) fn extend_chain(&mut self, abs: usize, task: usize) {
        let (n, rows, k) = (self.n, self.rows, self.dims.len());
        let threshold = self.settings.recognize.pinv.threshold;
        let i = abs - self.raw_base;
        let (a, b) = (self.offsets[task], self.offsets[task + 1]);
        let raw = &mut self.raws[i];
        let level = raw.chain_levels();
        let before = raw.rank[level];
        // the task's rows, row-major, from the column-major stack
        let sc = &mut self.scratch;
        sc.task.clear();
        sc.task.resize((b - a) * n, 0.0);
        for (c, col) in raw.jac.chunks_exact(rows.max(1)).enumerate() {
            for (r, &x) in col[a..b].iter().enumerate() {
                sc.task[r * n + c] = x;
            }
        }
        let added = basis::add_rows(&mut raw.basis, n, &sc.task, threshold, &mut sc.rows);
        raw.rank.push(before + added);
        // J v for the new directions and the level's ‖Jᵢ U‖²
        raw.jv.resize((before + added) * rows, 0.0);
        let prev: Vec<f64> = raw.ju2[level * k..(level + 1) * k].to_vec();
        raw.ju2.extend_from_slice(&prev);
        for d in before..before + added {
            let out = &mut raw.jv[d * rows..(d + 1) * rows];
            out.fill(0.0);
            let v = &raw.basis[d * n..(d + 1) * n];
            for (col, &x) in raw.jac.chunks_exact(rows.max(1)).zip(v) {
                axpy(x, col, out);
            }
            for (t, w) in self.offsets.windows(2).enumerate() {
                raw.ju2[(level + 1) * k + t] += out[w[0]..w[1]].iter().map(|x| x * x).sum::<f64>();
            }
        }
        if raw.projected_levels(n) == level + 1 {
            project_level(raw, n, rows);
        }
    }

    /// The increment from raw sample `abs` to the next, projected at every
    /// level of its chain.
    pub(super) fn increment(&mut self, abs: usize) {
        let (n, rows, f) = (self.n, self.rows, self.first);
        let dt = self.period();
        let i = abs - self.raw_base;
        let Self { raws, scratch, .. } = self;
        scratch.r.clear();
        scratch.r.extend_from_slice(&raws[i + 1].q[f..]);
        let raw = &mut raws[i];
        raw.u.clear();
        raw.w.clear();
        raw.w
            .extend(scratch.r.iter().zip(&raw.q[f..]).map(|(b, a)| (b - a) / dt));
        if self.measured {
            // measured velocities: the "increment" is the sample's own
            // velocity, smoothed by a one-hot kernel ([`Stream::kernel`])
            raw.u.extend_from_slice(&raw.v);
        } else {
            std::mem::swap(&mut raw.u, &mut raw.w);
            raw.w.clear();
        }
        raw.p.clear();
        raw.p.extend_from_slice(&raw.u);
        raw.z.clear();
        raw.z.resize(rows, 0.0);
        for (col, &x) in raw.jac.chunks_exact(rows.max(1)).zip(&raw.u) {
            axpy(x, col, &mut raw.z);
        }
        while raw.projected_levels(n) < raw.chain_levels() + 1 {
            project_level(raw, n, rows);
        }
    }

    /// Whether subset `s` holds all it can of raw sample `abs`: its
    /// projector, and its projected increment once the increment is known.
    pub(super) fn subset_made(&self, s: usize, abs: usize) -> bool {
        let sub = &self.subsets[s];
        match sub.raws.get(abs - sub.raw_base) {
            Some(Some((_, _, p, _))) => p.is_some() || self.raws[abs - self.raw_base].u.is_empty(),
            _ => false,
        }
    }

    /// Subset `s`'s projector at raw sample `abs` (evaluated), and its
    /// projected increment if the increment is known; whether it made
    /// either.
    pub(super) fn subset_raw(&mut self, s: usize, abs: usize) -> bool {
        let (n, rows) = (self.n, self.rows);
        let threshold = self.settings.recognize.pinv.threshold;
        let sub = &self.subsets[s];
        let slot = abs - sub.raw_base;
        if sub.raws[slot].is_some() {
            if self.subset_made(s, abs) {
                return false;
            }
            self.subset_increment(s, abs);
            return true;
        }
        let raw = &self.raws[abs - self.raw_base];
        let mut basis = Vec::new();
        let sc = &mut self.scratch;
        for &task in &sub.tasks {
            let (a, b) = (self.offsets[task], self.offsets[task + 1]);
            sc.task.clear();
            sc.task.resize((b - a) * n, 0.0);
            for (c, col) in raw.jac.chunks_exact(rows.max(1)).enumerate() {
                for (r, &x) in col[a..b].iter().enumerate() {
                    sc.task[r * n + c] = x;
                }
            }
            basis::add_rows(&mut basis, n, &sc.task, threshold, &mut sc.rows);
        }
        let rank = basis.len() / n.max(1);
        self.subsets[s].raws[slot] = Some((basis, rank, None, None));
        if !self.raws[abs - self.raw_base].u.is_empty() {
            self.subset_increment(s, abs);
        }
        true
    }

    /// Subset `s`'s projected increment at raw sample `abs`.
    pub(super) fn subset_increment(&mut self, s: usize, abs: usize) {
        let n = self.n;
        let raw = &self.raws[abs - self.raw_base];
        let sub = &mut self.subsets[s];
        let slot = abs - sub.raw_base;
        if let Some((basis, _, p @ None, pw)) = sub.raws[slot].as_mut() {
            if raw.u.len() == n {
                let project = |u: &[f64]| {
                    let mut v = u.to_vec();
                    for b in basis.chunks_exact(n) {
                        let c = dot(b, &v);
                        axpy(-c, b, &mut v);
                    }
                    v
                };
                *p = Some(project(&raw.u));
                if raw.w.len() == n {
                    *pw = Some(project(&raw.w));
                }
                // the projected increments are all the outputs need
                *basis = Vec::new();
            }
        }
    }

    /// Subset `s`'s terms of output `idx`, if its kernel is projected.
    pub(super) fn subset_output(&mut self, s: usize, idx: usize) -> bool {
        let n = self.n;
        let o = &self.outs[idx];
        let sub = &self.subsets[s];
        if sub.outs[idx].is_some() {
            return false;
        }
        let len = o.before + self.h;
        let Some(kernel) = self.kernels[o.before].as_ref() else {
            return false;
        };
        let own = match sub.raws.get(o.raw - sub.raw_base) {
            Some(Some((_, rank, _, _))) => *rank,
            _ => return false,
        };
        let sc = &mut self.scratch;
        sc.r.clear();
        sc.r.resize(n, 0.0);
        for (c, j) in kernel.1.iter().zip(o.first..o.first + len) {
            match sub.raws.get(j - sub.raw_base) {
                Some(Some((_, _, Some(p), _))) => axpy(*c, p, &mut sc.r),
                _ => return false,
            }
        }
        let term = (dot(&sc.r, &sc.r), o.weight * (n - own) as f64, own as f64);
        let sub = &mut self.subsets[s];
        sub.energy += term.0;
        sub.free += term.1;
        sub.rank += term.2;
        sub.count += 1;
        sub.outs[idx] = Some(term);
        true
    }

    /// Makes subset `s`'s caches over the window, within `budget`; the
    /// units spent. A push leaves the subsets alone (only a selection or
    /// the release test reads them): once complete, a subset is caught up
    /// here, oldest first, with the raw samples and outputs that came since
    /// (whoever asks first: the hop's selection or the work between
    /// samples), so that what it lacks stays the newest.
    pub(super) fn subset_rebuild(&mut self, s: usize, budget: Budget) -> usize {
        let Some(newest) = self.newest() else {
            return 0;
        };
        let nw = self.outs.len();
        // the raw samples the window's outputs (and the next ones) use
        let first = self
            .outs
            .front()
            .map_or(self.segment, |o| o.first)
            .max(self.raw_base);
        if self.subsets[s].complete {
            return self.subset_catch_up(s, first, newest, budget);
        }
        let mut spent = 0;
        for abs in (first..=newest).rev() {
            if !budget.allows(spent) {
                return spent;
            }
            if self.raws[abs - self.raw_base].evaluated && self.subset_raw(s, abs) {
                spent += 1;
            }
        }
        for idx in (0..nw).rev() {
            if !budget.allows(spent) {
                return spent;
            }
            if self.subset_output(s, idx) {
                spent += 1;
            }
        }
        self.subsets[s].complete = self.subsets[s].count == nw;
        spent
    }

    /// Subset `s`, complete, caught up from the oldest raw sample (from
    /// `first` to `newest`) and output it lacks, within `budget`: what it
    /// lacks is the newest, so the next call finds it from the newest back.
    fn subset_catch_up(&mut self, s: usize, first: usize, newest: usize, budget: Budget) -> usize {
        let mut spent = 0;
        // every raw sample but the newest is evaluated (a push evaluates
        // the one before its own)
        let top = newest + 1 - usize::from(!self.raws[newest - self.raw_base].evaluated);
        let mut from = top;
        while from > first && !self.subset_made(s, from - 1) {
            from -= 1;
        }
        for abs in from..top {
            if !budget.allows(spent) {
                return spent;
            }
            if self.subset_raw(s, abs) {
                spent += 1;
            }
        }
        let sub = &self.subsets[s];
        let lacking = sub.outs.iter().rev().take_while(|o| o.is_none()).count();
        for idx in self.outs.len() - lacking..self.outs.len() {
            if !budget.allows(spent) || !self.subset_output(s, idx) {
                return spent;
            }
            spent += 1;
        }
        spent
    }

    /// Subset `tasks`'s motion over the window, if its caches are complete;
    /// registers it otherwise.
    /// `budget`: what the caller may make now; a new subset not made at
    /// once is made by the rebuild between samples ([`Stream::rebuild_until`]).
    pub(super) fn subset_stats(
        &mut self,
        tasks: &[usize],
        dt: f64,
        budget: Budget,
        ahead: bool,
    ) -> Option<LevelStats> {
        let found = self.subsets.iter().position(|s| s.tasks == tasks);
        let s = match found {
            Some(s) => s,
            None => {
                if self.subsets.len() >= SUBSETS {
                    // the least recently asked for gives way, unless every
                    // one is asked for in this hop
                    let (lru, idle) = self
                        .subsets
                        .iter()
                        .enumerate()
                        .map(|(i, s)| (i, s.idle))
                        .max_by_key(|&(_, idle)| idle)
                        .expect("subsets");
                    if idle == 0 {
                        return None;
                    }
                    let gone = self.subsets.swap_remove(lru);
                    self.retired.push(gone);
                }
                self.subsets.push(Subset {
                    tasks: tasks.to_vec(),
                    ahead,
                    raw_base: self.raw_base,
                    raws: self.raws.iter().map(|_| None).collect(),
                    outs: self.outs.iter().map(|_| None).collect(),
                    ..Subset::default()
                });
                let s = self.subsets.len() - 1;
                // at once when there is nothing to hold or little to do
                if budget == Budget::All || self.outs.len() <= EAGER_OUTPUTS {
                    self.subset_rebuild(s, Budget::All);
                }
                s
            }
        };
        let nw = self.outs.len();
        let sub = &self.subsets[s];
        if sub.complete || (budget == Budget::All && sub.ahead && sub.count != nw) {
            // complete: caught up with the samples since (a push leaves
            // them); registered by the selection run ahead, not made yet
            self.subset_rebuild(s, Budget::All);
        }
        let sub = &mut self.subsets[s];
        sub.idle = 0;
        sub.ahead &= ahead;
        (sub.count == nw).then(|| LevelStats {
            energy: sub.energy.max(0.0) * dt,
            free: sub.free.max(0.0) * dt,
            rank: sub.rank / nw.max(1) as f64,
        })
    }

    /// Frees a share ([`RETIRED_SHARE`] raw samples) of the retired
    /// subsets' caches, newest retired first.
    pub(super) fn free_retired(&mut self) {
        let mut left = RETIRED_SHARE;
        while let Some(sub) = self.retired.last_mut() {
            let n = sub.raws.len().min(left);
            sub.raws.drain(..n);
            left -= n;
            if !sub.raws.is_empty() {
                return;
            }
            self.retired.pop();
            if left == 0 {
                return;
            }
        }
    }

    /// Chooses the segment's smoothing from the noise seen so far (the
    /// batch's rule, within the live lag) and its kernels.
    pub(super) fn choose_smoothing(&mut self) -> bool {
        if self.h > 0 {
            return true;
        }
        if self.measured {
            // each output its sample's own velocity (the batch's
            // [`velocity::measured`](crate::recognize::velocity::measured)),
            // one sample after it: its increment slot is filled when the
            // next sample arrives, as a difference's is
            self.h = 1;
            self.centred = Filter::measured();
            self.kernels = vec![Some((1.0, vec![1.0])), Some((1.0, vec![0.0, 1.0]))];
            return true;
        }
        if self.noise.len() < 4 * self.n as u64 || self.raws.len() < 5 {
            return false;
        }
        let dt = self.period();
        // the noise is the sensor's: of this estimate and the last
        // choice's, the one over more values (a window restarted at a
        // jump of the joint angles, a loop back to its start posture,
        // holds few values, a fifth of them the jump's third differences)
        let now = (self.sigma(), self.noise.len());
        let (sigma, values) = match self.smoothing_noise {
            Some(last) if last.1 > now.1 => last,
            _ => now,
        };
        self.smoothing_noise = Some((sigma, values));
        let h = self.settings.recognize.half_width(sigma, dt);
        if !self.source_chosen && self.velocities && self.settings.recognize.use_velocities {
            self.source_chosen = true;
            if self
                .settings
                .recognize
                .prefer_measured(self.velocity_sigma(), sigma, dt)
            {
                self.measured = true;
                self.jump_h = h;
                // the increments held so far become the velocities
                let newest = self.newest().expect("samples");
                for abs in self.raw_base..newest {
                    if !self.raws[abs - self.raw_base].u.is_empty() {
                        self.increment(abs);
                    }
                }
                return self.choose_smoothing();
            }
        }
        self.h = h.max(1);
        self.centred = Filter::centred(self.h);
        self.kernels = vec![None; self.h + 1];
        true
    }

    /// The kernel of an output with `before` samples of its segment before
    /// it (gain, weights on increments); `None` if too noisy.
    pub(super) fn kernel(&mut self, before: usize) -> Option<&(f64, Vec<f64>)> {
        let h = self.h;
        let centred_gain = self.centred.gain;
        let slot = self.kernels[before].get_or_insert_with(|| {
            let f = if before == h {
                Filter::centred(h)
            } else {
                Filter::savitzky_golay(DEGREE, before, h)
            };
            (f.gain, increment_weights(&f))
        });
        (slot.0 <= EDGE_GAIN * centred_gain).then_some(&*slot)
    }

    /// The output of raw sample `newest − h`, if its kernel is complete
    /// and quiet enough; then the window slides.
    pub(super) fn produce(&mut self) {
        if !self.choose_smoothing() {
            return;
        }
        let Some(newest) = self.newest() else {
            return;
        };
        let h = self.h;
        let Some(k) = newest.checked_sub(h) else {
            return;
        };
        let Some(before) = self.next_before(k) else {
            return;
        };
        self.make_output(k, before);
        self.slide();
    }

    /// The `before` of raw sample `k`'s output if it is the next to make:
    /// in the segment and the window, after the newest output.
    fn next_before(&self, k: usize) -> Option<usize> {
        if k < self.segment || k < self.raw_base || self.outs.back().is_some_and(|o| o.raw >= k) {
            return None;
        }
        Some(self.h.min(k - self.segment).min(k - self.raw_base))
    }

    /// Output `k`'s fit signal, from the segment's reference, joined to
    /// the fits: what of an output needs no increment.
    pub(super) fn begin_output(&mut self, k: usize) -> Out {
        let mut o = self.spare_outs.pop().unwrap_or_default();
        o.raw = k;
        o.t = self.raw(k).t;
        self.spare_terms.append(&mut o.levels);
        if self.reference.is_none() {
            self.reference = Some(self.raw(k).features.clone());
        }
        o.y.clear();
        o.y.resize(self.rows, 0.0);
        let reference = self.reference.as_ref().expect("reference");
        let raw = &self.raws[k - self.raw_base];
        for (t, w) in self.offsets.windows(2).enumerate() {
            fit_signal(&raw.features[t], &reference[t], &mut o.y[w[0]..w[1]]);
        }
        o.phi = self.fits.push(o.t, &o.y);
        o
    }

    /// Makes and accounts the output of raw sample `k` with `before`
    /// (begun between samples, [`Stream::next_output_ahead`], or now).
    pub(super) fn make_output(&mut self, k: usize, before: usize) {
        let Some(&(gain, _)) = self.kernel(before) else {
            return;
        };
        if !self.raw(k).evaluated {
            return;
        }
        let mut o = match self.next_out.take() {
            Some(o) if o.raw == k => o,
            ahead => {
                // an output begun ahead is always the next one made (a
                // restart, which could skip it, clears the fits with it)
                assert!(ahead.is_none(), "output {k} made after one begun ahead");
                self.begin_output(k)
            }
        };
        o.weight = gain / self.centred.gain;
        o.first = k - before;
        o.before = before;
        o.jn2.clear();
        o.jn2.extend_from_slice(&self.raw(k).jn2);
        self.weight_sum += o.weight;
        self.weight_sq += o.weight * o.weight;
        for (s, x) in self.jn2_sum.iter_mut().zip(&o.jn2) {
            *s += x;
        }
        self.outs.push_back(o);
        let idx = self.outs.len() - 1;
        while self.extend_output(idx) {}
        for sub in &mut self.subsets {
            sub.outs.push_back(None);
        }
    }

    /// Adds the next level's terms to output `idx` if its kernel's raw
    /// samples have it; whether it did.
    pub(super) fn extend_output(&mut self, idx: usize) -> bool {
        let depth = self.order.len() + 1;
        let (n, rows) = (self.n, self.rows);
        let o = &self.outs[idx];
        let level = o.levels.len();
        if level >= depth {
            return false;
        }
        let len = o.before + self.h;
        let (first, own) = (o.first, o.raw);
        let ready = (first..first + len).all(|j| {
            let r = &self.raws[j - self.raw_base];
            r.projected_levels(n) > level && r.chain_levels() >= level
        });
        if !ready || self.raws[own - self.raw_base].chain_levels() < level {
            return false;
        }
        let Some((_, kernel)) = self.kernels[o.before].as_ref() else {
            return false;
        };
        let sc = &mut self.scratch;
        sc.r.clear();
        sc.r.resize(n, 0.0);
        sc.z.clear();
        sc.z.resize(rows, 0.0);
        for (c, j) in kernel.iter().zip(first..) {
            let r = &self.raws[j - self.raw_base];
            axpy(*c, &r.p[level * n..(level + 1) * n], &mut sc.r);
            axpy(*c, &r.z[level * rows..(level + 1) * rows], &mut sc.z);
        }
        let k = self.dims.len();
        let raw = &self.raws[own - self.raw_base];
        let norm = dot(&sc.r, &sc.r);
        let rank = raw.rank[level] as f64;
        let w = self.outs[idx].weight;
        let mut terms = self.spare_terms.pop().unwrap_or_default();
        terms.norm = norm;
        terms.free = w * (n as f64 - rank);
        terms.rank = rank;
        terms.den.clear();
        terms.trace.clear();
        terms.iso.clear();
        for (t, win) in self.offsets.windows(2).enumerate() {
            let zt = &sc.z[win[0]..win[1]];
            terms.den.push(dot(zt, zt));
            terms
                .trace
                .push(w * (raw.jn2[t] - raw.ju2[level * k + t]).max(0.0));
            terms.iso.push(raw.jn2[t] / n.max(1) as f64 * norm);
        }
        self.sums.add(level, &terms, 1.0);
        self.outs[idx].levels.push(terms);
        true
    }

    /// Drops the outputs older than the window, and the raw samples no
    /// output, switch test or noise estimate needs any more.
    pub(super) fn slide(&mut self) {
        let Some(t) = self.outs.back().map(|o| o.t) else {
            return;
        };
        self.slide_outputs(t);
        self.slide_raws();
    }

    /// Does between samples what the next push's output (of raw sample
    /// `newest + 1 − h`, whose stamp and features are known) needs no
    /// sample for: the outputs it pushes out of the window leave, with the
    /// subsets' raw samples older than the outputs left use, and its fit
    /// signal joins the fits ([`Stream::begin_output`]). The next push
    /// then slides out raw samples only, and its hop finds the fits made.
    /// Between samples the window is one output short of its length, and
    /// the fits one output ahead of the window.
    pub(super) fn next_output_ahead(&mut self) {
        if self.next_out.is_some() {
            return;
        }
        let Some(newest) = self.newest() else {
            return;
        };
        let h = self.h;
        if h == 0 || newest + 1 < h {
            return;
        }
        let k = newest + 1 - h;
        let Some(before) = self.next_before(k) else {
            return;
        };
        if !self.raw(k).evaluated || self.kernel(before).is_none() {
            return;
        }
        self.slide_outputs(self.raw(k).t);
        let first = self.outs.front().map_or(k - before, |o| o.first);
        self.drop_subset_raws(first);
        let o = self.begin_output(k);
        self.next_out = Some(o);
    }

    /// Drops the outputs older than the window before an output at `t`.
    fn slide_outputs(&mut self, t: f64) {
        while self
            .outs
            .front()
            .is_some_and(|f| t - f.t > self.settings.window + 1e-9)
        {
            let o = self.outs.pop_front().expect("front");
            self.unaccount(&o);
            self.spare_outs.push(o);
            for sub in &mut self.subsets {
                if let Some(Some((e, f, r))) = sub.outs.pop_front() {
                    sub.energy -= e;
                    sub.free -= f;
                    sub.rank -= r;
                    sub.count -= 1;
                }
            }
        }
    }

    /// Drops the raw samples no output, switch test or noise estimate
    /// needs any more.
    fn slide_raws(&mut self) {
        let newest = self.newest().expect("a sample");
        // the raw samples of the window's outputs (of the segment, before
        // its first output), and those of the velocity-jump test
        let keep_from = self
            .outs
            .front()
            .map_or(self.segment.max(self.raw_base), |o| o.first)
            .min(newest.saturating_sub(4 * self.jump_block() + 3));
        let leaving = keep_from
            .saturating_sub(self.raw_base)
            .min(self.raws.len() - 1);
        // after a restart most of the window leaves at once: counting
        // what stays is then the shorter way (and exact: the histograms
        // hold the third differences of the raw samples kept, no others)
        let recount = leaving > self.raws.len() - leaving;
        if recount {
            self.noise.clear();
            self.velocity_noise.clear();
            for r in self.raws.range(leaving..) {
                r.count_noise(&mut self.noise, &mut self.velocity_noise, 1.0);
            }
        }
        for _ in 0..leaving {
            let r = self.raws.pop_front().expect("front");
            if !recount {
                r.count_noise(&mut self.noise, &mut self.velocity_noise, -1.0);
            }
            self.spare_raws.push(r);
            self.raw_base += 1;
        }
        self.drop_subset_raws(self.raw_base);
    }

    /// Drops the subsets' raw samples before absolute index `abs`.
    fn drop_subset_raws(&mut self, abs: usize) {
        for sub in &mut self.subsets {
            let gone = abs.saturating_sub(sub.raw_base);
            sub.raws.drain(..gone.min(sub.raws.len()));
            sub.raw_base += gone;
        }
    }

    pub(super) fn unaccount(&mut self, o: &Out) {
        for (l, terms) in o.levels.iter().enumerate() {
            self.sums.add(l, terms, -1.0);
        }
        self.fits.pop(&o.phi, &o.y);
        self.weight_sum -= o.weight;
        self.weight_sq -= o.weight * o.weight;
        for (s, x) in self.jn2_sum.iter_mut().zip(&o.jn2) {
            *s -= x;
        }
    }

    /// Extends raw samples and outputs to the cached order, newest first,
    /// then the subsets' caches, within `budget`, stopping before a unit
    /// once `stop()` is true (a real-time caller's next sample has come,
    /// [`Stream::prepare_until`]).
    pub(super) fn rebuild_until(&mut self, budget: Budget, stop: &mut dyn FnMut() -> bool) {
        let depth = self.order.len();
        let mut spent = 0;
        let mut within = |spent: usize| budget.allows(spent) && !stop();
        let order = self.order.clone();
        let newest = match self.newest() {
            Some(n) => n,
            None => return,
        };
        for abs in (self.raw_base..=newest).rev() {
            if !within(spent) {
                return;
            }
            let r = &self.raws[abs - self.raw_base];
            if !r.evaluated {
                continue;
            }
            let mut l = r.chain_levels();
            while l < depth && within(spent) {
                self.extend_chain(abs, order[l]);
                l += 1;
                spent += 1;
            }
        }
        for idx in (0..self.outs.len()).rev() {
            while self.outs[idx].levels.len() <= depth && within(spent) {
                if !self.extend_output(idx) {
                    break;
                }
                spent += 1;
            }
            if !within(spent) {
                return;
            }
        }
        for s in 0..self.subsets.len() {
            spent += self.subset_rebuild(s, budget.after(spent));
            if !within(spent) {
                return;
            }
        }
    }

    /// Replaces the cached levels from `level` on by one level for `task`.
    pub(super) fn set_level(&mut self, level: usize, task: usize) {
        let (n, rows, k) = (self.n, self.rows, self.dims.len());
        self.order.truncate(level);
        self.order.push(task);
        self.sums.truncate(level + 1);
        for r in self.raws.iter_mut() {
            r.truncate(level, n, rows, k);
        }
        for o in self.outs.iter_mut() {
            self.spare_terms
                .extend(o.levels.drain((level + 1).min(o.levels.len())..));
        }
    }
}

/// Raw sample's projected increment at its next level, from the level
/// below: `P^{A_ℓ+1} u = P^{A_ℓ} u − V Vᵀ P^{A_ℓ} u` over the level's new
/// directions `V`, and `J P^{A_ℓ+1} u` through `J V` (no product by `J`).
pub(super) fn project_level(raw: &mut Raw, n: usize, rows: usize) {
    let level = raw.projected_levels(n) - 1;
    let (from, to) = (raw.rank[level], raw.rank[level + 1]);
    raw.p.extend_from_within(level * n..(level + 1) * n);
    raw.z.extend_from_within(level * rows..(level + 1) * rows);
    let (p, z) = (
        &mut raw.p[(level + 1) * n..],
        &mut raw.z[(level + 1) * rows..],
    );
    for d in from..to {
        let v = &raw.basis[d * n..(d + 1) * n];
        let c = dot(v, p);
        axpy(-c, v, p);
        axpy(-c, &raw.jv[d * rows..(d + 1) * rows], z);
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::super::fit_sums::FitWindow;
    use super::super::FIT_BLOCK;
    use super::*;

    /// Sample `i` of a smooth motion of every joint, 200 Hz: its time and
    /// configuration.
    pub(in crate::window) fn moving_sample(s: &Stream, i: usize) -> (f64, Vec<f64>) {
        let t = i as f64 * 0.005;
        let mut q = crate::model::neutral(&s.model);
        for (j, v) in q[s.first..].iter_mut().enumerate() {
            *v += 0.3 * (t * (1.0 + 0.1 * j as f64)).sin();
        }
        (t, q)
    }

    /// A stream on [`moving_sample`]'s motion, `samples` samples pushed,
    /// each prepared (as the daemon does).
    pub(in crate::window) fn moving_stream(
        samples: usize,
    ) -> (Stream, impl Fn(&mut Stream, usize)) {
        let model = crate::robot::Robot::hrp2().model;
        let pool = crate::task::Pool::humanoid(&model).unwrap();
        let settings = super::super::StreamSettings {
            detect_switches: false,
            ..Default::default()
        };
        let mut s = Stream::new(model, pool, settings);
        let push = |s: &mut Stream, i: usize| {
            let (t, q) = moving_sample(s, i);
            s.push(t, &q).expect("a valid sample");
            s.prepare();
        };
        for i in 0..samples {
            push(&mut s, i);
        }
        (s, push)
    }

    /// A subset made once is caught up with the samples since whenever it
    /// is asked for or the work between samples comes to it, never
    /// rebuilt: after 300 more samples it holds what a subset made from
    /// scratch over the same window holds.
    #[test]
    fn a_complete_subset_stays_complete() {
        let (mut s, push) = moving_stream(100);
        let tasks = [0, 2];
        let dt = s.period();
        assert!(
            s.subset_stats(&tasks, dt, Budget::All, false).is_some(),
            "made at once"
        );
        for i in 100..400 {
            push(&mut s, i);
            // asked for (kept), not made: it is there
            let _ = s.subset_stats(&tasks, dt, Budget::Units(48), false);
        }
        let kept = s
            .subsets
            .iter()
            .position(|x| x.tasks == tasks)
            .expect("kept");
        assert!(s.subsets[kept].complete);
        let (energy, count) = (s.subsets[kept].energy, s.subsets[kept].count);
        assert_eq!(count, s.outs.len());
        s.subsets.swap_remove(kept);
        let fresh = s
            .subset_stats(&tasks, dt, Budget::All, false)
            .expect("made at once");
        assert_eq!(s.subsets.last().expect("fresh").count, count);
        assert!(
            (fresh.energy - energy.max(0.0) * dt).abs() <= 1e-9 * fresh.energy,
            "{} vs {}",
            fresh.energy,
            energy * dt
        );
    }

    /// A push leaves a complete subset alone (only a selection or the
    /// release test reads it); whoever asks for it next catches it up to
    /// what a subset made from scratch over the same window holds.
    #[test]
    fn a_push_leaves_a_complete_subset_to_whoever_asks() {
        let (mut s, _) = moving_stream(100);
        let tasks = [0, 2];
        let dt = s.period();
        assert!(s.subset_stats(&tasks, dt, Budget::All, false).is_some());
        for i in 100..103 {
            let (t, q) = moving_sample(&s, i);
            s.push(t, &q).expect("a valid sample");
        }
        let kept = s
            .subsets
            .iter()
            .position(|x| x.tasks == tasks)
            .expect("kept");
        let nw = s.outs.len();
        assert!(s.subsets[kept].count < nw, "the pushes made none of it");
        let caught = s
            .subset_stats(&tasks, dt, Budget::Units(1), false)
            .expect("caught up whatever the budget");
        assert_eq!(s.subsets[kept].count, nw);
        s.subsets.swap_remove(kept);
        let fresh = s
            .subset_stats(&tasks, dt, Budget::All, false)
            .expect("made at once");
        assert!(
            (fresh.energy - caught.energy).abs() <= 1e-9 * fresh.energy,
            "{} vs {}",
            fresh.energy,
            caught.energy
        );
        assert_eq!(fresh.rank, caught.rank);
    }

    /// The work between samples drops the outputs that the next sample's
    /// output pushes out of the window and puts that output's fit signal
    /// in the fits: the next push slides none out and leaves the fits as
    /// they are, the window whole (every output within its length of the
    /// newest, and no more) with its sums and fits those of its outputs
    /// (the fits to 1e-6: one output more or less moves them by about
    /// 1/200 here, the removals' rounding by far less).
    #[test]
    fn between_samples_the_window_is_made_ready_for_the_next_output() {
        let (mut s, _) = moving_stream(300);
        let fits = s.fits.generation();
        assert_eq!(s.fitted.0, fits, "the fits made between samples");
        let (dt, window) = (s.period(), s.settings.window);
        let next = s.raw(s.newest().expect("samples") + 1 - s.h).t;
        assert!(
            s.outs.iter().all(|o| next - o.t <= window + 1e-9),
            "between samples, the next output's window"
        );
        let before = s.outs.len();
        let (t, q) = moving_sample(&s, 300);
        s.push(t, &q).expect("a valid sample");
        assert_eq!(s.outs.len(), before + 1, "the push slid none out");
        let (front, back) = (s.outs[0].t, s.outs[s.outs.len() - 1].t);
        assert!(back - front <= window + 1e-9, "none older than the window");
        assert!(back - (front - dt) > window + 1e-9, "none missing");
        let nw = s.outs.len();
        assert_eq!(s.sums.count(0), nw);
        let energy: f64 = s.outs.iter().map(|o| o.levels[0].norm).sum::<f64>() * dt;
        let summed = s.sums.level(0, nw, dt).energy;
        assert!(
            (summed - energy).abs() <= 1e-9 * energy,
            "{summed} vs {energy}"
        );
        assert_eq!(s.fits.generation(), fits, "the push left the fits alone");
        let mut direct = FitWindow::new(&s.dims, FIT_BLOCK);
        for o in &s.outs {
            direct.push(o.t, &o.y);
        }
        let grid = super::super::fit_sums::rates();
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-6 * b.abs();
        for (t, (f, d)) in s.window_fits(dt).iter().zip(direct.merged()).enumerate() {
            let d = d.fit(&grid).expect("a fit");
            assert!(
                close(f.0, d.residual * dt) && close(f.1, d.rate),
                "task {t}: {f:?} vs {d:?}"
            );
        }
    }

    /// Two levels of orthonormal directions over `n = 4` joints: `project_level`
    /// gives `u − V Vᵀ u` over every direction so far, and `J` of it through
    /// the cached `J v`.
    #[test]
    fn project_level_matches_a_direct_projection() {
        let (n, rows) = (4, 3);
        let s2 = 0.5f64.sqrt();
        let s3 = (1.0f64 / 3.0).sqrt();
        let basis = vec![
            s2, s2, 0.0, 0.0, // level 1
            0.0, 0.0, 1.0, 0.0, // level 1
            s3, -s3, 0.0, s3, // level 2
        ];
        // J column-major (rows × n)
        let jac: Vec<f64> = (0..rows * n)
            .map(|i| (i as f64 * 0.7).sin() + 0.3)
            .collect();
        let j_times = |x: &[f64]| {
            let mut out = vec![0.0; rows];
            for (col, &c) in jac.chunks_exact(rows).zip(x) {
                axpy(c, col, &mut out);
            }
            out
        };
        let jv: Vec<f64> = basis.chunks_exact(n).flat_map(j_times).collect();
        let u = vec![0.4, -1.3, 2.0, 0.9];
        let mut raw = Raw {
            jac: jac.clone(),
            basis: basis.clone(),
            rank: vec![0, 2, 3],
            jv,
            u: u.clone(),
            p: u.clone(),
            z: j_times(&u),
            ..Raw::default()
        };
        project_level(&mut raw, n, rows);
        project_level(&mut raw, n, rows);
        assert_eq!(raw.projected_levels(n), 3);
        for (level, directions) in [(1, 2), (2, 3)] {
            let mut direct = u.clone();
            for v in basis.chunks_exact(n).take(directions) {
                let c = dot(v, &u);
                axpy(-c, v, &mut direct);
            }
            let p = &raw.p[level * n..(level + 1) * n];
            let z = &raw.z[level * rows..(level + 1) * rows];
            for (a, b) in p.iter().zip(&direct) {
                assert!((a - b).abs() < 1e-12, "level {level}: {p:?} vs {direct:?}");
            }
            for (a, b) in z.iter().zip(&j_times(&direct)) {
                assert!((a - b).abs() < 1e-12, "level {level}: {z:?}");
            }
        }
        // the level-0 projection is untouched, and the last one is orthogonal
        assert_eq!(&raw.p[..n], &u[..]);
        let last = &raw.p[2 * n..];
        for v in basis.chunks_exact(n) {
            assert!(dot(v, last).abs() < 1e-12);
        }
    }
}
