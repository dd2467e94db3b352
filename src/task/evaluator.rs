//! Evaluates every task of a pool at one configuration, over the actuated
//! joints: forward kinematics once, the free-flyer eliminated through the
//! first contact (`v = S q̇`, docs/architecture.md), each task's feature and Jacobians
//! reduced to `J S`. Allocation-free after [`Evaluator::new`].
//!
//! The Jacobians are kept stacked in pool order, column-major
//! ([`Evaluator::stacked`]): the reduction `J S` is then one pass over
//! contiguous columns for all tasks, and the layout the streaming caches copy.

use nalgebra::{DMatrix, Matrix6xX};

use super::contact::{free_flyer_elimination, reduce_jacobian};
use super::{Feature, Pool, TaskEval, TaskFunction};
use crate::model::{forward_kinematics, Data, Model, ModelError};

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
    /// Every task's velocity Jacobian over `v`, stacked, column-major (rows × nv).
    stacked_full: Vec<f64>,
    /// Every task's reduced Jacobian, stacked in pool order, column-major (rows × n).
    stacked: Vec<f64>,
    /// First stacked row of each task, and the total (len k + 1).
    offsets: Vec<usize>,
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
            stacked_full: vec![0.0; pool.tasks.iter().map(|t| t.dim).sum::<usize>() * nv],
            stacked: vec![0.0; pool.tasks.iter().map(|t| t.dim).sum::<usize>() * n],
            offsets: std::iter::once(0)
                .chain(pool.tasks.iter().scan(0, |acc, t| {
                    *acc += t.dim;
                    Some(*acc)
                }))
                .collect(),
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
        }
        let rows = *self.offsets.last().unwrap_or(&0);
        for (i, task) in pool.tasks.iter().enumerate() {
            let f: &dyn TaskFunction = overrides
                .get(i)
                .copied()
                .flatten()
                .unwrap_or(task.function.as_ref());
            let ev = &mut self.evals[i];
            f.evaluate(&kin, &mut self.scratch, ev);
            // linear rows, then angular-velocity rows, into the stack's columns
            let (off, lin) = (self.offsets[i], ev.feature.linear_dim);
            let rot = ev.feature.rotation.is_some();
            for (c, col) in self.stacked_full.chunks_exact_mut(rows).enumerate() {
                let dst = &mut col[off..];
                dst[..lin].copy_from_slice(&ev.j_lin.column(c).as_slice()[..lin]);
                if rot {
                    dst[lin..lin + 3].copy_from_slice(ev.j_ang.column(c).as_slice());
                }
            }
        }
        // J S = J_joints − J_base K, all tasks at once, column by column
        let nb = if self.eliminate { 6 } else { 0 };
        let (base, joints) = self.stacked_full.split_at(nb * rows);
        let ks = self.k.as_slice();
        for (c, (out, src)) in self
            .stacked
            .chunks_exact_mut(rows)
            .zip(joints.chunks_exact(rows))
            .enumerate()
        {
            out.copy_from_slice(src);
            for (b, jb) in base.chunks_exact(rows).enumerate() {
                let kb = ks[c * 6 + b];
                for (o, x) in out.iter_mut().zip(jb) {
                    *o -= x * kb;
                }
            }
        }
        Ok(())
    }

    /// Every task's velocity Jacobian over the actuated joints, stacked in
    /// pool order, column-major (`Σ dim` rows, n columns); task `i`'s rows
    /// start at [`Evaluator::row_offsets`]`[i]`.
    pub fn stacked(&self) -> &[f64] {
        &self.stacked
    }

    /// Hands the stacked Jacobian over without copying it: swaps it with
    /// `buf`, which the evaluator keeps (resized) as its next buffer:
    /// until the next [`Evaluator::update`], [`Evaluator::stacked`] and
    /// [`Evaluator::velocity_jacobian`] read whatever `buf` held.
    pub fn take_stacked(&mut self, buf: &mut Vec<f64>) {
        buf.resize(self.stacked.len(), 0.0);
        std::mem::swap(&mut self.stacked, buf);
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
    /// copy of its rows of [`Evaluator::stacked`].
    pub fn velocity_jacobian(&self, i: usize) -> DMatrix<f64> {
        let (a, b) = (self.offsets[i], self.offsets[i + 1]);
        let rows = *self.offsets.last().unwrap_or(&0);
        DMatrix::from_fn(b - a, self.n, |r, c| self.stacked[c * rows + a + r])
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
    }
}
