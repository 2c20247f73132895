"""armdyn_node's estimation outputs in-process over DDS: outputs only when enabled, skipped
messages (empty, short, NaN efforts) with their reasons while the other outputs carry on,
parameters refused with a reason, effort_scale/offset, and the effort read from the CDR
agreeing with rclpy's deserialisation."""

from __future__ import annotations

import math

import numpy as np
from armdyn_interfaces.msg import CollisionState
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from node_helpers import joint_state, overrides, reference_dynamics, with_stamp
from armdyn_ros.wire.live_io import message_effort

ROBOT = "ur5e"
LATCHED = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
Q = np.array([0.3, -1.2, 1.4, -1.8, -1.4, 0.2])


def estimation_status(received: list, dut) -> dict | None:
    name = f"{dut.get_fully_qualified_name()}: estimation"
    for array in reversed(received):
        for status in array.status:
            if status.name == name:
                return {kv.key: kv.value for kv in status.values}
    return None


def held(names, t: float, effort, q=Q) -> JointState:
    msg = joint_state(names, q, np.zeros(len(q)), t)
    msg.effort = [float(x) for x in effort]
    return msg


def start(harness, **extra):
    dut = harness.start(params=overrides(ROBOT, estimation__enabled=True,
                                         estimation__max_rate_hz=0.0, **extra))
    ns = dut.get_fully_qualified_name()
    got = {"torques": harness.collect(JointState, f"{ns}/joint_torques"),
           "external": harness.collect(JointState, f"{ns}/external_torques"),
           "wrench": harness.collect(WrenchStamped, f"{ns}/estimated_wrench"),
           "collision": harness.collect(CollisionState, f"{ns}/collision", LATCHED),
           "diagnostics": harness.collect(DiagnosticArray, "/diagnostics")}
    return dut, got, harness.joint_states()


def test_held_arm_gives_zero_external_torques_and_skips_bad_efforts(harness):
    dut, got, pub = start(harness)
    names = dut.snapshot().robot.joint_names
    gravity = reference_dynamics(ROBOT).gravity_torques(Q)
    t = 100.0
    for _ in range(5):
        t += 0.002
        harness.exchange(pub, held(names, t, gravity), got["external"])
    assert np.abs(np.array(got["external"][-1].effort)).max() < 1e-9
    assert list(got["external"][-1].name) == list(names)
    assert got["wrench"][-1].header.frame_id == "tool0"
    assert harness.spin_until(lambda: got["collision"] and not got["collision"][-1].detected)
    # bad efforts: no estimate, a reason each; ~/joint_torques still answers every message
    bad = {"effort_length": list(gravity[:3]),
           "effort_non_finite": [math.nan] + list(gravity[1:]),
           "no_effort": []}
    for reason, effort in bad.items():
        t += 0.002
        before = len(got["external"])
        harness.exchange(pub, held(names, t, effort), got["torques"])
        harness.spin_until(lambda: False, 0.05)
        assert len(got["external"]) == before, reason
    assert harness.spin_until(lambda: (estimation_status(got["diagnostics"], dut) or {}).get(
        "skipped") == "3", 5.0)
    status = estimation_status(got["diagnostics"], dut)
    assert all(status[f"skipped.{reason}"] == "1" for reason in bad), status
    # efforts again: the observer restarted at the empty one, no spike
    for _ in range(3):
        t += 0.002
        harness.exchange(pub, held(names, t, gravity), got["external"])
    assert np.abs(np.array(got["external"][-1].effort)).max() < 1e-9
    assert estimation_status(got["diagnostics"], dut) is not None


def test_external_torque_from_effort_scale_and_offset(harness):
    scale = [10.0, 10.0, 10.0, 4.0, 4.0, 4.0]
    offset = [0.5, -0.5, 0.0, 0.1, 0.0, -0.1]
    names = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
             "wrist_2_joint", "wrist_3_joint"]
    extra = {f"estimation__effort_scale__{j}": s for j, s in zip(names, scale)}
    extra.update({f"estimation__effort_offset__{j}": o for j, o in zip(names, offset)})
    dut, got, pub = start(harness, estimation__observer_gain=20.0, **extra)
    gravity = reference_dynamics(ROBOT).gravity_torques(Q)
    tau_ext = np.array([3.0, -2.0, 1.0, 0.5, -0.4, 0.2])
    # held still: τ_meas = G − τ_ext; efforts are "currents": (τ_meas − offset)/scale
    effort = (gravity - tau_ext - np.array(offset)) / np.array(scale)
    t = 50.0
    harness.exchange(pub, held(names[::-1], t, effort[::-1], Q[::-1]), got["external"])   # any order
    for _ in range(40):
        t += 0.01
        harness.exchange(pub, held(names[::-1], t, effort[::-1], Q[::-1]), got["external"])
    elapsed = 40 * 0.01
    want = (1.0 - math.exp(-20.0 * elapsed)) * tau_ext   # the observer's exact response
    np.testing.assert_allclose(got["external"][-1].effort, want, atol=1e-9)


