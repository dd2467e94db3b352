//! Switch detection: a velocity jump between blocks of increments, motion
//! left unexplained by the hypothesis, and the release of a held task
//! (the test itself is [`super::release`]).

use std::collections::VecDeque;

use nalgebra::DMatrix;

use super::caches::Budget;
use super::hypothesis::STILL;
use super::{release, Hypothesis, Stream};
use crate::linalg::{pseudo_inverse, PinvSettings};
use crate::recognize::noise::{chi_square_upper, NoiseModel};
use crate::recognize::samples::fit_signal;

/// One task `k` of a held hypothesis `A` and the others, for the stop
/// test: per raw sample (from absolute index `base`), `Jₖ J₍A∖k₎⁺` and the
/// task's motion outside the others' rows, once made.
#[derive(Debug, Clone, Default)]
pub(super) struct StopCache {
    task: usize,
    others: Vec<usize>,
    base: usize,
    samples: VecDeque<StopSample>,
    /// The task's dimension `m`.
    dim: usize,
    /// `Jₖ N₍A∖k₎ u` (m per raw sample from `base`, after the first
    /// `offset` values; zero where not [`StopSample::moved`]), `u` the
    /// increment to the next sample per second: in one piece, which the
    /// test reads over the whole window.
    motions: Vec<f64>,
    offset: usize,
}

/// One raw sample of a [`StopCache`].
#[derive(Debug, Clone, Default)]
struct StopSample {
    /// `Jₖ J₍A∖k₎⁺` (m × the others' rows).
    gain: Option<DMatrix<f64>>,
    /// Whether its motion is made.
    moved: bool,
    /// Whether a test counted it in its budget.
    tested: bool,
}

impl StopCache {
    /// Raw sample `k`'s entry (`k ≥ base`), the ones before `first`
    /// dropped.
    fn at(&mut self, k: usize, first: usize) -> &mut StopSample {
        while self.base < first && !self.samples.is_empty() {
            self.samples.pop_front();
            self.base += 1;
            self.offset += self.dim;
        }
        if self.samples.is_empty() {
            self.base = first.max(self.base);
            self.motions.clear();
            self.offset = 0;
        } else if self.offset > self.motions.len() / 2 {
            self.motions.drain(..self.offset);
            self.offset = 0;
        }
        while self.base + self.samples.len() <= k {
            self.samples.push_back(StopSample::default());
            self.motions.resize(self.motions.len() + self.dim, 0.0);
        }
        &mut self.samples[k - self.base]
    }

    /// Raw sample `k`'s motion (`base ≤ k`, an entry made).
    fn motion(&self, k: usize) -> &[f64] {
        let at = self.offset + (k - self.base) * self.dim;
        &self.motions[at..at + self.dim]
    }

    fn motion_mut(&mut self, k: usize) -> &mut [f64] {
        let at = self.offset + (k - self.base) * self.dim;
        &mut self.motions[at..at + self.dim]
    }
}

/// The means of `y` (`m` coordinates per sample) and of its times `t`
/// over the blocks of `b` consecutive raw samples (`raws`, their absolute
/// indices; a block starts at a multiple of `b`), complete blocks only.
fn block_means(
    raws: impl Iterator<Item = usize>,
    t: &[f64],
    y: &[f64],
    m: usize,
    b: usize,
) -> (Vec<f64>, Vec<f64>) {
    let (mut times, mut means) = (Vec::new(), Vec::new());
    let (mut block, mut count, mut tsum) = (usize::MAX, 0, 0.0);
    let mut sum = vec![0.0; m];
    for (k, raw) in raws.enumerate() {
        if raw / b != block {
            block = raw / b;
            (count, tsum) = (0, 0.0);
            sum.fill(0.0);
        }
        count += 1;
        tsum += t[k];
        for (s, v) in sum.iter_mut().zip(&y[k * m..(k + 1) * m]) {
            *s += v;
        }
        if count == b {
            times.push(tsum / b as f64);
            means.extend(sum.iter().map(|s| s / b as f64));
        }
    }
    (times, means)
}

/// A release test under way ([`Stream::begin_release`]): the held
/// hypothesis it tests and what its tasks tested so far showed.
#[derive(Debug, Clone)]
pub(super) struct ReleaseTest {
    active: Vec<usize>,
    gains: Vec<f64>,
    /// The newest raw sample when it began.
    newest: usize,
    /// The next of its units: 0 the behaviours, then task `(next − 1) / 2`'s
    /// drift (odd) or stop (even) ([`ReleaseTest::units`]).
    next: usize,
    /// Every task's behaviour for the stop tests, fitted once per test (its
    /// first unit): the window's first time `t₀` and each task's amplitude
    /// at the rate it was recognised with, its decay from `t₀`.
    behaviours: Option<(f64, Vec<Vec<f64>>)>,
    /// The first task whose feature drifted.
    drift: Option<usize>,
    /// The task whose stop explains its tail best, and how well.
    stop: Option<(usize, f64)>,
    /// Its tasks' behaviours' decays at the window's raw samples.
    decays: Decays,
}

impl ReleaseTest {
    /// Its units: the behaviours, then every task's drift and stop tests.
    fn units(&self) -> usize {
        2 * self.active.len() + 1
    }
}

