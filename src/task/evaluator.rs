//! Evaluates every task of a pool at one configuration, over the actuated
//! joints: forward kinematics once, the free-flyer eliminated through the
//! first contact (`v = S q̇`, DESIGN.md), each task's feature and Jacobians
//! reduced to `J S`. Allocation-free after [`Evaluator::new`].
//!
//! The reduced Jacobians are also kept stacked, row-major, in pool order
//! ([`Evaluator::stacked_rows`]): the layout the streaming caches copy.

use nalgebra::{DMatrix, Matrix6xX};

use super::contact::{free_flyer_elimination, reduce_jacobian};
use super::{Feature, Pool, TaskEval, TaskFunction};
use crate::model::{forward_kinematics, Data, Model, ModelError};

/// `J S = J_joints − J_base K` row by row into `out` (rows × n, row-major);
/// `k_rows` is `K` row-major (6 × n).
fn reduce_rows(j: &DMatrix<f64>, k_rows: &[f64], out: &mut [f64]) {
    let n = k_rows.len() / 6;
    let m = j.nrows();
    let nv = n + 6;
    // the task's rows, contiguous (the full Jacobian is column-major)
    let mut src = [0.0; 6 * 64];
    let mut heap = Vec::new();
    let src: &mut [f64] = if m * nv <= src.len() {
        &mut src[..m * nv]
    } else {
        heap.resize(m * nv, 0.0);
        &mut heap
    };
    for (c, col) in j.as_slice().chunks_exact(m).enumerate() {
        for (r, &x) in col.iter().enumerate() {
            src[r * nv + c] = x;
        }
    }
    let (k0, rest) = k_rows.split_at(n);
    let (k1, rest) = rest.split_at(n);
    let (k2, rest) = rest.split_at(n);
    let (k3, rest) = rest.split_at(n);
    let (k4, k5) = rest.split_at(n);
    for (row, s) in out.chunks_exact_mut(n).zip(src.chunks_exact(nv)) {
        let (b, joints) = s.split_at(6);
        let (row, joints) = (&mut row[..n], &joints[..n]);
        for c in 0..n {
            // one pass, the six products in registers
            row[c] = joints[c]
                - (b[0] * k0[c]
                    + b[1] * k1[c]
                    + b[2] * k2[c]
                    + b[3] * k3[c]
                    + b[4] * k4[c]
                    + b[5] * k5[c]);
        }
    }
}

/// Per-configuration task quantities of a pool.
#[derive(Debug, Clone)]
pub struct Evaluator {
    data: Data,
    scratch: Matrix6xX<f64>,
    contact_eval: TaskEval,
    jc: Matrix6xX<f64>,
    k: DMatrix<f64>,
    evals: Vec<TaskEval>,
    full: Vec<DMatrix<f64>>,
    /// Every task's reduced Jacobian, stacked in pool order, row-major.
    stacked: Vec<f64>,
    /// First stacked row of each task, and the total (len k + 1).
    offsets: Vec<usize>,
    /// `K` row-major (6 × n).
    k_rows: Vec<f64>,
    eliminate: bool,
    n: usize,
}

impl Evaluator {
    /// Buffers for a model and pool.
    pub fn new(model: &Model, pool: &Pool) -> Self {
        let nv = model.nv;
        let eliminate = model.has_free_flyer();
        let n = if eliminate { nv - 6 } else { nv };
        Self {
            data: Data::new(model),
            scratch: Matrix6xX::zeros(nv),
            contact_eval: TaskEval::new(nv),
            jc: Matrix6xX::zeros(nv),
            k: DMatrix::zeros(6, n),
            evals: pool.tasks.iter().map(|_| TaskEval::new(nv)).collect(),
            full: pool
                .tasks
                .iter()
                .map(|t| DMatrix::zeros(t.dim, nv))
                .collect(),
            stacked: vec![0.0; pool.tasks.iter().map(|t| t.dim).sum::<usize>() * n],
            offsets: std::iter::once(0)
                .chain(pool.tasks.iter().scan(0, |acc, t| {
                    *acc += t.dim;
                    Some(*acc)
                }))
                .collect(),
            k_rows: vec![0.0; 6 * n],
            eliminate,
            n,
        }
    }

