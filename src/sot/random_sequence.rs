//! Random sequences: stacks that change over time, for evaluating the live
//! recogniser beyond the shipped `seq_reach_release` (`revctl evaluate
//! --live --random-sequences N --seed S`).
//!
//! A draw has [`PHASES`] phases, each lasting [`PHASE_LENGTH`] s (a multiple
//! of [`PHASE_STEP`], so that the switches fall on the control grid of
//! the usual periods). The first phase holds Twofeet and CoM at the top of
//! the stack, as the random stacks do ([`super::random`]), and adds
//! [`FIRST_EXTRA`] further tasks; every later phase adds one task at the
//! bottom of the stack and, with probability [`RELEASE_PROBABILITY`] (always
//! when [`MAX_EXTRA`] tasks besides the base are active), first releases one
//! of the active ones (never the base tasks). The tasks and their gains
//! and targets are drawn as a random stack's ([`super::random::draw_entry`]),
//! compatible with the tasks active then (one of grab or screw per hand,
//! not Gaze with Head), never one just released, and always driven (a Head
//! or Chest entry is turned, not held): every phase moves the robot.
//! Targets are relative to the feature when the task is added.
//!
//! A draw is rejected and drawn again (at most [`MAX_ATTEMPTS`] times) if
//! its simulation fails, a joint leaves its limits or a held task drifts
//! ([`super::physical::check_sequence`]), a level of the law loses rank at
//! any step, or an added task does not move.
//!
//! Pure and deterministic: sequence `i` of seed `S` has its own ChaCha8
//! stream, distinct from the random stacks' of the same seed.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::physical::{check_sequence, Unphysical};
use super::random::{
    compatible, draw_entry, drawn_header, gain, RandomError, Rejection, BASE_TASKS, EXTRA_TASKS,
    HELD_INITIAL, MAX_ATTEMPTS, MAX_EXTRA, POSTURE,
};
use super::scenario::{Entry, Target};
use super::sequence::{simulate_sequence, Phase, Sequence, SequenceSimulation};
use super::simulate::SimError;
use super::PinvSettings;
use crate::robot::Robot;
use crate::task::Pool;

/// Phases per sequence (inclusive range).
pub const PHASES: (usize, usize) = (3, 4);
/// Length of a phase (s, inclusive range) ...
pub const PHASE_LENGTH: (f64, f64) = (1.5, 2.5);
/// ... in steps of this (s).
pub const PHASE_STEP: f64 = 0.05;
/// Tasks besides the base ones in the first phase (inclusive range).
pub const FIRST_EXTRA: (usize, usize) = (1, 2);
/// Probability that a later phase releases a task before adding one.
pub const RELEASE_PROBABILITY: f64 = 0.5;

/// An accepted random sequence with its simulation.
#[derive(Debug, Clone)]
pub struct RandomSequence {
    /// The sequence (`random-seq-<i>`).
    pub sequence: Sequence,
    /// Its simulation from the start posture, which passed [`check`].
    pub simulation: SequenceSimulation,
    /// Draws made (1 = the first was accepted).
    pub attempts: usize,
    /// Why each earlier draw was rejected.
    pub rejected: Vec<Rejection>,
}

/// The random number stream of sequence `index` of `seed`.
pub fn sequence_rng(seed: u64, index: usize) -> ChaCha8Rng {
    // "SEQUENCE": not the random stacks' stream of the same seed.
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5345_5155_454e_4345);
    rng.set_stream(index as u64);
    rng
}

/// A random element of `items` (not empty).
fn pick<'a>(rng: &mut ChaCha8Rng, items: &[&'a str]) -> &'a str {
    items[rng.random_range(0..items.len())]
}

