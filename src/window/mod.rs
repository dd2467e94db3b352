//! The streaming form of the recogniser: samples arrive one by one, a
//! rolling window of the most recent ones is kept, and every hop the one
//! selection core ([`crate::recognize::select`], Algorithm 1) runs over the
//! window's caches and yields a [`Hypothesis`]. The caches give the core
//! the same statistics the batch recogniser sums over a recording
//! ([`crate::recognize::batch`]), kept as running sums:
//!
//! - per *raw* sample (as it arrives): its configuration (the free-flyer
//!   placed on the first contact), every pool task's Jacobian and fit
//!   signal (the task feature, [`crate::recognize::samples::fit_signal`]),
//!   and for each level `ℓ` of the cached selection order its projector
//!   (eq. 4, an orthonormal basis), `J V` for the basis directions and
//!   `‖Jᵢ U‖²`; once the next sample is in, its increment `(qⱼ₊₁ − qⱼ)/dt`
//!   projected at every level, `P^{A_ℓ} u` and `Jᵢ P^{A_ℓ} u`;
//! - per *output* sample (lagging the newest by the smoothing half-width
//!   h): the projected increments smoothed by the differentiator
//!   ([`crate::recognize::velocity`]), whose energies per level and task
//!   go into running sums ([`levels`]), and its fit signal into the grid
//!   moments of the fits ([`fit_sums`]).
//!
//! The smoothing is chosen by the batch's rule from the noise estimated
//! online ([`crate::recognize::noise`]) within a largest lag
//! ([`crate::recognize::Settings::max_lag`], [`LIVE_MAX_LAG`] by default):
//! a hypothesis describes the motion up to its window's end, the lag
//! before its stamp.
//!
//! When the selection order changes at level ℓ, the levels from ℓ on are
//! recomputed over the window, a bounded amount per sample
//! ([`StreamSettings::rebuild_budget`]); until they are, the previous
//! hypothesis is held.
//!
//! Task switches restart the window, so that one model is not fitted
//! across a switch: a velocity jump (the third difference of block means
//! of the increments, against its noise), or motion left unexplained by
//! the hypothesis over the newest outputs (against the noise in the free
//! directions). The restarted window's first outputs are differentiated
//! off-centre, inside the new segment, as a recording's first samples are.
//!
//! While the motion has faded (a converged robot) the stream holds its
//! hypothesis; a task released then leaves no velocity to see, but its
//! feature drifts from where the task held it: the release test
//! ([`release`]) drops it from the held hypothesis.
//!
//! Pure: time is passed in with each sample, nothing here reads a clock.

pub(crate) mod fit_sums;
mod levels;
mod release;

use std::collections::VecDeque;

use crate::linalg::basis::{self, axpy, dot};
use crate::model::se3::Se3;
use crate::model::{Data, Model, ModelError};
use crate::recognize::noise::{chi_square_upper, with_quantisation, Quantisation};
use crate::recognize::noise::{Filter, NoiseHistogram, NoiseModel, DEGREE};
use crate::recognize::samples::fit_signal;
use crate::recognize::select::{select, CandidateStats, Evidence, LevelStats, SelectSettings};
use crate::recognize::velocity::increment_weights;
use crate::recognize::{Settings, EDGE_GAIN};
use crate::task::{place_free_flyer, Evaluator, Pool};
use fit_sums::{FitWindow, GRID};
use levels::{LevelSums, LevelTerms};

/// Default largest smoothing lag of the live recogniser (s).
pub const LIVE_MAX_LAG: f64 = 0.05;

/// Settings of the streaming recogniser.
#[derive(Debug, Clone, Copy)]
pub struct StreamSettings {
    /// Window length (s).
    pub window: f64,
    /// A hypothesis every `hop` samples.
    pub hop: usize,
    /// The recogniser's settings (smoothing, noise tests, projections).
    pub recognize: Settings,
    /// Restart the window where the active task set changes.
    pub detect_switches: bool,
    /// Fewest output samples in the window for a hypothesis.
    pub min_samples: usize,
    /// A time step this many times the previous one (or > 0.5 s) restarts the stream.
    pub gap_factor: f64,
    /// Cache units recomputed per sample after the selection order
    /// changed, while the previous hypothesis is held; 0, or no hypothesis
    /// yet to hold: all at once.
    pub rebuild_budget: usize,
    /// A cached selection order's task stays while it scores within this
    /// factor of the best candidate (no flicker, no recomputation).
    pub hysteresis: f64,
}

