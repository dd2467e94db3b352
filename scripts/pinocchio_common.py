"""What the Pinocchio reference scripts share: the reference venv
(re-executing a script with it), the example-robot-data robots, and the
robots a run is about with their task frames.

Imported by scripts/pinocchio_check.py, scripts/pinocchio_timing.py and
scripts/pinocchio_robots.py (their folder is first on ``sys.path``); it
imports neither numpy nor pinocchio, so a script can call
:func:`ensure_pinocchio` before it imports them.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
# revctl's names of the free-flyer's coordinates.
ROOT_COORDINATES = ["root.x", "root.y", "root.z", "root.qx", "root.qy", "root.qz", "root.qw"]


def ensure_pinocchio(script: str) -> None:
    """Re-exec ``script`` under the reference venv when pinocchio is not importable."""
    try:
        import pinocchio  # noqa: F401
        return
    except ImportError:
        pass
    venv = os.environ.get("REVCTL_VENV") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"),
        "revctl-ref",
        "venv",
    )
    py = os.path.join(venv, "bin", "python")
    if os.path.exists(py) and os.environ.get("_REVCTL_REF_REEXEC") != "1":
        os.environ["_REVCTL_REF_REEXEC"] = "1"
        os.execv(py, [py, os.path.abspath(script), *sys.argv[1:]])
    sys.exit(
        "error: cannot import pinocchio; run scripts/setup-venv.sh and use "
        "its venv's python"
    )


def example_robot_data_dir() -> Path:
    """Directory of the example-robot-data robots, found through sys.path."""
    sub = Path("cmeel.prefix", "share", "example-robot-data", "robots")
    for entry in sys.path:
        candidate = Path(entry or ".") / sub
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"no {sub} under any sys.path entry (is example-robot-data installed?)")


def pool_frames(pool: Path) -> list[str]:
    """The frames a pool's contacts and tasks use, in the order they first appear
    (as the bench's ``pool_frames``): the task frames checked and timed."""
    import tomllib

    with open(pool, "rb") as f:
        table = tomllib.load(f)
    frames: list[str] = []
    for key in ("contact", "task"):
        for item in table.get(key, []):
            for frame in ([item["frame"]] if "frame" in item else []) + item.get("frames", []):
                if frame not in frames:
                    frames.append(frame)
    return frames


def default_robots() -> dict[str, tuple[Path, list[str]]]:
    """Name -> (URDF, frames) for the robots checked or timed by default: the
    shipped humanoid and Talos, each with the frames of its pool."""
    try:
        talos = example_robot_data_dir() / "talos_data" / "robots" / "talos_reduced.urdf"
    except FileNotFoundError:
        talos = Path("<example-robot-data missing>/talos_reduced.urdf")
    pools = REPO_ROOT / "config" / "pools"
    return {
        "hrp2": (REPO_ROOT / "config" / "robots" / "hrp2.urdf", pool_frames(pools / "humanoid.toml")),
        "talos": (talos, pool_frames(pools / "talos.toml")),
    }


def resolve_robots(
    robot_args: list[str] | None, frame_args: list[str] | None, skip_missing: bool
) -> list[tuple[str, Path, list[str] | None]]:
    """Turn --robot / --frames arguments into (name, urdf, frames) triples.

    ``--robot NAME=URDF`` adds a robot, ``--robot NAME`` selects a default one.
    ``--frames NAME=a,b`` sets one robot's frames, ``--frames a,b`` those of
    every robot without a specific list. A robot that is neither a default
    one nor given frames gets ``None``: all its BODY frames.
    """
    defaults = default_robots()
    specs: list[tuple[str, Path, list[str] | None]] = []
    for arg in robot_args or list(defaults):
        name, sep, urdf = arg.partition("=")
        if not name:
            raise SystemExit(f"error: bad --robot {arg!r}, expected NAME=URDF or NAME")
        if sep:
            default_frames = defaults[name][1] if name in defaults else None
            specs.append((name, Path(urdf).expanduser(), default_frames))
        elif name in defaults:
            specs.append((name, defaults[name][0], defaults[name][1]))
        else:
            raise SystemExit(
                f"error: unknown robot {name!r} (known: {', '.join(defaults)}); use NAME=URDF"
            )
    per_robot: dict[str, list[str]] = {}
    common: list[str] | None = None
    for arg in frame_args or []:
        name, sep, lst = arg.partition("=")
        frames = [f for f in (lst if sep else name).split(",") if f]
        if sep:
            per_robot[name] = frames
        else:
            common = frames
    out = []
    for name, urdf, frames in specs:
        frames = per_robot.get(name, common if common is not None else frames)
        if not urdf.is_file():
            msg = f"robot {name}: URDF not found: {urdf}"
            if skip_missing:
                print(f"warning: {msg} (skipped)", file=sys.stderr)
                continue
            raise SystemExit(f"error: {msg} (pass --skip-missing to skip it)")
        out.append((name, urdf, frames))
    return out
