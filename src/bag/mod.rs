//! ROS 2 bags (MCAP): robot logs in and out (docs/mcap.md).
//!
//! Reading: [`Bag::parse`] takes the bytes of an MCAP file and decodes the
//! `sensor_msgs/msg/JointState` messages of one topic (and, if asked, the
//! free-flyer's `geometry_msgs/msg/PoseStamped` or `nav_msgs/msg/Odometry`
//! of another); [`Bag::motion`] matches their joints by name to a robot
//! model's coordinates, takes the stamps from `header.stamp` (else the log
//! time), resamples jittered stamps onto a uniform grid (`resample.rs`) and
//! places the free-flyer, giving the same [`Trajectory`] a recording (CSV)
//! gives, with a [`Report`] of what was done.
//!
//! Writing: [`BagWriter`] writes joint states, base poses, JSON messages
//! and metadata into any `Write + Seek` sink; [`write_trajectory`] a whole
//! trajectory (what `revctl simulate --out FILE.mcap` writes).
//!
//! No I/O here: the caller reads the file and hands over its bytes, or
//! hands in the sink to write to.

mod motion;
mod read;
pub mod resample;
pub mod ros2;
mod write;

pub use motion::{FreeFlyer, Motion, Report, StampSource, Start};
pub use read::{Bag, BaseKind, BaseMessage, JointMessage, TopicInfo, Topics, MAX_RECORD_BYTES};
pub use resample::Timing;
pub use write::{write_trajectory, BagWriteError, BagWriter};

use crate::limits::OutOfRange;
use crate::model::ModelError;

#[allow(unused_imports)] // for the documentation links
use crate::recording::Trajectory;

/// The usual joint-state topic of a ROS 2 robot.
pub const JOINT_STATES_TOPIC: &str = "/joint_states";
/// The topic `revctl` writes the free-flyer's pose on.
pub const BASE_POSE_TOPIC: &str = "/revctl/base_pose";
/// The topic `revctl record` writes hypotheses on.
pub const HYPOTHESIS_TOPIC: &str = "/revctl/hypothesis";
/// The name of the metadata record revctl writes and reads.
pub const METADATA_NAME: &str = "revctl";
/// The frame of the base poses revctl writes.
pub const WORLD_FRAME: &str = "world";

