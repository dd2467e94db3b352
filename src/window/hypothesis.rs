//! The hypothesis of a hop: the selection (Algorithm 1) driven over the
//! window's caches as its evidence, or the previous hypothesis held.

use super::caches::{Budget, SUBSET_IDLE};
use super::fit_sums;
use super::{Hypothesis, Stream};
use crate::recognize::noise::NoiseModel;
use crate::recognize::select::{
    remaining, select, Candidate, CandidateStats, Evidence, LevelStats, SelectSettings, Selection,
};

impl Stream {
    /// The noise model of the window.
    pub(super) fn noise_model(&self) -> NoiseModel {
        let dt = self.period();
        let nw = self.outs.len();
        let mut m = NoiseModel::new(self.sigma(), &self.centred, dt, nw);
        if self.measured {
            // measured velocities carry their own noise, white
            m.velocity = self.velocity_sigma().powi(2);
        }
        if self.weight_sq > 0.0 {
            m.samples = self.weight_sum * self.weight_sum / self.weight_sq;
        }
        m
    }

    /// The previous hypothesis, held at the newest sample.
    pub(super) fn hold(&mut self) -> Option<Hypothesis> {
        let last = self.last.clone()?;
        self.republish(last, true)
    }

    /// `h` (the previous hypothesis, or what is left of it) at the newest
    /// sample and over the current window: the last hypothesis from now on.
    pub(super) fn republish(&mut self, mut h: Hypothesis, held: bool) -> Option<Hypothesis> {
        h.stamp = self.last_t?;
        if let (Some(a), Some(b)) = (self.outs.front(), self.outs.back()) {
            h.window = (a.t, b.t);
        }
        h.lag = h.stamp - h.window.1;
        h.samples = self.outs.len();
        h.switched = std::mem::take(&mut self.switched);
        h.held = held;
        self.last = Some(h.clone());
        Some(h)
    }

    /// Every task's exponential fit (eq. 8) over the window: (residual
    /// × dt, rate); no fit, (∞, 0).
    pub(super) fn window_fits(&mut self, dt: f64) -> Vec<(f64, f64)> {
        self.refit();
        self.fitted
            .1
            .iter()
            .map(|&(r, rate)| (r * dt, rate))
            .collect()
    }

    /// The fits of [`Stream::window_fits`] made again if the fits' sums
    /// changed since: `prepare` makes them between samples for the next
    /// hop, whose push leaves the fits as they are (its output's fit
    /// signal is in them already, [`Stream::next_output_ahead`]).
    pub(super) fn refit(&mut self) {
        let generation = self.fits.generation();
        if self.fitted.0 == generation {
            return;
        }
        let grid = fit_sums::rates();
        let fits = self.fits.merged().iter().map(|f| {
            f.fit(&grid)
                .map_or((f64::INFINITY, 0.0), |g| (g.residual, g.rate))
        });
        self.fitted.1.clear();
        self.fitted.1.extend(fits);
        self.fitted.0 = generation;
    }

    /// The window's motion beyond the noise per second (its first level's
    /// energy less what the noise gives over its free dimensions).
    fn motion_rate(&self, noise: &NoiseModel, dt: f64) -> Option<f64> {
        let (t_start, t_end) = (self.outs.front()?.t, self.outs.back()?.t);
        let first = self.sums.level(0, self.outs.len(), dt);
        Some((first.energy - noise.expected(first.free)) / (t_end - t_start).max(dt))
    }

    /// The selection's settings, the stream's hysteresis in.
    fn select_settings(&self) -> SelectSettings {
        SelectSettings {
            hysteresis: self.settings.hysteresis,
            ..self.settings.recognize.select()
        }
    }

    /// Between samples, after a hop that held its hypothesis for want of
    /// caches or of outputs (a window restarted at a switch, one output
    /// short of its first selection): the selection run ahead over the
    /// window as it stands, its result unused, for the caches it asks
    /// for, each made within the rebuild's budget (stopping once `stop()`
    /// is true). A selection asks for its levels one after another, each
    /// known only once the one before is made: run ahead, they are made
    /// off the next hop's latency path, where the next sample's outputs
    /// extend them (the hop makes what it still lacks).
    pub(super) fn select_ahead(&mut self, stop: &mut dyn FnMut() -> bool) {
        let (nw, min) = (self.outs.len(), self.settings.min_samples.max(3));
        let wanted = self.unanswered > 0 || nw + 1 == min;
        if !wanted || nw + 1 < min || self.last.is_none() || stop() {
            return;
        }
        let dt = self.period();
        let noise = self.noise_model();
        let fits = self.window_fits(dt);
        let settings = self.select_settings();
        let budget = Budget::units(self.settings.rebuild_budget);
        let mut caches = Caches {
            s: self,
            noise,
            fits: &fits,
            dt,
            budget,
            stop,
            ahead: true,
        };
        let _ = select(&mut caches, &settings);
    }