/// Draws one sequence (no simulation, no check). `base` is the start
/// configuration (placing a drawn Gaze point when the pool has none).
pub fn draw_sequence(
    rng: &mut ChaCha8Rng,
    pool: &Pool,
    base: &[f64],
    name: &str,
) -> Result<Sequence, RandomError> {
    let phases = rng.random_range(PHASES.0..=PHASES.1);
    let steps = (
        (PHASE_LENGTH.0 / PHASE_STEP).round() as usize,
        (PHASE_LENGTH.1 / PHASE_STEP).round() as usize,
    );
    let mut at = 0usize; // in PHASE_STEPs
    let mut out = Vec::with_capacity(phases);
    let mut active: Vec<&str> = Vec::new();
    for k in 0..phases {
        let time = at as f64 * PHASE_STEP;
        let mut add = Vec::new();
        let mut remove = Vec::new();
        if k == 0 {
            for n in BASE_TASKS {
                add.push(Entry {
                    task: pool
                        .index(n)
                        .ok_or_else(|| RandomError::MissingTask(n.into()))?,
                    name: n.into(),
                    gain: gain(rng),
                    target: Target::Hold,
                    point: None,
                });
            }
            let count = rng.random_range(FIRST_EXTRA.0..=FIRST_EXTRA.1);
            for _ in 0..count {
                let candidates: Vec<&str> = EXTRA_TASKS
                    .iter()
                    .copied()
                    .filter(|n| !active.contains(n) && compatible(&active, n))
                    .collect();
                let n = pick(rng, &candidates);
                add.push(draw_entry(rng, pool, base, n, false)?);
                active.push(n);
            }
        } else {
            let release = active.len() >= MAX_EXTRA || rng.random_bool(RELEASE_PROBABILITY);
            let mut released = None;
            if release && !active.is_empty() {
                let i = rng.random_range(0..active.len());
                let n = active.remove(i);
                remove.push(n.to_owned());
                released = Some(n);
            }
            let candidates: Vec<&str> = EXTRA_TASKS
                .iter()
                .copied()
                .filter(|n| !active.contains(n) && Some(*n) != released && compatible(&active, n))
                .collect();
            if !candidates.is_empty() {
                let n = pick(rng, &candidates);
                add.push(draw_entry(rng, pool, base, n, false)?);
                active.push(n);
            }
        }
        out.push(Phase {
            at: time,
            add,
            remove,
        });
        at += rng.random_range(steps.0..=steps.1);
    }
    Ok(Sequence {
        header: drawn_header(name, at as f64 * PHASE_STEP),
        phases: out,
    })
}

/// The acceptance conditions of a drawn sequence: joints within their
/// limits and held tasks held ([`check_sequence`]), every level of the law
/// at full rank at every step, every added driven task moving.
pub fn check(robot: &Robot, pool: &Pool, sim: &SequenceSimulation) -> Result<(), Rejection> {
    match check_sequence(&robot.model, sim) {
        Ok(()) => {}
        Err(Unphysical::JointLimit(j)) => {
            return Err(Rejection::JointLimit {
                joint: j.joint,
                value: j.value,
                lower: j.lower,
                upper: j.upper,
                time: j.time,
            })
        }
        Err(Unphysical::Drift { task, drift, .. }) => {
            return Err(Rejection::NotHeld { task, last: drift })
        }
    }
    for (step, reports) in sim.reports.iter().enumerate() {
        let stack = &sim.phases[sim.phase_of(step)].1;
        for (r, name) in reports.iter().zip(stack) {
            let dim = pool.task(name).map_or(0, |t| t.dim);
            if r.rank < dim {
                return Err(Rejection::Rank {
                    task: name.clone(),
                    rank: r.rank,
                    dim,
                    time: sim.times[step],
                });
            }
        }
    }
    if sim.spans.iter().any(|s| {
        !s.held && s.error_norms.0.partial_cmp(&HELD_INITIAL) != Some(std::cmp::Ordering::Greater)
    }) {
        return Err(Rejection::NoMotion);
    }
    Ok(())
}

