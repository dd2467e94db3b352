//! The streaming form of the recogniser: samples arrive one by one, a
//! rolling window of the most recent ones is kept, and every hop the
//! selection (Algorithm 1) runs over the window and yields a [`Hypothesis`].
//!
//! What a hop needs is cached per sample when the sample arrives, in a ring
//! buffer, so that sliding the window costs only the new samples:
//! - every pool task's velocity Jacobian `Jᵢ` and task velocity `Jᵢ q̇`;
//! - for each prefix `A_ℓ` of the current hypothesis (its selection order),
//!   the projector `P^{A_ℓ}` (eq. 4, as an orthonormal basis), the energies
//!   `‖Jᵢ P^{A_ℓ} q̇‖²` that normalise every candidate's residue, and
//!   `‖P^{A_ℓ} q̇‖²` for the stop criterion — kept as running sums;
//! - running sums from which each candidate's exponential fit (eq. 8) over
//!   the window follows in constant time on a grid of rates ([`fit_sums`]).
//!
//! The compensation of eq. (9) uses the observed motion of the selected
//! tasks here, so a candidate's observed trajectory is `Jᵢ q̇` and its fit
//! does not change with the prefix (the batch recogniser, `revctl analyze`,
//! uses the fitted models; README compares the two). When the selection
//! order changes at level ℓ, the levels from ℓ on are recomputed over the
//! window (stale), once.
//!
//! Task switches: when the motion left unexplained by the hypothesis over
//! the newest samples rises above the stop threshold's rate, the window is
//! restarted there, so that one model is not fitted across a switch.
//!
//! Pure: time is passed in with each sample, nothing here reads a clock.

mod fit_sums;

use std::collections::VecDeque;

use nalgebra::{DMatrix, DVector};

use crate::model::{forward_kinematics, Data, Model, ModelError};
use crate::recognize::projector::Projector;
use crate::recognize::velocity::savitzky_golay_weights;
use crate::recognize::Settings;
use crate::task::{Evaluator, Pool};
use fit_sums::{FitSums, GRID};

/// Settings of the streaming recogniser.
#[derive(Debug, Clone, Copy)]
pub struct StreamSettings {
    /// Window length (s).
    pub window: f64,
    /// A hypothesis every `hop` samples.
    pub hop: usize,
    /// The recogniser's settings.
    pub recognize: Settings,
    /// Restart the window where the active task set changes.
    pub detect_switches: bool,
    /// Savitzky–Golay window for velocities (s); 0: central differences.
    pub smooth: f64,
    /// Fewest samples in the window for a hypothesis.
    pub min_samples: usize,
    /// A time step this many times the previous one (or > 0.5 s) restarts the stream.
    pub gap_factor: f64,
}

impl Default for StreamSettings {
    fn default() -> Self {
        Self {
            window: 1.0,
            hop: 1,
            recognize: Settings::default(),
            detect_switches: true,
            smooth: 0.0,
            min_samples: 20,
            gap_factor: 20.0,
        }
    }
}

/// Why a sample was refused; the stream is unchanged.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SampleError {
    /// Wrong number of coordinates, NaN, bad quaternion.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// Time not after the previous sample's.
    #[error("time {t} s does not increase (previous sample at {previous} s)")]
    TimeNotIncreasing {
        /// This sample's time.
        t: f64,
        /// The previous sample's.
        previous: f64,
    },
}

/// The rolling hypothesis of the active task set.
#[derive(Debug, Clone, PartialEq)]
pub struct Hypothesis {
    /// Time of the newest sample used (s).
    pub stamp: f64,
    /// Window start and end (s).
    pub window: (f64, f64),
    /// Active tasks (pool indices), minimal explanation, in selection order.
    pub active: Vec<usize>,
    /// Their residues.
    pub residues: Vec<f64>,
    /// Their fitted gains.
    pub gains: Vec<f64>,
    /// Motion norm after each selection.
    pub norms_after: Vec<f64>,
    /// `∫‖q̇‖² dt` over the window.
    pub norm_initial: f64,
    /// `∫‖P q̇‖² dt` after all selections.
    pub norm_final: f64,
    /// Samples in the window.
    pub samples: usize,
    /// Whether the window was restarted at a task switch since the last hypothesis.
    pub switched: bool,
}

