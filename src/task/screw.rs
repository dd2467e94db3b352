//! `Screw`: a hand's tool point brought to a position with an orientation (6).
//! Contains `Grab` of the same hand as a sub-task.

use nalgebra::Matrix6xX;

use super::frame_task::evaluate_frame;
use super::{TaskEval, TaskFunction};
use crate::model::{FrameId, Kinematics};

/// Placement (position and orientation) of a hand frame.
#[derive(Debug, Clone)]
pub struct Screw {
    /// The tool-point frame.
    pub frame: FrameId,
}

impl TaskFunction for Screw {
    fn kind(&self) -> super::TaskKind {
        super::TaskKind::Screw
    }

    fn evaluate(&self, kin: &Kinematics<'_>, scratch: &mut Matrix6xX<f64>, out: &mut TaskEval) {
        evaluate_frame(kin, self.frame, true, true, scratch, out);
    }
}