/// `e^(−gⱼ (tₖ − T))` of every task `j` of a [`ReleaseTest`] (gain `gⱼ`)
/// at the raw samples `k` from `base`, `T` the time of its newest raw
/// sample when it began: made once per test for all of its tests, each of
/// which scales them to its window's first time `t₀`
/// ([`Decays::from`]).
#[derive(Debug, Clone, Default)]
struct Decays {
    reference: f64,
    base: usize,
    /// Per task, per raw sample from `base`.
    values: Vec<Vec<f64>>,
}

impl Decays {
    /// The decays from raw sample `first` up to `newest` (inclusive),
    /// `time` a raw sample's time.
    fn extend(&mut self, gains: &[f64], first: usize, newest: usize, time: impl Fn(usize) -> f64) {
        self.values.resize(gains.len(), Vec::new());
        if self.values.iter().all(Vec::is_empty) {
            self.base = first;
        }
        let decay = |g: f64, k: usize| (-g * (time(k) - self.reference)).exp();
        let base = self.base.min(first);
        for (&g, values) in gains.iter().zip(&mut self.values) {
            if first < self.base {
                // a switch restarted the window before the test's
                values.splice(0..0, (first..self.base).map(|k| decay(g, k)));
            }
            for k in base + values.len()..=newest {
                values.push(decay(g, k));
            }
        }
        self.base = base;
    }

    /// Task `j`'s decay from `t₀`, `e^(−gⱼ (tₖ − t₀))`, at raw sample `k`
    /// (from `base`, up to the newest extended).
    fn from(&self, j: usize, gain: f64, t0: f64) -> impl Fn(usize) -> f64 + '_ {
        let scale = (-gain * (self.reference - t0)).exp();
        move |k| self.values[j][k - self.base] * scale
    }
}

impl Stream {
    /// Increments per block of the velocity-jump test.
    pub(super) fn jump_block(&self) -> usize {
        if self.measured {
            self.jump_h.max(3)
        } else {
            self.h.max(3)
        }
    }

    /// Whether the velocity jumped within the newest blocks: the third
    /// difference of four consecutive block means of `m` joint-angle
    /// samples (`(B₃ − 3B₂ + 3B₁ − B₀)/(m dt)` per joint; zero on any
    /// quadratic motion) above what the noise gives (`20 σ²/m / (m dt)²`
    /// per joint, [`Stream::sigma`]: white noise, or an encoder's rounding, at
    /// [`SWITCH_CONFIDENCE`]) plus the square of [`JUMP`] of the motion's
    /// own speed (the curvature of a fast motion), the two summed.
    pub(super) fn jumped(&self) -> bool {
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
        // white noise averages down in a block mean, and so does an
        // encoder's rounding once the dequantiser has put its staircase
        // back on the motion's line (at most as white noise of the
        // quantum's variance: on seq_reach_release 0.02–0.09 of it)
        let noise = 20.0 * n * self.sigma().powi(2) / m as f64 / (md * md);
        t > chi_square_upper(noise, noise * (2.0 / n).sqrt(), SWITCH_CONFIDENCE)
            + JUMP * JUMP * speed
    }

    /// A task switch at raw sample `at`: the window restarts there, and the
    /// outputs of the new segment so far are made (off-centre near its start).
    pub(super) fn switch_at(&mut self, at: usize) {
        let at = at.max(self.raw_base);
        self.prior = self
            .last
            .as_ref()
            .map(|h| h.active.clone())
            .unwrap_or_default();
        self.kept = self.last.as_ref().map_or_else(Vec::new, |h| {
            (0..h.active.len())
                .map(|i| super::Kept {
                    task: h.active[i],
                    gain: h.gains[i],
                    residue: h.residues[i],
                })
                .collect()
        });
        self.restart_window(at);
        self.switched = true;
        self.switches += 1;
        self.rebuild_outputs(at);
    }