/// A bag that cannot be read, or not as the robot's motion.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum BagError {
    /// Not a readable MCAP file.
    #[error("not a readable MCAP file: {reason}")]
    Mcap {
        /// What is wrong, in the MCAP reader's words.
        reason: String,
    },
    /// The topic is not in the bag.
    #[error("no topic '{topic}' in the bag (expected {expected}; topics: {topics})")]
    NoTopic {
        /// The topic asked for.
        topic: String,
        /// The message type wanted.
        expected: String,
        /// The bag's topics with their types.
        topics: String,
    },
    /// The topic has another message type.
    #[error("topic '{topic}' carries {found}, not {expected}")]
    WrongType {
        /// The topic.
        topic: String,
        /// Its schema name.
        found: String,
        /// What was expected.
        expected: String,
    },
    /// The topic's messages are not CDR.
    #[error("topic '{topic}' is encoded as '{found}', not 'cdr' (ROS 2)")]
    WrongEncoding {
        /// The topic.
        topic: String,
        /// Its message encoding.
        found: String,
    },
    /// The topic has no messages (or too few).
    #[error("topic '{topic}' has {got} messages; at least {needed} are needed")]
    NoMessages {
        /// The topic.
        topic: String,
        /// Messages found.
        got: usize,
        /// Messages needed.
        needed: usize,
    },
    /// A message does not decode.
    #[error("message {index} of topic '{topic}' is not a CDR {schema}: {error}")]
    Decode {
        /// The topic.
        topic: String,
        /// Its number on the topic (1-based, file order).
        index: usize,
        /// The message type.
        schema: &'static str,
        /// Why.
        error: ros2::CdrError,
    },
    /// A joint state without positions.
    #[error("message {index} of topic '{topic}' has an empty position array ({names} joint names): a joint state must carry positions")]
    EmptyPositions {
        /// The topic.
        topic: String,
        /// Its number on the topic.
        index: usize,
        /// Its names.
        names: usize,
    },
    /// An array of another length than the names.
    #[error(
        "message {index} of topic '{topic}': {len} values in '{array}' for {names} joint names"
    )]
    Lengths {
        /// The topic.
        topic: String,
        /// Its number on the topic.
        index: usize,
        /// `position` or `velocity`.
        array: &'static str,
        /// Its length.
        len: usize,
        /// Number of names.
        names: usize,
    },
    /// A joint named twice in one message.
    #[error("message {index} of topic '{topic}' names joint '{joint}' twice")]
    DuplicateJoint {
        /// The topic.
        topic: String,
        /// Its number on the topic.
        index: usize,
        /// The joint.
        joint: String,
    },
    /// Joints of the robot that a message lacks.
    #[error("message {index} of topic '{topic}' lacks {} of the {of} joints of robot '{robot}': {}", missing.len(), missing.join(", "))]
    MissingJoints {
        /// The topic.
        topic: String,
        /// Its number on the topic.
        index: usize,
        /// The robot.
        robot: String,
        /// The robot's joints (coordinates after the free-flyer).
        of: usize,
        /// The joints missing.
        missing: Vec<String>,
    },
    /// A value outside its range.
    #[error("message {index} of topic '{topic}', joint '{joint}': {error}")]
    Value {
        /// The topic.
        topic: String,
        /// Its number on the topic.
        index: usize,
        /// The joint (or `position.x`, `orientation`… of a pose).
        joint: String,
        /// The value and its range (boxed: the enum stays small).
        error: Box<OutOfRange>,
    },
    /// Two messages with the same stamp, or closer than the smallest step.
    #[error("messages {first} and {second} of topic '{topic}' are stamped {step_ns} ns apart (at least {} ns needed; stamps from {clock})", crate::limits::SAMPLE_STEP_MIN_NS)]
    Stamps {
        /// The topic.
        topic: String,
        /// The earlier message (number on the topic).
        first: usize,
        /// The later one.
        second: usize,
        /// Their distance (ns).
        step_ns: i64,
        /// `header.stamp` or `the log time`.
        clock: &'static str,
    },
    /// The stamps span more than a recording's times may.
    #[error("the stamps of topic '{topic}' span {seconds:e} s, more than {} s", crate::limits::TIME.max)]
    Span {
        /// The topic.
        topic: String,
        /// Their span.
        seconds: f64,
    },
    /// More of the uniform grid would be invented than was recorded.
    #[error("topic '{topic}': {messages} messages, but gaps (the longest {longest:.3} s) would leave {missing} periods of the uniform grid without one: analyse the bag's parts apart")]
    Gaps {
        /// The topic.
        topic: String,
        /// Messages read.
        messages: usize,
        /// Empty slots of the grid.
        missing: usize,
        /// The longest step (s).
        longest: f64,
    },
    /// A base pose without a header stamp while the joint states have theirs.
    #[error("message {index} of base topic '{topic}' has no header.stamp, while the joint states are stamped: both must share a time base")]
    BaseUnstamped {
        /// The topic.
        topic: String,
        /// Its number on the topic.
        index: usize,
    },
    /// A base pose whose quaternion is not of unit norm.
    #[error("message {index} of base topic '{topic}': orientation norm {norm}, expected 1 (tolerance {:e})", crate::model::QUATERNION_NORM_TOLERANCE)]
    Quaternion {
        /// The topic.
        topic: String,
        /// Its number on the topic.
        index: usize,
        /// The norm.
        norm: f64,
    },
    /// A joint state outside the time span of the base poses.
    #[error("joint state {index} (t = {t:.6} s) is outside the poses of base topic '{topic}' ({from:.6} s .. {to:.6} s) by more than a period")]
    BaseOutside {
        /// The base topic.
        topic: String,
        /// The joint state's number on its topic.
        index: usize,
        /// Its time (s, from the first joint state).
        t: f64,
        /// First pose time (same origin).
        from: f64,
        /// Last pose time.
        to: f64,
    },
    /// A base topic for a robot without a free-flyer.
    #[error("base topic '{topic}' given, but robot '{robot}' has no free-flyer")]
    NoFreeFlyer {
        /// The topic.
        topic: String,
        /// The robot.
        robot: String,
    },
    /// No contact to place the free-flyer with.
    #[error("the bag has no base pose (--base-topic) and pool '{pool}' has no contact to place robot '{robot}''s free-flyer with")]
    NoContact {
        /// The pool.
        pool: String,
        /// The robot.
        robot: String,
    },
    /// A sample the model refuses.
    #[error("sample {index}: {error}")]
    Sample {
        /// Sample number (1-based, time order).
        index: usize,
        /// Why.
        error: ModelError,
    },
    /// The metadata's stack names a task the pool lacks.
    #[error("metadata '{METADATA_NAME}', key 'stack' names task '{task}', which pool '{pool}' does not have (known: {known}); give the pool it was made with (--pool)")]
    UnknownTask {
        /// The task.
        task: String,
        /// The pool.
        pool: String,
        /// Its tasks.
        known: String,
    },
}

impl Bag {
    /// The reference stack of the `revctl` metadata (`stack` key, as a
    /// recording's `# stack:` comment), every task checked against the pool.
    pub fn reference(&self, pool: &crate::task::Pool) -> Result<Option<Vec<String>>, BagError> {
        let Some((_, stack)) = self.meta.iter().find(|(k, _)| k == "stack") else {
            return Ok(None);
        };
        let stack: Vec<String> = stack
            .split(',')
            .map(|s| s.trim().to_owned())
            .filter(|s| !s.is_empty())
            .collect();
        pool.check_tasks(&stack, |task, pool, known| BagError::UnknownTask {
            task,
            pool,
            known,
        })?;
        Ok(Some(stack))
    }