    /// Runs the selection over the current window.
    pub fn hypothesis(&mut self) -> Option<Hypothesis> {
        let release_due = self.release_due();
        self.estimate_gazes();
        let nw = self.outs.len();
        if nw < self.settings.min_samples.max(3) {
            return self.hold();
        }
        let dt = self.period();
        let noise = self.noise_model();
        if self.settings.detect_switches {
            if let Some(h) = self.released() {
                return Some(h);
            }
            if release_due {
                self.begin_release();
            }
        }
        // a converged robot whose motion beyond the noise stays below
        // `STILL` of its peak holds its hypothesis whatever a selection
        // would find: none is run (nor are the caches it asks for aged)
        if self.converged
            && self.last.is_some()
            && self.motion_rate(&noise, dt)? < STILL * self.peak_rate
        {
            if self.settings.detect_switches {
                self.resumed_switch(&noise);
            }
            return self.hold();
        }
        let fits = self.window_fits(dt);
        let settings = self.select_settings();
        // bounded rebuilds keep a hop's cost small, but a selection whose
        // caches change faster than they are made (noise-fitted orders
        // and subsets, every hop different) would never end: after
        // `STARVED` s without one, the hop makes what it asks for at once
        // over a window of at most `STARVED_AT_ONCE` outputs; over a
        // longer one (1 kHz), where that took 5-126 ms in one hop, its
        // budget doubles for each further `STARVED` s instead
        let starved = (self.unanswered as f64 * dt / STARVED) as u32;
        let budget = if self.last.is_none() || (starved > 0 && nw <= STARVED_AT_ONCE) {
            Budget::All
        } else {
            Budget::units(self.settings.rebuild_budget << starved.min(STARVED_DOUBLINGS))
        };
        let sel = {
            let mut caches = Caches {
                s: self,
                noise,
                fits: &fits,
                dt,
                budget,
                stop: &mut || false,
                ahead: false,
            };
            let sel = select(&mut caches, &settings);
            // what the selected tasks leave in each task's space, where a
            // kept task left out shows motion of its own (`Stream::carry`)
            let remaining = sel
                .as_ref()
                .filter(|sel| caches.s.kept_moving(sel))
                .and_then(|sel| remaining(&mut caches, &settings, sel))
                .unwrap_or_default();
            sel.map(|sel| (sel, remaining))
        };
        self.preferred.clone_from(&self.order);
        for sub in &mut self.subsets {
            sub.idle += 1;
        }
        let idle = self.subsets.extract_if(.., |s| s.idle > SUBSET_IDLE);
        self.retired.extend(idle);
        let Some((sel, remaining)) = sel else {
            self.unanswered += 1;
            return self.hold();
        };
        self.unanswered = 0;
        let (t_start, t_end) = (self.outs.front()?.t, self.outs.back()?.t);
        // the motion beyond the noise: when it has faded (the robot has
        // converged), there is nothing new to explain
        let rate = self.motion_rate(&noise, dt)?;
        self.peak_rate = self.peak_rate.max(rate);
        if self.last.is_some() && (sel.iterations.is_empty() || rate < STILL * self.peak_rate) {
            self.converged = true;
            if self.settings.detect_switches {
                self.resumed_switch(&noise);
            }
            return self.hold();
        }
        self.converged = false;
        let stamp = self.last_t?;
        // a sub-task that replaced its task (Grab for Screw) has that task's score
        let contains = &self.contains;
        let score = |t: usize| {
            let own = sel.iterations.iter().find(|it| it.task == t);
            own.or_else(|| sel.iterations.iter().find(|it| contains[it.task][t]))
                .map_or(f64::NAN, |it| it.score)
        };
        let rate = |t: usize| fits[t].1;
        let mut h = Hypothesis {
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
            measured: self.measured,
        };
        if let Some(first) = sel.iterations.first() {
            self.carry(&mut h, &first.candidates, &remaining);
        }
        // a switch: motion left unexplained by the hypothesis over the newest outputs
        if self.settings.detect_switches {
            self.unexplained_switch(sel.iterations.len(), &noise, sel.energy_initial);
        }
        self.last = Some(h.clone());
        Some(h)
    }
}

