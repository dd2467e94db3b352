//! The daemon's self-description on the wire: the robot's name and
//! coordinate names (the order a controller must send), the task pool's
//! name, task names and kinds, and both hashes. Clients ask for it with a
//! [`DescriptionRequest`] on the description service (request-response,
//! `services.description` of `daemon.toml`) and name the indices of a
//! [`crate::msg::Hypothesis`] from it; a hypothesis whose `pool_hash` is not
//! the description's means the daemon changed, and the client asks again.
//!
//! Fixed-size `#[repr(C)]` like the rest of the wire format (the same layout
//! as `revctl_Description` in `daemon/include/revctl_msg.h`): names are
//! UTF-8, NUL-padded, at most [`NAME_LEN`]` - 1` bytes.

#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;

use crate::model::Model;
use crate::msg::{fnv1a64, layout_hash, pool_hash, MAX_NQ};
use crate::task::Pool;

/// Bytes of a name field (a name has at most `NAME_LEN - 1`).
pub const NAME_LEN: usize = 64;
/// Bytes of a task kind field.
pub const KIND_LEN: usize = 16;
/// Tasks a description carries: the pool's size limit for the daemon.
pub const MAX_TASKS: usize = 64;
/// [`DescriptionRequest::kind`]: ask for the description.
pub const REQUEST_DESCRIPTION: u32 = 0;
/// [`Description::flags`]: the model has a free-flyer (the first 7 coordinates).
pub const DESCRIPTION_FREE_FLYER: u32 = 1;

/// A request to the daemon's description service.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("revctl::DescriptionRequest"))]
#[repr(C)]
pub struct DescriptionRequest {
    /// [`REQUEST_DESCRIPTION`].
    pub kind: u32,
    /// Reserved, 0.
    pub reserved: u32,
}

/// What the daemon serves: its robot and its task pool, by name.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("revctl::Description"))]
#[repr(C)]
pub struct Description {
    /// [`layout_hash`] of the robot: FNV-1a 64 of `coordinates` joined by `'\n'`.
    pub layout_hash: u64,
    /// [`pool_hash`] of the pool: what `Hypothesis::active` indexes.
    pub pool_hash: u64,
    /// Valid entries of `coordinates` (the model's nq).
    pub nq: u32,
    /// The model's nv.
    pub nv: u32,
    /// Valid entries of `tasks`, `kinds`, `dims`.
    pub n_tasks: u32,
    /// [`DESCRIPTION_FREE_FLYER`].
    pub flags: u32,
    /// Robot name (URDF `<robot name>`).
    pub robot: [u8; NAME_LEN],
    /// Pool name.
    pub pool: [u8; NAME_LEN],
    /// The frame of the contact that holds the free-flyer (empty if none).
    pub contact: [u8; NAME_LEN],
    /// Coordinate names in model order: the order of `JointState::q`.
    pub coordinates: [[u8; NAME_LEN]; MAX_NQ],
    /// Task names in pool order: `Hypothesis::active` indexes them.
    pub tasks: [[u8; NAME_LEN]; MAX_TASKS],
    /// Task kinds (`com`, `gaze`, `two_feet`, `grab`, `screw`, `head`, `chest`).
    pub kinds: [[u8; KIND_LEN]; MAX_TASKS],
    /// Task-space dimensions.
    pub dims: [u32; MAX_TASKS],
}

/// A robot or pool that does not fit in a [`Description`] (nor, for nq,
/// in a `JointState`).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum DescriptionError {
    /// More coordinates than the wire carries.
    #[error("robot '{robot}' has nq {nq}, above the wire's capacity of {max} coordinates (JointState.q, MAX_NQ)")]
    TooManyCoordinates {
        /// Robot name.
        robot: String,
        /// Its nq.
        nq: usize,
        /// [`MAX_NQ`].
        max: usize,
    },
    /// More tasks than a description (and a hypothesis' u8 indices) carries.
    #[error("pool '{pool}' has {tasks} tasks, above the wire's capacity of {max}")]
    TooManyTasks {
        /// Pool name.
        pool: String,
        /// Its size.
        tasks: usize,
        /// [`MAX_TASKS`].
        max: usize,
    },
    /// A name too long for its field.
    #[error("{what} '{name}' is {len} bytes long, the wire carries at most {max}")]
    NameTooLong {
        /// What it names (`coordinate`, `task`, …).
        what: &'static str,
        /// The name.
        name: String,
        /// Its length in bytes.
        len: usize,
        /// The most a field holds.
        max: usize,
    },
}

