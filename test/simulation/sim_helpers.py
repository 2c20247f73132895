"""Helpers of the forward-simulation tests: real URDFs of config/, no ROS.

``robot(name, joints=None)`` loads a bundled robot (optionally reduced to some
joints, the others locked at 0); ``yaml_friction(name, robot)`` its YAML
friction; ``dynamics(...)`` a fresh ``Dynamics``; ``smooth_efforts`` a seeded
smooth torque input; ``spin_until`` the rigs' spin loop (no ROS import here:
the executor is passed in).
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CONFIG = os.path.join(ROOT, "config")
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from armdyn_ros.core import Dynamics, FrictionModel, RobotModel  # noqa: E402


def params_of(name: str) -> dict:
    with open(os.path.join(CONFIG, f"{name}.yaml"), encoding="utf-8") as handle:
        return yaml.safe_load(handle)["/**"]["ros__parameters"]


def robot(name: str, joints=None) -> RobotModel:
    params = params_of(name)
    return RobotModel.from_urdf_file(os.path.join(CONFIG, params["urdf_path"]),
                                     base_frame=params["base_frame"],
                                     tip_frame=params["tip_frame"], joints=joints)


def yaml_friction(name: str, model: RobotModel) -> FrictionModel:
    table = params_of(name)["friction"]
    return FrictionModel(**{f: [float(table[j][f]) for j in model.joint_names]
                            for f in FrictionModel.FIELDS})


def dynamics(name: str, friction: FrictionModel | None = None, gravity=None,
             joints=None, payload=None) -> Dynamics:
    """A fresh ``Dynamics`` of a bundled robot; friction zero unless given; YAML gravity."""
    model = robot(name, joints)
    grav = params_of(name)["gravity"] if gravity is None else gravity
    return Dynamics(model, gravity=grav, payload=payload,
                    friction=friction or FrictionModel.zeros(model.n))


def made_and_closed(factory):
    """The body of a fixture: yields ``make(**params)``, which builds with ``factory``; every
    one made is closed after the test."""
    made = []

    def make(**params):
        made.append(factory(**params))
        return made[-1]

    yield make
    for thing in made:
        thing.close()


def spin_until(executor, condition, timeout: float) -> bool:
    """Spin ``executor`` until ``condition()`` holds or ``timeout`` s of wall time pass;
    whether it holds (the sim rigs' ``spin_until``)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        executor.spin_once(timeout_sec=0.01)
    return condition()


def smooth_efforts(rng: np.random.Generator, n: int, duration: float, dt: float,
                   amplitude, freq=(0.3, 1.5)) -> tuple[np.ndarray, np.ndarray]:
    """(times (m,), efforts (m, n)): sums of 3 sines per joint, random phases, every dt."""
    times = np.arange(0.0, duration, dt)
    amplitude = np.broadcast_to(np.asarray(amplitude, dtype=float), (n,))
    efforts = np.zeros((times.size, n))
    for _ in range(3):
        f = rng.uniform(*freq, n)
        phase = rng.uniform(0, 2 * np.pi, n)
        efforts += amplitude / 3 * np.sin(2 * np.pi * f * times[:, None] + phase)
    return times, efforts
