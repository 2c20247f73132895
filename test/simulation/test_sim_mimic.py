"""armdyn_sim simulates and publishes a gripper whose second finger mimics the first.

A palm fixed to the world with two point-like fingers on prismatic joints (``whole_robots.
gripper``: finger 2 follows finger 1 with multiplier 2, offset 0.01 m), gravity across both
axes: a constant effort F on finger 1 accelerates it at a = F / (m1 + multiplier² m2), in
closed form; from rest, v² = 2 a (q − q0) at every state, whatever the timing.  Every state
names the mimic joint too, at multiplier·q + offset (as drivers publish it).
"""

from __future__ import annotations

import pytest

from test_sim_node import Rig
from whole_robots import gripper

M1, M2, MULTIPLIER, OFFSET = 0.3, 0.2, 2.0, 0.01


def test_sim_moves_and_publishes_the_mimic_finger(context, namespace):
    xml = gripper(MULTIPLIER, OFFSET, M1, M2)
    rig = Rig(context, namespace, urdf_path="", robot_description=xml, command_timeout=0.0,
              simulation__integrator="rk4")   # exact for a constant acceleration
    try:
        first = rig.wait_states(3)[-1]
        assert list(first.name) == ["finger_joint1", "finger_joint2"]
        assert first.position[1] == pytest.approx(MULTIPLIER * first.position[0] + OFFSET)
        q0 = first.position[0]
        force = 0.05
        rig.send([force])
        states = rig.wait_states(60)[20:]
        a = force / (M1 + MULTIPLIER ** 2 * M2)
        moved = [s for s in states if s.velocity[0] > 1e-3]
        assert len(moved) > 20
        for s in moved:
            q, v = s.position[0], s.velocity[0]
            assert v * v == pytest.approx(2 * a * (q - q0), rel=1e-6)
            assert s.position[1] == pytest.approx(MULTIPLIER * q + OFFSET, abs=1e-12)
            assert s.velocity[1] == pytest.approx(MULTIPLIER * v, abs=1e-12)
            assert s.effort[0] == force and s.effort[1] == 0.0
    finally:
        rig.close()


def test_writer_with_mimic_joints_keeps_its_template():
    """The serialised path (a template patched in place) gives rclpy's bytes with the mimic
    joints' values by their rule."""
    import numpy as np
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    from armdyn_ros.core import RobotModel
    from armdyn_ros.wire.messages import JointStateWriter
    robot = RobotModel(gripper(MULTIPLIER, OFFSET, M1, M2))
    writer = JointStateWriter(robot, "palm", mimic=True)
    assert writer.template is not None
    msg = deserialize_message(writer.serialized(3, 4, np.array([0.02]), np.array([0.5]),
                                                np.array([1.5])), JointState)
    assert list(msg.name) == ["finger_joint1", "finger_joint2"]
    assert list(msg.position) == [0.02, MULTIPLIER * 0.02 + OFFSET]
    assert list(msg.velocity) == [0.5, MULTIPLIER * 0.5] and list(msg.effort) == [1.5, 0.0]
