//! Scenario files (`config/scenarios/*.toml`): a stack of pool tasks with
//! gains and targets, run from a named posture (paper Table I).

use nalgebra::{Matrix3, Vector3};
use serde::de::IgnoredAny;
use serde::Deserialize;

use crate::limits::{self, Limit};
use crate::model::se3::{quaternion_to_matrix, rpy_to_matrix};
use crate::task::{Feature, Pool, TaskKind};

/// A scenario that cannot be used, naming the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ScenarioError {
    /// Not TOML, or not the schema.
    #[error("{0}")]
    Toml(String),
    /// A stack entry is wrong.
    #[error("stack entry {index} ('{task}'), field '{field}': {problem}")]
    Entry {
        /// Position in the stack (1-based).
        index: usize,
        /// Task name.
        task: String,
        /// Offending field.
        field: &'static str,
        /// What is wrong.
        problem: String,
    },
    /// A top-level field is wrong.
    #[error("field '{field}': {problem}")]
    Field {
        /// Offending field.
        field: &'static str,
        /// What is wrong.
        problem: String,
    },
}

/// A target as written in the TOML.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum TargetToml {
    /// `"hold"`: the initial value.
    Word(String),
    /// A vector: position (Grab, Com), image point (Gaze).
    Vector(Vec<f64>),
    /// A placement or a derived target.
    Table(TargetTable),
}

/// The table form of a target.
#[derive(Debug, Clone, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct TargetTable {
    /// Absolute position (world; TwoFeet: in the left sole frame).
    pub position: Option<[f64; 3]>,
    /// Position relative to the initial one.
    pub offset: Option<[f64; 3]>,
    /// Absolute orientation, URDF roll-pitch-yaw.
    pub rpy: Option<[f64; 3]>,
    /// Absolute orientation, quaternion x y z w.
    pub quaternion: Option<[f64; 4]>,
    /// Orientation relative to the initial one (world axes), roll-pitch-yaw.
    pub rotate_rpy: Option<[f64; 3]>,
    /// This task's feature at the end of another scenario (path relative to this file).
    pub final_of: Option<String>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct EntryToml {
    task: String,
    gain: Option<f64>,
    target: Option<TargetToml>,
    point: Option<[f64; 3]>,
}

/// The TOML of a scenario or a sequence file: the [`ScenarioHeader`]'s fields,
/// then the body, a scenario's `[[stack]]` (`S`) or a sequence's
/// `[[phase]]` (`P`), the other reader's body being [`IgnoredAny`] (and
/// refused). One struct for both, so one list of the header's fields under
/// `deny_unknown_fields` (which serde's `flatten` does not combine with).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct MotionToml<S, P> {
    name: String,
    description: Option<String>,
    pool: Option<String>,
    robot: Option<String>,
    #[serde(default = "default_posture")]
    posture: String,
    /// Required in a sequence; [`DEFAULT_DURATION`] in a scenario.
    pub(super) duration: Option<f64>,
    #[serde(default = "default_dt")]
    pub(super) dt: f64,
    pub(super) stack: Option<S>,
    #[serde(rename = "phase")]
    pub(super) phases: Option<P>,
}

impl<S, P> MotionToml<S, P> {
    /// The header, with the duration the reader settled on.
    pub(super) fn header(&self, duration: f64) -> ScenarioHeader {
        ScenarioHeader {
            name: self.name.clone(),
            description: self.description.clone(),
            pool: self.pool.clone(),
            robot: self.robot.clone(),
            posture: self.posture.clone(),
            duration,
            dt: self.dt,
        }
    }

    /// The robot and pool paths.
    pub(super) fn paths(&self) -> (Option<String>, Option<String>) {
        (self.robot.clone(), self.pool.clone())
    }
}

type ScenarioToml = MotionToml<Vec<EntryToml>, IgnoredAny>;

/// A scenario's duration where the file gives none (s).
pub const DEFAULT_DURATION: f64 = 3.0;

fn default_posture() -> String {
    "half_sitting".into()
}
fn default_dt() -> f64 {
    0.005
}

/// What a stack entry drives its task to.
#[derive(Debug, Clone, PartialEq)]
pub enum Target {
    /// The feature at the start (a held task: `e = 0`, `ė* = 0`).
    Hold,
    /// A fixed feature value.
    Fixed(Feature),
    /// Linear part and/or orientation given (absolute or relative to the
    /// start), the rest held.
    Spec {
        /// Linear part, if given.
        linear: Option<LinearSpec>,
        /// Orientation, if given.
        rotation: Option<RotationSpec>,
    },
    /// This task's feature at the end of another scenario.
    FinalOf(String),
}

