//! Algorithm 1 (paper §IV): greedy task selection by fitting, projection
//! and coupling compensation, until the motion is explained. This is the
//! one selection core of both recognisers: `recognize` drives it over a
//! whole recording ([`super::batch`]), `window::Stream` over its rolling
//! caches; each provides the same statistics through [`Evidence`].
//!
//! Per iteration, with `A` the tasks selected so far (a *level*):
//! - candidate `i`'s observed trajectory, eq. (9):
//!   `êᵢ = Jᵢ Pᴬ q̇ + Jᵢ Jᴬ⁺ ê_A`. With the observed `ê_A = J_A q̇` the two
//!   terms add up to `Jᵢ q̇` exactly (`Jᴬ⁺ Jᴬ q̇ = (I − Pᴬ) q̇`), so the
//!   compensation needs no per-level refit and a rolling window can keep it
//!   in running sums. What fitted models of `A` would add is the removal of
//!   `A`'s noise from `êᵢ`; here that noise is accounted for instead, in
//!   the expected residual below;
//! - its fit (eq. 8) on the rate grid ([`super::fit_moments`]);
//! - its **score**: the part of its motion that the model does not explain,
//!   *beyond what noise explains*: `(R − E[R | noise])⁺ + z_s·sd(R)` over
//!   `D − E[D | noise]`, with `R` the fit residual and `D = ∫‖Jᵢ Pᴬ q̇‖²`
//!   the motion that would appear in its space (eq. 8's denominator at the
//!   first iteration; a held task shows only once the others are projected
//!   out). The noise terms are exact traces of the velocity noise through
//!   `Jᵢ` and `Jᵢ Pᴬ` ([`super::noise::NoiseModel`]);
//! - a candidate is **eligible** only if `D` is significantly more than the
//!   noise in its dimensions (`z` deviations above its expectation): on
//!   noise alone every candidate explains something, most of all the one
//!   with the most parameters in the noisiest directions (docs/algorithm.md);
//! - the best eligible candidate joins `A`; projection, eq. (4):
//!   `Pᴬ ← Pᴬ − (Jᵢ Pᴬ)⁺ (Jᵢ Pᴬ)`;
//! - **stop** when no candidate is eligible, or when `∫‖Pᴬ q̇‖² dt` is not
//!   significantly more than the noise left in the `n − rank` free
//!   directions plus a small numerical floor (a fraction of `∫‖q̇‖²`), or,
//!   in the paper's form, below an absolute ε.
//!
//! Families (Screw ⊃ Grab, Head ⊃ Gaze): when a family's member wins, its
//! smallest member that still beats every other candidate is taken; the
//! larger one must explain its extra rows on its own at a later level, as
//! every candidate must, beyond the noise in those rows.
//!
//! Then the **minimal explanation**: a selected task whose removal leaves
//! no significant motion is dropped (a task picked early is not needed once
//! the others are in), and a detected task's sub-tasks are reported as
//! implied, not detected.

use super::noise::NoiseModel;

/// The motion left at one level (its selected tasks projected out).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LevelStats {
    /// `∫‖Pᴬ q̇‖² dt`.
    pub energy: f64,
    /// `∫ tr Pᴬ dt = ∫ (n − rank) dt`: its exposure to the velocity noise.
    pub free: f64,
    /// Mean rank of the selected rows.
    pub rank: f64,
}

/// One candidate at one level.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CandidateStats {
    /// `∫‖Jᵢ Pᴬ q̇‖² dt`: the motion the candidate would explain.
    pub projected: f64,
    /// `∫ tr(Jᵢ Pᴬ Jᵢᵀ) dt`: the noise exposure of `projected`.
    pub projected_trace: f64,
    /// `∫ ‖Jᵢ‖²_F / n · ‖Pᴬ q̇‖² dt`: what an isotropic motion of the same
    /// size would show in its space (numerical floor).
    pub isotropic: f64,
    /// Residual of the behaviour fit (eq. 8) of `êᵢ` (eq. 9):
    /// `∫‖êᵢ − ė_x‖² dt`.
    pub residual: f64,
    /// `∫ tr(Jᵢ Jᵢᵀ) dt`: the noise exposure of `êᵢ`.
    pub residual_trace: f64,
    /// Fitted rate λ (1/s).
    pub rate: f64,
}

