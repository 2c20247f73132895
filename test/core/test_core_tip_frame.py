"""The default tip_frame (``choose_tip``): the end of the first arm (``find_arms``).

The URDFs in test/core/data are written for these tests: a 6-DoF arm in the
ROS-Industrial layout (REP 199: fixed leaves ``base``, ``flange``, ``tool0``,
``ee_link``), the same arm with a hand and two fixed fingers, and two arms on
one torso (movable joints that really branch).
"""

from __future__ import annotations

import os

import numpy as np
import pinocchio as pin
import pytest

from armdyn_ros.core import RobotModel
from armdyn_ros.core.dynamics.urdf_checks import choose_tip, inspect_urdf

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data")
CONFIG = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))),
                      "config")


def data_urdf(name: str) -> str:
    with open(os.path.join(DATA, name), encoding="utf-8") as f:
        return f.read()


def test_ros_industrial_layout_starts_at_tool0():
    xml = data_urdf("industrial_arm.urdf")
    robot = RobotModel(xml)
    assert robot.n == 6 and robot.tip_frame == "tool0"
    assert "rigidly attached to 'wrist_3_link'" in robot.tip_reason
    assert "'wrist_3_joint'" in robot.tip_reason
    # the tip is tool0 itself: its pose is Pinocchio's frame placement of tool0, which
    # differs from the last link (flange offset 8 cm, rotated axes)
    dyn_model = pin.buildModelFromXML(xml)
    data = dyn_model.createData()
    q = np.array([0.3, -0.7, 1.1, 0.2, -0.4, 0.9])
    pin.framesForwardKinematics(dyn_model, data, q)
    tool0 = data.oMf[dyn_model.getFrameId("tool0")]
    wrist = data.oMf[dyn_model.getFrameId("wrist_3_link")]
    assert robot.model.frames[robot.tip_id].name == "tool0"
    assert np.linalg.norm(tool0.translation - wrist.translation) == pytest.approx(0.08, abs=1e-9)


def test_flange_when_no_tool0():
    xml = data_urdf("industrial_arm.urdf")
    start = xml.index('  <joint name="flange-tool0"')
    end = xml.index("</joint>\n", start) + len("</joint>\n")
    no_tool0 = xml[:start] + xml[end:]
    no_tool0 = no_tool0.replace('<link name="tool0"/>', "")
    assert 'name="tool0"' not in no_tool0
    choice = choose_tip(inspect_urdf(no_tool0))
    assert choice.frame == "flange" and "'flange' is rigidly attached" in choice.reason


def test_fixed_fingers_are_no_branch():
    robot = RobotModel(data_urdf("arm_fixed_fingers.urdf"))
    # the fixed chain after wrist_3_link runs to the hand, where the two fixed fingers split
    assert robot.tip_frame == "hand"
    assert "2 rigidly attached branches" in robot.tip_reason


def test_an_unbranched_fixed_chain_ends_at_its_leaf():
    for name, tip in (("panda", "panda_link8"), ("two_link_planar", "tool"), ("ur5e", "tool0")):
        assert RobotModel.from_urdf_file(os.path.join(CONFIG, f"{name}.urdf")).tip_frame == tip


def test_two_arms_are_found_and_the_first_is_the_default():
    xml = data_urdf("two_arm_torso.urdf")
    robot = RobotModel(xml)   # a branching movable tree is never a reason to refuse
    assert [arm.end for arm in robot.arms] == ["left_tool0", "right_tool0"]
    assert robot.tip_frame == "left_tool0" and "2 arms found" in robot.tip_reason
    # an explicit tip, or the joints of one arm only (the other locked, i.e. rigid)
    assert RobotModel(xml, tip_frame="right_tool0").tip_frame == "right_tool0"
    right = [f"right_{j}" for j in ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
                                    "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")]
    assert RobotModel(xml, joints=right).tip_frame == "right_tool0"


def test_movable_fingers_end_the_arm():
    xml = data_urdf("arm_fixed_fingers.urdf")
    for side, y in (("left", "0.03"), ("right", "-0.03")):
        xml = xml.replace(f'<joint name="{side}_finger_joint" type="fixed">',
                          f'<joint name="{side}_finger_joint" type="prismatic">').replace(
            f'    <origin xyz="0 {y} 0.06" rpy="0 0 0"/>\n',
            f'    <origin xyz="0 {y} 0.06" rpy="0 0 0"/>\n    <axis xyz="0 1 0"/>\n'
            '    <limit lower="0" upper="0.04" effort="20" velocity="0.2"/>\n')
    robot = RobotModel(xml)
    assert [arm.joints[-1] for arm in robot.arms] == ["wrist_3_joint"]   # fingers: no arm
    assert choose_tip(inspect_urdf(xml)).frame == robot.tip_frame == "hand"
