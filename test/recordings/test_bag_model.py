"""``load_dynamics`` reads a params YAML exactly as armdyn_node does.

A YAML with every kind of setting (URDF XML in robot_description with
``<dynamics>`` on one joint, gravity, payload, friction for one joint,
acceleration, manipulability and ``estimation.*`` values, some per joint):

* the settings hold the values written in the YAML, and where the YAML is
  silent the node's documented defaults read from the URDF text here (friction
  from ``<dynamics>``, 10 % of ``<limit effort>`` as collision threshold);
* they equal ``core.settings.settings_from_parameters`` of the same
  ``ros__parameters`` (the node's builder), field by field, and the Dynamics
  built from them gives the same τ, G and base wrench as the node's
  ``ModelSnapshot.make_dynamics``;
* a bad value is refused as a one-line ``ModelError`` carrying the node's own
  reason, and an unknown payload.frame is tolerated only while the mass is 0
  (the node's startup rule).
"""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import yaml

from bag_helpers import CONFIG, UR5E
from armdyn_ros.core import RobotModel
from armdyn_ros.core.settings import ModelSnapshot, settings_from_parameters
from armdyn_ros.recordings.model import ModelError, load_dynamics

PLAIN = '<dynamics damping="0.0" friction="0.0"/>'
XML = (CONFIG / "ur5e.urdf").read_text(encoding="utf-8")
assert XML.count(PLAIN) == 6
# shoulder_pan_joint (the first joint of the file) gets URDF damping and friction
XML = XML.replace(PLAIN, '<dynamics damping="0.7" friction="1.3"/>', 1)


def _parameters() -> dict:
    return {
        "robot_description": XML, "base_frame": "base_link", "tip_frame": "tool0",
        "gravity": [0.5, -0.3, -9.7],
        "payload": {"mass": 2.5, "com": [0.01, 0.02, 0.05],
                    "inertia": [0.01, 0.0, 0.0, 0.02, 0.0, 0.015], "frame": "tool0"},
        "friction": {"elbow_joint": {"viscous": 2.0, "coulomb": 3.0, "static": 3.5,
                                     "stribeck_velocity": 0.04}},
        "acceleration": {"mode": "zero", "filter_cutoff_hz": 12.0},
        "manipulability": {"max_rate_hz": 5.0, "torque_weighting": "effort_limits"},
        "estimation": {"observer_gain": 30.0, "frame": "wrist_2_link", "max_rate_hz": 40.0,
                       "wrench_damping": 0.02, "threshold": {"wrist_1_joint": 4.0},
                       "effort_scale": {"elbow_joint": 2.0},
                       "effort_offset": {"elbow_joint": -0.5}},
    }


def _write(tmp_path, parameters: dict) -> str:
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": parameters}}), encoding="utf-8")
    return str(path)


def _node_settings(parameters: dict):
    """What armdyn_node builds at startup from the same ros__parameters."""
    robot = RobotModel(parameters["robot_description"], base_frame=parameters["base_frame"],
                       tip_frame=parameters["tip_frame"])
    return robot, settings_from_parameters(parameters, robot, strict_frame=False)


def _assert_same(mine, theirs, what: str) -> None:
    if dataclasses.is_dataclass(mine):
        for f in dataclasses.fields(mine):
            _assert_same(getattr(mine, f.name), getattr(theirs, f.name), f"{what}.{f.name}")
    elif hasattr(mine, "FIELDS"):   # FrictionModel
        for name in mine.FIELDS:
            np.testing.assert_array_equal(getattr(mine, name), getattr(theirs, name),
                                          err_msg=f"{what}.{name}")
    elif isinstance(mine, (np.ndarray, tuple, list)):
        np.testing.assert_array_equal(mine, theirs, err_msg=what)
    else:
        assert mine == theirs, what


