//! Whether a generated motion is one a robot could make: every joint within
//! its limits at every sample, every held task held. The generator does not
//! clamp joints nor stop an unreachable target: a target 45 m away, or a
//! gain too high for the control period, drives the joints through their
//! limits and drags the held tasks (feet, balance) with them. `revctl
//! simulate` refuses such motions unless asked not to.

use super::scenario::{Scenario, Target};
use super::sequence::SequenceSimulation;
use super::simulate::Simulation;
use crate::model::Model;

/// The largest error norm a held task may reach (m and rad, as its error):
/// the shipped scenarios stay below 1e-6; integration drift of a held task
/// that is not in conflict is of that order.
pub const HELD_TOLERANCE: f64 = 1e-3;

/// How far (rad or m) a coordinate may pass a limit it sits on: a joint
/// resting at its limit (a closed gripper) drifts by integration round-off,
/// far below any encoder's resolution (2π/2¹⁶ ≈ 1e-4 rad).
pub const LIMIT_TOLERANCE: f64 = 1e-6;

/// A joint out of its limits.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("joint '{joint}' at {value:.4} leaves its limits [{lower:.4}, {upper:.4}] (by {:.1e}) at t = {time:.3} s", (lower - value).max(value - upper))]
pub struct JointLimit {
    /// Coordinate name.
    pub joint: String,
    /// Its value.
    pub value: f64,
    /// Lower limit.
    pub lower: f64,
    /// Upper limit.
    pub upper: f64,
    /// When (s).
    pub time: f64,
}

/// Why a motion is not physical.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Unphysical {
    /// A joint left its limits.
    #[error(transparent)]
    JointLimit(#[from] JointLimit),
    /// A held task drifted away from its initial value.
    #[error(
        "held task '{task}' drifts by {drift:.3e} (tolerance {tolerance:e}) at t = {time:.3} s"
    )]
    Drift {
        /// Task name.
        task: String,
        /// Its error norm.
        drift: f64,
        /// The tolerance.
        tolerance: f64,
        /// When (s).
        time: f64,
    },
}

/// Every joint coordinate (the free-flyer excepted) of every sample within
/// the model's limits, up to [`LIMIT_TOLERANCE`] (NaN fails too); the first violation otherwise.
pub fn check_joint_limits(model: &Model, times: &[f64], q: &[Vec<f64>]) -> Result<(), JointLimit> {
    let first = model.actuated_idx_q();
    for (qk, &time) in q.iter().zip(times) {
        for (c, &value) in qk.iter().enumerate().skip(first) {
            let (lower, upper) = (model.lower_limit[c], model.upper_limit[c]);
            if !(lower - LIMIT_TOLERANCE..=upper + LIMIT_TOLERANCE).contains(&value) {
                return Err(JointLimit {
                    joint: model.coordinate_names[c].clone(),
                    value,
                    lower,
                    upper,
                    time,
                });
            }
        }
    }
    Ok(())
}

fn check_held(task: &str, (drift, time): (f64, f64)) -> Result<(), Unphysical> {
    // Written so that NaN fails too.
    if drift <= HELD_TOLERANCE {
        Ok(())
    } else {
        Err(Unphysical::Drift {
            task: task.to_owned(),
            drift,
            tolerance: HELD_TOLERANCE,
            time,
        })
    }
}

/// A scenario's simulation: joints within their limits, every held entry
/// (`Target::Hold`) within [`HELD_TOLERANCE`] of its initial value.
pub fn check_simulation(
    model: &Model,
    scenario: &Scenario,
    sim: &Simulation,
) -> Result<(), Unphysical> {
    check_joint_limits(model, &sim.times, &sim.q)?;
    for (e, &peak) in scenario.stack.iter().zip(&sim.max_errors) {
        if e.target == Target::Hold {
            check_held(&e.name, peak)?;
        }
    }
    Ok(())
}

/// A sequence's simulation, as [`check_simulation`]: each held task while
/// it is active.
pub fn check_sequence(model: &Model, sim: &SequenceSimulation) -> Result<(), Unphysical> {
    check_joint_limits(model, &sim.times, &sim.q)?;
    for s in &sim.spans {
        if s.held {
            check_held(&s.name, s.max_error)?;
        }
    }
    Ok(())
}
