//! The recording format (docs/formats.md, "Recording format"): `#` comment lines
//! (`# key: value` metadata: robot, scenario, stack, scene points), then a
//! CSV header `t,` + coordinate names, one row per sample. Columns are
//! matched by name; optional velocity columns are named `v.JOINT`.

use std::fmt::Write as _;

use crate::bag::resample::{self, Timing};
use crate::limits::{self, OutOfRange};
use crate::model::{normalize, Model, ModelError, QUATERNION_NORM_TOLERANCE};

/// A recording that cannot be read, naming line and column.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RecordingError {
    /// No header line.
    #[error("no CSV header line (expected 't,' followed by coordinate names)")]
    NoHeader,
    /// A column the model needs is absent.
    #[error("line {line}: missing column '{column}' for the robot's coordinate")]
    MissingColumn {
        /// Header line number.
        line: usize,
        /// Column name.
        column: String,
    },
    /// A cell is not a number.
    #[error("line {line}, column {column} ('{name}'): '{cell}' is not a number")]
    NotNumber {
        /// Line number (1-based).
        line: usize,
        /// Column number (1-based).
        column: usize,
        /// Column name.
        name: String,
        /// The cell text.
        cell: String,
    },
    /// A row with the wrong number of cells.
    #[error("line {line}: {got} cells, the header has {expected}")]
    RowLength {
        /// Line number.
        line: usize,
        /// Cells in the header.
        expected: usize,
        /// Cells in the row.
        got: usize,
    },
    /// A number outside the range its column accepts (NaN, 1e300, a
    /// joint far beyond its limits, samples closer than 1 µs).
    #[error("line {line}, column {column} ('{name}'): {error}")]
    Cell {
        /// Line number (1-based).
        line: usize,
        /// Column number (1-based).
        column: usize,
        /// Column name.
        name: String,
        /// The value and the range.
        error: OutOfRange,
    },
    /// The time step from the previous sample is too small.
    #[error("line {line}, column 1 ('t'): time step from the previous sample: {error}")]
    TimeStep {
        /// Line number (1-based).
        line: usize,
        /// The step and its range.
        error: OutOfRange,
    },
    /// A free-flyer quaternion of a row is not of unit norm.
    #[error("line {line}, columns {} ('{first}' .. '{last}'): quaternion norm {norm}, expected 1 (tolerance {QUATERNION_NORM_TOLERANCE:e})", columns.iter().map(|c| c.to_string()).collect::<Vec<_>>().join(", "))]
    Quaternion {
        /// Line number (1-based).
        line: usize,
        /// Its four columns (1-based), x y z w.
        columns: [usize; 4],
        /// Name of the first (x).
        first: String,
        /// Name of the last (w).
        last: String,
        /// Its norm.
        norm: f64,
    },
    /// The `# stack:` comment names a task the pool does not have.
    #[error("line {line}: '# stack:' names task '{task}', which pool '{pool}' does not have (known: {known}); give the pool it was made with (--pool) or remove the line")]
    UnknownTask {
        /// Line of the comment.
        line: usize,
        /// The task named.
        task: String,
        /// The pool's name.
        pool: String,
        /// The pool's tasks.
        known: String,
    },
    /// Time not strictly increasing.
    #[error("line {line}, column 1 ('t'): time {t} does not increase (previous {previous})")]
    TimeNotIncreasing {
        /// Line number.
        line: usize,
        /// Time of this row.
        t: f64,
        /// Time of the previous row.
        previous: f64,
    },
    /// A sample the model refuses.
    #[error("line {line}: {error}")]
    Sample {
        /// Line number.
        line: usize,
        /// Why.
        error: ModelError,
    },
    /// Duplicate column.
    #[error("line {line}: column '{column}' appears twice")]
    DuplicateColumn {
        /// Header line.
        line: usize,
        /// Name.
        column: String,
    },
}

/// A parsed recording.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Recording {
    /// `# key: value` comment lines, in order.
    pub meta: Vec<(String, String)>,
    /// Line number of each `meta` entry.
    pub meta_lines: Vec<usize>,
    /// Column names (first is `t`).
    pub columns: Vec<String>,
    /// Rows of numbers.
    pub rows: Vec<Vec<f64>>,
    /// Line number of each row in the text.
    pub lines: Vec<usize>,
    /// Line number of the header.
    pub header_line: usize,
}

/// The configuration trajectory of a recording, mapped onto a model.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Sample times (s).
    pub times: Vec<f64>,
    /// Configurations (nq each).
    pub q: Vec<Vec<f64>>,
    /// Actuated-joint velocities, if the recording has `v.JOINT` columns for every joint.
    pub qdot: Option<Vec<Vec<f64>>>,
}

