#!/usr/bin/env python3
"""Every URDF of example-robot-data: ``revctl model`` against Pinocchio.

Usage::

    pinocchio_robots.py REVCTL_BIN [--trials N] [--seed S] [--tol T] [-v] [URDF ...]

For each URDF (default: every ``*.urdf`` under example-robot-data's
``robots/`` directory, found through ``sys.path``) that Pinocchio loads with a
free-flyer root (``pin.buildModelFromUrdf(URDF, pin.JointModelFreeFlyer())``),
and for N random configurations (default 3), runs::

    REVCTL_BIN model --robot URDF --q FILE --frames a,b,... --json

and compares, to TOL (default 1e-9):

* ``nq``/``nv`` (revctl's nq is Pinocchio's minus one per continuous joint:
  Pinocchio's cos/sin pair is one angle in revctl) and ``coordinates``
  (``root.x .. root.qw`` then ``model.names[2:]``);
* ``mass`` vs ``pin.computeTotalMass``;
* every BODY frame whose name is unique in the model: placement
  (``data.oMf``) and LOCAL_WORLD_ALIGNED frame Jacobian;
* ``com`` vs ``pin.centerOfMass``, ``com_jacobian`` vs
  ``pin.jacobianCenterOfMass``.

Random configurations: ``pin.randomConfiguration`` within the position limits
clamped to [-3, 3] (seeded), the free-flyer position ~N(0, 1) and a random
unit quaternion. A continuous joint's (cos, sin) becomes ``atan2(sin, cos)``.

Mimic joints are independent joints in both (Pinocchio's default).

Prints one line per file with -v (or on failure), then the summary line::

    example-robot-data: 68/68 URDFs match Pinocchio (1e-9, 3 configurations each); 1 skipped (Pinocchio cannot load it: ur3.urdf)

Exit status 0 if every file Pinocchio loads matches and there is at least
one; 1 otherwise. Needs the reference venv (scripts/setup-venv.sh); re-executes
itself with it when ``import pinocchio`` fails and the venv exists.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from pinocchio_common import ROOT_COORDINATES, ensure_pinocchio, example_robot_data_dir

ensure_pinocchio(__file__)

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402


def load(urdf: Path):
    """Pinocchio's model with a free-flyer, or None (urdfdom's own messages silenced)."""
    saved = os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 2)
    try:
        return pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
    except Exception:  # noqa: BLE001 - any failure means "Pinocchio does not load it"
        return None
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


def revctl_q(model, q: np.ndarray) -> list[float]:
    """Pinocchio's q in revctl's coordinates: a continuous joint's (cos, sin) as one angle."""
    out = [float(x) for x in q[:7]]
    for j in range(2, model.njoints):
        jm = model.joints[j]
        iq = jm.idx_q
        if jm.nq == 2 and jm.nv == 1:
            out.append(float(np.arctan2(q[iq + 1], q[iq])))
        else:
            out.extend(float(x) for x in q[iq:iq + jm.nq])
    return out


def random_q(model, rng: np.random.Generator) -> np.ndarray:
    lo = np.clip(model.lowerPositionLimit, -3.0, 3.0)
    hi = np.clip(model.upperPositionLimit, -3.0, 3.0)
    pin.seed(int(rng.integers(2**31)))
    q = np.array(pin.randomConfiguration(model, lo, hi), dtype=float)
    q[:3] = rng.normal(size=3)
    quat = rng.normal(size=4)
    q[3:7] = quat / np.linalg.norm(quat)
    return q