/// What the selection needs to know about a motion.
///
/// A *prefix* is a selection order's first tasks (pool indices); its level
/// is the motion with them projected out. The core asks for the level of a
/// prefix, then for every candidate at that level; a prefix is always the
/// previous one extended by a task or cut short.
pub trait Evidence {
    /// Every pool task's dimension.
    fn dims(&self) -> &[usize];
    /// Whether pool task `a` contains task `b` (a sub-task: Grab in Screw).
    fn contains(&self, a: usize, b: usize) -> bool;
    /// Actuated joints `n`.
    fn joints(&self) -> usize;
    /// The noise of the velocities.
    fn noise(&self) -> NoiseModel;
    /// The level of `prefix`; `None` while it is not available yet (the
    /// stream rebuilds its caches after an order change).
    fn level(&mut self, prefix: &[usize]) -> Option<LevelStats>;
    /// Every pool task as a candidate at the level of `prefix` (as last
    /// returned by [`Evidence::level`]), into `out` (pool order).
    fn candidates(&mut self, prefix: &[usize], out: &mut Vec<CandidateStats>);
    /// The motion with `tasks` projected out, in that order (for the
    /// minimal explanation); `None` if not available yet (the selection
    /// then gives `None`: a stream holds its previous hypothesis).
    fn subset(&mut self, tasks: &[usize]) -> Option<LevelStats>;
    /// A selection order to prefer within [`SelectSettings::hysteresis`]
    /// (the stream's cached one; none for a batch).
    fn preferred(&self) -> &[usize] {
        &[]
    }
    /// Tasks active before a switch, preferred (in any order) over the
    /// others within [`SelectSettings::hysteresis`]: a stack changes by
    /// one task at a time, and a short window after a switch tells its
    /// tasks apart from ones that fit the same motion loosely (the
    /// stream's previous hypothesis; none for a batch).
    fn prior(&self) -> &[usize] {
        &[]
    }
}

/// Settings of the selection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SelectSettings {
    /// Absolute stop threshold on `∫‖Pᴬ q̇‖² dt` (the paper's ε); `None`:
    /// the noise test.
    pub epsilon: Option<f64>,
    /// Numerical floor of the stop test: this fraction of `∫‖q̇‖² dt`.
    pub epsilon_relative: f64,
    /// Significance of the noise tests, in standard deviations.
    pub confidence: f64,
    /// Standard deviations of the residual's noise added to a score (an
    /// upper bound: a candidate whose fit is only known loosely ranks below
    /// one whose fit is known to be good).
    pub score_confidence: f64,
    /// A candidate is skipped when its projected motion is below this
    /// fraction of what an isotropic motion of the same size would show.
    pub skip_ratio: f64,
    /// A preferred candidate ([`Evidence::preferred`]) stays while its
    /// score is within this factor of the best (1: no preference).
    pub hysteresis: f64,
}

impl Default for SelectSettings {
    fn default() -> Self {
        Self {
            epsilon: None,
            epsilon_relative: 1e-3,
            confidence: 4.0,
            score_confidence: 1.0,
            skip_ratio: 1e-8,
            hysteresis: 1.0,
        }
    }
}

/// One candidate's evaluation at one iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// Pool task.
    pub task: usize,
    /// Its score; `None` if not eligible (no significant motion in its
    /// space, or already selected).
    pub score: Option<f64>,
    /// Its statistics.
    pub stats: CandidateStats,
}