    /// Topics of the bag carrying poses a free-flyer could be read from.
    pub fn pose_topics(&self) -> Vec<String> {
        let mut v: Vec<String> = self
            .channels
            .iter()
            .filter(|c| c.schema == ros2::POSE_STAMPED || c.schema == ros2::ODOMETRY)
            .map(|c| c.topic.clone())
            .collect();
        v.dedup();
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::Robot;
    use crate::task::Pool;

    /// A motion of the shipped humanoid: half-sitting, joints swinging.
    fn motion(robot: &Robot, n: usize) -> (Vec<f64>, Vec<Vec<f64>>) {
        let q0 = robot.posture("half_sitting").unwrap().to_vec();
        let times: Vec<f64> = (0..n).map(|k| k as f64 * 0.004).collect();
        let q = times
            .iter()
            .map(|&t| {
                let mut q = q0.clone();
                for (j, x) in q.iter_mut().enumerate().skip(7) {
                    *x += 0.05 * (t * j as f64).sin();
                }
                q
            })
            .collect();
        (times, q)
    }

    #[test]
    fn a_written_trajectory_reads_back_with_its_values_and_metadata() {
        let robot = Robot::hrp2();
        let model = &robot.model;
        let pool = Pool::humanoid(model).unwrap();
        let (times, q) = motion(&robot, 50);
        let meta = vec![("stack".to_owned(), "com, twofeet".to_owned())];
        let bytes = write_trajectory(&meta, model, &times, &q, None).unwrap();
        let start = robot.posture("half_sitting").unwrap();
        for base in [None, Some(BASE_POSE_TOPIC.to_owned())] {
            let topics = Topics {
                base: base.clone(),
                ..Topics::default()
            };
            let bag = Bag::parse(&bytes, &topics).unwrap();
            assert_eq!(bag.reference(&pool).unwrap().unwrap(), ["com", "twofeet"]);
            assert_eq!(bag.pose_topics(), [BASE_POSE_TOPIC]);
            let m = bag
                .motion(
                    model,
                    &pool,
                    Start {
                        name: "p",
                        q: start,
                    },
                    true,
                )
                .unwrap();
            assert_eq!(m.report.stamps, StampSource::Header);
            assert_eq!(m.report.resampled, None);
            assert_eq!(m.trajectory.q.len(), 50);
            let contact = pool.contacts[0].contact.frame;
            let mut data = crate::model::Data::new(model);
            let anchor = crate::model::forward_kinematics(model, &mut data, start)
                .unwrap()
                .frame_placement(contact);
            for (a, b) in m.trajectory.q.iter().zip(&q) {
                assert_eq!(a[7..], b[7..], "joints bit for bit");
                if base.is_some() {
                    assert_eq!(a[..7], b[..7], "the base topic's free-flyer");
                } else {
                    // placed: the contact stays where the posture has it
                    let c = crate::model::forward_kinematics(model, &mut data, a)
                        .unwrap()
                        .frame_placement(contact);
                    let d = (c.translation - anchor.translation).norm()
                        + (c.rotation - anchor.rotation).norm();
                    assert!(d < 1e-12, "contact moved by {d}");
                }
            }
            let placed = matches!(m.report.free_flyer, FreeFlyer::Placed { .. });
            assert_eq!(placed, base.is_none());
        }
        let other = Topics {
            joint_states: "/other".into(),
            base: None,
        };
        let e = Bag::parse(&bytes, &other).unwrap_err();
        assert!(
            matches!(&e, BagError::NoTopic { topic, topics, .. } if topic == "/other" && topics.contains("/joint_states (sensor_msgs/msg/JointState)")),
            "{e}"
        );
    }

    #[test]
    fn a_robot_joint_missing_from_the_messages_is_named() {
        let robot = Robot::hrp2();
        let model = &robot.model;
        let pool = Pool::humanoid(model).unwrap();
        let (times, q) = motion(&robot, 10);
        let mut w = BagWriter::new(
            std::io::Cursor::new(Vec::new()),
            &model.coordinate_names[8..],
            false,
        )
        .unwrap();
        for (t, qk) in times.iter().zip(&q) {
            w.joint_state(0, (t * 1e9) as i64 + 1, &qk[8..], &[])
                .unwrap();
        }
        let bytes = w.finish().unwrap().into_inner();
        let bag = Bag::parse(&bytes, &Topics::default()).unwrap();
        let start = robot.posture("half_sitting").unwrap();
        let e = bag
            .motion(
                model,
                &pool,
                Start {
                    name: "p",
                    q: start,
                },
                true,
            )
            .unwrap_err();
        assert_eq!(
            e,
            BagError::MissingJoints {
                topic: JOINT_STATES_TOPIC.into(),
                index: 1,
                robot: "hrp2".into(),
                of: model.nq - 7,
                missing: vec![model.coordinate_names[7].clone()],
            }
        );
    }
}
