//! The wire format between a robot controller, `revctld` and its clients:
//! fixed-size `#[repr(C)]` payloads carried zero-copy by iceoryx2, the same
//! layout as `daemon/include/revctl_msg.h` for C and C++ controllers.
//!
//! - [`JointState`]: controller → daemon, one per control step.
//! - [`Hypothesis`]: daemon → clients, one per hop of the rolling window.
//! - [`StatusRequest`] / [`Status`]: client ↔ daemon, request-response.
//!
//! Time is CLOCK_MONOTONIC nanoseconds on the wire; the engine gets seconds
//! relative to the first sample of the controller's session.
//!
//! Task names travel once, not per hypothesis: [`Hypothesis::active`] holds
//! indices into the daemon's task pool, whose names the daemon serves in a
//! [`crate::description::Description`] (its own file: robot name,
//! coordinate names, task names and kinds). [`pool_hash`] in every
//! hypothesis and in the status tells a client which description names it,
//! as [`layout_hash`] in every joint state tells the daemon the robot.
//!
//! With the `ipc` feature the payloads derive iceoryx2's `ZeroCopySend`
//! with stable type names (`revctl::JointState`, …); without it they are
//! plain structs and the engine builds without iceoryx2.

#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;

use crate::model::Model;
use crate::task::Pool;

/// Capacity of [`JointState::q`] and [`JointState::v`]: every robot of
/// example-robot-data fits (the largest, tiago_dual, has nq 108), at 2080
/// bytes a sample. A robot with more coordinates is refused up front by
/// [`check_capacity`].
pub const MAX_NQ: usize = 128;
/// Capacity of the per-task arrays of [`Hypothesis`] and [`Status`].
pub const MAX_ACTIVE: usize = 16;
/// [`JointState::flags`] bit: `v` holds valid velocities.
pub const FLAG_VELOCITIES: u32 = 1;
/// [`Hypothesis::flags`]: the window restarted at a task switch.
pub const HYPOTHESIS_SWITCHED: u32 = 1;
/// [`Hypothesis::flags`]: the previous hypothesis, held.
pub const HYPOTHESIS_HELD: u32 = 2;
/// [`Hypothesis::flags`]: the motion is the controller's measured
/// velocities ([`FLAG_VELOCITIES`]), not its differentiated angles.
pub const HYPOTHESIS_MEASURED: u32 = 4;
/// [`StatusRequest::kind`]: ask for the status.
pub const REQUEST_STATUS: u32 = 0;

/// One sample of the robot's joint state, published by the controller.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("revctl::JointState"))]
#[repr(C)]
pub struct JointState {
    /// Sequence number, +1 per sample; going back means the controller restarted.
    pub seq: u64,
    /// CLOCK_MONOTONIC time of the sample (ns).
    pub stamp_ns: u64,
    /// [`layout_hash`] of the controller's robot model.
    pub layout_hash: u64,
    /// Number of valid coordinates in `q` (the model's `nq`).
    pub nq: u32,
    /// Bit 0 ([`FLAG_VELOCITIES`]): `v` holds `nv` valid velocities.
    pub flags: u32,
    /// Configuration, model order (free-flyer `[x y z qx qy qz qw]` first).
    pub q: [f64; MAX_NQ],
    /// Velocity (size `nv`), valid if bit 0 of `flags` is set.
    pub v: [f64; MAX_NQ],
}

/// The rolling hypothesis of the active task set, published every hop.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("revctl::Hypothesis"))]
#[repr(C)]
pub struct Hypothesis {
    /// Sequence number of the hypothesis.
    pub seq: u64,
    /// Stamp of the newest sample used (ns, the controller's clock): latency reference.
    pub stamp_ns: u64,
    /// Stamp of the window's first sample (ns).
    pub window_start_ns: u64,
    /// Stamp of the window's last sample (ns).
    pub window_end_ns: u64,
    /// [`layout_hash`] of the daemon's robot model.
    pub layout_hash: u64,
    /// [`pool_hash`] of the daemon's task pool: `active` indexes it.
    pub pool_hash: u64,
    /// Number of valid entries in `active`, `residues`, `gains`.
    pub n_active: u32,
    /// [`HYPOTHESIS_SWITCHED`]: the window restarted at a task switch since
    /// the previous hypothesis; [`HYPOTHESIS_HELD`]: this repeats the
    /// previous hypothesis (motion converged, or levels being rebuilt).
    pub flags: u32,
    /// Active tasks, indices into the pool, in selection order.
    pub active: [u8; MAX_ACTIVE],
    /// Residue of each active task's behaviour fit (eq. 8).
    pub residues: [f64; MAX_ACTIVE],
    /// Fitted gain (rate, 1/s) of each active task.
    pub gains: [f64; MAX_ACTIVE],
    /// `∫‖q̇‖² dt` over the window.
    pub norm_initial: f64,
    /// `∫‖P q̇‖² dt` after every selection.
    pub norm_final: f64,
    /// Motion norm after each selection step (`n_norms` valid).
    pub norms_after: [f64; MAX_ACTIVE],
    /// Samples in the window.
    pub samples: u32,
    /// Number of valid entries in `norms_after`.
    pub n_norms: u32,
    /// Samples accepted by the daemon so far.
    pub accepted: u64,
    /// Samples rejected so far (every reason).
    pub rejected: u64,
    /// Samples lost so far (sequence gaps: the subscriber buffer overflowed).
    pub dropped: u64,
}

