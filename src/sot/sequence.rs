//! Generator sequences (`config/scenarios/seq_*.toml`): a stack that changes
//! over time. The paper runs one constant stack per motion; a live robot
//! adds and drops tasks, and the live recogniser must follow. A sequence is
//! a list of phases, each starting at a given time and adding tasks to the
//! stack or removing them:
//!
//! ```toml
//! name = "seq_reach_release"
//! duration = 6.0
//!
//! [[phase]]
//! at = 0.0
//! add = [
//!     { task = "twofeet", gain = 3.0 },
//!     { task = "right_grab", gain = 2.0, target = [0.45, -0.35, 0.55] },
//! ]
//!
//! [[phase]]
//! at = 4.0
//! remove = ["right_grab"]
//! ```
//!
//! An `add` entry has the schema of a scenario's `[[stack]]` entry (parsed by
//! [`Scenario::from_toml`]); a held or relative target refers to the feature
//! at the time the task is added. Within a phase the removals apply first,
//! then the additions (so a phase may re-add a task it removes, with a new
//! target). The stack's priority order is the order of addition: a new task
//! goes to the bottom, so the tasks of the first phase (balance, feet) stay
//! on top.

use serde::de::IgnoredAny;
use serde::Deserialize;

use super::control::{self, Activation, Timeline};
use super::resolve::{resolve_targets, ReadScenario};
use super::scenario::{
    check_gain, check_timing, Entry, MotionToml, Scenario, ScenarioError, ScenarioHeader,
    TargetTable, TargetToml,
};
use super::simulate::SimError;
use super::stack::LevelReport;
use crate::linalg::PinvSettings;
use crate::model::{Model, Se3};
use crate::robot::Robot;
use crate::task::{Feature, Pool};

