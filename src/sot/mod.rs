//! The stack-of-tasks motion generator (paper §III): the prioritised law of
//! eq. (3) with augmented null-space projectors, scenarios, simulation.

mod control;
mod physical;
pub mod random;
pub mod random_sequence;
mod resolve;
mod scenario;
mod sequence;
mod simulate;
mod stack;

pub use crate::linalg::{pseudo_inverse, PinvSettings};
pub use crate::task::place_free_flyer;
pub use physical::{
    check_joint_limits, check_sequence, check_simulation, JointLimit, Unphysical, HELD_TOLERANCE,
};
pub use random::{random_case, random_cases, RandomCase, RandomError, Rejection};
pub use random_sequence::{random_sequence, RandomSequence};
pub use resolve::{resolve_targets, ReadScenario};
pub use scenario::{
    check_gain, check_timing, Entry, LinearSpec, RotationSpec, Scenario, ScenarioError,
    ScenarioHeader, Target, TargetTable, TargetToml, DEFAULT_DURATION, DEFAULT_GAIN,
};
pub use sequence::{
    is_sequence, resolve_sequence_targets, simulate_sequence, Phase, Sequence, SequenceError,
    SequenceSimulation, TaskSpan,
};
pub use simulate::{feature_at, simulate, SimError, Simulation};
pub use stack::{solve_stack, Level, LevelReport};