/// A request to the daemon's status service.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("revctl::StatusRequest"))]
#[repr(C)]
pub struct StatusRequest {
    /// [`REQUEST_STATUS`].
    pub kind: u32,
    /// Reserved, 0.
    pub reserved: u32,
}

/// The daemon's state, the answer to a [`StatusRequest`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("revctl::Status"))]
#[repr(C)]
pub struct Status {
    /// CLOCK_MONOTONIC time the daemon started (ns).
    pub up_since_ns: u64,
    /// CLOCK_REALTIME time the daemon started (ns since the Unix epoch).
    pub up_since_unix_ns: u64,
    /// CLOCK_MONOTONIC time of this answer (ns).
    pub now_ns: u64,
    /// The daemon's process id.
    pub pid: u32,
    /// Hop: a hypothesis every `hop` samples.
    pub hop: u32,
    /// [`layout_hash`] of the daemon's robot.
    pub layout_hash: u64,
    /// [`pool_hash`] of the daemon's pool.
    pub pool_hash: u64,
    /// Samples accepted.
    pub accepted: u64,
    /// Rejected: a NaN or infinite coordinate.
    pub rejected_nan: u64,
    /// Rejected: `nq` is not the model's.
    pub rejected_nq: u64,
    /// Rejected: the layout hash is not the model's (another robot).
    pub rejected_layout: u64,
    /// Rejected: the stamp does not increase.
    pub rejected_time: u64,
    /// Rejected: anything else (e.g. a non-unit quaternion).
    pub rejected_other: u64,
    /// Samples lost (sequence gaps).
    pub dropped: u64,
    /// Samples filled in: the free slots of stamp steps that span several
    /// periods (more than 1.5), on the line between their neighbours
    /// (`Stream::filled`).
    pub filled: u64,
    /// Controller sessions seen (a restart starts a new one).
    pub sessions: u64,
    /// Hypotheses published.
    pub hypotheses: u64,
    /// CLOCK_MONOTONIC stamp of the newest accepted sample (ns), 0 if none.
    pub last_sample_ns: u64,
    /// Window length (s).
    pub window_s: f64,
    /// Sample rate over the last samples (Hz), 0 if no recent samples.
    pub rate_hz: f64,
    /// Latency percentiles (µs) over the last `latency_count` hypotheses:
    /// publish time of the hypothesis − stamp of its newest sample.
    pub latency_p50_us: f64,
    /// 99th percentile of the latency (µs).
    pub latency_p99_us: f64,
    /// Maximum latency (µs) over the same hypotheses.
    pub latency_max_us: f64,
    /// Processing time per hypothesis, median (µs): the pushes of the hop's
    /// samples (per-sample caches) plus the selection.
    pub hop_p50_us: f64,
    /// Processing time per hypothesis, 99th percentile (µs).
    pub hop_p99_us: f64,
    /// Hypotheses the percentiles are computed over.
    pub latency_count: u32,
    /// Number of valid entries in `active`.
    pub n_active: u32,
    /// The current hypothesis (pool indices, selection order).
    pub active: [u8; MAX_ACTIVE],
}

/// A robot whose configuration or velocity does not fit in a [`JointState`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "robot '{robot}' has nq {nq} and nv {nv}: more than the wire format's {capacity} coordinates (JointState, MAX_NQ)"
)]
pub struct CapacityError {
    /// The model's name.
    pub robot: String,
    /// Its configuration size.
    pub nq: usize,
    /// Its velocity size.
    pub nv: usize,
    /// [`MAX_NQ`].
    pub capacity: usize,
}