impl Stream {
    /// The tasks active before the latest switch ([`Stream::prior`]) that
    /// the window's selection left out but nothing in it contradicts, kept
    /// in `h`: a stack changes one task at a time, a task added at its
    /// bottom moves only in the null space of those above it, and a held
    /// task whose feature has converged shows no motion of its own, so
    /// that a window after a switch sees no evidence of it, held or not.
    /// A prior task is kept while its own feature shows no significant
    /// motion (`first`: the selection's first iteration, whose candidates
    /// are the tasks' unprojected motion `∫‖Jᵢ q̇‖²`), or motion that the
    /// selected tasks do not explain (`remaining`: the candidates after
    /// them, made where a kept task left out moves; a task still
    /// converging, whose few dimensions the window's stop test, over all
    /// the free ones, does not single out yet), and is
    /// not kept again once its coordinates moved with what the selection
    /// explains (the selection's prior still prefers it): released with a
    /// task moving below it, its coordinates move with what that task does
    /// (significant motion the selection gives to other tasks, and it is
    /// left out); released with nothing to move them, neither the window
    /// nor any test can tell it from a held one until the release test of
    /// a held hypothesis (eq. 8) does. A task of the same family as a
    /// selected one (a Grab and its Screw) is not kept. Its gain and
    /// residue are those it had before the switch; it comes before the
    /// tasks new since (the stack's order: added at the bottom).
    fn carry(&mut self, h: &mut Hypothesis, first: &[Candidate], remaining: &[Candidate]) {
        // a prior task left out whose coordinates moved with the selected
        // tasks is gone for good: a noise-level motion near the test's
        // limit does not take it in and out hop after hop
        self.kept.retain(|k| {
            h.active.contains(&k.task) || !moves(first, k.task) || moves(remaining, k.task)
        });
        let contains = &self.contains;
        let at = h
            .active
            .iter()
            .position(|t| !self.prior.contains(t))
            .unwrap_or(h.active.len());
        let kept: Vec<_> = self
            .kept
            .iter()
            .copied()
            .filter(|k| {
                !h.active
                    .iter()
                    .any(|&a| a == k.task || contains[a][k.task] || contains[k.task][a])
            })
            .collect();
        for (n, k) in kept.into_iter().enumerate() {
            h.active.insert(at + n, k.task);
            h.residues.insert(at + n, k.residue);
            h.gains.insert(at + n, k.gain);
        }
    }

    /// Whether a kept task ([`Stream::carry`]) that `sel` leaves out shows
    /// motion of its own: only then does the carry ask what the selected
    /// tasks leave in its space ([`remaining`]).
    fn kept_moving(&self, sel: &Selection) -> bool {
        let Some(first) = sel.iterations.first() else {
            return false;
        };
        self.kept
            .iter()
            .any(|k| !sel.detected.contains(&k.task) && moves(&first.candidates, k.task))
    }
}

/// Whether the candidate of task `t` among `c` shows significant motion.
fn moves(c: &[Candidate], t: usize) -> bool {
    c.get(t).is_some_and(|c| c.score.is_some())
}

/// The stream's caches as the selection's evidence, for one hop.
struct Caches<'a> {
    s: &'a mut Stream,
    noise: NoiseModel,
    fits: &'a [(f64, f64)],
    dt: f64,
    /// What each request for a level or subset may make.
    budget: Budget,
    /// Making stops once true (a real-time caller's next sample has come).
    stop: &'a mut dyn FnMut() -> bool,
    /// The selection run ahead between samples, not a hop's.
    ahead: bool,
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
        let level = prefix.len();
        let nw = self.s.outs.len();
        // a level set by the selection run ahead is made by the rebuild
        // between samples, or at once by a hop that may make everything
        // (one set by a hop is left to the rebuild, as it always was)
        let unmade =
            self.budget == Budget::All && self.s.set_ahead && self.s.sums.count(level) != nw;
        if common < prefix.len() {
            self.s.set_level(common, prefix[common]);
            self.s.set_ahead = self.ahead;
        }
        if common < prefix.len() || unmade {
            self.s.rebuild_until(self.budget, self.stop);
        }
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
        self.s.subset_stats(tasks, self.dt, self.budget, self.ahead)
    }

    fn preferred(&self) -> &[usize] {
        &self.s.preferred
    }

    fn prior(&self) -> &[usize] {
        &self.s.prior
    }
}