def test_parameters_refused_with_a_reason(harness):
    dut, got, pub = start(harness)
    for name, value in (("estimation.observer_gain", -1.0),
                        ("estimation.observer_gain", 0.0),
                        ("estimation.threshold.elbow_joint", math.nan),
                        ("estimation.threshold.elbow_joint", -1.0),
                        ("estimation.effort_scale.elbow_joint", 0.0),
                        ("estimation.frame", "no_such_frame"),
                        ("estimation.max_rate_hz", -5.0)):
        result = dut.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful, (name, value)
        assert result.reason, (name, value)
    assert dut.get_parameter("estimation.observer_gain").value == 50.0
    assert dut.get_parameter("estimation.threshold.elbow_joint").value == 15.0  # 10 % of 150
    assert dut.set_parameters([Parameter("estimation.observer_gain", value=80.0)])[0].successful
    # still estimating
    names = dut.snapshot().robot.joint_names
    gravity = reference_dynamics(ROBOT).gravity_torques(Q)
    harness.exchange(pub, held(names, 10.0, gravity), got["external"])
    assert dut.snapshot().settings.estimation.gain == 80.0
    # off at runtime: ~/joint_torques go on, nothing is estimated; on again: estimates again
    assert dut.set_parameters([Parameter("estimation.enabled", value=False)])[0].successful
    count = len(got["external"])
    harness.exchange(pub, held(names, 10.01, gravity), got["torques"])
    harness.spin_until(lambda: False, 0.05)
    assert len(got["external"]) == count and dut._live.estimation is None
    assert dut.set_parameters([Parameter("estimation.enabled", value=True)])[0].successful
    harness.exchange(pub, held(names, 10.02, gravity), got["external"])


def test_disabled_publishes_no_estimation(harness):
    dut = harness.start(params=overrides(ROBOT))
    ns = dut.get_fully_qualified_name()
    torques = harness.collect(JointState, f"{ns}/joint_torques")
    external = harness.collect(JointState, f"{ns}/external_torques")
    pub = harness.joint_states()
    names = dut.snapshot().robot.joint_names
    for k in range(3):
        harness.exchange(pub, held(names, 5.0 + 0.01 * k, np.zeros(6)), torques)
    harness.spin_until(lambda: False, 0.1)
    assert external == [] and dut._live.estimation is None


def test_effort_from_the_bytes_equals_rclpy():
    rng = np.random.default_rng(3)
    for names, frame, effort in ((["a", "bb", "ccc"], "", [1.0, 2.0, 3.0]),
                                 (["j1"], "base_link_x", []),
                                 (["x" * 7, "y"], "f", [float("nan"), -1.5]),
                                 (["m", "n", "o", "p"], "abc", rng.normal(size=2).tolist())):
        msg = JointState(name=names, position=rng.normal(size=len(names)).tolist(),
                         velocity=[] if len(names) == 1 else rng.normal(size=len(names)).tolist(),
                         effort=effort)
        msg.header.frame_id = frame
        data = serialize_message(msg)
        np.testing.assert_array_equal(message_effort(data), np.asarray(effort, dtype=float))
        np.testing.assert_array_equal(message_effort(msg), np.asarray(effort, dtype=float))


def test_estimation_same_with_the_c_kernel_and_the_python_fallback():
    """The estimation reads q, q̇ from LiveIO (kernel buffers or the reader's arrays) and the
    effort from the bytes: both readers give the same τ_ext, wrench and detection."""
    from armdyn_ros.core.settings import ModelSnapshot, settings_from_parameters
    from armdyn_ros.node.estimation import EstimationPath, EstimationPublishers
    from armdyn_ros.wire.live_io import KERNEL, LiveIO
    from node_helpers import yaml_parameters
    import pytest
    if KERNEL is None:
        pytest.skip("the C kernel is not built")
    dyn = reference_dynamics(ROBOT)
    values = {n: p.value for n, p in yaml_parameters(ROBOT).items()}
    values["estimation.enabled"] = True
    values["estimation.max_rate_hz"] = 0.0
    snapshot = ModelSnapshot(dyn.robot, settings_from_parameters(values, dyn.robot), 1)

    class Sink:
        def __init__(self):
            self.messages = []

        def publish(self, msg):
            self.messages.append(msg)

    class Stats:
        def skip(self, reason, detail):
            raise AssertionError(reason)
    runs = []
    order = [2, 0, 1, 5, 3, 4]
    names = [dyn.robot.joint_names[i] for i in order] + ["gripper"]
    rng = np.random.default_rng(5)
    messages = []
    for k in range(200):
        q = Q + 0.1 * np.sin(0.05 * k + np.arange(6))
        qd = 0.5 * np.cos(0.05 * k + np.arange(6))
        effort = dyn.gravity_torques(q) + rng.normal(0, 2.0, 6)
        msg = joint_state(names, list(q[order]) + [0.0], list(qd[order]) + [0.0], 20.0 + 0.002 * k)
        msg.effort = list(effort[order]) + [math.nan]       # a NaN on a non-model joint is ignored
        messages.append(serialize_message(msg))
    for kernel in (KERNEL, None):
        sinks = [Sink(), Sink(), Sink()]
        path = EstimationPath(snapshot, EstimationPublishers(*sinks, Stats()))
        io = LiveIO(dyn.robot, kernel=kernel)
        for data in messages:
            stamp = io.fast_read(data)   # the node's two calls
            sec, nanosec, t = stamp if stamp is not None else io.read_python(data)
            path.update(data, io, sec, nanosec, t)
        torques = deserialize_message(sinks[0].messages[-1], JointState)
        wrench = deserialize_message(sinks[1].messages[-1], WrenchStamped).wrench
        runs.append(([len(s.messages) for s in sinks], list(torques.effort),
                     [wrench.force.x, wrench.force.y, wrench.force.z, wrench.torque.x,
                      wrench.torque.y, wrench.torque.z], sinks[2].messages[-1].detected))
    assert runs[0] == runs[1]     # (the templates' CDR padding bytes are not compared)
    assert runs[0][0][0] == 200 and np.abs(runs[0][1]).max() > 0.1
