//! From the bytes of an MCAP file to the messages of the topics asked for:
//! every record is read in file order (chunks decompressed: zstd, lz4 or
//! none), schemas and channels as they come, messages of the joint-state
//! and base topics decoded, the `revctl` metadata record kept.

use std::collections::HashMap;

use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use super::ros2::{self, JointState, OdometryPose, PoseStamped, Time};
use super::{BagError, METADATA_NAME};

/// The longest record read (a decompressed chunk's message, a metadata
/// record): larger ones are refused before anything is allocated for them.
pub const MAX_RECORD_BYTES: usize = 64 << 20;

/// Which topics to read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Topics {
    /// `sensor_msgs/msg/JointState` (usually `/joint_states`).
    pub joint_states: String,
    /// The free-flyer's pose: `geometry_msgs/msg/PoseStamped` or
    /// `nav_msgs/msg/Odometry`; `None`: not read.
    pub base: Option<String>,
}

impl Default for Topics {
    fn default() -> Self {
        Topics {
            joint_states: super::JOINT_STATES_TOPIC.to_owned(),
            base: None,
        }
    }
}

/// A joint-state message as read.
#[derive(Debug, Clone, PartialEq)]
pub struct JointMessage {
    /// Its number on the topic, in file order (1-based).
    pub index: usize,
    /// The record's log time (ns).
    pub log_time: u64,
    /// `header.stamp`.
    pub stamp: Time,
    /// Index of its name list in [`Bag::names`].
    pub names: usize,
    /// Positions, in the order of its names.
    pub position: Vec<f64>,
    /// Velocities, in the order of its names (empty: none).
    pub velocity: Vec<f64>,
}

/// A pose of the base as read.
#[derive(Debug, Clone, PartialEq)]
pub struct BaseMessage {
    /// Its number on the topic, in file order (1-based).
    pub index: usize,
    /// The record's log time (ns).
    pub log_time: u64,
    /// `header.stamp`.
    pub stamp: Time,
    /// `[x y z qx qy qz qw]`.
    pub pose: [f64; 7],
}

/// What kind of pose the base topic carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BaseKind {
    /// `geometry_msgs/msg/PoseStamped`.
    PoseStamped,
    /// `nav_msgs/msg/Odometry` (its `pose.pose`).
    Odometry,
}

impl BaseKind {
    /// Its schema name.
    pub fn schema(self) -> &'static str {
        match self {
            BaseKind::PoseStamped => ros2::POSE_STAMPED,
            BaseKind::Odometry => ros2::ODOMETRY,
        }
    }
}

/// A channel of the bag.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicInfo {
    /// Topic name.
    pub topic: String,
    /// Schema name (empty: none).
    pub schema: String,
    /// Message encoding (`cdr` for ROS 2).
    pub encoding: String,
    /// Messages on it.
    pub messages: usize,
}

/// The messages of a bag's joint-state (and base) topic, as read: not yet
/// matched to a robot ([`Bag::motion`] does that).
#[derive(Debug, Clone, PartialEq)]
pub struct Bag {
    /// The topics read.
    pub topics: Topics,
    /// Joint-state messages, in file order.
    pub joint_states: Vec<JointMessage>,
    /// The distinct name lists of the joint states (most bags have one).
    pub names: Vec<Vec<String>>,
    /// Base poses, in file order, and their kind (`None` without a base topic).
    pub base: Option<(BaseKind, Vec<BaseMessage>)>,
    /// Every channel of the file, in the order they appear.
    pub channels: Vec<TopicInfo>,
    /// The `revctl` metadata record's entries (what `revctl simulate` and
    /// `revctl record` write: robot, stack, …), sorted by key.
    pub meta: Vec<(String, String)>,
}

/// What a channel is to the reader.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    Joint,
    Base(BaseKind),
    Other,
}

/// The channels seen so far and what they are for.
struct Channels {
    /// Schema id → (name, encoding).
    schemas: HashMap<u16, String>,
    /// Channel id → (role, index into `Bag::channels`).
    channels: HashMap<u16, (Role, usize)>,
}

