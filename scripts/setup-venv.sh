#!/usr/bin/env bash
# Create (or reuse) the Python virtual environment holding the Pinocchio
# reference used by scripts/pinocchio_check.py and scripts/pinocchio_timing.py,
# the example-robot-data robots (Talos, G1), and iceoryx2's Python bindings
# for the Python example controller (examples/python/, tests/python_examples.rs),
# and an MCAP writer and reader that are not revctl's (mcap, mcap-ros2-support)
# with a JSON-schema validator, for the ROS 2 bag tests (tests/bag.rs,
# tests/bag_record.rs, scripts/bag_tool.py).
#
#   VENV=$(scripts/setup-venv.sh | tail -n 1)
#   "$VENV/bin/python" scripts/pinocchio_check.py target/release/revctl
#
# Location: ${REVCTL_VENV:-${XDG_CACHE_HOME:-$HOME/.cache}/revctl-ref/venv}.
# Idempotent: nothing is installed when the venv already imports pinocchio,
# iceoryx2, mcap, mcap_ros2 and jsonschema at the pinned versions and ships
# the example-robot-data robots. No sudo; needs python3 with the
# venv module and network access to PyPI on first run only.
# Progress goes to stderr; the last (only) line on stdout is the venv path.
set -euo pipefail

PIN_VERSION=4.1.0
ERD_VERSION=6.0.0
# The same version as the Rust crate (Cargo.toml): the wire's service layout must match.
IOX2_VERSION=0.10.0
MCAP_VERSION=1.6.0
MCAP_ROS2_VERSION=0.6.0
JSONSCHEMA_VERSION=4.26.0

VENV="${REVCTL_VENV:-${XDG_CACHE_HOME:-$HOME/.cache}/revctl-ref/venv}"

log() { printf 'setup-venv: %s\n' "$*" >&2; }

ready() {
    [ -x "$VENV/bin/python" ] || return 1
    IOX2_VERSION=$IOX2_VERSION MCAP_VERSION=$MCAP_VERSION MCAP_ROS2_VERSION=$MCAP_ROS2_VERSION \
        JSONSCHEMA_VERSION=$JSONSCHEMA_VERSION "$VENV/bin/python" - <<'EOF' >/dev/null 2>&1
import os, sys
from importlib.metadata import version
import pinocchio  # noqa: F401
import iceoryx2  # noqa: F401
import mcap_ros2.reader  # noqa: F401
import jsonschema  # noqa: F401
for package, pin in [("iceoryx2", "IOX2_VERSION"), ("mcap", "MCAP_VERSION"),
                     ("mcap-ros2-support", "MCAP_ROS2_VERSION"), ("jsonschema", "JSONSCHEMA_VERSION")]:
    if version(package) != os.environ[pin]:
        sys.exit(1)
sub = os.path.join("cmeel.prefix", "share", "example-robot-data", "robots")
sys.exit(0 if any(os.path.isdir(os.path.join(p, sub)) for p in sys.path) else 1)
EOF
}

if ready; then
    log "reusing $VENV"
else
    if [ ! -x "$VENV/bin/python" ]; then
        log "creating venv at $VENV"
        mkdir -p "$(dirname "$VENV")"
        python3 -m venv "$VENV"
    fi
    log "installing pin==$PIN_VERSION example-robot-data==$ERD_VERSION iceoryx2==$IOX2_VERSION mcap==$MCAP_VERSION mcap-ros2-support==$MCAP_ROS2_VERSION jsonschema==$JSONSCHEMA_VERSION (this can take a minute)"
    "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check \
        "pin==$PIN_VERSION" "example-robot-data==$ERD_VERSION" "iceoryx2==$IOX2_VERSION" \
        "mcap==$MCAP_VERSION" "mcap-ros2-support==$MCAP_ROS2_VERSION" "jsonschema==$JSONSCHEMA_VERSION" >&2
    if ! ready; then
        log "error: $VENV still cannot import pinocchio, iceoryx2 $IOX2_VERSION, mcap $MCAP_VERSION, mcap_ros2 $MCAP_ROS2_VERSION, jsonschema $JSONSCHEMA_VERSION / find example-robot-data"
        exit 1
    fi
    log "done"
fi

printf '%s\n' "$VENV"
