"""Parameters of armdyn_node: runtime changes seen on the next output, invalid values
rejected with the old value kept, friction defaults from the URDF, startup errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import JointState

from armdyn_ros.core import AccelerationEstimator, FrictionModel, Payload
from armdyn_ros.node.node import ArmDynNode
from armdyn_ros.ros.config import resolve_urdf_path
from node_helpers import CONFIG, joint_state, overrides, reference_dynamics, seconds, urdf_text

NAN = float("nan")


class Live:
    """Lock-step exchange with a UR5e node: one message out, its outputs back."""

    def __init__(self, harness, **extra):
        self.harness = harness
        self.dut = harness.start(params=overrides("ur5e", qos__joint_states="reliable", **extra))
        out = harness.outputs(self.dut, "joint_torques", "manipulability")
        self.torques, self.manip = out["joint_torques"], out["manipulability"]
        self.pub = harness.joint_states()
        self.names = self.dut.snapshot().robot.joint_names
        self.t = 10.0
        self.q = np.array([0.3, -1.2, 1.1, -0.4, 0.9, 0.2])
        self.v = np.array([0.4, -0.3, 0.2, 0.5, -0.6, 0.7])

    def send(self, v=None, dt: float = 0.01) -> JointState:
        self.t += dt
        v = self.v if v is None else v
        return self.harness.exchange(self.pub, joint_state(self.names, self.q, v, self.t), self.torques)

    def set(self, *params) -> list:
        return self.dut.set_parameters(list(params))


def test_runtime_parameters_take_effect(harness):
    live = Live(harness, acceleration__mode="zero", manipulability__max_rate_hz=10.0)
    dut, q, v = live.dut, live.q, live.v
    changes = {}

    def expect(qdd=None):
        ref = reference_dynamics("ur5e", **changes)
        out = live.send()
        np.testing.assert_allclose(out.effort, ref.inverse_dynamics(q, v, qdd), rtol=1e-9, atol=1e-9)
        return ref

    expect()
    # gravity, through the parameter service
    client = AsyncParameterClient(harness.node, dut.get_fully_qualified_name())
    assert harness.spin_until(client.services_are_ready, 10.0)
    future = client.set_parameters([Parameter("gravity", value=[0.0, 3.0, -5.0])])
    assert harness.spin_until(future.done)
    assert future.result().results[0].successful
    changes["gravity"] = [0.0, 3.0, -5.0]
    expect()
    # payload, atomically
    payload = {"payload.mass": 2.5, "payload.com": [0.01, -0.02, 0.06],
               "payload.inertia": [0.02, 0.001, 0.0, 0.03, 0.002, 0.025]}
    result = dut.set_parameters_atomically([Parameter(k, value=v) for k, v in payload.items()])
    assert result.successful, result.reason
    changes.update({k.replace(".", "__"): v for k, v in payload.items()})
    expect()
    assert live.set(Parameter("payload.frame", value="wrist_2_link"))[0].successful
    changes["payload__frame"] = "wrist_2_link"
    expect()
    # friction of one joint, each coefficient
    for field, value in (("viscous", 7.0), ("coulomb", 2.0), ("static", 6.0),
                         ("stribeck_velocity", 0.5)):
        name = f"friction.elbow_joint.{field}"
        assert live.set(Parameter(name, value=value))[0].successful
        changes[name.replace(".", "__")] = value
        expect()
    # acceleration mode: q̈ differentiated from now on (the first message restarts the filter)
    assert live.set(Parameter("acceleration.mode", value="differentiate"))[0].successful
    ref = reference_dynamics("ur5e", **changes)
    estimator = AccelerationEstimator(6, 20.0)
    for k in range(3):
        vk = v + 0.1 * k
        out = live.send(vk)
        qdd = estimator.update(vk, live.t)
        np.testing.assert_allclose(out.effort, ref.inverse_dynamics(q, vk, qdd), rtol=1e-9, atol=1e-9)
    assert live.set(Parameter("acceleration.filter_cutoff_hz", value=3.0))[0].successful
    estimator = AccelerationEstimator(6, 3.0)
    for k in range(3):
        vk = v - 0.2 * k
        out = live.send(vk)
        qdd = estimator.update(vk, live.t)
        assert np.any(qdd != 0.0) or k == 0
        np.testing.assert_allclose(out.effort, ref.inverse_dynamics(q, vk, qdd), rtol=1e-9, atol=1e-9)
    assert live.set(Parameter("acceleration.mode", value="zero"))[0].successful
    # manipulability rate: 10 Hz -> every message, and the torque weighting
    assert live.set(Parameter("manipulability.max_rate_hz", value=0.0),
                    Parameter("manipulability.torque_weighting", value="effort_limits"))[1].successful
    stamps = [live.send(dt=0.001).header.stamp for _ in range(3)]
    assert harness.spin_until(lambda: len(live.manip) >= 3 and all(
        any(m.header.stamp == s for m in live.manip) for s in stamps))
    m = next(m for m in live.manip if m.header.stamp == stamps[-1])
    expected = ref.manipulability(q, torque_weighting="effort_limits")
    assert m.dynamic_index == pytest.approx(expected.dynamic_index, rel=1e-9)
    assert not math.isclose(m.dynamic_index, ref.manipulability(q).dynamic_index, rel_tol=1e-3)
    # settings the simulation and the services use
    results = live.set(Parameter("simulation.time_step", value=0.0005),
                       Parameter("simulation.integrator", value="rk4"),
                       Parameter("limits.max_simulation_steps", value=1000),
                       Parameter("limits.max_trajectory_points", value=77))
    assert all(r.successful for r in results)
    settings = dut.snapshot().settings
    assert (settings.time_step, settings.integrator, settings.max_simulation_steps,
            settings.max_trajectory_points) == (0.0005, "rk4", 1000, 77)


INVALID = [
    ("friction.shoulder_pan_joint.viscous", -1.0, "friction.shoulder_pan_joint.viscous"),
    ("friction.shoulder_pan_joint.coulomb", NAN, ""),
    ("friction.wrist_1_joint.static", float("inf"), ""),
    ("payload.mass", -1.0, ""),
    ("payload.mass", NAN, ""),
    ("payload.mass", "heavy", ""),
    ("payload.inertia", [1.0, 0.0, 0.0, -1.0, 0.0, 1.0], "payload.inertia: not positive definite"),
    ("payload.inertia", [1.0, 0.0, 0.0, 1.0, 0.0, 3.0], "triangle inequality"),
    ("payload.inertia", [1.0, 0.0, 0.0], "payload.inertia: expected 6 values, got 3"),
    ("payload.com", [0.0, 0.0], "payload.com: expected 3 values, got 2"),
    ("payload.com", [0.0, NAN, 0.0], "payload.com: contains NaN or Inf"),
    ("payload.frame", "no_such_link", "payload.frame: unknown frame 'no_such_link'"),
    ("gravity", [0.0, -9.81], "gravity: expected 3 values, got 2"),
    ("gravity", [0.0, 0.0, float("inf")], "gravity: contains NaN or Inf"),
    ("acceleration.mode", "integrate", "acceleration.mode: 'integrate' is not one of"),
    ("acceleration.filter_cutoff_hz", -1.0, ""),
    ("manipulability.max_rate_hz", NAN, ""),
    ("manipulability.torque_weighting", "mass", "manipulability.torque_weighting"),
    ("simulation.integrator", "euler_explicit_fast", "simulation.integrator"),
    ("simulation.time_step", 0.0, ""),
    ("limits.max_trajectory_points", 0, ""),
    ("robot_description", "<robot name='x'/>", "read-only"),
    ("urdf_path", "/etc/passwd", "read-only"),
    ("base_frame", "wrist_1_link", "read-only"),
    ("tip_frame", "wrist_1_link", "read-only"),
    ("joints", ["elbow_joint"], "read-only"),
    ("qos.joint_states", "reliable", "read-only"),
]


def test_invalid_values_are_rejected_and_old_values_kept(harness):
    live = Live(harness, acceleration__mode="zero")
    dut = live.dut
    ref = reference_dynamics("ur5e")
    before = live.send().effort
    np.testing.assert_allclose(before, ref.inverse_dynamics(live.q, live.v), rtol=1e-9, atol=1e-9)
    for name, value, reason in INVALID:
        old = dut.get_parameter(name).value
        try:
            result = live.set(Parameter(name, value=value))[0]
        except Exception as exc:  # rclpy raises for a wrong type
            assert "heavy" == value, (name, exc)
            continue
        assert not result.successful, (name, value)
        assert reason.lower() in result.reason.lower(), (name, result.reason)
        now = dut.get_parameter(name).value
        assert now == old or (isinstance(old, float) and math.isnan(old) and math.isnan(now)), name
    # a payload frame that exists but a non-PD inertia in the same atomic change: all rejected
    result = dut.set_parameters_atomically([
        Parameter("payload.mass", value=1.0),
        Parameter("payload.inertia", value=[1.0, 0.0, 0.0, 1.0, 0.0, -1.0])])
    assert not result.successful and dut.get_parameter("payload.mass").value == 0.0
    np.testing.assert_allclose(live.send().effort, before, rtol=0, atol=0)


def test_friction_defaults_come_from_urdf_dynamics(harness):
    xml = urdf_text("two_link_planar").replace(
        '<dynamics damping="0.0" friction="0.0"/>', '<dynamics damping="0.3" friction="0.7"/>', 1)
    params = overrides("two_link_planar", robot_description=xml,
                       **{f"friction__joint1__{f}": None for f in FrictionModel.FIELDS})
    dut = harness.start(params=params)
    values = {f: dut.get_parameter(f"friction.joint1.{f}").value for f in FrictionModel.FIELDS}
    assert values == {"viscous": 0.3, "coulomb": 0.7, "static": 0.7, "stribeck_velocity": 0.0}
    assert dut.get_parameter("friction.joint2.stribeck_velocity").value == 0.1   # YAML wins
    desc = dut.describe_parameter("friction.joint1.viscous")
    assert "N m s/rad" in desc.description
    assert desc.floating_point_range[0].from_value == 0.0
    friction = dut.snapshot().settings.friction
    np.testing.assert_allclose(friction.viscous, [0.3, 0.0])
    np.testing.assert_allclose(friction.coulomb, [0.7, 0.0])


def test_descriptors(harness):
    dut = harness.start("two_link_planar")
    for name in ("robot_description", "urdf_path", "base_frame", "tip_frame", "joints",
                 "qos.joint_states"):
        assert dut.describe_parameter(name).read_only, name
    for name in ("gravity", "payload.mass", "acceleration.mode", "manipulability.max_rate_hz"):
        desc = dut.describe_parameter(name)
        assert not desc.read_only and desc.description, name
    assert "m/s^2" in dut.describe_parameter("gravity").description
    assert "kg" in dut.describe_parameter("payload.mass").description
    assert dut.describe_parameter("payload.mass").floating_point_range[0].to_value > 0
    assert dut.describe_parameter("limits.max_trajectory_points").integer_range[0].from_value == 1


@pytest.mark.parametrize("change, text", [
    ({"friction__joint1__viscous": -1.0}, "friction.joint1.viscous"),
    ({"gravity": [0.0, -9.81]}, "gravity: expected 3 values, got 2"),
    ({"acceleration__mode": "integrate"}, "acceleration.mode"),
    ({"qos__joint_states": "fast"}, "qos.joint_states"),
    ({"robot_description": "<robot name='empty'><link name='a'/></robot>"}, "no movable joints"),
    ({"robot_description": "<robot"}, "not well-formed XML"),
    ({"robot_description": None, "urdf_path": "does_not_exist.urdf"},
     "urdf_path: 'does_not_exist.urdf' not found"),
    ({"tip_frame": "nope"}, "tip_frame: unknown frame 'nope'"),
    ({"payload__mass": 1.0, "payload__frame": "nope"}, "payload.frame: unknown frame 'nope'"),
    ({"payload__inertia": [1.0, 0.0, 0.0, 1.0, 0.0, 5.0]}, "triangle inequality"),
])
def test_bad_configuration_fails_to_start_naming_the_cause(context, namespace, change, text):
    with pytest.raises(ValueError) as info:
        ArmDynNode(context=context, namespace=namespace,
                   parameter_overrides=overrides("two_link_planar", **change))
    assert text in str(info.value)
    # nothing half-built is left behind: a good node starts in the same context
    node = ArmDynNode(context=context, namespace=namespace,
                      parameter_overrides=overrides("two_link_planar"))
    assert node.snapshot().robot.n == 2
    node.destroy_node()


def test_urdf_path_resolution(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = ["armdyn_node", "--ros-args", "--params-file", str(CONFIG / "ur5e.yaml")]
    assert resolve_urdf_path("ur5e.urdf", argv) == str(CONFIG / "ur5e.urdf")
    (tmp_path / "ur5e.urdf").write_text("x")        # the working directory comes first
    assert resolve_urdf_path("ur5e.urdf", argv) == str(tmp_path / "ur5e.urdf")
    found = resolve_urdf_path("panda.urdf", ["armdyn_node"])  # the package's config/
    assert found.endswith("/config/panda.urdf")
    assert resolve_urdf_path(str(CONFIG / "panda.urdf"), []) == str(CONFIG / "panda.urdf")
    with pytest.raises(ValueError) as info:
        resolve_urdf_path("missing.urdf", argv)
    assert str(tmp_path) not in str(info.value) and str(CONFIG) not in str(info.value)


def test_urdf_path_loads_from_package_config(harness, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    dut = harness.start(params=overrides("panda", with_description=False))
    snapshot = dut.snapshot()
    assert snapshot.robot.n == 7 and snapshot.source == "urdf_path 'panda.urdf'"


def test_payload_zero_inertia_is_a_point_mass(harness):
    live = Live(harness, acceleration__mode="zero")
    assert live.set(Parameter("payload.mass", value=3.0))[0].successful
    ref = reference_dynamics("ur5e", payload__mass=3.0)
    assert ref.payload == Payload(3.0, (0.0, 0.0, 0.0), (0.0,) * 6, "tool0").validated()
    np.testing.assert_allclose(live.send().effort, ref.inverse_dynamics(live.q, live.v),
                               rtol=1e-9, atol=1e-9)
    assert seconds(live.torques[-1].header.stamp) == pytest.approx(live.t)
