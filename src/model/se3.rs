//! Rigid transforms and the exponential/logarithm maps of SO(3) and SE(3).
//!
//! Conventions are Pinocchio's: a placement `M = (R, p)` maps a point from the
//! child frame to the parent frame, `x_parent = R x_child + p`; twists are
//! `[linear; angular]`.

use nalgebra::{Matrix3, Vector3, Vector6};

/// Below this angle (rad) the maps switch to their Taylor expansions.
const SMALL_ANGLE: f64 = 1e-4;

/// A rigid placement: rotation matrix and translation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Se3 {
    /// Rotation part, a proper orthogonal 3×3 matrix.
    pub rotation: Matrix3<f64>,
    /// Translation part.
    pub translation: Vector3<f64>,
}

impl Default for Se3 {
    fn default() -> Self {
        Self::identity()
    }
}

impl Se3 {
    /// The identity placement.
    pub fn identity() -> Self {
        Self {
            rotation: Matrix3::identity(),
            translation: Vector3::zeros(),
        }
    }

    /// A placement from its rotation and translation.
    pub fn new(rotation: Matrix3<f64>, translation: Vector3<f64>) -> Self {
        Self {
            rotation,
            translation,
        }
    }

    /// A pure translation.
    pub fn from_translation(translation: Vector3<f64>) -> Self {
        Self::new(Matrix3::identity(), translation)
    }

    /// The URDF `<origin xyz rpy>` placement: `R = Rz(yaw) Ry(pitch) Rx(roll)`.
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        Self::new(rpy_to_matrix(rpy), Vector3::from(xyz))
    }

    /// Composition `self * other`.
    #[inline]
    pub fn compose(&self, other: &Se3) -> Se3 {
        Se3 {
            rotation: self.rotation * other.rotation,
            translation: self.rotation * other.translation + self.translation,
        }
    }

    /// The inverse placement.
    #[inline]
    pub fn inverse(&self) -> Se3 {
        let rt = self.rotation.transpose();
        Se3 {
            rotation: rt,
            translation: -(rt * self.translation),
        }
    }

    /// Applies the placement to a point.
    #[inline]
    pub fn act(&self, point: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * point + self.translation
    }
}

/// URDF roll-pitch-yaw angles to a rotation matrix, `Rz(y) Ry(p) Rx(r)`.
pub fn rpy_to_matrix(rpy: [f64; 3]) -> Matrix3<f64> {
    let (sr, cr) = rpy[0].sin_cos();
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    Matrix3::new(
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    )
}

/// The skew-symmetric matrix `[w]×` with `[w]× x = w × x`.
#[inline]
pub fn skew(w: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}

/// Rotation of angle `angle` about the unit axis `axis` (Rodrigues' formula).
#[inline]
pub fn axis_angle(axis: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    let k = skew(axis);
    Matrix3::identity() + k * s + k * k * (1.0 - c)
}

/// SO(3) exponential: the rotation `exp([w]×)`.
pub fn exp3(w: &Vector3<f64>) -> Matrix3<f64> {
    let t2 = w.norm_squared();
    let t = t2.sqrt();
    let k = skew(w);
    let (a, b) = if t < SMALL_ANGLE {
        (1.0 - t2 / 6.0, 0.5 - t2 / 24.0)
    } else {
        (t.sin() / t, (1.0 - t.cos()) / t2)
    };
    Matrix3::identity() + k * a + k * k * b
}

/// SO(3) logarithm: the rotation vector `w` with `exp3(w) = R`, `|w| ≤ π`.
///
/// Computed through the unit quaternion of `R`, which is robust at every
/// angle including near π.
pub fn log3(r: &Matrix3<f64>) -> Vector3<f64> {
    let [x, y, z, w] = matrix_to_quaternion(r);
    quaternion_log(w, &Vector3::new(x, y, z))
}

/// Rotation vector of the unit quaternion `(w, v)`.
pub(crate) fn quaternion_log(w: f64, v: &Vector3<f64>) -> Vector3<f64> {
    let (w, v) = if w < 0.0 { (-w, -v) } else { (w, *v) };
    let s = v.norm();
    if s < 1e-12 {
        // angle ≈ 2 s / w
        return v * (2.0 / w);
    }
    let angle = 2.0 * s.atan2(w);
    v * (angle / s)
}

/// Rotation matrix of the unit quaternion `(x, y, z, w)` (Eigen's formula).
pub fn quaternion_to_matrix(x: f64, y: f64, z: f64, w: f64) -> Matrix3<f64> {
    let (tx, ty, tz) = (2.0 * x, 2.0 * y, 2.0 * z);
    let (twx, twy, twz) = (tx * w, ty * w, tz * w);
    let (txx, txy, txz) = (tx * x, ty * x, tz * x);
    let (tyy, tyz, tzz) = (ty * y, tz * y, tz * z);
    Matrix3::new(
        1.0 - (tyy + tzz),
        txy - twz,
        txz + twy,
        txy + twz,
        1.0 - (txx + tzz),
        tyz - twx,
        txz - twy,
        tyz + twx,
        1.0 - (txx + tyy),
    )
}

