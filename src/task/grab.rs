//! `Grab`: a hand's tool point brought to a 3-D position (3).

use nalgebra::Matrix6xX;

use super::frame_task::evaluate_frame;
use super::{TaskEval, TaskFunction};
use crate::model::{FrameId, Kinematics};

/// Position of a frame (the hand's tool point), world frame.
#[derive(Debug, Clone)]
pub struct Grab {
    /// The tool-point frame.
    pub frame: FrameId,
}

impl TaskFunction for Grab {
    fn kind(&self) -> super::TaskKind {
        super::TaskKind::Grab
    }

    fn evaluate(&self, kin: &Kinematics<'_>, scratch: &mut Matrix6xX<f64>, out: &mut TaskEval) {
        evaluate_frame(kin, self.frame, true, false, scratch, out);
    }
}
