"""ctypes mirror of daemon/include/revctl_msg.h (revctl's wire format, src/msg.rs
and src/description.rs): the payloads, the service names of a daemon.toml, and
the layout hash. Shared by controller.py and listener.py."""

import ctypes
import os
import tomllib

MAX_NQ = 128  # REVCTL_MAX_NQ: the sizes must match the Rust side's exactly
MAX_ACTIVE = 16
NAME_LEN = 64
KIND_LEN = 16
MAX_TASKS = 64
FLAG_VELOCITIES = 1  # JointState.flags bit 0: v holds nv valid velocities


class JointState(ctypes.Structure):
    """Controller -> daemon, one per control step."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),  # CLOCK_MONOTONIC
        ("layout_hash", ctypes.c_uint64),
        ("nq", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
        ("q", ctypes.c_double * MAX_NQ),
        ("v", ctypes.c_double * MAX_NQ),
    ]

    @staticmethod
    def type_name() -> str:
        return "revctl::JointState"


class Hypothesis(ctypes.Structure):
    """Daemon -> clients, one per hop: `active` indexes the pool's tasks."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("window_start_ns", ctypes.c_uint64),
        ("window_end_ns", ctypes.c_uint64),
        ("layout_hash", ctypes.c_uint64),
        ("pool_hash", ctypes.c_uint64),
        ("n_active", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
        ("active", ctypes.c_uint8 * MAX_ACTIVE),
        ("residues", ctypes.c_double * MAX_ACTIVE),
        ("gains", ctypes.c_double * MAX_ACTIVE),
        ("norm_initial", ctypes.c_double),
        ("norm_final", ctypes.c_double),
        ("norms_after", ctypes.c_double * MAX_ACTIVE),
        ("samples", ctypes.c_uint32),
        ("n_norms", ctypes.c_uint32),
        ("accepted", ctypes.c_uint64),
        ("rejected", ctypes.c_uint64),
        ("dropped", ctypes.c_uint64),
    ]

    @staticmethod
    def type_name() -> str:
        return "revctl::Hypothesis"


class DescriptionRequest(ctypes.Structure):
    _fields_ = [("kind", ctypes.c_uint32), ("reserved", ctypes.c_uint32)]

    @staticmethod
    def type_name() -> str:
        return "revctl::DescriptionRequest"


class Description(ctypes.Structure):
    """The daemon's robot (coordinate order, layout hash) and pool (task names)."""

    _fields_ = [
        ("layout_hash", ctypes.c_uint64),
        ("pool_hash", ctypes.c_uint64),
        ("nq", ctypes.c_uint32),
        ("nv", ctypes.c_uint32),
        ("n_tasks", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
        ("robot", ctypes.c_char * NAME_LEN),
        ("pool", ctypes.c_char * NAME_LEN),
        ("contact", ctypes.c_char * NAME_LEN),
        ("coordinates", (ctypes.c_char * NAME_LEN) * MAX_NQ),
        ("tasks", (ctypes.c_char * NAME_LEN) * MAX_TASKS),
        ("kinds", (ctypes.c_char * KIND_LEN) * MAX_TASKS),
        ("dims", ctypes.c_uint32 * MAX_TASKS),
    ]

    @staticmethod
    def type_name() -> str:
        return "revctl::Description"

    def coordinate_names(self) -> list[str]:
        return [self.coordinates[i].value.decode() for i in range(self.nq)]

    def task_names(self) -> list[str]:
        return [self.tasks[i].value.decode() for i in range(self.n_tasks)]


def fnv1a64(data: bytes) -> int:
    """The layout hash is fnv1a64 of the coordinate names joined by '\\n'."""
    h = 0xCBF29CE484222325
    for b in data:
        h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def services(config: str | None = None) -> dict[str, str]:
    """The [services] of a daemon.toml (--config, else REVCTL_CONFIG, else the defaults)."""
    path = config or os.environ.get("REVCTL_CONFIG")
    if path is None:
        names = ("joint_state", "hypothesis", "status", "description")
        return {n: f"revctl/{n}" for n in names}
    with open(path, "rb") as f:
        return tomllib.load(f)["services"]
