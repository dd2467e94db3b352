//! The streaming form of the recogniser: samples arrive one by one, a
//! rolling window of the most recent ones is kept, and every hop the
//! selection (Algorithm 1) runs over the window and yields a [`Hypothesis`].
//!
//! What a hop needs is cached per sample when the sample arrives, in a ring
//! buffer, so that sliding the window costs only the new samples:
//! - every pool task's velocity Jacobian `Jᵢ` and task velocity `Jᵢ q̇`;
//! - for each prefix `A_ℓ` of the current hypothesis (its selection order),
//!   the projector `P^{A_ℓ}` (eq. 4, as an orthonormal basis, [`basis`]),
//!   the energies `‖Jᵢ P^{A_ℓ} q̇‖²` that normalise every candidate's
//!   residue, and `‖P^{A_ℓ} q̇‖²` for the stop criterion — kept as running
//!   sums;
//! - running sums from which each candidate's exponential fit (eq. 8) over
//!   the window follows in constant time on a grid of rates ([`fit_sums`]).
//!
//! A sample's buffers are flat and reused once it leaves the window, so a
//! sample costs no allocation in the steady state.
//!
//! The compensation of eq. (9) uses the observed motion of the selected
//! tasks here, so a candidate's observed trajectory is `Jᵢ q̇` and its fit
//! does not change with the prefix (the batch recogniser, `revctl analyze`,
//! uses the fitted models; README compares the two). When the selection
//! order changes at level ℓ, the levels from ℓ on are recomputed over the
//! window, newest samples first, a bounded amount per sample
//! ([`StreamSettings::rebuild_budget`]) so that no sample pays for the whole
//! window; until they are, the previous hypothesis is held.
//!
//! Task switches: when the motion left unexplained by the hypothesis over
//! the newest samples rises above the stop threshold's rate, the window is
//! restarted there, so that one model is not fitted across a switch.
//!
//! Pure: time is passed in with each sample, nothing here reads a clock.

mod fit_sums;

use std::collections::VecDeque;

use crate::model::{Model, ModelError};
use crate::recognize::noise::savitzky_golay_weights;
use crate::recognize::Settings;
use crate::task::{Evaluator, Pool};
use crate::linalg::basis::{self, axpy, dot};
use fit_sums::FitWindow;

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
    /// Cached levels recomputed per sample after the selection order
    /// changed (sample × level units), while the previous hypothesis is
    /// held; 0, or no hypothesis yet to hold: all at once.
    pub rebuild_budget: usize,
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
            rebuild_budget: 24,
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
    /// Whether this repeats the previous hypothesis (the motion converged,
    /// or the cached levels are being recomputed after an order change).
    pub held: bool,
}

/// A cached selection order is kept while its task scores within this
/// factor of the best candidate.
const HYSTERESIS: f64 = 10.0;

/// A window whose motion rate falls below this fraction of the peak rate
/// since the last (re)start holds the previous hypothesis: the robot has
/// converged and there is nothing new to explain.
const STILL: f64 = 1e-2;

/// A relative change of the joint velocity between two samples above this
/// marks a task switch (an exponential decreases by λ·dt per sample, ~2 %
/// at λ = 4/s and 200 Hz; a task added or released changes it by O(1)).
const JUMP: f64 = 0.15;

/// Longest block of the fits' running moments (s; at most a quarter of the
/// window): removals cancel within a block only ([`fit_sums`]).
const FIT_BLOCK: f64 = 0.25;

