//! The linear algebra shared by the generator (`sot`), the batch recogniser
//! (`recognize`) and the streaming one (`window`): one implementation of
//! each, one singular-value threshold.
//!
//! - [`pseudo_inverse`]: `A⁺` with an absolute threshold, optionally damped;
//! - [`Projector`]: the augmented null-space projector of eq. (4) as an
//!   orthonormal basis of the selected rows, and [`basis`], its flat,
//!   allocation-free form for the per-sample caches;
//! - [`symmetric_eigen`]: small symmetric eigen-problems (Jacobi);
//! - [`minimize`]: bounded 1-D minimisation (grid, then golden section).
//!
//! **The threshold.** A singular value of `Jᵢ Pᴬ` at or below
//! [`SINGULAR_VALUE_THRESHOLD`] is a direction already projected out (or a
//! task in conflict with those above it) and is dropped. It is absolute, in
//! the Jacobian's units (m/rad, rad/rad): a relative threshold would
//! re-inflate directions that earlier projections left at rounding level
//! (1e-12 and below), while the real directions of the shipped tasks have
//! singular values above 1e-3.

pub mod basis;
pub mod minimize;
mod projector;
mod pseudo_inverse;
pub mod symmetric_eigen;

pub use projector::{Added, Projector};
pub use pseudo_inverse::{pseudo_inverse, PinvSettings};

/// The default absolute singular-value threshold of every pseudo-inverse
/// and projector (see the module documentation).
pub const SINGULAR_VALUE_THRESHOLD: f64 = 1e-6;