fn put<const N: usize>(
    field: &mut [u8; N],
    what: &'static str,
    name: &str,
) -> Result<(), DescriptionError> {
    let b = name.as_bytes();
    if b.len() >= N {
        return Err(DescriptionError::NameTooLong {
            what,
            name: name.to_owned(),
            len: b.len(),
            max: N - 1,
        });
    }
    field[..b.len()].copy_from_slice(b);
    Ok(())
}

/// The layout a controller must send, as text (`revctld --print-layout`,
/// `revctl model --layout`): `#` comment lines naming the robot and the
/// layout hash, then one coordinate name per line, in `JointState::q` order.
pub fn layout_text(robot: &str, coordinates: &[String]) -> String {
    let mut s = format!(
        "# revctl layout of robot '{robot}': JointState.q holds these {} coordinates, in this order\n# layout_hash {:#018x}\n",
        coordinates.len(),
        fnv1a64(coordinates.join("\n").as_bytes())
    );
    for c in coordinates {
        s.push_str(c);
        s.push('\n');
    }
    s
}

/// The text of a NUL-padded field (invalid UTF-8 replaced).
pub fn field_text(bytes: &[u8]) -> String {
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).into_owned()
}

impl Description {
    /// An all-zero description.
    pub const ZERO: Description = Description {
        layout_hash: 0,
        pool_hash: 0,
        nq: 0,
        nv: 0,
        n_tasks: 0,
        flags: 0,
        robot: [0; NAME_LEN],
        pool: [0; NAME_LEN],
        contact: [0; NAME_LEN],
        coordinates: [[0; NAME_LEN]; MAX_NQ],
        tasks: [[0; NAME_LEN]; MAX_TASKS],
        kinds: [[0; KIND_LEN]; MAX_TASKS],
        dims: [0; MAX_TASKS],
    };

    /// The description of a robot and its pool, or why they do not fit on
    /// the wire.
    pub fn new(model: &Model, pool: &Pool) -> Result<Description, DescriptionError> {
        if model.nq > MAX_NQ {
            return Err(DescriptionError::TooManyCoordinates {
                robot: model.name.clone(),
                nq: model.nq,
                max: MAX_NQ,
            });
        }
        if pool.tasks.len() > MAX_TASKS {
            return Err(DescriptionError::TooManyTasks {
                pool: pool.name.clone(),
                tasks: pool.tasks.len(),
                max: MAX_TASKS,
            });
        }
        let mut d = Description {
            layout_hash: layout_hash(model),
            pool_hash: pool_hash(model, pool),
            nq: model.nq as u32,
            nv: model.nv as u32,
            n_tasks: pool.tasks.len() as u32,
            flags: if model.has_free_flyer() {
                DESCRIPTION_FREE_FLYER
            } else {
                0
            },
            ..Description::ZERO
        };
        put(&mut d.robot, "robot name", &model.name)?;
        put(&mut d.pool, "pool name", &pool.name)?;
        if let Some(c) = pool.contacts.first() {
            put(
                &mut d.contact,
                "contact frame",
                &model.frame(c.contact.frame).name,
            )?;
        }
        for (field, name) in d.coordinates.iter_mut().zip(&model.coordinate_names) {
            put(field, "coordinate", name)?;
        }
        for (k, t) in pool.tasks.iter().enumerate() {
            put(&mut d.tasks[k], "task", &t.name)?;
            put(&mut d.kinds[k], "task kind", t.kind.as_str())?;
            d.dims[k] = t.dim as u32;
        }
        Ok(d)
    }

    /// The robot's name.
    pub fn robot_name(&self) -> String {
        field_text(&self.robot)
    }

    /// The pool's name.
    pub fn pool_name(&self) -> String {
        field_text(&self.pool)
    }

    /// The contact frame holding the free-flyer (empty if none).
    pub fn contact_frame(&self) -> String {
        field_text(&self.contact)
    }

    /// The coordinate names, model order.
    pub fn coordinates(&self) -> Vec<String> {
        let n = (self.nq as usize).min(MAX_NQ);
        self.coordinates[..n]
            .iter()
            .map(|c| field_text(c))
            .collect()
    }