/// One iteration of the selection.
#[derive(Debug, Clone, PartialEq)]
pub struct Iteration {
    /// The selected pool task.
    pub task: usize,
    /// Its score.
    pub score: f64,
    /// Its fitted rate.
    pub rate: f64,
    /// The level's motion before the selection.
    pub before: LevelStats,
    /// `∫‖Pᴬ q̇‖² dt` after projecting it out.
    pub energy_after: f64,
    /// Every candidate at this iteration (pool order).
    pub candidates: Vec<Candidate>,
}

/// The selection's result.
#[derive(Debug, Clone, PartialEq)]
pub struct Selection {
    /// The greedy iterations, in order.
    pub iterations: Vec<Iteration>,
    /// `∫‖q̇‖² dt`.
    pub energy_initial: f64,
    /// `∫‖Pᴬ q̇‖² dt` after every selected task.
    pub energy_final: f64,
    /// The stop bound at the last level: motion above it is significant.
    pub threshold: f64,
    /// The minimal explanation: selected tasks kept (selection order).
    pub kept: Vec<usize>,
    /// Selected, then made unnecessary by the others (or replaced by a
    /// sub-task of theirs, or by a task exchanged in).
    pub pruned: Vec<usize>,
    /// Kept tasks that no other kept task contains: the detected set.
    pub detected: Vec<usize>,
    /// Sub-tasks of detected tasks (implied, not detected), pool order.
    pub implied: Vec<usize>,
    /// The noise model the tests used.
    pub noise: NoiseModel,
}

/// The statistical tests, for one evidence and settings.
struct Tests {
    noise: NoiseModel,
    settings: SelectSettings,
    floor: f64,
    joints: f64,
}

impl Tests {
    /// Motion above this at a level is more than noise.
    fn bound(&self, level: &LevelStats) -> f64 {
        if let Some(e) = self.settings.epsilon {
            return e;
        }
        let free_dims = (self.joints - level.rank).max(1.0);
        self.floor
            + self.noise.expected(level.free)
            + self.settings.confidence * self.noise.deviation(level.free, free_dims)
    }

    /// Whether the motion left without a task (`without`) is no more than
    /// noise: below the stop bound, or above the motion left with it
    /// (`with`) by no more than the noise in the directions it removes.
    fn unnecessary(&self, with: &LevelStats, without: &LevelStats) -> bool {
        if without.energy <= self.bound(without) {
            return true;
        }
        if self.settings.epsilon.is_some() {
            return false;
        }
        let extra = without.energy - with.energy;
        let trace = (without.free - with.free).max(0.0);
        let dims = (with.rank - without.rank).max(1.0);
        extra
            <= self.noise.expected(trace)
                + self.settings.confidence * self.noise.deviation(trace, dims)
    }

    /// The candidate's score, or `None` if it is not eligible.
    fn score(&self, c: &CandidateStats, dim: usize, level: &LevelStats) -> Option<f64> {
        if c.projected.is_nan()
            || c.projected <= 0.0
            || c.projected <= self.settings.skip_ratio * c.isotropic
        {
            return None;
        }
        let m = dim as f64;
        let span = m.min((self.joints - level.rank).max(1.0));
        let noise_d = self.noise.expected(c.projected_trace);
        let signal = c.projected - noise_d;
        if signal <= self.settings.confidence * self.noise.deviation(c.projected_trace, span) {
            return None;
        }
        let params = 2.0 * m + 1.0;
        let noise_r = self.noise.fit_expected(c.residual_trace, params, m);
        let sd_r = self.noise.fit_deviation(c.residual_trace, m);
        let misfit = (c.residual - noise_r).max(0.0) + self.settings.score_confidence * sd_r;
        Some(misfit / signal)
    }
}

