//! `Chest`: the chest's orientation (3), e.g. kept upright.

use nalgebra::Matrix6xX;

use super::frame_task::evaluate_frame;
use super::{TaskEval, TaskFunction};
use crate::model::{FrameId, Kinematics};

/// Orientation of the chest frame.
#[derive(Debug, Clone)]
pub struct Chest {
    /// The chest frame.
    pub frame: FrameId,
}

impl TaskFunction for Chest {
    fn kind(&self) -> super::TaskKind {
        super::TaskKind::Chest
    }

    fn evaluate(&self, kin: &Kinematics<'_>, scratch: &mut Matrix6xX<f64>, out: &mut TaskEval) {
        evaluate_frame(kin, self.frame, false, true, scratch, out);
    }
}