impl Bag {
    /// Reads the topics `topics` of an MCAP file's bytes.
    ///
    /// Refuses a file that is not a complete MCAP file (bad magic,
    /// truncated, a record longer than [`MAX_RECORD_BYTES`]), a joint-state
    /// topic that is absent, of another type or not CDR, a message that does
    /// not decode, has no positions, or arrays of other lengths than its
    /// names.
    pub fn parse(bytes: &[u8], topics: &Topics) -> Result<Bag, BagError> {
        let mut bag = Bag {
            topics: topics.clone(),
            joint_states: Vec::new(),
            names: Vec::new(),
            base: None,
            channels: Vec::new(),
            meta: Vec::new(),
        };
        let mut seen = Channels {
            schemas: HashMap::new(),
            channels: HashMap::new(),
        };
        let mut base = Vec::new();
        let mut base_kind = None;
        let mut reader = LinearReader::new_with_options(
            LinearReaderOptions::default().with_record_length_limit(MAX_RECORD_BYTES),
        );
        let mut rest = bytes;
        while let Some(event) = reader.next_event() {
            match event.map_err(|e| mcap_error(&e))? {
                LinearReadEvent::ReadRequest(need) => {
                    let n = need.min(rest.len());
                    reader.insert(n).copy_from_slice(&rest[..n]);
                    reader.notify_read(n);
                    rest = &rest[n..];
                }
                LinearReadEvent::Record { opcode, data } => {
                    let record = mcap::parse_record(opcode, data).map_err(|e| mcap_error(&e))?;
                    bag.record(record, &mut seen, &mut base, &mut base_kind)?;
                }
            }
        }
        let find = |topic: &str| bag.channels.iter().any(|c| c.topic == topic);
        if !find(&topics.joint_states) {
            return Err(bag.no_topic(&topics.joint_states, ros2::JOINT_STATE));
        }
        if let Some(b) = &topics.base {
            if !find(b) {
                return Err(
                    bag.no_topic(b, "geometry_msgs/msg/PoseStamped or nav_msgs/msg/Odometry")
                );
            }
            bag.base = Some((base_kind.unwrap_or(BaseKind::PoseStamped), base));
        }
        bag.meta.sort();
        Ok(bag)
    }

    /// The error for an absent topic, listing those present.
    fn no_topic(&self, topic: &str, expected: &str) -> BagError {
        let list: Vec<String> = self
            .channels
            .iter()
            .map(|c| {
                let schema = if c.schema.is_empty() {
                    "no schema"
                } else {
                    &c.schema
                };
                format!("{} ({schema})", c.topic)
            })
            .collect();
        BagError::NoTopic {
            topic: topic.to_owned(),
            expected: expected.to_owned(),
            topics: if list.is_empty() {
                "none".to_owned()
            } else {
                list.join(", ")
            },
        }
    }

    /// One record of the file.
    fn record(
        &mut self,
        record: Record<'_>,
        seen: &mut Channels,
        base: &mut Vec<BaseMessage>,
        base_kind: &mut Option<BaseKind>,
    ) -> Result<(), BagError> {
        match record {
            Record::Schema { header, .. } => {
                seen.schemas.insert(header.id, header.name);
            }
            Record::Channel(c) => {
                if seen.channels.contains_key(&c.id) {
                    return Ok(()); // the summary repeats the channels
                }
                let schema = match c.schema_id {
                    0 => String::new(),
                    id => seen.schemas.get(&id).cloned().ok_or_else(|| {
                        BagError::Mcap {
                            reason: format!(
                                "channel '{}' names schema {id}, which no schema record before it defines",
                                c.topic
                            ),
                        }
                    })?,
                };
                let role = if c.topic == self.topics.joint_states {
                    check_channel(&c.topic, &schema, &c.message_encoding, &[ros2::JOINT_STATE])?;
                    Role::Joint
                } else if self.topics.base.as_deref() == Some(c.topic.as_str()) {
                    let kinds = [BaseKind::PoseStamped, BaseKind::Odometry];
                    let names = kinds.map(BaseKind::schema);
                    check_channel(&c.topic, &schema, &c.message_encoding, &names)?;
                    let kind = kinds[names.iter().position(|n| *n == schema).unwrap_or(0)];
                    if base_kind.is_some_and(|k| k != kind) {
                        return Err(BagError::WrongType {
                            topic: c.topic.clone(),
                            found: format!("both {} and {}", ros2::POSE_STAMPED, ros2::ODOMETRY),
                            expected: names.join(" or "),
                        });
                    }
                    *base_kind = Some(kind);
                    Role::Base(kind)
                } else {
                    Role::Other
                };
                self.channels.push(TopicInfo {
                    topic: c.topic,
                    schema,
                    encoding: c.message_encoding,
                    messages: 0,
                });
                seen.channels.insert(c.id, (role, self.channels.len() - 1));
            }
            Record::Message { header, data } => {
                let Some(&(role, at)) = seen.channels.get(&header.channel_id) else {
                    return Err(BagError::Mcap {
                        reason: format!(
                            "a message (sequence {}) is on channel {}, which no channel record before it defines",
                            header.sequence, header.channel_id
                        ),
                    });
                };
                self.channels[at].messages += 1;
                match role {
                    Role::Joint => {
                        let index = self.joint_states.len() + 1;
                        let m: JointState =
                            ros2::decode(&data).map_err(|error| BagError::Decode {
                                topic: self.topics.joint_states.clone(),
                                index,
                                schema: ros2::JOINT_STATE,
                                error,
                            })?;
                        self.joint_state(index, header.log_time, m)?;
                    }
                    Role::Base(kind) => {
                        let index = base.len() + 1;
                        let topic = || self.topics.base.clone().unwrap_or_default();
                        let decoded = match kind {
                            BaseKind::PoseStamped => {
                                ros2::decode::<PoseStamped>(&data).map(|m| (m.header, m.pose))
                            }
                            BaseKind::Odometry => {
                                ros2::decode::<OdometryPose>(&data).map(|m| (m.header, m.pose))
                            }
                        };
                        let (h, pose) = decoded.map_err(|error| BagError::Decode {
                            topic: topic(),
                            index,
                            schema: kind.schema(),
                            error,
                        })?;
                        base.push(BaseMessage {
                            index,
                            log_time: header.log_time,
                            stamp: h.stamp,
                            pose: pose.coordinates(),
                        });
                    }
                    Role::Other => {}
                }
            }
            Record::Metadata(m) if m.name == METADATA_NAME => {
                self.meta.extend(m.metadata);
            }
            _ => {}
        }
        Ok(())
    }

