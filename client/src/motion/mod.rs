//! Where `revctl replay` takes its motion from: a source of named joint
//! coordinates over time. One source today, the CSV recording format
//! (`recording.rs`); a ROS 2 bag (MCAP, `sensor_msgs/msg/JointState`) is
//! meant to be the second: implement [`MotionSource`] for it in a file of
//! its own and add its extension to [`open`]. The replay matches the
//! source's coordinates to the daemon's layout by name ([`Mapping`]).

mod recording;

use std::path::Path;

use anyhow::Result;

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
}

/// Opens a motion file by its extension: `.mcap` is refused for now,
/// anything else is read as a recording (CSV).
pub fn open(path: &Path) -> Result<Box<dyn MotionSource>> {
    match path.extension().and_then(|e| e.to_str()) {
        Some("mcap") => anyhow::bail!(
            "file {}: ROS 2 bags (MCAP) are not a replay source yet; convert to the recording format (CSV)",
            path.display()
        ),
        _ => Ok(Box::new(recording::Recorded::open(path)?)),
    }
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
