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
//!   projected at every level, `P^{A_ℓ} u` and `Jᵢ P^{A_ℓ} u`. The
//!   features, Jacobians and chain are made between samples
//!   ([`Stream::prepare`]), the Jacobians at the sample predicted from
//!   the samples before it, as the batch's
//!   ([`crate::recognize::samples::jacobian_configuration`], whose doc
//!   gives the reason);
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

mod caches;
pub(crate) mod fit_sums;
mod gaze;
mod hypothesis;
mod levels;
mod release;
mod switch;

use std::collections::VecDeque;

use crate::bag::resample;
use crate::model::se3::Se3;
use crate::model::{Data, Model, ModelError};
use crate::recognize::dequantise::Dequantiser;
use crate::recognize::noise::{Filter, NoiseHistogram};
use crate::recognize::Settings;
use crate::task::{Evaluator, Pool};
use caches::{Budget, Out, Raw, Scratch, Subset};
use fit_sums::FitWindow;
use levels::LevelSums;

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
    /// Fewest output samples in the window for a new selection (with fewer,
    /// the held hypothesis, if any, is repeated); also the shortest tail of
    /// the release test and the newest outputs of the unexplained-motion
    /// test.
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
    /// Whether its motion is the controller's measured velocities
    /// ([`Stream::push_state`]), not the differentiated angles.
    pub measured: bool,
}

/// A task of the hypothesis before a switch, as [`Stream::carry`] keeps it.
#[derive(Debug, Clone, Copy)]
struct Kept {
    task: usize,
    gain: f64,
    residue: f64,
}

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
    /// The next push's output begun between samples (its fit signal in
    /// the fits already, [`Stream::next_output_ahead`]).
    next_out: Option<Out>,
    /// The window's fits per task (residual per second, rate) and the
    /// fits' generation they are of ([`Stream::window_fits`]).
    fitted: (u64, Vec<(f64, f64)>),
    /// Level terms of outputs gone or truncated, for the next ones' (their
    /// per-task buffers kept: an output's levels allocate nothing).
    spare_terms: Vec<levels::LevelTerms>,
    /// Absolute raw index where the current segment (window) starts.
    segment: usize,
    /// The segment's fit signals' reference: its first sample's features.
    reference: Option<Vec<crate::task::Feature>>,
    /// Smoothing half-width, kernels by `before` (0..=h), centred gain.
    h: usize,
    kernels: Vec<Option<(f64, Vec<f64>)>>,
    centred: Filter,
    noise: NoiseHistogram,
    /// The session's samples carry measured joint velocities
    /// ([`Stream::push_state`]).
    velocities: bool,
    /// Whether the session's source of motion was chosen (once the angles'
    /// noise is known), and whether it is the measured velocities (the
    /// outputs' velocities, instead of the differentiated angles).
    source_chosen: bool,
    measured: bool,
    /// The measured velocities' third differences.
    velocity_noise: NoiseHistogram,
    /// With measured velocities, the half-width the angles' noise would
    /// smooth them with (0 until the noise is known): the velocity-jump
    /// test's blocks, which average the angles as that smoothing would.
    jump_h: usize,
    /// Encoder quantisation seen in the joint angles, undone as each
    /// sample arrives.
    dequantiser: Dequantiser,
    /// Running sums over the outputs of the noise weights and their squares.
    weight_sum: f64,
    weight_sq: f64,
    /// Per task `Σ ‖Jᵢ‖²` over the outputs.
    jn2_sum: Vec<f64>,
    /// The cached selection order.
    order: Vec<usize>,
    /// The active tasks when the window last restarted at a switch (less
    /// those released since): the selection's prior
    /// ([`Evidence::prior`](crate::recognize::select::Evidence::prior)).
    prior: Vec<usize>,
    /// The prior's tasks a hypothesis may keep while their coordinates do
    /// not move ([`Stream::carry`]), with their gains and residues at the
    /// switch: less those whose coordinates have moved.
    kept: Vec<Kept>,
    /// The newest output's raw index at the previous hop
    /// ([`Stream::release_due`]).
    release_checked: Option<usize>,
    /// The subsets the minimal explanation asked for.
    subsets: Vec<Subset>,
    /// Subsets let go of, freed a share at a time between samples
    /// ([`Stream::free_retired`]): one holds an allocation per raw sample
    /// of the window, and freeing a window's worth at a switch took
    /// 0.5–0.6 ms of the push.
    retired: Vec<Subset>,
    sums: LevelSums,
    fits: FitWindow,
    last_t: Option<f64>,
    last_step: Option<f64>,
    /// The window's motion beyond the noise per second, at its highest
    /// since the window (re)started.
    peak_rate: f64,
    /// The held hypothesis is held because the robot has converged: its
    /// gains are those it was recognised with while it moved, which the
    /// window's own fit no longer determines (the release test's behaviour).
    converged: bool,
    /// Hops since the last completed selection.
    unanswered: usize,
    /// The selection order as the last hop left it: the hysteresis's
    /// preference ([`Evidence::preferred`](crate::recognize::select::Evidence::preferred)),
    /// whatever order a selection run ahead left the caches in.
    preferred: Vec<usize>,
    /// The cached order's last change was a selection's run ahead
    /// (a hop that may make everything makes its levels).
    set_ahead: bool,
    /// Per (task, the other tasks) of the held hypothesis, the stop test's
    /// caches by raw sample ([`switch`]).
    stop_caches: Vec<switch::StopCache>,
    /// The stop test's samples start here (absolute raw index): where the
    /// held hypothesis lost a task, whose motion the window before holds.
    stop_since: usize,
    /// The release test under way ([`switch`]).
    release: Option<switch::ReleaseTest>,
    /// Raw samples per block of the release tests, once chosen.
    release_block: Option<usize>,
    /// The joint-angle noise σ the smoothing was last chosen with, and the
    /// values of its estimate.
    smoothing_noise: Option<(f64, u64)>,
    since_hop: usize,
    switched: bool,
    switches: u64,
    /// Lost samples filled so far ([`Stream::fill_slots`]).
    filled: u64,
    last: Option<Hypothesis>,
    /// Whether [`Stream::prepare`] ran since the last push (then the push
    /// does not repeat its work).
    prepared: bool,
    /// Whether the caller calls [`Stream::prepare_until`] (it has once):
    /// then a push after a missed one leaves its work to the next.
    caller_prepares: bool,
    /// Samples' shares of the rebuild and the release test that
    /// [`Stream::prepare_until`] has not done yet, and whether its last
    /// call did none of them (the next does one whatever it is told).
    owed: usize,
    starved: bool,
    scratch: Scratch,
    /// The Gaze tasks whose pool gives no scene point, and their points
    /// estimated so far ([`gaze`]).
    gazes: Vec<usize>,
    gaze: gaze::Estimates,
}

