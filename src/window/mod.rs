//! The streaming form of the recogniser: samples arrive one by one, a
//! rolling window of the most recent ones is kept, and every hop the
//! selection (Algorithm 1) runs over the window and yields a [`Hypothesis`].
//!
//! Pure: time is passed in with each sample, nothing here reads a clock.

use std::collections::VecDeque;

use crate::model::{forward_kinematics, Data, Model, ModelError};
use crate::recognize::{recognize, Settings};
use crate::recording::Trajectory;
use crate::task::Pool;

/// Settings of the streaming recogniser.
#[derive(Debug, Clone, Copy)]
pub struct StreamSettings {
    /// Window length (s).
    pub window: f64,
    /// A hypothesis every `hop` samples.
    pub hop: usize,
    /// The recogniser's settings.
    pub recognize: Settings,
    /// Restart the window where the active task set changes.
    pub detect_switches: bool,
}

impl Default for StreamSettings {
    fn default() -> Self {
        Self {
            window: 1.0,
            hop: 1,
            recognize: Settings::default(),
            detect_switches: true,
        }
    }
}

/// Why a sample was refused; the stream is unchanged.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SampleError {
    /// Wrong number of coordinates, NaN, bad quaternion.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// Time not after the previous sample's.
    #[error("time {t} s does not increase (previous sample at {previous} s)")]
    TimeNotIncreasing {
        /// This sample's time.
        t: f64,
        /// The previous sample's.
        previous: f64,
    },
}

/// The rolling hypothesis of the active task set.
#[derive(Debug, Clone, PartialEq)]
pub struct Hypothesis {
    /// Time of the newest sample used (s).
    pub stamp: f64,
    /// Window start and end (s).
    pub window: (f64, f64),
    /// Active tasks (pool indices), minimal explanation, in selection order.
    pub active: Vec<usize>,
    /// Their residues.
    pub residues: Vec<f64>,
    /// Their fitted gains.
    pub gains: Vec<f64>,
    /// Motion norm after each selection.
    pub norms_after: Vec<f64>,
    /// `∫‖q̇‖² dt` over the window.
    pub norm_initial: f64,
    /// `∫‖P q̇‖² dt` after all selections.
    pub norm_final: f64,
    /// Samples in the window.
    pub samples: usize,
    /// Whether the window was restarted at a task switch since the last hypothesis.
    pub switched: bool,
}

/// The streaming recogniser.
#[derive(Debug)]
pub struct Stream {
    model: Model,
    pool: Pool,
    settings: StreamSettings,
    data: Data,
    times: VecDeque<f64>,
    q: VecDeque<Vec<f64>>,
    since_hop: usize,
    switched: bool,
}

impl Stream {
    /// A stream for a robot model and task pool.
    pub fn new(model: Model, pool: Pool, settings: StreamSettings) -> Self {
        let data = Data::new(&model);
        Self {
            model,
            pool,
            settings,
            data,
            times: VecDeque::new(),
            q: VecDeque::new(),
            since_hop: 0,
            switched: false,
        }
    }

    /// The model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The pool.
    pub fn pool(&self) -> &Pool {
        &self.pool
    }

    /// Forgets every sample (e.g. the controller restarted).
    pub fn reset(&mut self) {
        self.times.clear();
        self.q.clear();
        self.since_hop = 0;
    }

    /// Samples in the window.
    pub fn len(&self) -> usize {
        self.times.len()
    }

    /// Whether the window is empty.
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }

    /// Validates a sample without adding it.
    pub fn validate(&mut self, t: f64, q: &[f64]) -> Result<(), SampleError> {
        if let Some(&previous) = self.times.back() {
            if t.partial_cmp(&previous) != Some(std::cmp::Ordering::Greater) {
                return Err(SampleError::TimeNotIncreasing { t, previous });
            }
        } else if !t.is_finite() {
            return Err(SampleError::TimeNotIncreasing {
                t,
                previous: f64::NEG_INFINITY,
            });
        }
        forward_kinematics(&self.model, &mut self.data, q)?;
        Ok(())
    }

    /// Adds a sample at time `t` (s); every hop returns a new hypothesis.
    pub fn push(&mut self, t: f64, q: &[f64]) -> Result<Option<Hypothesis>, SampleError> {
        self.validate(t, q)?;
        self.times.push_back(t);
        self.q.push_back(q.to_vec());
        while let Some(&t0) = self.times.front() {
            if t - t0 > self.settings.window + 1e-9 {
                self.times.pop_front();
                self.q.pop_front();
            } else {
                break;
            }
        }
        self.since_hop += 1;
        if self.since_hop < self.settings.hop.max(1) {
            return Ok(None);
        }
        self.since_hop = 0;
        Ok(self.hypothesis())
    }

    /// Runs the selection over the current window.
    pub fn hypothesis(&mut self) -> Option<Hypothesis> {
        let traj = Trajectory {
            times: self.times.iter().copied().collect(),
            q: self.q.iter().cloned().collect(),
            qdot: None,
        };
        // Too short or irregular windows give no hypothesis yet.
        let r = recognize(&self.model, &self.pool, &traj, &self.settings.recognize).ok()?;
        let idx = |name: &str| self.pool.index(name).expect("pool task");
        let active: Vec<usize> = r.detected.iter().map(|n| idx(n)).collect();
        let step = |i: usize| r.steps.iter().find(|s| s.task == self.pool.tasks[i].name);
        let switched = std::mem::take(&mut self.switched);
        Some(Hypothesis {
            stamp: *self.times.back()?,
            window: (*self.times.front()?, *self.times.back()?),
            residues: active
                .iter()
                .map(|&i| step(i).map_or(f64::NAN, |s| s.residue))
                .collect(),
            gains: active
                .iter()
                .map(|&i| step(i).map_or(f64::NAN, |s| s.rate))
                .collect(),
            active,
            norms_after: r.steps.iter().map(|s| s.norm_after).collect(),
            norm_initial: r.norm_initial,
            norm_final: r.norm_final,
            samples: r.samples,
            switched,
        })
    }
}
