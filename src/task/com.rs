//! `Com`: the centre of mass (3), e.g. kept over the feet for static balance.

use nalgebra::Matrix6xX;

use super::{TaskEval, TaskFunction};
use crate::model::Kinematics;

/// Centre of mass of the whole robot, world frame.
#[derive(Debug, Clone, Default)]
pub struct Com;

impl TaskFunction for Com {
    fn kind(&self) -> super::TaskKind {
        super::TaskKind::Com
    }

    fn evaluate(&self, kin: &Kinematics<'_>, _scratch: &mut Matrix6xX<f64>, out: &mut TaskEval) {
        out.feature.linear = kin.com();
        out.feature.linear_dim = 3;
        out.feature.rotation = None;
        kin.com_jacobian(&mut out.j_lin);
    }
}