impl Stream {
    /// A stream for a robot model and task pool.
    pub fn new(model: Model, pool: Pool, settings: StreamSettings) -> Self {
        let ev = Evaluator::new(&model, &pool);
        let n = ev.n();
        let first = model.actuated_idx_q();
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
        let gazes = pool.gazes_without_point();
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
            next_out: None,
            fitted: (u64::MAX, Vec::new()),
            spare_terms: Vec::new(),
            segment: 0,
            reference: None,
            h: 0,
            kernels: Vec::new(),
            centred: Filter::centred(1),
            noise: NoiseHistogram::default(),
            velocities: false,
            source_chosen: false,
            measured: false,
            velocity_noise: NoiseHistogram::default(),
            jump_h: 0,
            dequantiser: Dequantiser::default(),
            weight_sum: 0.0,
            weight_sq: 0.0,
            jn2_sum: vec![0.0; k],
            order: Vec::new(),
            prior: Vec::new(),
            kept: Vec::new(),
            release_checked: None,
            subsets: Vec::new(),
            retired: Vec::new(),
            sums: LevelSums::new(k),
            fits,
            last_t: None,
            last_step: None,
            peak_rate: 0.0,
            converged: false,
            unanswered: 0,
            preferred: Vec::new(),
            set_ahead: false,
            stop_caches: Vec::new(),
            stop_since: 0,
            release: None,
            release_block: None,
            smoothing_noise: None,
            since_hop: 0,
            switched: false,
            switches: 0,
            filled: 0,
            last: None,
            prepared: false,
            caller_prepares: false,
            owed: 0,
            starved: false,
            scratch: Scratch::default(),
            gazes,
            gaze: gaze::Estimates::default(),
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

    /// Lost samples filled so far: the free slots of steps of more than
    /// one period ([`resample::slots_spanned`]).
    pub fn filled(&self) -> u64 {
        self.filled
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
        self.stop_since = 0;
        self.stop_caches.clear();
        self.release = None;
        self.release_block = None;
        self.noise.clear();
        self.velocity_noise.clear();
        self.jump_h = 0;
        self.source_chosen = false;
        self.measured = false;
        self.dequantiser.clear();
        self.smoothing_noise = None;
        self.anchor = None;
        self.restart_window(0);
        self.h = 0;
        self.last = None;
        self.prior.clear();
        self.kept.clear();
        self.release_checked = None;
        self.gaze.restart();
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
        self.spare_outs.extend(self.next_out.take());
        self.sums.clear();
        self.fits.clear();
        self.order.clear();
        self.preferred.clear();
        self.set_ahead = false;
        self.retired.append(&mut self.subsets);
        self.release = None;
        self.weight_sum = 0.0;
        self.weight_sq = 0.0;
        self.jn2_sum.fill(0.0);
        self.segment = segment;
        self.reference = None;
        self.peak_rate = 0.0;
        self.converged = false;
        self.unanswered = 0;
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

    /// Whether the outputs are measured velocities ([`Stream::push_state`];
    /// false until the source is chosen).
    pub fn measured_velocities(&self) -> bool {
        self.measured
    }

    /// Adds a sample at time `t` (s); every hop returns a new hypothesis.
    pub fn push(&mut self, t: f64, q: &[f64]) -> Result<Option<Hypothesis>, SampleError> {
        self.push_state(t, q, None)
    }

    /// Adds a sample with, if the controller measures them, its actuated
    /// joints' velocities `v` (rad/s, the model's velocity order after the
    /// free-flyer), as `analyze` takes a recording's `v.` columns. Once the
    /// angles' noise is known (before the first output), the session's
    /// source is chosen by the batch's rule ([`Settings::prefer_measured`]):
    /// the velocities, if they are at most as noisy as the differentiated
    /// angles, are the outputs' velocities, each its own sample's (one
    /// sample's lag, no smoothing); otherwise the angles are
    /// differentiated. A session whose samples start or stop carrying
    /// velocities restarts the stream: one window is one source.
    pub fn push_state(
        &mut self,
        t: f64,
        q: &[f64],
        v: Option<&[f64]>,
    ) -> Result<Option<Hypothesis>, SampleError> {
        self.validate(t, q)?;
        if let Some(v) = v {
            crate::model::check_joint_velocities(&self.model, v)?;
        }
        if v.is_some() != self.velocities {
            self.reset();
            self.velocities = v.is_some();
        }
        // the periods the step spans: more than one where samples were lost
        let mut slots = 1;
        if let (Some(prev), Some(step)) = (self.last_t, self.last_step) {
            let gap = t - prev;
            if gap > 0.5 || gap > self.settings.gap_factor * step {
                self.reset();
            } else {
                slots = self.slots(gap);
            }
        }
        if let Some(prev) = self.last_t {
            self.last_step = Some((t - prev) / slots as f64);
        }
        self.last_t = Some(t);
        // the previous sample's caches, and the rebuild's and the release
        // test's shares, if `prepare` did not do them (a real-time caller,
        // `prepare_until`, does the shares at its next call: a sample that
        // comes early does not wait for them)
        if let Some(prev) = self.newest() {
            self.evaluate(prev)?;
        }
        if !std::mem::take(&mut self.prepared) {
            if self.caller_prepares {
                self.owed = (self.owed + 1).min(OWED_SHARES);
            } else {
                self.share(&mut || false);
            }
        }
        let mut raw = self.fresh_raw(t);
        raw.q.extend_from_slice(q);
        crate::model::normalize(&self.model, &mut raw.q);
        let noise = &self.noise;
        self.dequantiser
            .push(t, &mut raw.q[self.first..], || noise.sigma());
        if let Some(v) = v.filter(|_| self.settings.recognize.use_velocities) {
            raw.v.extend_from_slice(v);
        }
        if slots > 1 {
            self.fill_slots(&raw, slots)?;
        }
        self.append(raw)?;
        self.since_hop += 1;
        if self.since_hop < self.settings.hop.max(1) {
            return Ok(None);
        }
        self.since_hop = 0;
        Ok(self.hypothesis())
    }

    /// The periods a step of `gap` s spans, as a bag's slots are counted
    /// ([`resample::slots_spanned`]; jittered stamps are one period each, lost
    /// samples leave slots free), at the mean period of the samples held
    /// (at least four).
    fn slots(&self, gap: f64) -> usize {
        let period = self.period();
        if self.raws.len() < 4 || period <= 0.0 {
            return 1;
        }
        resample::slots_spanned(gap, period)
    }

    /// A raw sample at `t`, from the spare buffers, with nothing made yet.
    fn fresh_raw(&mut self, t: f64) -> Raw {
        let mut raw = self.spare_raws.pop().unwrap_or_default();
        raw.t = t;
        raw.q.clear();
        raw.d3.clear();
        raw.v.clear();
        raw.dv.clear();
        raw.evaluated = false;
        raw.u.clear();
        raw.w.clear();
        raw.p.clear();
        raw.z.clear();
        raw.rank.clear();
        raw.rank.push(0);
        raw.basis.clear();
        raw.jv.clear();
        raw.ju2.clear();
        raw
    }

    /// The free slots of a step over `slots` periods to `next` (lost
    /// samples), filled on the line from the newest sample to `next`
    /// ([`resample::interpolate`], as a bag's: its angles as measured and
    /// dequantised, a free-flyer's quaternion normalised after, the
    /// measured velocities likewise): the differentiator, the jump test and
    /// the noise estimate count in periods.
    fn fill_slots(&mut self, next: &Raw, slots: usize) -> Result<(), SampleError> {
        let Some(newest) = self.newest() else {
            return Ok(());
        };
        let last = self.raw(newest);
        let ends = [last.t, next.t];
        let at: Vec<f64> = (1..slots)
            .map(|i| last.t + i as f64 / slots as f64 * (next.t - last.t))
            .collect();
        let q = resample::interpolate(&ends, &[last.q.clone(), next.q.clone()], &at);
        let v = (last.v.len() == next.v.len())
            .then(|| resample::interpolate(&ends, &[last.v.clone(), next.v.clone()], &at));
        for (i, (t, q)) in at.into_iter().zip(q).enumerate() {
            let mut fill = self.fresh_raw(t);
            fill.q.extend_from_slice(&q);
            crate::model::normalize(&self.model, &mut fill.q);
            if let Some(v) = &v {
                fill.v.extend_from_slice(&v[i]);
            }
            self.append(fill)?;
            self.filled += 1;
        }
        Ok(())
    }

    /// Appends a raw sample to the window: its noise, the increment from
    /// the one before (evaluated first), the jump test, the new output.
    fn append(&mut self, raw: Raw) -> Result<(), SampleError> {
        if let Some(prev) = self.newest() {
            self.evaluate(prev)?;
        }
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
        Ok(())
    }

    /// Does ahead, between samples, the work the next sample does not
    /// change: the newest sample's features, Jacobians and projector chain
    /// ([`Stream::evaluate`]), the bounded rebuild after an order change,
    /// the release test's share, the merge of the fits' running blocks. A
    /// caller calls it after taking a hypothesis, while it waits for the
    /// next sample; what it did not do, the next push does first. The
    /// hypotheses are the same with or without it.
    pub fn prepare(&mut self) {
        if let Some(newest) = self.newest() {
            if self.evaluate(newest).is_err() {
                return; // refused at validation already; nothing to do
            }
        }
        if !std::mem::replace(&mut self.prepared, true) {
            self.share(&mut || false);
        }
        self.prepare_stops();
        self.fits.prepare();
        self.refit();
    }

    /// [`Stream::prepare`] for a real-time caller (the daemon): it stops
    /// between its steps, and between the rebuild's and the release test's
    /// units, once `stop()` is true (the caller asks whether the next
    /// sample has come). From its first call on, a push leaves the
    /// samples' shares of the rebuild, the release test and the freeing to
    /// it (it still makes the previous sample's own caches, which its
    /// increment needs), so that a sample that comes early does not wait
    /// for them: the shares a call could not do are owed (at most
    /// [`OWED_SHARES`]), and the next calls do them while no sample waits.
    /// A call after one that did none of those owed does one whatever
    /// `stop` says, so that a caller always behind still has them done.
    /// With `stop` always false, and called after every sample, the
    /// hypotheses are those without it.
    pub fn prepare_until(&mut self, mut stop: impl FnMut() -> bool) {
        self.caller_prepares = true;
        if !std::mem::replace(&mut self.prepared, true) {
            self.owed = (self.owed + 1).min(OWED_SHARES);
        }
        let forced = std::mem::take(&mut self.starved);
        if stop() && !forced {
            self.starved = self.owed > 0;
            return;
        }
        if let Some(newest) = self.newest() {
            if self.evaluate(newest).is_err() {
                return;
            }
        }
        let mut done = 0;
        while self.owed > 0 {
            if forced && done == 0 {
                self.share(&mut || false);
            } else if stop() {
                break;
            } else {
                self.share(&mut stop);
            }
            self.owed -= 1;
            done += 1;
        }
        self.starved = self.owed > 0 && done == 0;
        if stop() {
            return;
        }
        self.prepare_stops();
        self.fits.prepare();
        self.refit();
    }

    /// One sample's share of the work between samples: the bounded
    /// rebuild, the release test's units, the freeing of retired subsets,
    /// what the next sample's output needs no sample for
    /// ([`Stream::next_output_ahead`]), each stopping once `stop()` is
    /// true.
    fn share(&mut self, stop: &mut dyn FnMut() -> bool) {
        self.rebuild_until(Budget::units(self.settings.rebuild_budget), stop);
        self.select_ahead(stop);
        self.release_work(stop);
        if !stop() {
            self.free_retired();
            self.next_output_ahead();
        }
    }
}

/// The most samples' shares of the work between samples a real-time caller
/// ([`Stream::prepare_until`]) owes: after a long stall the release test
/// and the rebuild catch up by this many samples at most.
const OWED_SHARES: usize = 32;

/// Longest block of the fits' running moments (s; at most a quarter of the
/// window): removals cancel within a block only ([`fit_sums`]).
const FIT_BLOCK: f64 = 0.25;
