//! `Gaze`: the image coordinates `(x/z, y/z)` of a 3-D point in the head
//! camera frame (2); driven to 0 the camera looks at the point.

use nalgebra::{Matrix2x3, Matrix3, Matrix6xX, Vector3};

use super::{TaskEval, TaskFunction};
use crate::model::se3::skew;
use crate::model::{FrameId, Kinematics};

/// Projection of a world point in a camera frame (z forward).
#[derive(Debug, Clone)]
pub struct Gaze {
    /// The camera frame (z axis forward).
    pub camera: FrameId,
    /// The world point looked at.
    pub point: Vector3<f64>,
}

/// The image point `(u, v)` of world point `point` for a camera at
/// `(r, c)`, and the maps of the camera's linear and angular velocities to
/// its rate, `(u̇, v̇) = A ṗ + B ω` (2 × 3 each; see [`Gaze`]'s
/// `evaluate`).
pub fn image_point(
    r: &Matrix3<f64>,
    c: &Vector3<f64>,
    point: &Vector3<f64>,
) -> (Matrix2x3<f64>, Matrix2x3<f64>, [f64; 2]) {
    let d = point - c;
    let rt = r.transpose();
    let xc = rt * d;
    let z = if xc.z.abs() < 1e-9 { 1e-9 } else { xc.z };
    let (u, v) = (xc.x / z, xc.y / z);
    let proj = Matrix2x3::new(1.0 / z, 0.0, -u / z, 0.0, 1.0 / z, -v / z);
    (proj * (-rt), proj * rt * skew(&d), [u, v])
}

impl TaskFunction for Gaze {
    fn kind(&self) -> super::TaskKind {
        super::TaskKind::Gaze
    }

    /// With `x_c = Rᵀ(P − p)` the point in the camera frame,
    /// `ẋ_c = −Rᵀ ṗ + Rᵀ [P − p]× ω`, and `(u, v) = (x/z, y/z)` has
    /// `d(u, v) = [[1/z, 0, −u/z], [0, 1/z, −v/z]] ẋ_c`.
    fn evaluate(&self, kin: &Kinematics<'_>, scratch: &mut Matrix6xX<f64>, out: &mut TaskEval) {
        let m = kin.frame_placement(self.camera);
        kin.frame_jacobian(self.camera, scratch);
        let (a, b, [u, v]) = image_point(&m.rotation, &m.translation, &self.point);
        // column by column, no temporary matrices
        for c in 0..scratch.ncols() {
            let col = scratch.column(c);
            let lin = Vector3::new(col[0], col[1], col[2]);
            let ang = Vector3::new(col[3], col[4], col[5]);
            let j = a * lin + b * ang;
            out.j_lin[(0, c)] = j[0];
            out.j_lin[(1, c)] = j[1];
        }
        out.feature.linear = Vector3::new(u, v, 0.0);
        out.feature.linear_dim = 2;
        out.feature.rotation = None;
    }

    fn set_point(&mut self, point: &Vector3<f64>) -> bool {
        self.point = *point;
        true
    }
}