    /// The outputs of a window restarted at raw sample `at` so far, with
    /// a smoothing chosen for it (off-centre near its start).
    pub(super) fn rebuild_outputs(&mut self, at: usize) {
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

    /// A task of the held hypothesis released: its feature has left the
    /// behaviour fitted to it ([`release`]) over one of the newest tails of
    /// the window and the raw samples after it. The stream holds its
    /// hypothesis while the motion is too slow for a new selection (a
    /// converged robot, [`STILL`](super::hypothesis::STILL)); there a
    /// released task leaves no velocity to see, but its feature drifts
    /// from where it held it. The test of a hop ([`Stream::begin_release`])
    /// runs between the samples after it ([`Stream::release_work`]), and
    /// the hop after its last task has its answer: the hypothesis becomes
    /// the held one without the task; the window goes on.
    pub(super) fn released(&mut self) -> Option<Hypothesis> {
        let test = self.release.take_if(|t| t.next == t.units())?;
        let last = self
            .last
            .as_ref()
            .filter(|h| h.held && h.active == test.active)?;
        // the motion only the task explains stops long before its feature
        // drifts beyond the noise: the stop test, where it says anything,
        // decides which task went
        let i = test.stop.map(|(i, _)| i).or(test.drift)?;
        let mut h = last.clone();
        self.stop_since = test.newest;
        let gone = h.active[i];
        self.prior.retain(|&t| t != gone);
        self.kept.retain(|k| k.task != gone);
        h.active.remove(i);
        h.residues.remove(i);
        h.gains.remove(i);
        self.republish(h, false)
    }

    /// Whether a release test is due at this hop: one of the outputs since
    /// the previous hop is at a multiple of [`RELEASE_PERIOD`] (in
    /// samples), so that a caller asking for a hypothesis every `k`
    /// samples, or at the newest of a batch, still tests every period
    /// (with `k` a multiple of the period's samples, a fixed phase would
    /// test always or never). Called at every hop.
    pub(super) fn release_due(&mut self) -> bool {
        let Some(raw) = self.outs.back().map(|o| o.raw) else {
            return false;
        };
        let every = self.release_every();
        let due = match self.release_checked {
            Some(c) if c < raw => raw / every > c / every,
            _ => raw % every == 0,
        };
        self.release_checked = Some(raw);
        due
    }

    /// At a hop whose hypothesis is held and a test due
    /// ([`Stream::release_due`]): a release test of its tasks begins (none
    /// under way).
    pub(super) fn begin_release(&mut self) {
        if self.release.is_some() {
            return;
        }
        let Some(last) = self.last.as_ref().filter(|h| h.held) else {
            return;
        };
        let Some(newest) = self.newest() else {
            return;
        };
        self.release = Some(ReleaseTest {
            active: last.active.clone(),
            gains: last.gains.clone(),
            newest,
            next: 0,
            behaviours: None,
            drift: None,
            stop: None,
            decays: Decays {
                reference: self.raw(newest).t,
                base: newest,
                values: Vec::new(),
            },
        });
    }

    /// Samples per release test ([`RELEASE_PERIOD`]).
    fn release_every(&self) -> usize {
        ((RELEASE_PERIOD / self.period()).round() as usize).max(1)
    }

    /// The release test under way, its share of this sample: its units one
    /// by one (the behaviours, then each task's drift and stop tests),
    /// spread evenly over the test's period, so that it ends as the next
    /// one is due and no sample does more of it than another (at 1 kHz one
    /// unit per sample, at 200 Hz five of the nine of four tasks).
    /// [`Stream::prepare`] does it between samples, or the next sample
    /// before anything else: each unit sees the same window either way. It
    /// stops before a unit once `stop()` says so (a sample waiting,
    /// [`Stream::prepare_until`]: the rest of the share is not done, and
    /// the test ends that much later).
    pub(super) fn release_work(&mut self, stop: &mut dyn FnMut() -> bool) {
        let Some(mut test) = self.release.take() else {
            return;
        };
        let units = test.units();
        let end = (test.next + units.div_ceil(self.release_every())).min(units);
        while test.next < end && !stop() {
            let unit = test.next;
            test.next += 1;
            if unit == 0 {
                self.release_behaviours(&mut test);
            } else {
                self.release_task(&mut test, (unit - 1) / 2, unit % 2 == 0);
            }
        }
        self.release = Some(test);
    }

    /// Whether the test's hypothesis is still the one published; if not,
    /// the test ends with nothing found.
    fn release_current(&self, test: &mut ReleaseTest) -> bool {
        let current = self
            .last
            .as_ref()
            .is_some_and(|h| h.held && h.active == test.active);
        if !current {
            test.next = test.units();
        }
        current
    }

    /// The release tests' samples: the window's outputs, then the raw
    /// samples after the newest one that are evaluated (the features are
    /// joint-angle functions, without the smoothing's lag), and their
    /// times; `None` without outputs.
    fn release_samples(&self) -> Option<(std::ops::Range<usize>, Vec<f64>)> {
        let (out, newest) = (self.outs.back()?, self.newest()?);
        let first = out.raw + 1;
        let end = (first..=newest)
            .find(|&k| !self.raw(k).evaluated)
            .unwrap_or(newest + 1);
        let after = first..end;
        let times = self
            .outs
            .iter()
            .map(|o| o.t)
            .chain(after.clone().map(|k| self.raw(k).t))
            .collect();
        Some((after, times))
    }

    /// Task `task`'s fit signal over the release tests' samples
    /// ([`Stream::release_samples`]), into `self.scratch.task`.
    fn release_signal(&mut self, task: usize, after: std::ops::Range<usize>) {
        let (lo, hi) = (self.offsets[task], self.offsets[task + 1]);
        let m = hi - lo;
        let y = &mut self.scratch.task;
        y.clear();
        for o in &self.outs {
            y.extend_from_slice(&o.y[lo..hi]);
        }
        if let Some(reference) = &self.reference {
            for k in after {
                let start = y.len();
                y.resize(start + m, 0.0);
                let raw = &self.raws[k - self.raw_base];
                fit_signal(&raw.features[task], &reference[task], &mut y[start..]);
            }
        }
    }

    /// The release test's first unit: every task's behaviour for its stop
    /// tests, its amplitude at the rate it was recognised with over the
    /// window, fitted once for all of them (a third of a stop test's cost
    /// when each fitted its own).
    fn release_behaviours(&mut self, test: &mut ReleaseTest) {
        if test.active.len() < 2 || !self.release_current(test) {
            return;
        }
        let Some((after, times)) = self.release_samples() else {
            return;
        };
        let newest = self.newest().expect("a sample");
        test.decays
            .extend(&test.gains, self.outs[0].raw, newest, |k| self.raw(k).t);
        let mut amplitudes = Vec::with_capacity(test.active.len());
        for (j, &task) in test.active.iter().enumerate() {
            self.release_signal(task, after.clone());
            let decay = test.decays.from(j, test.gains[j], times[0]);
            let phi: Vec<f64> = self
                .outs
                .iter()
                .map(|o| o.raw)
                .chain(after.clone())
                .map(decay)
                .collect();
            amplitudes.push(release::amplitude(
                &phi,
                &self.scratch.task,
                self.dims[task],
            ));
        }
        test.behaviours = Some((times[0], amplitudes));
    }

    /// Task `i` of the test's hypothesis over the current window: the drift
    /// of its feature from its behaviour (unless a task before it drifted),
    /// or (`stop`) the stop test ([`Stream::stopped`]).
    fn release_task(&mut self, test: &mut ReleaseTest, i: usize, stop: bool) {
        if !self.release_current(test) || (!stop && test.drift.is_some()) {
            return;
        }
        let dt = self.period();
        let b = self.release_block();
        let nw = self.outs.len() / b;
        let tails: Vec<usize> = RELEASE_TAILS
            .iter()
            .map(|s| ((s / (b as f64 * dt)).round() as usize).max(self.settings.min_samples))
            .filter(|&r| 3 * r <= nw)
            .collect();
        if tails.is_empty() {
            return;
        }
        if stop {
            let (Some(first), Some(newest)) = (self.outs.front(), self.newest()) else {
                return;
            };
            // the decays up to the newest sample, which the stop test reads
            test.decays
                .extend(&test.gains, first.raw, newest, |k| self.raw(k).t);
            if let Some(fit) = self.stopped(test, i, &tails) {
                if test.stop.is_none_or(|(_, b)| fit < b) {
                    test.stop = Some((i, fit));
                }
            }
            return;
        }
        let Some((after, times)) = self.release_samples() else {
            return;
        };
        let task = test.active[i];
        let m = self.dims[task];
        self.release_signal(task, after.clone());
        // the behaviour: once the robot has converged, the rate the task
        // was recognised with; a converged task's window fit is
        // ill-determined, and a drift after its release bends it (to the
        // slowest rate, a trend that follows the drift)
        let rate = if self.converged {
            test.gains[i]
        } else {
            self.refit();
            self.fitted.1[task].1
        };
        let rounding = self.rounding(task);
        let raws = self.outs.iter().map(|o| o.raw).chain(after);
        let (t, y) = block_means(raws, &times, &self.scratch.task, m, b);
        let grid = release::Grid::new(&t);
        let rate = release::Rate::Estimated(rate);
        let stats = release::statistics(&grid, &y, m, rate, &tails, rounding, SWITCH_CONFIDENCE);
        if stats.iter().flatten().any(|&(s, l)| s > l) {
            test.drift = Some(i);
        }
    }

    /// Raw samples per block of the release tests: a block of
    /// [`RELEASE_STEP`] at higher rates (their means, their sums), so that
    /// the tests' cost does not grow with the rate.
    /// Chosen once per session, at its first test, from the mean period
    /// of the window then.
    fn release_block(&mut self) -> usize {
        let dt = self.period();
        *self.release_block.get_or_insert_with(|| {
            if dt > 0.0 {
                ((RELEASE_STEP / dt).round() as usize).max(1)
            } else {
                1
            }
        })
    }

    /// An encoder's rounding per coordinate of task `task`'s feature, where
    /// the noise does not dither it (then it is white, in the noise): its
    /// quantum's variance times `‖Jᵢ‖²` shared over its rows.
    fn rounding(&self, task: usize) -> f64 {
        let jn2 = self.jn2_sum[task] / self.outs.len().max(1) as f64;
        let q = self.dequantiser.quantisation();
        q.variance_above(self.noise.sigma()) * jn2 / self.dims[task] as f64
    }

    /// Whether task `i` of the test's hypothesis stopped its motion outside
    /// the other tasks' rows ([`release::stop_statistics`]): beyond its
    /// limit on a tail, how well its stop explains the tail at best (the
    /// test keeps the task whose stop explains its tail best). Every
    /// active task's behaviour is the test's ([`ReleaseTest::behaviours`]:
    /// its amplitude, its gain's decay from `t₀`); `None` before its first
    /// unit made them.
    fn stopped(&mut self, test: &ReleaseTest, i: usize, tails: &[usize]) -> Option<f64> {
        let (active, gains) = (&test.active, &test.gains);
        let (t0, amplitudes) = test.behaviours.as_ref()?;
        let t0 = *t0;
        if active.len() < 2 {
            return None;
        }
        let dt = self.period();
        let size = self.release_block();
        let newest = self.newest()?;
        let start = self.outs.front()?.raw.max(self.stop_since);
        // the raw samples whose increment is known
        let end = (start..newest)
            .find(|&k| !self.raw(k).evaluated || self.raw(k).u.is_empty())
            .unwrap_or(newest);
        self.stop_caches
            .retain(|c| active.contains(&c.task) && c.others.iter().all(|t| active.contains(t)));
        let task = active[i];
        let others: Vec<usize> = active.iter().copied().filter(|&t| t != task).collect();
        // the others' null-space projection of each increment: a subset
        let _ = self.subset_stats(
            &others,
            dt,
            Budget::units(self.settings.rebuild_budget),
            false,
        );
        let s = self.subsets.iter().position(|s| s.tasks == others)?;
        self.subsets[s].idle = 0;
        let c = self.stop_cache(task, &others);
        // the samples from `lo`: newest first, at most a budget of new
        // ones per test
        let (a, b, rows) = (self.offsets[task], self.offsets[task + 1], self.rows);
        let measured = self.measured;
        let mut counted = 0;
        let mut lo = end;
        while lo > start {
            let k = lo - 1;
            let sub = &self.subsets[s];
            // the angles' increments: with measured velocities, their own
            let Some(Some((_, _, Some(p), pw))) = sub.raws.get(k - sub.raw_base) else {
                break;
            };
            let p = match pw {
                Some(w) if measured => w,
                _ => p,
            };
            let raw = &self.raws[k - self.raw_base];
            let entry = self.stop_caches[c].at(k, self.raw_base);
            let centre = k % size == size / 2;
            if !entry.tested {
                if counted == STOP_GAINS_PER_TEST {
                    break;
                }
                counted += 1;
                entry.tested = true;
            }
            let moved = std::mem::replace(&mut entry.moved, true);
            let gained = entry.gain.is_some();
            if !moved {
                let motion = self.stop_caches[c].motion_mut(k);
                for (col, &x) in raw.jac.chunks_exact(rows.max(1)).zip(p) {
                    for (v, j) in motion.iter_mut().zip(&col[a..b]) {
                        *v += j * x;
                    }
                }
            }
            if centre && !gained {
                let gain = self.stop_gain(k, task, &others);
                self.stop_caches[c].at(k, self.raw_base).gain = Some(gain);
            }
            lo = k;
        }
        // whole blocks from `lo`
        let lo = lo.div_ceil(size) * size;
        let blocks = end.saturating_sub(lo) / size;
        let len = blocks + 1;
        if 3 * tails.iter().copied().min().unwrap_or(usize::MAX) > len {
            return None;
        }
        // the task's motion outside the others' rows and the
        // hypothesis' prediction of it, summed from `lo`
        let m = self.dims[task];
        let mut times = Vec::with_capacity(len);
        let mut y = Vec::with_capacity(len * m);
        let mut pred = Vec::with_capacity(len * m);
        times.push(self.raw(lo).t);
        y.resize(m, 0.0);
        pred.resize(m, 0.0);
        // task j's behaviour's velocity at raw sample k is `−gⱼ aⱼ eⱼ(k)`,
        // `eⱼ(k) = exp(−gⱼ (tₖ − t₀))`: its running sums over a block are
        // the amplitude's times those of the scalar `eⱼ`
        let decays: Vec<_> = (0..active.len())
            .map(|j| test.decays.from(j, gains[j], t0))
            .collect();
        let cache = &self.stop_caches[c];
        let ro: usize = (0..active.len())
            .filter(|&j| j != i)
            .map(|j| amplitudes[j].len())
            .sum();
        // per block: the running sums of the task's motion (y, carried
        // over) and of every task's `eⱼ dt` (from the block's start), and
        // their sums over the block's samples (for the means)
        let (mut cy, mut sy) = (vec![0.0; m], vec![0.0; m]);
        let (mut ce, mut se) = (vec![0.0; active.len()], vec![0.0; active.len()]);
        let (mut co, mut so) = (vec![0.0; ro], vec![0.0; ro]);
        let (mut pred_end, mut kv, mut kc) = (vec![0.0; m], vec![0.0; m], vec![0.0; m]);
        let scale = 1.0 / size as f64;
        'blocks: for block in 0..blocks {
            let first = lo + block * size;
            let Some(gain) = &cache.samples[first + size / 2 - cache.base].gain else {
                break;
            };
            sy.fill(0.0);
            ce.fill(0.0);
            se.fill(0.0);
            let mut t = 0.0;
            for k in first..first + size {
                if !cache.samples[k - cache.base].moved {
                    break 'blocks;
                }
                for ((c, s), v) in cy.iter_mut().zip(sy.iter_mut()).zip(cache.motion(k)) {
                    *c += v * dt;
                    *s += *c;
                }
                for (j, (c, s)) in ce.iter_mut().zip(se.iter_mut()).enumerate() {
                    *c += decays[j](k) * dt;
                    *s += *c;
                }
                t += self.raw(k + 1).t;
            }
            // the others' velocities' running sums, coordinate by coordinate
            let mut col = 0;
            for j in (0..active.len()).filter(|&j| j != i) {
                for a in &amplitudes[j] {
                    let v = -gains[j] * a;
                    co[col] = v * ce[j];
                    so[col] = v * se[j];
                    col += 1;
                }
            }
            // Jₖ J₍A∖k₎⁺ v₍A∖k₎ at the block's centre, column by column
            // (the gain is column-major): over the block's means and its end
            kv.fill(0.0);
            kc.fill(0.0);
            for ((column, &vs), &vc) in gain.as_slice().chunks_exact(m).zip(&so).zip(&co) {
                for ((x, xc), g) in kv.iter_mut().zip(kc.iter_mut()).zip(column) {
                    *x += g * vs;
                    *xc += g * vc;
                }
            }
            y.extend(sy.iter().map(|s| s * scale));
            // the task's own velocity's running sums
            let own = -gains[i];
            for (r, a) in amplitudes[i].iter().enumerate() {
                let (cv, sv) = (own * a * ce[i], own * a * se[i]);
                pred.push(pred_end[r] + (sv - kv[r]) * scale);
                pred_end[r] += cv - kc[r];
            }
            times.push(t * scale);
        }
        let stats = release::stop_statistics(
            &times,
            &y,
            &pred,
            m,
            tails,
            self.rounding(task),
            SWITCH_CONFIDENCE,
        );
        stats
            .iter()
            .flatten()
            .filter(|&&(ratio, fit)| ratio > 1.0 && fit < STOP_FIT_Z)
            .map(|&(_, fit)| fit)
            .fold(None, |x: Option<f64>, f| Some(x.map_or(f, |x| x.min(f))))
    }

