//! From received joint states to the engine's stream: layout and size
//! checks, controller sessions (a restart resets the window), drop and
//! rejection counters. No transport and no clock here: the loop in
//! `serve.rs` hands in each sample with its publisher's id.

use revctl::model::ModelError;
use revctl::msg::{self, JointState};
use revctl::window::{SampleError, Stream};

/// A stamp jump larger than this (ns) means the controller restarted.
pub const SESSION_GAP_NS: u64 = 1_000_000_000;

/// Why a sample was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reject {
    /// A NaN or infinite coordinate.
    Nan,
    /// `nq` is not the model's.
    Nq,
    /// Layout hash of another robot.
    Layout,
    /// The stamp does not increase.
    Time,
    /// Anything else (non-unit quaternion, a coordinate far outside its
    /// range, …).
    Other,
}

impl Reject {
    /// Every reason, in the order of the status' counters.
    pub const ALL: [Reject; 5] = [
        Reject::Nan,
        Reject::Nq,
        Reject::Layout,
        Reject::Time,
        Reject::Other,
    ];

    /// The reason's name in logs and JSON.
    pub fn name(self) -> &'static str {
        match self {
            Reject::Nan => "nan",
            Reject::Nq => "nq",
            Reject::Layout => "layout",
            Reject::Time => "time",
            Reject::Other => "other",
        }
    }

    fn of(e: &SampleError) -> Reject {
        match e {
            SampleError::TimeNotIncreasing { .. } => Reject::Time,
            SampleError::Model(ModelError::NonFinite { .. }) => Reject::Nan,
            SampleError::Model(ModelError::SizeMismatch { .. }) => Reject::Nq,
            _ => Reject::Other,
        }
    }
}

/// What became of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// In the window.
    Accepted {
        /// It started a new controller session (the window was reset).
        new_session: bool,
    },
    /// Refused, the stream unchanged.
    Rejected(Reject),
}

/// One value per [`Reject`] reason (a count, whether it was logged).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ByReason<T> {
    /// [`Reject::Nan`].
    pub nan: T,
    /// [`Reject::Nq`].
    pub nq: T,
    /// [`Reject::Layout`].
    pub layout: T,
    /// [`Reject::Time`].
    pub time: T,
    /// [`Reject::Other`].
    pub other: T,
}

impl<T> std::ops::Index<Reject> for ByReason<T> {
    type Output = T;

    fn index(&self, r: Reject) -> &T {
        match r {
            Reject::Nan => &self.nan,
            Reject::Nq => &self.nq,
            Reject::Layout => &self.layout,
            Reject::Time => &self.time,
            Reject::Other => &self.other,
        }
    }
}

impl<T> std::ops::IndexMut<Reject> for ByReason<T> {
    fn index_mut(&mut self, r: Reject) -> &mut T {
        match r {
            Reject::Nan => &mut self.nan,
            Reject::Nq => &mut self.nq,
            Reject::Layout => &mut self.layout,
            Reject::Time => &mut self.time,
            Reject::Other => &mut self.other,
        }
    }
}

/// Counters, by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Samples in the window.
    pub accepted: u64,
    /// Rejected, by reason.
    pub rejected: ByReason<u64>,
    /// Lost: sequence gaps of the session's publisher.
    pub dropped: u64,
    /// Controller sessions.
    pub sessions: u64,
}

impl Counters {
    /// Rejected, every reason.
    pub fn rejected_total(&self) -> u64 {
        Reject::ALL.iter().map(|&r| self.rejected[r]).sum()
    }

    fn reject(&mut self, r: Reject) {
        self.rejected[r] += 1;
    }
}

#[derive(Debug, Clone, Copy)]
struct Session {
    publisher: u128,
    origin_ns: u64,
    last_seq: u64,
    last_stamp_ns: u64,
}

/// The daemon's view of the controller feeding the stream.
#[derive(Debug)]
pub struct Ingest {
    stream: Stream,
    layout_hash: u64,
    pool_hash: u64,
    /// Per coordinate: the values accepted (`revctl::limits::coordinate_limit`).
    ranges: Vec<revctl::limits::Limit>,
    session: Option<Session>,
    counters: Counters,
    newest_stamp_ns: u64,
    since_hypothesis: usize,
}

