//! Task functions `e(q)` and their Jacobians (paper §III, §V-A), one file per
//! kind, and the task pool they are drawn from.
//!
//! A task kind computes its feature `s(q)` and the Jacobians of its linear
//! and angular parts over the full velocity `v` ([`TaskEval`]); the error
//! `e = s ⊖ s*` and its exact Jacobian follow generically
//! ([`TaskEval::error_jacobian`]). Over the actuated joints a Jacobian is
//! `J S`, the free-flyer eliminated through the contacts ([`contact`]).

pub mod behaviour;
mod chest;
mod com;
pub mod contact;
mod evaluator;
mod feature;
mod frame_task;
mod gaze;
mod grab;
mod head;
mod kind;
mod pool;
mod screw;
mod two_feet;

use std::fmt::Debug;

use nalgebra::Matrix6xX;

pub use behaviour::{Behaviour, BehaviourKind, Exponential};
pub use chest::Chest;
pub use com::Com;
pub use contact::{place_free_flyer, Contact};
pub use evaluator::Evaluator;
pub use feature::{so3_left_jacobian_inverse, Feature, TaskEval};
pub use gaze::{image_point, Gaze};
pub use grab::Grab;
pub use head::Head;
pub use kind::TaskKind;
pub use pool::{ContactSpec, Pool, PoolError, Task, HUMANOID_POOL};
pub use screw::Screw;
pub use two_feet::TwoFeet;

use crate::model::Kinematics;

/// A task function: evaluates its feature and Jacobians at a configuration.
pub trait TaskFunction: Debug + Send + Sync {
    /// What it computes (its name in the pool TOML: `"grab"`, `"com"`, …).
    fn kind(&self) -> TaskKind;
    /// Fills `out` (feature and Jacobians over nv); `scratch` is a 6×nv buffer.
    fn evaluate(&self, kin: &Kinematics<'_>, scratch: &mut Matrix6xX<f64>, out: &mut TaskEval);
    /// Moves the world point a Gaze looks at; `false` for any other task.
    fn set_point(&mut self, _point: &nalgebra::Vector3<f64>) -> bool {
        false
    }
}