/// One sample of the window with everything the hop needs (flat buffers).
#[derive(Debug, Clone, Default)]
struct Entry {
    t: f64,
    /// Every task's `Jᵢ`, stacked in pool order, column-major (rows × n).
    jac: Vec<f64>,
    /// `J q̇`, stacked (rows).
    y: Vec<f64>,
    /// Per task: `‖Jᵢ‖²_F / n`.
    jn2: Vec<f64>,
    qdot: Vec<f64>,
    /// Orthonormal basis of the selected rows, appended level by level
    /// (rank × n): `P^{A_ℓ} = I − U U ᵀ` over its first `rank[ℓ]` directions.
    basis: Vec<f64>,
    /// Rank after each level (index 0: 0).
    rank: Vec<usize>,
    /// `P^{A_ℓ} q̇` per level (levels × n).
    res: Vec<f64>,
    /// `‖P^{A_ℓ} q̇‖²` per level (index 0: `‖q̇‖²`).
    norm: Vec<f64>,
    /// `‖Jᵢ P^{A_ℓ} q̇‖²` per level, per task (levels × tasks).
    den: Vec<f64>,
    /// Mean `|Δ²q|` over the joints at this sample (noise statistic).
    d2: f64,
    /// Its `φ` in the fit moments ([`FitWindow::push`]).
    phi: [f64; fit_sums::GRID],
}

impl Entry {
    /// Keeps the levels up to `level` (0: nothing selected).
    fn truncate(&mut self, level: usize, n: usize, k: usize) {
        self.basis.truncate(self.rank[level] * n);
        self.rank.truncate(level + 1);
        self.res.truncate((level + 1) * n);
        self.norm.truncate(level + 1);
        self.den.truncate((level + 1) * k);
    }

    /// `‖Jᵢ r‖²` per task of the stacked Jacobian, appended to `den`;
    /// `jr` is scratch.
    fn push_den(&mut self, level: usize, n: usize, offsets: &[usize], jr: &mut Vec<f64>) {
        let r = &self.res[level * n..(level + 1) * n];
        stacked_mul(&self.jac, r, jr);
        for w in offsets.windows(2) {
            self.den.push(jr[w[0]..w[1]].iter().map(|x| x * x).sum());
        }
    }
}

/// `J x` for the stacked, column-major `J` (rows × x.len()), into `out`.
fn stacked_mul(jac: &[f64], x: &[f64], out: &mut Vec<f64>) {
    let rows = jac.len() / x.len().max(1);
    out.clear();
    out.resize(rows, 0.0);
    for (col, &xc) in jac.chunks_exact(rows.max(1)).zip(x) {
        axpy(xc, col, out);
    }
}

/// Running sums over the window, per cached level `ℓ` (index 0: nothing
/// selected): `Σ‖P^{A_ℓ} q̇‖²`, `Σ rank`, and per task `Σ‖Jᵢ P^{A_ℓ} q̇‖²`
/// and `Σ ‖Jᵢ‖²_F/n · ‖P^{A_ℓ} q̇‖²`.
#[derive(Debug, Clone)]
struct LevelSums {
    norm: Vec<f64>,
    rank: Vec<f64>,
    den: Vec<Vec<f64>>,
    iso: Vec<Vec<f64>>,
}

impl LevelSums {
    /// Level 0 only, for `k` tasks.
    fn new(k: usize) -> Self {
        Self {
            norm: vec![0.0],
            rank: vec![0.0],
            den: vec![vec![0.0; k]],
            iso: vec![vec![0.0; k]],
        }
    }

    /// Adds (`sign = 1`) or removes sample `e`'s level `l`.
    fn add(&mut self, e: &Entry, l: usize, sign: f64) {
        let k = e.jn2.len();
        self.norm[l] += sign * e.norm[l];
        self.rank[l] += sign * e.rank[l] as f64;
        for i in 0..k {
            self.den[l][i] += sign * e.den[l * k + i];
            self.iso[l][i] += sign * e.jn2[i] * e.norm[l];
        }
    }

    /// Keeps the levels below `level` and starts an empty one there.
    fn replace_from(&mut self, level: usize, k: usize) {
        for sums in [&mut self.norm, &mut self.rank] {
            sums.truncate(level);
            sums.push(0.0);
        }
        for sums in [&mut self.den, &mut self.iso] {
            sums.truncate(level);
            sums.push(vec![0.0; k]);
        }
    }
}

/// Scratch buffers of [`extend`].
#[derive(Debug, Clone, Default)]
struct Scratch {
    /// One task's rows, row-major.
    task: Vec<f64>,
    rows: Vec<f64>,
    jr: Vec<f64>,
}

