"""A robot controller in Python: publishes a recording (revctl's CSV format)
into revctld as JointStates, at the recorded timing, stamped with
CLOCK_MONOTONIC. The coordinate order and layout hash come from the daemon's
description service (or from `revctld --print-layout > FILE`, with --layout)."""

import argparse
import ctypes
import time

import iceoryx2 as iox2
from revctl_msg import FLAG_VELOCITIES, MAX_NQ, Description, DescriptionRequest, JointState, fnv1a64, services

ap = argparse.ArgumentParser()
ap.add_argument("recording")
ap.add_argument("--config", help="daemon.toml (service names)")
ap.add_argument("--layout", help="the output of `revctld --print-layout`")
args = ap.parse_args()
svc = services(args.config)

iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)
if args.layout:
    names = [l.strip() for l in open(args.layout) if l.strip() and not l.startswith("#")]
else:
    describe = node.service_builder(iox2.ServiceName.new(svc["description"]))
    client = describe.request_response(DescriptionRequest, Description).open().client_builder().create()
    pending, response = client.send_copy(DescriptionRequest()), None
    for _ in range(200):  # up to 2 s: the daemon answers within 10 ms of seeing us
        node.wait(iox2.Duration.from_millis(10))
        if (response := pending.receive()) is not None:
            break
        if _ % 20 == 19:
            pending = client.send_copy(DescriptionRequest())
    assert response is not None, f"no answer on service {svc['description']}: is revctld running?"
    names = response.payload().contents.coordinate_names()
layout_hash = fnv1a64("\n".join(names).encode())

lines = [l.strip() for l in open(args.recording) if l.strip() and not l.startswith("#")]
header = lines[0].split(",")
missing = [n for n in names if n not in header]
assert not missing, f"{args.recording} lacks the daemon's coordinates {missing}"
columns = [header.index(n) for n in names]
rows = [[float(x) for x in l.split(",")] for l in lines[1:]]
# v.JOINT columns (simulate --velocities) are sent as measured velocities:
# v holds nv values, the free-flyer's 6 first (not in a recording; revctld
# does not use them), then the joints'
joints = [n for n in names if not n.startswith("root.")]
vcols = [header.index("v." + n) for n in joints if "v." + n in header]
measured = len(vcols) == len(joints)
base = [0.0] * (6 if len(joints) < len(names) else 0)

joint_state = node.service_builder(iox2.ServiceName.new(svc["joint_state"]))
publisher = joint_state.publish_subscribe(JointState).open().publisher_builder().create()
notifier = joint_state.event().open().notifier_builder().create()

start = time.clock_gettime_ns(time.CLOCK_MONOTONIC)
for seq, row in enumerate(rows):
    due = start + round((row[0] - rows[0][0]) * 1e9)
    node.wait(iox2.Duration.from_nanos(max(0, due - time.clock_gettime_ns(time.CLOCK_MONOTONIC))))
    q = (ctypes.c_double * MAX_NQ)(*(row[c] for c in columns))
    v = (ctypes.c_double * MAX_NQ)(*(base + [row[c] for c in vcols] if measured else []))
    stamp = time.clock_gettime_ns(time.CLOCK_MONOTONIC)  # the real clock, at send time
    sample = publisher.loan_uninit()
    flags = FLAG_VELOCITIES if measured else 0
    sample.write_payload(JointState(seq, stamp, layout_hash, len(names), flags, q, v)).send()
    notifier.notify()
print(f"published {len(rows)} samples of {len(names)} coordinates on {svc['joint_state']}")
node.wait(iox2.Duration.from_millis(200))