/// A cached selection order is kept while its task scores within this
/// factor of the best candidate.
const HYSTERESIS: f64 = 10.0;

/// A window whose motion rate falls below this fraction of the peak rate
/// since the last (re)start holds the previous hypothesis: the robot has
/// converged and there is nothing new to explain.
const STILL: f64 = 1e-2;

/// The fit sums' time origin moves to the window start once it is this far
/// behind (s): a full recomputation of the sums, so rare; with rates up to
/// `fit_sums::RATE_MAX` the sums then span at most e^(RATE_MAX·(window +
/// REBASE)) and stay well conditioned.
const REBASE: f64 = 0.5;

/// A relative change of the joint velocity between two samples above this
/// marks a task switch (an exponential decreases by λ·dt per sample, ~2 %
/// at λ = 4/s and 200 Hz; a task added or released changes it by O(1)).
const JUMP: f64 = 0.15;

/// One sample of the window with everything the hop needs.
#[derive(Debug, Clone)]
struct Entry {
    t: f64,
    /// Per task: `Jᵢ` (m × n).
    jac: Vec<DMatrix<f64>>,
    /// Per task: `Jᵢ q̇`.
    y: Vec<Vec<f64>>,
    /// Per task: `‖Jᵢ‖²_F / n`.
    jn2: Vec<f64>,
    qdot: DVector<f64>,
    /// Basis of the selected rows, appended level by level.
    proj: Projector,
    /// Rank after each level (index 0: 0).
    rank: Vec<usize>,
    /// `‖P^{A_ℓ} q̇‖²` per level (index 0: `‖q̇‖²`).
    norm: Vec<f64>,
    /// `‖Jᵢ P^{A_ℓ} q̇‖²` per level, per task.
    den: Vec<Vec<f64>>,
    /// Mean `|Δ²q|` over the joints at this sample (noise statistic).
    d2: f64,
}

/// The streaming recogniser.
#[derive(Debug)]
pub struct Stream {
    model: Model,
    pool: Pool,
    settings: StreamSettings,
    data: Data,
    ev: Evaluator,
    n: usize,
    first: usize,
    rates: [f64; GRID],
    /// Samples waiting for their smoothed velocity (t, q).
    raw: VecDeque<(f64, Vec<f64>)>,
    window: VecDeque<Entry>,
    /// The hypothesis' selection order: the cached levels.
    order: Vec<usize>,
    sum_norm: Vec<f64>,
    sum_den: Vec<Vec<f64>>,
    sum_iso: Vec<Vec<f64>>,
    sum_rank: Vec<f64>,
    sum_d2: f64,
    fits: Vec<FitSums>,
    t_ref: f64,
    last_t: Option<f64>,
    last_step: Option<f64>,
    since_hop: usize,
    switched: bool,
    switches: u64,
    peak_rate: f64,
    last: Option<Hypothesis>,
}

impl Stream {
    /// A stream for a robot model and task pool.
    pub fn new(model: Model, pool: Pool, settings: StreamSettings) -> Self {
        let data = Data::new(&model);
        let ev = Evaluator::new(&model, &pool);
        let n = ev.n();
        let first = if model.has_free_flyer() { 7 } else { 0 };
        let fits = pool.tasks.iter().map(|t| FitSums::new(t.dim)).collect();
        let k = pool.tasks.len();
        Self {
            model,
            pool,
            settings,
            data,
            ev,
            n,
            first,
            rates: fit_sums::rates(),
            raw: VecDeque::new(),
            window: VecDeque::new(),
            order: Vec::new(),
            sum_norm: vec![0.0],
            sum_den: vec![vec![0.0; k]],
            sum_iso: vec![vec![0.0; k]],
            sum_rank: vec![0.0],
            sum_d2: 0.0,
            fits,
            t_ref: 0.0,
            last_t: None,
            last_step: None,
            since_hop: 0,
            switched: false,
            switches: 0,
            peak_rate: 0.0,
            last: None,
        }
    }

