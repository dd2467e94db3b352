//! The stack-of-tasks motion generator (paper §III): the prioritised law of
//! eq. (3) with augmented null-space projectors, scenarios, simulation.

mod pseudo_inverse;
mod resolve;
mod scenario;
mod simulate;
mod stack;

pub use pseudo_inverse::{pseudo_inverse, PinvSettings};
pub use resolve::{resolve_targets, ReadScenario};
pub use scenario::{
    Entry, LinearSpec, RotationSpec, Scenario, ScenarioError, Target, TargetTable, TargetToml,
    DEFAULT_GAIN,
};
pub use simulate::{feature_at, place_free_flyer, simulate, SimError, Simulation};
pub use stack::{solve_stack, Level, LevelReport};
