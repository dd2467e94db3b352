#!/usr/bin/env python3
"""Cross-check ``revctl model`` kinematics against Pinocchio.

Usage::

    pinocchio_check.py REVCTL_BIN [--trials N] [--seed S] [--tol T]
                       [--robot NAME=URDF | --robot NAME ...]
                       [--frames [NAME=]a,b,c ...] [--skip-missing] [-v]

For every robot (default: the shipped humanoid ``hrp2`` =
``config/robots/hrp2.urdf`` relative to the repository root, and Talos from
example-robot-data) and for N random configurations, the script writes q to a
temporary JSON file, runs::

    REVCTL_BIN model --robot URDF --q FILE --frames a,b,... --json

and compares its JSON output with Pinocchio built with the same conventions:

* model: ``pin.buildModelFromUrdf(URDF, pin.JointModelFreeFlyer())``;
  q = [x y z qx qy qz qw, joints in Pinocchio's order];
* ``nq``, ``nv`` and ``coordinates`` (must be ``root.x root.y root.z root.qx
  root.qy root.qz root.qw`` followed by ``model.names[2:]``), exact match;
* ``mass`` vs ``pin.computeTotalMass(model)``;
* ``frames[F].translation`` / ``.rotation`` (3x3, rows) vs ``data.oMf`` after
  ``pin.framesForwardKinematics``;
* ``frames[F].jacobian`` (6 rows of nv: linear then angular) vs
  ``pin.computeJointJacobians`` + ``pin.getFrameJacobian(..., LOCAL_WORLD_ALIGNED)``;
* ``com`` vs ``pin.centerOfMass``, ``com_jacobian`` (3 rows of nv) vs
  ``pin.jacobianCenterOfMass``.

Random configurations: ``pin.seed(k)`` then ``pin.randomConfiguration`` with
the position limits clamped to [-3, 3]; the free-flyer position is drawn
~N(0, 1) from a seeded numpy generator and the orientation is the unit
quaternion ``pin.Quaternion(pin.SE3.Random().rotation).coeffs()``, whose sign
is flipped with probability 1/2 (q and -q are the same rotation; this makes
sure both halves of the double cover are exercised).

One summary line per robot is printed, e.g.::

    talos: 50 configurations, max abs error placement 3.1e-15, jacobian ...,
    com ..., com_jacobian ..., mass ... -> OK

Exit status: 0 if every error is <= TOL (default 1e-9) and all sizes/names
match; 1 otherwise, including when revctl fails (its stderr is printed), a
robot's URDF is missing (unless --skip-missing) or nothing could be checked.

Needs Python 3.11 + numpy + pinocchio (pin 4.1.0); when ``import pinocchio``
fails the script re-executes itself with the reference venv created by
scripts/setup-venv.sh if that venv exists.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from pinocchio_common import ROOT_COORDINATES, ensure_pinocchio, resolve_robots

ensure_pinocchio(__file__)

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

REQUIRED_KEYS = ("nq", "nv", "coordinates", "mass", "frames", "com", "com_jacobian")
QUANTITIES = ("translation", "rotation", "jacobian", "com", "com_jacobian", "mass")


def random_configuration(model, rng: np.random.Generator, pin_seed: int) -> np.ndarray:
    """Random q within the (clamped) limits, free-flyer position ~N(0,1)."""
    lower = np.clip(model.lowerPositionLimit, -3.0, 3.0)
    upper = np.clip(model.upperPositionLimit, -3.0, 3.0)
    pin.seed(pin_seed)
    q = np.array(pin.randomConfiguration(model, lower, upper), dtype=float)
    q[0:3] = rng.normal(size=3)
    quat = np.array(pin.Quaternion(pin.SE3.Random().rotation).coeffs(), dtype=float)
    quat /= np.linalg.norm(quat)
    if rng.random() < 0.5:
        quat = -quat
    q[3:7] = quat
    return q


def expected_coordinates(model) -> list[str]:
    """Coordinate names per the revctl convention; only 1-dof joints named."""
    names = list(model.names)
    multi = [names[i] for i in range(2, model.njoints) if model.joints[i].nq != 1]
    if multi:
        raise SystemExit(
            "error: coordinate naming is only defined for 1-dof joints below the root; "
            f"multi-dof joints: {', '.join(multi)}"
        )
    return ROOT_COORDINATES + names[2:]


class Mismatch(Exception):
    """A structural difference (sizes, names, missing keys, non-finite values)."""


@dataclass
class Worst:
    """Running maximum of one quantity's absolute error, with its location."""

    value: float = 0.0
    where: str = ""

    def update(self, err: float, where: str) -> None:
        if err > self.value or (math.isnan(err) and not math.isnan(self.value)):
            self.value, self.where = err, where


@dataclass
class RobotResult:
    name: str
    trials: int = 0
    worst: dict[str, Worst] = field(default_factory=lambda: {k: Worst() for k in QUANTITIES})
    mismatch: str | None = None


