//! The one control loop of the generator: the stack-of-tasks law of
//! eq. (3) ([`solve_stack`]) at period `dt` from a posture, the free-flyer
//! kept by the first contact, integrated on the configuration Lie group.
//! What it runs is a [`Timeline`], the stack over time: a scenario is a
//! timeline of one phase ([`Timeline::constant`]), a sequence one of
//! several (`sequence.rs` plans it).

use nalgebra::{DMatrix, DVector};

use super::scenario::{Entry, LinearSpec, RotationSpec, Target};
use super::simulate::SimError;
use super::stack::{solve_stack, Level, LevelReport};
use crate::linalg::PinvSettings;
use crate::model::{forward_kinematics, Data, Model, Se3};
use crate::task::{place_free_flyer, Behaviour, Evaluator, Feature, Gaze, Pool, TaskFunction};

/// A stack entry over its life in a timeline.
#[derive(Debug, Clone)]
pub(crate) struct Activation {
    /// The entry (task, gain, target, gaze point).
    pub entry: Entry,
    /// Phase that adds it (index into [`Timeline::phases`]).
    pub phase: usize,
    /// Phase that removes it, if any.
    pub removed: Option<usize>,
}

/// The stack over time.
#[derive(Debug, Clone)]
pub(crate) struct Timeline {
    /// Every entry ever on the stack, in the order added.
    pub activations: Vec<Activation>,
    /// Per phase: the first control step it governs, and the active stack
    /// (indices into `activations`) in priority order, highest first.
    pub phases: Vec<(usize, Vec<usize>)>,
}

impl Timeline {
    /// One stack from the first step to the last (a scenario).
    pub fn constant(stack: &[Entry]) -> Timeline {
        Timeline {
            activations: stack
                .iter()
                .map(|e| Activation {
                    entry: e.clone(),
                    phase: 0,
                    removed: None,
                })
                .collect(),
            phases: vec![(0, (0..stack.len()).collect())],
        }
    }

    /// Per phase: its start time (s) and its stack by name.
    pub fn named(&self, dt: f64) -> Vec<(f64, Vec<String>)> {
        self.phases
            .iter()
            .map(|(step, stack)| {
                (
                    *step as f64 * dt,
                    stack
                        .iter()
                        .map(|&a| self.activations[a].entry.name.clone())
                        .collect(),
                )
            })
            .collect()
    }

    /// The step at which activation `a` is added.
    pub fn added_step(&self, a: usize) -> usize {
        self.phases[self.activations[a].phase].0
    }
}

/// What the loop produced.
#[derive(Debug, Clone)]
pub(crate) struct Run {
    /// Sample times (s), from 0.
    pub times: Vec<f64>,
    /// Configurations (nq each), one per sample.
    pub q: Vec<Vec<f64>>,
    /// Actuated joint velocities commanded at each sample (the last sample
    /// repeats the one before).
    pub qdot: Vec<Vec<f64>>,
    /// Per step, per entry of the stack in force (in its order).
    pub reports: Vec<Vec<LevelReport>>,
    /// Per activation: its resolved target (when it was added).
    pub targets: Vec<Feature>,
    /// Per activation: error norm when added and at its last active sample.
    pub error_norms: Vec<(f64, f64)>,
    /// Per activation: the largest error norm while active, and when (s).
    pub max_errors: Vec<(f64, f64)>,
    /// Per activation: its task's feature at the last sample.
    pub final_features: Vec<Feature>,
    /// Placement of the first contact at the start.
    pub contact_placement: Option<Se3>,
}

/// A target resolved against the feature when its task is added.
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