/// The streaming recogniser.
#[derive(Debug)]
pub struct Stream {
    model: Model,
    pool: Pool,
    settings: StreamSettings,
    ev: Evaluator,
    n: usize,
    first: usize,
    /// Samples waiting for their smoothed velocity (t, q).
    raw: VecDeque<(f64, Vec<f64>)>,
    /// Savitzky–Golay weights for the current half width.
    sg: (usize, Vec<f64>),
    window: VecDeque<Entry>,
    /// The next sample's entry, made ahead by [`Stream::prepare`]: its
    /// Jacobians and the projector chain of `ready_order`.
    ready: Option<Entry>,
    /// The selection order `ready`'s chain was built for.
    ready_order: Vec<usize>,
    /// `J v` for each basis direction `v` of the entry being made
    /// (direction-major, rows each), so that its energies need no `J r`.
    jv: Vec<f64>,
    /// Entries that left the window, to be reused.
    spare: Vec<Entry>,
    scratch: Scratch,
    /// Every task's best fit (residual, rate), per hop.
    best: Vec<(f64, f64)>,
    /// The hypothesis' selection order: the cached levels.
    order: Vec<usize>,
    /// The oldest `stale` samples lack levels of `order` (being rebuilt).
    stale: usize,
    /// The running sums of levels `0..complete` cover every sample.
    complete: usize,
    sums: LevelSums,
    sum_d2: f64,
    fits: FitWindow,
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
        let ev = Evaluator::new(&model, &pool);
        let n = ev.n();
        let first = if model.has_free_flyer() { 7 } else { 0 };
        let dims: Vec<usize> = pool.tasks.iter().map(|t| t.dim).collect();
        let fits = FitWindow::new(&dims, FIT_BLOCK.min(settings.window / 4.0).max(1e-3));
        let k = pool.tasks.len();
        Self {
            model,
            pool,
            settings,
            ev,
            n,
            first,
            raw: VecDeque::new(),
            sg: (0, Vec::new()),
            window: VecDeque::new(),
            ready: None,
            ready_order: Vec::new(),
            jv: Vec::new(),
            spare: Vec::new(),
            scratch: Scratch::default(),
            best: Vec::new(),
            order: Vec::new(),
            stale: 0,
            complete: 1,
            sums: LevelSums::new(k),
            sum_d2: 0.0,
            fits,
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
        self.spare.extend(self.ready.take());
        self.restart_window();
        self.last_t = None;
        self.last_step = None;
        self.since_hop = 0;
    }

    fn restart_window(&mut self) {
        self.spare.extend(self.window.drain(..));
        self.order.clear();
        self.stale = 0;
        self.complete = 1;
        let k = self.pool.tasks.len();
        self.sums = LevelSums::new(k);
        self.sum_d2 = 0.0;
        self.peak_rate = 0.0;
        self.last = None;
        self.fits.clear();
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
        crate::model::check_configuration(&self.model, q)?;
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
        let dt = self.last_step.unwrap_or(0.0);
        let h = if dt > 0.0 { self.half_width(dt) } else { 0 };
        // reuse the buffer of the sample that leaves the velocity stencil
        let mut buf = Vec::new();
        while self.raw.len() > 2 * h {
            buf = self.raw.pop_front().expect("non-empty").1;
        }
        buf.clear();
        buf.extend_from_slice(q);
        crate::model::normalize(&self.model, &mut buf);
        self.raw.push_back((t, buf));
        if dt > 0.0 && self.raw.len() == 2 * h + 1 {
            self.ingest(h)?;
        }
        self.since_hop += 1;
        if self.since_hop < self.settings.hop.max(1) {
            return Ok(None);
        }
        self.since_hop = 0;
        Ok(self.hypothesis())
    }

