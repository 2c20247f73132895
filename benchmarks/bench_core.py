"""Per-message cost of the dynamics core on the 7-DoF Panda (config/panda.urdf).

Run: ``.venv/bin/python benchmarks/bench_core.py [--json out.json] [--blocks N]
[--calls N] [--viscous B]``

Measures, in one run and interleaved block by block so that all share the
machine's state:

(a) the full per-message pipeline: ``LivePipeline.compute`` with the q̈
    estimated from the velocities, then ``LivePipeline.manipulability`` (three
    ellipsoids) at every message (the node runs it at
    ``manipulability.max_rate_hz`` only);
(b) the same without the manipulability;
(c) one bare ``pinocchio.rnea`` call on the same model (the floor of any
    Python-level inverse dynamics);
(d) ``Dynamics.inverse_dynamics_batch`` of 10,000 points (ms);
(e) ``MomentumObserver.update`` (the contact estimation's generalized-momentum
    observer, scalar gain, measured efforts given) per message: what
    ``estimation.enabled`` adds to the core for each joint state;
(e') ``LiveEstimation.update``: the observer, the collision detector (every
    message), the sample buffer for ``~/identify_payload`` and the wrench at
    the tip at ``max_rate_hz`` = 100 (every 10th message here).

Each figure is the median over blocks of (block time / calls per block); the
fastest block is printed beside it.  On a shared machine all figures drift
together, so the ratios to (c) are the robust ones.  A second table shows
where the floor is: the Pinocchio calls that no Python code around them can
avoid, the three Eigen eigensolves of the manipulability, and the cost of
one small numpy operation, measured in the same run; rows marked "-" are not
in (a), "e" only in (e).

Friction is the Panda's from config/panda.yaml: Coulomb = static per joint
(the identified sigmoid has no Stribeck peak) and viscous 0; ``--viscous B``
adds B N·m·s/rad on every joint to time the viscous path too.
Targets: (a) <= 40 µs and <= 15x (c); (b) <= 20 µs; (d) <= 50 ms; (e) <= 15 µs.
Nothing here asserts: it prints tables (and writes JSON when asked).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time

import eigenpy
import numpy as np
import pinocchio as pin
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from armdyn_ros.core import Dynamics, FrictionModel, LivePipeline, RobotModel  # noqa: E402
from armdyn_ros.core.estimation.observer import MomentumObserver  # noqa: E402
from armdyn_ros.core.estimation.live_estimation import EstimationSettings, LiveEstimation  # noqa: E402

CONFIG = os.path.join(ROOT, "config")
TARGETS = {"full_us": 40.0, "full_ratio": 15.0, "no_manip_us": 20.0, "batch_ms": 50.0,
           "observer_us": 15.0}
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def load_panda(viscous: float = 0.0) -> tuple[RobotModel, Dynamics]:
    """The Panda with the gravity, tip and friction of config/panda.yaml."""
    with open(os.path.join(CONFIG, "panda.yaml"), encoding="utf-8") as handle:
        params = yaml.safe_load(handle)["/**"]["ros__parameters"]
    robot = RobotModel.from_urdf_file(os.path.join(CONFIG, params["urdf_path"]),
                                      base_frame=params["base_frame"],
                                      tip_frame=params["tip_frame"])
    table = params["friction"]
    coeffs = {name: np.array([float(table[j][name]) for j in robot.joint_names])
              for name in FrictionModel.FIELDS}
    coeffs["viscous"] = coeffs["viscous"] + viscous
    return robot, Dynamics(robot, gravity=params["gravity"], friction=FrictionModel(**coeffs))


def trajectory(robot: RobotModel, count: int, dt: float, seed: int = 0):
    """Smooth joint states (positions, velocities) sampled every ``dt`` s, inside the limits."""
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(robot.lower_limits), robot.lower_limits, -np.pi)
    hi = np.where(np.isfinite(robot.upper_limits), robot.upper_limits, np.pi)
    mid, amp = 0.5 * (lo + hi), 0.3 * (hi - lo)
    freq = rng.uniform(0.3, 1.5, robot.n)
    phase = rng.uniform(0.0, 2 * np.pi, robot.n)
    t = np.arange(count)[:, None] * dt
    q = mid + amp * np.sin(2 * np.pi * freq * t + phase)
    qd = amp * 2 * np.pi * freq * np.cos(2 * np.pi * freq * t + phase)
    return np.ascontiguousarray(q), np.ascontiguousarray(qd)


def per_call_us(run_block, calls: int) -> float:
    """Time (µs) per call of one block ``run_block(calls)``."""
    start = time.perf_counter_ns()
    run_block(calls)
    return (time.perf_counter_ns() - start) / calls / 1e3


def workloads(robot: RobotModel, dyn: Dynamics, calls: int):
    """The measured functions, each running ``calls`` calls over a smooth trajectory."""
    dt = 1e-3
    q_seq, v_seq = trajectory(robot, calls, dt)
    pipe = LivePipeline(dyn, acceleration_mode="differentiate", cutoff_hz=20.0)
    model, data = dyn.context(True, True)
    clock = [0.0]

    def full_on(line):
        def run(n):
            t = clock[0]
            compute, manip = line.compute, line.manipulability
            for i in range(n):
                t += dt
                compute(q_seq[i], v_seq[i], t)
                manip()
            clock[0] = t
        return run

    full = full_on(pipe)

    def no_manip(n):
        t = clock[0]
        compute = pipe.compute
        for i in range(n):
            t += dt
            compute(q_seq[i], v_seq[i], t)
        clock[0] = t

    observer = MomentumObserver(dyn, 50.0)
    tau_seq = np.ascontiguousarray(0.5 * q_seq)          # any finite measured efforts

    live = LiveEstimation(dyn, EstimationSettings(gain=50.0, max_rate_hz=100.0,
                                                  thresholds=np.full(robot.n, 1e6)))

    def stepping(update):
        def run(n):
            t = clock[0]
            for i in range(n):
                t += dt
                update(t, q_seq[i], v_seq[i], tau_seq[i])
            clock[0] = t
        return run

    observe, estimate = stepping(observer.update), stepping(live.update)

    acc, rnea = np.zeros(robot.n), pin.rnea

    def bare(n):
        for i in range(n):
            rnea(model, data, q_seq[i], v_seq[i], acc)

    # the unavoidable calls of (a), one by one, and one small numpy operation
    fid, solver = robot.tip_id, eigenvalue_solver()
    sym = np.array([[2.0, 0.3, 0.1], [0.3, 1.0, 0.2], [0.1, 0.2, 0.5]])
    x, y = np.ones(robot.n), np.ones(robot.n)
    oMf = data.oMf
    def looped(call):
        def run(n):
            for i in range(n):
                call(i)
        return run

    m0, d0 = dyn.context(True, False)
    zero = np.zeros(robot.n)
    floor = {
        "rnea": bare,
        "computeCoriolisMatrix": looped(lambda i: pin.computeCoriolisMatrix(model, data, q_seq[i],
                                                                           v_seq[i])),
        "rnea(q, 0, q̇) without gravity (p = M q̇)": looped(
            lambda i: pin.rnea(m0, d0, q_seq[i], zero, v_seq[i])),
        "computeGeneralizedGravity": looped(lambda i: pin.computeGeneralizedGravity(model, data, q_seq[i])),
        "computeMinverse": looped(lambda i: pin.computeMinverse(model, data, q_seq[i])),
        "getFrameJacobian": looped(lambda i: pin.getFrameJacobian(model, data, fid, LWA)),
        "oMf[tip].translation": looped(lambda i: oMf[fid].translation),
        "3 x Eigen 3x3 eigensolve": looped(lambda i: solver(sym)),
        "one numpy op, np.add(x, y, out=y)": looped(lambda i: np.add(x, y, out=y)),
        "an empty Python call (loop overhead)": looped(lambda i: None),
    }
    return full, no_manip, bare, observe, estimate, floor


#: the floor rows that (e) calls once per message
IN_OBSERVER = ("computeCoriolisMatrix", "computeGeneralizedGravity",
               "rnea(q, 0, q̇) without gravity (p = M q̇)")

# the floor rows that (a) calls once per message (the live pipeline reads
# oMf[tip].translation through a view made once, so that row is not)
IN_FULL = ("rnea", "computeGeneralizedGravity", "computeMinverse", "getFrameJacobian",
           "3 x Eigen 3x3 eigensolve")


def eigenvalue_solver():
    """Three solves (compute, values, vectors) as the manipulability does them."""
    solvers = [eigenpy.SelfAdjointEigenSolver(3) for _ in range(3)]

    def solve(matrix):
        for s in solvers:
            s.compute(matrix)
            s.eigenvalues()
            s.eigenvectors()
    return solve


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", metavar="PATH", help="also write the figures as JSON")
    parser.add_argument("--blocks", type=int, default=21, help="timed blocks per figure")
    parser.add_argument("--calls", type=int, default=2000, help="calls per block")
    parser.add_argument("--viscous", type=float, default=0.0,
                        help="N·m·s/rad added to every joint's viscous friction")
    args = parser.parse_args(argv)

    robot, dyn = load_panda(args.viscous)
    full, no_manip, bare, observe, estimate, floor = workloads(robot, dyn, args.calls)
    kb = 10_000  # (d): a 10 s trajectory at 1 kHz with accelerations
    qb, vb = trajectory(robot, kb, 1e-3, seed=1)
    ab = np.gradient(vb, 1e-3, axis=0)

    def batch(_n):
        dyn.inverse_dynamics_batch(qb, vb, ab)

    for fn in (full, no_manip, bare, observe, estimate, *floor.values()):  # warm-up
        fn(args.calls)
    samples = {"full_us": [], "no_manip_us": [], "rnea_us": [],
               "observer_us": [], "live_estimation_us": [], "batch_ms": []}
    floor_samples = {name: [] for name in floor}
    for _ in range(args.blocks):
        samples["full_us"].append(per_call_us(full, args.calls))
        samples["no_manip_us"].append(per_call_us(no_manip, args.calls))
        samples["rnea_us"].append(per_call_us(bare, args.calls))
        samples["observer_us"].append(per_call_us(observe, args.calls))
        samples["live_estimation_us"].append(per_call_us(estimate, args.calls))
        for name, fn in floor.items():
            floor_samples[name].append(per_call_us(fn, args.calls // 4))
    for _ in range(max(5, args.blocks // 3)):
        samples["batch_ms"].append(per_call_us(batch, 1) / 1e3)
    res = {key: statistics.median(vals) for key, vals in samples.items()}
    best = {key: min(vals) for key, vals in samples.items()}
    for stats in (res, best):
        stats["full_ratio"] = stats["full_us"] / stats["rnea_us"]
        stats["no_manip_ratio"] = stats["no_manip_us"] / stats["rnea_us"]
        stats["observer_ratio"] = stats["observer_us"] / stats["rnea_us"]
    floor_us = {name: statistics.median(vals) for name, vals in floor_samples.items()}

    print(f"armdyn core benchmark: Panda 7-DoF, {args.blocks} blocks x {args.calls} calls, "
          f"viscous +{args.viscous:g} (pin {pin.__version__}, numpy {np.__version__}, "
          f"Python {platform.python_version()})")
    rows = [
        ("(a) compute + manipulability", "full_us", "µs", f"<= {TARGETS['full_us']:.0f}"),
        ("(b) compute only", "no_manip_us", "µs", f"<= {TARGETS['no_manip_us']:.0f}"),
        ("(c) bare pinocchio.rnea", "rnea_us", "µs", ""),
        ("(a)/(c)", "full_ratio", "x", f"<= {TARGETS['full_ratio']:.0f}"),
        ("(b)/(c)", "no_manip_ratio", "x", ""),
        (f"(d) batch inverse dynamics, {kb} points", "batch_ms", "ms", f"<= {TARGETS['batch_ms']:.0f}"),
        ("(e) momentum observer update", "observer_us", "µs", f"<= {TARGETS['observer_us']:.0f}"),
        ("(e)/(c)", "observer_ratio", "x", ""),
        ("(e') LiveEstimation.update", "live_estimation_us", "µs", ""),
    ]
    print(f"{'measure':<44}{'median':>10}{'best':>10}  {'unit':<4} target")
    for name, key, unit, target in rows:
        print(f"{name:<44}{res[key]:>10.2f}{best[key]:>10.2f}  {unit:<4} {target}")
    met = (res["full_us"] <= TARGETS["full_us"] and res["full_ratio"] <= TARGETS["full_ratio"]
           and res["no_manip_us"] <= TARGETS["no_manip_us"]
           and res["batch_ms"] <= TARGETS["batch_ms"]
           and res["observer_us"] <= TARGETS["observer_us"])
    print("targets met" if met else "targets NOT met")

    overhead = floor_us.pop("an empty Python call (loop overhead)")
    floor_us = {k: v - overhead for k, v in floor_us.items()}  # the call alone
    floor_us["rnea"] += overhead                               # (c) as measured above
    unit = floor_us["one numpy op, np.add(x, y, out=y)"]
    in_full = IN_FULL
    calls_a = sum(floor_us[k] for k in in_full)
    rest = res["full_us"] - calls_a
    print("\nwhere the floor is (median µs per call, same run, loop overhead taken out;"
          " - = not in (a), e = only in (e)):")
    for name, value in floor_us.items():
        mark = (" " if name in in_full or name.startswith("one numpy") else
                "e" if name in IN_OBSERVER else "-")
        print(f" {mark}{name:<42}{value:>8.2f}")
    print(f"  {'sum of the unavoidable calls of (a)':<42}{calls_a:>8.2f}"
          f"  = {calls_a / res['rnea_us']:.1f}x (c)")
    print(f"  {'rest of (a): Python and numpy glue':<42}{rest:>8.2f}"
          f"  = {rest / unit:.0f}x one small numpy op")
    calls_e = sum(floor_us[k] for k in IN_OBSERVER)
    rest_e = res["observer_us"] - calls_e
    print(f"  {'sum of the Pinocchio calls of (e)':<42}{calls_e:>8.2f}"
          f"  = {calls_e / res['rnea_us']:.1f}x (c)")
    print(f"  {'rest of (e): Python and numpy glue':<42}{rest_e:>8.2f}"
          f"  = {rest_e / unit:.0f}x one small numpy op")
    if args.json:
        out = {"robot": "panda", "blocks": args.blocks, "calls_per_block": args.calls,
               "viscous_added": args.viscous, "batch_points": kb, "targets": TARGETS,
               "targets_met": met, "pinocchio": pin.__version__, "numpy": np.__version__, **res,
               "best_of_blocks": best, "floor_us": floor_us}
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump(out, handle, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
