//! Random compatible stacks of tasks, for evaluating the recogniser beyond
//! the paper's nine motions (`revctl evaluate --random N --seed S`).
//!
//! A draw is, like the paper's stacks, Twofeet and CoM held at the top of
//! the stack, then one to [`MAX_EXTRA`] further pool tasks in a random
//! priority order, taken from [`EXTRA_TASKS`] with at most one of grab or
//! screw per hand and not both Gaze and Head (Head ⊃ Gaze). Every entry gets
//! a random gain in [`GAIN_RANGE`], raised where needed so that the
//! exponential behaviour ends below 1 % of its initial error within the
//! duration (`gain × duration ≥` [`SETTLING`]). Targets, all relative to
//! the start posture (half-sitting):
//!
//! - Grab: the hand moved by [`HAND_OFFSET`] m in a random direction biased
//!   forward and outward (away from the body's mid-plane);
//! - Screw: the same, and the hand turned by [`SCREW_ROTATION`] rad about a
//!   random axis;
//! - Head, Chest: held, or turned by [`HEAD_ROTATION`] rad about a random
//!   axis (Head keeps its position);
//! - Gaze: centre a scene point in the image. The recogniser scores Gaze
//!   with the *pool's* scene point, and a pool cannot be copied per case,
//!   so when the pool's Gaze has a scene point the draw always looks at that
//!   point (the shipped pool's `object`, 1.4 m ahead, to the right and
//!   below: a point 1–2 m ahead, as asked, but always the same one). Only
//!   when the pool names no point (the recogniser then estimates it) is the
//!   point drawn, 1–2 m ahead of the robot, and set on the entry.
//!
//! A draw is rejected and drawn again (at most [`MAX_ATTEMPTS`] times) if its
//! simulation does not move (every task held), leaves a joint's limits, loses rank on any level at any step,
//! leaves a driven task above 1 % of its initial error or lets a held task
//! drift (see [`check`]).
//!
//! Pure and deterministic: case `i` of seed `S` uses its own ChaCha8 stream
//! (`seed_from_u64(S)`, stream `i`), so it does not depend on how many cases
//! are drawn, nor on the order they are drawn in.

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use super::scenario::{Entry, LinearSpec, RotationSpec, Scenario, ScenarioHeader, Target};
use super::simulate::{simulate, SimError, Simulation};
use super::PinvSettings;
use crate::model::se3::axis_angle;
use crate::robot::{Robot, RobotError};
use crate::task::Pool;

/// The tasks always in the stack, held, highest priority first.
pub const BASE_TASKS: [&str; 2] = ["twofeet", "com"];
/// The tasks a draw picks from.
pub const EXTRA_TASKS: [&str; 7] = [
    "gaze",
    "left_grab",
    "right_grab",
    "left_screw",
    "right_screw",
    "chest",
    "head",
];
/// At most this many tasks besides [`BASE_TASKS`].
pub const MAX_EXTRA: usize = 3;
/// Gains are drawn in this range (1/s) ...
pub const GAIN_RANGE: (f64, f64) = (1.5, 4.0);
/// ... but at least `SETTLING / duration`: `e^-4.7 < 1 %`.
pub const SETTLING: f64 = 4.7;
/// Duration of a drawn scenario (s).
pub const DURATION: f64 = 3.0;
/// Control period of a drawn scenario (s).
pub const DT: f64 = 0.005;
/// Start posture.
pub const POSTURE: &str = "half_sitting";
/// Distance a hand target is moved from the start (m).
pub const HAND_OFFSET: (f64, f64) = (0.10, 0.30);
/// Bias added to a random unit direction of a hand offset: forward, outward.
pub const HAND_BIAS: (f64, f64) = (0.8, 0.5);
/// Rotation of a Screw target (rad).
pub const SCREW_ROTATION: (f64, f64) = (0.2, 0.6);
/// Rotation of a Head or Chest target that is not held (rad).
pub const HEAD_ROTATION: (f64, f64) = (0.1, 0.3);
/// Probability that a Head or Chest entry is held rather than turned.
pub const HOLD_PROBABILITY: f64 = 0.5;
/// Distance ahead of a drawn Gaze point (m), when the pool has none.
pub const GAZE_DISTANCE: (f64, f64) = (1.0, 2.0);
/// A driven task's final error must be below this fraction of its initial one.
pub const CONVERGED: f64 = 0.01;
/// A task whose initial error is at most this is held ...
pub const HELD_INITIAL: f64 = 1e-9;
/// ... and its final error must stay at most this.
pub const HELD_FINAL: f64 = 1e-6;
/// Draws per case before giving up.
pub const MAX_ATTEMPTS: usize = 200;

