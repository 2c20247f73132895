"""Message conversions of the CLI client (ROS message types, no ROS graph)."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from armdyn_interfaces.msg import Manipulability
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Vector3
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from armdyn_ros.cli.client import (ClientError, duration_msg, duration_seconds, import_message_type,
                                   message_to_dict, node_path, trajectory_from_msg, trajectory_msg)
from armdyn_ros.cli.trajectory_io import Trajectory, to_yaml


@pytest.mark.parametrize("seconds, sec, nanosec", [(0.0, 0, 0), (1.5, 1, 500_000_000),
                                                   (0.001, 0, 1_000_000), (2.999999999, 2, 999_999_999)])
def test_durations(seconds, sec, nanosec):
    msg = duration_msg(seconds)
    assert (msg.sec, msg.nanosec) == (sec, nanosec)
    assert duration_seconds(msg) == pytest.approx(seconds, abs=1e-12)
    with pytest.raises(ValueError):
        duration_msg(-0.1)


def test_trajectory_round_trip_through_messages():
    rng = np.random.default_rng(11)
    traj = Trajectory(["a", "b", "c"], np.array([0.0, 0.01, 0.25]), positions=rng.normal(size=(3, 3)),
                      accelerations=rng.normal(size=(3, 3)))
    msg = trajectory_msg(traj)
    assert msg.joint_names == ["a", "b", "c"] and len(msg.points) == 3
    assert list(msg.points[0].velocities) == [] and list(msg.points[0].effort) == []
    assert (msg.points[2].time_from_start.sec, msg.points[2].time_from_start.nanosec) == (0, 250_000_000)
    back = trajectory_from_msg(msg)
    assert back.velocities is None and back.effort is None
    np.testing.assert_array_equal(back.positions, traj.positions)
    np.testing.assert_array_equal(back.accelerations, traj.accelerations)
    np.testing.assert_allclose(back.times, traj.times, atol=1e-12)


def test_a_field_filled_on_some_points_only_is_dropped():
    msg = JointTrajectory(joint_names=["a"], points=[
        JointTrajectoryPoint(positions=[1.0], effort=[2.0], time_from_start=Duration(sec=0)),
        JointTrajectoryPoint(positions=[3.0], time_from_start=Duration(sec=1))])
    traj = trajectory_from_msg(msg)
    assert traj.effort is None and traj.positions.tolist() == [[1.0], [3.0]]


def test_message_to_dict_nested_and_fixed_arrays():
    msg = Manipulability(tip_frame="tool", kinematic_index=0.25, near_singular=True)
    msg.header.frame_id = "base"
    msg.header.stamp.sec = 7
    msg.velocity.eigenvalues = [1.0, 2.0, 3.0]
    msg.velocity.axes = [Vector3(x=1.0), Vector3(y=1.0), Vector3(z=-1.0)]
    doc = yaml.safe_load(to_yaml(message_to_dict(msg)))  # plain YAML types only
    assert doc["header"] == {"stamp": {"sec": 7, "nanosec": 0}, "frame_id": "base"}
    assert doc["tip_frame"] == "tool" and doc["kinematic_index"] == 0.25 and doc["near_singular"] is True
    assert doc["velocity"]["eigenvalues"] == [1.0, 2.0, 3.0]
    assert doc["velocity"]["axes"][2] == {"x": 0.0, "y": 0.0, "z": -1.0}
    assert doc["acceleration"]["eigenvalues"] == [0.0, 0.0, 0.0]


def test_import_message_type_and_node_path():
    from sensor_msgs.msg import JointState
    assert import_message_type("sensor_msgs/msg/JointState") is JointState
    assert import_message_type("sensor_msgs/JointState") is JointState
    for bad in ("sensor_msgs/msg/Nope", "nope_pkg/msg/X", "JointState"):
        with pytest.raises(ClientError) as info:
            import_message_type(bad)
        assert info.value.code == 2
    assert node_path("armdyn") == "/armdyn" and node_path("/ns/armdyn/") == "/ns/armdyn"


def test_byte_fields_print_as_numbers():
    from diagnostic_msgs.msg import DiagnosticStatus
    doc = message_to_dict(DiagnosticStatus(level=DiagnosticStatus.WARN, name="x"))
    assert doc["level"] == 1 and doc["name"] == "x"
