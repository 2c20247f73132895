"""Accuracy of the payload identification against the number of static poses (Panda).

Run: ``.venv/bin/python benchmarks/payload_accuracy.py [--trials N] [--sigma S] [--seed K]``

The data: a ``Dynamics`` of config/panda.yaml WITH a payload of 2.0 kg at
(0.02, 0, 0.05) m in panda_link8 (the flange) gives the efforts at random
static poses inside the joint limits, plus Gaussian noise of σ = ``--sigma``
N·m on every joint; ``identify_payload`` on a ``Dynamics`` without the payload
estimates mass and centre of mass.  For each number of poses, ``--trials``
independent draws (fixed seed): the median and the 95th percentile of the
mass error (% of 2 kg) and of the centre-of-mass error (mm, Euclidean), the
median condition number and residual RMS.  Prints a Markdown table (the one
in docs/estimation.md).  Nothing here asserts.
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
from armdyn_ros.core.estimation import identify_payload  # noqa: E402

FRAME, MASS, COM = "panda_link8", 2.0, np.array([0.02, 0.0, 0.05])
POSES = (4, 8, 12, 24, 48)


def panda() -> tuple[RobotModel, list[float]]:
    with open(os.path.join(ROOT, "config", "panda.yaml"), encoding="utf-8") as handle:
        params = yaml.safe_load(handle)["/**"]["ros__parameters"]
    robot = RobotModel.from_urdf_file(os.path.join(ROOT, "config", params["urdf_path"]),
                                      base_frame=params["base_frame"], tip_frame=params["tip_frame"])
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
    print(f"payload {MASS} kg at {tuple(COM.tolist())} m in {FRAME}; static poses uniform in the joint "
          f"limits; noise σ = {args.sigma} N·m per joint; {args.trials} draws each; seed {args.seed}")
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
    return 0


if __name__ == "__main__":
    sys.exit(main())
