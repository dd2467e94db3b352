//! Writing bags: ROS 2 joint states and base poses (CDR, with their
//! `ros2msg` definitions, so any ROS 2 tool reads them), JSON messages
//! with a JSON schema (Foxglove's plot and state-transition panels read
//! them), and revctl's metadata record. The profile is `ros2`; chunks are
//! zstd-compressed, indexed, with a summary.

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use mcap::records::{MessageHeader, Metadata};
use mcap::{WriteOptions, Writer};

use super::ros2::{self, Header, JointState, Pose, PoseStamped, Time};
use super::{BASE_POSE_TOPIC, JOINT_STATES_TOPIC, METADATA_NAME, WORLD_FRAME};
use crate::model::Model;

/// A bag that could not be written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BagWriteError {
    /// The MCAP writer failed (an I/O error of the sink, most often).
    #[error("writing MCAP: {0}")]
    Mcap(#[from] mcap::McapError),
    /// A message on a channel that was not added.
    #[error("no channel for {what} in this bag")]
    NoChannel {
        /// What was written.
        what: &'static str,
    },
    /// A joint state of another length than the names.
    #[error("{got} positions for {names} joint names")]
    Length {
        /// Values given.
        got: usize,
        /// Names of the channel.
        names: usize,
    },
}

/// An MCAP file being written: joint states on [`JOINT_STATES_TOPIC`],
/// optionally base poses on [`BASE_POSE_TOPIC`] and JSON channels.
pub struct BagWriter<W: Write + Seek> {
    writer: Writer<W>,
    names: Vec<String>,
    joint: u16,
    base: Option<u16>,
    sequences: BTreeMap<u16, u32>,
}

impl<W: Write + Seek> BagWriter<W> {
    /// Starts a bag on `sink` whose joint states name `names` (in the order
    /// of the positions given to [`BagWriter::joint_state`]); `base` adds the
    /// base-pose channel.
    pub fn new(sink: W, names: &[String], base: bool) -> Result<Self, BagWriteError> {
        let options = WriteOptions::new()
            .profile("ros2")
            .library(concat!("revctl ", env!("CARGO_PKG_VERSION")))
            .compression_threads(0);
        let mut writer = Writer::with_options(sink, options)?;
        let schema = writer.add_schema(
            ros2::JOINT_STATE,
            ros2::SCHEMA_ENCODING,
            ros2::JOINT_STATE_DEFINITION.as_bytes(),
        )?;
        let joint = writer.add_channel(
            schema,
            JOINT_STATES_TOPIC,
            ros2::MESSAGE_ENCODING,
            &BTreeMap::new(),
        )?;
        let base = if base {
            let schema = writer.add_schema(
                ros2::POSE_STAMPED,
                ros2::SCHEMA_ENCODING,
                ros2::POSE_STAMPED_DEFINITION.as_bytes(),
            )?;
            Some(writer.add_channel(
                schema,
                BASE_POSE_TOPIC,
                ros2::MESSAGE_ENCODING,
                &BTreeMap::new(),
            )?)
        } else {
            None
        };
        Ok(BagWriter {
            writer,
            names: names.to_vec(),
            joint,
            base,
            sequences: BTreeMap::new(),
        })
    }

