#!/usr/bin/env python3
"""Figure docs/images/estimation_push.png: a push at the tool against its estimate over time.

The UR5e of config/ur5e.yaml in the core ``Simulator``, held by gravity compensation and a joint damping (viscous friction
in the simulated joints, which the observer's model knows), pushed at tool0
by a constant wrench in tool0's axes from 0.5 s to 1.5 s.  The observer
(K = 50 1/s) sees only (t, q, q̇, motor effort; rk4 at 0.1 ms, sampled at 1 kHz); the wrench estimate at tool0
(damping 0.01) is compared with the push, and the collision detector's state
(thresholds 3 N·m on the first three joints, 1 N·m on the wrist) is shaded.

Run: ``.venv/bin/python docs/examples/push_estimate_plot.py [--output PATH]``
(no ROS needed).
"""

from __future__ import annotations

import argparse
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import yaml  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, ROOT)

from armdyn_ros.core import Dynamics, ExternalWrench, FrictionModel, RobotModel  # noqa: E402
from armdyn_ros.core.estimation.observer import (CollisionDetector, estimate_wrench,  # noqa: E402
                                        observe_batch)
from armdyn_ros.core.simulation.simulator import SimulationRequest, Simulator  # noqa: E402

PUSH = (20.0, -10.0, 30.0, 0.0, 0.0, 0.0)      # N, N·m in tool0 axes
ON, OFF, END = 0.5, 1.5, 2.5                    # s
GAIN = 50.0


def ur5e() -> Dynamics:
    with open(os.path.join(ROOT, "config", "ur5e.yaml"), encoding="utf-8") as handle:
        params = yaml.safe_load(handle)["/**"]["ros__parameters"]
    robot = RobotModel.from_urdf_file(os.path.join(ROOT, "config", params["urdf_path"]),
                                      base_frame=params["base_frame"],
                                      tip_frame=params["tip_frame"])
    damping = FrictionModel([300.0, 300.0, 150.0, 10.0, 10.0, 5.0], [0.0] * 6)
    return Dynamics(robot, gravity=params["gravity"], friction=damping)


def simulate(dyn: Dynamics, start: np.ndarray, speed: np.ndarray, duration: float,
             wrenches) -> tuple:
    result = Simulator(dyn).run(SimulationRequest(
        positions=start, velocities=speed, duration=duration, time_step=1e-4,
        integrator="rk4", gravity_compensation=True, wrenches=wrenches, output_rate=1000.0))
    return result.times, result.positions, result.velocities, result.motor_efforts


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", default=os.path.join(ROOT, "docs", "images",
                                                         "estimation_push.png"))
    args = parser.parse_args(argv)
    dyn = ur5e()
    start = np.array([0.0, -1.2, 1.4, -1.8, -1.57, 0.0])
    push = (ExternalWrench("tool0", PUSH),)
    parts = [simulate(dyn, start, np.zeros(dyn.n), ON, ())]
    parts.append(simulate(dyn, parts[-1][1][-1], parts[-1][2][-1], OFF - ON, push))
    parts.append(simulate(dyn, parts[-1][1][-1], parts[-1][2][-1], END - OFF, ()))
    offsets = [0.0, ON, OFF]
    t = np.concatenate([p[0][:-1] + o for p, o in zip(parts, offsets)])
    q, qd, tau = (np.concatenate([p[i][:-1] for p in parts]) for i in (1, 2, 3))
    r = observe_batch(dyn, 10.0 + t, q, qd, tau, GAIN)
    wrench = np.array([estimate_wrench(dyn, qi, ri, "tool0", 0.01) for qi, ri in zip(q, r)])
    detector = CollisionDetector([3.0, 3.0, 3.0, 1.0, 1.0, 1.0], joint_names=dyn.robot.joint_names)
    detected = np.array([detector.update(ri)[0] for ri in r])
    applied = np.where(((t >= ON) & (t < OFF))[:, None], np.array(PUSH[:3]), 0.0)

    fig, ax = plt.subplots(figsize=(8.0, 3.6))
    for j, (name, color) in enumerate(zip("xyz", ("tab:red", "tab:green", "tab:blue"))):
        ax.plot(t, applied[:, j], color=color, lw=1.0, ls="--", label=f"push f{name}")
        ax.plot(t, wrench[:, j], color=color, lw=1.8, label=f"estimate f{name}")
    ax.fill_between(t, 0, 1, where=detected, transform=ax.get_xaxis_transform(),
                    color="0.85", label="collision detected")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("force at tool0, tool0 axes (N)")
    ax.set_title(f"UR5e pushed at the tool: momentum observer (K = {GAIN:g} 1/s) "
                 "and damped least squares", fontsize=10)
    ax.legend(ncol=2, fontsize=8, loc="upper right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.output, dpi=110)
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
