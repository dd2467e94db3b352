#!/usr/bin/env python3
"""Measure Pinocchio's time per configuration for the quantities `revctl model` computes.

Usage::

    pinocchio_timing.py [--robot NAME=URDF | --robot NAME ...] [--frames [NAME=]a,b,..]
                        [--iters K] [--reps R] [--seed S] [--cpu N] [--skip-missing] [--json]

Robots (default): the shipped humanoid ``hrp2`` (``config/robots/hrp2.urdf``
relative to the repository root; frames left_sole, right_sole, left_hand,
right_hand, head, chest, head_camera) and Talos from example-robot-data
(``talos_data/robots/talos_reduced.urdf``; frames left_sole_link,
right_sole_link, gripper_left_base_link, gripper_right_base_link, head_2_link,
torso_2_link, rgbd_rgb_optical_frame), built with a free-flyer root
(``pin.JointModelFreeFlyer()``), as in scripts/pinocchio_check.py.

Quantities, each timed from a joint configuration q (pin 4.1.0 calls):

``fk_frames_us``
    ``framesForwardKinematics(model, data, q)`` (= forwardKinematics +
    updateFramePlacements).
``jacobians_us``
    ``computeJointJacobians(model, data, q)`` (includes the joint forward
    kinematics) + ``getFrameJacobian(model, data, f, LOCAL_WORLD_ALIGNED)``
    for each of the k frames.
``com_jacobian_us``
    ``jacobianCenterOfMass(model, data, q, False)``: forward kinematics, CoM
    (``data.com[0]``) and CoM Jacobian; ``False`` = do not normalise the
    subtree CoMs, which revctl does not report.
``total_us``
    the whole per-configuration set, without recomputing anything:
    ``forwardKinematics(model, data, q)`` -> ``updateFramePlacements(model, data)``
    -> ``computeJointJacobians(model, data)`` -> k x ``getFrameJacobian(...,
    LOCAL_WORLD_ALIGNED)`` -> ``jacobianCenterOfMass(model, data, False)``.
    The last call is the overload *without q*: with q it would redo the
    forward kinematics (its bool is only ``compute_subtree_coms``); without q
    it uses the placements already in data and still yields both
    ``data.com[0]`` and ``data.Jcom`` (checked against centerOfMass /
    jacobianCenterOfMass(q) at start-up). This is the number the Rust bench
    is to be compared against.

How the Python overhead is removed
----------------------------------
pin 4.1.0's Python bindings expose no C++-side timer or benchmark helper
(nothing in ``dir(pinocchio)`` for timing; the C++ ``benchmark/`` programs are
not shipped in the wheel), so the subtraction method is used:

1. Each quantity is a Python loop over K (default 20000) pre-built
   configurations (a list cycling through 256 distinct random ones, so the
   loop does no indexing or allocation of its own)::

       for q in qs: <the calls above>(model, data, q)

2. The *identical* loop code (same function objects, same number of binding
   calls, same argument count and types, same inner ``for f in frames`` loop)
   is timed with ``model`` = ``pin.Model()`` (the empty model: only the
   universe joint and frame), its ``Data`` and q = a 0-size array, so
   Pinocchio does no kinematic work. The ``getFrameJacobian`` calls keep the
   real model and data but get frame id 0, the universe frame: it sits on
   joint 0, which supports no Jacobian column, so the call only allocates,
   zeroes and converts to numpy its 6 x nv result - i.e. exactly the binding
   cost of the real call (pin 4.1.0 segfaults on getFrameJacobian for the
   empty model, nv == 0). The baseline loop thus costs the interpreter loop
   + Boost.Python dispatch/overload resolution (about 0.35 us per
   getFrameJacobian call!) + eigenpy argument conversion + result
   conversion.
3. net = (median over R reps of the real loop - median over R reps of the
   empty-model loop) / K. Real and empty-model loops are interleaved within
   each rep, with the garbage collector disabled while timing.

``overhead_us`` is what step 2 subtracted per configuration for ``total_us``.
What stays in the net numbers: Pinocchio's algorithms, plus the q copy into
an Eigen vector and the size-dependent part of the copies of data.J (6 x nv,
returned by computeJointJacobians) and data.Jcom (3 x nv, returned by
jacobianCenterOfMass) into new numpy arrays - of the order of 0.1 us per
configuration in total, so the figures are slight upper bounds on the pure
C++ cost.

For reference the text output also shows two cruder overhead estimates that
are *not* subtracted: a no-op Python lambda with the same three arguments and
the bare call of a cheap bound method (``data.oMi.__len__``), each per call.

Output: a table per robot, or with --json exactly
``{"robot": {"fk_frames_us": .., "jacobians_us": .., "com_jacobian_us": ..,
"total_us": .., "overhead_us": ..}}`` (microseconds per configuration).
Timings are noisy on a loaded machine (other builds on the same cores): use
--cpu to pin to one core, and look at the text output's ``net(min)`` column
(fastest rep of the real loop minus fastest rep of the baseline), which is
less sensitive to preemption than the medians.

Needs Python 3.11 + numpy + pinocchio (pin 4.1.0); when ``import pinocchio``
fails the script re-executes itself with the reference venv created by
scripts/setup-venv.sh if that venv exists.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import statistics
import sys
import time
from pathlib import Path

from pinocchio_common import ensure_pinocchio, resolve_robots

ensure_pinocchio(__file__)

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

QUANTITIES = ("fk_frames", "jacobians", "com_jacobian", "total")
POOL = 256


def random_configurations(model, n: int, seed: int) -> list[np.ndarray]:
    """n random configurations as in pinocchio_check.py (limits clamped to +-3)."""
    rng = np.random.default_rng(seed)
    lower = np.clip(model.lowerPositionLimit, -3.0, 3.0)
    upper = np.clip(model.upperPositionLimit, -3.0, 3.0)
    out = []
    for k in range(n):
        pin.seed((seed * 1_000_003 + k) % 2**31)
        q = np.array(pin.randomConfiguration(model, lower, upper), dtype=float)
        q[0:3] = rng.normal(size=3)
        quat = np.array(pin.Quaternion(pin.SE3.Random().rotation).coeffs(), dtype=float)
        q[3:7] = quat / np.linalg.norm(quat)
        out.append(q)
    return out


# --- the timed loops -------------------------------------------------------
# Each factory returns a zero-argument closure running one quantity over all
# configurations in qs. The same factory is used for the real model and for
# the empty model, so both loops execute identical Python code. jmodel/jdata
# are what getFrameJacobian is called with: the real model/data in both
# loops; the baseline asks for frame 0 (the universe frame) instead of the
# real frames (see the module docstring).

def loop_fk_frames(model, data, qs, fids, jmodel, jdata):
    ffk = pin.framesForwardKinematics

    def run():
        for q in qs:
            ffk(model, data, q)
    return run


def loop_jacobians(model, data, qs, fids, jmodel, jdata):
    cjj, gfj, lwa = pin.computeJointJacobians, pin.getFrameJacobian, pin.LOCAL_WORLD_ALIGNED

    def run():
        for q in qs:
            cjj(model, data, q)
            for f in fids:
                gfj(jmodel, jdata, f, lwa)
    return run


def loop_com_jacobian(model, data, qs, fids, jmodel, jdata):
    jcom = pin.jacobianCenterOfMass

    def run():
        for q in qs:
            jcom(model, data, q, False)
    return run


def loop_total(model, data, qs, fids, jmodel, jdata):
    fk, ufp, cjj = pin.forwardKinematics, pin.updateFramePlacements, pin.computeJointJacobians
    gfj, lwa, jcom = pin.getFrameJacobian, pin.LOCAL_WORLD_ALIGNED, pin.jacobianCenterOfMass

    def run():
        for q in qs:
            fk(model, data, q)
            ufp(model, data)
            cjj(model, data)
            for f in fids:
                gfj(jmodel, jdata, f, lwa)
            jcom(model, data, False)
    return run


LOOPS = {
    "fk_frames": loop_fk_frames,
    "jacobians": loop_jacobians,
    "com_jacobian": loop_com_jacobian,
    "total": loop_total,
}


def calls_per_configuration(quantity: str, k: int) -> int:
    """Number of Pinocchio binding calls per configuration in each loop."""
    return {"fk_frames": 1, "jacobians": 1 + k, "com_jacobian": 1, "total": 4 + k}[quantity]


def timed(run) -> int:
    """Wall time of one run() in ns, garbage collector disabled."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        t0 = time.perf_counter_ns()
        run()
        return time.perf_counter_ns() - t0
    finally:
        if was_enabled:
            gc.enable()


