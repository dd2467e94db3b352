//! Live latency over iceoryx2, in the style of iceoryx2's benchmarks: two
//! participants pinned to two CPUs and started together, every sample's
//! latency recorded in an hdrhistogram.
//!
//! - [`end_to_end`]: the bench's controller publishes `JointState` at a
//!   rate to the real `revctld` (a child process with a temporary
//!   configuration: unique service names, the chosen wake-up mode) and
//!   receives its `Hypothesis`; latency = receive time − the sample's stamp.
//! - [`transport_floor`]: the same samples, the same services and wake-up
//!   mode, echoed back by a trivial process (`revctl-bench echo`): the
//!   transport's own cost, the floor the end-to-end number is compared to.
//!
//! The bench's side is one thread: it publishes when a sample is due and in
//! between receives (spin: busy-polls; event: waits on the event with a
//! timeout until the next sample is due). Stamps are CLOCK_MONOTONIC ns,
//! taken when the sample is made, as the daemon's `ipc::now_ns`.
//! The services are those of `revctl::ipc`, as revctld opens them, so both
//! sides agree on every quality of service.
//!
//! The files: `session` (the temporary configuration), `drive` (the far
//! end started, the send and receive loops), `end_to_end`, `floor` (the
//! transport floor), `stages` (the `publish` stage's publisher) and
//! [`echo`] (the floor's far end).

mod drive;
pub mod echo;
mod end_to_end;
mod floor;
mod session;
mod stages;

pub use drive::Receiver;
pub use end_to_end::end_to_end;
pub use floor::transport_floor;
pub use session::{wake_name, Session};
pub use stages::StagePublisher;

use revctl::config::Wake;

use crate::stats::Percentiles;

/// What a live run is asked to do.
#[derive(Debug, Clone)]
pub struct LivePlan {
    /// Samples per second.
    pub rate: f64,
    /// Seconds sent before the measurement (window fill, connections).
    pub warmup: f64,
    /// Seconds measured.
    pub seconds: f64,
    /// Wake-up mode of both sides.
    pub wake: Wake,
    /// CPU of the daemon / echo process, CPU of the bench's thread.
    pub cpus: Option<(usize, usize)>,
    /// Window length (s) and hop of the daemon.
    pub window: f64,
    /// A hypothesis every `hop` samples.
    pub hop: usize,
}

/// The result of a live run.
#[derive(Debug)]
pub struct LiveResult {
    /// Latency summary with drops and their breakdown.
    pub summary: Percentiles,
    /// Samples sent in the measured period.
    pub sent: u64,
    /// Achieved send rate over the measured period (Hz).
    pub achieved_rate: f64,
    /// Send slots skipped because the bench's thread was late by more than
    /// one period.
    pub late_slots: u64,
}