impl Ingest {
    /// Around a stream (whose own hop is not used: see [`Ingest::due`]).
    pub fn new(stream: Stream) -> Ingest {
        let layout_hash = msg::layout_hash(stream.model());
        let pool_hash = msg::pool_hash(stream.model(), stream.pool());
        let model = stream.model();
        let ranges = (0..model.nq)
            .map(|c| revctl::limits::coordinate_limit(model, c))
            .collect();
        Ingest {
            stream,
            layout_hash,
            pool_hash,
            ranges,
            session: None,
            counters: Counters::default(),
            newest_stamp_ns: 0,
            since_hypothesis: 0,
        }
    }

    /// The robot's layout hash.
    pub fn layout_hash(&self) -> u64 {
        self.layout_hash
    }

    /// The pool's hash.
    pub fn pool_hash(&self) -> u64 {
        self.pool_hash
    }

    /// Counters so far.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// Samples the stream filled in over stamp steps that span several
    /// periods, since the daemon started ([`Stream::filled`]).
    pub fn filled(&self) -> u64 {
        self.stream.filled()
    }

    /// Stamp of the newest accepted sample (ns), 0 if none.
    pub fn newest_stamp_ns(&self) -> u64 {
        self.newest_stamp_ns
    }

    /// Takes one sample from publisher `publisher`.
    pub fn push(&mut self, publisher: u128, s: &JointState) -> Verdict {
        let model_nq = self.stream.model().nq;
        if s.layout_hash != self.layout_hash {
            self.advance_seq(publisher, s.seq);
            return self.rejected(Reject::Layout);
        }
        if s.nq as usize != model_nq {
            self.advance_seq(publisher, s.seq);
            return self.rejected(Reject::Nq);
        }
        // Finite but far outside its range (NaN is the stream's to refuse).
        let out_of_range = s
            .positions()
            .iter()
            .zip(&self.ranges)
            .any(|(&x, r)| x.is_finite() && !r.contains(x));
        if out_of_range {
            self.advance_seq(publisher, s.seq);
            return self.rejected(Reject::Other);
        }
        let restart = match &self.session {
            None => true,
            Some(x) => {
                x.publisher != publisher
                    || s.seq <= x.last_seq
                    || s.stamp_ns > x.last_stamp_ns.saturating_add(SESSION_GAP_NS)
            }
        };
        if restart {
            self.stream.reset();
            self.since_hypothesis = 0;
            self.counters.sessions += 1;
            self.session = Some(Session {
                publisher,
                origin_ns: s.stamp_ns,
                last_seq: s.seq,
                last_stamp_ns: s.stamp_ns,
            });
        } else {
            self.advance_seq(publisher, s.seq);
        }
        let session = self.session.as_mut().expect("session");
        let t = (s.stamp_ns as i128 - session.origin_ns as i128) as f64 * 1e-9;
        // the actuated joints' velocities, if the controller measures them
        let model = self.stream.model();
        let velocities = s
            .has_velocities()
            .then(|| &s.v[model.actuated_idx_v()..model.nv.min(s.v.len())]);
        match self.stream.push_state(t, s.positions(), velocities) {
            Ok(_) => {
                session.last_stamp_ns = s.stamp_ns;
                self.newest_stamp_ns = s.stamp_ns;
                self.counters.accepted += 1;
                self.since_hypothesis += 1;
                Verdict::Accepted {
                    new_session: restart,
                }
            }
            Err(e) => self.rejected(Reject::of(&e)),
        }
    }

    fn rejected(&mut self, r: Reject) -> Verdict {
        self.counters.reject(r);
        Verdict::Rejected(r)
    }

    /// Counts a gap in the session publisher's sequence as drops.
    fn advance_seq(&mut self, publisher: u128, seq: u64) {
        if let Some(x) = self.session.as_mut() {
            if x.publisher == publisher && seq > x.last_seq {
                self.counters.dropped += seq - x.last_seq - 1;
                x.last_seq = seq;
            }
        }
    }

    /// Whether a hypothesis is due: `hop` samples accepted since the last one.
    pub fn due(&self, hop: usize) -> bool {
        self.since_hypothesis >= hop.max(1)
    }

    /// Does the next sample's work that does not need it (its Jacobians,
    /// projector chain, bounded rebuild, fit-block merge: `Stream::prepare`),
    /// while waiting; it stops between steps once `waiting()` says a
    /// sample has come (`Stream::prepare_until`).
    pub fn prepare(&mut self, waiting: impl FnMut() -> bool) {
        self.stream.prepare_until(waiting);
    }