def check(revctl: str, urdf: Path, model, args, tmp: Path) -> str | None:
    """None if revctl matches Pinocchio on this file, else what differs."""
    data = model.createData()
    names = [f.name for f in model.frames]
    picked = [i for i, f in enumerate(model.frames)
              if f.type == pin.FrameType.BODY and names.count(f.name) == 1]
    frames = [names[i] for i in picked]
    n_continuous = sum(1 for j in model.joints[2:] if j.nq == 2 and j.nv == 1)
    coords = ROOT_COORDINATES + list(model.names[2:])
    rng = np.random.default_rng(args.seed)
    worst = 0.0
    for k in range(args.trials):
        q = random_q(model, rng)
        qfile = tmp / "q.json"
        qfile.write_text(json.dumps(revctl_q(model, q)))
        cmd = [revctl, "model", "--robot", str(urdf), "--q", str(qfile), "--frames", ",".join(frames), "--json"]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        if r.returncode:
            return (r.stderr.strip().splitlines() or [f"exit {r.returncode}"])[-1]
        try:
            got = json.loads(r.stdout)
            if (got["nq"], got["nv"]) != (model.nq - n_continuous, model.nv):
                return f"nq/nv {got['nq']}/{got['nv']}, Pinocchio {model.nq}/{model.nv} with {n_continuous} continuous"
            if got["coordinates"] != coords:
                bad = next(i for i, (a, b) in enumerate(zip(got["coordinates"] + [None] * len(coords), coords)) if a != b)
                return f"coordinate {bad} is {got['coordinates'][bad:bad + 1]}, Pinocchio {coords[bad]!r}"
            pin.forwardKinematics(model, data, q)
            pin.updateFramePlacements(model, data)
            pin.computeJointJacobians(model, data, q)
            errs = {
                "mass": abs(got["mass"] - pin.computeTotalMass(model)),
                "com": np.abs(np.array(got["com"]) - pin.centerOfMass(model, data, q)).max(),
                "com_jacobian": np.abs(np.array(got["com_jacobian"]) - pin.jacobianCenterOfMass(model, data, q)).max(),
            }
            for fid, name in zip(picked, frames):
                node = got["frames"][name]
                M = data.oMf[fid]
                J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
                Jm = np.array(node["jacobian"])
                if Jm.shape != J.shape:
                    return f"frame {name}: jacobian shape {Jm.shape}, Pinocchio {J.shape}"
                for key, e in (("translation", np.abs(np.array(node["translation"]) - M.translation).max()),
                               ("rotation", np.abs(np.array(node["rotation"]) - M.rotation).max()),
                               ("jacobian", np.abs(Jm - J).max())):
                    errs[f"{name} {key}"] = e
        except (KeyError, ValueError, TypeError) as exc:
            return f"revctl JSON: {exc!r}"
        key, err = max(errs.items(), key=lambda kv: kv[1] if np.isfinite(kv[1]) else np.inf)
        if not err <= args.tol:
            return f"configuration {k}: {key} differs by {err:.1e}"
        worst = max(worst, err)
    if args.verbose:
        print(f"{urdf.name}: nv {model.nv}, {len(frames)} frames, {args.trials} configurations, max error {worst:.1e}")
    return None


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("revctl", metavar="REVCTL_BIN")
    ap.add_argument("urdfs", nargs="*", type=Path, help="default: every URDF of example-robot-data")
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tol", type=float, default=1e-9)
    ap.add_argument("-v", "--verbose", action="store_true")
    args = ap.parse_intermixed_args()
    revctl = str(Path(args.revctl).resolve()) if os.sep in args.revctl else args.revctl
    if args.urdfs:
        urdfs = args.urdfs
    else:
        try:
            urdfs = sorted(example_robot_data_dir().glob("**/*.urdf"))
        except FileNotFoundError as e:
            raise SystemExit(f"error: {e}") from None
    matched, failed, skipped = 0, [], []
    with tempfile.TemporaryDirectory(prefix="revctl-robots-") as tmp:
        for urdf in urdfs:
            model = load(urdf)
            if model is None:
                skipped.append(urdf.name)
                continue
            problem = check(revctl, urdf, model, args, Path(tmp))
            if problem is None:
                matched += 1
            else:
                failed.append(urdf.name)
                print(f"{urdf}: {problem}")
    total = matched + len(failed)
    line = (f"example-robot-data: {matched}/{total} URDFs match Pinocchio "
            f"({args.tol:g}, {args.trials} configurations each)")
    if skipped:
        line += f"; {len(skipped)} skipped (Pinocchio cannot load it: {', '.join(skipped)})"
    if failed:
        line += f"; failing: {', '.join(failed)}"
    print(line)
    return 0 if total > 0 and not failed else 1


if __name__ == "__main__":
    sys.exit(main())