    /// The model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The pool.
    pub fn pool(&self) -> &Pool {
        &self.pool
    }

    /// Window restarts at detected task switches so far.
    pub fn switches(&self) -> u64 {
        self.switches
    }

    /// Forgets every sample (e.g. the controller restarted).
    pub fn reset(&mut self) {
        self.raw.clear();
        self.restart_window();
        self.last_t = None;
        self.last_step = None;
        self.since_hop = 0;
    }

    fn restart_window(&mut self) {
        self.window.clear();
        self.order.clear();
        let k = self.pool.tasks.len();
        self.sum_norm = vec![0.0];
        self.sum_den = vec![vec![0.0; k]];
        self.sum_iso = vec![vec![0.0; k]];
        self.sum_rank = vec![0.0];
        self.sum_d2 = 0.0;
        self.peak_rate = 0.0;
        self.last = None;
        for f in &mut self.fits {
            f.clear();
        }
    }

    /// Samples in the window.
    pub fn len(&self) -> usize {
        self.window.len()
    }

    /// Whether the window is empty.
    pub fn is_empty(&self) -> bool {
        self.window.is_empty()
    }

    /// Validates a sample without adding it.
    pub fn validate(&mut self, t: f64, q: &[f64]) -> Result<(), SampleError> {
        if !t.is_finite() {
            return Err(SampleError::TimeNotIncreasing {
                t,
                previous: self.last_t.unwrap_or(f64::NEG_INFINITY),
            });
        }
        if let Some(previous) = self.last_t {
            if t.partial_cmp(&previous) != Some(std::cmp::Ordering::Greater) {
                return Err(SampleError::TimeNotIncreasing { t, previous });
            }
        }
        forward_kinematics(&self.model, &mut self.data, q)?;
        Ok(())
    }

    fn half_width(&self, dt: f64) -> usize {
        if self.settings.smooth <= 0.0 {
            1
        } else {
            ((self.settings.smooth / dt / 2.0).round() as usize).max(1)
        }
    }

    /// Adds a sample at time `t` (s); every hop returns a new hypothesis.
    pub fn push(&mut self, t: f64, q: &[f64]) -> Result<Option<Hypothesis>, SampleError> {
        self.validate(t, q)?;
        if let (Some(prev), Some(step)) = (self.last_t, self.last_step) {
            let gap = t - prev;
            if gap > 0.5 || gap > self.settings.gap_factor * step {
                self.reset();
            }
        }
        if let Some(prev) = self.last_t {
            self.last_step = Some(t - prev);
        }
        self.last_t = Some(t);
        let mut q = q.to_vec();
        crate::model::normalize(&self.model, &mut q);
        self.raw.push_back((t, q));
        let dt = self.last_step.unwrap_or(0.0);
        if dt > 0.0 {
            let h = self.half_width(dt);
            while self.raw.len() > 2 * h + 1 {
                self.raw.pop_front();
            }
            if self.raw.len() == 2 * h + 1 {
                self.ingest(h)?;
            }
        }
        self.since_hop += 1;
        if self.since_hop < self.settings.hop.max(1) {
            return Ok(None);
        }
        self.since_hop = 0;
        Ok(self.hypothesis())
    }