/// A linear target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LinearSpec {
    /// Absolute value.
    Absolute(Vector3<f64>),
    /// Added to the initial value.
    Offset(Vector3<f64>),
}

/// An orientation target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RotationSpec {
    /// Absolute orientation.
    Absolute(Matrix3<f64>),
    /// Pre-multiplies the initial orientation (world axes).
    Relative(Matrix3<f64>),
}

/// One entry of the stack.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// Task index in the pool.
    pub task: usize,
    /// Task name.
    pub name: String,
    /// Gain λ of the exponential behaviour.
    pub gain: f64,
    /// Target.
    pub target: Target,
    /// Gaze: the world point looked at.
    pub point: Option<Vector3<f64>>,
}

/// What a scenario or sequence file says besides its stack: its name, the
/// files it runs on, where it starts and its timing.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioHeader {
    /// Name (`"2a"`, `"seq_reach_release"`).
    pub name: String,
    /// Free text.
    pub description: Option<String>,
    /// Pool path, if not the shipped one.
    pub pool: Option<String>,
    /// Robot TOML path, if not the shipped one.
    pub robot: Option<String>,
    /// Posture name of the start.
    pub posture: String,
    /// Duration (s).
    pub duration: f64,
    /// Control period (s).
    pub dt: f64,
}

/// A parsed scenario, resolved against a pool.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Name, files, start and timing.
    pub header: ScenarioHeader,
    /// The stack in priority order, highest first.
    pub stack: Vec<Entry>,
}

/// Default gain where an entry names none.
pub const DEFAULT_GAIN: f64 = 2.0;

/// Checks a duration and control period: each in its range, the period
/// dividing the duration into a whole number of steps (within 1e-6 of a
/// step), their number in [`limits::STEPS`]. The number of steps, or the
/// field at fault and why.
pub fn check_timing(duration: f64, dt: f64) -> Result<usize, (&'static str, String)> {
    limits::DT.check(dt).map_err(|e| ("dt", e.to_string()))?;
    limits::DURATION
        .check(duration)
        .map_err(|e| ("duration", e.to_string()))?;
    let ratio = duration / dt;
    let steps = ratio.round();
    if (ratio - steps).abs() > 1e-6 {
        return Err((
            "dt",
            format!(
                "{} s does not divide the duration {} s into whole steps ({ratio:.3} steps): the last sample would not be at the end",
                limits::num(dt),
                limits::num(duration)
            ),
        ));
    }
    limits::STEPS.check(steps as u64).map_err(|e| {
        (
            "dt",
            format!(
                "{} s over {} s: {e}",
                limits::num(dt),
                limits::num(duration)
            ),
        )
    })?;
    Ok(steps as usize)
}

/// Checks a gain λ: in [`limits::GAIN`], and `λ·dt` at most
/// [`limits::GAIN_DT`] (the exponential needs at least two samples per time
/// constant, or the discrete law overshoots).
pub fn check_gain(gain: f64, dt: f64) -> Result<(), String> {
    limits::GAIN.check(gain).map_err(|e| e.to_string())?;
    if gain * dt > limits::GAIN_DT {
        return Err(format!(
            "gain {} 1/s with dt {} s: gain × dt = {} exceeds {} (fewer than two samples per time constant; lower the gain or dt)",
            limits::num(gain),
            limits::num(dt),
            limits::num(gain * dt),
            limits::GAIN_DT
        ));
    }
    Ok(())
}

/// `v`'s elements checked against `limit`; the problem names the element
/// (1-based) and, if given, the sub-field.
fn check_vector(limit: &Limit, field: &str, v: &[f64]) -> Result<(), String> {
    limit.check_all(v).map_err(|(i, e)| {
        if field.is_empty() {
            format!("element {}: {e}", i + 1)
        } else {
            format!("{field}, element {}: {e}", i + 1)
        }
    })
}

