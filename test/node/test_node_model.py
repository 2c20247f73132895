"""The robot model from the transient-local robot_description topic: wait, load, reload,
reject an invalid one and keep the old model."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from armdyn_interfaces.srv import DynamicsTerms
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from armdyn_ros.node.node import ArmDynNode
from node_helpers import joint_state, overrides, reference_dynamics, urdf_text

TIP_DATA = Path(__file__).resolve().parents[1] / "core" / "data"

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def test_model_from_topic_reload_and_rejection(harness, capfd):
    ns = harness.namespace
    description = harness.node.create_publisher(String, f"{ns}/robot_description", LATCHED)
    # the node starts with no model source but the topic (frames from the URDF defaults)
    params = overrides("two_link_planar", with_description=False, urdf_path=None,
                       base_frame=None, tip_frame=None, payload__frame=None,
                       acceleration__mode="zero", qos__joint_states="reliable")
    dut = harness.start(params=params)
    assert dut.snapshot() is None
    answer = harness.call(DynamicsTerms, f"{ns}/armdyn/dynamics_terms", DynamicsTerms.Request())
    assert not answer.success and "no robot model" in answer.message
    torques = harness.outputs(dut, "joint_torques")["joint_torques"]
    pub = harness.joint_states()
    assert "waiting for the robot model on topic" in capfd.readouterr().err

    clock = [1.0]

    def exchange(names, q):
        clock[0] += 0.01
        return harness.exchange(pub, joint_state(names, q, [0.0] * len(q), clock[0]), torques)

    # first model, received although published before the subscription matched (latched)
    description.publish(String(data=urdf_text("two_link_planar")))
    assert harness.spin_until(lambda: dut.snapshot() is not None, 10.0)
    out = exchange(["joint1", "joint2"], [0.3, 0.4])
    assert out.name == ["joint1", "joint2"]
    ref = reference_dynamics("two_link_planar")
    np.testing.assert_allclose(out.effort, ref.inverse_dynamics([0.3, 0.4], [0.0, 0.0]),
                               rtol=1e-9, atol=1e-9)
    first = dut.snapshot().robot

    # a different robot: outputs switch, names change, friction parameters follow the joints
    description.publish(String(data=urdf_text("ur5e")))
    assert harness.spin_until(lambda: dut.snapshot().robot is not first, 10.0)
    second = dut.snapshot().robot
    assert second.name == "ur5e"
    assert dut.has_parameter("friction.elbow_joint.viscous")
    assert not dut.has_parameter("friction.joint1.viscous")
    names = second.joint_names
    q = [0.1, -0.7, 0.9, 0.2, -0.3, 0.5]
    out = exchange(names, q)
    assert out.name == names
    ur5e = reference_dynamics("ur5e", gravity=[0.0, -9.81, 0.0],
                              **{f"friction__{j}__{f}": 0.0 for j in names
                                 for f in ("viscous", "coulomb", "static", "stribeck_velocity")})
    np.testing.assert_allclose(out.effort, ur5e.inverse_dynamics(q, [0.0] * 6), rtol=1e-9, atol=1e-9)
    # the old joints are no model joint now: such a message is ignored
    pub.publish(joint_state(["joint1", "joint2"], [0.0, 0.0], [], 500.0))

    # invalid models are rejected, naming the cause; the old one stays
    log = [capfd.readouterr().err]

    def logged(text):
        log.append(capfd.readouterr().err)
        return text in "".join(log)

    # a planar joint (a mobile base as its stack describes it): refused, saying what to do
    tree = urdf_text("ur5e").replace("</robot>", (
        '<link name="cart"><inertial><mass value="0.5"/><inertia ixx="0.001" ixy="0" '
        'ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>'
        '<joint name="cart_joint" type="planar"><parent link="shoulder_link"/>'
        '<child link="cart"/><axis xyz="0 0 1"/></joint></robot>'))
    negative_mass = urdf_text("panda").replace('<mass value="4.970684"/>', '<mass value="-4.97"/>')
    for bad, cause in (("<robot", "not well-formed XML"), (negative_mass, "panda_link1"),
                       (tree, "joint 'cart_joint': type 'planar' is not supported: armdyn "
                              "models a robot on a fixed base; make this joint fixed")):
        description.publish(String(data=bad))
        assert harness.spin_until(lambda: logged(cause), 10.0), "".join(log)
        assert "rejected the robot_description message" in "".join(log)
        assert "keeping the previous model" in "".join(log)
        log.clear()
        out = exchange(names, q)
        assert dut.snapshot().robot is second
        assert out.name == names
    answer = harness.call(DynamicsTerms, f"{ns}/armdyn/dynamics_terms",
                          DynamicsTerms.Request(state=joint_state(names, q)))
    assert answer.success and list(answer.joint_names) == names


@pytest.mark.parametrize("urdf, tip, why", [
    ("industrial_arm.urdf", "tool0", "'tool0' is rigidly attached to 'wrist_3_link'"),
    ("arm_fixed_fingers.urdf", "hand", "the end of the fixed chain after the arm's last "
                                       "joint 'wrist_3_joint'")])
def test_starts_without_tip_frame_on_a_single_chain(harness, capfd, urdf, tip, why):
    """REP 199 leaves (base, flange, tool0, ee_link) and fixed fingers are no branch."""
    xml = (TIP_DATA / urdf).read_text()
    dut = harness.start(params=[Parameter("robot_description", value=xml)])
    robot = dut.snapshot().robot
    assert robot.tip_frame == tip
    log = capfd.readouterr().err
    assert f"tip_frame {tip} (end of the first arm (shoulder_pan_joint .. wrist_3_joint): {why}" in log
    assert f"1 arm: shoulder_pan_joint .. wrist_3_joint ending at {tip}" in log
    # the default frame of dynamics_terms is that tip: its Jacobian is Pinocchio's at the frame
    # (the root is the base frame, so world-aligned axes are the base's)
    q = [0.3, -0.7, 1.1, 0.2, -0.4, 0.9]
    answer = harness.call(DynamicsTerms, f"{harness.namespace}/armdyn/dynamics_terms",
                          DynamicsTerms.Request(state=joint_state(robot.joint_names, q)))
    assert answer.success, answer.message
    model = pin.buildModelFromXML(xml)
    data = model.createData()
    fid = model.getFrameId(tip)
    jac = pin.computeFrameJacobian(model, data, np.array(q), fid, pin.LOCAL_WORLD_ALIGNED)
    assert answer.manipulability.tip_frame == tip
    np.testing.assert_allclose(np.reshape(answer.jacobian, (6, 6)), jac, atol=1e-9)


def test_two_arms_start_and_the_log_names_both(context, namespace, capfd):
    xml = (TIP_DATA / "two_arm_torso.urdf").read_text()
    node = ArmDynNode(context=context, namespace=namespace,
                      parameter_overrides=[Parameter("robot_description", value=xml)])
    assert node.snapshot().robot.tip_frame == "left_tool0"   # the first arm's end
    log = capfd.readouterr().err
    assert ("2 arms: left_shoulder_pan_joint .. left_wrist_3_joint ending at left_tool0, "
            "right_shoulder_pan_joint .. right_wrist_3_joint ending at right_tool0") in log
    node.destroy_node()
    node = ArmDynNode(context=context, namespace=namespace, parameter_overrides=[
        Parameter("robot_description", value=xml), Parameter("tip_frame", value="right_tool0")])
    assert node.snapshot().robot.tip_frame == "right_tool0"
    node.destroy_node()
