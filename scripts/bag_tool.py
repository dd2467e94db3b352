#!/usr/bin/env python3
"""ROS 2 bags (MCAP) made and read by an independent implementation: the
`mcap` and `mcap-ros2-support` packages from PyPI (scripts/setup-venv.sh),
not revctl's reader or writer. Used by tests/bag.rs and tests/bag_record.rs.

  bag_tool.py write RECORDING.csv OUT.mcap [options]
      A revctl recording (CSV) as sensor_msgs/msg/JointState messages, with
      the perturbations a real robot's log has (see --help).
  bag_tool.py dump BAG.mcap
      Prints one JSON object: every JointState (stamp, log time, names, the
      bits of its positions and velocities), every PoseStamped (its bits), the JSON messages of
      /revctl/hypothesis checked against the JSON schema the file carries
      (jsonschema), and the metadata records. Exit 1 if a message does not
      validate.
"""

import argparse
import json
import random
import struct
import sys

import numpy as np
from mcap.reader import make_reader
from mcap.writer import CompressionType
from mcap_ros2.reader import read_ros2_messages
from mcap_ros2.writer import Writer

SEP = "=" * 80 + "\n"
TIME = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
HEADER = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
POINT = "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n"
QUATERNION = "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"
POSE = "MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n"
VECTOR3 = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"

JOINT_STATE = (
    "# This is a message that holds data to describe the state of a set of torque controlled joints.\n"
    "std_msgs/Header header\n\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n"
    + SEP + HEADER + SEP + TIME
)
POSE_STAMPED = "std_msgs/Header header\nPose pose\n" + SEP + HEADER + SEP + TIME + SEP + POSE + SEP + POINT + SEP + QUATERNION
ODOMETRY = (
    "std_msgs/Header header\nstring child_frame_id\n"
    "geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n"
    + SEP + HEADER + SEP + TIME
    + SEP + "MSG: geometry_msgs/PoseWithCovariance\nPose pose\nfloat64[36] covariance\n"
    + SEP + POSE + SEP + POINT + SEP + QUATERNION
    + SEP + "MSG: geometry_msgs/TwistWithCovariance\nTwist twist\nfloat64[36] covariance\n"
    + SEP + "MSG: geometry_msgs/Twist\nVector3 linear\nVector3 angular\n"
    + SEP + VECTOR3
)
STRING = "string data\n"

ROOT = ["root.x", "root.y", "root.z", "root.qx", "root.qy", "root.qz", "root.qw"]


def read_csv(path):
    """Column names and an array of rows of a revctl recording."""
    header, rows = None, []
    with open(path) as f:
        for line in f:
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            cells = line.split(",")
            if header is None:
                header = cells
            else:
                rows.append([float(c) for c in cells])
    return header, np.array(rows)


def bits(x):
    """The IEEE 754 bits of a float64, as an integer (exact in any JSON reader)."""
    return struct.unpack("<Q", struct.pack("<d", x))[0]


def stamp(ns):
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def write(args):
    header, rows = read_csv(args.csv)
    col = {c: i for i, c in enumerate(header)}
    joints = [c for c in header[1:] if c not in ROOT and not c.startswith("v.")]
    joints = [j for j in joints if j not in args.drop]
    velocities = args.velocities and all(f"v.{j}" in col for j in joints)
    t = rows[:, 0]
    dt = float(np.median(np.diff(t)))
    rng = random.Random(args.seed)
    # the stamps, jittered by up to ±jitter periods; the values measured at
    # the jittered times (linear interpolation of the recording)
    ts = np.array([tk + rng.uniform(-args.jitter, args.jitter) * dt for tk in t])
    ts = np.clip(ts, t[0], t[-1])
    ts = np.maximum.accumulate(ts)

    def value(name, k):
        if args.jitter == 0.0:
            return float(rows[k, col[name]])
        return float(np.interp(ts[k], t, rows[:, col[name]]))

    compression = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
    with open(args.out, "wb") as f:
        w = Writer(f, compression=compression[args.compression])
        if args.wrong_type:
            schema = w.register_msgdef("std_msgs/msg/String", STRING)
        else:
            schema = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE)
        base_schema = None
        if args.base:
            kind, _ = args.base
            base_schema = w.register_msgdef(
                "geometry_msgs/msg/PoseStamped" if kind == "pose" else "nav_msgs/msg/Odometry",
                POSE_STAMPED if kind == "pose" else ODOMETRY,
            )
        if args.other_topic:
            other = w.register_msgdef("std_msgs/msg/String", STRING)
        origin = int(args.origin * 1e9)
        extra = [f"extra_joint_{i}" for i in range(args.extra)]
        for k in range(len(t)):
            ns = origin + int(round(ts[k] * 1e9))
            log_time = ns + 250_000  # the recorder logs a little later
            names = list(joints) + extra
            pos = [value(j, k) for j in joints] + [rng.uniform(-1, 1) for _ in extra]
            vel = [value(f"v.{j}", k) for j in joints] + [0.0 for _ in extra] if velocities else []
            if args.shuffle is not None:
                order = list(range(len(names)))
                rng.shuffle(order)
                names = [names[i] for i in order]
                pos = [pos[i] for i in order]
                vel = [vel[i] for i in order] if vel else []
            if args.empty_positions == k + 1:
                pos, vel = [], []
            hdr = {"stamp": {"sec": 0, "nanosec": 0} if args.no_stamps else stamp(ns), "frame_id": ""}
            if args.wrong_type:
                msg = {"data": json.dumps(dict(zip(names, pos)))}
            else:
                msg = {"header": hdr, "name": names, "position": pos, "velocity": vel, "effort": []}
            w.write_message(args.topic, schema, msg, log_time=log_time, publish_time=ns)
            if base_schema is not None:
                kind, topic = args.base
                q = [value(c, k) for c in ROOT]
                pose = {
                    "position": {"x": q[0], "y": q[1], "z": q[2]},
                    "orientation": {"x": q[3], "y": q[4], "z": q[5], "w": q[6]},
                }
                bhdr = {"stamp": stamp(ns), "frame_id": "world"}
                if kind == "pose":
                    bmsg = {"header": bhdr, "pose": pose}
                else:
                    zero = {"x": 0.0, "y": 0.0, "z": 0.0}
                    bmsg = {
                        "header": bhdr,
                        "child_frame_id": "base_link",
                        "pose": {"pose": pose, "covariance": [0.0] * 36},
                        "twist": {"twist": {"linear": zero, "angular": zero}, "covariance": [0.0] * 36},
                    }
                w.write_message(topic, base_schema, bmsg, log_time=log_time, publish_time=ns)
            if args.other_topic:
                w.write_message(args.other_topic, other, {"data": "hello"}, log_time=log_time, publish_time=ns)
        w.finish()