    /// Between samples ([`Stream::prepare`]): the held hypothesis' stop
    /// caches' `Jₖ J₍A∖k₎⁺` at the newest sample, off the push path (the
    /// test makes what is missing, and its budget counts samples new to
    /// it, whoever made them: the hypotheses are the same either way).
    pub(super) fn prepare_stops(&mut self) {
        let Some(k) = self.newest() else {
            return;
        };
        // the blocks, once a test chose them
        let Some(b) = self.release_block else {
            return;
        };
        if !self.last.as_ref().is_some_and(|h| h.held) || !self.raw(k).evaluated || k % b != b / 2 {
            return;
        }
        for c in 0..self.stop_caches.len() {
            let base = self.raw_base;
            if self.stop_caches[c].at(k, base).gain.is_some() {
                continue;
            }
            let others = std::mem::take(&mut self.stop_caches[c].others);
            let gain = self.stop_gain(k, self.stop_caches[c].task, &others);
            let cache = &mut self.stop_caches[c];
            cache.others = others;
            cache.at(k, base).gain = Some(gain);
        }
    }

    /// The stop cache of `task` and `others`, made if new.
    fn stop_cache(&mut self, task: usize, others: &[usize]) -> usize {
        if let Some(c) = self
            .stop_caches
            .iter()
            .position(|c| c.task == task && c.others == others)
        {
            return c;
        }
        self.stop_caches.push(StopCache {
            task,
            others: others.to_vec(),
            base: self.raw_base,
            samples: VecDeque::new(),
            dim: self.dims[task],
            motions: Vec::new(),
            offset: 0,
        });
        self.stop_caches.len() - 1
    }