impl Scenario {
    /// Sets another duration and/or control period (`revctl simulate
    /// --duration`, `--dt`) and checks the timing and every gain again.
    pub fn set_timing(
        &mut self,
        duration: Option<f64>,
        dt: Option<f64>,
    ) -> Result<(), ScenarioError> {
        let (duration, dt) = (
            duration.unwrap_or(self.header.duration),
            dt.unwrap_or(self.header.dt),
        );
        check_timing(duration, dt)
            .map_err(|(field, problem)| ScenarioError::Field { field, problem })?;
        for (k, e) in self.stack.iter().enumerate() {
            check_gain(e.gain, dt).map_err(|problem| ScenarioError::Entry {
                index: k + 1,
                task: e.name.clone(),
                field: "gain",
                problem,
            })?;
        }
        self.header.duration = duration;
        self.header.dt = dt;
        Ok(())
    }

    /// Parses the pool and robot paths only (to know what to load first).
    pub fn paths(text: &str) -> Result<(Option<String>, Option<String>), ScenarioError> {
        let raw: ScenarioToml = toml::from_str(text)
            .map_err(|e| ScenarioError::Toml(crate::text::one_line(&e.to_string())))?;
        Ok(raw.paths())
    }

    /// Parses a scenario and checks it against the pool.
    pub fn from_toml(text: &str, pool: &Pool) -> Result<Scenario, ScenarioError> {
        let raw: ScenarioToml = toml::from_str(text)
            .map_err(|e| ScenarioError::Toml(crate::text::one_line(&e.to_string())))?;
        if raw.phases.is_some() {
            return Err(ScenarioError::Field {
                field: "phase",
                problem: "a scenario has a [[stack]]; [[phase]]s make a sequence".into(),
            });
        }
        let entries = raw
            .stack
            .as_deref()
            .ok_or_else(|| ScenarioError::Toml("missing field `stack`".into()))?;
        let duration = raw.duration.unwrap_or(DEFAULT_DURATION);
        check_timing(duration, raw.dt)
            .map_err(|(field, problem)| ScenarioError::Field { field, problem })?;
        if entries.is_empty() {
            return Err(ScenarioError::Field {
                field: "stack",
                problem: "the stack is empty".into(),
            });
        }
        let mut stack = Vec::new();
        for (k, e) in entries.iter().enumerate() {
            let err = |field: &'static str, problem: String| ScenarioError::Entry {
                index: k + 1,
                task: e.task.clone(),
                field,
                problem,
            };
            let task = pool.index(&e.task).ok_or_else(|| {
                err(
                    "task",
                    format!(
                        "no task '{}' in pool '{}' (known: {})",
                        e.task,
                        pool.name,
                        pool.tasks
                            .iter()
                            .map(|t| t.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                )
            })?;
            if stack.iter().any(|s: &Entry| s.task == task) {
                return Err(err("task", "task appears twice in the stack".into()));
            }
            let t = &pool.tasks[task];
            let gain = e.gain.unwrap_or(DEFAULT_GAIN);
            check_gain(gain, raw.dt).map_err(|problem| err("gain", problem))?;
            let lin = match t.kind {
                TaskKind::Com
                | TaskKind::Grab
                | TaskKind::Screw
                | TaskKind::Head
                | TaskKind::TwoFeet => 3,
                TaskKind::Gaze => 2,
                TaskKind::Chest | TaskKind::Contact => 0,
            };
            let has_rot = matches!(
                t.kind,
                TaskKind::Screw | TaskKind::Head | TaskKind::Chest | TaskKind::TwoFeet
            );
            let target = match &e.target {
                None => {
                    if t.kind == TaskKind::Gaze {
                        Target::Spec {
                            linear: Some(LinearSpec::Absolute(Vector3::zeros())),
                            rotation: None,
                        }
                    } else {
                        Target::Hold
                    }
                }
                Some(TargetToml::Word(w)) if w == "hold" => Target::Hold,
                Some(TargetToml::Word(w)) => {
                    return Err(err(
                        "target",
                        format!("'{w}' is not a target (a vector, a table, or \"hold\")"),
                    ))
                }
                Some(TargetToml::Vector(v)) => {
                    if lin == 0 || v.len() != lin {
                        return Err(err(
                            "target",
                            format!(
                                "task kind '{}' takes a {}-vector target, got {} values",
                                t.kind,
                                lin,
                                v.len()
                            ),
                        ));
                    }
                    let limit = if lin == 2 {
                        limits::IMAGE
                    } else {
                        limits::POSITION
                    };
                    check_vector(&limit, "", v).map_err(|p| err("target", p))?;
                    let mut l = Vector3::zeros();
                    l.as_mut_slice()[..lin].copy_from_slice(v);
                    Target::Spec {
                        linear: Some(LinearSpec::Absolute(l)),
                        rotation: None,
                    }
                }
                Some(TargetToml::Table(tab)) => {
                    if let Some(f) = &tab.final_of {
                        if *tab
                            != (TargetTable {
                                final_of: Some(f.clone()),
                                ..Default::default()
                            })
                        {
                            return Err(err("target", "final_of takes no other field".into()));
                        }
                        Target::FinalOf(f.clone())
                    } else {
                        let fields: [(&str, Option<&[f64]>, Limit); 5] = [
                            (
                                "position",
                                tab.position.as_ref().map(|x| &x[..]),
                                limits::POSITION,
                            ),
                            (
                                "offset",
                                tab.offset.as_ref().map(|x| &x[..]),
                                limits::POSITION,
                            ),
                            ("rpy", tab.rpy.as_ref().map(|x| &x[..]), limits::ANGLE),
                            (
                                "rotate_rpy",
                                tab.rotate_rpy.as_ref().map(|x| &x[..]),
                                limits::ANGLE,
                            ),
                            (
                                "quaternion",
                                tab.quaternion.as_ref().map(|x| &x[..]),
                                limits::QUATERNION,
                            ),
                        ];
                        for (name, v, limit) in fields {
                            if let Some(v) = v {
                                check_vector(&limit, name, v).map_err(|p| err("target", p))?;
                            }
                        }
                        let linear = match (tab.position, tab.offset) {
                            (Some(_), Some(_)) => {
                                return Err(err(
                                    "target",
                                    "give position or offset, not both".into(),
                                ))
                            }
                            (Some(p), None) => Some(LinearSpec::Absolute(Vector3::from(p))),
                            (None, Some(o)) => Some(LinearSpec::Offset(Vector3::from(o))),
                            (None, None) => None,
                        };
                        let rotation = match (tab.rpy, tab.quaternion, tab.rotate_rpy) {
                            (Some(r), None, None) => Some(RotationSpec::Absolute(rpy_to_matrix(r))),
                            (None, Some(q), None) => {
                                let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
                                if (n - 1.0).abs() > 1e-6 {
                                    return Err(err(
                                        "target",
                                        format!("quaternion norm {n} is not 1"),
                                    ));
                                }
                                Some(RotationSpec::Absolute(quaternion_to_matrix(
                                    q[0] / n,
                                    q[1] / n,
                                    q[2] / n,
                                    q[3] / n,
                                )))
                            }
                            (None, None, Some(r)) => Some(RotationSpec::Relative(rpy_to_matrix(r))),
                            (None, None, None) => None,
                            _ => {
                                return Err(err(
                                    "target",
                                    "give one of rpy, quaternion, rotate_rpy".into(),
                                ))
                            }
                        };
                        if rotation.is_some() && !has_rot {
                            return Err(err(
                                "target",
                                format!("task kind '{}' has no orientation", t.kind),
                            ));
                        }
                        if linear.is_some() && lin != 3 {
                            return Err(err(
                                "target",
                                format!("task kind '{}' has no position", t.kind),
                            ));
                        }
                        if linear.is_none() && rotation.is_none() {
                            return Err(err("target", "missing target: give position, offset, rpy, quaternion, rotate_rpy or final_of".into()));
                        }
                        Target::Spec { linear, rotation }
                    }
                }
            };
            if let Some(p) = &e.point {
                check_vector(&limits::POSITION, "", p).map_err(|p| err("point", p))?;
            }
            let point = match (t.kind, e.point) {
                (TaskKind::Gaze, Some(p)) => Some(Vector3::from(p)),
                (TaskKind::Gaze, None) => {
                    if t.point_known {
                        None
                    } else {
                        return Err(err("point", "missing: a gaze entry needs the world point looked at (the pool gives none)".into()));
                    }
                }
                (_, Some(_)) => {
                    return Err(err(
                        "point",
                        format!("task kind '{}' takes no point", t.kind),
                    ))
                }
                (_, None) => None,
            };
            stack.push(Entry {
                task,
                name: e.task.clone(),
                gain,
                target,
                point,
            });
        }
        Ok(Scenario {
            header: raw.header(duration),
            stack,
        })
    }
}