/// Why a draw was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Rejection {
    /// The simulation failed.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// A joint left its limits.
    #[error("joint {joint} at {value:.4} outside [{lower:.4}, {upper:.4}] at t = {time:.3} s")]
    JointLimit {
        /// Coordinate name.
        joint: String,
        /// Its value.
        value: f64,
        /// Lower limit.
        lower: f64,
        /// Upper limit.
        upper: f64,
        /// When.
        time: f64,
    },
    /// A level of the law lost rank.
    #[error("task {task} has rank {rank} < {dim} at t = {time:.3} s")]
    Rank {
        /// Task name.
        task: String,
        /// Rank kept.
        rank: usize,
        /// Task dimension.
        dim: usize,
        /// When.
        time: f64,
    },
    /// A driven task did not converge.
    #[error("task {task}: final error {last:.3e} is not below 1 % of the initial {initial:.3e}")]
    NotConverged {
        /// Task name.
        task: String,
        /// Initial error norm.
        initial: f64,
        /// Final error norm.
        last: f64,
    },
    /// Every task is held: the robot does not move.
    #[error("every task is held: no motion")]
    NoMotion,
    /// A held task drifted.
    #[error("held task {task} drifted to {last:.3e}")]
    NotHeld {
        /// Task name.
        task: String,
        /// Final error norm.
        last: f64,
    },
}

impl Rejection {
    /// A short name of the condition that failed.
    pub fn kind(&self) -> &'static str {
        match self {
            Rejection::Sim(_) => "simulation failed",
            Rejection::JointLimit { .. } => "joint limit",
            Rejection::Rank { .. } => "rank lost",
            Rejection::NotConverged { .. } => "not converged",
            Rejection::NotHeld { .. } => "held task drifted",
            Rejection::NoMotion => "no motion",
        }
    }
}

/// Why random cases could not be drawn.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RandomError {
    /// The pool lacks a task a draw needs.
    #[error("the pool has no task '{0}' (random stacks use {base} and {extra})", base = BASE_TASKS.join(", "), extra = EXTRA_TASKS.join(", "))]
    MissingTask(String),
    /// The robot lacks the start posture.
    #[error(transparent)]
    Robot(#[from] RobotError),
    /// Every draw of a random sequence was rejected.
    #[error("{name}: no acceptable sequence in {attempts} draws (last rejection: {last})")]
    SequenceExhausted {
        /// The sequence's name.
        name: String,
        /// Draws made.
        attempts: usize,
        /// Why the last one was rejected.
        last: Rejection,
    },
    /// Every draw was rejected.
    #[error("random-{case}: no acceptable stack in {attempts} draws (last rejection: {last})")]
    Exhausted {
        /// Case index.
        case: usize,
        /// Draws made.
        attempts: usize,
        /// Why the last one was rejected.
        last: Rejection,
    },
}

/// An accepted draw with its simulation.
#[derive(Debug, Clone)]
pub struct RandomCase {
    /// The scenario (`random-<i>`).
    pub scenario: Scenario,
    /// Its simulation from the start posture, which passed [`check`].
    pub simulation: Simulation,
    /// Draws made (1 = the first was accepted).
    pub attempts: usize,
    /// Why each earlier draw was rejected.
    pub rejected: Vec<Rejection>,
}

fn uniform(rng: &mut ChaCha8Rng, (lo, hi): (f64, f64)) -> f64 {
    rng.random_range(lo..=hi)
}

fn unit_vector(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    loop {
        let v = Vector3::new(
            rng.sample::<f64, _>(StandardNormal),
            rng.sample::<f64, _>(StandardNormal),
            rng.sample::<f64, _>(StandardNormal),
        );
        let n = v.norm();
        if n > 1e-6 {
            return v / n;
        }
    }
}

fn rotation(rng: &mut ChaCha8Rng, range: (f64, f64)) -> RotationSpec {
    let axis = unit_vector(rng);
    let angle = uniform(rng, range);
    RotationSpec::Relative(axis_angle(&axis, angle))
}

/// Hand offset: random direction plus a forward and outward bias
/// (`side` +1 for the left hand, −1 for the right), random length.
fn hand_offset(rng: &mut ChaCha8Rng, side: f64) -> Vector3<f64> {
    let bias = Vector3::new(HAND_BIAS.0, side * HAND_BIAS.1, 0.0);
    let mut d = unit_vector(rng) + bias;
    if d.norm() < 1e-6 {
        d = bias;
    }
    d.normalize() * uniform(rng, HAND_OFFSET)
}

pub(crate) fn gain(rng: &mut ChaCha8Rng) -> f64 {
    let lo = GAIN_RANGE.0.max(SETTLING / DURATION);
    uniform(rng, (lo, GAIN_RANGE.1))
}

fn side_of(name: &str) -> Option<&'static str> {
    if name.starts_with("left_") {
        Some("left")
    } else if name.starts_with("right_") {
        Some("right")
    } else {
        None
    }
}