    /// `Jₖ J₍A∖k₎⁺` at raw sample `k`: what the others' task velocities do
    /// to task `task`'s feature through their minimum-norm joint motion.
    fn stop_gain(&self, k: usize, task: usize, others: &[usize]) -> DMatrix<f64> {
        let (n, rows) = (self.n, self.rows);
        let raw = self.raw(k);
        let block = |t: usize| {
            let (lo, hi) = (self.offsets[t], self.offsets[t + 1]);
            DMatrix::<f64>::from_fn(hi - lo, n, |r, c| raw.jac[c * rows + lo + r])
        };
        let ro: usize = others.iter().map(|&t| self.dims[t]).sum();
        let mut jo = DMatrix::<f64>::zeros(ro, n);
        let mut r0 = 0;
        for &t in others {
            let b = block(t);
            jo.rows_mut(r0, b.nrows()).copy_from(&b);
            r0 += b.nrows();
        }
        let mut pinv = DMatrix::<f64>::zeros(n, ro);
        let settings = PinvSettings {
            threshold: self.settings.recognize.pinv.threshold,
            damping: 0.0,
        };
        pseudo_inverse(&jo, settings, &mut pinv);
        block(task) * pinv
    }

    /// Restarts the window when motion resumes while the hypothesis is held
    /// for a converged robot ([`STILL`](super::hypothesis::STILL)): over
    /// the newest [`RESUMED`] s of outputs, the motion beyond the noise is
    /// significantly more than the noise (z = 5), and either at least
    /// `STILL` of the window's peak rate or [`RESUMED_GROWTH`] times that
    /// of the [`RESUMED`] s before, by twice what noise alone exceeds. A
    /// task joining a converged stack would otherwise wait for the
    /// window's average to leave the hold: at 5 mrad on
    /// `seq_reach_release` the left reach was held out for 0.4 s, until
    /// most of the window moved; a gaze joining after a reach, whose
    /// motion stays under a tenth of the reach's peak, was held out for
    /// good (random sequences 5, 6, 11 and 17 of seed 1 at 0.1–1 mrad and
    /// 12 bits).
    pub(super) fn resumed_switch(&mut self, noise: &NoiseModel) {
        let nw = self.outs.len();
        let dt = self.period();
        let recent = ((RESUMED / dt).round() as usize).max(self.settings.min_samples);
        if recent >= nw {
            return;
        }
        let Some(m) = self.recent_motion(0, 0, recent, noise) else {
            return;
        };
        let beyond = |m: &RecentMotion| m.energy - noise.expected(m.free);
        let rate = beyond(&m) / (recent as f64 * dt);
        // or it grows, by twice what noise alone exceeds (at 1 kHz under
        // 5 mrad √2 let the smoothed noise restart the window: 43.6 ->
        // 37.7 % right on the 20 random sequences): a task joining with
        // little motion against the window's peak (a gaze after a reach)
        let grows = || {
            2 * recent <= nw
                && self
                    .recent_motion(0, recent, recent, noise)
                    .is_some_and(|before| {
                        beyond(&m) > RESUMED_GROWTH * beyond(&before).max(0.0)
                            && m.energy - before.energy > 2.0 * (m.upper - noise.expected(m.free))
                    })
        };
        if m.energy > m.upper && (rate >= STILL * self.peak_rate || grows()) {
            let at = self.outs[nw - recent].raw;
            self.switch_at(at);
        }
    }