    /// Adds a channel of JSON messages with a JSON schema; its id, for
    /// [`BagWriter::json`].
    pub fn add_json_channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema: &str,
    ) -> Result<u16, BagWriteError> {
        let id = self
            .writer
            .add_schema(schema_name, "jsonschema", schema.as_bytes())?;
        Ok(self
            .writer
            .add_channel(id, topic, "json", &BTreeMap::new())?)
    }

    fn write(&mut self, channel: u16, log_time: u64, data: &[u8]) -> Result<(), BagWriteError> {
        let seq = self.sequences.entry(channel).or_insert(0);
        *seq = seq.wrapping_add(1);
        let header = MessageHeader {
            channel_id: channel,
            sequence: *seq,
            log_time,
            publish_time: log_time,
        };
        self.writer.write_to_known_channel(&header, data)?;
        Ok(())
    }

    /// A joint state stamped `stamp_ns` (`header.stamp`), logged at `log_time`
    /// (ns); `velocity` empty or one per name.
    pub fn joint_state(
        &mut self,
        log_time: u64,
        stamp_ns: i64,
        position: &[f64],
        velocity: &[f64],
    ) -> Result<(), BagWriteError> {
        let names = self.names.len();
        if position.len() != names || !(velocity.is_empty() || velocity.len() == names) {
            let got = if position.len() != names {
                position.len()
            } else {
                velocity.len()
            };
            return Err(BagWriteError::Length { got, names });
        }
        let m = JointState {
            header: Header {
                stamp: Time::from_ns(stamp_ns),
                frame_id: String::new(),
            },
            name: self.names.clone(),
            position: position.to_vec(),
            velocity: velocity.to_vec(),
            effort: Vec::new(),
        };
        let data = ros2::encode(&m);
        self.write(self.joint, log_time, &data)
    }

    /// The free-flyer's pose `[x y z qx qy qz qw]` in [`WORLD_FRAME`].
    pub fn base_pose(
        &mut self,
        log_time: u64,
        stamp_ns: i64,
        pose: &[f64],
    ) -> Result<(), BagWriteError> {
        let channel = self
            .base
            .ok_or(BagWriteError::NoChannel { what: "base poses" })?;
        let m = PoseStamped {
            header: Header {
                stamp: Time::from_ns(stamp_ns),
                frame_id: WORLD_FRAME.to_owned(),
            },
            pose: Pose::from_coordinates(pose),
        };
        let data = ros2::encode(&m);
        self.write(channel, log_time, &data)
    }

    /// A JSON message on a channel of [`BagWriter::add_json_channel`].
    pub fn json(&mut self, channel: u16, log_time: u64, text: &str) -> Result<(), BagWriteError> {
        self.write(channel, log_time, text.as_bytes())
    }

    /// The `revctl` metadata record.
    pub fn metadata(&mut self, entries: &[(String, String)]) -> Result<(), BagWriteError> {
        self.writer.write_metadata(&Metadata {
            name: METADATA_NAME.to_owned(),
            metadata: entries.iter().cloned().collect(),
        })?;
        Ok(())
    }

    /// Finishes the file (summary, footer) and hands back the sink.
    pub fn finish(mut self) -> Result<W, BagWriteError> {
        self.writer.finish()?;
        Ok(self.writer.into_inner())
    }
}

/// A trajectory of `model` as a bag: joint states (the coordinates after
/// the free-flyer, velocities from `qdot`) stamped with the times (s, from
/// 0; log time the same), the free-flyer on [`BASE_POSE_TOPIC`], `meta` as
/// the `revctl` metadata record.
pub fn write_trajectory(
    meta: &[(String, String)],
    model: &Model,
    times: &[f64],
    q: &[Vec<f64>],
    qdot: Option<&[Vec<f64>]>,
) -> Result<Vec<u8>, BagWriteError> {
    let ff = model.has_free_flyer();
    let offset = if ff { 7 } else { 0 };
    let mut w = BagWriter::new(
        std::io::Cursor::new(Vec::new()),
        &model.coordinate_names[offset..],
        ff,
    )?;
    w.metadata(meta)?;
    for (k, (&t, qk)) in times.iter().zip(q).enumerate() {
        let ns = (t * 1e9).round() as i64;
        let log = ns.max(0) as u64;
        let v = qdot.map_or(&[][..], |v| v[k].as_slice());
        w.joint_state(log, ns, &qk[offset..], v)?;
        if ff {
            w.base_pose(log, ns, &qk[..7])?;
        }
    }
    Ok(w.finish()?.into_inner())
}