/// Whether `name` can join `chosen`: one of grab/screw per hand, not both
/// Gaze and Head.
pub(crate) fn compatible(chosen: &[&str], name: &str) -> bool {
    chosen.iter().all(|c| {
        let same_hand = side_of(c).is_some() && side_of(c) == side_of(name);
        let gaze_head = matches!((*c, name), ("gaze", "head") | ("head", "gaze"));
        !same_hand && !gaze_head
    })
}

/// Draws the entry of pool task `name` (one of [`EXTRA_TASKS`]): its gain,
/// then its target (and a Gaze point when the pool has none), as
/// [`draw_stack`] does; with `allow_hold` false a Head or Chest entry is
/// always turned (no draw of whether it is held).
pub(crate) fn draw_entry(
    rng: &mut ChaCha8Rng,
    pool: &Pool,
    base: &[f64],
    n: &str,
    allow_hold: bool,
) -> Result<Entry, RandomError> {
    let task = pool
        .index(n)
        .ok_or_else(|| RandomError::MissingTask(n.into()))?;
    let g = gain(rng);
    let (target, point) = match n {
        "left_grab" | "right_grab" => {
            let side = if n.starts_with("left") { 1.0 } else { -1.0 };
            (
                Target::Spec {
                    linear: Some(LinearSpec::Offset(hand_offset(rng, side))),
                    rotation: None,
                },
                None,
            )
        }
        "left_screw" | "right_screw" => {
            let side = if n.starts_with("left") { 1.0 } else { -1.0 };
            let linear = Some(LinearSpec::Offset(hand_offset(rng, side)));
            let rotation = Some(rotation(rng, SCREW_ROTATION));
            (Target::Spec { linear, rotation }, None)
        }
        "head" | "chest" => {
            let target = if allow_hold && rng.random_bool(HOLD_PROBABILITY) {
                Target::Hold
            } else {
                Target::Spec {
                    linear: None,
                    rotation: Some(rotation(rng, HEAD_ROTATION)),
                }
            };
            (target, None)
        }
        "gaze" => {
            let point = if pool.tasks[task].point_known {
                None
            } else {
                let d = uniform(rng, GAZE_DISTANCE);
                let yaw = uniform(rng, (-0.5, 0.5));
                let z = uniform(rng, (0.3, 1.3));
                Some(Vector3::new(
                    base[0] + d * yaw.cos(),
                    base[1] + d * yaw.sin(),
                    z,
                ))
            };
            (
                Target::Spec {
                    linear: Some(LinearSpec::Absolute(Vector3::zeros())),
                    rotation: None,
                },
                point,
            )
        }
        _ => unreachable!("EXTRA_TASKS covers every name"),
    };
    Ok(Entry {
        task,
        name: n.into(),
        gain: g,
        target,
        point,
    })
}

/// Draws one stack (no simulation, no check). `base` is the start
/// configuration, used only to place a drawn Gaze point ahead of the robot.
pub fn draw_stack(
    rng: &mut ChaCha8Rng,
    pool: &Pool,
    base: &[f64],
    name: &str,
) -> Result<Scenario, RandomError> {
    let index = |n: &str| {
        pool.index(n)
            .ok_or_else(|| RandomError::MissingTask(n.into()))
    };
    let mut stack = Vec::new();
    for n in BASE_TASKS {
        stack.push(Entry {
            task: index(n)?,
            name: n.into(),
            gain: gain(rng),
            target: Target::Hold,
            point: None,
        });
    }
    let count = rng.random_range(1..=MAX_EXTRA);
    let mut order: Vec<&str> = EXTRA_TASKS.to_vec();
    // Fisher–Yates, written out so the stream use is explicit.
    for i in (1..order.len()).rev() {
        let j = rng.random_range(0..=i);
        order.swap(i, j);
    }
    let mut chosen: Vec<&str> = Vec::new();
    for n in order {
        if chosen.len() == count {
            break;
        }
        if compatible(&chosen, n) {
            chosen.push(n);
        }
    }
    for n in chosen {
        stack.push(draw_entry(rng, pool, base, n, true)?);
    }
    Ok(Scenario {
        header: drawn_header(name, DURATION),
        stack,
    })
}

/// The header of a drawn stack or sequence: the shipped robot and pool,
/// [`POSTURE`], [`DT`].
pub(super) fn drawn_header(name: &str, duration: f64) -> ScenarioHeader {
    ScenarioHeader {
        name: name.into(),
        description: None,
        pool: None,
        robot: None,
        posture: POSTURE.into(),
        duration,
        dt: DT,
    }
}

