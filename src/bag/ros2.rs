//! The ROS 2 messages of a bag, as serde structs, and their CDR encoding
//! (ROS 2's serialisation: a 4-byte encapsulation header — `00 01` little
//! endian, `00 00` big endian, two option bytes — then the fields in
//! order, each aligned to its size from the end of the header).
//!
//! Field order and types follow the message definitions of ROS 2's
//! `common_interfaces` (`sensor_msgs/msg/JointState.msg`,
//! `geometry_msgs/msg/PoseStamped.msg`, `nav_msgs/msg/Odometry.msg`) and
//! `builtin_interfaces/msg/Time.msg`; the definition texts written into a
//! bag's schema records are [`JOINT_STATE_DEFINITION`] and
//! [`POSE_STAMPED_DEFINITION`], in the `ros2msg` schema encoding
//! (dependencies after `=====` lines, as rosbag2 writes them).

use byteorder::{BigEndian, LittleEndian};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// Schema name of a joint state.
pub const JOINT_STATE: &str = "sensor_msgs/msg/JointState";
/// Schema name of a stamped pose.
pub const POSE_STAMPED: &str = "geometry_msgs/msg/PoseStamped";
/// Schema name of an odometry message.
pub const ODOMETRY: &str = "nav_msgs/msg/Odometry";
/// The schema encoding of ROS 2 message definitions.
pub const SCHEMA_ENCODING: &str = "ros2msg";
/// The message encoding of ROS 2 messages.
pub const MESSAGE_ENCODING: &str = "cdr";

/// Separator between a definition and each of its dependencies.
const SEPARATOR: &str =
    "================================================================================";

/// The dependencies of a message whose first field is a `std_msgs/Header`:
/// `std_msgs/Header` and its `builtin_interfaces/Time`, each after a
/// [`SEPARATOR`] line (`ros2msg`), as a literal for `concat!`.
macro_rules! header_dependencies {
    () => {
        concat!(
            "================================================================================\n",
            "MSG: std_msgs/Header\n",
            "builtin_interfaces/Time stamp\n",
            "string frame_id\n",
            "================================================================================\n",
            "MSG: builtin_interfaces/Time\n",
            "int32 sec\n",
            "uint32 nanosec\n",
        )
    };
}

/// `sensor_msgs/msg/JointState` with its dependencies (`ros2msg`).
pub const JOINT_STATE_DEFINITION: &str = concat!(
    "std_msgs/Header header\n",
    "string[] name\n",
    "float64[] position\n",
    "float64[] velocity\n",
    "float64[] effort\n",
    header_dependencies!(),
);

/// `geometry_msgs/msg/PoseStamped` with its dependencies (`ros2msg`).
pub const POSE_STAMPED_DEFINITION: &str = concat!(
    "std_msgs/Header header\n",
    "Pose pose\n",
    header_dependencies!(),
    "================================================================================\n",
    "MSG: geometry_msgs/Pose\n",
    "Point position\n",
    "Quaternion orientation\n",
    "================================================================================\n",
    "MSG: geometry_msgs/Point\n",
    "float64 x\n",
    "float64 y\n",
    "float64 z\n",
    "================================================================================\n",
    "MSG: geometry_msgs/Quaternion\n",
    "float64 x 0\n",
    "float64 y 0\n",
    "float64 z 0\n",
    "float64 w 1\n",
);

/// `builtin_interfaces/msg/Time`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, `0..1e9`.
    pub nanosec: u32,
}

impl Time {
    /// The time of `ns` nanoseconds (seconds saturate at the range of `i32`).
    pub fn from_ns(ns: i64) -> Time {
        let sec = ns.div_euclid(1_000_000_000);
        Time {
            sec: sec.clamp(i32::MIN as i64, i32::MAX as i64) as i32,
            nanosec: ns.rem_euclid(1_000_000_000) as u32,
        }
    }