    /// The task names, pool order.
    pub fn task_names(&self) -> Vec<String> {
        let n = (self.n_tasks as usize).min(MAX_TASKS);
        self.tasks[..n].iter().map(|c| field_text(c)).collect()
    }

    /// The task kinds, pool order.
    pub fn task_kinds(&self) -> Vec<String> {
        let n = (self.n_tasks as usize).min(MAX_TASKS);
        self.kinds[..n].iter().map(|c| field_text(c)).collect()
    }

    /// The task dimensions, pool order.
    pub fn task_dims(&self) -> &[u32] {
        &self.dims[..(self.n_tasks as usize).min(MAX_TASKS)]
    }

    /// [`layout_text`] of the robot, with a comment line naming the pool's
    /// tasks by index (what `Hypothesis::active` holds).
    pub fn layout_text(&self) -> String {
        let tasks: Vec<String> = self
            .task_names()
            .iter()
            .zip(self.task_kinds())
            .enumerate()
            .map(|(i, (n, k))| format!("{i} {n} ({k})"))
            .collect();
        let text = layout_text(&self.robot_name(), &self.coordinates());
        let mut lines = text.lines();
        let mut s = String::new();
        for line in lines.by_ref().take(2) {
            s.push_str(line);
            s.push('\n');
        }
        s.push_str(&format!(
            "# pool '{}', pool_hash {:#018x}: {}\n",
            self.pool_name(),
            self.pool_hash,
            tasks.join(", ")
        ));
        for line in lines {
            s.push_str(line);
            s.push('\n');
        }
        s
    }

    /// Whether the coordinate names hash to `layout_hash` (a description
    /// received whole and consistent).
    pub fn is_consistent(&self) -> bool {
        self.nq as usize <= MAX_NQ
            && self.n_tasks as usize <= MAX_TASKS
            && fnv1a64(self.coordinates().join("\n").as_bytes()) == self.layout_hash
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::Robot;

    #[test]
    fn shipped_robot_round_trips() {
        let robot = Robot::hrp2();
        let pool = Pool::humanoid(&robot.model).unwrap();
        let d = Description::new(&robot.model, &pool).unwrap();
        assert_eq!(d.robot_name(), "hrp2");
        assert_eq!(d.pool_name(), "humanoid");
        assert_eq!(d.contact_frame(), "left_sole");
        assert_eq!(d.coordinates(), robot.model.coordinate_names);
        assert_eq!(d.task_names()[..3], ["com", "gaze", "twofeet"]);
        assert_eq!(d.task_kinds()[2], "two_feet");
        assert_eq!(d.task_dims()[2], 6);
        assert_eq!(d.layout_hash, layout_hash(&robot.model));
        assert_eq!(d.pool_hash, pool_hash(&robot.model, &pool));
        assert_eq!(d.flags, DESCRIPTION_FREE_FLYER);
        assert!(d.is_consistent());
        let mut cut = d;
        cut.coordinates[8][0] = b'X';
        assert!(!cut.is_consistent());
    }

    #[test]
    fn layout_text_lists_the_coordinates_after_the_hash() {
        let robot = Robot::hrp2();
        let pool = Pool::humanoid(&robot.model).unwrap();
        let d = Description::new(&robot.model, &pool).unwrap();
        let text = d.layout_text();
        let lines: Vec<&str> = text.lines().collect();
        assert!(
            lines[0].starts_with("# revctl layout of robot 'hrp2'"),
            "{text}"
        );
        assert_eq!(lines[1], format!("# layout_hash {:#018x}", d.layout_hash));
        assert!(
            lines[2].starts_with("# pool 'humanoid', pool_hash"),
            "{text}"
        );
        assert!(lines[2].contains("0 com (com), 1 gaze (gaze)"), "{text}");
        let names: Vec<&str> = lines
            .iter()
            .copied()
            .filter(|l| !l.starts_with('#'))
            .collect();
        assert_eq!(names, robot.model.coordinate_names);
    }

    #[test]
    fn a_name_too_long_is_refused() {
        let mut field = [0u8; 8];
        assert!(put(&mut field, "task", "1234567").is_ok());
        let e = put(&mut field, "task", "12345678").unwrap_err().to_string();
        assert!(e.contains("task '12345678' is 8 bytes long"), "{e}");
    }
}
