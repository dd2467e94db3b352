//! Errors of model building and of per-configuration algorithms.

/// What went wrong building a model or evaluating it at a configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// The URDF text is not well-formed XML (truncated, unclosed or
    /// mismatched tags, a bad attribute), or its root is not one `<robot>`.
    #[error("malformed URDF at line {line}: {problem}")]
    Xml {
        /// Line (from 1) where the reader stopped.
        line: usize,
        /// What is wrong, as the XML reader says.
        problem: String,
    },
    /// An element the model is built from lacks an attribute or a child
    /// element, or holds a value that is not a number or not a joint type.
    #[error("URDF line {line}: {element}: {problem}")]
    Element {
        /// Line (from 1) of the element's opening tag.
        line: usize,
        /// The element, named by its link or joint (`joint 'knee', <limit>`).
        element: String,
        /// What is wrong (`lower="x" is not a number`).
        problem: String,
    },
    /// The URDF text is longer than the reader takes
    /// ([`MAX_URDF_BYTES`](crate::model::MAX_URDF_BYTES)).
    #[error("URDF of {bytes} bytes is larger than the limit of {limit} bytes")]
    TooLarge {
        /// Length of the text.
        bytes: usize,
        /// The limit.
        limit: usize,
    },
    /// Elements nest deeper than the reader follows
    /// ([`MAX_URDF_DEPTH`](crate::model::MAX_URDF_DEPTH)).
    #[error("URDF line {line}: elements nest deeper than the limit of {limit} levels")]
    TooDeep {
        /// Line of the first element past the limit.
        line: usize,
        /// The limit.
        limit: usize,
    },
    /// More links or joints than the reader takes
    /// ([`MAX_URDF_LINKS`](crate::model::MAX_URDF_LINKS)).
    #[error("URDF line {line}: more than the limit of {limit} {what}s")]
    TooMany {
        /// "link" or "joint".
        what: &'static str,
        /// Line of the first one past the limit.
        line: usize,
        /// The limit.
        limit: usize,
    },
    /// A joint type other than revolute, continuous, prismatic or fixed
    /// below the root.
    #[error("joint '{joint}': unsupported {what}")]
    UnsupportedJoint {
        /// Joint name.
        joint: String,
        /// What is unsupported (e.g. "joint type planar inside the tree").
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