    /// Nanoseconds (a `nanosec` beyond 1e9, which ROS does not write, is
    /// counted as it stands).
    pub fn ns(&self) -> i64 {
        self.sec as i64 * 1_000_000_000 + self.nanosec as i64
    }

    /// Zero: ROS' "not stamped".
    pub fn is_zero(&self) -> bool {
        self.sec == 0 && self.nanosec == 0
    }
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// When the data was measured.
    pub stamp: Time,
    /// The frame the data is expressed in.
    pub frame_id: String,
}

/// `sensor_msgs/msg/JointState`: named joint positions (rad or m), and
/// velocities and efforts when the arrays are not empty.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    /// Stamp and frame.
    pub header: Header,
    /// Joint names, in the order of the arrays.
    pub name: Vec<String>,
    /// Positions.
    pub position: Vec<f64>,
    /// Velocities (empty: none).
    pub velocity: Vec<f64>,
    /// Efforts (empty: none).
    pub effort: Vec<f64>,
}

/// `geometry_msgs/msg/Point`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// x (m).
    pub x: f64,
    /// y (m).
    pub y: f64,
    /// z (m).
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

/// `geometry_msgs/msg/Pose`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position.
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}

impl Pose {
    /// As a free-flyer's coordinates `[x y z qx qy qz qw]`.
    pub fn coordinates(&self) -> [f64; 7] {
        let (p, o) = (self.position, self.orientation);
        [p.x, p.y, p.z, o.x, o.y, o.z, o.w]
    }

    /// From a free-flyer's coordinates `[x y z qx qy qz qw]`.
    pub fn from_coordinates(q: &[f64]) -> Pose {
        Pose {
            position: Point {
                x: q[0],
                y: q[1],
                z: q[2],
            },
            orientation: Quaternion {
                x: q[3],
                y: q[4],
                z: q[5],
                w: q[6],
            },
        }
    }
}

/// `geometry_msgs/msg/PoseStamped`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    /// Stamp and frame.
    pub header: Header,
    /// The pose.
    pub pose: Pose,
}

/// The leading fields of `nav_msgs/msg/Odometry` (the pose's covariance
/// and the twist that follow are not read).
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
pub struct OdometryPose {
    /// Stamp and the frame of the pose.
    pub header: Header,
    /// The frame of the twist.
    pub child_frame_id: String,
    /// `pose.pose`: the pose.
    pub pose: Pose,
}

/// A message that is not the CDR it should be.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum CdrError {
    /// Shorter than the encapsulation header.
    #[error("{len} bytes, shorter than the 4-byte CDR encapsulation header")]
    Short {
        /// Its length.
        len: usize,
    },
    /// An encapsulation other than plain CDR.
    #[error(
        "encapsulation {kind:#06x} is not plain CDR (0x0000 big endian or 0x0001 little endian)"
    )]
    Encapsulation {
        /// The header's first two bytes, big endian.
        kind: u16,
    },
    /// The fields do not decode.
    #[error("{reason}")]
    Fields {
        /// The decoder's words.
        reason: String,
    },
}

/// Decodes a CDR message (its encapsulation header first).
pub fn decode<T: DeserializeOwned>(data: &[u8]) -> Result<T, CdrError> {
    let Some((header, body)) = data.split_first_chunk::<4>() else {
        return Err(CdrError::Short { len: data.len() });
    };
    let fields = |e: cdr_encoding::Error| CdrError::Fields {
        reason: e.to_string(),
    };
    match [header[0], header[1]] {
        [0, 0] => cdr_encoding::from_bytes::<T, BigEndian>(body)
            .map(|(v, _)| v)
            .map_err(fields),
        [0, 1] => cdr_encoding::from_bytes::<T, LittleEndian>(body)
            .map(|(v, _)| v)
            .map_err(fields),
        [a, b] => Err(CdrError::Encapsulation {
            kind: u16::from_be_bytes([a, b]),
        }),
    }
}