/// Checks that a model's configuration and velocity fit in a
/// [`JointState`]: the daemon and every publisher call it before the first
/// sample, so that a robot too large for the wire is a clear error, not a
/// stream of rejected samples.
pub fn check_capacity(model: &Model) -> Result<(), CapacityError> {
    if model.nq > MAX_NQ || model.nv > MAX_NQ {
        return Err(CapacityError {
            robot: model.name.clone(),
            nq: model.nq,
            nv: model.nv,
            capacity: MAX_NQ,
        });
    }
    Ok(())
}

impl JointState {
    /// An all-zero sample.
    pub const ZERO: JointState = JointState {
        seq: 0,
        stamp_ns: 0,
        layout_hash: 0,
        nq: 0,
        flags: 0,
        q: [0.0; MAX_NQ],
        v: [0.0; MAX_NQ],
    };

    /// A sample of configuration `q` and optional velocity `v`; `None` if
    /// either does not fit in [`MAX_NQ`].
    pub fn new(
        seq: u64,
        stamp_ns: u64,
        layout_hash: u64,
        q: &[f64],
        v: Option<&[f64]>,
    ) -> Option<JointState> {
        if q.len() > MAX_NQ || v.is_some_and(|v| v.len() > MAX_NQ) {
            return None;
        }
        let mut s = JointState {
            seq,
            stamp_ns,
            layout_hash,
            nq: q.len() as u32,
            ..JointState::ZERO
        };
        s.q[..q.len()].copy_from_slice(q);
        if let Some(v) = v {
            s.v[..v.len()].copy_from_slice(v);
            s.flags |= FLAG_VELOCITIES;
        }
        Some(s)
    }

    /// The valid coordinates (`nq` clamped to the capacity).
    pub fn positions(&self) -> &[f64] {
        &self.q[..(self.nq as usize).min(MAX_NQ)]
    }

    /// Whether `v` holds valid velocities.
    pub fn has_velocities(&self) -> bool {
        self.flags & FLAG_VELOCITIES != 0
    }
}

impl Hypothesis {
    /// An all-zero hypothesis.
    pub const ZERO: Hypothesis = Hypothesis {
        seq: 0,
        stamp_ns: 0,
        window_start_ns: 0,
        window_end_ns: 0,
        layout_hash: 0,
        pool_hash: 0,
        n_active: 0,
        flags: 0,
        active: [0; MAX_ACTIVE],
        residues: [0.0; MAX_ACTIVE],
        gains: [0.0; MAX_ACTIVE],
        norm_initial: 0.0,
        norm_final: 0.0,
        norms_after: [0.0; MAX_ACTIVE],
        samples: 0,
        n_norms: 0,
        accepted: 0,
        rejected: 0,
        dropped: 0,
    };

    /// The active tasks (pool indices, selection order).
    pub fn active(&self) -> &[u8] {
        &self.active[..(self.n_active as usize).min(MAX_ACTIVE)]
    }

    /// The residues of the active tasks.
    pub fn residues(&self) -> &[f64] {
        &self.residues[..(self.n_active as usize).min(MAX_ACTIVE)]
    }

    /// The gains of the active tasks.
    pub fn gains(&self) -> &[f64] {
        &self.gains[..(self.n_active as usize).min(MAX_ACTIVE)]
    }

    /// The motion norms after each selection.
    pub fn norms_after(&self) -> &[f64] {
        &self.norms_after[..(self.n_norms as usize).min(MAX_ACTIVE)]
    }
}

impl Status {
    /// An all-zero status.
    pub const ZERO: Status = Status {
        up_since_ns: 0,
        up_since_unix_ns: 0,
        now_ns: 0,
        pid: 0,
        hop: 0,
        layout_hash: 0,
        pool_hash: 0,
        accepted: 0,
        rejected_nan: 0,
        rejected_nq: 0,
        rejected_layout: 0,
        rejected_time: 0,
        rejected_other: 0,
        dropped: 0,
        filled: 0,
        sessions: 0,
        hypotheses: 0,
        last_sample_ns: 0,
        window_s: 0.0,
        rate_hz: 0.0,
        latency_p50_us: 0.0,
        latency_p99_us: 0.0,
        latency_max_us: 0.0,
        hop_p50_us: 0.0,
        hop_p99_us: 0.0,
        latency_count: 0,
        n_active: 0,
        active: [0; MAX_ACTIVE],
    };

