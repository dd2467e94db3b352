//! Running sums over the window's output samples, per cached level `ℓ`
//! (index 0: nothing selected): what [`crate::recognize::select`] reads of
//! a level and of every candidate at it.

use crate::recognize::select::{CandidateStats, LevelStats};

/// One output sample's contributions at one level.
#[derive(Debug, Clone, Default)]
pub(super) struct LevelTerms {
    /// `‖P^{A_ℓ} q̇‖²`.
    pub norm: f64,
    /// `w (n − rank)`: its noise exposure, `w` the output's noise weight.
    pub free: f64,
    /// `rank`.
    pub rank: f64,
    /// Per task: `‖Jᵢ P^{A_ℓ} q̇‖²`.
    pub den: Vec<f64>,
    /// Per task: `w (‖Jᵢ‖² − ‖Jᵢ U‖²)`.
    pub trace: Vec<f64>,
    /// Per task: `‖Jᵢ‖²_F / n · ‖P^{A_ℓ} q̇‖²`.
    pub iso: Vec<f64>,
}

/// The sums of every output's terms, level by level, with the number of
/// outputs each level holds (a level is usable once it holds them all).
#[derive(Debug, Clone, Default)]
pub(super) struct LevelSums {
    levels: Vec<(usize, LevelTerms)>,
    tasks: usize,
}

impl LevelSums {
    /// Empty sums for `tasks` pool tasks.
    pub fn new(tasks: usize) -> Self {
        Self {
            levels: Vec::new(),
            tasks,
        }
    }

    /// Forgets every level.
    pub fn clear(&mut self) {
        self.levels.clear();
    }

    /// Keeps levels `0..level`.
    pub fn truncate(&mut self, level: usize) {
        self.levels.truncate(level);
    }

    /// Adds (`sign = 1`) or removes an output's terms at level `level`.
    pub fn add(&mut self, level: usize, t: &LevelTerms, sign: f64) {
        while self.levels.len() <= level {
            self.levels.push((
                0,
                LevelTerms {
                    den: vec![0.0; self.tasks],
                    trace: vec![0.0; self.tasks],
                    iso: vec![0.0; self.tasks],
                    ..LevelTerms::default()
                },
            ));
        }
        let (count, s) = &mut self.levels[level];
        if sign > 0.0 {
            *count += 1;
        } else {
            *count -= 1;
        }
        s.norm += sign * t.norm;
        s.free += sign * t.free;
        s.rank += sign * t.rank;
        for i in 0..self.tasks {
            s.den[i] += sign * t.den[i];
            s.trace[i] += sign * t.trace[i];
            s.iso[i] += sign * t.iso[i];
        }
    }

    /// Outputs that level `level` holds.
    pub fn count(&self, level: usize) -> usize {
        self.levels.get(level).map_or(0, |l| l.0)
    }

    /// Level `level` over `outputs` outputs of period `dt`.
    pub fn level(&self, level: usize, outputs: usize, dt: f64) -> LevelStats {
        let s = &self.levels[level].1;
        LevelStats {
            energy: s.norm.max(0.0) * dt,
            free: s.free.max(0.0) * dt,
            rank: s.rank / outputs.max(1) as f64,
        }
    }

    /// Candidate `task`'s motion terms at level `level` (the fit's fields
    /// are left to the caller).
    pub fn candidate(&self, level: usize, task: usize, dt: f64) -> CandidateStats {
        let s = &self.levels[level].1;
        CandidateStats {
            projected: s.den[task].max(0.0) * dt,
            projected_trace: s.trace[task].max(0.0) * dt,
            isotropic: s.iso[task].max(0.0) * dt,
            ..CandidateStats::default()
        }
    }
}