/// A window whose motion beyond the noise falls below this fraction of its
/// highest rate since it (re)started holds the previous hypothesis: the
/// robot has converged, the evidence left is mostly noise.
pub(super) const STILL: f64 = 0.1;

/// The longest a stream goes without a completed selection (s), holding
/// its hypothesis while its caches are rebuilt within the hop's budget;
/// counted as hops of one period (a caller that asks for a hypothesis
/// every k samples, as revctld with `hop = k`, waits k times as long).
const STARVED: f64 = 0.05;

/// The most outputs a starved hop makes its selection's caches over at
/// once; over a longer window the hop's budget doubles instead.
const STARVED_AT_ONCE: usize = 256;

/// The most times a starved stream's rebuild budget doubles.
const STARVED_DOUBLINGS: u32 = 3;

#[cfg(test)]
mod tests {
    use crate::task::Pool;
    use crate::window::caches::tests::moving_stream;
    use crate::window::{Hypothesis, Stream, StreamSettings};

    /// A window restarted (at a switch) one output short of its first
    /// selection: the work between samples runs the selection ahead, so
    /// that the next hop finds every level it asks for made (and makes
    /// none), its order the one run ahead.
    #[test]
    fn the_first_selection_after_a_restart_is_made_ahead() {
        let (mut s, push) = moving_stream(100);
        assert!(s.last.is_some(), "a hypothesis");
        let newest = s.newest().expect("samples");
        s.restart_window(newest);
        let min = s.settings.min_samples;
        let mut i = 100;
        while s.outs.len() + 1 < min {
            push(&mut s, i);
            i += 1;
        }
        assert!(
            s.last.as_ref().is_some_and(|h| h.held),
            "held for want of outputs"
        );
        assert!(!s.order.is_empty(), "the selection was run ahead");
        let (order, nw) = (s.order.clone(), s.outs.len());
        for level in 0..=order.len() {
            assert_eq!(s.sums.count(level), nw, "level {level} made ahead");
        }
        push(&mut s, i);
        assert_eq!(s.outs.len(), min);
        let h = s.last.clone().expect("a hypothesis");
        assert!(!h.held, "the first selection of the window");
        assert_eq!(s.unanswered, 0);
        assert_eq!(s.order[..order.len()], order[..], "the order run ahead");
    }

    /// A level the selection run ahead set but did not make (its budget
    /// spent) is made by a hop that may make everything (no hypothesis to
    /// hold, or starved): that hop does not hold for want of it.
    #[test]
    fn a_hop_that_may_make_everything_makes_a_level_set_ahead() {
        let (mut s, _) = moving_stream(100);
        let first = *s.order.first().expect("a selection order");
        s.set_level(0, first);
        s.set_ahead = true;
        assert!(s.sums.count(1) < s.outs.len(), "level 1 unmade");
        s.last = None;
        s.hypothesis();
        assert_eq!(s.unanswered, 0, "the selection completed");
    }

    #[test]
    fn hold_repeats_the_last_hypothesis_held_at_the_newest_sample() {
        let model = crate::robot::Robot::hrp2().model;
        let pool = Pool::humanoid(&model).unwrap();
        let mut s = Stream::new(model, pool, StreamSettings::default());
        assert_eq!(s.hold(), None, "nothing to hold");
        let h = Hypothesis {
            stamp: 1.0,
            window: (0.5, 0.95),
            residues: vec![0.1, 0.2],
            gains: vec![3.0, 1.6],
            active: vec![0, 2],
            norms_after: vec![1.0, 0.5],
            norm_initial: 2.0,
            norm_final: 0.5,
            samples: 90,
            switched: false,
            held: false,
            lag: 0.05,
            noise_sigma: 1e-3,
            measured: false,
        };
        s.last = Some(h.clone());
        s.last_t = Some(1.5);
        s.switched = true;
        let held = s.hold().expect("held");
        assert!(held.held);
        assert_eq!(held.stamp, 1.5);
        assert_eq!(held.lag, 1.5 - 0.95);
        assert!(held.switched, "a pending switch is reported once");
        assert!(!s.switched);
        assert_eq!(held.active, h.active);
        assert_eq!(held.residues, h.residues);
        assert_eq!(held.samples, 0, "no outputs in the window");
        assert_eq!(s.last.as_ref(), Some(&held));
        let again = s.hold().expect("held");
        assert!(!again.switched);
    }
}