    /// Restarts the window when the newest outputs' motion left at `level`
    /// is significantly more than the noise there and the numerical floor.
    pub(super) fn unexplained_switch(&mut self, level: usize, noise: &NoiseModel, energy: f64) {
        let nw = self.outs.len();
        let recent = self.settings.min_samples.max(3);
        if nw < 2 * recent || level == 0 {
            return;
        }
        let Some(m) = self.recent_motion(level, 0, recent, noise) else {
            return;
        };
        let floor = self.settings.recognize.epsilon_relative * energy * recent as f64 / nw as f64;
        if m.energy > floor + m.upper {
            let at = self.outs[nw - recent].raw;
            self.switch_at(at);
        }
    }

    /// The motion left at `level` of the `recent` outputs before the
    /// newest `skip` (`None` if one of them lacks it): its `∫‖Pᴬ q̇‖²dt`,
    /// its noise exposure, and what noise alone exceeds at z = 5 in their
    /// free directions.
    fn recent_motion(
        &self,
        level: usize,
        skip: usize,
        recent: usize,
        noise: &NoiseModel,
    ) -> Option<RecentMotion> {
        let dt = self.period();
        let (mut energy, mut free, mut rank) = (0.0, 0.0, 0.0);
        for o in self.outs.iter().rev().skip(skip).take(recent) {
            let t = o.levels.get(level)?;
            energy += t.norm * dt;
            free += t.free * dt;
            rank += t.rank;
        }
        let dims = (self.n as f64 - rank / recent as f64).max(1.0);
        let tail = NoiseModel {
            samples: recent as f64,
            ..*noise
        };
        Some(RecentMotion {
            energy,
            free,
            upper: tail.upper(free, dims, SWITCH_CONFIDENCE),
        })
    }
}