/// Every pool task as a candidate at `level`, the level of `prefix`
/// (`stats`: scratch for the evidence's statistics).
fn candidates_at(
    evidence: &mut dyn Evidence,
    tests: &Tests,
    prefix: &[usize],
    level: &LevelStats,
    stats: &mut Vec<CandidateStats>,
) -> Vec<Candidate> {
    evidence.candidates(prefix, stats);
    let dims = evidence.dims();
    (0..dims.len())
        .map(|task| Candidate {
            task,
            score: if prefix.contains(&task) {
                None
            } else {
                tests.score(&stats[task], dims[task], level)
            },
            stats: stats[task],
        })
        .collect()
}

/// Runs Algorithm 1 on `evidence`. `None` while the evidence cannot give a
/// level it needs (the stream then holds its previous hypothesis).
pub fn select(evidence: &mut dyn Evidence, settings: &SelectSettings) -> Option<Selection> {
    let k = evidence.dims().len();
    let noise = evidence.noise();
    let mut prefix: Vec<usize> = Vec::with_capacity(k);
    let first = evidence.level(&prefix)?;
    let tests = Tests {
        noise,
        settings: *settings,
        floor: settings.epsilon_relative * first.energy,
        joints: evidence.joints() as f64,
    };
    let preferred: Vec<usize> = evidence.preferred().to_vec();
    let prior: Vec<usize> = evidence.prior().to_vec();
    let mut level = first;
    let mut iterations: Vec<Iteration> = Vec::new();
    let mut stats = Vec::with_capacity(k);
    while prefix.len() < k && level.energy > tests.bound(&level) {
        let candidates = candidates_at(evidence, &tests, &prefix, &level, &mut stats);
        let Some(best) = candidates
            .iter()
            .filter(|c| c.score.is_some())
            .min_by(|a, b| a.score.partial_cmp(&b.score).expect("finite scores"))
            .map(|c| c.task)
        else {
            break;
        };
        let score = |t: usize| candidates[t].score;
        // families (Screw ⊃ Grab): the smallest member that beats every other candidate
        let others = (0..k)
            .filter(|&t| t != best && !evidence.contains(best, t))
            .filter_map(score)
            .fold(f64::INFINITY, f64::min);
        let dims = evidence.dims();
        let mut pick = (0..k)
            .filter(|&t| evidence.contains(best, t) && score(t).is_some_and(|s| s < others))
            .min_by(|&a, &b| {
                dims[a]
                    .cmp(&dims[b])
                    .then(score(a).partial_cmp(&score(b)).expect("finite scores"))
            })
            .unwrap_or(best);
        // the preferred order's task at this level stays within the hysteresis
        if let Some(&p) = preferred.get(prefix.len()) {
            if let (Some(sp), Some(sb)) = (score(p), score(pick)) {
                if sp <= settings.hysteresis * sb {
                    pick = p;
                }
            }
        }
        // a task of the prior within the hysteresis of a new one
        if !prior.is_empty() && !prior.contains(&pick) {
            if let Some(sb) = score(pick) {
                let prior_pick = prior
                    .iter()
                    .copied()
                    .filter(|t| !prefix.contains(t))
                    .filter_map(|t| score(t).map(|s| (t, s)))
                    .filter(|&(_, s)| s <= settings.hysteresis * sb)
                    .min_by(|a, b| a.1.partial_cmp(&b.1).expect("finite scores"));
                if let Some((t, _)) = prior_pick {
                    pick = t;
                }
            }
        }
        prefix.push(pick);
        let next = evidence.level(&prefix)?;
        iterations.push(Iteration {
            task: pick,
            score: score(pick).expect("eligible"),
            rate: stats[pick].rate,
            before: level,
            energy_after: next.energy,
            candidates,
        });
        level = next;
    }
    let threshold = tests.bound(&level);
    let converged = level.energy <= threshold;
    // the minimal explanation: drop a task, or replace it by a sub-task,
    // while no significant motion is left; then exchanges
    let mut kept = prefix.clone();
    let mut pruned = Vec::new();
    if converged {
        pruned = minimal(evidence, &tests, &mut kept, &[])?;
        while let Some((left, dropped)) = exchange(evidence, &tests, &iterations, &prior, &kept) {
            kept = left;
            pruned.extend(dropped);
        }
    }
    let detected: Vec<usize> = kept
        .iter()
        .copied()
        .filter(|&b| !kept.iter().any(|&a| a != b && evidence.contains(a, b)))
        .collect();
    let implied: Vec<usize> = (0..k)
        .filter(|&b| detected.iter().any(|&a| a != b && evidence.contains(a, b)))
        .collect();
    Some(Selection {
        iterations,
        energy_initial: first.energy,
        energy_final: level.energy,
        threshold,
        kept,
        pruned,
        detected,
        implied,
        noise,
    })
}

