"""Cost of ``~/retime`` and ``~/linearize``'s core on the 7-DoF Panda (config/panda.urdf), A/B in one run.

Run: ``.venv/bin/python benchmarks/bench_planning.py [--waypoints 100] [--repeats 7]
[--calls 2000] [--json out.json]``

(a) retiming a smooth ``--waypoints``-waypoint Panda path (3 kg payload at the
    flange, the YAML's friction, effort_scaling 0.9, 100 Hz output) with
    ``core.dynamics.retime.retime``: toppra's solves, the check of every output
    sample through ``Dynamics.inverse_dynamics_batch`` and the repairs, all
    included;
(b) toppra's own time on the same grid (``retime.spline_path``): its
    ``JointVelocityConstraint`` and ``JointTorqueConstraint`` (interpolation
    scheme, inverse dynamics = a bare ``pinocchio.rnea`` callback, dry friction
    as its ``fs_coef``), ``TOPPRA(...).compute_trajectory(0, 0)``;
    target (a) <= 10 x (b); (a) and (b) alternate, median of ``--repeats``;
(c) ``core.dynamics.linearize.linearize`` at a Panda state (payload, friction):
    the work of one ``~/linearize`` request without the transport;
(d) one ``pinocchio.computeABADerivatives`` call from Python at the same state;
    target (c) <= 5 x (d); blocks of 20 calls alternating, ``--calls`` x ``--repeats`` calls
    of each; the median and the fastest block per call.
Nothing here asserts: it prints the figures (and writes JSON when asked).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

import numpy as np
import pinocchio as pin

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from armdyn_ros.core import Dynamics, Payload, RobotModel  # noqa: E402
from armdyn_ros.core.dynamics.linearize import linearize  # noqa: E402
from armdyn_ros.core.dynamics.retime import retime, spline_path  # noqa: E402
from armdyn_ros.core.settings import settings_from_parameters  # noqa: E402


def panda_dynamics() -> Dynamics:
    import yaml
    with open(os.path.join(ROOT, "config", "panda.yaml"), encoding="utf-8") as handle:
        params = yaml.safe_load(handle)["/**"]["ros__parameters"]
    robot = RobotModel.from_urdf_file(os.path.join(ROOT, "config", "panda.urdf"),
                                      base_frame=params["base_frame"], tip_frame=params["tip_frame"])
    settings = settings_from_parameters(params, robot)
    return Dynamics(robot, gravity=settings.gravity, payload=Payload(3.0, (0.0, 0.0, 0.05)),
                    friction=settings.friction)


def smooth_path(robot: RobotModel, count: int) -> np.ndarray:
    """A smooth path of ``count`` waypoints well inside the joint limits (sums of sines)."""
    s = np.linspace(0.0, 1.0, count)[:, None]
    mid = 0.5 * (robot.lower_limits + robot.upper_limits)
    half = 0.35 * (robot.upper_limits - robot.lower_limits)
    phase = np.arange(robot.n) * 0.7
    return mid + half * (0.6 * np.sin(2 * np.pi * s + phase) + 0.4 * np.sin(5 * np.pi * s + 2 * phase))


def toppra_own(dyn: Dynamics, points: np.ndarray, effort_scaling: float) -> float:
    """Seconds of toppra's standard pipeline on the same path and grid as ``retime``."""
    import toppra
    import toppra.algorithm
    import toppra.constraint as tc
    started = time.perf_counter()
    path, grid, _ = spline_path(points)
    model, data = dyn.context(True, True)
    robot = dyn.robot
    limit = effort_scaling * robot.effort_limits
    constraints = [
        tc.JointVelocityConstraint(robot.velocity_limits),
        tc.JointTorqueConstraint(lambda q, qd, qdd: pin.rnea(model, data, q, qd, qdd),
                                 np.column_stack([-limit, limit]), dyn.friction.breakaway,
                                 discretization_scheme=tc.DiscretizationType.Interpolation)]
    solver = toppra.algorithm.TOPPRA(constraints, path, gridpoints=grid,
                                     parametrizer="ParametrizeConstAccel")
    traj = solver.compute_trajectory(0.0, 0.0)
    assert traj is not None
    return time.perf_counter() - started


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--waypoints", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--calls", type=int, default=2000)
    parser.add_argument("--json")
    args = parser.parse_args()
    dyn = panda_dynamics()
    robot = dyn.robot
    points = smooth_path(robot, args.waypoints)
    retime(dyn, points, effort_scaling=0.9)   # warm-up (imports, scipy's first calls)
    toppra_own(dyn, points, 0.9)
    ours, theirs, results = [], [], []
    for _ in range(args.repeats):
        start = time.perf_counter()
        result = retime(dyn, points, effort_scaling=0.9)
        ours.append(time.perf_counter() - start)
        results.append(result)
        theirs.append(toppra_own(dyn, points, 0.9))
    a, b = statistics.median(ours), statistics.median(theirs)
    last = results[-1]
    print(f"(a) retime, {args.waypoints} waypoints, {last.grid_points} grid points: {a * 1e3:.1f} ms "
          f"(toppra inside: {last.toppra_seconds * 1e3:.1f} ms, {last.repairs} repair rounds, "
          f"{len(last.times)} samples checked, duration {last.duration:.3f} s, "
          f"peak ratio {last.peak_effort_ratio.max():.4f})")
    print(f"(b) toppra's own, same grid: {b * 1e3:.1f} ms")
    print(f"    (a)/(b) = {a / b:.2f} (target <= 10)")
    # linearization
    q = np.array([0.2, -0.4, 0.3, -2.0, 0.1, 1.7, 0.5])
    qd = np.array([0.3, -0.2, 0.4, 0.5, -0.3, 0.2, 0.6])
    tau = np.array([1.0, -20.0, 2.0, 10.0, 0.5, 1.0, 0.2])
    model, data = dyn.context(True, True)
    qp, vp, tp = robot.configuration(q), robot.to_pin_v(qd), robot.to_pin_v(tau)
    lin_blocks, aba_blocks = [], []
    block = 20                               # short blocks, alternating: both see the same load,
    for _ in range(max(args.calls * args.repeats // block, 1)):   # few are preempted
        start = time.perf_counter()
        for _ in range(block):
            linearize(dyn, q, qd, tau, 0.001)
        lin_blocks.append((time.perf_counter() - start) / block)
        start = time.perf_counter()
        for _ in range(block):
            pin.computeABADerivatives(model, data, qp, vp, tp)
        aba_blocks.append((time.perf_counter() - start) / block)
    c, d = statistics.median(lin_blocks), statistics.median(aba_blocks)
    print(f"(c) linearize (core of ~/linearize): {c * 1e6:.1f} us (fastest block {min(lin_blocks) * 1e6:.1f})")
    print(f"(d) pinocchio.computeABADerivatives: {d * 1e6:.1f} us (fastest block {min(aba_blocks) * 1e6:.1f})")
    print(f"    (c)/(d) = {c / d:.2f} medians, {min(lin_blocks) / min(aba_blocks):.2f} fastest blocks "
          "(target <= 5)")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump({"retime_ms": a * 1e3, "toppra_ms": b * 1e3, "retime_ratio": a / b,
                       "linearize_us": c * 1e6, "aba_derivatives_us": d * 1e6,
                       "linearize_ratio": c / d}, handle, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
