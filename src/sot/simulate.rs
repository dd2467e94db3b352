//! Runs a scenario: the stack-of-tasks controller of eq. (3) at period `dt`
//! from a posture, the free-flyer kept by the contact, integrated on the
//! configuration Lie group.

use nalgebra::{DMatrix, DVector, Vector3};

use super::scenario::{LinearSpec, RotationSpec, Scenario, Target};
use super::stack::{solve_stack, Level, LevelReport};
use crate::linalg::PinvSettings;
use crate::model::{forward_kinematics, Data, Model, ModelError, Se3};
use crate::task::place_free_flyer;
use crate::task::{Behaviour, Evaluator, Feature, Gaze, Pool, TaskFunction};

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

/// Gaze functions with the stack's points, as overrides of the pool's.
fn overrides(pool: &Pool, scenario: &Scenario) -> Vec<Option<Gaze>> {
    let mut out: Vec<Option<Gaze>> = vec![None; pool.tasks.len()];
    for e in &scenario.stack {
        if let Some(p) = e.point {
            let camera = pool.tasks[e.task].frames()[0];
            out[e.task] = Some(Gaze { camera, point: p });
        }
    }
    out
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

pub(crate) fn resolve(initial: &Feature, target: &Target, name: &str) -> Result<Feature, SimError> {
    Ok(match target {
        Target::Hold => *initial,
        Target::Fixed(f) => *f,
        Target::Spec { linear, rotation } => Feature {
            linear: match linear {
                None => initial.linear,
                Some(LinearSpec::Absolute(v)) => *v,
                Some(LinearSpec::Offset(o)) => initial.linear + o,
            },
            linear_dim: initial.linear_dim,
            rotation: initial.rotation.map(|r| match rotation {
                None => r,
                Some(RotationSpec::Absolute(m)) => *m,
                Some(RotationSpec::Relative(m)) => m * r,
            }),
        },
        Target::FinalOf(_) => return Err(SimError::Unresolved(name.to_owned())),
    })
}

/// Runs the scenario from configuration `q0` for `duration` seconds.
pub fn simulate(
    model: &Model,
    pool: &Pool,
    scenario: &Scenario,
    q0: &[f64],
    duration: f64,
    settings: PinvSettings,
) -> Result<Simulation, SimError> {
    let steps = super::scenario::check_timing(duration, scenario.dt)
        .map_err(|(field, problem)| SimError::Timing { field, problem })?;
    let free_flyer = model.has_free_flyer();
    if free_flyer && pool.contacts.is_empty() {
        return Err(SimError::NoContact);
    }
    let mut data = Data::new(model);
    let mut q = q0.to_vec();
    crate::model::normalize(model, &mut q);
    let contact_placement = if free_flyer {
        let kin = forward_kinematics(model, &mut data, &q)?;
        let c = kin.frame_placement(pool.contacts[0].contact.frame);
        place_free_flyer(model, pool, &mut data, &mut q, &c)?;
        Some(c)
    } else {
        None
    };
    let gazes = overrides(pool, scenario);
    let ov: Vec<Option<&dyn TaskFunction>> = gazes
        .iter()
        .map(|g| g.as_ref().map(|g| g as &dyn TaskFunction))
        .collect();
    let mut ev = Evaluator::new(model, pool);
    let n = ev.n();
    ev.update(model, pool, &q, &ov)?;
    let targets: Vec<Feature> = scenario
        .stack
        .iter()
        .map(|e| resolve(ev.feature(e.task), &e.target, &e.name))
        .collect::<Result<_, _>>()?;
    let behaviours: Vec<Box<dyn Behaviour>> = scenario
        .stack
        .iter()
        .map(|e| pool.tasks[e.task].behaviour.with_gain(e.gain))
        .collect();
    let mut errs: Vec<Vec<f64>> = scenario
        .stack
        .iter()
        .map(|e| vec![0.0; pool.tasks[e.task].dim])
        .collect();
    let mut jacs: Vec<DMatrix<f64>> = scenario
        .stack
        .iter()
        .map(|e| DMatrix::zeros(pool.tasks[e.task].dim, n))
        .collect();
    let mut rates = errs.clone();
    let mut e0 = errs.clone();
    let mut max_errors = vec![(0.0, 0.0); scenario.stack.len()];
    let mut out = Simulation {
        times: Vec::with_capacity(steps + 1),
        q: Vec::with_capacity(steps + 1),
        qdot: Vec::with_capacity(steps + 1),
        reports: Vec::with_capacity(steps),
        error_norms: Vec::new(),
        max_errors: Vec::new(),
        targets: targets.clone(),
        final_features: Vec::new(),
        contact_placement,
    };
    let mut qdot = DVector::zeros(n);
    let offset = if free_flyer { 7 } else { 0 };
    for step in 0..=steps {
        let t = step as f64 * scenario.dt;
        if step > 0 {
            ev.update(model, pool, &q, &ov)?;
        }
        for (k, e) in scenario.stack.iter().enumerate() {
            ev.error_jacobian(e.task, &targets[k], &mut errs[k], &mut jacs[k]);
            if step == 0 {
                e0[k].copy_from_slice(&errs[k]);
            }
            let size = norm(&errs[k]);
            // A NaN error is kept.
            if size > max_errors[k].0 || size.is_nan() {
                max_errors[k] = (size, t);
            }
            behaviours[k].desired_rate(t, &errs[k], &e0[k], &mut rates[k]);
        }
        out.times.push(t);
        out.q.push(q.clone());
        if step == steps {
            out.qdot.push(qdot.as_slice().to_vec());
            break;
        }
        let levels: Vec<Level<'_>> = jacs
            .iter()
            .zip(&rates)
            .map(|(j, r)| Level {
                jacobian: j,
                desired: r,
            })
            .collect();
        let reports = solve_stack(&levels, n, settings, &mut qdot);
        out.reports.push(reports);
        out.qdot.push(qdot.as_slice().to_vec());
        for (i, v) in qdot.iter().enumerate() {
            q[offset + i] += v * scenario.dt;
        }
        if let Some(c) = &contact_placement {
            place_free_flyer(model, pool, &mut data, &mut q, c)?;
        }
    }
    out.error_norms = e0
        .iter()
        .zip(&errs)
        .map(|(a, b)| (norm(a), norm(b)))
        .collect();
    out.max_errors = max_errors;
    out.final_features = scenario.stack.iter().map(|e| *ev.feature(e.task)).collect();
    Ok(out)
}

fn norm(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>().sqrt()
}