/// Scores within this factor of an iteration's best are ties that the
/// minimal explanation's exchanges try ([`select`]).
const EXCHANGE_TIE: f64 = 3.0;

/// One exchange in the minimal explanation `kept`: the set it leaves and
/// the tasks it drops, the smallest such (fewest tasks, then fewest
/// dimensions), or `None`.
///
/// The greedy order takes at each iteration the best score, but a
/// candidate within [`EXCHANGE_TIE`] of it explains that motion about as
/// well, and may explain what later picks were taken for. Tried for every
/// kept pick and its ties: added, the tie must make the pick unnecessary;
/// then, besides the pick, only tasks picked after it that fit clearly
/// worse than it (score above `EXCHANGE_TIE` times the pick's: taken for
/// motion a wrong pick left) may go, and fewer tasks must be left (one for
/// several). On paper motion 4b at 1 mrad the greedy order took a head, a
/// right hand and the chest for what the CoM task does (it holds the body
/// while the left hand turns): 10 of 20 seeds' last live hypotheses. On
/// random sequence 5 of seed 1 at 1 mrad a right screw ties with the feet
/// and, within the noise, explains the CoM and the left hand too, whose
/// fits are as good as the pick's: they stay. A pick without a worse task
/// after it is not tried (no subsets asked for). A stream's `prior` (the
/// tasks before its latest switch) is not exchanged: a converged task held
/// across a switch fits poorly in the window after it (seq_reach_release
/// at 12 bits: the right hand, held as the left joins, went with the feet
/// for a head). A trial whose subsets a stream has not made yet waits for
/// a later hop (the hypothesis is not held for it).
fn exchange(
    evidence: &mut dyn Evidence,
    tests: &Tests,
    iterations: &[Iteration],
    prior: &[usize],
    kept: &[usize],
) -> Option<Exchange> {
    let dims = evidence.dims().to_vec();
    let size = |set: &[usize]| (set.len(), set.iter().map(|&t| dims[t]).sum::<usize>());
    // each kept task's iteration (a sub-task put in by the pruning has none)
    let picked = |t: usize| iterations.iter().position(|it| it.task == t);
    let mut best: Option<((usize, usize), Exchange)> = None;
    for (at, it) in iterations.iter().enumerate() {
        let pick = it.task;
        if !kept.contains(&pick) || prior.contains(&pick) {
            continue;
        }
        let tie = EXCHANGE_TIE * it.score;
        let worse = |t: usize| {
            !prior.contains(&t) && picked(t).is_some_and(|j| j > at && iterations[j].score > tie)
        };
        if !kept.iter().any(|&t| worse(t)) {
            continue;
        }
        let ties = it.candidates.iter().filter(|c| {
            c.score.is_some_and(|s| s <= tie)
                && !kept.contains(&c.task)
                && !kept
                    .iter()
                    .any(|&t| evidence.contains(t, c.task) || evidence.contains(c.task, t))
        });
        for c in ties.map(|c| c.task).collect::<Vec<_>>() {
            let mut trial = kept.to_vec();
            trial.push(c);
            let Some(with) = evidence.subset(&trial) else {
                continue;
            };
            trial.retain(|&t| t != pick);
            let Some(without) = evidence.subset(&trial) else {
                continue;
            };
            if !tests.unnecessary(&with, &without) {
                continue;
            }
            let keep: Vec<usize> = trial.iter().copied().filter(|&t| !worse(t)).collect();
            let Some(more) = minimal(evidence, tests, &mut trial, &keep) else {
                continue;
            };
            let d = size(&trial);
            if trial.len() >= kept.len() || best.as_ref().is_some_and(|b| d >= b.0) {
                continue;
            }
            // one test of the exchange against what it replaces: each drop
            // is within the noise of the set before it, their sum need not be
            let (Some(was), Some(now)) = (evidence.subset(kept), evidence.subset(&trial)) else {
                continue;
            };
            if tests.unnecessary(&was, &now) {
                let dropped = std::iter::once(pick).chain(more).collect();
                best = Some((d, (trial, dropped)));
            }
        }
    }
    best.map(|(_, e)| e)
}