/// Draws sequence `index` of `seed` (`random-seq-<index>`) at control period
/// `dt` (default [`DT`]), simulating each draw and drawing again until one
/// passes [`check`].
pub fn random_sequence(
    robot: &Robot,
    pool: &Pool,
    seed: u64,
    index: usize,
    dt: Option<f64>,
) -> Result<RandomSequence, RandomError> {
    let q0 = robot.posture(POSTURE)?;
    let mut rng = sequence_rng(seed, index);
    let name = format!("random-seq-{index}");
    let mut rejected = Vec::new();
    for attempt in 1..=MAX_ATTEMPTS {
        let mut sequence = draw_sequence(&mut rng, pool, q0, &name)?;
        sequence.header.description = Some(format!(
            "random sequence {index} of seed {seed} (draw {attempt})"
        ));
        if let Some(dt) = dt {
            if let Err(e) = sequence.set_dt(dt) {
                rejected.push(Rejection::Sim(SimError::Sequence(e.to_string())));
                continue;
            }
        }
        let sim =
            match simulate_sequence(&robot.model, pool, &sequence, q0, PinvSettings::default()) {
                Ok(s) => s,
                Err(e) => {
                    rejected.push(Rejection::Sim(e));
                    continue;
                }
            };
        match check(robot, pool, &sim) {
            Ok(()) => {
                return Ok(RandomSequence {
                    sequence,
                    simulation: sim,
                    attempts: attempt,
                    rejected,
                })
            }
            Err(r) => rejected.push(r),
        }
    }
    Err(RandomError::SequenceExhausted {
        name,
        attempts: MAX_ATTEMPTS,
        last: rejected.pop().expect("at least one draw"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_respect_the_phase_rules() {
        let robot = Robot::hrp2();
        let pool = Pool::humanoid(&robot.model).unwrap();
        let base = robot.posture(POSTURE).unwrap().to_vec();
        for i in 0..300 {
            let mut rng = sequence_rng(3, i);
            let seq = draw_sequence(&mut rng, &pool, &base, "x").unwrap();
            let n = seq.phases.len();
            assert!((PHASES.0..=PHASES.1).contains(&n));
            let stacks = seq.stacks().unwrap();
            let mut ends: Vec<f64> = seq.phases.iter().skip(1).map(|p| p.at).collect();
            ends.push(seq.header.duration);
            for (p, end) in seq.phases.iter().zip(&ends) {
                assert!(end - p.at >= PHASE_LENGTH.0 - 1e-9, "{seq:?}");
                assert!(end - p.at <= PHASE_LENGTH.1 + 1e-9, "{seq:?}");
            }
            let first: Vec<&str> = stacks[0].1.iter().map(String::as_str).collect();
            assert_eq!(&first[..2], &BASE_TASKS);
            assert!((FIRST_EXTRA.0..=FIRST_EXTRA.1).contains(&(first.len() - 2)));
            for (k, (_, stack)) in stacks.iter().enumerate() {
                let names: Vec<&str> = stack.iter().map(String::as_str).collect();
                assert_eq!(&names[..2], &BASE_TASKS, "phase {k}: {names:?}");
                let extra = &names[2..];
                assert!(!extra.is_empty() && extra.len() <= MAX_EXTRA, "{names:?}");
                for (j, x) in extra.iter().enumerate() {
                    assert!(compatible(&extra[..j], x), "{names:?}");
                }
                if k > 0 {
                    let p = &seq.phases[k];
                    assert!(p.remove.len() <= 1 && p.add.len() <= 1, "{p:?}");
                    assert!(!p.add.is_empty() || !p.remove.is_empty());
                    assert_ne!(stacks[k - 1].1, *stack, "phase {k} changes nothing");
                    for e in &p.add {
                        assert_ne!(e.target, Target::Hold);
                        assert!(!p.remove.contains(&e.name));
                    }
                }
            }
        }
    }

    #[test]
    fn drawn_sequences_are_physical_and_deterministic() {
        let robot = Robot::hrp2();
        let pool = Pool::humanoid(&robot.model).unwrap();
        for i in 0..2 {
            let a = random_sequence(&robot, &pool, 1, i, None).unwrap();
            check(&robot, &pool, &a.simulation).unwrap();
            assert_eq!(a.simulation.phases.len(), a.sequence.phases.len());
            let b = random_sequence(&robot, &pool, 1, i, None).unwrap();
            assert_eq!(a.sequence, b.sequence);
            assert_eq!(a.simulation.q.last(), b.simulation.q.last());
        }
        // at 1 kHz too
        let c = random_sequence(&robot, &pool, 1, 0, Some(0.001)).unwrap();
        assert_eq!(c.sequence.header.dt, 0.001);
        check(&robot, &pool, &c.simulation).unwrap();
    }
}
