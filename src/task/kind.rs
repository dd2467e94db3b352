//! The kinds of task, as a pool file names them (`kind = "grab"`).

use std::fmt;

/// What a task function computes (one file each in `task/`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum TaskKind {
    /// Centre of mass position (`com.rs`).
    Com,
    /// A camera looking at a point (`gaze.rs`).
    Gaze,
    /// The right sole's placement relative to the left (`two_feet.rs`).
    TwoFeet,
    /// A hand's position (`grab.rs`).
    Grab,
    /// A hand's placement (`screw.rs`).
    Screw,
    /// The head's placement (`head.rs`).
    Head,
    /// The chest's orientation (`chest.rs`).
    Chest,
    /// A sole kept on the ground (`contact.rs`): resolves the free-flyer,
    /// never selected.
    Contact,
}

impl TaskKind {
    /// The kinds a pool's `[[task]]` may name, in the order the error
    /// message lists them.
    pub const IN_POOLS: [TaskKind; 7] = [
        TaskKind::Com,
        TaskKind::Gaze,
        TaskKind::TwoFeet,
        TaskKind::Grab,
        TaskKind::Screw,
        TaskKind::Head,
        TaskKind::Chest,
    ];

    /// The name in pool files, descriptions and reports (`"two_feet"`).
    pub fn as_str(self) -> &'static str {
        match self {
            TaskKind::Com => "com",
            TaskKind::Gaze => "gaze",
            TaskKind::TwoFeet => "two_feet",
            TaskKind::Grab => "grab",
            TaskKind::Screw => "screw",
            TaskKind::Head => "head",
            TaskKind::Chest => "chest",
            TaskKind::Contact => "contact",
        }
    }

    /// The kind a pool's `[[task]]` names, if it is one of [`Self::IN_POOLS`].
    pub fn from_pool_name(name: &str) -> Option<TaskKind> {
        TaskKind::IN_POOLS.into_iter().find(|k| k.as_str() == name)
    }
}

impl fmt::Display for TaskKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_contact_is_not_a_pool_kind() {
        for k in TaskKind::IN_POOLS {
            assert_eq!(TaskKind::from_pool_name(k.as_str()), Some(k));
            assert_eq!(k.to_string(), k.as_str());
        }
        assert_eq!(TaskKind::from_pool_name("contact"), None);
        assert_eq!(TaskKind::from_pool_name("Gaze"), None);
    }
}