    /// The centre sample of `raw` gets its velocity and joins the window.
    fn ingest(&mut self, h: usize) -> Result<(), SampleError> {
        let w = savitzky_golay_weights(h);
        let (t0, t1) = (self.raw[0].0, self.raw[2 * h].0);
        let dt = (t1 - t0) / (2 * h) as f64;
        let (t, qc) = (self.raw[h].0, self.raw[h].1.clone());
        let first = self.first;
        let mut qdot = DVector::zeros(self.n);
        for (k, wk) in w.iter().enumerate() {
            for (i, x) in self.raw[k].1[first..].iter().enumerate() {
                qdot[i] += wk * x / dt;
            }
        }
        let d2 = {
            let (a, b, c) = (
                &self.raw[h - 1].1[first..],
                &self.raw[h].1[first..],
                &self.raw[h + 1].1[first..],
            );
            a.iter()
                .zip(b)
                .zip(c)
                .map(|((x, y), z)| (z - 2.0 * y + x).abs())
                .sum::<f64>()
                / self.n.max(1) as f64
        };
        self.ev.update(&self.model, &self.pool, &qc, &[])?;
        let k = self.pool.tasks.len();
        let jac: Vec<DMatrix<f64>> = (0..k)
            .map(|i| self.ev.velocity_jacobian(i).clone())
            .collect();
        let y: Vec<Vec<f64>> = jac
            .iter()
            .map(|j| (j * &qdot).as_slice().to_vec())
            .collect();
        let jn2: Vec<f64> = jac
            .iter()
            .map(|j| j.norm_squared() / self.n as f64)
            .collect();
        let mut e = Entry {
            t,
            jac,
            y,
            jn2,
            qdot: qdot.clone(),
            proj: Projector::new(self.n),
            rank: vec![0],
            norm: vec![qdot.norm_squared()],
            den: Vec::new(),
            d2,
        };
        e.den
            .push(e.jac.iter().map(|j| (j * &qdot).norm_squared()).collect());
        for &task in &self.order {
            extend(&mut e, task, self.settings.recognize.pinv);
        }
        // a task onset or release makes the commanded velocity jump: restart there
        if self.settings.detect_switches {
            if let Some(prev) = self.window.back() {
                let jump = (&e.qdot - &prev.qdot).norm();
                let scale = prev.qdot.norm().max(e.qdot.norm());
                if scale > 1e-9 && jump > JUMP * scale {
                    self.restart_window();
                    self.switched = true;
                    self.switches += 1;
                    e.proj.truncate(0);
                    e.rank.truncate(1);
                    e.norm.truncate(1);
                    e.den.truncate(1);
                }
            }
        }
        // slide: drop samples older than the window
        while let Some(front) = self.window.front() {
            if t - front.t > self.settings.window + 1e-9 {
                let old = self.window.pop_front().expect("front");
                self.account(&old, -1.0);
            } else {
                break;
            }
        }
        if self.window.is_empty() {
            self.t_ref = t;
        }
        self.account(&e, 1.0);
        self.window.push_back(e);
        // keep the fit sums well conditioned
        if let Some(front) = self.window.front() {
            if front.t - self.t_ref > REBASE {
                self.t_ref = front.t;
                self.rebuild_fits();
            }
        }
        Ok(())
    }

    fn phi(&self, t: f64) -> [f64; GRID] {
        let x = t - self.t_ref;
        std::array::from_fn(|g| (-self.rates[g] * x).exp())
    }

    /// Adds (`sign = 1`) or removes a sample's contributions to every running sum.
    fn account(&mut self, e: &Entry, sign: f64) {
        let phi = self.phi(e.t);
        for (i, f) in self.fits.iter_mut().enumerate() {
            f.update(&phi, &e.y[i], sign);
        }
        for l in 0..e.norm.len() {
            self.sum_norm[l] += sign * e.norm[l];
            self.sum_rank[l] += sign * e.rank[l] as f64;
            for i in 0..self.pool.tasks.len() {
                self.sum_den[l][i] += sign * e.den[l][i];
                self.sum_iso[l][i] += sign * e.jn2[i] * e.norm[l];
            }
        }
        self.sum_d2 += sign * e.d2;
    }

    fn rebuild_fits(&mut self) {
        for f in &mut self.fits {
            f.clear();
        }
        let window = std::mem::take(&mut self.window);
        for e in &window {
            let phi = self.phi(e.t);
            for (i, f) in self.fits.iter_mut().enumerate() {
                f.update(&phi, &e.y[i], 1.0);
            }
        }
        self.window = window;
    }

