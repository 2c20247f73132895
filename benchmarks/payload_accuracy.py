"""Accuracy of the payload identification against the number of static poses (Panda).

Run: ``.venv/bin/python benchmarks/payload_accuracy.py [--trials N] [--sigma S] [--seed K]``

The data: a ``Dynamics`` of config/panda.yaml WITH a payload of 2.0 kg at
(0.02, 0, 0.05) m in panda_link8 (the flange) gives the efforts at random
static poses inside the joint limits, plus Gaussian noise of σ = ``--sigma``
N·m on every joint; ``identify_payload`` on a ``Dynamics`` without the payload
estimates mass and centre of mass.  For each number of poses, ``--trials``
independent draws (fixed seed): the median and the 95th percentile of the
mass error (% of 2 kg) and of the centre-of-mass error (mm, Euclidean), the
median condition number and residual RMS.  A second table does the same
with moving samples and ``estimate_inertia`` (the payload then also has the
inertia ``INERTIA`` about its com): random states with |q̇| ≤ 2 rad/s and
|q̈| ≤ 6 rad/s² per joint, the largest inertia error over the six terms.
Prints Markdown tables (those in docs/estimation.md).  Nothing here asserts.
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from armdyn_ros.core import Dynamics, Payload, RobotModel  # noqa: E402
from armdyn_ros.core.estimation.observer import identify_payload  # noqa: E402

FRAME, MASS, COM = "panda_link8", 2.0, np.array([0.02, 0.0, 0.05])
INERTIA = np.array([0.012, 0.001, -0.002, 0.018, 0.0015, 0.009])   # kg·m² about the com
POSES = (4, 8, 12, 24, 48)
MOVING = (24, 48, 96, 192)


def panda() -> tuple[RobotModel, list[float]]:
    with open(os.path.join(ROOT, "config", "panda.yaml"), encoding="utf-8") as handle:
        params = yaml.safe_load(handle)["/**"]["ros__parameters"]
    robot = RobotModel.from_urdf_file(os.path.join(ROOT, "config", params["urdf_path"]),
                                      base_frame=params["base_frame"],
                                      tip_frame=params["tip_frame"])
    return robot, params["gravity"]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=200, help="draws per number of poses")
    parser.add_argument("--sigma", type=float, default=0.05, help="effort noise (N·m)")
    parser.add_argument("--seed", type=int, default=13)
    args = parser.parse_args(argv)
    robot, gravity = panda()
    loaded = Dynamics(robot, gravity, payload=Payload(MASS, tuple(COM), frame=FRAME))
    bare = Dynamics(robot, gravity)
    rng = np.random.default_rng(args.seed)
    lo, hi = robot.lower_limits, robot.upper_limits
    print(f"payload {MASS} kg at {tuple(COM.tolist())} m in {FRAME}; static poses uniform in "
          f"the joint limits; noise σ = {args.sigma} N·m per joint; {args.trials} draws each; "
          f"seed {args.seed}")
    print()
    print("| poses | mass error median | 95 % | com error median | 95 % | condition number "
          "| residual RMS |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for count in POSES:
        mass_err, com_err, cond, rms = [], [], [], []
        for _ in range(args.trials):
            q = rng.uniform(lo, hi, (count, robot.n))
            tau = loaded.inverse_dynamics_batch(q) + rng.normal(0.0, args.sigma, (count, robot.n))
            est = identify_payload(bare, FRAME, q, None, None, tau)
            mass_err.append(abs(est.mass - MASS) / MASS * 100)
            com_err.append(np.linalg.norm(est.com - COM) * 1e3)
            cond.append(est.condition_number)
            rms.append(est.residual_rms)
        print(f"| {count} | {np.median(mass_err):.3f} % | {np.percentile(mass_err, 95):.3f} % "
              f"| {np.median(com_err):.2f} mm | {np.percentile(com_err, 95):.2f} mm "
              f"| {np.median(cond):.2f} | {np.median(rms):.4f} N·m |")
    moving(robot, gravity, rng, args)
    return 0


def moving(robot: RobotModel, gravity, rng: np.random.Generator, args) -> None:
    """The second table: moving samples, mass, com and inertia."""
    loaded = Dynamics(robot, gravity, payload=Payload(MASS, tuple(COM), tuple(INERTIA), FRAME))
    bare = Dynamics(robot, gravity)
    lo, hi = robot.lower_limits, robot.upper_limits
    print()
    print(f"moving samples, estimate_inertia; inertia {tuple(INERTIA.tolist())} kg·m² about the "
          "com; |q̇| ≤ 2 rad/s, |q̈| ≤ 6 rad/s²")
    print()
    print("| samples | mass error median | com error median | inertia error median | 95 % "
          "| condition number |")
    print("|---:|---:|---:|---:|---:|---:|")
    for count in MOVING:
        mass_err, com_err, inertia_err, cond = [], [], [], []
        for _ in range(args.trials):
            q = rng.uniform(lo, hi, (count, robot.n))
            qd = rng.uniform(-2.0, 2.0, (count, robot.n))
            qdd = rng.uniform(-6.0, 6.0, (count, robot.n))
            tau = loaded.inverse_dynamics_batch(q, qd, qdd) + rng.normal(0.0, args.sigma,
                                                                        (count, robot.n))
            est = identify_payload(bare, FRAME, q, qd, qdd, tau, estimate_inertia=True)
            mass_err.append(abs(est.mass - MASS) / MASS * 100)
            com_err.append(np.linalg.norm(est.com - COM) * 1e3)
            inertia_err.append(np.abs(est.inertia - INERTIA).max())
            cond.append(est.condition_number)
        print(f"| {count} | {np.median(mass_err):.3f} % | {np.median(com_err):.2f} mm "
              f"| {np.median(inertia_err):.4f} kg·m² | {np.percentile(inertia_err, 95):.4f} kg·m² "
              f"| {np.median(cond):.1f} |")


if __name__ == "__main__":
    sys.exit(main())