/// [`Stream::recent_motion`]'s answer.
struct RecentMotion {
    energy: f64,
    free: f64,
    upper: f64,
}

/// The newest outputs (s) of [`Stream::resumed_switch`]: at 5 mrad and
/// 200 Hz the noise's share of their rate varies by about 0.01 of the
/// peak; the left reach joining `seq_reach_release`'s converged stack
/// lifts it above 0.1 within 70 ms.
const RESUMED: f64 = 0.1;

/// How much more motion beyond the noise the newest [`RESUMED`] s show
/// than the [`RESUMED`] s before them, for [`Stream::resumed_switch`] to
/// call it resumed whatever the window's peak: the stack's behaviours
/// (eq. 8) only slow down.
const RESUMED_GROWTH: f64 = 8.0;

/// The normal deviate of the switch tests' false-alarm probability
/// ([`chi_square_upper`]): 3·10⁻⁷ per test, tested at every sample, noise
/// alone restarts the window about once an hour at 1 kHz.
pub(super) const SWITCH_CONFIDENCE: f64 = 5.0;

/// The tails of the window the release test tries (s).
const RELEASE_TAILS: [f64; 4] = [0.05, 0.1, 0.2, 0.3];

/// The stop test's `Jₖ J₍A∖k₎⁺` made at most this many raw samples per
/// task and test (the newest first): a new hypothesis' window is made over
/// a few tests, not in one.
const STOP_GAINS_PER_TEST: usize = 64;

/// A stop explains a tail to within this normal deviate of its χ².
const STOP_FIT_Z: f64 = 3.0;

/// The release test runs once in this period (s): its cost is the
/// window's length times the tasks', its evidence grows slowly.
const RELEASE_PERIOD: f64 = 0.01;

/// The release tests' period at most (s): at higher rates the samples
/// are taken in blocks.
const RELEASE_STEP: f64 = 0.005;

/// A velocity jump between blocks of increments counts as a task switch
/// above this fraction of the motion's speed (an exponential motion's
/// third difference over three blocks is `(λ m dt)²` of its speed: 2 % at
/// λ = 3/s and 50 ms blocks).
const JUMP: f64 = 0.3;