/// The acceptance conditions of a draw: some task driven (a stack of held
/// tasks does not move), every joint within its limits at
/// every sample, every level of the law at full rank at every step, every
/// driven task below [`CONVERGED`] of its initial error at the end, every
/// held task still held.
pub fn check(
    robot: &Robot,
    pool: &Pool,
    scenario: &Scenario,
    sim: &Simulation,
) -> Result<(), Rejection> {
    if sim
        .error_norms
        .iter()
        .all(|&(initial, _)| initial <= HELD_INITIAL)
    {
        return Err(Rejection::NoMotion);
    }
    if let Err(super::physical::JointLimit {
        joint,
        value,
        lower,
        upper,
        time,
    }) = super::physical::check_joint_limits(&robot.model, &sim.times, &sim.q)
    {
        return Err(Rejection::JointLimit {
            joint,
            value,
            lower,
            upper,
            time,
        });
    }
    for (reports, &time) in sim.reports.iter().zip(&sim.times) {
        for (r, e) in reports.iter().zip(&scenario.stack) {
            let dim = pool.tasks[e.task].dim;
            if r.rank < dim {
                return Err(Rejection::Rank {
                    task: e.name.clone(),
                    rank: r.rank,
                    dim,
                    time,
                });
            }
        }
    }
    for (&(initial, last), e) in sim.error_norms.iter().zip(&scenario.stack) {
        if initial > HELD_INITIAL {
            // Written so that NaN fails too.
            if last.partial_cmp(&(CONVERGED * initial)) != Some(std::cmp::Ordering::Less) {
                return Err(Rejection::NotConverged {
                    task: e.name.clone(),
                    initial,
                    last,
                });
            }
        } else if !matches!(
            last.partial_cmp(&HELD_FINAL),
            Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal)
        ) {
            return Err(Rejection::NotHeld {
                task: e.name.clone(),
                last,
            });
        }
    }
    Ok(())
}

/// The random number stream of case `index` of `seed`.
pub fn case_rng(seed: u64, index: usize) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(index as u64);
    rng
}

/// Draws case `index` of `seed` (`random-<index>`), simulating each draw
/// and redrawing until one passes [`check`].
pub fn random_case(
    robot: &Robot,
    pool: &Pool,
    seed: u64,
    index: usize,
) -> Result<RandomCase, RandomError> {
    let q0 = robot.posture(POSTURE)?;
    let mut rng = case_rng(seed, index);
    let name = format!("random-{index}");
    let mut rejected = Vec::new();
    for attempt in 1..=MAX_ATTEMPTS {
        let mut scenario = draw_stack(&mut rng, pool, q0, &name)?;
        scenario.header.description = Some(format!(
            "random stack {index} of seed {seed} (draw {attempt})"
        ));
        let sim = match simulate(
            &robot.model,
            pool,
            &scenario,
            q0,
            scenario.header.duration,
            PinvSettings::default(),
        ) {
            Ok(s) => s,
            Err(e) => {
                rejected.push(Rejection::Sim(e));
                continue;
            }
        };
        match check(robot, pool, &scenario, &sim) {
            Ok(()) => {
                return Ok(RandomCase {
                    scenario,
                    simulation: sim,
                    attempts: attempt,
                    rejected,
                })
            }
            Err(r) => rejected.push(r),
        }
    }
    Err(RandomError::Exhausted {
        case: index,
        attempts: MAX_ATTEMPTS,
        last: rejected.pop().expect("at least one draw"),
    })
}

/// Cases `0..count` of `seed`, in order.
pub fn random_cases(
    robot: &Robot,
    pool: &Pool,
    count: usize,
    seed: u64,
) -> Result<Vec<RandomCase>, RandomError> {
    (0..count)
        .map(|i| random_case(robot, pool, seed, i))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_respect_the_composition_rules() {
        let robot = Robot::hrp2();
        let pool = Pool::humanoid(&robot.model).unwrap();
        let base = robot.posture(POSTURE).unwrap().to_vec();
        for i in 0..500 {
            let mut rng = case_rng(7, i);
            let sc = draw_stack(&mut rng, &pool, &base, "x").unwrap();
            let names: Vec<&str> = sc.stack.iter().map(|e| e.name.as_str()).collect();
            assert_eq!(&names[..2], &BASE_TASKS);
            let extra = &names[2..];
            assert!(!extra.is_empty() && extra.len() <= MAX_EXTRA, "{names:?}");
            for (k, n) in extra.iter().enumerate() {
                assert!(EXTRA_TASKS.contains(n));
                assert!(compatible(&extra[..k], n), "{names:?}");
            }
            for e in &sc.stack {
                assert!(e.gain >= SETTLING / DURATION && e.gain <= GAIN_RANGE.1);
                if let Target::Spec {
                    linear: Some(LinearSpec::Offset(o)),
                    ..
                } = e.target
                {
                    let n = o.norm();
                    assert!(n >= HAND_OFFSET.0 - 1e-12 && n <= HAND_OFFSET.1 + 1e-12);
                }
            }
        }
    }
}