def sanity_check(model, data, q, fids) -> None:
    """The 'total' sequence must give the same values as the standalone calls."""
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    pin.computeJointJacobians(model, data)
    jac = [np.array(pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)) for f in fids]
    jcom = np.array(pin.jacobianCenterOfMass(model, data, False))
    com = np.array(data.com[0])
    ref = model.createData()
    ref_com = np.array(pin.centerOfMass(model, ref, q))
    ref_jcom = np.array(pin.jacobianCenterOfMass(model, ref, q))
    pin.computeJointJacobians(model, ref, q)
    err = max(
        [np.abs(com - ref_com).max(), np.abs(jcom - ref_jcom).max()]
        + [np.abs(j - pin.getFrameJacobian(model, ref, f, pin.LOCAL_WORLD_ALIGNED)).max()
           for j, f in zip(jac, fids)]
    )
    if not err <= 1e-12:
        raise SystemExit(f"error: internal: the 'total' call sequence differs from the reference by {err:g}")


def time_robot(name: str, urdf: Path, frames: list[str] | None, args) -> dict:
    model = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
    data = model.createData()
    if frames is None:
        frames = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
        print(f"note: {name}: no frames given, using all {len(frames)} BODY frames", file=sys.stderr)
    unknown = [f for f in frames if not model.existFrame(f)]
    if unknown:
        raise SystemExit(f"error: robot {name}: frames not in the model: {', '.join(unknown)}")
    fids = [model.getFrameId(f) for f in frames]
    pool = random_configurations(model, POOL, args.seed)
    sanity_check(model, data, pool[0], fids)
    K = args.iters
    qs = [pool[i % POOL] for i in range(K)]

    empty = pin.Model()
    edata = empty.createData()
    eqs = [np.zeros(0)] * K
    efids = [0] * len(fids)

    # Baseline of getFrameJacobian: the universe frame (id 0, on joint 0, so
    # no Jacobian column to compute) of the real model: same 6 x nv result
    # allocation and numpy conversion, no kinematic work. (On the empty model
    # it would also be cheaper, but pin 4.1.0 segfaults there: 6 x 0 result.)
    universe = model.frames[0]
    if universe.parentJoint != 0:
        raise SystemExit(f"error: internal: frame 0 of {name} is not on the universe joint")

    real = {k: f(model, data, qs, fids, model, data) for k, f in LOOPS.items()}
    base = {k: f(empty, edata, eqs, efids, model, data) for k, f in LOOPS.items()}

    noop = lambda m, d, q: None  # noqa: E731
    bare = data.oMi.__len__

    def run_noop():
        for q in qs:
            noop(model, data, q)

    def run_bare():
        for q in qs:
            bare()

    def run_loop_only():
        for q in qs:
            pass

    # warm-up (caches, branch predictors, lazily initialised bindings)
    warm = max(1, K // 10)
    for k in LOOPS:
        LOOPS[k](model, data, qs[:warm], fids, model, data)()
        LOOPS[k](empty, edata, eqs[:warm], efids, model, data)()

    t_real: dict[str, list[int]] = {k: [] for k in LOOPS}
    t_base: dict[str, list[int]] = {k: [] for k in LOOPS}
    t_ref: dict[str, list[int]] = {"noop": [], "bare": [], "loop": []}
    for _ in range(args.reps):
        for k in LOOPS:
            t_real[k].append(timed(real[k]))
            t_base[k].append(timed(base[k]))
        t_ref["noop"].append(timed(run_noop))
        t_ref["bare"].append(timed(run_bare))
        t_ref["loop"].append(timed(run_loop_only))

    def us(ns_list):
        return statistics.median(ns_list) / K / 1000.0

    res = {"name": name, "nq": model.nq, "nv": model.nv, "frames": len(fids), "quantities": {}}
    for k in LOOPS:
        raw, ovh = us(t_real[k]), us(t_base[k])
        best = (min(t_real[k]) - min(t_base[k])) / K / 1000.0
        res["quantities"][k] = {"raw": raw, "overhead": ovh, "net": raw - ovh, "net_min": best,
                                "calls": calls_per_configuration(k, len(fids))}
    loop = us(t_ref["loop"])
    res["noop_call_us"] = us(t_ref["noop"]) - loop
    res["bare_call_us"] = us(t_ref["bare"]) - loop
    return res


def as_json(results: list[dict]) -> dict:
    out = {}
    for r in results:
        q = r["quantities"]
        out[r["name"]] = {
            "fk_frames_us": round(q["fk_frames"]["net"], 4),
            "jacobians_us": round(q["jacobians"]["net"], 4),
            "com_jacobian_us": round(q["com_jacobian"]["net"], 4),
            "total_us": round(q["total"]["net"], 4),
            "overhead_us": round(q["total"]["overhead"], 4),
        }
    return out


def print_table(r: dict, args) -> None:
    print(f"{r['name']}: nq {r['nq']}, nv {r['nv']}, {r['frames']} frames; "
          f"median of {args.reps} reps x {args.iters} configurations, us per configuration")
    print(f"  {'quantity':<14} {'net':>9} {'raw':>9} {'subtracted':>11} {'calls':>6} {'net(min)':>9}")
    for k, v in r["quantities"].items():
        print(f"  {k:<14} {v['net']:9.3f} {v['raw']:9.3f} {v['overhead']:11.3f} {v['calls']:6d}"
              f" {v['net_min']:9.3f}")
    print("  net = median(raw) - median(subtracted); net(min) = same with the fastest rep of each,"
          " for a loaded machine")
    print(f"  reference (not subtracted): no-op lambda(model, data, q) {r['noop_call_us']:.3f} us/call, "
          f"bare bound call data.oMi.__len__() {r['bare_call_us']:.3f} us/call")
    for k, v in r["quantities"].items():
        if v["net"] < 0.1 * v["raw"]:
            print(f"  warning: {k}: net time is under 10% of the raw time; the figure is unreliable")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description="Time Pinocchio's kinematics per configuration, Python call overhead removed.",
    )
    ap.add_argument("--robot", action="append", metavar="NAME=URDF",
                    help="robot to time, repeatable; NAME alone selects a default robot "
                         "(hrp2, talos); default: hrp2 and talos")
    ap.add_argument("--frames", action="append", metavar="[NAME=]a,b,..",
                    help="frames whose Jacobians are computed, for robot NAME or for all robots; repeatable")
    ap.add_argument("--iters", type=int, default=20000, help="configurations (calls) per timed loop (default 20000)")
    ap.add_argument("--reps", type=int, default=7, help="repetitions; the median is reported (default 7)")
    ap.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    ap.add_argument("--cpu", type=int, help="pin the process to this CPU (Linux)")
    ap.add_argument("--skip-missing", action="store_true",
                    help="warn about and skip robots whose URDF is missing instead of failing")
    ap.add_argument("--json", action="store_true", help="print JSON {robot: {..._us}} only")
    args = ap.parse_args(argv)
    if args.iters < 1 or args.reps < 1:
        ap.error("--iters and --reps must be >= 1")
    if args.cpu is not None:
        os.sched_setaffinity(0, {args.cpu})

    robots = resolve_robots(args.robot, args.frames, args.skip_missing)
    if not robots:
        print("error: no robot to time", file=sys.stderr)
        return 1
    results = []
    for name, urdf, frames in robots:
        r = time_robot(name, urdf, frames, args)
        results.append(r)
        if not args.json:
            print_table(r, args)
    if args.json:
        print(json.dumps(as_json(results)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