#[cfg(test)]
mod tests {
    use crate::task::Pool;
    use crate::window::{Stream, StreamSettings};

    /// A stream of the shipped humanoid that does not act on its switch
    /// tests (so that `jumped` can be asked sample by sample).
    fn stream() -> (Stream, Vec<f64>) {
        let model = crate::robot::Robot::hrp2().model;
        let q0 = crate::model::neutral(&model);
        let pool = Pool::humanoid(&model).unwrap();
        let settings = StreamSettings {
            detect_switches: false,
            ..StreamSettings::default()
        };
        (Stream::new(model, pool, settings), q0)
    }

    /// Pushes joint motion `x(t)` (the same on every actuated joint) from
    /// the start for `count` samples of 5 ms; whether `jumped` said so at each.
    fn run(s: &mut Stream, q0: &[f64], x: impl Fn(f64) -> f64, count: usize) -> Vec<bool> {
        let f = s.first;
        (0..count)
            .map(|i| {
                let t = i as f64 * 0.005;
                let mut q = q0.to_vec();
                for v in &mut q[f..] {
                    *v += x(t);
                }
                s.push(t, &q).expect("a valid sample");
                s.jumped()
            })
            .collect()
    }

    #[test]
    fn no_jump_on_a_quadratic_motion() {
        let (mut s, q0) = stream();
        let jumps = run(&mut s, &q0, |t| 0.1 * t + 0.2 * t * t, 100);
        assert!(s.h > 0, "the smoothing was chosen");
        assert!(jumps.iter().all(|j| !j), "{jumps:?}");
    }

    #[test]
    fn a_velocity_step_is_a_jump() {
        let (mut s, q0) = stream();
        let step = 0.3;
        let x = |t: f64| {
            if t < step {
                0.1 * t
            } else {
                0.1 * step - 0.9 * (t - step)
            }
        };
        let jumps = run(&mut s, &q0, x, 100);
        let at = (step / 0.005) as usize;
        assert!(jumps[..at].iter().all(|j| !j), "before the step: {jumps:?}");
        assert!(jumps[at..].iter().any(|&j| j), "after the step: {jumps:?}");
    }

    /// A restart drops most of the window's raw samples at once, and the
    /// noise estimate is then counted again from the ones it keeps: it is
    /// the estimate of those samples' third differences, and no others.
    #[test]
    fn a_restart_keeps_the_noise_of_the_samples_it_keeps() {
        let (mut s, q0) = stream();
        let mut seed = 7u64;
        let mut noise = move || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
            ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2e-5
        };
        let f = s.first;
        for i in 0..1500 {
            let t = i as f64 * 0.001;
            let mut q = q0.clone();
            for v in &mut q[f..] {
                *v += 0.2 * t + noise();
            }
            s.push(t, &q).expect("a valid sample");
        }
        let (before, newest) = (s.raws.len(), s.newest().expect("samples"));
        s.switch_at(newest - 3);
        assert!(
            2 * s.raws.len() < before,
            "{} of {before} kept, block {}",
            s.raws.len(),
            s.jump_block()
        );
        let mut fresh = crate::recognize::noise::NoiseHistogram::default();
        for r in &s.raws {
            for &x in &r.d3 {
                fresh.update(x, 1.0);
            }
        }
        assert!(!fresh.is_empty());
        assert_eq!(s.noise.len(), fresh.len());
        assert_eq!(s.noise.sigma(), fresh.sigma());
    }

    /// Retired subsets are freed a share at a time, the newest first.
    #[test]
    fn retired_subsets_go_a_share_at_a_time() {
        let (mut s, _) = stream();
        let share = super::super::caches::RETIRED_SHARE;
        let subset = |raws: usize| super::super::caches::Subset {
            raws: (0..raws)
                .map(|_| Some((vec![1.0; 8], 1, None, None)))
                .collect(),
            ..Default::default()
        };
        s.retired = vec![subset(share + share / 2), subset(share / 4)];
        s.free_retired();
        assert_eq!(s.retired.len(), 1);
        assert_eq!(s.retired[0].raws.len(), share / 2 + share / 4);
        s.free_retired();
        assert!(s.retired.is_empty());
    }

    /// A release test's decays, scaled to a window's first time, are the
    /// exponentials themselves, also once a restart moved the window's
    /// start before the test's first one.
    #[test]
    fn decays_are_the_behaviours_exponentials() {
        let time = |k: usize| 0.001 * k as f64 + 1e-5 * (k % 3) as f64;
        let gains = [2.0, 9.0];
        let mut d = super::Decays {
            reference: time(40),
            base: 40,
            values: Vec::new(),
        };
        d.extend(&gains, 10, 40, time);
        d.extend(&gains, 4, 45, time);
        for (j, &g) in gains.iter().enumerate() {
            let t0 = time(4);
            let decay = d.from(j, g, t0);
            for k in 4..=45 {
                let direct = (-g * (time(k) - t0)).exp();
                assert!(
                    (decay(k) - direct).abs() <= 1e-14 * direct,
                    "task {j}, sample {k}"
                );
            }
        }
    }
}