def as_array(value, shape: tuple[int, ...], what: str) -> np.ndarray:
    """Convert a JSON value to a float array of exactly ``shape``."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise Mismatch(f"{what}: not a numeric array ({exc})") from None
    if arr.shape != shape:
        raise Mismatch(f"{what}: shape {arr.shape}, expected {shape}")
    if not np.all(np.isfinite(arr)):
        raise Mismatch(f"{what}: non-finite value")
    return arr


def max_abs(got: np.ndarray, want: np.ndarray) -> tuple[float, str]:
    """Max abs difference and the index where it occurs."""
    diff = np.abs(got - want)
    if diff.size == 0:
        return 0.0, ""
    idx = np.unravel_index(int(np.argmax(diff)), diff.shape)
    return float(diff[idx]), f"[{','.join(map(str, idx))}] got {float(got[idx])!r} want {float(want[idx])!r}"


def run_revctl(revctl: str, urdf: Path, qfile: Path, frames: list[str], timeout: float) -> dict:
    """Run ``revctl model`` and parse its JSON; exit 1 if it fails."""
    cmd = [revctl, "model", "--robot", str(urdf), "--q", str(qfile), "--frames", ",".join(frames), "--json"]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        print(f"error: revctl timed out after {timeout}s: {' '.join(cmd)}", file=sys.stderr)
        sys.exit(1)
    except OSError as exc:
        print(f"error: cannot run {revctl}: {exc}", file=sys.stderr)
        sys.exit(1)
    if proc.returncode != 0:
        print(f"error: revctl exited with code {proc.returncode}: {' '.join(cmd)}", file=sys.stderr)
        sys.stderr.write(proc.stderr if proc.stderr.endswith("\n") or not proc.stderr else proc.stderr + "\n")
        sys.exit(1)
    try:
        out = json.loads(proc.stdout)
    except json.JSONDecodeError as exc:
        raise Mismatch(f"revctl stdout is not JSON ({exc}): {proc.stdout[:200]!r}") from None
    if not isinstance(out, dict):
        raise Mismatch("revctl JSON is not an object")
    return out


def compare_one(model, data, q, frame_ids: dict[str, int], coords: list[str], out: dict,
                res: RobotResult, trial: int) -> None:
    """Compare one revctl output with Pinocchio at q; update res.worst."""
    missing = [k for k in REQUIRED_KEYS if k not in out]
    if missing:
        raise Mismatch(f"missing keys {missing}")
    if out["nq"] != model.nq or out["nv"] != model.nv:
        raise Mismatch(f"nq/nv = {out['nq']}/{out['nv']}, expected {model.nq}/{model.nv}")
    if out["coordinates"] != coords:
        got = out["coordinates"]
        if not isinstance(got, list) or len(got) != len(coords):
            raise Mismatch(f"coordinates has {len(got) if isinstance(got, list) else '?'} entries, expected {len(coords)}")
        i = next(i for i, (a, b) in enumerate(zip(got, coords)) if a != b)
        raise Mismatch(f"coordinates[{i}] = {got[i]!r}, expected {coords[i]!r}")
    nv = model.nv
    tag = f"q#{trial}"

    mass = as_array(out["mass"], (), "mass")
    res.worst["mass"].update(abs(float(mass) - pin.computeTotalMass(model)), tag)

    frames = out["frames"]
    if not isinstance(frames, dict) or set(frames) != set(frame_ids):
        got = sorted(frames) if isinstance(frames, dict) else frames
        raise Mismatch(f"frames keys {got}, expected {sorted(frame_ids)}")

    pin.framesForwardKinematics(model, data, q)
    pin.computeJointJacobians(model, data, q)
    for name, fid in frame_ids.items():
        f = frames[name]
        if not isinstance(f, dict):
            raise Mismatch(f"frames.{name} is not an object")
        for key in ("translation", "rotation", "jacobian"):
            if key not in f:
                raise Mismatch(f"frames.{name}: missing {key}")
        oMf = data.oMf[fid]
        checks = (
            ("translation", as_array(f["translation"], (3,), f"frames.{name}.translation"), np.array(oMf.translation)),
            ("rotation", as_array(f["rotation"], (3, 3), f"frames.{name}.rotation"), np.array(oMf.rotation)),
            ("jacobian", as_array(f["jacobian"], (6, nv), f"frames.{name}.jacobian"),
             np.array(pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED))),
        )
        for key, got, want in checks:
            err, idx = max_abs(got, want)
            res.worst[key].update(err, f"{tag} {name} {key}{idx}")

    com = np.array(pin.centerOfMass(model, data, q))
    err, idx = max_abs(as_array(out["com"], (3,), "com"), com)
    res.worst["com"].update(err, f"{tag} com{idx}")
    jcom = np.array(pin.jacobianCenterOfMass(model, data, q))
    err, idx = max_abs(as_array(out["com_jacobian"], (3, nv), "com_jacobian"), jcom)
    res.worst["com_jacobian"].update(err, f"{tag} com_jacobian{idx}")


def check_robot(name: str, urdf: Path, frames: list[str] | None, args, tmpdir: Path) -> RobotResult:
    res = RobotResult(name)
    try:
        model = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
    except (ValueError, RuntimeError) as exc:
        res.mismatch = f"Pinocchio cannot load {urdf}: {exc}"
        return res
    data = model.createData()
    if frames is None:
        frames = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
        print(f"note: {name}: no frames given, checking all {len(frames)} BODY frames", file=sys.stderr)
    unknown = [f for f in frames if not model.existFrame(f)]
    if unknown:
        res.mismatch = f"frames not in the Pinocchio model: {', '.join(unknown)}"
        return res
    frame_ids = {f: model.getFrameId(f) for f in frames}
    coords = expected_coordinates(model)
    rng = np.random.default_rng(args.seed)
    qfile = tmpdir / f"{name}.q.json"
    for k in range(args.trials):
        q = random_configuration(model, rng, (args.seed * 1_000_003 + k) % 2**31)
        qfile.write_text(json.dumps([float(x) for x in q]))
        try:
            out = run_revctl(args.revctl, urdf, qfile, frames, args.timeout)
            compare_one(model, data, q, frame_ids, coords, out, res, k)
        except Mismatch as exc:
            res.mismatch = f"configuration #{k}: {exc}"
            if args.verbose:
                print(f"  q = {json.dumps([float(x) for x in q])}", file=sys.stderr)
            return res
        res.trials += 1
    return res


def report(res: RobotResult, tol: float, verbose: bool) -> bool:
    """Print the summary line of one robot; return True if it passed."""
    w = res.worst
    placement = max(w["translation"].value, w["rotation"].value)
    parts = [
        f"placement {placement:.1e}",
        f"jacobian {w['jacobian'].value:.1e}",
        f"com {w['com'].value:.1e}",
        f"com_jacobian {w['com_jacobian'].value:.1e}",
        f"mass {w['mass'].value:.1e}",
    ]
    bad = [k for k in QUANTITIES if not w[k].value <= tol]
    ok = res.mismatch is None and not bad
    status = "OK" if ok else "FAIL"
    print(f"{res.name}: {res.trials} configurations, max abs error {', '.join(parts)} -> {status}")
    if res.mismatch:
        print(f"  mismatch: {res.mismatch}")
    for k in QUANTITIES:
        if k in bad or (verbose and w[k].where):
            print(f"  {k}: {w[k].value:.3e} at {w[k].where}" + (f" (> tol {tol:g})" if k in bad else ""))
    return ok


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description="Cross-check `revctl model --json` against Pinocchio on random configurations.",
        epilog="Exit status 0 if all errors <= --tol and all sizes/names match, 1 otherwise.",
    )
    ap.add_argument("revctl", metavar="REVCTL_BIN", help="path to the revctl binary")
    ap.add_argument("--trials", type=int, default=50, help="random configurations per robot (default 50)")
    ap.add_argument("--robot", action="append", metavar="NAME=URDF",
                    help="robot to check, repeatable; NAME alone selects a default robot "
                         "(hrp2, talos); default: hrp2 and talos")
    ap.add_argument("--frames", action="append", metavar="[NAME=]a,b,..",
                    help="frames to check, for robot NAME or for all robots; repeatable")
    ap.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    ap.add_argument("--tol", type=float, default=1e-9, help="max allowed abs error (default 1e-9)")
    ap.add_argument("--timeout", type=float, default=120.0, help="seconds per revctl run (default 120)")
    ap.add_argument("--skip-missing", action="store_true",
                    help="warn about and skip robots whose URDF is missing instead of failing")
    ap.add_argument("-v", "--verbose", action="store_true", help="print where each maximum occurs")
    args = ap.parse_args(argv)
    if args.trials < 1:
        ap.error("--trials must be >= 1")

    revctl = Path(args.revctl)
    if os.sep in args.revctl:
        if not (revctl.is_file() and os.access(revctl, os.X_OK)):
            print(f"error: {args.revctl} is not an executable file", file=sys.stderr)
            return 1
        args.revctl = str(revctl.resolve())

    robots = resolve_robots(args.robot, args.frames, args.skip_missing)
    if not robots:
        print("error: no robot to check", file=sys.stderr)
        return 1
    all_ok = True
    with tempfile.TemporaryDirectory(prefix="revctl-check-") as tmp:
        for name, urdf, frames in robots:
            res = check_robot(name, urdf, frames, args, Path(tmp))
            all_ok &= report(res, args.tol, args.verbose)
    return 0 if all_ok else 1


if __name__ == "__main__":
    sys.exit(main())
