"""Prints revctld's hypotheses: the active tasks by name (from the daemon's
description service, asked again whenever the pool hash changes)."""

import argparse

import iceoryx2 as iox2
from revctl_msg import Description, DescriptionRequest, Hypothesis, services

ap = argparse.ArgumentParser()
ap.add_argument("--config", help="daemon.toml (service names)")
ap.add_argument("--count", type=int, help="stop after N hypotheses")
args = ap.parse_args()
svc = services(args.config)

iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)
hypotheses = node.service_builder(iox2.ServiceName.new(svc["hypothesis"]))
subscriber = hypotheses.publish_subscribe(Hypothesis).open().subscriber_builder().create()
describe = node.service_builder(iox2.ServiceName.new(svc["description"]))
client = describe.request_response(DescriptionRequest, Description).open().client_builder().create()


def describe_pool(pool_hash: int) -> list[str]:
    """The task names of the daemon's pool, waiting until they are those of `pool_hash`."""
    while True:
        pending = client.send_copy(DescriptionRequest())
        for _ in range(20):
            node.wait(iox2.Duration.from_millis(10))
            if (response := pending.receive()) is not None:
                d = response.payload().contents
                if d.pool_hash == pool_hash:
                    return d.task_names()


def more() -> bool:
    return args.count is None or seen < args.count


names, pool_hash, seen = [], None, 0
try:
    while more():
        node.wait(iox2.Duration.from_millis(10))
        while more() and (sample := subscriber.receive()) is not None:
            h = sample.payload().contents
            if h.pool_hash != pool_hash:
                names, pool_hash = describe_pool(h.pool_hash), h.pool_hash
            active = [names[h.active[k]] for k in range(h.n_active)]
            print(f"{h.seq} {h.samples} samples: {' '.join(active)}", flush=True)
            seen += 1
except iox2.NodeWaitFailure:
    pass