    /// Replaces the cached levels from `level` on by one level for `task`.
    fn set_level(&mut self, level: usize, task: usize) {
        let k = self.pool.tasks.len();
        self.order.truncate(level);
        self.order.push(task);
        self.sum_norm.truncate(level + 1);
        self.sum_den.truncate(level + 1);
        self.sum_iso.truncate(level + 1);
        self.sum_rank.truncate(level + 1);
        self.sum_norm.push(0.0);
        self.sum_den.push(vec![0.0; k]);
        self.sum_iso.push(vec![0.0; k]);
        self.sum_rank.push(0.0);
        let pinv = self.settings.recognize.pinv;
        for e in self.window.iter_mut() {
            let keep = e.rank[level];
            e.proj.truncate(keep);
            e.rank.truncate(level + 1);
            e.norm.truncate(level + 1);
            e.den.truncate(level + 1);
            extend(e, task, pinv);
            let l = level + 1;
            self.sum_norm[l] += e.norm[l];
            self.sum_rank[l] += e.rank[l] as f64;
            for i in 0..k {
                self.sum_den[l][i] += e.den[l][i];
                self.sum_iso[l][i] += e.jn2[i] * e.norm[l];
            }
        }
    }

    /// Runs the selection over the current window.
    pub fn hypothesis(&mut self) -> Option<Hypothesis> {
        let nw = self.window.len();
        if nw < self.settings.min_samples.max(3) {
            return None;
        }
        let (t_start, t_end) = (self.window.front()?.t, self.window.back()?.t);
        let dt = (t_end - t_start) / (nw - 1) as f64;
        let set = self.settings.recognize;
        let n = self.n as f64;
        // noise: σ from the mean |Δ²q| (Gaussian: E|x| = σ_Δ √(2/π), σ_Δ² = 6σ²)
        let sigma = self.sum_d2 / nw as f64 * (std::f64::consts::PI / 2.0).sqrt() / 6f64.sqrt();
        let h = self.half_width(dt);
        let w2: f64 = savitzky_golay_weights(h).iter().map(|w| w * w).sum();
        let noise_per_dim = sigma * sigma * w2 / (dt * dt) * nw as f64 * dt;
        let norm0 = self.sum_norm[0] * dt;
        let eps = |rank: f64| match set.epsilon {
            Some(e) => e,
            None => {
                set.epsilon_relative * norm0
                    + set.noise_margin * noise_per_dim * (n - rank).max(0.0)
            }
        };
        let rate0 = norm0 / (t_end - t_start).max(dt);
        self.peak_rate = self.peak_rate.max(rate0);
        if rate0 < STILL * self.peak_rate {
            if let Some(mut last) = self.last.clone() {
                last.stamp = self.last_t?;
                last.window = (t_start, t_end);
                last.norm_initial = norm0;
                last.samples = nw;
                last.switched = std::mem::take(&mut self.switched);
                self.last = Some(last.clone());
                return Some(last);
            }
        }
        let k = self.pool.tasks.len();
        let fits: Vec<(f64, f64)> = self.fits.iter().map(|f| f.best(&self.rates)).collect();
        let mut chosen: Vec<usize> = Vec::new();
        let mut residues = Vec::new();
        let mut gains = Vec::new();
        let mut norms_after = Vec::new();
        let mut level = 0;
        loop {
            let rank = self.sum_rank[level] / nw as f64;
            if self.sum_norm[level] * dt < eps(rank) || chosen.len() >= k {
                break;
            }
            let score = |i: usize| -> Option<f64> {
                let den = self.sum_den[level][i] * dt;
                let iso = self.sum_iso[level][i] * dt;
                if den <= 1e-8 * iso || den <= 0.0 {
                    return None;
                }
                Some(fits[i].0 * dt / den)
            };
            let scores: Vec<Option<f64>> = (0..k)
                .map(|i| if chosen.contains(&i) { None } else { score(i) })
                .collect();
            let Some(best) = (0..k).filter(|&i| scores[i].is_some()).min_by(|&a, &b| {
                scores[a]
                    .partial_cmp(&scores[b])
                    .unwrap_or(std::cmp::Ordering::Equal)
            }) else {
                break;
            };
            // families (Screw ⊃ Grab): the smallest member that beats every other candidate
            let contains = |a: usize, b: usize| {
                self.pool.tasks[a]
                    .contains
                    .iter()
                    .any(|c| *c == self.pool.tasks[b].name)
            };
            let others = (0..k)
                .filter(|&i| i != best && !contains(best, i))
                .filter_map(|i| scores[i])
                .fold(f64::INFINITY, f64::min);
            let mut pick = (0..k)
                .filter(|&i| contains(best, i) && scores[i].is_some_and(|s| s < others))
                .min_by_key(|&i| self.pool.tasks[i].dim)
                .unwrap_or(best);
            // hysteresis: the cached order's task at this level stays while it
            // scores within HYSTERESIS of the best (no flicker, no recomputation)
            if let Some(&cached) = self.order.get(level) {
                if let (Some(sc), Some(sp)) = (scores[cached], scores[pick]) {
                    if sc <= HYSTERESIS * sp {
                        pick = cached;
                    }
                }
            }
            if self.order.get(level) != Some(&pick) {
                self.set_level(level, pick);
            }
            chosen.push(pick);
            residues.push(scores[pick].unwrap_or(f64::NAN));
            gains.push(fits[pick].1);
            level += 1;
            norms_after.push(self.sum_norm[level] * dt);
        }
        let norm_final = self.sum_norm[level] * dt;
        // switch: the newest samples' unexplained motion above the threshold's rate
        if self.settings.detect_switches && level > 0 {
            let recent = (self.settings.min_samples / 2).max(3);
            if nw > 2 * self.settings.min_samples {
                let tail: f64 = self
                    .window
                    .iter()
                    .rev()
                    .take(recent)
                    .map(|e| e.norm[level])
                    .sum::<f64>()
                    * dt;
                let rate = eps(self.sum_rank[level] / nw as f64) / (nw as f64 * dt);
                if tail > 4.0 * rate * recent as f64 * dt {
                    let keep = recent;
                    while self.window.len() > keep {
                        let old = self.window.pop_front().expect("front");
                        self.account(&old, -1.0);
                    }
                    self.t_ref = self.window.front().map_or(t_end, |e| e.t);
                    self.rebuild_fits();
                    self.peak_rate = 0.0;
                    self.switched = true;
                    self.switches += 1;
                }
            }
        }
        let detected: Vec<usize> = {
            let contains = |a: usize, b: usize| {
                self.pool.tasks[a]
                    .contains
                    .iter()
                    .any(|c| *c == self.pool.tasks[b].name)
            };
            chosen
                .iter()
                .copied()
                .filter(|&b| !chosen.iter().any(|&a| a != b && contains(a, b)))
                .collect()
        };
        let pos = |i: usize| chosen.iter().position(|&c| c == i).expect("chosen");
        let switched = std::mem::take(&mut self.switched);
        let h = Hypothesis {
            stamp: self.last_t?,
            window: (t_start, t_end),
            residues: detected.iter().map(|&i| residues[pos(i)]).collect(),
            gains: detected.iter().map(|&i| gains[pos(i)]).collect(),
            active: detected,
            norms_after,
            norm_initial: norm0,
            norm_final,
            samples: nw,
            switched,
        };
        self.last = Some(h.clone());
        Some(h)
    }
}

/// Adds one level (task `task`) to a sample's cached chain.
fn extend(e: &mut Entry, task: usize, pinv: crate::sot::PinvSettings) {
    let added = e.proj.add(&e.jac[task], pinv);
    let rank = e.rank.last().copied().unwrap_or(0) + added.rank();
    let r = e.proj.project(&e.qdot);
    e.rank.push(rank);
    e.norm.push(r.norm_squared());
    e.den
        .push(e.jac.iter().map(|j| (j * &r).norm_squared()).collect());
}
