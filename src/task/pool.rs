//! The task pool (`config/pools/*.toml`): every task the recogniser may
//! select, with its kind, frames and behaviour model; the contacts; scene
//! points for Gaze.

use std::collections::BTreeMap;

use nalgebra::Vector3;
use serde::Deserialize;

use super::{
    BehaviourKind, Chest, Com, Contact, Gaze, Grab, Head, Screw, TaskFunction, TaskKind, TwoFeet,
};
use crate::model::{FrameId, Model};

/// The shipped humanoid pool, embedded.
pub const HUMANOID_POOL: &str = include_str!("../../config/pools/humanoid.toml");

/// A pool file that cannot be used, naming the task and field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PoolError {
    /// Not TOML, or not the schema.
    #[error("{0}")]
    Toml(String),
    /// A scene point is not a position.
    #[error("[scene] point '{point}', coordinate {coordinate}: {error}")]
    Scene {
        /// The point's name.
        point: String,
        /// Which coordinate (1-based: x, y, z).
        coordinate: usize,
        /// The value and the range.
        error: crate::limits::OutOfRange,
    },
    /// The pool has no task.
    #[error("the pool has no [[task]]: the recogniser needs at least one task to select")]
    NoTask,
    /// A task entry is wrong.
    #[error("task '{task}', field '{field}': {problem}")]
    Task {
        /// Task name.
        task: String,
        /// Offending field.
        field: &'static str,
        /// What is wrong.
        problem: String,
    },
    /// No contact of that name.
    #[error("no contact '{contact}' in pool '{pool}' (known: {known})")]
    UnknownContact {
        /// The name asked for.
        contact: String,
        /// Pool name.
        pool: String,
        /// The pool's contacts, comma-separated.
        known: String,
    },
}