/// Runs `timeline` from configuration `q0` for `steps` periods of `dt`:
/// at every sample, the stack of the phase in force; a task's target is
/// resolved, and its behaviour's time origin and initial error taken, at
/// the sample it is added.
pub(crate) fn run(
    model: &Model,
    pool: &Pool,
    timeline: &Timeline,
    dt: f64,
    steps: usize,
    q0: &[f64],
    settings: PinvSettings,
) -> Result<Run, SimError> {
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
    let acts = &timeline.activations;
    let mut ev = Evaluator::new(model, pool);
    let n = ev.n();
    let added_step: Vec<usize> = (0..acts.len()).map(|a| timeline.added_step(a)).collect();
    let behaviours: Vec<Box<dyn Behaviour>> = acts
        .iter()
        .map(|a| pool.tasks[a.entry.task].behaviour.with_gain(a.entry.gain))
        .collect();
    let mut errs: Vec<Vec<f64>> = acts
        .iter()
        .map(|a| vec![0.0; pool.tasks[a.entry.task].dim])
        .collect();
    let mut jacs: Vec<DMatrix<f64>> = acts
        .iter()
        .map(|a| DMatrix::zeros(pool.tasks[a.entry.task].dim, n))
        .collect();
    let mut rates = errs.clone();
    let mut e0 = errs.clone();
    let mut targets: Vec<Option<Feature>> = vec![None; acts.len()];
    let mut gazes: Vec<Option<Gaze>> = vec![None; pool.tasks.len()];
    let mut max_errors = vec![(0.0, 0.0); acts.len()];
    let mut out = Run {
        times: Vec::with_capacity(steps + 1),
        q: Vec::with_capacity(steps + 1),
        qdot: Vec::with_capacity(steps + 1),
        reports: Vec::with_capacity(steps),
        targets: Vec::new(),
        error_norms: Vec::new(),
        max_errors: Vec::new(),
        final_features: Vec::new(),
        contact_placement,
    };
    let mut qdot = DVector::zeros(n);
    let offset = model.actuated_idx_q();
    let mut next = 0;
    let mut stack: &[usize] = &[];
    for step in 0..=steps {
        let t = step as f64 * dt;
        if next < timeline.phases.len() && timeline.phases[next].0 == step {
            stack = &timeline.phases[next].1;
            next += 1;
            for &a in stack {
                let e = &acts[a].entry;
                gazes[e.task] = e.point.map(|p| Gaze {
                    camera: pool.tasks[e.task].frames()[0],
                    point: p,
                });
            }
        }
        let ov: Vec<Option<&dyn TaskFunction>> = gazes
            .iter()
            .map(|g| g.as_ref().map(|g| g as &dyn TaskFunction))
            .collect();
        ev.update(model, pool, &q, &ov)?;
        for &a in stack {
            let e = &acts[a].entry;
            let target = match targets[a] {
                Some(f) => f,
                None => {
                    let f = resolve(ev.feature(e.task), &e.target, &e.name)?;
                    targets[a] = Some(f);
                    f
                }
            };
            ev.error_jacobian(e.task, &target, &mut errs[a], &mut jacs[a]);
            if step == added_step[a] {
                e0[a].copy_from_slice(&errs[a]);
            }
            let size = norm(&errs[a]);
            // A NaN error is kept.
            if size > max_errors[a].0 || size.is_nan() {
                max_errors[a] = (size, t);
            }
            let since = (step - added_step[a]) as f64 * dt;
            behaviours[a].desired_rate(since, &errs[a], &e0[a], &mut rates[a]);
        }
        out.times.push(t);
        out.q.push(q.clone());
        if step == steps {
            out.qdot.push(qdot.as_slice().to_vec());
            break;
        }
        let levels: Vec<Level<'_>> = stack
            .iter()
            .map(|&a| Level {
                jacobian: &jacs[a],
                desired: &rates[a],
            })
            .collect();
        let reports = solve_stack(&levels, n, settings, &mut qdot);
        out.reports.push(reports);
        out.qdot.push(qdot.as_slice().to_vec());
        for (i, v) in qdot.iter().enumerate() {
            q[offset + i] += v * dt;
        }
        if let Some(c) = &contact_placement {
            place_free_flyer(model, pool, &mut data, &mut q, c)?;
        }
    }
    out.targets = targets
        .into_iter()
        .map(|t| t.expect("every added task is resolved at its first step"))
        .collect();
    out.error_norms = e0
        .iter()
        .zip(&errs)
        .map(|(a, b)| (norm(a), norm(b)))
        .collect();
    out.max_errors = max_errors;
    out.final_features = acts.iter().map(|a| *ev.feature(a.entry.task)).collect();
    Ok(out)
}

/// Euclidean norm.
fn norm(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>().sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::Robot;
    use crate::sot::Scenario;

    fn scenario(pool: &Pool, text: &str) -> Scenario {
        Scenario::from_toml(text, pool).unwrap()
    }

    #[test]
    fn a_constant_timeline_is_one_phase_of_every_entry() {
        let robot = Robot::hrp2();
        let pool = Pool::humanoid(&robot.model).unwrap();
        let s = scenario(
            &pool,
            "name = \"t\"\n[[stack]]\ntask = \"twofeet\"\n[[stack]]\ntask = \"com\"\n",
        );
        let t = Timeline::constant(&s.stack);
        assert_eq!(t.phases, vec![(0, vec![0, 1])]);
        assert_eq!(t.added_step(1), 0);
        assert_eq!(
            t.named(0.005),
            vec![(0.0, vec!["twofeet".to_owned(), "com".to_owned()])]
        );
    }

    #[test]
    fn held_targets_hold_and_an_offset_moves_by_the_offset() {
        let robot = Robot::hrp2();
        let pool = Pool::humanoid(&robot.model).unwrap();
        let s = scenario(
            &pool,
            "name = \"t\"\nduration = 1.0\n[[stack]]\ntask = \"twofeet\"\n[[stack]]\ntask = \"com\"\n\
             [[stack]]\ntask = \"right_grab\"\ngain = 4.0\ntarget = { offset = [0.1, 0.0, 0.0] }\n",
        );
        let q0 = robot.posture("half_sitting").unwrap();
        let r = run(
            &robot.model,
            &pool,
            &Timeline::constant(&s.stack),
            s.header.dt,
            200,
            q0,
            PinvSettings::default(),
        )
        .unwrap();
        assert_eq!(r.times.len(), 201);
        assert_eq!(r.q.len(), 201);
        assert_eq!(r.reports.len(), 200);
        assert_eq!(r.qdot.last(), r.qdot.get(199));
        // held: the target is the start (integration drifts by ~1e-6)
        assert!(
            r.max_errors[0].0 < 1e-5 && r.max_errors[1].0 < 1e-5,
            "{:?}",
            r.max_errors
        );
        // the hand: 10 cm to go, e^{-4} of it left after 1 s
        let (e0, e1) = r.error_norms[2];
        assert!((e0 - 0.1).abs() < 1e-12, "{e0}");
        assert!(e1 < 0.1 * (-3.5f64).exp(), "{e1}");
        let moved = r.final_features[2].linear - r.targets[2].linear;
        assert!(moved.norm() < 0.01, "{moved}");
    }

    #[test]
    fn an_unresolved_target_is_an_error_before_any_step() {
        let target = Target::FinalOf("2a.toml".into());
        let f = Feature {
            linear: nalgebra::Vector3::zeros(),
            linear_dim: 3,
            rotation: None,
        };
        assert_eq!(
            resolve(&f, &target, "left_grab"),
            Err(SimError::Unresolved("left_grab".into()))
        );
    }
}