    /// Does ahead, between samples, the part of the next sample's work that
    /// does not need the sample itself: the next velocity stencil's centre
    /// is already known, so its task Jacobians, `‖Jᵢ‖²_F`, the projector
    /// chain of the cached levels (eq. 4, they depend on `q` only), the
    /// bounded rebuild after an order change, and the slide of the window
    /// to the centre's time. A real-time caller (the daemon) calls it after
    /// publishing a hypothesis, while it waits for the next sample; the next
    /// [`Stream::push`] then only adds what needs its velocity. The
    /// hypotheses are the same with or without it, bit for bit.
    ///
    /// With smoothing (`smooth > 0`) the next stencil's width depends on the
    /// next time step, so only the centre's Jacobians and chain are made
    /// ahead (used if the guess holds).
    pub fn prepare(&mut self) {
        let Some(dt) = self.last_step.filter(|&dt| dt > 0.0) else {
            return;
        };
        let h = self.half_width(dt);
        let len = self.raw.len();
        if len < 2 * h {
            return;
        }
        let c = len - h;
        let t = self.raw[c].0;
        if self.ready.as_ref().is_some_and(|e| e.t == t) {
            return;
        }
        if self
            .ev
            .update(&self.model, &self.pool, &self.raw[c].1, &[])
            .is_err()
        {
            return; // the push of this sample reports it
        }
        let mut e = self
            .ready
            .take()
            .or_else(|| self.spare.pop())
            .unwrap_or_default();
        self.start_entry(&mut e, t);
        self.ready_order.clear();
        self.jv.clear();
        let threshold = self.settings.recognize.pinv.threshold;
        for &task in &self.order {
            let offsets = self.ev.row_offsets();
            extend_basis(&mut e, self.n, task, offsets, threshold, &mut self.scratch);
            jacobian_directions(&e, self.n, &mut self.jv);
            self.ready_order.push(task);
        }
        if self.settings.smooth <= 0.0 {
            self.rebuild(self.settings.rebuild_budget);
            self.slide(t);
            self.fits.prepare();
        }
        self.ready = Some(e);
    }

    /// A new entry for time `t` from the evaluator's current Jacobians:
    /// the stacked Jacobians (moved in), `‖Jᵢ‖²_F / n`, and an empty chain.
    fn start_entry(&mut self, e: &mut Entry, t: f64) {
        let n = self.n;
        e.t = t;
        // the Jacobians move into the sample (a buffer swap, no copy)
        self.ev.take_stacked(&mut e.jac);
        let offsets = self.ev.row_offsets();
        // per task ‖Jᵢ‖²_F / n, from the squared row norms
        let rows = *offsets.last().unwrap_or(&0);
        let sq = &mut self.scratch.jr;
        sq.clear();
        sq.resize(rows, 0.0);
        for col in e.jac.chunks_exact(rows.max(1)) {
            for (a, x) in sq.iter_mut().zip(col) {
                *a += x * x;
            }
        }
        e.jn2.clear();
        e.jn2.extend(
            offsets
                .windows(2)
                .map(|w| sq[w[0]..w[1]].iter().sum::<f64>() / n as f64),
        );
        e.basis.clear();
        e.rank.clear();
        e.rank.push(0);
    }

