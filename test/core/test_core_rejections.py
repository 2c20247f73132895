"""Every rejected input raises ValueError whose message names the field at fault."""

from __future__ import annotations

import os

import numpy as np
import pytest

from armdyn_ros.core import (Dynamics, ExternalWrench, FrictionModel, LivePipeline, Payload,
                             RobotModel, read_urdf_file)
from armdyn_ros.core.dynamics.urdf_checks import MAX_URDF_BYTES


def rejects(fn, *fields):
    with pytest.raises(ValueError) as info:
        fn()
    message = str(info.value)
    for field in fields:
        assert field in message, f"{field!r} not named in {message!r}"
    return message


LINK2_MASS = '<mass value="1.0"/>\n      <inertia ixx="0.001"'


@pytest.mark.parametrize("edit, fields", [
    (lambda u: u[: len(u) // 2], ["robot_description", "XML"]),
    (lambda u: "", ["robot_description", "empty"]),
    (lambda u: u.replace("<robot ", "<robo ").replace("</robot>", "</robo>"), ["robot_description"]),
    (lambda u: u.replace("</robot>", '<link name="stray"/></robot>'), ["root", "stray"]),
    (lambda u: u.replace(LINK2_MASS, LINK2_MASS.replace("1.0", "-1.0")), ["link2", "mass"]),
    (lambda u: u.replace(LINK2_MASS, LINK2_MASS.replace("1.0", "nan")), ["link2", "mass"]),
    (lambda u: u.replace(LINK2_MASS, LINK2_MASS.replace("0.001", "-0.001")), ["link2", "inertia"]),
    (lambda u: u.replace('<axis xyz="0 0 1"/>\n    <limit lower="-3.14159" upper="3.14159" '
                         'effort="20.0"', '<mimic joint="joint9"/><axis xyz="0 0 1"/>\n    '
                         '<limit lower="-3.14159" upper="3.14159" effort="20.0"'),
     ["joint2", "mimics", "joint9"]),
    (lambda u: u.replace('name="joint2" type="revolute"', 'name="joint2" type="floating"'),
     ["joint2", "type"]),
    (lambda u: u.replace('<child link="link2"/>', '<child link="link9"/>'), ["joint2", "link9"]),
    (lambda u: u.replace("<robot ", '<!DOCTYPE r [<!ENTITY x "y">]><robot '), ["entity"]),
])
def test_bad_urdf(planar, edit, fields):
    urdf = edit(planar.urdf)
    assert urdf != planar.urdf
    rejects(lambda: RobotModel(urdf), *fields)


def test_the_mutations_hit_their_target(planar):
    # guards the string edits above against a reformatted config file
    assert planar.urdf.count(LINK2_MASS) == 1
    assert planar.urdf.count('effort="20.0"') == 1


def test_unknown_frames_and_joints(planar):
    urdf = planar.urdf
    rejects(lambda: RobotModel(urdf, base_frame="nowhere"), "base_frame", "nowhere")
    rejects(lambda: RobotModel(urdf, base_frame="link2"), "base_frame", "link2")  # moves
    rejects(lambda: RobotModel(urdf, tip_frame="nowhere"), "tip_frame", "nowhere")
    rejects(lambda: RobotModel(urdf, joints=["joint1", "elbow"]), "joints", "elbow")
    rejects(lambda: RobotModel(urdf, joints=["joint1", "joint1"]), "joints")
    rejects(lambda: RobotModel(urdf, joints=["tool_joint"]), "joints", "tool_joint")
    robot = planar.robot
    rejects(lambda: Dynamics(robot, payload=Payload(1.0, frame="nowhere")), "payload.frame")
    dyn = planar.dynamics()
    wrench = [ExternalWrench("tool", (0,) * 6), ExternalWrench("nowhere", (0,) * 6)]
    rejects(lambda: dyn.inverse_dynamics([0, 0], wrenches=wrench),
            "external_wrenches[1].header.frame_id", "nowhere")
    rejects(lambda: dyn.jacobian([0, 0], frame="nowhere"), "frame", "nowhere")
    rejects(lambda: dyn.manipulability([0, 0], frame="nowhere"), "frame", "nowhere")
    rejects(lambda: robot.index_of(["joint2", "other"]), "missing", "joint1")
    rejects(lambda: robot.index_of(["joint1", "joint2", "joint1"]), "joint1", "twice")


def test_branching_movable_joints_start(planar):
    side = ('<link name="side"><inertial><mass value="0.5"/><inertia ixx="0.001" ixy="0" '
            'ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>'
            '<joint name="side_joint" type="{}"><parent link="link1"/>'
            '<child link="side"/><axis xyz="0 0 1"/>'
            '<limit lower="-1" upper="1" effort="5" velocity="1"/></joint></robot>')
    # a fixed side link is rigidly attached: no branch, the tip stays the chain's end
    fixed = planar.urdf.replace("</robot>", side.format("fixed"))
    assert RobotModel(fixed).tip_frame == planar.robot.tip_frame == "tool"
    movable = planar.urdf.replace("</robot>", side.format("revolute"))
    # no arm (no run of 3 joints): the end after the first deepest joint, joint2
    assert RobotModel(movable).tip_frame == "tool" and RobotModel(movable).arms == []
    assert RobotModel(movable, tip_frame="side").tip_frame == "side"


def test_wrong_sizes_and_nan(planar):
    dyn = planar.dynamics()
    nan = float("nan")
    rejects(lambda: dyn.inverse_dynamics([0.0]), "position", "2")
    rejects(lambda: dyn.inverse_dynamics([0.0, nan]), "position", "NaN")
    rejects(lambda: dyn.inverse_dynamics([0, 0], [1, 2, 3]), "velocity")
    rejects(lambda: dyn.inverse_dynamics([0, 0], [0, np.inf]), "velocity", "NaN")
    rejects(lambda: dyn.inverse_dynamics([0, 0], [0, 0], [1]), "acceleration")
    rejects(lambda: dyn.inverse_dynamics([0, 0], [0, 0], "ab"), "acceleration")
    rejects(lambda: dyn.forward_dynamics([0, 0], [0, 0], [1.0]), "effort")
    rejects(lambda: dyn.inverse_dynamics([0, 0], wrenches=[ExternalWrench("tool", (1, 2, 3))]),
            "external_wrenches[0].wrench")
    rejects(lambda: dyn.inverse_dynamics([0, 0], wrenches=[ExternalWrench("tool", (nan,) * 6)]),
            "external_wrenches[0].wrench", "NaN")
    rejects(lambda: dyn.inverse_dynamics_batch(np.zeros((4, 3))), "positions")
    bad = np.zeros((5, 2))
    bad[3, 1] = nan
    rejects(lambda: dyn.inverse_dynamics_batch(bad), "positions", "point 3")
    rejects(lambda: dyn.inverse_dynamics_batch(np.zeros((5, 2)), np.zeros((4, 2))),
            "velocities")
    rejects(lambda: dyn.inverse_dynamics_batch(np.zeros((5, 2)), accelerations=bad), "accelerations",
            "point 3")
    rejects(lambda: dyn.configure(gravity=[0.0, -9.81]), "gravity")
    rejects(lambda: dyn.configure(gravity=[0.0, nan, 0.0]), "gravity", "NaN")
    rejects(lambda: dyn.configure(friction=FrictionModel.zeros(3)), "friction", "2")


def test_bad_payload_and_friction(planar):
    dyn = planar.dynamics()
    rejects(lambda: dyn.configure(payload=Payload(-1.0)), "payload.mass")
    rejects(lambda: dyn.configure(payload=Payload(float("nan"))), "payload.mass")
    rejects(lambda: dyn.configure(payload=Payload(1.0, com=(0, 0))), "payload.com")
    rejects(lambda: dyn.configure(payload=Payload(1.0, inertia=(1, 0, 0, 1, 0))), "payload.inertia")
    rejects(lambda: dyn.configure(payload=Payload(1.0, inertia=(1, 0, 0, -1, 0, 1))),
            "payload.inertia", "positive")
    rejects(lambda: FrictionModel([-1.0, 0.0], [0.0, 0.0]), "friction.viscous", "joint 0")
    rejects(lambda: FrictionModel([0.0, 0.0], [0.0, -1.0]), "friction.coulomb", "joint 1")
    rejects(lambda: FrictionModel([0.0, 0.0], [0.0, 0.0], [0.0]), "friction.static")
    rejects(lambda: FrictionModel([0.0, 0.0], [0.0, 0.0], None, [0, np.nan]),
            "friction.stribeck_velocity")


def test_torque_weighting_and_acceleration_mode(planar):
    dyn = planar.dynamics()
    rejects(lambda: dyn.manipulability([0.1, 0.2], torque_weighting="limits"),
            "manipulability.torque_weighting")
    rejects(lambda: LivePipeline(dyn).manipulability("bogus"), "manipulability.torque_weighting")
    rejects(lambda: LivePipeline(dyn, acceleration_mode="guess"), "acceleration.mode")
    unlimited = planar.urdf.replace('effort="20.0"', 'effort="0.0"')  # 0 = no limit given
    robot = RobotModel(unlimited)
    assert robot.effort_limits[1] == np.inf
    rejects(lambda: Dynamics(robot).manipulability([0.1, 0.2], torque_weighting="effort_limits"),
            "manipulability.torque_weighting", "joint2")


def test_bad_paths(tmp_path, planar):
    rejects(lambda: read_urdf_file(str(tmp_path)), "urdf_path", "directory")
    rejects(lambda: read_urdf_file(str(tmp_path / "missing.urdf")), "urdf_path", "does not exist")
    rejects(lambda: RobotModel.from_urdf_file(str(tmp_path / "missing.urdf")), "urdf_path")
    rejects(lambda: read_urdf_file(""), "urdf_path")
    big = tmp_path / "huge.urdf"
    with open(big, "wb") as handle:
        handle.truncate(1 << 30)  # sparse 1 GiB: no disk space used, and never read
    assert os.path.getsize(big) == 1 << 30 > MAX_URDF_BYTES
    message = rejects(lambda: read_urdf_file(str(big)), "urdf_path", "limit")
    assert str(tmp_path) not in message  # errors do not echo the path
    binary = tmp_path / "binary.urdf"
    binary.write_bytes(b"\xff\xfe\x00bad")
    rejects(lambda: RobotModel.from_urdf_file(str(binary)), "urdf_path")
    good = tmp_path / "planar.urdf"
    good.write_text(planar.urdf, encoding="utf-8")
    assert RobotModel.from_urdf_file(str(good)).n == 2