impl Trajectory {
    /// The trajectory with its lost samples filled as a bag's are
    /// ([`crate::bag::resample`]): each sample on a slot of the fitted
    /// period, every coordinate (and velocity) interpolated linearly onto
    /// the uniform grid, free-flyer quaternions normalised; with the
    /// timing found. `None` when no slot is free (fewer than two samples,
    /// or none lost: the recogniser takes a jitter as one more noise).
    pub fn fill_lost(&self, model: &Model) -> Option<(Trajectory, Timing)> {
        if self.times.len() < 2 {
            return None;
        }
        let timing = resample::timing(&self.times);
        if timing.missing == 0 {
            return None;
        }
        let grid = resample::grid(&self.times, timing.period);
        let mut q = resample::interpolate(&self.times, &self.q, &grid);
        for qk in &mut q {
            normalize(model, qk);
        }
        let qdot = self
            .qdot
            .as_ref()
            .map(|v| resample::interpolate(&self.times, v, &grid));
        Some((
            Trajectory {
                times: grid,
                q,
                qdot,
            },
            timing,
        ))
    }
}

impl Recording {
    /// The value of a metadata key.
    pub fn meta(&self, key: &str) -> Option<&str> {
        self.meta
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    /// The reference stack named by the `stack` comment (priority order).
    pub fn stack(&self) -> Option<Vec<String>> {
        self.meta("stack").map(|s| {
            s.split(',')
                .map(|x| x.trim().to_owned())
                .filter(|x| !x.is_empty())
                .collect()
        })
    }

    /// The reference stack, every task checked against the pool's task
    /// names (a reference the pool cannot match would make every result a
    /// mismatch).
    pub fn reference(
        &self,
        pool: &crate::task::Pool,
    ) -> Result<Option<Vec<String>>, RecordingError> {
        let Some(stack) = self.stack() else {
            return Ok(None);
        };
        let line = self
            .meta
            .iter()
            .position(|(k, _)| k == "stack")
            .and_then(|i| self.meta_lines.get(i).copied())
            .unwrap_or(0);
        pool.check_tasks(&stack, |task, pool, known| RecordingError::UnknownTask {
            task,
            pool,
            known,
            line,
        })?;
        Ok(Some(stack))
    }

    /// Parses the text of a recording (a leading UTF-8 byte-order mark is
    /// skipped). Every cell must be a number; times must lie in
    /// [`limits::TIME`] and increase by at least [`limits::SAMPLE_STEP`]
    /// (the other columns are checked by [`Recording::trajectory`], which
    /// knows what they hold).
    pub fn parse(text: &str) -> Result<Recording, RecordingError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut rec = Recording::default();
        let mut previous = f64::NEG_INFINITY;
        for (i, raw) in text.lines().enumerate() {
            let line = i + 1;
            let l = raw.trim();
            if l.is_empty() {
                continue;
            }
            if let Some(c) = l.strip_prefix('#') {
                if let Some((k, v)) = c.split_once(':') {
                    rec.meta.push((k.trim().to_owned(), v.trim().to_owned()));
                    rec.meta_lines.push(line);
                }
                continue;
            }
            if rec.columns.is_empty() {
                rec.columns = l.split(',').map(|s| s.trim().to_owned()).collect();
                rec.header_line = line;
                for (k, c) in rec.columns.iter().enumerate() {
                    if rec.columns[..k].contains(c) {
                        return Err(RecordingError::DuplicateColumn {
                            line,
                            column: c.clone(),
                        });
                    }
                }
                if rec.columns.first().map(String::as_str) != Some("t") {
                    return Err(RecordingError::MissingColumn {
                        line,
                        column: "t".into(),
                    });
                }
                continue;
            }
            let cells: Vec<&str> = l.split(',').collect();
            if cells.len() != rec.columns.len() {
                return Err(RecordingError::RowLength {
                    line,
                    expected: rec.columns.len(),
                    got: cells.len(),
                });
            }
            let mut row = Vec::with_capacity(cells.len());
            for (k, c) in cells.iter().enumerate() {
                let v: f64 = c.trim().parse().map_err(|_| RecordingError::NotNumber {
                    line,
                    column: k + 1,
                    name: rec.columns[k].clone(),
                    cell: c.trim().to_owned(),
                })?;
                row.push(v);
            }
            let t = limits::TIME
                .check(row[0])
                .map_err(|e| rec.cell(line, 0, e))?;
            if t.partial_cmp(&previous) != Some(std::cmp::Ordering::Greater) {
                return Err(RecordingError::TimeNotIncreasing { line, t, previous });
            }
            if previous.is_finite() {
                limits::SAMPLE_STEP
                    .check(t - previous)
                    .map_err(|error| RecordingError::TimeStep { line, error })?;
            }
            previous = t;
            rec.rows.push(row);
            rec.lines.push(line);
        }
        if rec.columns.is_empty() {
            return Err(RecordingError::NoHeader);
        }
        Ok(rec)
    }

