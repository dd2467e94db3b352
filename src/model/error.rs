//! Errors of model building and of per-configuration algorithms.

/// What went wrong building a model or evaluating it at a configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// The URDF text could not be parsed (malformed or truncated XML, bad attribute).
    #[error("malformed URDF: {message}")]
    Urdf {
        /// Parser's message.
        message: String,
    },
    /// A joint kind revolute/continuous/prismatic/fixed does not cover.
    #[error("joint '{joint}': unsupported {what}")]
    UnsupportedJoint {
        /// Joint name.
        joint: String,
        /// What is unsupported (e.g. "joint type planar", "mimic joint").
        what: String,
    },
    /// A joint refers to a link that does not exist.
    #[error("joint '{joint}': unknown link '{link}'")]
    UnknownLink {
        /// Joint name.
        joint: String,
        /// Missing link name.
        link: String,
    },
    /// A link is the child of two joints, or a joint closes a loop.
    #[error("joint '{joint}': closes a kinematic loop (link '{link}' already has a parent)")]
    ClosedLoop {
        /// Joint name.
        joint: String,
        /// Link with two parents.
        link: String,
    },
    /// The tree has no root, or several.
    #[error("URDF must have exactly one root link, found {roots:?}")]
    Roots {
        /// Links with no parent joint.
        roots: Vec<String>,
    },
    /// Two links or two joints share a name.
    #[error("duplicate {what} name '{name}'")]
    Duplicate {
        /// "link" or "joint".
        what: &'static str,
        /// The repeated name.
        name: String,
    },
    /// A joint's limits or axis are unusable.
    #[error("joint '{joint}': {problem}")]
    InvalidJoint {
        /// Joint name.
        joint: String,
        /// What is wrong.
        problem: String,
    },
    /// A link's inertial is unusable.
    #[error("link '{link}': {problem}")]
    InvalidInertial {
        /// Link name.
        link: String,
        /// What is wrong.
        problem: String,
    },
    /// No frame of this name.
    #[error("unknown frame '{frame}'")]
    UnknownFrame {
        /// Requested name.
        frame: String,
    },
    /// A vector of the wrong length.
    #[error("{what} has {got} values, the model needs {expected}")]
    SizeMismatch {
        /// Which vector ("configuration", "velocity").
        what: &'static str,
        /// Required length.
        expected: usize,
        /// Given length.
        got: usize,
    },
    /// A NaN or infinity in a configuration or velocity.
    #[error("{what} coordinate {index} ('{coordinate}') is not finite ({value})")]
    NonFinite {
        /// Which vector.
        what: &'static str,
        /// Index of the coordinate.
        index: usize,
        /// Its name.
        coordinate: String,
        /// The value.
        value: f64,
    },
    /// The free-flyer quaternion is not of unit norm.
    #[error("joint '{joint}': quaternion norm is {norm}, expected 1 (tolerance 1e-6)")]
    NonUnitQuaternion {
        /// Joint name.
        joint: String,
        /// Its norm.
        norm: f64,
    },
}
