//! Runs a scenario: its constant stack through the generator's control
//! loop (`control.rs`: eq. (3) at period `dt` from a posture, the
//! free-flyer kept by the contact).

use nalgebra::Vector3;

use super::control::{self, Timeline};
use super::scenario::Scenario;
use super::stack::LevelReport;
use crate::linalg::PinvSettings;
use crate::model::{Model, ModelError, Se3};
use crate::task::{Evaluator, Feature, Gaze, Pool, TaskFunction};

/// Why a simulation could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// Kinematics failed (bad posture).
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A target was left unresolved (`final_of` must be resolved by the caller).
    #[error("stack entry '{0}': target 'final_of' not resolved")]
    Unresolved(String),
    /// The robot has a free-flyer but the pool no contact.
    #[error("the pool has no contact to hold the free-flyer")]
    NoContact,
    /// A sequence that is not valid (phase times, tasks added or removed).
    #[error("sequence: {0}")]
    Sequence(String),
    /// A duration or control period out of range, or not dividing.
    #[error("field '{field}': {problem}")]
    Timing {
        /// `duration` or `dt`.
        field: &'static str,
        /// What is wrong.
        problem: String,
    },
}

/// A simulated motion.
#[derive(Debug, Clone)]
pub struct Simulation {
    /// Sample times (s), from 0.
    pub times: Vec<f64>,
    /// Configurations (nq each), one per sample.
    pub q: Vec<Vec<f64>>,
    /// Actuated joint velocities commanded at each sample (n each; the last
    /// sample repeats the one before).
    pub qdot: Vec<Vec<f64>>,
    /// Per step, per stack entry: what the law achieved.
    pub reports: Vec<Vec<LevelReport>>,
    /// Per stack entry: error norm at the start and at the end.
    pub error_norms: Vec<(f64, f64)>,
    /// Per stack entry: the largest error norm over the run, and when (s):
    /// for a held task, how far it drifted.
    pub max_errors: Vec<(f64, f64)>,
    /// Per stack entry: the resolved target.
    pub targets: Vec<Feature>,
    /// Per stack entry: the feature at the end.
    pub final_features: Vec<Feature>,
    /// Placement of the first contact at the start.
    pub contact_placement: Option<Se3>,
}

/// The feature of pool task `task` at configuration `q` (Gaze with `point` if given).
pub fn feature_at(
    model: &Model,
    pool: &Pool,
    q: &[f64],
    task: usize,
    point: Option<Vector3<f64>>,
) -> Result<Feature, ModelError> {
    let mut ev = Evaluator::new(model, pool);
    let g = point.map(|p| Gaze {
        camera: pool.tasks[task].frames()[0],
        point: p,
    });
    let mut ov: Vec<Option<&dyn TaskFunction>> = vec![None; pool.tasks.len()];
    if let Some(g) = &g {
        ov[task] = Some(g);
    }
    ev.update(model, pool, q, &ov)?;
    Ok(*ev.feature(task))
}

/// Runs the scenario from configuration `q0` for `duration` seconds: its
/// stack, constant, through the generator's control loop (`control.rs`).
pub fn simulate(
    model: &Model,
    pool: &Pool,
    scenario: &Scenario,
    q0: &[f64],
    duration: f64,
    settings: PinvSettings,
) -> Result<Simulation, SimError> {
    let steps = super::scenario::check_timing(duration, scenario.header.dt)
        .map_err(|(field, problem)| SimError::Timing { field, problem })?;
    let timeline = Timeline::constant(&scenario.stack);
    let r = control::run(
        model,
        pool,
        &timeline,
        scenario.header.dt,
        steps,
        q0,
        settings,
    )?;
    Ok(Simulation {
        times: r.times,
        q: r.q,
        qdot: r.qdot,
        reports: r.reports,
        error_norms: r.error_norms,
        max_errors: r.max_errors,
        targets: r.targets,
        final_features: r.final_features,
        contact_placement: r.contact_placement,
    })
}