    /// The centre sample of `raw` gets its velocity and joins the window.
    fn ingest(&mut self, h: usize) -> Result<(), SampleError> {
        if self.sg.0 != h || self.sg.1.is_empty() {
            self.sg = (h, savitzky_golay_weights(h));
        }
        let (t0, t1) = (self.raw[0].0, self.raw[2 * h].0);
        let dt = (t1 - t0) / (2 * h) as f64;
        let t = self.raw[h].0;
        let (first, n) = (self.first, self.n);
        let k = self.pool.tasks.len();
        let threshold = self.settings.recognize.pinv.threshold;
        // the entry made ahead by `prepare`, if it is this sample's
        let (mut e, prepared) = match self.ready.take() {
            Some(e) if e.t == t => (e, true),
            other => {
                self.spare.extend(other);
                self.ev
                    .update(&self.model, &self.pool, &self.raw[h].1, &[])?;
                let mut e = self.spare.pop().unwrap_or_default();
                self.start_entry(&mut e, t);
                self.ready_order.clear();
                self.jv.clear();
                (e, false)
            }
        };
        // its chain, from where it agrees with the cached order
        let keep = self
            .ready_order
            .iter()
            .zip(&self.order)
            .take_while(|(a, b)| a == b)
            .count();
        let rows = *self.ev.row_offsets().last().unwrap_or(&0);
        e.rank.truncate(keep + 1);
        e.basis.truncate(e.rank[keep] * n);
        self.jv.truncate(e.rank[keep] * rows);
        for &task in &self.order[keep..] {
            let offsets = self.ev.row_offsets();
            extend_basis(&mut e, n, task, offsets, threshold, &mut self.scratch);
            jacobian_directions(&e, n, &mut self.jv);
        }
        self.ready_order.clear();
        e.qdot.clear();
        e.qdot.resize(n, 0.0);
        for (w, (_, q)) in self.sg.1.iter().zip(&self.raw) {
            axpy(w / dt, &q[first..], &mut e.qdot);
        }
        e.d2 = {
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
                / n.max(1) as f64
        };
        let offsets = self.ev.row_offsets();
        stacked_mul(&e.jac, &e.qdot, &mut e.y);
        e.res.clear();
        e.res.extend_from_slice(&e.qdot);
        e.norm.clear();
        e.norm.push(dot(&e.qdot, &e.qdot));
        e.den.clear();
        e.den.extend(
            offsets
                .windows(2)
                .map(|w| e.y[w[0]..w[1]].iter().map(|x| x * x).sum::<f64>()),
        );
        chain_energies(&mut e, offsets, &self.jv, &mut self.scratch.jr);
        if !(prepared && self.settings.smooth <= 0.0) {
            // after an order change, part of the stale levels (bounded)
            self.rebuild(self.settings.rebuild_budget);
        }
        // a task onset or release makes the commanded velocity jump: restart there
        if self.settings.detect_switches {
            if let Some(prev) = self.window.back() {
                let jump = e
                    .qdot
                    .iter()
                    .zip(&prev.qdot)
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum::<f64>()
                    .sqrt();
                let scale = dot(&prev.qdot, &prev.qdot).max(e.norm[0]).sqrt();
                if scale > 1e-9 && jump > JUMP * scale {
                    self.restart_window();
                    self.switched = true;
                    self.switches += 1;
                    e.truncate(0, n, k);
                }
            }
        }
        self.slide(t);
        e.phi = self.fits.push(e.t, &e.y);
        self.account(&e, 1.0);
        self.window.push_back(e);
        Ok(())
    }

    /// Drops the samples older than the window ending at `t`.
    fn slide(&mut self, t: f64) {
        while let Some(front) = self.window.front() {
            if t - front.t > self.settings.window + 1e-9 {
                self.pop_front();
            } else {
                break;
            }
        }
    }

    /// Drops the oldest sample and its contributions.
    fn pop_front(&mut self) {
        if let Some(old) = self.window.pop_front() {
            self.account(&old, -1.0);
            self.spare.push(old);
            self.stale = self.stale.saturating_sub(1);
        }
    }

    /// Extends stale samples to the cached order, newest first, at most
    /// `budget` levels (0: all); the levels' sums are complete once none is left.
    fn rebuild(&mut self, budget: usize) {
        let threshold = self.settings.recognize.pinv.threshold;
        let depth = self.order.len() + 1;
        let offsets = self.ev.row_offsets();
        let mut spent = 0;
        while self.stale > 0 && (budget == 0 || spent < budget) {
            let e = &mut self.window[self.stale - 1];
            while e.norm.len() < depth && (budget == 0 || spent < budget) {
                let l = e.norm.len();
                extend(e, self.order[l - 1], offsets, threshold, &mut self.scratch);
                self.sums.add(e, l, 1.0);
                spent += 1;
            }
            if e.norm.len() < depth {
                break;
            }
            self.stale -= 1;
        }
        if self.stale == 0 {
            self.complete = depth;
        }
    }

    /// Adds (`sign = 1`) or removes a sample's contributions to every running sum.
    fn account(&mut self, e: &Entry, sign: f64) {
        if sign < 0.0 {
            self.fits.pop(&e.phi, &e.y);
        }
        for l in 0..e.norm.len() {
            self.sums.add(e, l, sign);
        }
        self.sum_d2 += sign * e.d2;
    }

    fn rebuild_fits(&mut self) {
        self.fits.clear();
        for e in self.window.iter_mut() {
            e.phi = self.fits.push(e.t, &e.y);
        }
    }

