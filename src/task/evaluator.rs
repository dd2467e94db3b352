//! Evaluates every task of a pool at one configuration, over the actuated
//! joints: forward kinematics once, the free-flyer eliminated through the
//! first contact (`v = S q̇`, DESIGN.md), each task's feature and Jacobians
//! reduced to `J S`. Allocation-free after [`Evaluator::new`].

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
    reduced: Vec<DMatrix<f64>>,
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
            reduced: pool
                .tasks
                .iter()
                .map(|t| DMatrix::zeros(t.dim, n))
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
        for (i, task) in pool.tasks.iter().enumerate() {
            let f: &dyn TaskFunction = overrides
                .get(i)
                .copied()
                .flatten()
                .unwrap_or(task.function.as_ref());
            f.evaluate(&kin, &mut self.scratch, &mut self.evals[i]);
            self.evals[i].velocity_jacobian(&mut self.full[i]);
            if self.eliminate {
                reduce_jacobian(&self.full[i], &self.k, &mut self.reduced[i]);
            } else {
                self.reduced[i].copy_from(&self.full[i]);
            }
        }
        Ok(())
    }

    /// Task `i`'s feature and full-velocity Jacobians.
    pub fn eval(&self, i: usize) -> &TaskEval {
        &self.evals[i]
    }

    /// Task `i`'s feature value.
    pub fn feature(&self, i: usize) -> &Feature {
        &self.evals[i].feature
    }

    /// Task `i`'s velocity Jacobian over the actuated joints (dim × n).
    pub fn velocity_jacobian(&self, i: usize) -> &DMatrix<f64> {
        &self.reduced[i]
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
