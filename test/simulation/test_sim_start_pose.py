"""The bundled config/<robot>.yaml start the simulated arm at rest, within its limits.

Gravity compensation is not on by default, so a start pose must be an
equilibrium the arm keeps without a command: G(q) = 0 (UR5e straight up, the
two-link arm hanging down) or |G| below the joints' static friction (Panda).
Checked with the core stepper for 10 s of simulated time, and once with the
real armdyn_sim started from the YAML (in-process): its joint_states start at
that pose and stay there.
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
from armdyn_ros.core.simulation.simulator import Stepper
from armdyn_ros.sim.sim_node import SimNode
from sim_helpers import CONFIG


@pytest.mark.parametrize("name", ["ur5e", "panda", "two_link_planar"])
def test_start_pose_is_inside_the_limits_and_at_rest(name):
    bundled = plots.load_bundled(name)
    dyn, robot = bundled.dynamics, bundled.robot
    q0 = np.array(bundled.params["initial_positions"], dtype=float)
    assert q0.shape == (robot.n,)
    margin = np.minimum(q0 - robot.lower_limits, robot.upper_limits - q0)
    assert margin.min() > 0.4, f"{name}: {margin.min():.3f} rad from a limit"
    static = np.array([bundled.params[f"friction.{j}.static"] for j in robot.joint_names])
    gravity = np.abs(dyn.gravity_torques(q0))
    # an equilibrium: no gravity torque, or less than the joint's stiction can hold
    assert np.all((gravity < 1e-3) | (gravity < 0.9 * static)), gravity
    step = bundled.params["simulation.time_step"]
    stepper = Stepper(dyn, bundled.params["simulation.integrator"], step)
    stepper.reset(list(q0))
    q, qd, _ = stepper.advance(np.zeros(robot.n), int(round(10.0 / step)))
    assert np.abs(q - q0).max() < 1e-3 and np.abs(qd).max() < 1e-3


def test_the_sim_started_from_the_yaml_starts_there_and_stays(context, namespace):
    path = f"{CONFIG}/panda.yaml"
    params = [Parameter.from_parameter_msg(msg) for msg in
              parameter_dict_from_yaml_file(str(path), use_wildcard=True).values()]
    params = [p for p in params if p.name != "urdf_path"] + [
        Parameter("urdf_path", value=f"{CONFIG}/panda.urdf"), Parameter("publish_rate", value=100.0)]
    with open(path, encoding="utf-8") as handle:   # the pose as the file states it
        q0 = yaml.safe_load(handle)["/**"]["ros__parameters"]["initial_positions"]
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
