//! revctl — reverse-control task recognition for humanoid robots.
//!
//! The engine: pure computation, no I/O besides parsing text handed to it.
//! docs/architecture.md gives the data flow and the layers; docs/algorithm.md
//! the mapping onto the paper.
#![warn(missing_docs)]

pub mod bag;
pub mod config;
pub mod description;
#[cfg(feature = "ipc")]
pub mod ipc;
pub mod limits;
pub mod linalg;
#[cfg(feature = "cli")]
pub mod load;
pub mod model;
pub mod msg;
pub mod noise;
#[cfg(feature = "cli")]
pub mod process;
pub mod recognize;
pub mod recording;
pub mod robot;
pub mod sot;
pub mod srdf;
pub mod stats;
pub mod task;
pub mod text;
pub mod timeline;
#[cfg(feature = "cli")]
pub mod usage;
pub mod window;