/// A sequence that cannot be used, naming the phase and the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SequenceError {
    /// Not TOML, or not the schema.
    #[error("{0}")]
    Toml(String),
    /// A top-level field is wrong.
    #[error("field '{field}': {problem}")]
    Field {
        /// Offending field.
        field: &'static str,
        /// What is wrong.
        problem: String,
    },
    /// A phase is wrong (its time, or what it adds or removes).
    #[error("phase {phase} (at {at} s), field '{field}': {problem}")]
    Phase {
        /// Position in the file (1-based).
        phase: usize,
        /// Its `at` (s).
        at: f64,
        /// Offending field (`at`, `add`, `remove`).
        field: &'static str,
        /// What is wrong.
        problem: String,
    },
    /// An `add` entry of a phase is wrong.
    #[error("phase {phase} (at {at} s), add entry {index} ('{task}'), field '{field}': {problem}")]
    Entry {
        /// Position of the phase in the file (1-based).
        phase: usize,
        /// Its `at` (s).
        at: f64,
        /// Position in the phase's `add` list (1-based).
        index: usize,
        /// Task name.
        task: String,
        /// Offending field of the entry (`task`, `gain`, `target`, `point`).
        field: &'static str,
        /// What is wrong.
        problem: String,
    },
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct AddToml {
    task: String,
    gain: Option<f64>,
    /// Checked, then handed to the scenario parser as written.
    target: Option<toml::Value>,
    point: Option<[f64; 3]>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct PhaseToml {
    at: f64,
    #[serde(default)]
    add: Vec<AddToml>,
    #[serde(default)]
    remove: Vec<String>,
}

type SequenceToml = MotionToml<IgnoredAny, Vec<PhaseToml>>;

/// One phase: from `at` on, the stack loses `remove` and gains `add`.
#[derive(Debug, Clone, PartialEq)]
pub struct Phase {
    /// Start time (s); the first phase starts at 0.
    pub at: f64,
    /// Tasks added, at the bottom of the stack in this order.
    pub add: Vec<Entry>,
    /// Names of the tasks removed (applied before `add`).
    pub remove: Vec<String>,
}

/// A parsed sequence, resolved against a pool.
#[derive(Debug, Clone, PartialEq)]
pub struct Sequence {
    /// Name, files, start and total duration.
    pub header: ScenarioHeader,
    /// The phases, in time order.
    pub phases: Vec<Phase>,
}

/// Whether a scenario file's text is a sequence (it has `[[phase]]`), so
/// the caller can choose between [`Sequence::from_toml`] and
/// [`Scenario::from_toml`].
pub fn is_sequence(text: &str) -> bool {
    match toml::from_str::<toml::Table>(text) {
        Ok(t) => t.contains_key("phase"),
        Err(_) => text.lines().any(|l| {
            let l: String = l.chars().filter(|c| !c.is_whitespace()).collect();
            l.starts_with("[[phase]]") || l.starts_with("phase=")
        }),
    }
}

fn parse(text: &str) -> Result<SequenceToml, SequenceError> {
    toml::from_str(text).map_err(|e| SequenceError::Toml(crate::text::one_line(&e.to_string())))
}

fn known(pool: &Pool) -> String {
    pool.tasks
        .iter()
        .map(|t| t.name.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

/// One `add` entry through the scenario parser, as a one-entry stack.
fn parse_entry(
    a: &AddToml,
    pool: &Pool,
    duration: f64,
    dt: f64,
) -> Result<Entry, (&'static str, String)> {
    if let Some(t) = &a.target {
        if let Err(e) = TargetToml::deserialize(t.clone()) {
            let detail = match t {
                toml::Value::Table(_) => TargetTable::deserialize(t.clone())
                    .err()
                    .map(|e| e.message().to_owned()),
                _ => None,
            }
            .unwrap_or_else(|| e.message().to_owned());
            return Err((
                "target",
                format!(
                    "not a target ({detail}): give a vector, \"hold\", or a table of position or offset, rpy, quaternion or rotate_rpy, or final_of"
                ),
            ));
        }
    }
    let mut entry = toml::Table::new();
    entry.insert("task".into(), toml::Value::String(a.task.clone()));
    if let Some(g) = a.gain {
        entry.insert("gain".into(), toml::Value::Float(g));
    }
    if let Some(t) = &a.target {
        entry.insert("target".into(), t.clone());
    }
    if let Some(p) = a.point {
        entry.insert(
            "point".into(),
            toml::Value::Array(p.iter().map(|x| toml::Value::Float(*x)).collect()),
        );
    }
    let mut doc = toml::Table::new();
    doc.insert("name".into(), toml::Value::String("phase".into()));
    doc.insert("duration".into(), toml::Value::Float(duration));
    doc.insert("dt".into(), toml::Value::Float(dt));
    doc.insert(
        "stack".into(),
        toml::Value::Array(vec![toml::Value::Table(entry)]),
    );
    let text = toml::to_string(&doc).map_err(|e| ("add", e.to_string()))?;
    match Scenario::from_toml(&text, pool) {
        Ok(mut s) => Ok(s.stack.remove(0)),
        Err(ScenarioError::Entry { field, problem, .. }) => Err((field, problem)),
        Err(other) => Err(("add", other.to_string())),
    }
}

impl Sequence {
    /// Parses the robot and pool paths only (to know what to load first).
    pub fn paths(text: &str) -> Result<(Option<String>, Option<String>), SequenceError> {
        let raw = parse(text)?;
        Ok(raw.paths())
    }

    /// Parses a sequence and checks it against the pool: the first phase at
    /// 0, times strictly increasing and before the end, each entry as in a
    /// scenario's stack, only active tasks removed, no task added while active.
    pub fn from_toml(text: &str, pool: &Pool) -> Result<Sequence, SequenceError> {
        let raw = parse(text)?;
        if raw.stack.is_some() {
            return Err(SequenceError::Field {
                field: "stack",
                problem: "a sequence has [[phase]]s; a [[stack]] makes a scenario".into(),
            });
        }
        let missing = |field: &str| SequenceError::Toml(format!("missing field `{field}`"));
        let raw_phases = raw.phases.as_deref().ok_or_else(|| missing("phase"))?;
        let duration = raw.duration.ok_or_else(|| missing("duration"))?;
        check_timing(duration, raw.dt)
            .map_err(|(field, problem)| SequenceError::Field { field, problem })?;
        let mut phases = Vec::with_capacity(raw_phases.len());
        for (k, p) in raw_phases.iter().enumerate() {
            for r in &p.remove {
                if pool.index(r).is_none() {
                    return Err(SequenceError::Phase {
                        phase: k + 1,
                        at: p.at,
                        field: "remove",
                        problem: format!(
                            "no task '{r}' in pool '{}' (known: {})",
                            pool.name,
                            known(pool)
                        ),
                    });
                }
            }
            let add = p
                .add
                .iter()
                .enumerate()
                .map(|(i, a)| {
                    parse_entry(a, pool, duration, raw.dt).map_err(|(field, problem)| {
                        SequenceError::Entry {
                            phase: k + 1,
                            at: p.at,
                            index: i + 1,
                            task: a.task.clone(),
                            field,
                            problem,
                        }
                    })
                })
                .collect::<Result<Vec<_>, _>>()?;
            phases.push(Phase {
                at: p.at,
                add,
                remove: p.remove.clone(),
            });
        }
        let sequence = Sequence {
            header: raw.header(duration),
            phases,
        };
        plan(&sequence)?;
        Ok(sequence)
    }

    /// Per phase: the time it starts (on the control grid) and the active
    /// stack from then on, in priority order (highest first).
    pub fn stacks(&self) -> Result<Vec<(f64, Vec<String>)>, SequenceError> {
        let plan = plan(self)?;
        Ok(plan.named(self.header.dt))
    }

    /// Sets another control period (`revctl simulate --dt`) and checks the
    /// sequence again (timing, phase steps, gains); unchanged on error.
    pub fn set_dt(&mut self, dt: f64) -> Result<(), SequenceError> {
        let old = std::mem::replace(&mut self.header.dt, dt);
        if let Err(e) = plan(self) {
            self.header.dt = old;
            return Err(e);
        }
        Ok(())
    }

    /// Number of control steps (`duration / dt`, rounded).
    pub fn steps(&self) -> usize {
        (self.header.duration / self.header.dt).round() as usize
    }
}

/// Replaces every `final_of` target of the sequence's entries by the feature
/// it names, as [`resolve_targets`] does for a scenario.
pub fn resolve_sequence_targets(
    robot: &Robot,
    pool: &Pool,
    sequence: &mut Sequence,
    read: &mut ReadScenario<'_>,
) -> Result<(), SequenceError> {
    for (k, phase) in sequence.phases.iter_mut().enumerate() {
        let mut s = Scenario {
            header: ScenarioHeader {
                description: None,
                ..sequence.header.clone()
            },
            stack: std::mem::take(&mut phase.add),
        };
        let r = resolve_targets(robot, pool, &mut s, read);
        phase.add = s.stack;
        r.map_err(|e| match e {
            ScenarioError::Entry {
                index,
                task,
                field,
                problem,
            } => SequenceError::Entry {
                phase: k + 1,
                at: phase.at,
                index,
                task,
                field,
                problem,
            },
            other => SequenceError::Phase {
                phase: k + 1,
                at: phase.at,
                field: "add",
                problem: other.to_string(),
            },
        })?;
    }
    Ok(())
}

/// The control step at which time `at` takes effect: the first sample at or
/// after it (allowing for rounding of a time on the grid).
fn step_of(at: f64, dt: f64) -> usize {
    let s = at / dt;
    if (s - s.round()).abs() <= 1e-9 * s.abs().max(1.0) {
        s.round() as usize
    } else {
        s.ceil() as usize
    }
}

/// The sequence checked and laid out as the stack over time.
fn plan(seq: &Sequence) -> Result<Timeline, SequenceError> {
    check_timing(seq.header.duration, seq.header.dt)
        .map_err(|(field, problem)| SequenceError::Field { field, problem })?;
    if seq.phases.is_empty() {
        return Err(SequenceError::Field {
            field: "phase",
            problem: "the sequence has no [[phase]]".into(),
        });
    }
    let steps = seq.steps();
    let mut activations: Vec<Activation> = Vec::new();
    let mut phases: Vec<(usize, Vec<usize>)> = Vec::with_capacity(seq.phases.len());
    let mut stack: Vec<usize> = Vec::new();
    for (k, p) in seq.phases.iter().enumerate() {
        let err = |field: &'static str, problem: String| SequenceError::Phase {
            phase: k + 1,
            at: p.at,
            field,
            problem,
        };
        if !p.at.is_finite() {
            return Err(err("at", format!("{} is not a time", p.at)));
        }
        if k == 0 && p.at != 0.0 {
            return Err(err(
                "at",
                format!("the first phase must be at 0 s, not {} s", p.at),
            ));
        }
        if k > 0 {
            let before = seq.phases[k - 1].at;
            if p.at <= before {
                return Err(err(
                    "at",
                    format!(
                        "{} s is not after phase {}'s {} s (phase times must increase strictly)",
                        p.at, k, before
                    ),
                ));
            }
        }
        if p.at >= seq.header.duration {
            return Err(err(
                "at",
                format!(
                    "{} s is not before the end (duration {} s)",
                    p.at, seq.header.duration
                ),
            ));
        }
        let step = step_of(p.at, seq.header.dt);
        if step >= steps {
            return Err(err(
                "at",
                format!(
                    "{} s leaves no control step before the end (duration {} s, dt {} s)",
                    p.at, seq.header.duration, seq.header.dt
                ),
            ));
        }
        if let Some((prev, _)) = phases.last() {
            if *prev == step {
                return Err(err(
                    "at",
                    format!(
                        "{} s falls on the same control step as phase {} ({} s) with dt = {} s",
                        p.at,
                        k,
                        seq.phases[k - 1].at,
                        seq.header.dt
                    ),
                ));
            }
        }
        if p.add.is_empty() && p.remove.is_empty() {
            return Err(err(
                "add",
                "the phase neither adds nor removes a task".into(),
            ));
        }
        let active = |stack: &[usize], acts: &[Activation]| {
            if stack.is_empty() {
                "none".to_owned()
            } else {
                stack
                    .iter()
                    .map(|&a| acts[a].entry.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            }
        };
        for (i, r) in p.remove.iter().enumerate() {
            if p.remove[..i].contains(r) {
                return Err(err("remove", format!("'{r}' is listed twice")));
            }
            let Some(pos) = stack.iter().position(|&a| activations[a].entry.name == *r) else {
                return Err(err(
                    "remove",
                    format!(
                        "'{r}' is not active (active: {})",
                        active(&stack, &activations)
                    ),
                ));
            };
            let a = stack.remove(pos);
            activations[a].removed = Some(k);
        }
        for (i, e) in p.add.iter().enumerate() {
            check_gain(e.gain, seq.header.dt).map_err(|problem| SequenceError::Entry {
                phase: k + 1,
                at: p.at,
                index: i + 1,
                task: e.name.clone(),
                field: "gain",
                problem,
            })?;
            if let Some(&a) = stack.iter().find(|&&a| activations[a].entry.task == e.task) {
                let by = activations[a].phase;
                let problem = if by == k {
                    format!("'{}' is added twice in this phase", e.name)
                } else {
                    format!(
                        "'{}' is already active (added by phase {} at {} s; remove it first)",
                        e.name,
                        by + 1,
                        seq.phases[by].at
                    )
                };
                return Err(SequenceError::Entry {
                    phase: k + 1,
                    at: p.at,
                    index: i + 1,
                    task: e.name.clone(),
                    field: "task",
                    problem,
                });
            }
            stack.push(activations.len());
            activations.push(Activation {
                entry: e.clone(),
                phase: k,
                removed: None,
            });
        }
        phases.push((step, stack.clone()));
    }
    Ok(Timeline {
        activations,
        phases,
    })
}

/// One added task over the simulation.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskSpan {
    /// Task name.
    pub name: String,
    /// Task index in the pool.
    pub task: usize,
    /// Gain λ.
    pub gain: f64,
    /// Index of the phase that added it.
    pub phase: usize,
    /// Time it was added (s): its behaviour's time origin.
    pub added: f64,
    /// Time it was removed (s), if it was.
    pub removed: Option<f64>,
    /// The resolved target (held or relative ones from the feature when added).
    pub target: Feature,
    /// Error norm when added and at the last sample it was active.
    pub error_norms: (f64, f64),
    /// Whether its target is `"hold"`.
    pub held: bool,
    /// The largest error norm while it was active, and when (s): for a
    /// held task, how far it drifted.
    pub max_error: (f64, f64),
}

/// A simulated sequence.
#[derive(Debug, Clone)]
pub struct SequenceSimulation {
    /// Sample times (s), from 0.
    pub times: Vec<f64>,
    /// Configurations (nq each), one per sample.
    pub q: Vec<Vec<f64>>,
    /// Actuated joint velocities commanded at each sample (n each; the last
    /// sample repeats the one before).
    pub qdot: Vec<Vec<f64>>,
    /// Per phase: the time it starts and the active stack from then on, in
    /// priority order (highest first).
    pub phases: Vec<(f64, Vec<String>)>,
    /// Per phase: the sample index at which it starts (`times[phase_steps[k]]`
    /// is `phases[k].0`).
    pub phase_steps: Vec<usize>,
    /// Per step, per task of the stack in force at that step (in its order):
    /// what the law achieved.
    pub reports: Vec<Vec<LevelReport>>,
    /// Every added task, in the order added.
    pub spans: Vec<TaskSpan>,
    /// Placement of the first contact at the start.
    pub contact_placement: Option<Se3>,
}

impl SequenceSimulation {
    /// Index of the phase in force at sample `step`.
    pub fn phase_of(&self, step: usize) -> usize {
        self.phase_steps.partition_point(|&s| s <= step).max(1) - 1
    }
}

/// Runs the sequence from configuration `q0` for its duration: the law of
/// eq. (3) with the stack of the phase in force, the free-flyer kept by the
/// contact. A task's target is resolved, and its behaviour's time origin
/// and initial error taken, at the sample it is added.
pub fn simulate_sequence(
    model: &Model,
    pool: &Pool,
    sequence: &Sequence,
    q0: &[f64],
    settings: PinvSettings,
) -> Result<SequenceSimulation, SimError> {
    let plan = plan(sequence).map_err(|e| SimError::Sequence(e.to_string()))?;
    for a in &plan.activations {
        if pool.tasks.get(a.entry.task).map(|t| t.name.as_str()) != Some(a.entry.name.as_str()) {
            return Err(SimError::Sequence(format!(
                "task '{}' is not task {} of pool '{}'",
                a.entry.name, a.entry.task, pool.name
            )));
        }
    }
    let dt = sequence.header.dt;
    let r = control::run(model, pool, &plan, dt, sequence.steps(), q0, settings)?;
    let spans = plan
        .activations
        .iter()
        .enumerate()
        .map(|(a, act)| TaskSpan {
            name: act.entry.name.clone(),
            task: act.entry.task,
            gain: act.entry.gain,
            phase: act.phase,
            added: plan.added_step(a) as f64 * dt,
            removed: act.removed.map(|p| plan.phases[p].0 as f64 * dt),
            target: r.targets[a],
            error_norms: r.error_norms[a],
            held: act.entry.target == super::scenario::Target::Hold,
            max_error: r.max_errors[a],
        })
        .collect();
    Ok(SequenceSimulation {
        times: r.times,
        q: r.q,
        qdot: r.qdot,
        phases: plan.named(dt),
        phase_steps: plan.phases.iter().map(|(s, _)| *s).collect(),
        reports: r.reports,
        spans,
        contact_placement: r.contact_placement,
    })
}
