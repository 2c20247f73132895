"""The bundled config/<robot>.yaml start the simulated arm at rest, within its limits, away from
singular poses, and armdyn_sim (its controller holding, the default) keeps it there.

A start pose needs no longer be an equilibrium without a command (the
controller holds it against gravity), but it must be one where the outputs
mean something: inside the limits with a margin and with a well-conditioned
translational Jacobian (the manipulability ellipsoid is no flat disc).
Checked with the core model, and with the real armdyn_sim started from each
YAML (in-process): its joint_states start at that pose and stay there.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
import rclpy
import yaml
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter, parameter_dict_from_yaml_file
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from armdyn_ros.demo import plots
from armdyn_ros.sim.sim_node import SimNode
from sim_helpers import CONFIG

BUNDLED = ["ur5e", "panda", "two_link_planar"]


@pytest.mark.parametrize("name", BUNDLED)
def test_start_pose_is_inside_the_limits_and_away_from_singular_poses(name):
    bundled = plots.load_bundled(name)
    dyn, robot = bundled.dynamics, bundled.robot
    q0 = np.array(bundled.params["initial_positions"], dtype=float)
    assert q0.shape == (robot.n,)
    margin = np.minimum(q0 - robot.lower_limits, robot.upper_limits - q0)
    assert margin.min() > 0.4, f"{name}: {margin.min():.3f} rad from a limit"
    jac = dyn.jacobian(q0)[:3]
    if name == "two_link_planar":       # planar: only x and y move (z is a zero row)
        jac = jac[:2]
    else:
        assert not dyn.manipulability(q0).near_singular
    sigma = np.linalg.svd(jac, compute_uv=False)
    assert sigma.min() > 0.1 * sigma.max(), f"{name}: near a singular pose, {sigma}"


@pytest.mark.parametrize("name", BUNDLED)
def test_the_sim_started_from_the_yaml_starts_there_and_stays(context, namespace, name):
    path = f"{CONFIG}/{name}.yaml"
    with open(path, encoding="utf-8") as handle:   # the pose as the file states it
        own = yaml.safe_load(handle)["/**"]["ros__parameters"]
    q0 = own["initial_positions"]
    params = [Parameter.from_parameter_msg(msg) for msg in
              parameter_dict_from_yaml_file(str(path), use_wildcard=True).values()]
    params = [p for p in params if p.name != "urdf_path"] + [
        Parameter("urdf_path", value=f"{CONFIG}/{own['urdf_path']}"),
        Parameter("publish_rate", value=100.0)]
    sim = SimNode(context=context, namespace=namespace, parameter_overrides=params)
    probe = rclpy.create_node("probe", namespace=namespace, context=context)
    states: list[JointState] = []
    probe.create_subscription(JointState, "joint_states", states.append,
                              QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(sim)
    executor.add_node(probe)
    try:
        deadline = time.monotonic() + 30.0
        while len(states) < 100 and time.monotonic() < deadline:   # 1 s of simulation
            executor.spin_once(timeout_sec=0.01)
        assert len(states) >= 100
        positions = np.array([m.position for m in states])
        np.testing.assert_allclose(positions, np.tile(q0, (len(states), 1)), atol=1e-6)
    finally:
        executor.shutdown()
        sim.destroy_node()
        probe.destroy_node()