    /// Checks a decoded joint state's arrays and keeps it.
    fn joint_state(&mut self, index: usize, log_time: u64, m: JointState) -> Result<(), BagError> {
        let topic = || self.topics.joint_states.clone();
        if m.position.is_empty() {
            return Err(BagError::EmptyPositions {
                topic: topic(),
                index,
                names: m.name.len(),
            });
        }
        for (array, len) in [
            ("position", m.position.len()),
            ("velocity", m.velocity.len()),
        ] {
            if len != m.name.len() && !(array == "velocity" && len == 0) {
                return Err(BagError::Lengths {
                    topic: topic(),
                    index,
                    array,
                    len,
                    names: m.name.len(),
                });
            }
        }
        let names = match self.names.iter().rposition(|n| *n == m.name) {
            Some(i) => i,
            None => {
                if let Some(joint) = m
                    .name
                    .iter()
                    .enumerate()
                    .find(|(k, n)| m.name[..*k].contains(n))
                    .map(|(_, n)| n.clone())
                {
                    return Err(BagError::DuplicateJoint {
                        topic: topic(),
                        index,
                        joint,
                    });
                }
                self.names.push(m.name);
                self.names.len() - 1
            }
        };
        self.joint_states.push(JointMessage {
            index,
            log_time,
            stamp: m.header.stamp,
            names,
            position: m.position,
            velocity: m.velocity,
        });
        Ok(())
    }
}

/// Checks that a channel carries CDR messages of one of `expected`.
fn check_channel(
    topic: &str,
    schema: &str,
    encoding: &str,
    expected: &[&str],
) -> Result<(), BagError> {
    if !expected.contains(&schema) {
        return Err(BagError::WrongType {
            topic: topic.to_owned(),
            found: if schema.is_empty() {
                "no schema".to_owned()
            } else {
                schema.to_owned()
            },
            expected: expected.join(" or "),
        });
    }
    if encoding != ros2::MESSAGE_ENCODING {
        return Err(BagError::WrongEncoding {
            topic: topic.to_owned(),
            found: encoding.to_owned(),
        });
    }
    Ok(())
}

/// The MCAP library's error, in words a user can act on.
fn mcap_error(e: &mcap::McapError) -> BagError {
    let reason = match e {
        mcap::McapError::UnexpectedEof => {
            "the file ends in the middle of a record (truncated: was the recorder stopped before it closed the file?)".to_owned()
        }
        mcap::McapError::BadMagic => "it does not start with the MCAP magic bytes".to_owned(),
        other => other.to_string(),
    };
    BagError::Mcap { reason }
}
