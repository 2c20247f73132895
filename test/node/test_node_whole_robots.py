"""A whole robot in a real node: two arms on a torso, grippers with mimic joints, and
joint_states from two drivers (an arm driver at 100 Hz of stamps, a second driver for the
torso, head and grippers at 10 Hz) merged per joint, as robot_state_publisher merges them.

References: the plain model (Pinocchio without mimic support, every joint independent)
driven along the mimic constraint and projected onto the independent joints
(``test_core_whole_robots.plain_reference``), and the core's manipulability of each arm's
end frame, read off the description by hand (left_tool0, right_tool0).
"""

from __future__ import annotations

import numpy as np
import pytest
from armdyn_interfaces.msg import Manipulability as ManipulabilityMsg
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from node_helpers import diagnostic_values, joint_state, seconds, with_stamp
from test_core_whole_robots import plain_reference
from whole_robots import panda_gripper, two_arm_joints, two_arm_torso
from armdyn_ros.core import RobotModel
from armdyn_ros.core.dynamics.friction import FrictionModel
from armdyn_ros.core.dynamics.rigid_body import Dynamics

ARMS = two_arm_joints("left") + two_arm_joints("right")
REST = ["torso_lift_joint", "head_pan_joint", "head_tilt_joint", "left_left_finger_joint",
        "left_right_finger_joint", "right_left_finger_joint", "right_right_finger_joint"]


def statuses(received: list, dut) -> dict:
    """Level of each of the node's statuses in the latest report that has them."""
    prefix = f"{dut.get_fully_qualified_name()}: "
    for array in reversed(received):
        mine = {s.name[len(prefix):]: int.from_bytes(s.level, "little")
                if isinstance(s.level, bytes) else int(s.level)
                for s in array.status if s.name.startswith(prefix)}
        if mine:
            return mine
    return {}


def test_two_drivers_into_a_two_arm_robot(harness, rng):
    xml = two_arm_torso()
    dut = harness.start(params=[Parameter("robot_description", value=xml),
                                Parameter("diagnostics.rate_hz", value=10.0),
                                Parameter("manipulability.max_rate_hz", value=0.0)])
    robot = dut.snapshot().robot
    assert [a.end for a in robot.arms] == ["left_tool0", "right_tool0"]
    independent = robot.joint_names
    assert set(independent) == set(ARMS) | set(REST) - {"left_right_finger_joint",
                                                         "right_right_finger_joint"}
    out = harness.outputs(dut, "joint_torques", "manipulability")
    diagnostics = harness.collect(DiagnosticArray, "/diagnostics")
    arm_pub = harness.joint_states()
    rest_pub = harness.node.create_publisher(JointState, f"{harness.namespace}/joint_states", 10)
    assert harness.spin_until(lambda: rest_pub.get_subscription_count() >= 1, 10.0)
    reference = plain_reference(xml, robot)
    mine = RobotModel(xml)
    ref = Dynamics(mine, friction=FrictionModel.zeros(mine.n))
    v_arm = rng.uniform(-0.5, 0.5, len(ARMS))      # constant per stream: q̈ = 0 per joint
    rest_q = np.array([0.2, 0.3, -0.2, 0.02, 0.02, 0.03, 0.03])   # fingers follow (mimic 1)
    rest_v = np.zeros(len(REST))
    arm_stamps, states = [], {}
    t = 100.0
    ok_report = False
    for k in range(400):
        t = 100.0 + 0.01 * k
        if k % 10 == 5:   # the second driver, a tenth of the arm's rate
            rest_pub.publish(joint_state(REST, rest_q, rest_v, t - 0.005))
        q_arm = rng.uniform(-1.5, 1.5, len(ARMS))
        msg = joint_state(ARMS, q_arm, v_arm, t)
        if k >= 5:
            harness.exchange(arm_pub, msg, out["joint_torques"])   # every arm message: an output
        else:
            arm_pub.publish(msg)
        if k < 5:   # the rest not seen yet: outputs withheld
            harness.spin_until(lambda: False, 0.02)
            assert with_stamp(out["joint_torques"], t) is None
            continue
        arm_stamps.append(t)
        states[round(t, 6)] = q_arm
        if k >= 30 and k % 20 == 0:
            levels = statuses(diagnostics, dut)
            if k > 60 and levels and all(level == 0 for level in levels.values()):
                ok_report = True
                break
    assert harness.spin_until(lambda: all(with_stamp(out["joint_torques"], s) is not None
                                          for s in arm_stamps), 10.0)
    # one output per arm message (the arm's rate), naming the independent joints only
    for s in arm_stamps:
        got = with_stamp(out["joint_torques"], s)
        assert list(got.name) == independent
        q = np.array(got.position)
        want_q = dict(zip(ARMS, states[round(s, 6)]))
        want_q.update(zip(REST, rest_q))
        assert q.tolist() == [want_q[n] for n in independent]   # the merged state
        v = np.array(got.velocity)
        expected = reference(q, v, np.zeros_like(q))
        np.testing.assert_allclose(got.effort, expected, rtol=1e-9, atol=1e-9)
    # one Manipulability per arm, at its end frame
    frames = {m.tip_frame for m in out["manipulability"]}
    assert frames == {"left_tool0", "right_tool0"}
    last = {m.tip_frame: m for m in out["manipulability"]}
    for frame, msg in last.items():
        got = with_stamp(out["joint_torques"], seconds(msg.header.stamp))
        m = ref.manipulability(np.array(got.position), frame)
        assert msg.kinematic_index == pytest.approx(m.kinematic_index, rel=1e-9)
    # every /diagnostics status OK once both drivers run; the first arm message was withheld
    assert ok_report or harness.spin_until(
        lambda: (lambda lv: lv and all(x == 0 for x in lv.values()))(statuses(diagnostics, dut)),
        3.0), statuses(diagnostics, dut)
    values = diagnostic_values(diagnostics, dut)
    assert values["rejected"] == "0" and values["mimic_disagreements"] == "0"
    assert int(values["withheld"]) == 5   # the arm messages before the first of the rest