#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
enum PointToml {
    Named(String),
    At([f64; 3]),
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct TaskToml {
    name: String,
    kind: String,
    frame: Option<String>,
    frames: Option<Vec<String>>,
    point: Option<PointToml>,
    dim: Option<usize>,
    #[serde(default = "default_behaviour")]
    behaviour: BehaviourKind,
    description: Option<String>,
}

fn default_behaviour() -> BehaviourKind {
    BehaviourKind::Exponential
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ContactToml {
    name: String,
    frame: String,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct PoolToml {
    name: Option<String>,
    #[serde(default, rename = "contact")]
    contacts: Vec<ContactToml>,
    #[serde(default, rename = "task")]
    tasks: Vec<TaskToml>,
    #[serde(default)]
    scene: BTreeMap<String, [f64; 3]>,
}

/// One task of the pool.
#[derive(Debug)]
pub struct Task {
    /// Unique name (`"right_grab"`).
    pub name: String,
    /// What it computes.
    pub kind: TaskKind,
    /// Task-space dimension.
    pub dim: usize,
    /// The task function.
    pub function: Box<dyn TaskFunction>,
    /// Behaviour model its controller follows.
    pub behaviour: BehaviourKind,
    /// For Gaze: whether the scene point came from the pool (else it is to be estimated).
    pub point_known: bool,
    /// Names of the pool tasks this one contains (Screw ⊃ Grab of the same
    /// frame, Head ⊃ Gaze from a camera on the head).
    pub contains: Vec<String>,
    /// Free text from the pool.
    pub description: Option<String>,
    frames: Vec<FrameId>,
}

impl Task {
    /// The frames the task reads.
    pub fn frames(&self) -> &[FrameId] {
        &self.frames
    }
}

/// A contact: a frame fixed to the ground.
#[derive(Debug, Clone)]
pub struct ContactSpec {
    /// Name.
    pub name: String,
    /// The contact function.
    pub contact: Contact,
}

/// The task pool, resolved against a robot model.
#[derive(Debug)]
pub struct Pool {
    /// Pool name.
    pub name: String,
    /// Tasks, in file order.
    pub tasks: Vec<Task>,
    /// Contacts (the first one resolves the free-flyer).
    pub contacts: Vec<ContactSpec>,
    /// Named scene points.
    pub scene: BTreeMap<String, Vector3<f64>>,
}

impl Pool {
    /// The Gaze tasks whose scene point the pool does not give (to be
    /// estimated), pool indices.
    pub fn gazes_without_point(&self) -> Vec<usize> {
        (0..self.tasks.len())
            .filter(|&i| self.tasks[i].kind == TaskKind::Gaze && !self.tasks[i].point_known)
            .collect()
    }

    /// Sets the scene point Gaze task `task` looks at (an estimate, for a
    /// Gaze whose pool gives none); `false` if `task` is no Gaze.
    pub fn set_gaze_point(&mut self, task: usize, point: &Vector3<f64>) -> bool {
        self.tasks
            .get_mut(task)
            .is_some_and(|t| t.function.set_point(point))
    }

    /// The shipped humanoid pool on the given (humanoid) model.
    pub fn humanoid(model: &Model) -> Result<Pool, PoolError> {
        Pool::from_toml(HUMANOID_POOL, model)
    }

    /// Makes the contact `name` the first one, the one that resolves the
    /// free-flyer (the others keep their order).
    pub fn use_contact(&mut self, name: &str) -> Result<(), PoolError> {
        let i = self
            .contacts
            .iter()
            .position(|c| c.name == name)
            .ok_or_else(|| PoolError::UnknownContact {
                contact: name.to_owned(),
                pool: self.name.clone(),
                known: self
                    .contacts
                    .iter()
                    .map(|c| c.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })?;
        let c = self.contacts.remove(i);
        self.contacts.insert(0, c);
        Ok(())
    }

    /// `Ok` if every one of `names` is a task of the pool, else the error
    /// `unknown(task, pool, known)` for the first that is not: that name,
    /// the pool's name and its tasks' names (comma-separated).
    pub fn check_tasks<E>(
        &self,
        names: &[String],
        unknown: impl FnOnce(String, String, String) -> E,
    ) -> Result<(), E> {
        match names.iter().find(|t| self.index(t).is_none()) {
            None => Ok(()),
            Some(task) => Err(unknown(
                task.clone(),
                self.name.clone(),
                self.tasks
                    .iter()
                    .map(|t| t.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            )),
        }
    }

    /// The names of the tasks at `indices` (an active set), in name order:
    /// a set to compare with another whatever their priority orders.
    pub fn sorted_names(&self, indices: &[usize]) -> Vec<String> {
        let mut names: Vec<String> = indices
            .iter()
            .map(|&i| self.tasks[i].name.clone())
            .collect();
        names.sort();
        names
    }

    /// Index of a task by name.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.tasks.iter().position(|t| t.name == name)
    }

    /// A task by name.
    pub fn task(&self, name: &str) -> Option<&Task> {
        self.tasks.iter().find(|t| t.name == name)
    }

    /// Parses a pool and checks every frame against the model.
    pub fn from_toml(text: &str, model: &Model) -> Result<Pool, PoolError> {
        let raw: PoolToml = toml::from_str(text)
            .map_err(|e| PoolError::Toml(crate::text::one_line(&e.to_string())))?;
        for (point, v) in &raw.scene {
            crate::limits::POSITION
                .check_all(v)
                .map_err(|(i, error)| PoolError::Scene {
                    point: point.clone(),
                    coordinate: i + 1,
                    error,
                })?;
        }
        let scene: BTreeMap<String, Vector3<f64>> = raw
            .scene
            .iter()
            .map(|(k, v)| (k.clone(), Vector3::from(*v)))
            .collect();
        let mut tasks: Vec<Task> = Vec::new();
        for t in &raw.tasks {
            let err = |field: &'static str, problem: String| PoolError::Task {
                task: t.name.clone(),
                field,
                problem,
            };
            if tasks.iter().any(|o| o.name == t.name) {
                return Err(err("name", "duplicate task name".into()));
            }
            let frame = |name: &str, field: &'static str| {
                model.frame_id(name).map_err(|_| {
                    err(
                        field,
                        format!("unknown frame '{name}' in robot '{}'", model.name),
                    )
                })
            };
            let one = |field: &'static str| -> Result<FrameId, PoolError> {
                let f = t
                    .frame
                    .as_deref()
                    .ok_or_else(|| err(field, format!("kind '{}' needs a frame", t.kind)))?;
                frame(f, field)
            };
            let mut point_known = true;
            let (function, dim, frames): (Box<dyn TaskFunction>, usize, Vec<FrameId>) =
                match TaskKind::from_pool_name(&t.kind) {
                    Some(TaskKind::Com) => (Box::new(Com), 3, vec![]),
                    Some(TaskKind::Grab) => {
                        let f = one("frame")?;
                        (Box::new(Grab { frame: f }), 3, vec![f])
                    }
                    Some(TaskKind::Screw) => {
                        let f = one("frame")?;
                        (Box::new(Screw { frame: f }), 6, vec![f])
                    }
                    Some(TaskKind::Head) => {
                        let f = one("frame")?;
                        (Box::new(Head { frame: f }), 6, vec![f])
                    }
                    Some(TaskKind::Chest) => {
                        let f = one("frame")?;
                        (Box::new(Chest { frame: f }), 3, vec![f])
                    }
                    Some(TaskKind::TwoFeet) => {
                        let fs = t.frames.as_ref().filter(|f| f.len() == 2).ok_or_else(|| {
                            err(
                                "frames",
                                "two_feet needs frames = [left sole, right sole]".into(),
                            )
                        })?;
                        let (l, r) = (frame(&fs[0], "frames")?, frame(&fs[1], "frames")?);
                        if model.frame(l).joint == model.frame(r).joint {
                            let what = if fs[0] == fs[1] {
                                format!("'{}' is given twice", fs[0])
                            } else {
                                format!("'{}' and '{}' move with the same joint", fs[0], fs[1])
                            };
                            return Err(err(
                            "frames",
                            format!("two_feet needs two soles that move apart: {what}, so their relative placement is constant"),
                        ));
                        }
                        (Box::new(TwoFeet { left: l, right: r }), 6, vec![l, r])
                    }
                    Some(TaskKind::Gaze) => {
                        let f = one("frame")?;
                        let point = match &t.point {
                            None => {
                                point_known = false;
                                Vector3::new(1.0, 0.0, 1.0)
                            }
                            Some(PointToml::At(p)) => {
                                crate::limits::POSITION.check_all(p).map_err(|(i, e)| {
                                    err("point", format!("coordinate {}: {e}", i + 1))
                                })?;
                                Vector3::from(*p)
                            }
                            Some(PointToml::Named(n)) => *scene.get(n).ok_or_else(|| {
                                err("point", format!("no scene point '{n}' in [scene]"))
                            })?,
                        };
                        (Box::new(Gaze { camera: f, point }), 2, vec![f])
                    }
                    Some(TaskKind::Contact) | None => {
                        let known: Vec<&str> =
                            TaskKind::IN_POOLS.iter().map(|k| k.as_str()).collect();
                        return Err(err(
                            "kind",
                            format!(
                                "unknown task kind '{}' (known: {})",
                                t.kind,
                                known.join(", ")
                            ),
                        ));
                    }
                };
            if let Some(d) = t.dim {
                if d != dim {
                    return Err(err(
                        "dim",
                        format!("kind '{}' has dimension {dim}, not {d}", t.kind),
                    ));
                }
            }
            tasks.push(Task {
                name: t.name.clone(),
                kind: function.kind(),
                dim,
                function,
                behaviour: t.behaviour,
                point_known,
                contains: Vec::new(),
                description: t.description.clone(),
                frames,
            });
        }
        // Sub-tasks: Screw ⊃ Grab on the same frame; Head ⊃ Gaze whose camera
        // moves with the head.
        for i in 0..tasks.len() {
            let mut contains = Vec::new();
            for j in 0..tasks.len() {
                let (a, b) = (&tasks[i], &tasks[j]);
                let same_joint =
                    |x: FrameId, y: FrameId| model.frame(x).joint == model.frame(y).joint;
                let sub = match (a.kind, b.kind) {
                    (TaskKind::Screw, TaskKind::Grab) => a.frames[0] == b.frames[0],
                    (TaskKind::Head, TaskKind::Gaze) => same_joint(a.frames[0], b.frames[0]),
                    _ => false,
                };
                if sub {
                    contains.push(b.name.clone());
                }
            }
            tasks[i].contains = contains;
        }
        let mut contacts = Vec::new();
        for c in &raw.contacts {
            let f = model.frame_id(&c.frame).map_err(|_| PoolError::Task {
                task: c.name.clone(),
                field: "frame",
                problem: format!(
                    "unknown contact frame '{}' in robot '{}'",
                    c.frame, model.name
                ),
            })?;
            contacts.push(ContactSpec {
                name: c.name.clone(),
                contact: Contact { frame: f },
            });
        }
        if model.has_free_flyer() && contacts.is_empty() {
            return Err(PoolError::Toml(
                "the robot has a free-flyer: the pool needs a [[contact]] to resolve it".into(),
            ));
        }
        if tasks.is_empty() {
            return Err(PoolError::NoTask);
        }
        Ok(Pool {
            name: raw.name.unwrap_or_else(|| "pool".into()),
            tasks,
            contacts,
            scene,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_tasks_names_the_first_unknown_task_the_pool_and_its_tasks() {
        let pool = Pool::humanoid(&crate::robot::Robot::hrp2().model).unwrap();
        let names = |v: &[&str]| v.iter().map(|s| (*s).to_owned()).collect::<Vec<_>>();
        let known = |task, pool, known| (task, pool, known);
        assert_eq!(pool.check_tasks(&names(&["com", "twofeet"]), known), Ok(()));
        assert_eq!(pool.check_tasks(&[], known), Ok(()));
        let (task, name, list) = pool
            .check_tasks(&names(&["com", "wave", "fly"]), known)
            .unwrap_err();
        assert_eq!(task, "wave");
        assert_eq!(name, pool.name);
        let all: Vec<&str> = pool.tasks.iter().map(|t| t.name.as_str()).collect();
        assert_eq!(list, all.join(", "));
    }

    #[test]
    fn sorted_names_give_an_active_set_in_name_order() {
        let pool = Pool::humanoid(&crate::robot::Robot::hrp2().model).unwrap();
        let (a, b) = (pool.index("twofeet").unwrap(), pool.index("com").unwrap());
        assert_eq!(pool.sorted_names(&[a, b]), ["com", "twofeet"]);
        assert_eq!(pool.sorted_names(&[b, a]), ["com", "twofeet"]);
        assert!(pool.sorted_names(&[]).is_empty());
    }
}
