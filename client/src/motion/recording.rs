//! The recording format (CSV, `src/recording.rs`) as a motion source: its
//! columns after `t` are the coordinates (velocity columns `v.JOINT` come
//! along and are ignored by the mapping).

use std::path::Path;

use anyhow::{Context, Result};
use revctl::recording::Recording;

use super::MotionSource;

/// A recording read whole.
pub struct Recorded {
    origin: String,
    coordinates: Vec<String>,
    rows: Vec<Vec<f64>>,
    next: usize,
}

impl Recorded {
    /// Reads and parses a recording.
    pub fn open(path: &Path) -> Result<Recorded> {
        let origin = format!("file {}", path.display());
        let text = revctl::load::read_text(path)?;
        let rec = Recording::parse(&text).with_context(|| origin.clone())?;
        anyhow::ensure!(!rec.rows.is_empty(), "{origin}: no samples");
        Ok(Recorded {
            origin,
            coordinates: rec.columns[1..].to_vec(),
            rows: rec.rows,
            next: 0,
        })
    }
}

impl MotionSource for Recorded {
    fn origin(&self) -> &str {
        &self.origin
    }

    fn coordinates(&self) -> &[String] {
        &self.coordinates
    }

    fn next_sample(&mut self) -> Result<Option<(f64, &[f64])>> {
        let Some(row) = self.rows.get(self.next) else {
            return Ok(None);
        };
        self.next += 1;
        Ok(Some((row[0], &row[1..])))
    }

    fn rewind(&mut self) -> Result<()> {
        self.next = 0;
        Ok(())
    }
}