def test_a_stopped_driver_is_named_and_outputs_wait(harness):
    xml = panda_gripper()
    dut = harness.start(params=[Parameter("robot_description", value=xml),
                                Parameter("diagnostics.rate_hz", value=20.0),
                                Parameter("joint_states.max_age", value=0.2)])
    out = harness.outputs(dut, "joint_torques")
    diagnostics = harness.collect(DiagnosticArray, "/diagnostics")
    pub = harness.joint_states()
    arm = [f"panda_joint{i}" for i in range(1, 8)]
    hand = ["panda_finger_joint1", "panda_finger_joint2"]
    q = [0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.7]
    # the hand driver publishes once, with the second finger off its mimic rule (ignored, counted);
    # the arm not seen yet: withheld
    pub.publish(joint_state(hand, [0.02, 0.035], [0.0, 0.0], 10.0))
    got = harness.exchange(pub, joint_state(arm, q, [0.0] * 7, 10.01), out["joint_torques"])
    assert list(got.name) == arm + ["panda_finger_joint1"] and got.position[-1] == 0.02
    # half a second later the hand's value is too old: outputs are withheld, the joint named
    pub.publish(joint_state(arm, q, [0.0] * 7, 10.5))
    # a message naming no model joint (another robot's) is ignored, not rejected
    pub.publish(joint_state(["conveyor_joint"], [1.0], [0.0], 10.5))

    def warned():   # the report of the period with the withheld message (a later one is OK)
        for k in range(len(diagnostics)):
            values = diagnostic_values(diagnostics[:k + 1], dut)
            if values is not None and values.get("withheld") == "2" and values["__level__"] == 1:
                return values
        return None
    assert harness.spin_until(warned, 5.0)
    values = warned()
    assert "panda_finger_joint1 (0.50 s old)" in values["__message__"]
    assert values["waiting_for"] == "panda_finger_joint1 (0.50 s old)"
    assert values["rejected"] == "0" and values["mimic_disagreements"] == "1"
    assert harness.spin_until(lambda: diagnostic_values(diagnostics, dut).get("ignored") == "1", 5.0)
    assert with_stamp(out["joint_torques"], 10.5) is None


def test_unstamped_drivers_are_merged_at_the_nodes_clock(harness):
    """Two drivers with zero stamps (a zero stamp counts as the node's clock, also as the
    stamp the merge keeps): every message after both have been seen gives an output."""
    xml = panda_gripper()
    dut = harness.start(params=[Parameter("robot_description", value=xml),
                                Parameter("joint_states.max_age", value=60.0)])
    out = harness.outputs(dut, "joint_torques")
    pub = harness.joint_states()
    arm = [f"panda_joint{i}" for i in range(1, 8)]
    hand = ["panda_finger_joint1"]
    q = [0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.7]
    pub.publish(joint_state(hand, [0.02], [0.0], 0.0))   # the arm never seen: withheld
    for k in range(3):
        pub.publish(joint_state(arm, q[:6] + [0.1 * k], [0.0] * 7, 0.0))
        pub.publish(joint_state(hand, [0.01 * k], [0.0], 0.0))
    assert harness.spin_until(lambda: len(out["joint_torques"]) >= 6, 10.0), \
        (len(out["joint_torques"]), dut.stats.withheld)
    assert dut.stats.withheld == 1 and dut.stats.accepted == 6
    last = out["joint_torques"][-1]
    assert list(last.position) == q[:6] + [0.2, 0.02]   # the merged state


def test_services_take_requests_naming_the_mimic_joints(harness, rng):
    """~/inverse_dynamics with the gripper's both fingers named (as a planner's trajectory
    has them): the independent joints' torques are the plain model's, projected; the mimic
    joint's effort is in its joint's (0 in its own column)."""
    from armdyn_interfaces.srv import InverseDynamics
    from test_node_services import trajectory

    xml = panda_gripper()
    harness.start(params=[Parameter("robot_description", value=xml)])
    robot = RobotModel(xml)
    reference = plain_reference(xml, robot)
    names = robot.joint_names + ["panda_finger_joint2"]
    k = 5
    q = rng.uniform(-0.5, 0.5, (k, robot.n))
    q[:, -1] = rng.uniform(0.0, 0.04, k)
    qd, qdd = rng.uniform(-1, 1, (k, robot.n)), rng.uniform(-1, 1, (k, robot.n))

    def with_follower(x, offset=0.0):
        return np.concatenate([x, x[:, -1:] + offset], axis=1)
    request = InverseDynamics.Request(include_friction=False)
    request.trajectory = trajectory(names, with_follower(q), with_follower(qd), with_follower(qdd))
    response = harness.call(InverseDynamics, f"{harness.namespace}/armdyn/inverse_dynamics",
                            request)
    assert response.success, response.message
    got = np.array([p.effort for p in response.torques.points])
    for i in range(k):
        np.testing.assert_allclose(got[i, :robot.n], reference(q[i], qd[i], qdd[i]),
                                   rtol=1e-9, atol=1e-9)
    assert np.all(got[:, -1] == 0.0)