    /// Runs the selection over the window; the hypothesis on the wire
    /// (counters and hashes filled in), or `None` while the window is too short.
    pub fn hypothesis(&mut self, seq: u64) -> Option<msg::Hypothesis> {
        self.since_hypothesis = 0;
        let origin = self.session?.origin_ns;
        let h = self.stream.hypothesis()?;
        let mut m = revctl::ipc::encode_hypothesis(&h, seq, self.newest_stamp_ns, origin);
        m.layout_hash = self.layout_hash;
        m.pool_hash = self.pool_hash;
        m.accepted = self.counters.accepted;
        m.rejected = self.counters.rejected_total();
        m.dropped = self.counters.dropped;
        Some(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use revctl::robot::Robot;
    use revctl::task::Pool;
    use revctl::window::StreamSettings;

    fn ingest() -> (Ingest, Vec<f64>) {
        let robot = Robot::hrp2();
        let pool = Pool::humanoid(&robot.model).unwrap();
        let q = robot.posture("half_sitting").unwrap().to_vec();
        let settings = StreamSettings {
            hop: usize::MAX,
            ..StreamSettings::default()
        };
        (Ingest::new(Stream::new(robot.model, pool, settings)), q)
    }

    fn sample(i: &Ingest, seq: u64, stamp_ns: u64, q: &[f64]) -> JointState {
        JointState::new(seq, stamp_ns, i.layout_hash(), q, None).unwrap()
    }

    const MS5: u64 = 5_000_000;

    #[test]
    fn faults_are_counted_by_reason() {
        let (mut i, q) = ingest();
        for k in 0..3 {
            let s = sample(&i, k, 1_000 + k * MS5, &q);
            assert!(matches!(i.push(1, &s), Verdict::Accepted { .. }));
        }
        let mut nan = q.clone();
        nan[10] = f64::NAN;
        let s = sample(&i, 3, 1_000 + 3 * MS5, &nan);
        assert_eq!(i.push(1, &s), Verdict::Rejected(Reject::Nan));
        let s = sample(&i, 4, 1_000 + 4 * MS5, &q[..q.len() - 1]);
        assert_eq!(i.push(1, &s), Verdict::Rejected(Reject::Nq));
        let mut s = sample(&i, 5, 1_000 + 5 * MS5, &q);
        s.layout_hash ^= 1;
        assert_eq!(i.push(1, &s), Verdict::Rejected(Reject::Layout));
        let s = sample(&i, 6, 1_000 + MS5, &q);
        assert_eq!(i.push(1, &s), Verdict::Rejected(Reject::Time));
        let mut far = q.clone();
        far[12] = 1e300;
        let s = sample(&i, 7, 1_000 + 7 * MS5, &far);
        assert_eq!(i.push(1, &s), Verdict::Rejected(Reject::Other));
        let s = sample(&i, 8, 1_000 + 8 * MS5, &q);
        assert_eq!(i.push(1, &s), Verdict::Accepted { new_session: false });
        let c = i.counters();
        assert_eq!(c.accepted, 4);
        let one_each = ByReason {
            nan: 1,
            nq: 1,
            layout: 1,
            time: 1,
            other: 1,
        };
        assert_eq!(c.rejected, one_each);
        assert_eq!(c.dropped, 0);
        assert_eq!(c.sessions, 1);
    }

    /// `FLAG_VELOCITIES`: the velocities after the free-flyer's go to the
    /// stream as measured ones; a NaN among them is refused as a NaN.
    #[test]
    fn measured_velocities_are_used_and_checked() {
        let (mut i, q) = ingest();
        let nv = i.stream.model().nv;
        let mut v = vec![0.0; nv];
        let with = |i: &Ingest, seq: u64, v: &[f64]| {
            JointState::new(seq, 1_000 + seq * MS5, i.layout_hash(), &q, Some(v)).unwrap()
        };
        // a still robot: no noise in either, the velocities are the motion
        for seq in 0..12 {
            let s = with(&i, seq, &v);
            assert!(matches!(i.push(1, &s), Verdict::Accepted { .. }));
        }
        assert!(i.stream.measured_velocities());
        v[nv - 1] = f64::NAN;
        assert_eq!(i.push(1, &with(&i, 12, &v)), Verdict::Rejected(Reject::Nan));
        // the free-flyer's velocity is not used: not checked either
        v[nv - 1] = 0.0;
        v[0] = f64::NAN;
        let s = with(&i, 13, &v);
        assert!(matches!(i.push(1, &s), Verdict::Accepted { .. }));
        let s = sample(&i, 14, 1_000 + 14 * MS5, &q);
        assert!(matches!(i.push(1, &s), Verdict::Accepted { .. }));
        assert!(!i.stream.measured_velocities());
    }

    /// One sample on the wire: a good one with some fields replaced, or
    /// arbitrary bytes.
    #[derive(Debug, Clone)]
    enum Wire {
        /// A good sample of publisher `.0` (0..3), `.1` periods after the
        /// start, with `.2` edits.
        Edited(u8, u32, Vec<Field>),
        /// 1056 arbitrary bytes.
        Bytes(Vec<u8>),
    }

    #[derive(Debug, Clone)]
    enum Field {
        Seq(u64),
        Stamp(u64),
        Layout(u64),
        Nq(u32),
        Flags(u32),
        /// Coordinate `.0 % 64` set to the bits `.1`.
        Q(u8, u64),
        /// Coordinate `.0 % nq` moved by `.1` (rad or m).
        Nudge(u8, f64),
        V(u8, u64),
    }

    fn field() -> impl proptest::strategy::Strategy<Value = Field> {
        use proptest::prelude::*;
        prop_oneof![
            1 => any::<u64>().prop_map(Field::Seq),
            1 => any::<u64>().prop_map(Field::Stamp),
            1 => any::<u64>().prop_map(Field::Layout),
            1 => prop_oneof![any::<u32>(), 30u32..45].prop_map(Field::Nq),
            1 => any::<u32>().prop_map(Field::Flags),
            3 => (any::<u8>(), any::<u64>()).prop_map(|(i, b)| Field::Q(i, b)),
            3 => (any::<u8>(), -0.5f64..0.5).prop_map(|(i, d)| Field::Nudge(i, d)),
            1 => (any::<u8>(), any::<u64>()).prop_map(|(i, b)| Field::V(i, b)),
        ]
    }

    fn wire() -> impl proptest::strategy::Strategy<Value = Wire> {
        use proptest::prelude::*;
        prop_oneof![
            8 => (0u8..3, 0u32..400, proptest::collection::vec(field(), 0..3))
                .prop_map(|(p, k, f)| Wire::Edited(p, k, f)),
            1 => proptest::collection::vec(any::<u8>(), std::mem::size_of::<JointState>())
                .prop_map(Wire::Bytes),
        ]
    }

    fn decode(i: &Ingest, q: &[f64], w: &Wire) -> (u128, JointState) {
        match w {
            Wire::Bytes(b) => {
                assert_eq!(b.len(), std::mem::size_of::<JointState>());
                // SAFETY: JointState is #[repr(C)] of integers and floats
                // only, for which every bit pattern is a value; the buffer
                // has its size, and the read is unaligned.
                (9, unsafe { std::ptr::read_unaligned(b.as_ptr().cast()) })
            }
            Wire::Edited(p, k, fields) => {
                let mut s = sample(i, u64::from(*k), 1_000 + u64::from(*k) * MS5, q);
                for f in fields {
                    match *f {
                        Field::Seq(x) => s.seq = x,
                        Field::Stamp(x) => s.stamp_ns = x,
                        Field::Layout(x) => s.layout_hash = x,
                        Field::Nq(x) => s.nq = x,
                        Field::Flags(x) => s.flags = x,
                        Field::Q(c, b) => s.q[usize::from(c) % msg::MAX_NQ] = f64::from_bits(b),
                        Field::Nudge(c, d) => s.q[usize::from(c) % q.len()] += d,
                        Field::V(c, b) => s.v[usize::from(c) % msg::MAX_NQ] = f64::from_bits(b),
                    }
                }
                (u128::from(*p), s)
            }
        }
    }

    /// The wire decoder fuzzed: arbitrary samples (every field, nq, flags,
    /// stamps; arbitrary bytes) from up to three publishers never panic,
    /// each is accepted or rejected and counted, an accepted one is a valid
    /// configuration in range, and a hypothesis can always be asked for.
    #[test]
    fn arbitrary_samples_are_accepted_or_rejected_never_a_panic() {
        use proptest::test_runner::{Config, TestRunner};
        let robot = Robot::hrp2();
        let model = robot.model.clone();
        let ranges: Vec<_> = (0..model.nq)
            .map(|c| revctl::limits::coordinate_limit(&model, c))
            .collect();
        let cases: u32 = std::env::var("REVCTL_FUZZ_CASES")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(5_000);
        let t0 = std::time::Instant::now();
        let accepted_total = std::cell::Cell::new(0usize);
        let mut runner = TestRunner::new(Config {
            cases,
            failure_persistence: None,
            ..Config::default()
        });
        let strategy = proptest::collection::vec(wire(), 1..40);
        runner
            .run(&strategy, |samples| {
                let (mut i, q) = ingest();
                for (n, w) in samples.iter().enumerate() {
                    let (publisher, s) = decode(&i, &q, w);
                    match i.push(publisher, &s) {
                        Verdict::Accepted { .. } => {
                            accepted_total.set(accepted_total.get() + 1);
                            let p = s.positions();
                            assert_eq!(p.len(), model.nq);
                            assert_eq!(s.layout_hash, i.layout_hash());
                            revctl::model::check_configuration(&model, p).unwrap();
                            assert!(p.iter().zip(&ranges).all(|(x, r)| r.contains(*x)));
                        }
                        Verdict::Rejected(_) => {}
                    }
                    let c = i.counters();
                    assert_eq!(c.accepted + c.rejected_total(), n as u64 + 1);
                }
                if let Some(h) = i.hypothesis(1) {
                    assert!(h.active().len() <= msg::MAX_ACTIVE);
                }
                Ok(())
            })
            .unwrap_or_else(|e| panic!("wire decoder: {e}"));
        eprintln!(
            "fuzz wire decoder: {cases} cases ({} samples accepted) in {:.2} s",
            accepted_total.get(),
            t0.elapsed().as_secs_f64()
        );
        assert!(accepted_total.get() > 0);
    }

    #[test]
    fn gaps_are_drops_and_restarts_are_sessions() {
        let (mut i, q) = ingest();
        let s = sample(&i, 10, MS5, &q);
        assert_eq!(i.push(7, &s), Verdict::Accepted { new_session: true });
        let s = sample(&i, 14, 2 * MS5, &q);
        assert_eq!(i.push(7, &s), Verdict::Accepted { new_session: false });
        assert_eq!(i.counters().dropped, 3);
        // Sequence going back: the controller restarted.
        let s = sample(&i, 0, 3 * MS5, &q);
        assert_eq!(i.push(7, &s), Verdict::Accepted { new_session: true });
        // A new publisher.
        let s = sample(&i, 1, 4 * MS5, &q);
        assert_eq!(i.push(8, &s), Verdict::Accepted { new_session: true });
        // A pause longer than the gap.
        let s = sample(&i, 2, 4 * MS5 + SESSION_GAP_NS + 1, &q);
        assert_eq!(i.push(8, &s), Verdict::Accepted { new_session: true });
        assert_eq!(i.counters().sessions, 4);
        assert_eq!(i.counters().dropped, 3);
    }

    /// A week at 1 kHz: 6.048e8 samples, stamps 6.048e14 ns after boot.
    /// Sequence numbers, stamps and counters are u64 (3e10 weeks at 1 kHz);
    /// a controller a week into its run, or one that skipped a week of
    /// sequence numbers, is counted exactly and starts no session.
    #[test]
    fn a_week_at_1_khz_neither_wraps_nor_saturates() {
        const WEEK_SAMPLES: u64 = 7 * 24 * 3600 * 1000;
        const WEEK_NS: u64 = WEEK_SAMPLES * 1_000_000;
        let (mut i, q) = ingest();
        let s = sample(&i, WEEK_SAMPLES, WEEK_NS, &q);
        assert_eq!(i.push(1, &s), Verdict::Accepted { new_session: true });
        let s = sample(&i, WEEK_SAMPLES + 1, WEEK_NS + 1_000_000, &q);
        assert_eq!(i.push(1, &s), Verdict::Accepted { new_session: false });
        // a week of sequence numbers lost, within the session's time gap
        let s = sample(&i, 2 * WEEK_SAMPLES + 2, WEEK_NS + 2_000_000, &q);
        assert_eq!(i.push(1, &s), Verdict::Accepted { new_session: false });
        assert_eq!(i.counters().dropped, WEEK_SAMPLES);
        // the largest sequence number and stamp still count
        let s = sample(&i, u64::MAX, WEEK_NS + 3_000_000, &q);
        assert_eq!(i.push(1, &s), Verdict::Accepted { new_session: false });
        assert_eq!(i.counters().dropped, u64::MAX - WEEK_SAMPLES - 3);
        assert_eq!(i.counters().accepted, 4);
        assert_eq!(i.counters().sessions, 1);
        assert_eq!(i.newest_stamp_ns(), WEEK_NS + 3_000_000);
    }
}