    /// Replaces the cached levels from `level` on by one level for `task`:
    /// every sample keeps its levels up to `level`, the new one is rebuilt
    /// over the window by [`Stream::rebuild`].
    fn set_level(&mut self, level: usize, task: usize) {
        let k = self.pool.tasks.len();
        self.order.truncate(level);
        self.order.push(task);
        self.sums.replace_from(level + 1, k);
        let n = self.n;
        for e in self.window.iter_mut() {
            e.truncate(level.min(e.norm.len() - 1), n, k);
        }
        self.stale = self.window.len();
        self.complete = self.complete.min(level + 1);
        // nothing to hold yet (the window just started): rebuild at once
        if self.settings.rebuild_budget == 0 || self.last.is_none() {
            self.rebuild(0);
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
        if self.sg.0 != h || self.sg.1.is_empty() {
            self.sg = (h, savitzky_golay_weights(h));
        }
        let w2: f64 = self.sg.1.iter().map(|w| w * w).sum();
        let noise_per_dim = sigma * sigma * w2 / (dt * dt) * nw as f64 * dt;
        let norm0 = self.sums.norm[0] * dt;
        let eps = |rank: f64| match set.epsilon {
            Some(e) => e,
            None => {
                set.epsilon_relative * norm0
                    + set.confidence * noise_per_dim * (n - rank).max(0.0)
            }
        };
        let rate0 = norm0 / (t_end - t_start).max(dt);
        self.peak_rate = self.peak_rate.max(rate0);
        let hold = |this: &mut Self| -> Option<Hypothesis> {
            let mut last = this.last.clone()?;
            last.stamp = this.last_t?;
            last.window = (t_start, t_end);
            last.norm_initial = norm0;
            last.samples = nw;
            last.switched = std::mem::take(&mut this.switched);
            last.held = true;
            this.last = Some(last.clone());
            Some(last)
        };
        if rate0 < STILL * self.peak_rate && self.last.is_some() {
            return hold(self);
        }
        let k = self.pool.tasks.len();
        let mut fits = std::mem::take(&mut self.best);
        self.fits.best(&mut fits);
        let mut chosen: Vec<usize> = Vec::with_capacity(k);
        let mut residues = Vec::with_capacity(k);
        let mut gains = Vec::with_capacity(k);
        let mut norms_after = Vec::with_capacity(k);
        let mut scores: Vec<Option<f64>> = Vec::with_capacity(k);
        let mut level = 0;
        loop {
            if level >= self.complete {
                // the cached levels from here on are being rebuilt
                return hold(self);
            }
            let rank = self.sums.rank[level] / nw as f64;
            if self.sums.norm[level] * dt < eps(rank) || chosen.len() >= k {
                break;
            }
            let score = |i: usize| -> Option<f64> {
                let den = self.sums.den[level][i] * dt;
                let iso = self.sums.iso[level][i] * dt;
                if den <= 1e-8 * iso || den <= 0.0 {
                    return None;
                }
                Some(fits[i].0 * dt / den)
            };
            scores.clear();
            scores.extend((0..k).map(|i| if chosen.contains(&i) { None } else { score(i) }));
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
            norms_after.push(self.sums.norm[level] * dt);
        }
        let norm_final = self.sums.norm[level] * dt;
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
                let rate = eps(self.sums.rank[level] / nw as f64) / (nw as f64 * dt);
                if tail > 4.0 * rate * recent as f64 * dt {
                    let keep = recent;
                    while self.window.len() > keep {
                        self.pop_front();
                    }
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
            held: false,
        };
        self.best = fits;
        self.last = Some(h.clone());
        Some(h)
    }
}

/// Adds one level (task `task`) to a sample's cached chain: its new basis
/// directions (eq. 4), `P^{A_ℓ+1} q̇` and the energies of every task.
fn extend(e: &mut Entry, task: usize, offsets: &[usize], threshold: f64, scratch: &mut Scratch) {
    extend_basis(e, e.qdot.len(), task, offsets, threshold, scratch);
    extend_energy(e, offsets, scratch);
}

/// Adds the basis directions of one level (task `task`) to a sample's
/// chain: the rows of `Jᵢ` not yet spanned (eq. 4, `Jᵢ P^{A_ℓ}`); `n` joints.
fn extend_basis(
    e: &mut Entry,
    n: usize,
    task: usize,
    offsets: &[usize],
    threshold: f64,
    scratch: &mut Scratch,
) {
    let level = e.rank.len() - 1;
    let before = e.rank[level];
    // the task's rows, row-major, from the column-major stack
    let (a, b, total) = (
        offsets[task],
        offsets[task + 1],
        *offsets.last().unwrap_or(&0),
    );
    scratch.task.clear();
    scratch.task.resize((b - a) * n, 0.0);
    for (c, col) in e.jac.chunks_exact(total.max(1)).enumerate() {
        for (r, &x) in col[a..b].iter().enumerate() {
            scratch.task[r * n + c] = x;
        }
    }
    let added = basis::add_rows(&mut e.basis, n, &scratch.task, threshold, &mut scratch.rows);
    e.rank.push(before + added);
}

/// Appends `J v` to `jv` for the directions of `e`'s newest basis level
/// that `jv` lacks (`J` the stacked Jacobian, `n` joints).
fn jacobian_directions(e: &Entry, n: usize, jv: &mut Vec<f64>) {
    let rows = e.jac.len() / n.max(1);
    let have = jv.len() / rows.max(1);
    let total = *e.rank.last().unwrap_or(&0);
    jv.resize(total * rows, 0.0);
    for (v, out) in e.basis[have * n..total * n]
        .chunks_exact(n)
        .zip(jv[have * rows..].chunks_exact_mut(rows.max(1)))
    {
        for (col, &x) in e.jac.chunks_exact(rows.max(1)).zip(v) {
            axpy(x, col, out);
        }
    }
}

/// The energies of every level of a sample's chain, from level 0's
/// (`P^{A_0} q̇ = q̇`, `J q̇` in `e.y`): each level's directions `V` take
/// their components out of `P^{A_ℓ} q̇` and, through `jv = J V`, out of
/// `J P^{A_ℓ} q̇`, so no level multiplies by `J` again. `jr` is scratch.
fn chain_energies(e: &mut Entry, offsets: &[usize], jv: &[f64], jr: &mut Vec<f64>) {
    let n = e.qdot.len();
    let rows = e.y.len();
    jr.clear();
    jr.extend_from_slice(&e.y);
    for level in 0..e.rank.len() - 1 {
        let (from, to) = (e.rank[level], e.rank[level + 1]);
        e.res.extend_from_within(level * n..(level + 1) * n);
        let r = &mut e.res[(level + 1) * n..];
        for (v, jvd) in e.basis[from * n..to * n]
            .chunks_exact(n)
            .zip(jv[from * rows..to * rows].chunks_exact(rows.max(1)))
        {
            let d = dot(v, r);
            axpy(-d, v, r);
            axpy(-d, jvd, jr);
        }
        e.norm.push(dot(r, r));
        for w in offsets.windows(2) {
            e.den.push(jr[w[0]..w[1]].iter().map(|x| x * x).sum());
        }
    }
}

/// The energies of the next level of a sample whose basis already has it:
/// `P^{A_ℓ+1} q̇ = P^{A_ℓ} q̇ − V Vᵀ P^{A_ℓ} q̇` over the level's new
/// directions `V`, its squared norm, and `‖Jᵢ P^{A_ℓ+1} q̇‖²` per task.
fn extend_energy(e: &mut Entry, offsets: &[usize], scratch: &mut Scratch) {
    let n = e.qdot.len();
    let level = e.norm.len() - 1;
    let (from, to) = (e.rank[level], e.rank[level + 1]);
    e.res.extend_from_within(level * n..(level + 1) * n);
    let r = &mut e.res[(level + 1) * n..];
    for v in e.basis[from * n..to * n].chunks_exact(n) {
        let d = dot(v, r);
        axpy(-d, v, r);
    }
    let norm = dot(r, r);
    e.norm.push(norm);
    e.push_den(level + 1, n, offsets, &mut scratch.jr);
}
