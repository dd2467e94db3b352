//! Switch detection: a velocity jump between blocks of increments, motion
//! left unexplained by the hypothesis, and the release of a held task
//! (the test itself is [`super::release`]).

use super::{release, Hypothesis, Stream};
use crate::recognize::noise::{chi_square_upper, NoiseModel};
use crate::recognize::samples::fit_signal;

impl Stream {
    /// Increments per block of the velocity-jump test.
    pub(super) fn jump_block(&self) -> usize {
        self.h.max(3)
    }

    /// Whether the velocity jumped within the newest blocks: the third
    /// difference of four consecutive block means of `m` joint-angle
    /// samples (`(B₃ − 3B₂ + 3B₁ − B₀)/(m dt)` per joint; zero on any
    /// quadratic motion) above what the noise gives (`20 (σ²/m + δ²/12) /
    /// (m dt)²` per joint: white noise σ, rounding of quantum δ, at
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
    pub(super) fn switch_at(&mut self, at: usize) {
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

    /// A task of the held hypothesis released: its feature has left the
    /// behaviour fitted to it ([`release`]) over one of the newest tails of
    /// the window and the raw samples after it. The stream holds its
    /// hypothesis while the motion is too slow for a new selection (a converged robot, [`STILL`](super::hypothesis::STILL)); there a
    /// released task leaves no velocity to see, but its feature drifts
    /// from where it held it. The hypothesis becomes the held one without
    /// the task; the window goes on.
    pub(super) fn released(&mut self, fits: &[(f64, f64)]) -> Option<Hypothesis> {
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
        // the features are joint-angle functions, without the smoothing's
        // lag: the raw samples after the newest output count too
        let first = self.outs.back()?.raw + 1;
        let newest = self.newest()?;
        let end = (first..=newest)
            .find(|&k| !self.raw(k).evaluated)
            .unwrap_or(newest + 1);
        let after = first..end;
        let times: Vec<f64> = self
            .outs
            .iter()
            .map(|o| o.t)
            .chain(after.clone().map(|k| self.raw(k).t))
            .collect();
        let grid = release::Grid::new(&times);
        let mut found = None;
        for (i, &task) in last.active.iter().enumerate() {
            let (lo, hi) = (self.offsets[task], self.offsets[task + 1]);
            let m = hi - lo;
            let y = &mut self.scratch.task;
            y.clear();
            for o in &self.outs {
                y.extend_from_slice(&o.y[lo..hi]);
            }
            if let Some(reference) = &self.reference {
                for k in after.clone() {
                    let start = y.len();
                    y.resize(start + m, 0.0);
                    let raw = &self.raws[k - self.raw_base];
                    fit_signal(&raw.features[task], &reference[task], &mut y[start..]);
                }
            }
            // rounding per coordinate: ‖Jᵢ‖² shared over its m rows
            let jn2 = self.jn2_sum[task] / nw as f64;
            let rounding = self.quantisation.variance() * jn2 / m as f64;
            // the behaviour: once the robot has converged, the rate the
            // task was recognised with; a converged task's window fit is
            // ill-determined, and a drift after its release bends it (to
            // the slowest rate, a trend that follows the drift)
            let rate = if self.converged {
                last.gains[i]
            } else {
                fits[task].1
            };
            let stats = release::statistics(&grid, y, m, rate, &tails, rounding, SWITCH_CONFIDENCE);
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
        self.republish(h, false)
    }

    /// Restarts the window when the newest outputs' motion left at `level`
    /// is significantly more than the noise there and the numerical floor.
    pub(super) fn unexplained_switch(&mut self, level: usize, noise: &NoiseModel, energy: f64) {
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
}