/// An exchange's result: the set it leaves, the tasks it drops.
type Exchange = (Vec<usize>, Vec<usize>);

/// Drops from `kept` a task not in `keep`, or replaces it by a
/// sub-task (Screw by its Grab), while no significant motion is left (the
/// change that removes the most task dimensions first, then the one that
/// leaves the least motion): the tasks dropped or replaced, in order.
/// `None` while the evidence cannot give a subset's motion yet.
fn minimal(
    evidence: &mut dyn Evidence,
    tests: &Tests,
    kept: &mut Vec<usize>,
    keep: &[usize],
) -> Option<Vec<usize>> {
    let k = evidence.dims().len();
    let mut pruned = Vec::new();
    loop {
        // evidence that cannot give a subset's motion yet decides nothing
        let base = evidence.subset(kept)?;
        let mut best: Option<(usize, Option<usize>, (usize, f64))> = None;
        let mut missing = false;
        for i in (0..kept.len()).filter(|&i| !keep.contains(&kept[i])) {
            let options: Vec<Option<usize>> = std::iter::once(None)
                .chain(
                    (0..k)
                        .filter(|&t| evidence.contains(kept[i], t) && !kept.contains(&t))
                        .map(Some),
                )
                .collect();
            for sub in options {
                let trial: Vec<usize> = kept
                    .iter()
                    .enumerate()
                    .filter(|&(j, _)| j != i)
                    .map(|(_, &t)| t)
                    .chain(sub)
                    .collect();
                if trial.is_empty() {
                    continue;
                }
                // asked for all, so that a stream makes them together
                let Some(l) = evidence.subset(&trial) else {
                    missing = true;
                    continue;
                };
                let removed = evidence.dims()[kept[i]] - sub.map_or(0, |t| evidence.dims()[t]);
                let key = (removed, -l.energy);
                if tests.unnecessary(&base, &l) && best.is_none_or(|b| key > b.2) {
                    best = Some((i, sub, key));
                }
            }
        }
        if missing {
            return None;
        }
        match best {
            Some((i, sub, _)) => {
                pruned.push(kept[i]);
                match sub {
                    Some(t) => kept[i] = t,
                    None => {
                        kept.remove(i);
                    }
                }
            }
            None => return Some(pruned),
        }
    }
}

/// Every pool task as a candidate at the last level of `sel` (made by
/// [`select`] with `settings` on `evidence`), after every selected task:
/// what each task's space still holds that the selection left
/// unexplained; `None` while the evidence cannot give that level.
pub fn remaining(
    evidence: &mut dyn Evidence,
    settings: &SelectSettings,
    sel: &Selection,
) -> Option<Vec<Candidate>> {
    let prefix: Vec<usize> = sel.iterations.iter().map(|it| it.task).collect();
    let level = evidence.level(&prefix)?;
    let tests = Tests {
        noise: sel.noise,
        settings: *settings,
        floor: settings.epsilon_relative * sel.energy_initial,
        joints: evidence.joints() as f64,
    };
    let mut stats = Vec::new();
    Some(candidates_at(evidence, &tests, &prefix, &level, &mut stats))
}
