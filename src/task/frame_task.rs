//! The shared evaluation of tasks on one frame's placement (Grab, Screw,
//! Head, Chest, Contact): position and/or orientation of the frame.

use nalgebra::Matrix6xX;

use super::TaskEval;
use crate::model::{FrameId, Kinematics};

/// Fills `out` with the frame's position (if `position`) and orientation (if
/// `orientation`), and their Jacobians from the LOCAL_WORLD_ALIGNED frame
/// Jacobian.
pub(crate) fn evaluate_frame(
    kin: &Kinematics<'_>,
    frame: FrameId,
    position: bool,
    orientation: bool,
    scratch: &mut Matrix6xX<f64>,
    out: &mut TaskEval,
) {
    let m = kin.frame_placement(frame);
    kin.frame_jacobian(frame, scratch);
    out.feature.linear_dim = if position { 3 } else { 0 };
    out.feature.rotation = orientation.then_some(m.rotation);
    if position {
        out.feature.linear = m.translation;
        out.j_lin.copy_from(&scratch.fixed_rows::<3>(0));
    }
    if orientation {
        out.j_ang.copy_from(&scratch.fixed_rows::<3>(3));
    }
}