impl Default for StreamSettings {
    fn default() -> Self {
        Self {
            window: 1.0,
            hop: 1,
            recognize: Settings {
                max_lag: LIVE_MAX_LAG,
                ..Settings::default()
            },
            detect_switches: true,
            min_samples: 10,
            gap_factor: 20.0,
            rebuild_budget: 48,
            hysteresis: 3.0,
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
    /// Time of the newest sample taken into account (s).
    pub stamp: f64,
    /// Window start and end (s): the motion it describes. The end lags the
    /// stamp by the smoothing ([`Hypothesis::lag`]).
    pub window: (f64, f64),
    /// Active tasks (pool indices), minimal explanation, in selection order.
    pub active: Vec<usize>,
    /// Their scores.
    pub residues: Vec<f64>,
    /// Their fitted gains.
    pub gains: Vec<f64>,
    /// Motion norm after each selection.
    pub norms_after: Vec<f64>,
    /// `∫‖q̇‖² dt` over the window.
    pub norm_initial: f64,
    /// `∫‖P q̇‖² dt` after all selections.
    pub norm_final: f64,
    /// Output samples in the window.
    pub samples: usize,
    /// Whether the window was restarted at a task switch since the last hypothesis.
    pub switched: bool,
    /// Whether this repeats the previous hypothesis (the motion is below
    /// the noise, the window just restarted, or the cached levels are
    /// being recomputed after an order change).
    pub held: bool,
    /// The smoothing lag (s): `stamp − window.1`.
    pub lag: f64,
    /// The estimated joint-angle noise (rad).
    pub noise_sigma: f64,
}

/// One raw sample and its caches.
#[derive(Debug, Clone, Default)]
struct Raw {
    t: f64,
    /// Configuration as received (normalised).
    q: Vec<f64>,
    /// Its joints' third differences, once the sample is the fourth of four.
    d3: Vec<f64>,
    /// Whether the Jacobians and the chain are made.
    evaluated: bool,
    /// Every task's `Jᵢ`, stacked in pool order, column-major (rows × n).
    jac: Vec<f64>,
    /// Per task `‖Jᵢ‖²_F`.
    jn2: Vec<f64>,
    /// Every task's feature (the reference of a segment that starts here).
    features: Vec<crate::task::Feature>,
    /// Orthonormal basis of the selected rows, level by level (rank × n).
    basis: Vec<f64>,
    /// Rank after each level (index 0: 0).
    rank: Vec<usize>,
    /// `J v` for each basis direction (direction-major, rows each).
    jv: Vec<f64>,
    /// Per level, per task `‖Jᵢ U_ℓ‖²` ((levels + 1) × tasks).
    ju2: Vec<f64>,
    /// The increment to the next sample (n), once known.
    u: Vec<f64>,
    /// Per level `P^{A_ℓ} u` (levels × n).
    p: Vec<f64>,
    /// Per level `J P^{A_ℓ} u` (levels × rows).
    z: Vec<f64>,
}

impl Raw {
    /// Levels of the chain built (0: nothing selected).
    fn chain_levels(&self) -> usize {
        self.rank.len().saturating_sub(1)
    }

    /// Levels whose projected increment is known.
    fn projected_levels(&self, n: usize) -> usize {
        self.p.len() / n.max(1)
    }

    /// Keeps the chain and projections up to level `level`.
    fn truncate(&mut self, level: usize, n: usize, rows: usize, k: usize) {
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
struct Out {
    /// Absolute index of its raw sample.
    raw: usize,
    t: f64,
    /// Its noise variance relative to the centred filter's.
    weight: f64,
    /// Where its kernel starts (absolute increment index) and which kernel.
    first: usize,
    before: usize,
    /// Per level terms.
    levels: Vec<LevelTerms>,
    /// Fit signal and its `φ` in the fit moments.
    y: Vec<f64>,
    phi: [f64; GRID],
    /// Per task `‖Jᵢ‖²_F` (the fit's noise exposure).
    jn2: Vec<f64>,
}

/// Scratch buffers.
#[derive(Debug, Clone, Default)]
struct Scratch {
    task: Vec<f64>,
    rows: Vec<f64>,
    r: Vec<f64>,
    z: Vec<f64>,
}

/// A raw sample as a subset sees it: basis (dropped once the increment is
/// projected), rank, and its projected increment once known.
type SubsetRaw = (Vec<f64>, usize, Option<Vec<f64>>);

/// A subset of the pool's tasks whose motion left the minimal explanation
/// asks for ([`Evidence::subset`]): kept over the window like a level,
/// each raw sample's projector of the subset and projected increment,
/// each output's smoothed energy.
#[derive(Debug, Clone, Default)]
struct Subset {
    tasks: Vec<usize>,
    /// Absolute raw index of `raws[0]`; per raw sample: basis, rank, and
    /// its projected increment once known.
    raw_base: usize,
    raws: VecDeque<Option<SubsetRaw>>,
    /// Per output (aligned with the stream's): its terms, once its
    /// kernel's raw samples are projected.
    outs: VecDeque<Option<(f64, f64, f64)>>,
    /// Sums of the outputs' terms, and how many are in.
    energy: f64,
    free: f64,
    rank: f64,
    count: usize,
    /// Hypotheses since it was last asked for.
    idle: usize,
}

/// A subset asked for over at most this many outputs is made at once.
const EAGER_OUTPUTS: usize = 64;

/// Subsets kept at most; one not asked for in this many hypotheses goes.
const SUBSETS: usize = 96;
const SUBSET_IDLE: usize = 50;

/// The streaming recogniser.
#[derive(Debug)]
pub struct Stream {
    model: Model,
    pool: Pool,
    settings: StreamSettings,
    ev: Evaluator,
    data: Data,
    n: usize,
    first: usize,
    dims: Vec<usize>,
    offsets: Vec<usize>,
    rows: usize,
    contains: Vec<Vec<bool>>,
    /// The first contact's placement at the session's first sample.
    anchor: Option<Se3>,
    /// Raw samples, `raws[0]` of absolute index `raw_base`.
    raws: VecDeque<Raw>,
    raw_base: usize,
    spare_raws: Vec<Raw>,
    outs: VecDeque<Out>,
    spare_outs: Vec<Out>,
    /// Absolute raw index where the current segment (window) starts.
    segment: usize,
    /// The segment's fit signals' reference: its first sample's features.
    reference: Option<Vec<crate::task::Feature>>,
    /// Smoothing half-width, kernels by `before` (0..=h), centred gain.
    h: usize,
    kernels: Vec<Option<(f64, Vec<f64>)>>,
    centred: Filter,
    noise: NoiseHistogram,
    /// Encoder quantisation seen in the joint angles.
    quantisation: Quantisation,
    /// Running sums over the outputs of the noise weights and their squares.
    weight_sum: f64,
    weight_sq: f64,
    /// Per task `Σ ‖Jᵢ‖²` over the outputs.
    jn2_sum: Vec<f64>,
    /// The cached selection order.
    order: Vec<usize>,
    /// The subsets the minimal explanation asked for.
    subsets: Vec<Subset>,
    sums: LevelSums,
    fits: FitWindow,
    last_t: Option<f64>,
    last_step: Option<f64>,
    /// The window's motion beyond the noise per second, at its highest
    /// since the window (re)started.
    peak_rate: f64,
    since_hop: usize,
    switched: bool,
    switches: u64,
    last: Option<Hypothesis>,
    /// Whether [`Stream::prepare`] ran since the last push (then the push
    /// does not repeat its work).
    prepared: bool,
    scratch: Scratch,
}

impl Stream {
    /// A stream for a robot model and task pool.
    pub fn new(model: Model, pool: Pool, settings: StreamSettings) -> Self {
        let ev = Evaluator::new(&model, &pool);
        let n = ev.n();
        let first = if model.has_free_flyer() { 7 } else { 0 };
        let dims: Vec<usize> = pool.tasks.iter().map(|t| t.dim).collect();
        let offsets = ev.row_offsets().to_vec();
        let rows = *offsets.last().unwrap_or(&0);
        let k = dims.len();
        let contains = (0..k)
            .map(|a| {
                (0..k)
                    .map(|b| {
                        pool.tasks[a]
                            .contains
                            .iter()
                            .any(|c| *c == pool.tasks[b].name)
                    })
                    .collect()
            })
            .collect();
        let fits = FitWindow::new(&dims, FIT_BLOCK.min(settings.window / 4.0).max(1e-3));
        let data = Data::new(&model);
        Self {
            model,
            pool,
            settings,
            ev,
            data,
            n,
            first,
            dims,
            offsets,
            rows,
            contains,
            anchor: None,
            raws: VecDeque::new(),
            raw_base: 0,
            spare_raws: Vec::new(),
            outs: VecDeque::new(),
            spare_outs: Vec::new(),
            segment: 0,
            reference: None,
            h: 0,
            kernels: Vec::new(),
            centred: Filter::centred(1),
            noise: NoiseHistogram::default(),
            quantisation: Quantisation::default(),
            weight_sum: 0.0,
            weight_sq: 0.0,
            jn2_sum: vec![0.0; k],
            order: Vec::new(),
            subsets: Vec::new(),
            sums: LevelSums::new(k),
            fits,
            last_t: None,
            last_step: None,
            peak_rate: 0.0,
            since_hop: 0,
            switched: false,
            switches: 0,
            last: None,
            prepared: false,
            scratch: Scratch::default(),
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

    /// Output samples in the window.
    pub fn len(&self) -> usize {
        self.outs.len()
    }

    /// Whether the window is empty.
    pub fn is_empty(&self) -> bool {
        self.outs.is_empty()
    }

    /// The smoothing half-width in use (samples; 0 before the first window).
    pub fn half_width(&self) -> usize {
        self.h
    }

    /// The estimated joint-angle noise (rad).
    pub fn noise_sigma(&self) -> f64 {
        self.sigma()
    }

    /// Forgets every sample (e.g. the controller restarted).
    pub fn reset(&mut self) {
        while let Some(r) = self.raws.pop_front() {
            self.spare_raws.push(r);
        }
        self.raw_base = 0;
        self.noise.clear();
        self.quantisation.clear();
        self.anchor = None;
        self.restart_window(0);
        self.h = 0;
        self.last = None;
        self.last_t = None;
        self.last_step = None;
        self.since_hop = 0;
    }

    /// Restarts the window at absolute raw index `segment`: no output, no
    /// level, no fit; the raw samples keep their increments (level 0).
    fn restart_window(&mut self, segment: usize) {
        while let Some(o) = self.outs.pop_front() {
            self.spare_outs.push(o);
        }
        self.sums.clear();
        self.fits.clear();
        self.order.clear();
        self.subsets.clear();
        self.weight_sum = 0.0;
        self.weight_sq = 0.0;
        self.jn2_sum.fill(0.0);
        self.segment = segment;
        self.reference = None;
        self.peak_rate = 0.0;
        let (n, rows, k) = (self.n, self.rows, self.dims.len());
        for r in self.raws.iter_mut() {
            r.truncate(0, n, rows, k);
        }
        // a new smoothing for the new window, from the noise seen so far
        self.h = 0;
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

    /// The nominal sample period: the mean period over the raw samples
    /// held (stamps jittered around a fixed rate give the rate's period).
    fn period(&self) -> f64 {
        match (self.raws.front(), self.raws.back()) {
            (Some(a), Some(b)) if self.raws.len() > 1 => (b.t - a.t) / (self.raws.len() - 1) as f64,
            _ => self.last_step.unwrap_or(0.0),
        }
    }

    /// Absolute index of the newest raw sample.
    fn newest(&self) -> Option<usize> {
        (!self.raws.is_empty()).then(|| self.raw_base + self.raws.len() - 1)
    }

    fn raw(&self, abs: usize) -> &Raw {
        &self.raws[abs - self.raw_base]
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
        // the previous sample's caches and the rebuild's share, if
        // `prepare` did not do them
        if let Some(prev) = self.newest() {
            self.evaluate(prev)?;
        }
        if !std::mem::take(&mut self.prepared) {
            self.rebuild(self.settings.rebuild_budget);
        }
        let mut raw = self.spare_raws.pop().unwrap_or_default();
        raw.t = t;
        raw.q.clear();
        raw.q.extend_from_slice(q);
        crate::model::normalize(&self.model, &mut raw.q);
        raw.d3.clear();
        raw.evaluated = false;
        raw.u.clear();
        raw.p.clear();
        raw.z.clear();
        raw.rank.clear();
        raw.rank.push(0);
        raw.basis.clear();
        raw.jv.clear();
        raw.ju2.clear();
        self.raws.push_back(raw);
        for sub in &mut self.subsets {
            sub.raws.push_back(None);
        }
        let newest = self.newest().expect("a sample");
        self.account_noise(newest);
        if newest > self.raw_base {
            self.increment(newest - 1);
            if self.settings.detect_switches && self.jumped() {
                let m = self.jump_block();
                self.switch_at(newest.saturating_sub(m));
            }
            self.produce();
        }
        self.since_hop += 1;
        if self.since_hop < self.settings.hop.max(1) {
            return Ok(None);
        }
        self.since_hop = 0;
        Ok(self.hypothesis())
    }

    /// Does ahead, between samples, the work the next sample does not
    /// change: the newest sample's Jacobians, features and projector chain
    /// (they depend on its configuration only), the bounded rebuild after
    /// an order change, the window's slide. A real-time caller (the daemon)
    /// calls it after publishing a hypothesis, while it waits for the next
    /// sample. The hypotheses are the same with or without it.
    pub fn prepare(&mut self) {
        if let Some(newest) = self.newest() {
            if self.evaluate(newest).is_err() {
                return; // refused at validation already; nothing to do
            }
        }
        if !self.prepared {
            self.rebuild(self.settings.rebuild_budget);
            self.prepared = true;
        }
        self.fits.prepare();
    }

    /// The third differences of the newest sample's joints join the noise
    /// estimate; the oldest raw samples beyond the window leave it.
    /// The joint-angle noise: third differences, or the encoder's rounding.
    fn sigma(&self) -> f64 {
        with_quantisation(self.noise.sigma(), &self.quantisation)
    }

    fn account_noise(&mut self, newest: usize) {
        if newest > self.raw_base {
            let (f, i) = (self.first, newest - self.raw_base);
            let (a, b) = (&self.raws[i - 1].q[f..], &self.raws[i].q[f..]);
            self.quantisation.observe(a, b);
        }
        if newest >= self.raw_base + 3 {
            let f = self.first;
            let i = newest - self.raw_base;
            let d3: Vec<f64> = {
                let (a, b, c, d) = (
                    &self.raws[i - 3].q[f..],
                    &self.raws[i - 2].q[f..],
                    &self.raws[i - 1].q[f..],
                    &self.raws[i].q[f..],
                );
                (0..a.len())
                    .map(|j| d[j] - 3.0 * c[j] + 3.0 * b[j] - a[j])
                    .collect()
            };
            for &x in &d3 {
                self.noise.update(x, 1.0);
            }
            self.raws[i].d3 = d3;
        }
    }

    /// Makes raw sample `abs`'s Jacobians, features and chain, if not yet.
    fn evaluate(&mut self, abs: usize) -> Result<(), ModelError> {
        let i = abs - self.raw_base;
        if self.raws[i].evaluated {
            return Ok(());
        }
        let mut q = std::mem::take(&mut self.raws[i].q);
        let placed = self.place(&mut q);
        let result = placed.and_then(|q2| {
            let q2 = q2.as_deref().unwrap_or(&q);
            self.ev.update(&self.model, &self.pool, q2, &[])
        });
        self.raws[i].q = q;
        result?;
        let k = self.dims.len();
        let rows = self.rows;
        let raw = &mut self.raws[i];
        self.ev.take_stacked(&mut raw.jac);
        raw.jn2.clear();
        raw.jn2.resize(k, 0.0);
        for col in raw.jac.chunks_exact(rows.max(1)) {
            for (t, w) in self.offsets.windows(2).enumerate() {
                raw.jn2[t] += col[w[0]..w[1]].iter().map(|x| x * x).sum::<f64>();
            }
        }
        raw.features.clear();
        raw.features.extend((0..k).map(|t| *self.ev.feature(t)));
        raw.ju2.clear();
        raw.ju2.resize(k, 0.0);
        raw.evaluated = true;
        // its chain for the cached order, and the subsets' projectors
        let order = self.order.clone();
        for &task in &order {
            self.extend_chain(abs, task);
        }
        for s in 0..self.subsets.len() {
            self.subset_raw(s, abs);
        }
        Ok(())
    }

    /// `q` with the free-flyer placed so that the first contact is where
    /// it was at the session's first sample (`None`: nothing to place).
    fn place(&mut self, q: &mut [f64]) -> Result<Option<Vec<f64>>, ModelError> {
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
    fn extend_chain(&mut self, abs: usize, task: usize) {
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
    fn increment(&mut self, abs: usize) {
        let (n, rows, f) = (self.n, self.rows, self.first);
        let dt = self.period();
        let i = abs - self.raw_base;
        let Self { raws, scratch, .. } = self;
        scratch.r.clear();
        scratch.r.extend_from_slice(&raws[i + 1].q[f..]);
        let raw = &mut raws[i];
        raw.u.clear();
        raw.u
            .extend(scratch.r.iter().zip(&raw.q[f..]).map(|(b, a)| (b - a) / dt));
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
        for s in 0..self.subsets.len() {
            self.subset_increment(s, abs);
        }
    }

    /// Subset `s`'s projector at raw sample `abs` (evaluated), and its
    /// projected increment if the increment is known.
    fn subset_raw(&mut self, s: usize, abs: usize) {
        let (n, rows) = (self.n, self.rows);
        let threshold = self.settings.recognize.pinv.threshold;
        let sub = &self.subsets[s];
        let slot = abs - sub.raw_base;
        if sub.raws[slot].is_some() {
            return;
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
        self.subsets[s].raws[slot] = Some((basis, rank, None));
        if !self.raws[abs - self.raw_base].u.is_empty() {
            self.subset_increment(s, abs);
        }
    }

    /// Subset `s`'s projected increment at raw sample `abs`.
    fn subset_increment(&mut self, s: usize, abs: usize) {
        let n = self.n;
        let u = &self.raws[abs - self.raw_base].u;
        let sub = &mut self.subsets[s];
        let slot = abs - sub.raw_base;
        if let Some((basis, _, p @ None)) = sub.raws[slot].as_mut() {
            if u.len() == n {
                let mut v = u.clone();
                for b in basis.chunks_exact(n) {
                    let c = dot(b, &v);
                    axpy(-c, b, &mut v);
                }
                *p = Some(v);
                // the projected increment is all the outputs need
                *basis = Vec::new();
            }
        }
    }

    /// Subset `s`'s terms of output `idx`, if its kernel is projected.
    fn subset_output(&mut self, s: usize, idx: usize) -> bool {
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
            Some(Some((_, rank, _))) => *rank,
            _ => return false,
        };
        let sc = &mut self.scratch;
        sc.r.clear();
        sc.r.resize(n, 0.0);
        for (c, j) in kernel.1.iter().zip(o.first..o.first + len) {
            match sub.raws.get(j - sub.raw_base) {
                Some(Some((_, _, Some(p)))) => axpy(*c, p, &mut sc.r),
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

    /// Makes subset `s`'s caches over the window, at most `budget` units
    /// (0: all); the units spent.
    fn subset_rebuild(&mut self, s: usize, budget: usize) -> usize {
        let mut spent = 0;
        let within = |spent: usize| budget == 0 || spent < budget;
        let Some(newest) = self.newest() else {
            return 0;
        };
        // the raw samples the window's outputs (and the next ones) use
        let first = self
            .outs
            .front()
            .map_or(self.segment, |o| o.first)
            .max(self.raw_base);
        for abs in (first..=newest).rev() {
            if !within(spent) {
                return spent;
            }
            let sub = &self.subsets[s];
            if self.raws[abs - self.raw_base].evaluated && sub.raws[abs - sub.raw_base].is_none() {
                self.subset_raw(s, abs);
                spent += 1;
            }
        }
        for idx in (0..self.outs.len()).rev() {
            if !within(spent) {
                return spent;
            }
            if self.subset_output(s, idx) {
                spent += 1;
            }
        }
        spent
    }

    /// Subset `tasks`'s motion over the window, if its caches are complete;
    /// registers it otherwise.
    fn subset_stats(&mut self, tasks: &[usize], dt: f64) -> Option<LevelStats> {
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
                    self.subsets.swap_remove(lru);
                }
                self.subsets.push(Subset {
                    tasks: tasks.to_vec(),
                    raw_base: self.raw_base,
                    raws: self.raws.iter().map(|_| None).collect(),
                    outs: self.outs.iter().map(|_| None).collect(),
                    ..Subset::default()
                });
                let s = self.subsets.len() - 1;
                // at once when there is nothing to hold or little to do
                if self.last.is_none()
                    || self.settings.rebuild_budget == 0
                    || self.outs.len() <= EAGER_OUTPUTS
                {
                    self.subset_rebuild(s, 0);
                }
                s
            }
        };
        let sub = &mut self.subsets[s];
        sub.idle = 0;
        let nw = self.outs.len();
        (sub.count == nw).then(|| LevelStats {
            energy: sub.energy.max(0.0) * dt,
            free: sub.free.max(0.0) * dt,
            rank: sub.rank / nw.max(1) as f64,
        })
    }
}

impl Stream {
    /// Chooses the segment's smoothing from the noise seen so far (the
    /// batch's rule, within the live lag) and its kernels.
    fn choose_smoothing(&mut self) -> bool {
        if self.h > 0 {
            return true;
        }
        if self.noise.len() < 4 * self.n as u64 || self.raws.len() < 5 {
            return false;
        }
        let dt = self.period();
        let h = self.settings.recognize.half_width(self.sigma(), dt);
        self.h = h.max(1);
        self.centred = Filter::centred(self.h);
        self.kernels = vec![None; self.h + 1];
        true
    }

    /// The kernel of an output with `before` samples of its segment before
    /// it (gain, weights on increments); `None` if too noisy.
    fn kernel(&mut self, before: usize) -> Option<&(f64, Vec<f64>)> {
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
    fn produce(&mut self) {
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
        if k < self.segment || k < self.raw_base {
            return;
        }
        let before = h.min(k - self.segment).min(k - self.raw_base);
        if self.outs.back().is_some_and(|o| o.raw >= k) {
            return;
        }
        self.make_output(k, before);
        self.slide();
    }

    /// Makes and accounts the output of raw sample `k` with `before`.
    fn make_output(&mut self, k: usize, before: usize) {
        let Some(&(gain, _)) = self.kernel(before) else {
            return;
        };
        if !self.raw(k).evaluated {
            return;
        }
        let mut o = self.spare_outs.pop().unwrap_or_default();
        o.raw = k;
        o.t = self.raw(k).t;
        o.weight = gain / self.centred.gain;
        o.first = k - before;
        o.before = before;
        o.levels.clear();
        o.jn2.clear();
        o.jn2.extend_from_slice(&self.raw(k).jn2);
        // the fit signal, from the segment's reference
        if self.reference.is_none() {
            self.reference = Some(self.raw(k).features.clone());
        }
        let rows = self.rows;
        o.y.clear();
        o.y.resize(rows, 0.0);
        {
            let reference = self.reference.as_ref().expect("reference");
            let raw = &self.raws[k - self.raw_base];
            for (t, w) in self.offsets.windows(2).enumerate() {
                fit_signal(&raw.features[t], &reference[t], &mut o.y[w[0]..w[1]]);
            }
        }
        o.phi = self.fits.push(o.t, &o.y);
        self.weight_sum += o.weight;
        self.weight_sq += o.weight * o.weight;
        for (s, x) in self.jn2_sum.iter_mut().zip(&o.jn2) {
            *s += x;
        }
        self.outs.push_back(o);
        let idx = self.outs.len() - 1;
        while self.extend_output(idx) {}
        for s in 0..self.subsets.len() {
            self.subsets[s].outs.push_back(None);
            self.subset_output(s, idx);
        }
    }

    /// Adds the next level's terms to output `idx` if its kernel's raw
    /// samples have it; whether it did.
    fn extend_output(&mut self, idx: usize) -> bool {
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
        let Some(kernel) = self.kernels[o.before].as_ref().map(|k| k.1.clone()) else {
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
        let mut terms = LevelTerms {
            norm,
            free: w * (n as f64 - rank),
            rank,
            den: Vec::with_capacity(k),
            trace: Vec::with_capacity(k),
            iso: Vec::with_capacity(k),
        };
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
    fn slide(&mut self) {
        let Some(t) = self.outs.back().map(|o| o.t) else {
            return;
        };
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
        let newest = self.newest().expect("a sample");
        // the raw samples of the window's outputs (of the segment, before
        // its first output), and those of the velocity-jump test
        let keep_from = self
            .outs
            .front()
            .map_or(self.segment.max(self.raw_base), |o| o.first)
            .min(newest.saturating_sub(4 * self.jump_block() + 3));
        while self.raw_base < keep_from && self.raws.len() > 1 {
            let r = self.raws.pop_front().expect("front");
            for &x in &r.d3 {
                self.noise.update(x, -1.0);
            }
            self.spare_raws.push(r);
            self.raw_base += 1;
            for sub in &mut self.subsets {
                if sub.raw_base < self.raw_base {
                    sub.raws.pop_front();
                    sub.raw_base += 1;
                }
            }
        }
    }

    fn unaccount(&mut self, o: &Out) {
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

    /// Increments per block of the velocity-jump test.
    fn jump_block(&self) -> usize {
        self.h.max(3)
    }

    /// Whether the velocity jumped within the newest blocks: the third
    /// difference of four consecutive block means of `m` joint-angle
    /// samples (`(B₃ − 3B₂ + 3B₁ − B₀)/(m dt)` per joint; zero on any
    /// quadratic motion) above what the noise gives (`20 (σ²/m + δ²/12) /
    /// (m dt)²` per joint: white noise σ, rounding of quantum δ, at
    /// [`SWITCH_CONFIDENCE`]) and above
    /// [`JUMP`] of the motion's own speed (the curvature of a fast motion).
    fn jumped(&self) -> bool {
        if self.h == 0 {
            return false;
        }
        let m = self.jump_block();
        let Some(newest) = self.newest() else {
            return false;
        };
        if newest + 1 < self.raw_base + 4 * m || newest + 1 < self.segment + 4 * m {
            return false;
        }
        let dt = self.period();
        let f = self.first;
        let start = newest + 1 - 4 * m;
        let joints = self.raw(start).q.len() - f;
        let mut means = [0.0f64; 4];
        let md = m as f64 * dt;
        let (mut t, mut speed) = (0.0, 0.0);
        for j in 0..joints {
            for (b, mean) in means.iter_mut().enumerate() {
                let first = start + b * m;
                *mean = (first..first + m)
                    .map(|k| self.raw(k).q[f + j])
                    .sum::<f64>()
                    / m as f64;
            }
            let [a, b, c, d] = means;
            let x = (d - 3.0 * c + 3.0 * b - a) / md;
            t += x * x;
            let v = ((d - c) / md).abs().max(((c - b) / md).abs());
            speed += v * v;
        }
        let n = joints as f64;
        // white noise averages down in a block mean; an encoder's rounding
        // of a slow joint (a staircase) does not
        let white = self.noise.sigma().powi(2);
        let rounding = self.quantisation.variance();
        let noise = 20.0 * n * (white / m as f64 + rounding) / (md * md);
        t > chi_square_upper(noise, noise * (2.0 / n).sqrt(), SWITCH_CONFIDENCE)
            + JUMP * JUMP * speed
    }

    /// A task switch at raw sample `at`: the window restarts there, and the
    /// outputs of the new segment so far are made (off-centre near its start).
    fn switch_at(&mut self, at: usize) {
        let at = at.max(self.raw_base);
        self.restart_window(at);
        self.switched = true;
        self.switches += 1;
        if !self.choose_smoothing() {
            return;
        }
        let Some(newest) = self.newest() else {
            return;
        };
        let h = self.h;
        for k in at..=newest.saturating_sub(h) {
            let before = h.min(k - at);
            if self.raw(k).evaluated {
                self.make_output(k, before);
            }
        }
        self.slide();
    }

    /// Extends raw samples and outputs to the cached order, newest first,
    /// at most `budget` units (0: all).
    fn rebuild(&mut self, budget: usize) {
        let depth = self.order.len();
        let mut spent = 0;
        let within = |spent: usize| budget == 0 || spent < budget;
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
            let left = if budget == 0 { 0 } else { budget - spent };
            spent += self.subset_rebuild(s, left);
            if !within(spent) {
                return;
            }
        }
    }

    /// Replaces the cached levels from `level` on by one level for `task`.
    fn set_level(&mut self, level: usize, task: usize) {
        let (n, rows, k) = (self.n, self.rows, self.dims.len());
        self.order.truncate(level);
        self.order.push(task);
        self.sums.truncate(level + 1);
        for r in self.raws.iter_mut() {
            r.truncate(level, n, rows, k);
        }
        for o in self.outs.iter_mut() {
            o.levels.truncate(level + 1);
        }
    }

    /// The noise model of the window.
    fn noise_model(&self) -> NoiseModel {
        let dt = self.period();
        let nw = self.outs.len();
        let mut m = NoiseModel::new(self.sigma(), &self.centred, dt, nw);
        if self.weight_sq > 0.0 {
            m.samples = self.weight_sum * self.weight_sum / self.weight_sq;
        }
        m
    }

    /// The previous hypothesis, held at the newest sample.
    fn hold(&mut self) -> Option<Hypothesis> {
        let mut last = self.last.clone()?;
        last.stamp = self.last_t?;
        if let (Some(a), Some(b)) = (self.outs.front(), self.outs.back()) {
            last.window = (a.t, b.t);
        }
        last.lag = last.stamp - last.window.1;
        last.samples = self.outs.len();
        last.switched = std::mem::take(&mut self.switched);
        last.held = true;
        self.last = Some(last.clone());
        Some(last)
    }

    /// Runs the selection over the current window.
    pub fn hypothesis(&mut self) -> Option<Hypothesis> {
        let nw = self.outs.len();
        if nw < self.settings.min_samples.max(3) {
            return self.hold();
        }
        let dt = self.period();
        let noise = self.noise_model();
        let grid = fit_sums::rates();
        let fits: Vec<(f64, f64)> = self
            .fits
            .merged()
            .iter()
            .map(|f| {
                f.fit(&grid)
                    .map_or((f64::INFINITY, 0.0), |g| (g.residual * dt, g.rate))
            })
            .collect();
        if self.settings.detect_switches {
            if let Some(h) = self.released(&fits) {
                return Some(h);
            }
        }
        let settings = SelectSettings {
            hysteresis: self.settings.hysteresis,
            ..self.settings.recognize.select()
        };
        let budget = if self.last.is_none() {
            0
        } else {
            self.settings.rebuild_budget
        };
        let sel = {
            let mut caches = Caches {
                s: self,
                noise,
                fits: &fits,
                dt,
                budget,
            };
            select(&mut caches, &settings)
        };
        for sub in &mut self.subsets {
            sub.idle += 1;
        }
        self.subsets.retain(|s| s.idle <= SUBSET_IDLE);
        let Some(sel) = sel else {
            return self.hold();
        };
        let (t_start, t_end) = (self.outs.front()?.t, self.outs.back()?.t);
        // the motion beyond the noise: when it has faded (the robot has
        // converged), there is nothing new to explain
        let first = self.sums.level(0, nw, dt);
        let rate = (first.energy - noise.expected(first.free)) / (t_end - t_start).max(dt);
        self.peak_rate = self.peak_rate.max(rate);
        if self.last.is_some() && (sel.iterations.is_empty() || rate < STILL * self.peak_rate) {
            return self.hold();
        }
        let stamp = self.last_t?;
        // a sub-task that replaced its task (Grab for Screw) has that task's score
        let contains = &self.contains;
        let score = |t: usize| {
            let own = sel.iterations.iter().find(|it| it.task == t);
            own.or_else(|| sel.iterations.iter().find(|it| contains[it.task][t]))
                .map_or(f64::NAN, |it| it.score)
        };
        let rate = |t: usize| fits[t].1;
        let h = Hypothesis {
            stamp,
            window: (t_start, t_end),
            residues: sel.detected.iter().map(|&t| score(t)).collect(),
            gains: sel.detected.iter().map(|&t| rate(t)).collect(),
            active: sel.detected.clone(),
            norms_after: sel.iterations.iter().map(|it| it.energy_after).collect(),
            norm_initial: sel.energy_initial,
            norm_final: sel.energy_final,
            samples: nw,
            switched: std::mem::take(&mut self.switched),
            held: false,
            lag: stamp - t_end,
            noise_sigma: noise.position.sqrt(),
        };
        // a switch: motion left unexplained by the hypothesis over the newest outputs
        if self.settings.detect_switches {
            self.unexplained_switch(sel.iterations.len(), &noise, sel.energy_initial);
        }
        self.last = Some(h.clone());
        Some(h)
    }

    /// A task of the held hypothesis released: its feature has left the
    /// behaviour fitted to it ([`release`]) over one of the newest tails of
    /// the window. The stream holds its hypothesis while the motion is too
    /// slow for a new selection (a converged robot, [`STILL`]); there a
    /// released task leaves no velocity to see, but its feature drifts
    /// from where it held it. The hypothesis becomes the held one without
    /// the task; the window goes on.
    fn released(&mut self, fits: &[(f64, f64)]) -> Option<Hypothesis> {
        let last = self.last.as_ref().filter(|h| h.held)?;
        let dt = self.period();
        let nw = self.outs.len();
        let every = ((RELEASE_PERIOD / dt).round() as usize).max(1);
        if self.outs.back()?.raw % every != 0 {
            return None;
        }
        let tails: Vec<usize> = RELEASE_TAILS
            .iter()
            .map(|s| ((s / dt).round() as usize).max(self.settings.min_samples))
            .filter(|&r| 3 * r <= nw)
            .collect();
        if tails.is_empty() {
            return None;
        }
        let times: Vec<f64> = self.outs.iter().map(|o| o.t).collect();
        let mut found = None;
        for (i, &task) in last.active.iter().enumerate() {
            let (lo, hi) = (self.offsets[task], self.offsets[task + 1]);
            let m = hi - lo;
            let y = &mut self.scratch.task;
            y.clear();
            for o in &self.outs {
                y.extend_from_slice(&o.y[lo..hi]);
            }
            // rounding per coordinate: ‖Jᵢ‖² shared over its m rows
            let jn2 = self.jn2_sum[task] / nw as f64;
            let rounding = self.quantisation.variance() * jn2 / m as f64;
            let rate = fits[task].1;
            let stats =
                release::statistics(&times, y, m, rate, &tails, rounding, SWITCH_CONFIDENCE);
            if stats.iter().flatten().any(|&(s, l)| s > l) {
                found = Some(i);
                break;
            }
        }
        let i = found?;
        let mut h = last.clone();
        h.active.remove(i);
        h.residues.remove(i);
        h.gains.remove(i);
        h.stamp = self.last_t?;
        h.window = (self.outs.front()?.t, self.outs.back()?.t);
        h.lag = h.stamp - h.window.1;
        h.samples = self.outs.len();
        h.switched = std::mem::take(&mut self.switched);
        h.held = false;
        self.last = Some(h.clone());
        Some(h)
    }

    /// Restarts the window when the newest outputs' motion left at `level`
    /// is significantly more than the noise there and the numerical floor.
    fn unexplained_switch(&mut self, level: usize, noise: &NoiseModel, energy: f64) {
        let nw = self.outs.len();
        let recent = self.settings.min_samples.max(3);
        if nw < 2 * recent || level == 0 {
            return;
        }
        let dt = self.period();
        let (mut e, mut free, mut rank) = (0.0, 0.0, 0.0);
        for o in self.outs.iter().rev().take(recent) {
            let Some(t) = o.levels.get(level) else {
                return;
            };
            e += t.norm * dt;
            free += t.free * dt;
            rank += t.rank;
        }
        let n = self.n as f64;
        let dims = (n - rank / recent as f64).max(1.0);
        let tail = NoiseModel {
            samples: recent as f64,
            ..*noise
        };
        let floor = self.settings.recognize.epsilon_relative * energy * recent as f64 / nw as f64;
        if e > floor + tail.upper(free, dims, SWITCH_CONFIDENCE) {
            let at = self.outs[nw - recent].raw;
            self.switch_at(at);
        }
    }
}

/// The stream's caches as the selection's evidence, for one hop.
struct Caches<'a> {
    s: &'a mut Stream,
    noise: NoiseModel,
    fits: &'a [(f64, f64)],
    dt: f64,
    budget: usize,
}

impl Evidence for Caches<'_> {
    fn dims(&self) -> &[usize] {
        &self.s.dims
    }

    fn contains(&self, a: usize, b: usize) -> bool {
        self.s.contains[a][b]
    }

    fn joints(&self) -> usize {
        self.s.n
    }

    fn noise(&self) -> NoiseModel {
        self.noise
    }

    fn level(&mut self, prefix: &[usize]) -> Option<LevelStats> {
        let common = prefix
            .iter()
            .zip(&self.s.order)
            .take_while(|(a, b)| a == b)
            .count();
        if common < prefix.len() {
            self.s.set_level(common, prefix[common]);
            self.s.rebuild(self.budget);
        }
        let level = prefix.len();
        let nw = self.s.outs.len();
        (self.s.sums.count(level) == nw).then(|| self.s.sums.level(level, nw, self.dt))
    }

    fn candidates(&mut self, prefix: &[usize], out: &mut Vec<CandidateStats>) {
        let level = prefix.len();
        out.clear();
        for t in 0..self.s.dims.len() {
            let (residual, rate) = self.fits[t];
            out.push(CandidateStats {
                residual,
                rate,
                residual_trace: self.s.jn2_sum[t] * self.dt,
                ..self.s.sums.candidate(level, t, self.dt)
            });
        }
    }

    fn subset(&mut self, tasks: &[usize]) -> Option<LevelStats> {
        self.s.subset_stats(tasks, self.dt)
    }

    fn preferred(&self) -> &[usize] {
        &self.s.order
    }
}

/// A window whose motion beyond the noise falls below this fraction of its
/// highest rate since it (re)started holds the previous hypothesis: the
/// robot has converged, the evidence left is mostly noise.
const STILL: f64 = 0.1;

/// The normal deviate of the switch tests' false-alarm probability
/// ([`chi_square_upper`]): 3·10⁻⁷ per test, tested at every sample, noise
/// alone restarts the window about once an hour at 1 kHz.
const SWITCH_CONFIDENCE: f64 = 5.0;

/// The tails of the window the release test tries (s).
const RELEASE_TAILS: [f64; 4] = [0.05, 0.1, 0.2, 0.3];

/// The release test runs once in this period (s): its cost is the
/// window's length times the tasks', its evidence grows slowly.
const RELEASE_PERIOD: f64 = 0.01;

/// A velocity jump between blocks of increments counts as a task switch
/// above this fraction of the motion's speed (an exponential motion's
/// third difference over three blocks is `(λ m dt)²` of its speed: 2 % at
/// λ = 3/s and 50 ms blocks).
const JUMP: f64 = 0.3;

/// Raw sample's projected increment at its next level, from the level
/// below: `P^{A_ℓ+1} u = P^{A_ℓ} u − V Vᵀ P^{A_ℓ} u` over the level's new
/// directions `V`, and `J P^{A_ℓ+1} u` through `J V` (no product by `J`).
fn project_level(raw: &mut Raw, n: usize, rows: usize) {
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

/// Longest block of the fits' running moments (s; at most a quarter of the
/// window): removals cancel within a block only ([`fit_sums`]).
const FIT_BLOCK: f64 = 0.25;
