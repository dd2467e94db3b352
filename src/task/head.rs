//! `Head`: the head's placement, position and orientation (6). Contains
//! `Gaze` as a sub-task (the camera is fixed on the head).

use nalgebra::Matrix6xX;

use super::frame_task::evaluate_frame;
use super::{TaskEval, TaskFunction};
use crate::model::{FrameId, Kinematics};

/// Placement of the head frame.
#[derive(Debug, Clone)]
pub struct Head {
    /// The head frame.
    pub frame: FrameId,
}

impl TaskFunction for Head {
    fn kind(&self) -> super::TaskKind {
        super::TaskKind::Head
    }

    fn evaluate(&self, kin: &Kinematics<'_>, scratch: &mut Matrix6xX<f64>, out: &mut TaskEval) {
        evaluate_frame(kin, self.frame, true, true, scratch, out);
    }
}
