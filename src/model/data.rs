//! Per-sample workspace of the kinematic algorithms, allocated once per model.

use nalgebra::Vector3;

use super::{Model, Se3};

/// Buffers the kinematic algorithms write; create one per model with
/// [`Data::new`] and reuse it for every configuration (no allocation after).
#[derive(Debug, Clone)]
pub struct Data {
    /// World placement of every joint frame (`oMi` in Pinocchio).
    pub(crate) omi: Vec<Se3>,
    /// For every velocity column, the world twist it produces per unit rate,
    /// as (linear velocity of the point at the world origin, angular velocity).
    pub(crate) motion: Vec<(Vector3<f64>, Vector3<f64>)>,
    /// Mass of the subtree rooted at each joint.
    pub(crate) subtree_mass: Vec<f64>,
    /// Mass-weighted sum of the world centres of mass of each subtree.
    pub(crate) subtree_moment: Vec<Vector3<f64>>,
    /// Configuration with the free-flyer quaternion normalised.
    pub(crate) q: Vec<f64>,
}

impl Data {
    /// Allocates the workspace of a model.
    pub fn new(model: &Model) -> Self {
        let nj = model.joints.len();
        Self {
            omi: vec![Se3::identity(); nj],
            motion: vec![(Vector3::zeros(), Vector3::zeros()); model.nv],
            subtree_mass: vec![0.0; nj],
            subtree_moment: vec![Vector3::zeros(); nj],
            q: vec![0.0; model.nq],
        }
    }
}