def test_yaml_values_and_the_node_defaults(tmp_path):
    got = load_dynamics(params_file=_write(tmp_path, _parameters()))
    s, dyn = got.settings, got.dynamics
    assert got.joint_names == UR5E
    np.testing.assert_array_equal(dyn.gravity, [0.5, -0.3, -9.7])
    assert dyn.payload.mass == 2.5 and dyn.payload.frame == "tool0"
    assert dyn.payload.com == (0.01, 0.02, 0.05)
    assert dyn.payload.inertia == (0.01, 0.0, 0.0, 0.02, 0.0, 0.015)
    f = dyn.friction
    # YAML for elbow_joint; URDF <dynamics> for shoulder_pan_joint; 0 elsewhere
    np.testing.assert_array_equal(f.viscous, [0.7, 0, 2.0, 0, 0, 0])
    np.testing.assert_array_equal(f.coulomb, [1.3, 0, 3.0, 0, 0, 0])
    np.testing.assert_array_equal(f.static, [1.3, 0, 3.5, 0, 0, 0])
    np.testing.assert_array_equal(f.stribeck_velocity, [0, 0, 0.04, 0, 0, 0])
    assert (got.acceleration_mode, got.filter_cutoff_hz) == ("zero", 12.0)
    assert (got.manipulability_rate_hz, got.torque_weighting) == (5.0, "effort_limits")
    est = got.estimation
    assert (est.gain, est.frame, est.max_rate_hz, est.damping) == (30.0, "wrist_2_link", 40.0, 0.02)
    np.testing.assert_array_equal(got.observer_gain, np.full(6, 30.0))
    limits = {j.get("name"): float(j.find("limit").get("effort"))
              for j in ET.fromstring(XML).iter("joint") if j.find("limit") is not None}
    expected = [4.0 if j == "wrist_1_joint" else 0.10 * limits[j] for j in UR5E]
    np.testing.assert_allclose(est.thresholds, expected, rtol=1e-15)
    np.testing.assert_array_equal(got.measured.scale, [1, 1, 2.0, 1, 1, 1])
    np.testing.assert_array_equal(got.measured.offset, [0, 0, -0.5, 0, 0, 0])
    assert got.source.endswith("robot.yaml: robot_description")


def test_equals_the_node_settings_builder(tmp_path, rng):
    parameters = _parameters()
    got = load_dynamics(params_file=_write(tmp_path, parameters))
    robot, settings = _node_settings(parameters)
    _assert_same(got.settings, settings, "settings")
    node = ModelSnapshot(robot, settings, 0).make_dynamics()
    for _ in range(5):
        q, v, a = rng.uniform(-2, 2, 6), rng.uniform(-1, 1, 6), rng.uniform(-3, 3, 6)
        np.testing.assert_array_equal(got.dynamics.inverse_dynamics(q, v, a),
                                      node.inverse_dynamics(q, v, a))
        np.testing.assert_array_equal(got.dynamics.gravity_torques(q), node.gravity_torques(q))
        np.testing.assert_array_equal(got.dynamics.base_wrench(q, v, a), node.base_wrench(q, v, a))
    # the payload and gravity are really in: without them G differs
    bare = ModelSnapshot(robot, dataclasses.replace(settings, gravity=(0.0, 0.0, -9.81)),
                         0).make_dynamics()
    q = np.array([0.3, -1.0, 0.8, -0.5, 0.4, 0.2])
    assert np.abs(got.dynamics.gravity_torques(q) - bare.gravity_torques(q)).max() > 0.1


@pytest.mark.parametrize("name, value", [
    ("payload.mass", -1.0),
    ("payload.mass", "heavy"),
    ("gravity", [0.0, -9.81]),
    ("payload.com", [0.0, float("nan"), 0.0]),
    ("acceleration.mode", "guess"),
    ("manipulability.torque_weighting", "mass"),
    ("friction.wrist_2_joint.viscous", -0.1),
    ("estimation.observer_gain", 0.0),
    ("estimation.frame", "nowhere"),
    ("estimation.elbow_joint.threshold", -2.0),
    ("estimation.wrist_3_joint.effort_scale", 0.0),
    ("estimation.enabled", "yes"),
])
def test_a_bad_value_is_refused_with_the_node_words(tmp_path, name, value):
    parameters = _parameters()
    parameters[name] = value    # flat names override, as rclpy reads them
    with pytest.raises(ValueError) as node:
        _node_settings(parameters)
    reason = str(node.value)
    assert reason.startswith(name + ":")
    with pytest.raises(ModelError) as mine:
        load_dynamics(params_file=_write(tmp_path, parameters))
    message = str(mine.value)
    assert message.endswith(": " + reason) and "robot.yaml" in message and "\n" not in message


def test_unknown_payload_frame_only_while_massless(tmp_path):
    parameters = _parameters()
    parameters["payload"]["frame"] = "gripper"
    with pytest.raises(ModelError, match="payload.frame: unknown frame 'gripper'"):
        load_dynamics(params_file=_write(tmp_path, parameters))
    parameters["payload"]["mass"] = 0.0
    got = load_dynamics(params_file=_write(tmp_path, parameters))
    assert got.dynamics.payload.mass == 0.0 and got.dynamics.payload.frame is None