def dump(args):
    out = {"joint_states": [], "base_poses": [], "hypotheses": [], "metadata": {}, "channels": {}}
    for m in read_ros2_messages(args.bag, topics=["/joint_states", "/revctl/base_pose"]):
        r = m.ros_msg
        ns = r.header.stamp.sec * 1_000_000_000 + r.header.stamp.nanosec
        if m.channel.topic == "/joint_states":
            out["joint_states"].append({
                "stamp_ns": ns,
                "log_time": m.log_time_ns,
                "name": list(r.name),
                "position_bits": [bits(x) for x in r.position],
                "velocity_bits": [bits(x) for x in r.velocity],
            })
        else:
            p, o = r.pose.position, r.pose.orientation
            out["base_poses"].append({
                "stamp_ns": ns,
                "frame_id": r.header.frame_id,
                "pose_bits": [bits(x) for x in (p.x, p.y, p.z, o.x, o.y, o.z, o.w)],
            })
    import jsonschema

    with open(args.bag, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for ch in summary.channels.values():
            sc = summary.schemas.get(ch.schema_id)
            out["channels"][ch.topic] = {
                "message_encoding": ch.message_encoding,
                "schema": sc.name if sc else "",
                "schema_encoding": sc.encoding if sc else "",
            }
        for md in reader.iter_metadata():
            out["metadata"][md.name] = dict(md.metadata)
        validator = None
        for schema, channel, message in reader.iter_messages(topics=["/revctl/hypothesis"]):
            if validator is None:
                assert schema.encoding == "jsonschema", schema.encoding
                doc = json.loads(schema.data)
                jsonschema.Draft202012Validator.check_schema(doc)
                validator = jsonschema.Draft202012Validator(doc)
                out["hypothesis_schema"] = {"name": schema.name, "title": doc.get("title")}
            h = json.loads(message.data)
            errors = sorted(validator.iter_errors(h), key=str)
            if errors:
                print(f"hypothesis {len(out['hypotheses']) + 1} does not validate: {errors[0].message}", file=sys.stderr)
                sys.exit(1)
            out["hypotheses"].append({"log_time": message.log_time, "message": h})
    json.dump(out, sys.stdout)
    print()


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)
    w = sub.add_parser("write", help="a recording (CSV) as a ROS 2 bag")
    w.add_argument("csv")
    w.add_argument("out")
    w.add_argument("--topic", default="/joint_states")
    w.add_argument("--shuffle", type=int, metavar="SEED", help="joint order shuffled in every message")
    w.add_argument("--extra", type=int, default=0, metavar="N", help="N joints the robot lacks, random values")
    w.add_argument("--jitter", type=float, default=0.0, metavar="F", help="stamps jittered by up to ±F periods, values at those times")
    w.add_argument("--seed", type=int, default=1)
    w.add_argument("--drop", action="append", default=[], metavar="JOINT", help="leave a joint out of every message")
    w.add_argument("--base", nargs=2, metavar=("pose|odometry", "TOPIC"), help="the root columns as a pose topic")
    w.add_argument("--origin", type=float, default=1_700_000_000.0, metavar="S", help="stamp of t = 0 (s since the epoch)")
    w.add_argument("--no-stamps", action="store_true", help="header.stamp left at zero")
    w.add_argument("--empty-positions", type=int, metavar="K", help="message K without positions")
    w.add_argument("--wrong-type", action="store_true", help="the topic as std_msgs/msg/String")
    w.add_argument("--other-topic", metavar="TOPIC", help="also a std_msgs/msg/String topic")
    w.add_argument("--velocities", action="store_true", help="the v.JOINT columns as velocities")
    w.add_argument("--compression", choices=["zstd", "lz4", "none"], default="zstd")
    d = sub.add_parser("dump", help="a bag's messages as JSON, hypotheses validated")
    d.add_argument("bag")
    args = p.parse_args()
    if args.command == "write":
        if args.base and args.base[0] not in ("pose", "odometry"):
            p.error("--base takes pose or odometry")
        write(args)
    else:
        dump(args)


if __name__ == "__main__":
    main()