/// The unit quaternion `[x, y, z, w]` of a rotation matrix, with `w ≥ 0`.
pub fn matrix_to_quaternion(r: &Matrix3<f64>) -> [f64; 4] {
    // Shepperd's method, as Eigen.
    let t = r.trace();
    let (x, y, z, w);
    if t > 0.0 {
        let s = (t + 1.0).sqrt() * 2.0;
        w = 0.25 * s;
        x = (r[(2, 1)] - r[(1, 2)]) / s;
        y = (r[(0, 2)] - r[(2, 0)]) / s;
        z = (r[(1, 0)] - r[(0, 1)]) / s;
    } else if r[(0, 0)] > r[(1, 1)] && r[(0, 0)] > r[(2, 2)] {
        let s = (1.0 + r[(0, 0)] - r[(1, 1)] - r[(2, 2)]).sqrt() * 2.0;
        w = (r[(2, 1)] - r[(1, 2)]) / s;
        x = 0.25 * s;
        y = (r[(0, 1)] + r[(1, 0)]) / s;
        z = (r[(0, 2)] + r[(2, 0)]) / s;
    } else if r[(1, 1)] > r[(2, 2)] {
        let s = (1.0 + r[(1, 1)] - r[(0, 0)] - r[(2, 2)]).sqrt() * 2.0;
        w = (r[(0, 2)] - r[(2, 0)]) / s;
        x = (r[(0, 1)] + r[(1, 0)]) / s;
        y = 0.25 * s;
        z = (r[(1, 2)] + r[(2, 1)]) / s;
    } else {
        let s = (1.0 + r[(2, 2)] - r[(0, 0)] - r[(1, 1)]).sqrt() * 2.0;
        w = (r[(1, 0)] - r[(0, 1)]) / s;
        x = (r[(0, 2)] + r[(2, 0)]) / s;
        y = (r[(1, 2)] + r[(2, 1)]) / s;
        z = 0.25 * s;
    }
    let n = (x * x + y * y + z * z + w * w).sqrt();
    let sign = if w < 0.0 { -1.0 } else { 1.0 };
    [sign * x / n, sign * y / n, sign * z / n, sign * w / n]
}

/// The left Jacobian of SO(3) `V(w)`, and the SE(3) exponential's
/// translation `p = V(w) v`.
fn so3_left_jacobian(w: &Vector3<f64>) -> Matrix3<f64> {
    let t2 = w.norm_squared();
    let t = t2.sqrt();
    let k = skew(w);
    let (a, b) = if t < SMALL_ANGLE {
        (0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0)
    } else {
        ((1.0 - t.cos()) / t2, (t - t.sin()) / (t2 * t))
    };
    Matrix3::identity() + k * a + k * k * b
}

/// Inverse of the left Jacobian of SO(3): `d log3(R)/dt = J_l⁻¹(w) ω` for
/// `Ṙ = [ω]× R`, `w = log3(R)`; also `log6`'s `v = J_l⁻¹(w) p`.
pub fn so3_left_jacobian_inverse(w: &Vector3<f64>) -> Matrix3<f64> {
    let t2 = w.norm_squared();
    let t = t2.sqrt();
    let k = skew(w);
    // The closed form cancels below ~1e-2 rad: use the series there.
    let c = if t < 1e-2 {
        1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0
    } else {
        (1.0 - t * t.sin() / (2.0 * (1.0 - t.cos()))) / t2
    };
    Matrix3::identity() - k * 0.5 + k * k * c
}

/// SE(3) exponential of the twist `[v; w]` (linear then angular).
pub fn exp6(nu: &Vector6<f64>) -> Se3 {
    let v = Vector3::new(nu[0], nu[1], nu[2]);
    let w = Vector3::new(nu[3], nu[4], nu[5]);
    Se3::new(exp3(&w), so3_left_jacobian(&w) * v)
}

/// SE(3) logarithm: the twist `[v; w]` with `exp6([v; w]) = M`.
pub fn log6(m: &Se3) -> Vector6<f64> {
    let w = log3(&m.rotation);
    let v = so3_left_jacobian_inverse(&w) * m.translation;
    Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rand_vec(seed: &mut u64, scale: f64) -> Vector3<f64> {
        let mut next = || {
            *seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((*seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2.0 * scale
        };
        Vector3::new(next(), next(), next())
    }

    #[test]
    fn exp_log_round_trip_so3_and_se3() {
        let mut seed = 1;
        for scale in [1e-8, 1e-5, 1e-3, 0.3, 1.5, 1.8] {
            for _ in 0..50 {
                let w = rand_vec(&mut seed, scale);
                let r = exp3(&w);
                assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-14);
                assert!((log3(&r) - w).norm() < 1e-12 * (1.0 + w.norm()), "{w:?}");
                let v = rand_vec(&mut seed, 1.0);
                let nu = Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z);
                assert!((log6(&exp6(&nu)) - nu).norm() < 1e-11);
            }
        }
    }

    #[test]
    fn log3_near_pi() {
        let axis = Vector3::new(1.0, -2.0, 0.5).normalize();
        for angle in [std::f64::consts::PI - 1e-9, std::f64::consts::PI - 1e-4] {
            let r = axis_angle(&axis, angle);
            let w = log3(&r);
            assert!((exp3(&w) - r).norm() < 1e-9);
            assert!((w.norm() - angle).abs() < 1e-8);
        }
    }

    #[test]
    fn quaternion_round_trip() {
        let mut seed = 3;
        for _ in 0..100 {
            let w = rand_vec(&mut seed, 3.0);
            let r = exp3(&w);
            let [x, y, z, qw] = matrix_to_quaternion(&r);
            assert!((quaternion_to_matrix(x, y, z, qw) - r).norm() < 1e-14);
        }
    }

    #[test]
    fn rpy_matches_axis_composition() {
        let rpy = [0.3, -0.7, 1.1];
        let r = axis_angle(&Vector3::z(), rpy[2])
            * axis_angle(&Vector3::y(), rpy[1])
            * axis_angle(&Vector3::x(), rpy[0]);
        assert!((rpy_to_matrix(rpy) - r).norm() < 1e-15);
    }
}
