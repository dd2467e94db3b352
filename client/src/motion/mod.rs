//! Where `revctl replay` takes its motion from: a source of named joint
//! coordinates over time. Two sources: the CSV recording format
//! (`recording.rs`) and ROS 2 bags (MCAP, `sensor_msgs/msg/JointState`,
//! `bag.rs`), told apart by the extension ([`open`]). The replay matches the
//! source's coordinates to the daemon's layout by name ([`Mapping`]).
//!
//! [`load`] reads either whole for the batch commands (`analyze`): the
//! trajectory on the robot's coordinates and the reference stack.

mod bag;
mod recording;

use std::path::Path;

use anyhow::{Context, Result};
use revctl::recording::{Recording, Trajectory};
use revctl::robot::Robot;
use revctl::task::Pool;

pub use bag::{describe, report_json, BagInfo};

use crate::cli::BagArgs;

/// A recorded motion, read sample by sample.
pub trait MotionSource {
    /// What it is, for messages (`file 2a.csv`).
    fn origin(&self) -> &str;
    /// The names of the coordinates it carries, in the order of each
    /// sample's values (columns that are not coordinates may be among them;
    /// the mapping ignores what the daemon's layout does not name).
    fn coordinates(&self) -> &[String];
    /// The next sample: its time (s, increasing; any origin) and values;
    /// `None` after the last.
    fn next_sample(&mut self) -> Result<Option<(f64, &[f64])>>;
    /// Back to the first sample (`--loop`).
    fn rewind(&mut self) -> Result<()>;
    /// The layout hash of the robot model the values were computed with, if
    /// one was needed (a bag's free-flyer): the daemon's robot must be it.
    fn layout_hash(&self) -> Option<u64> {
        None
    }
    /// What reading it did, for a person (a bag's timing, free-flyer,
    /// ignored joints).
    fn notes(&self) -> &[String] {
        &[]
    }
}

/// Whether a motion file is a ROS 2 bag (its extension is `.mcap`).
pub fn is_bag(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
}

/// Refuses the bag flags for a file that is no bag.
fn check_bag_flags(path: &Path, args: &BagArgs) -> Result<()> {
    if !is_bag(path) && (args.topic.is_some() || args.base_topic.is_some()) {
        anyhow::bail!(
            "file {}: --topic and --base-topic apply to ROS 2 bags (.mcap) only",
            path.display()
        );
    }
    Ok(())
}

/// Opens a motion file by its extension: `.mcap` is a ROS 2 bag, read for
/// the coordinates of the robot that `robot` loads (called only for a bag:
/// the free-flyer may have to be placed), anything else a recording (CSV).
pub fn open(
    path: &Path,
    args: &BagArgs,
    robot: impl FnOnce() -> Result<(Robot, Pool)>,
) -> Result<Box<dyn MotionSource>> {
    check_bag_flags(path, args)?;
    if is_bag(path) {
        let (robot, pool) = robot()?;
        Ok(Box::new(bag::Bagged::open(path, args, &robot, &pool)?))
    } else {
        Ok(Box::new(recording::Recorded::open(path)?))
    }
}

/// A motion file read whole for the batch commands.
pub struct Loaded {
    /// The trajectory on the robot's coordinates (uniform period).
    pub trajectory: Trajectory,
    /// The reference stack (a recording's `# stack:`, a bag's metadata).
    pub reference: Option<Vec<String>>,
    /// For a bag: what reading it did.
    pub bag: Option<BagInfo>,
    /// For a recording: the file as parsed (its metadata, and the line of
    /// each sample).
    pub recording: Option<Recording>,
}

/// Reads a motion file (by its extension, as [`open`]) as a trajectory of
/// `robot` with the reference stack checked against `pool`.
pub fn load(path: &Path, args: &BagArgs, robot: &Robot, pool: &Pool) -> Result<Loaded> {
    check_bag_flags(path, args)?;
    if is_bag(path) {
        let (trajectory, reference, info) = bag::load(path, args, robot, pool)?;
        return Ok(Loaded {
            trajectory,
            reference,
            bag: Some(info),
            recording: None,
        });
    }
    let file = format!("file {}", path.display());
    let text = revctl::load::read_text(path)?;
    let rec = Recording::parse(&text).with_context(|| file.clone())?;
    let trajectory = rec.trajectory(&robot.model).with_context(|| file.clone())?;
    let reference = rec.reference(pool).with_context(|| file.clone())?;
    Ok(Loaded {
        trajectory,
        reference,
        bag: None,
        recording: Some(rec),
    })
}

/// Which source value fills each coordinate of the daemon's layout.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mapping {
    /// For each layout coordinate, its index among the source's values.
    pub columns: Vec<usize>,
    /// Source coordinates the layout does not name (ignored).
    pub ignored: Vec<String>,
}

impl Mapping {
    /// Matches by name; `Err` lists the layout's coordinates the source lacks.
    pub fn new(layout: &[String], source: &[String]) -> std::result::Result<Mapping, Vec<String>> {
        let mut missing = Vec::new();
        let mut columns = Vec::with_capacity(layout.len());
        for name in layout {
            match source.iter().position(|s| s == name) {
                Some(i) => columns.push(i),
                None => missing.push(name.clone()),
            }
        }
        if !missing.is_empty() {
            return Err(missing);
        }
        let ignored = source
            .iter()
            .filter(|s| !layout.contains(s))
            .cloned()
            .collect();
        Ok(Mapping { columns, ignored })
    }

    /// The layout's configuration from a source sample.
    pub fn apply(&self, values: &[f64], out: &mut Vec<f64>) {
        out.clear();
        out.extend(self.columns.iter().map(|&c| values[c]));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(s: &[&str]) -> Vec<String> {
        s.iter().map(|x| x.to_string()).collect()
    }

    #[test]
    fn matches_by_name_whatever_the_order() {
        let m = Mapping::new(&names(&["a", "b", "c"]), &names(&["c", "x", "a", "b"])).unwrap();
        assert_eq!(m.columns, [2, 3, 0]);
        assert_eq!(m.ignored, ["x"]);
        let mut q = Vec::new();
        m.apply(&[3.0, 9.0, 1.0, 2.0], &mut q);
        assert_eq!(q, [1.0, 2.0, 3.0]);
    }

    #[test]
    fn lists_every_missing_coordinate() {
        let e = Mapping::new(&names(&["a", "b", "c"]), &names(&["b"])).unwrap_err();
        assert_eq!(e, ["a", "c"]);
    }
}