    /// Number of actuated velocity coordinates (columns of the reduced Jacobians).
    pub fn n(&self) -> usize {
        self.n
    }

    /// Evaluates every task of `pool` at `q`, with `functions` overriding
    /// the pool's task functions where `Some` (e.g. a Gaze with an estimated point).
    pub fn update(
        &mut self,
        model: &Model,
        pool: &Pool,
        q: &[f64],
        overrides: &[Option<&dyn TaskFunction>],
    ) -> Result<(), ModelError> {
        let kin = forward_kinematics(model, &mut self.data, q)?;
        if self.eliminate {
            let c = &pool.contacts[0].contact;
            c.evaluate(&kin, &mut self.scratch, &mut self.contact_eval);
            kin.frame_jacobian(c.frame, &mut self.jc);
            free_flyer_elimination(&self.jc, &mut self.k)?;
            for b in 0..6 {
                for c in 0..self.n {
                    self.k_rows[b * self.n + c] = self.k[(b, c)];
                }
            }
        }
        for (i, task) in pool.tasks.iter().enumerate() {
            let f: &dyn TaskFunction = overrides
                .get(i)
                .copied()
                .flatten()
                .unwrap_or(task.function.as_ref());
            f.evaluate(&kin, &mut self.scratch, &mut self.evals[i]);
            self.evals[i].velocity_jacobian(&mut self.full[i]);
            let n = self.n;
            let rows = &mut self.stacked[self.offsets[i] * n..self.offsets[i + 1] * n];
            if self.eliminate {
                reduce_rows(&self.full[i], &self.k_rows, rows);
            } else {
                for (r, row) in rows.chunks_exact_mut(n).enumerate() {
                    for (c, x) in row.iter_mut().enumerate() {
                        *x = self.full[i][(r, c)];
                    }
                }
            }
        }
        Ok(())
    }

    /// Every task's velocity Jacobian over the actuated joints, stacked in
    /// pool order, row-major (`Σ dim` rows of n); task `i`'s rows start at
    /// [`Evaluator::row_offsets`]`[i]`.
    pub fn stacked_rows(&self) -> &[f64] {
        &self.stacked
    }

    /// First stacked row of each task, then the total number of rows.
    pub fn row_offsets(&self) -> &[usize] {
        &self.offsets
    }

    /// Task `i`'s feature and full-velocity Jacobians.
    pub fn eval(&self, i: usize) -> &TaskEval {
        &self.evals[i]
    }

    /// Task `i`'s feature value.
    pub fn feature(&self, i: usize) -> &Feature {
        &self.evals[i].feature
    }

    /// Task `i`'s velocity Jacobian over the actuated joints (dim × n), a
    /// copy of its rows of [`Evaluator::stacked_rows`].
    pub fn velocity_jacobian(&self, i: usize) -> DMatrix<f64> {
        let (a, b) = (self.offsets[i], self.offsets[i + 1]);
        DMatrix::from_row_slice(b - a, self.n, &self.stacked[a * self.n..b * self.n])
    }

    /// The free-flyer elimination `K` (6 × n): base velocity `= −K q̇`.
    pub fn elimination(&self) -> &DMatrix<f64> {
        &self.k
    }

    /// Task `i`'s error towards `target` and exact Jacobian `de/dq̇` over the
    /// actuated joints (dim × n).
    pub fn error_jacobian(
        &mut self,
        i: usize,
        target: &Feature,
        e: &mut [f64],
        out: &mut DMatrix<f64>,
    ) {
        self.evals[i].error_jacobian(target, e, &mut self.full[i]);
        if self.eliminate {
            reduce_jacobian(&self.full[i], &self.k, out);
        } else {
            out.copy_from(&self.full[i]);
        }
        // keep `full` as the velocity Jacobian for later readers
        self.evals[i].velocity_jacobian(&mut self.full[i]);
    }
}