    /// The error of cell `column` (0-based) of `line`.
    fn cell(&self, line: usize, column: usize, error: OutOfRange) -> RecordingError {
        RecordingError::Cell {
            line,
            column: column + 1,
            name: self.columns[column].clone(),
            error,
        }
    }

    /// Maps the columns onto the model's coordinates (by name) and checks
    /// every sample: coordinates within [`limits::coordinate_limit`], unit
    /// quaternions, velocities within [`limits::VELOCITY`].
    pub fn trajectory(&self, model: &Model) -> Result<Trajectory, RecordingError> {
        let index = |name: &str| self.columns.iter().position(|c| c == name);
        let mut cols = Vec::with_capacity(model.nq);
        for name in &model.coordinate_names {
            cols.push(index(name).ok_or_else(|| RecordingError::MissingColumn {
                line: self.header_line,
                column: name.clone(),
            })?);
        }
        let offset = model.actuated_idx_q();
        let ranges: Vec<limits::Limit> = (0..model.nq)
            .map(|c| limits::coordinate_limit(model, c))
            .collect();
        let vcols: Option<Vec<usize>> = model.coordinate_names[offset..]
            .iter()
            .map(|n| index(&format!("v.{n}")))
            .collect();
        let mut data = crate::model::Data::new(model);
        let mut times = Vec::with_capacity(self.rows.len());
        let mut qs = Vec::with_capacity(self.rows.len());
        let mut vs = vcols.as_ref().map(|_| Vec::with_capacity(self.rows.len()));
        for (row, &line) in self.rows.iter().zip(&self.lines) {
            let mut q: Vec<f64> = Vec::with_capacity(model.nq);
            for (&c, range) in cols.iter().zip(&ranges) {
                q.push(range.check(row[c]).map_err(|e| self.cell(line, c, e))?);
            }
            if offset == 7 {
                let norm = q[3..7].iter().map(|x| x * x).sum::<f64>().sqrt();
                if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
                    let c: [usize; 4] = std::array::from_fn(|k| cols[3 + k]);
                    return Err(RecordingError::Quaternion {
                        line,
                        columns: c.map(|c| c + 1),
                        first: self.columns[c[0]].clone(),
                        last: self.columns[c[3]].clone(),
                        norm,
                    });
                }
            }
            crate::model::forward_kinematics(model, &mut data, &q)
                .map_err(|error| RecordingError::Sample { line, error })?;
            crate::model::normalize(model, &mut q);
            times.push(row[0]);
            qs.push(q);
            if let (Some(vc), Some(vs)) = (&vcols, &mut vs) {
                let mut v = Vec::with_capacity(vc.len());
                for &c in vc {
                    v.push(
                        limits::VELOCITY
                            .check(row[c])
                            .map_err(|e| self.cell(line, c, e))?,
                    );
                }
                vs.push(v);
            }
        }
        Ok(Trajectory {
            times,
            q: qs,
            qdot: vs,
        })
    }
}

/// Writes a recording: metadata comments, header, rows (`qdot` adds `v.` columns).
pub fn write_recording(
    meta: &[(String, String)],
    model: &Model,
    times: &[f64],
    q: &[Vec<f64>],
    qdot: Option<&[Vec<f64>]>,
) -> String {
    let mut s = String::new();
    s.push_str("# revctl recording v1\n");
    for (k, v) in meta {
        let _ = writeln!(s, "# {k}: {v}");
    }
    s.push('t');
    for c in &model.coordinate_names {
        s.push(',');
        s.push_str(c);
    }
    let offset = model.actuated_idx_q();
    if qdot.is_some() {
        for c in &model.coordinate_names[offset..] {
            let _ = write!(s, ",v.{c}");
        }
    }
    s.push('\n');
    for (k, (t, qk)) in times.iter().zip(q).enumerate() {
        let _ = write!(s, "{t}");
        for x in qk {
            let _ = write!(s, ",{x}");
        }
        if let Some(v) = qdot {
            for x in &v[k] {
                let _ = write!(s, ",{x}");
            }
        }
        s.push('\n');
    }
    s
}