    /// The current hypothesis (pool indices).
    pub fn active(&self) -> &[u8] {
        &self.active[..(self.n_active as usize).min(MAX_ACTIVE)]
    }

    /// Samples rejected, every reason.
    pub fn rejected(&self) -> u64 {
        self.rejected_nan
            + self.rejected_nq
            + self.rejected_layout
            + self.rejected_time
            + self.rejected_other
    }

    /// The rejected samples in words, as `revctl status` and the live view
    /// show them: `"3 (nan 1, nq 0, layout 2, time 0, other 0)"`.
    pub fn rejected_by_reason(&self) -> String {
        format!(
            "{} (nan {}, nq {}, layout {}, time {}, other {})",
            self.rejected(),
            self.rejected_nan,
            self.rejected_nq,
            self.rejected_layout,
            self.rejected_time,
            self.rejected_other
        )
    }
}

/// 64-bit FNV-1a of `bytes`.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The layout hash of a robot: FNV-1a 64 of its coordinate names in model
/// order joined by `'\n'` (`root.x\nroot.y\n…`). A controller built for
/// another robot, or with its joints in another order, gets another hash.
pub fn layout_hash(model: &Model) -> u64 {
    fnv1a64(model.coordinate_names.join("\n").as_bytes())
}

/// The pool hash: FNV-1a 64 of one line per task, in pool order,
/// `name kind dim frame…` (frame names of the model), joined by `'\n'`.
pub fn pool_hash(model: &Model, pool: &Pool) -> u64 {
    let lines: Vec<String> = pool
        .tasks
        .iter()
        .map(|t| {
            let mut line = format!("{} {} {}", t.name, t.kind, t.dim);
            for &f in t.frames() {
                line.push(' ');
                line.push_str(&model.frame(f).name);
            }
            line
        })
        .collect();
    fnv1a64(lines.join("\n").as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejected_by_reason_names_each_count_after_the_total() {
        let s = Status {
            rejected_nan: 1,
            rejected_layout: 2,
            rejected_other: 4,
            ..Status::ZERO
        };
        assert_eq!(
            s.rejected_by_reason(),
            "7 (nan 1, nq 0, layout 2, time 0, other 4)"
        );
    }

    #[test]
    fn fnv1a64_reference_values() {
        // Test vectors of the FNV reference (draft-eastlake-fnv).
        assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x8594_4171_f739_67e8);
    }

    #[test]
    fn joint_state_round_trips_positions() {
        let q: Vec<f64> = (0..37).map(f64::from).collect();
        let s = JointState::new(3, 10, 7, &q, None).unwrap();
        assert_eq!(s.positions(), q.as_slice());
        assert!(!s.has_velocities());
        assert!(JointState::new(0, 0, 0, &[0.0; MAX_NQ + 1], None).is_none());
    }

    /// A chain of `n` revolute joints on a free-flyer (nq `n + 7`).
    fn chain(n: usize) -> Model {
        let mut urdf = String::from("<robot name=\"chain\"><link name=\"l0\"/>");
        for i in 1..=n {
            urdf.push_str(&format!(
                r#"<link name="l{i}"/><joint name="j{i}" type="continuous"><parent link="l{}"/><child link="l{i}"/></joint>"#,
                i - 1
            ));
        }
        urdf.push_str("</robot>");
        Model::from_urdf_str(&urdf, true).unwrap()
    }

    #[test]
    fn a_robot_larger_than_the_wire_is_refused_naming_the_capacity() {
        check_capacity(&chain(MAX_NQ - 7)).unwrap();
        let e = check_capacity(&chain(MAX_NQ - 6)).unwrap_err();
        assert_eq!(
            e,
            CapacityError {
                robot: "chain".into(),
                nq: MAX_NQ + 1,
                nv: MAX_NQ,
                capacity: MAX_NQ
            }
        );
        assert_eq!(
            e.to_string(),
            "robot 'chain' has nq 129 and nv 128: more than the wire format's 128 coordinates (JointState, MAX_NQ)"
        );
        // what fits the check fits a sample
        let m = chain(MAX_NQ - 7);
        let q = crate::model::neutral(&m);
        let v = vec![0.0; m.nv];
        assert!(JointState::new(0, 0, layout_hash(&m), &q, Some(&v)).is_some());
    }
}