/// Encodes a message as little-endian CDR, with its encapsulation header.
pub fn encode<T: Serialize>(value: &T) -> Vec<u8> {
    let mut out = vec![0, 1, 0, 0];
    // Serialising the messages above into a Vec cannot fail: every field
    // is a number, a string or a sequence of them.
    out.extend(cdr_encoding::to_vec::<T, LittleEndian>(value).expect("CDR of a ROS 2 message"));
    out
}

/// The names of the definitions a `ros2msg` text holds: the message's
/// fields first, then one `MSG: name` block per dependency.
pub fn dependencies(definition: &str) -> Vec<&str> {
    definition
        .split(SEPARATOR)
        .filter_map(|block| block.trim().strip_prefix("MSG: "))
        .filter_map(|rest| rest.lines().next())
        .map(str::trim)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joint_state_round_trips_in_both_byte_orders() {
        let m = JointState {
            header: Header {
                stamp: Time {
                    sec: 3,
                    nanosec: 5_000_000,
                },
                frame_id: "base".into(),
            },
            name: vec!["a".into(), "bc".into()],
            position: vec![0.5, -1.25],
            velocity: vec![],
            effort: vec![1.0, 2.0],
        };
        let bytes = encode(&m);
        assert_eq!(&bytes[..4], &[0, 1, 0, 0]);
        assert_eq!(decode::<JointState>(&bytes).unwrap(), m);
        let mut be = vec![0, 0, 0, 0];
        be.extend(cdr_encoding::to_vec::<JointState, BigEndian>(&m).unwrap());
        assert_eq!(decode::<JointState>(&be).unwrap(), m);
    }

    /// The bytes of a little-endian JointState as ROS 2 lays them out:
    /// stamp, frame_id, then each sequence's length, the float64 arrays
    /// aligned to 8 from the end of the encapsulation header.
    #[test]
    fn layout_is_ros2_cdr() {
        let m = JointState {
            header: Header {
                stamp: Time { sec: 1, nanosec: 2 },
                frame_id: String::new(),
            },
            name: vec!["j".into()],
            position: vec![1.0],
            velocity: vec![],
            effort: vec![],
        };
        let b = encode(&m);
        let body = &b[4..];
        assert_eq!(&body[0..8], &[1, 0, 0, 0, 2, 0, 0, 0]);
        assert_eq!(&body[8..13], &[1, 0, 0, 0, 0]); // "" = length 1, NUL
        assert_eq!(&body[16..20], &[1, 0, 0, 0]); // one name (aligned to 4)
        assert_eq!(&body[20..26], &[2, 0, 0, 0, b'j', 0]);
        assert_eq!(&body[28..32], &[1, 0, 0, 0]); // one position
        assert_eq!(&body[32..40], &1.0f64.to_le_bytes()); // aligned to 8
    }

    #[test]
    fn refuses_what_is_not_cdr() {
        assert_eq!(
            decode::<JointState>(&[0, 1]),
            Err(CdrError::Short { len: 2 })
        );
        assert_eq!(
            decode::<JointState>(&[0, 7, 0, 0, 1]),
            Err(CdrError::Encapsulation { kind: 7 })
        );
        assert!(matches!(
            decode::<JointState>(&[0, 1, 0, 0, 1, 2]),
            Err(CdrError::Fields { .. })
        ));
    }

    #[test]
    fn time_from_and_to_nanoseconds() {
        for ns in [0, 1, 999_999_999, 1_000_000_000, 1_700_000_000_123_456_789] {
            assert_eq!(Time::from_ns(ns).ns(), ns);
        }
        assert_eq!(
            Time::from_ns(-1),
            Time {
                sec: -1,
                nanosec: 999_999_999
            }
        );
    }

    #[test]
    fn definitions_name_their_dependencies() {
        assert_eq!(
            dependencies(JOINT_STATE_DEFINITION),
            ["std_msgs/Header", "builtin_interfaces/Time"]
        );
        assert_eq!(dependencies(POSE_STAMPED_DEFINITION).len(), 5);
    }
}
