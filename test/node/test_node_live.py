"""Live outputs of armdyn_node against the core computed independently in the test.

Real nodes over the real RMW, in-process: a test publisher of JointState, the
node under test built with parameter_overrides from config/<robot>.yaml and
.urdf, and the reference Dynamics + AccelerationEstimator built here.
"""

from __future__ import annotations

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import Marker

from armdyn_ros.core import AccelerationEstimator, ExternalWrench
from armdyn_ros.node.markers import ARROW_LENGTH, SEMI_AXIS_LENGTH
from node_helpers import (ROBOTS, diagnostic_values, joint_state, overrides, reference_dynamics,
                          seconds, with_stamp, yaml_parameters)

BEST_EFFORT = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)


def random_state(robot, rng):
    lower = np.where(np.isfinite(robot.lower_limits), robot.lower_limits, -np.pi)
    upper = np.where(np.isfinite(robot.upper_limits), robot.upper_limits, np.pi)
    q = rng.uniform(np.maximum(lower, -3.0), np.minimum(upper, 3.0))
    v = rng.uniform(-1.0, 1.0, robot.n)
    return q, v


def shuffled(names, q, v, rng, extra=()):
    """Names/values in a random order, with extra joints (value 0.5) mixed in."""
    all_names = list(names) + list(extra)
    q_all = np.concatenate([q, np.full(len(extra), 0.5)])
    v_all = np.concatenate([v, np.full(len(extra), 0.5)])
    order = rng.permutation(len(all_names))
    return [all_names[i] for i in order], q_all[order], v_all[order]


def quaternion_matrix(q) -> np.ndarray:
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def check_ellipsoid_marker(marker: Marker, eigenvalues, axes):
    rot = quaternion_matrix(marker.pose.orientation)
    assert np.linalg.det(rot) == pytest.approx(1.0, abs=1e-9)
    for k in range(3):   # each column is ± the eigenvector
        assert abs(abs(rot[:, k] @ axes[:, k]) - 1.0) < 1e-9
    roots = np.sqrt(np.maximum(eigenvalues, 0.0))
    expected = np.maximum(2 * SEMI_AXIS_LENGTH * roots / roots.max(), 0.004)
    scale = np.array([marker.scale.x, marker.scale.y, marker.scale.z])
    np.testing.assert_allclose(scale, expected, rtol=1e-9)
    assert scale.max() == pytest.approx(2 * SEMI_AXIS_LENGTH)


@pytest.mark.parametrize("robot", ROBOTS)
def test_outputs_match_core(harness, rng, robot):
    """τ, G, base wrench, manipulability and markers for shuffled names and supersets."""
    dut = harness.start(params=overrides(robot, qos__joint_states="reliable",
                                         manipulability__max_rate_hz=0.0))
    out = harness.outputs(dut, "joint_torques", "gravity_torques", "base_wrench",
                          "manipulability", "manipulability_markers")
    torques, gravity, wrenches = out["joint_torques"], out["gravity_torques"], out["base_wrench"]
    manip, markers = out["manipulability"], out["manipulability_markers"]
    pub = harness.joint_states()

    ref = reference_dynamics(robot)
    model = ref.robot
    cutoff = yaml_parameters(robot)["acceleration.filter_cutoff_hz"].value
    estimator = AccelerationEstimator(model.n, cutoff)
    q, v = random_state(model, rng)
    for i in range(12):
        t = 100.0 + 0.004 * i
        q = q + 0.004 * v
        v = v + rng.normal(0.0, 0.05, model.n)
        extra = ("gripper_finger_joint", "conveyor") if i % 3 == 1 else ()
        names, q_msg, v_msg = shuffled(model.joint_names, q, v, rng, extra)
        out = harness.exchange(pub, joint_state(names, q_msg, v_msg, t), torques)
        qdd = estimator.update(v, t).copy()
        assert out.name == model.joint_names
        assert out.header.frame_id == model.base_frame
        np.testing.assert_allclose(out.position, q, atol=1e-12)
        np.testing.assert_allclose(out.velocity, v, atol=1e-12)
        np.testing.assert_allclose(out.effort, ref.inverse_dynamics(q, v, qdd), rtol=1e-9, atol=1e-9)
        assert harness.spin_until(lambda: all(with_stamp(lst, t) for lst in
                                              (gravity, wrenches, manip))
                                  and with_stamp_markers(markers, t))
        g = with_stamp(gravity, t)
        assert g.name == model.joint_names
        np.testing.assert_allclose(g.effort, ref.gravity_torques(q), rtol=1e-9, atol=1e-9)
        w = with_stamp(wrenches, t)
        assert w.header.frame_id == model.base_frame
        got = [w.wrench.force.x, w.wrench.force.y, w.wrench.force.z,
               w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z]
        np.testing.assert_allclose(got, ref.base_wrench(q, v, qdd), rtol=1e-9, atol=1e-9)
        m = with_stamp(manip, t)
        expected = ref.manipulability(q)
        assert m.header.frame_id == model.base_frame and m.tip_frame == model.tip_frame
        np.testing.assert_allclose([m.tip_position.x, m.tip_position.y, m.tip_position.z],
                                   expected.tip_position, atol=1e-12)
        assert m.kinematic_index == pytest.approx(expected.kinematic_index, rel=1e-9, abs=1e-15)
        assert m.dynamic_index == pytest.approx(expected.dynamic_index, rel=1e-9, abs=1e-15)
        assert m.near_singular == expected.near_singular
        for msg_ell, ell in ((m.velocity, expected.velocity), (m.acceleration, expected.acceleration),
                             (m.inertia, expected.inertia)):
            np.testing.assert_allclose(msg_ell.eigenvalues, ell.eigenvalues, rtol=1e-8,
                                       atol=1e-12 * max(1.0, ell.eigenvalues.max()))
            axes = np.array([[a.x, a.y, a.z] for a in msg_ell.axes]).T
            for k in range(3):
                assert abs(abs(axes[:, k] @ ell.axes[:, k]) - 1.0) < 1e-6
        arr = with_stamp_markers(markers, t)
        assert [mk.ns for mk in arr.markers] == ["velocity", "acceleration", "inertia",
                                                 "hardest_direction"]
        assert all(mk.header.frame_id == model.base_frame for mk in arr.markers)
        for mk, ell in zip(arr.markers[:3], (expected.velocity, expected.acceleration,
                                             expected.inertia)):
            assert mk.type == Marker.SPHERE
            np.testing.assert_allclose([mk.pose.position.x, mk.pose.position.y, mk.pose.position.z],
                                       expected.tip_position, atol=1e-12)
            check_ellipsoid_marker(mk, ell.eigenvalues, ell.axes)
        arrow = arr.markers[3]
        assert arrow.type == Marker.ARROW
        start, end = (np.array([p.x, p.y, p.z]) for p in arrow.points)
        np.testing.assert_allclose(start, expected.tip_position, atol=1e-12)
        direction = (end - start) / ARROW_LENGTH
        assert abs(abs(direction @ expected.hardest_direction) - 1.0) < 1e-6


def with_stamp_markers(received, t):
    for arr in received:
        if arr.markers and abs(seconds(arr.markers[0].header.stamp) - t) < 1e-9:
            return arr
    return None


def test_rejected_messages_are_counted_and_logged_once(harness, rng, capfd):
    """Each reason: nothing published, counted in /diagnostics, logged once, never per message."""
    robot = "ur5e"
    dut = harness.start(params=overrides(robot, qos__joint_states="reliable",
                                         manipulability__max_rate_hz=0.0,
                                         diagnostics__rate_hz=20.0))
    outputs = harness.outputs(dut, "joint_torques", "gravity_torques", "base_wrench",
                              "manipulability")
    diagnostics = harness.collect(DiagnosticArray, "/diagnostics")
    pub = harness.joint_states()
    ref = reference_dynamics(robot)
    names = ref.robot.joint_names
    q, v = random_state(ref.robot, rng)

    def bad(kind):
        nq, nv = list(q), list(v)
        msg_names = list(names)
        if kind == "missing":
            msg_names, nq, nv = msg_names[1:], nq[1:], nv[1:]
        elif kind == "duplicate":
            msg_names[2] = msg_names[1]
        elif kind == "short_position":
            nq = nq[:-1]
        elif kind == "long_velocity":
            nv = nv + [0.0]
        elif kind == "nan_position":
            nq[3] = float("nan")
        elif kind == "inf_velocity":
            nv[0] = float("inf")
        return msg_names, nq, nv

    kinds = ["missing", "duplicate", "short_position", "long_velocity", "nan_position",
             "inf_velocity"] + ["nan_position"] * 10
    t = 50.0
    bad_stamps = []
    for kind in kinds:
        msg_names, nq, nv = bad(kind)
        msg = joint_state([], [], [], t)
        msg.name, msg.position, msg.velocity = msg_names, nq, nv
        pub.publish(msg)
        bad_stamps.append(t)
        t += 0.01
    # a NaN in a joint the model does not have is ignored with the joint
    ok = joint_state(list(names) + ["extra"], list(q) + [float("nan")], list(v) + [float("nan")], t)
    out = harness.exchange(pub, ok, outputs["joint_torques"])
    np.testing.assert_allclose(out.position, q, atol=1e-12)
    # empty velocity = zero velocity (and the estimator sees zeros)
    t_empty = t + 0.01
    out = harness.exchange(pub, joint_state(names, q, None, t_empty), outputs["joint_torques"])
    np.testing.assert_allclose(out.velocity, np.zeros(len(names)))
    estimator = AccelerationEstimator(len(names), 20.0)
    estimator.update(v, t)
    qdd = estimator.update(np.zeros(len(names)), t_empty)
    np.testing.assert_allclose(out.effort, ref.inverse_dynamics(q, np.zeros(len(names)), qdd),
                               rtol=1e-9, atol=1e-9)
    # torques over the URDF effort limits are counted per joint (viscous 3 N m s/rad × 50 rad/s
    # + Coulomb 4 N m > 150 N m on the three large joints; the wrist joints' 28 N m too)
    fast = harness.exchange(pub, joint_state(names, q, np.full(6, 50.0), t_empty + 1.0),
                            outputs["joint_torques"])
    over = np.abs(fast.effort) > ref.robot.effort_limits
    assert over.all()
    assert all(np.isfinite(m.effort).all() for m in outputs["joint_torques"])
    for received in outputs.values():
        for t_bad in bad_stamps:
            assert with_stamp(received, t_bad) is None

    def counted():
        values = diagnostic_values(diagnostics, dut)
        return values is not None and values.get("accepted") == "3"
    assert harness.spin_until(counted, 5.0)
    values = diagnostic_values(diagnostics, dut)
    assert values["rejected.non_finite"] == "12"
    # a message naming some joints only is merged, not rejected: its outputs wait for the
    # joint it lacks (never seen at that point)
    assert values["rejected.missing_joint"] == "1"   # a joint named twice
    assert values["withheld"] == "1"
    assert values["rejected.length_mismatch"] == "2"
    assert values["rejected"] == "15"
    assert values["__level__"] == 1  # WARN
    assert values["effort_limit_exceedances"] == "1"
    assert all(values[f"effort_limit_exceedances.{j}"] == "1" for j in names)
    log = capfd.readouterr().err
    assert log.count("rejected a message (non_finite") == 1
    assert log.count("rejected a message (missing_joint") == 1
    assert log.count("rejected a message (length_mismatch") == 1


def test_default_qos_receives_reliable_and_best_effort(harness):
    robot = "two_link_planar"
    dut = harness.start(params=overrides(robot, acceleration__mode="zero"))
    assert dut.params.value("qos.joint_states") == "best_effort"
    torques = harness.outputs(dut, "joint_torques")["joint_torques"]
    reliable = harness.joint_states()
    best_effort = harness.publisher(JointState, f"{harness.namespace}/joint_states", BEST_EFFORT)
    names = ["joint1", "joint2"]
    for k, pub in enumerate((reliable, best_effort)):
        t = 10.0 + k
        for attempt in range(20):   # best effort may drop; a new stamp per try
            stamp_t = t + 0.001 * attempt
            pub.publish(joint_state(names, [0.1, 0.2], [0.0, 0.0], stamp_t))
            if harness.spin_until(lambda: with_stamp(torques, stamp_t) is not None, 0.5):
                break
        else:
            pytest.fail(f"nothing received from publisher {k}")


def test_external_wrench_enters_as_minus_jt_w(harness, rng):
    """A wrench at the tip (tip axes) changes τ by −Jᵀw, J the tip Jacobian in tip axes."""
    robot = "ur5e"
    dut = harness.start(params=overrides(robot, acceleration__mode="zero",
                                         diagnostics__rate_hz=20.0))
    out = harness.outputs(dut, "joint_torques", "base_wrench")
    torques, wrench_out = out["joint_torques"], out["base_wrench"]
    diagnostics = harness.collect(DiagnosticArray, "/diagnostics")
    pub = harness.joint_states()
    wrench_pub = harness.publisher(WrenchStamped, f"{harness.namespace}/armdyn/external_wrench")
    ref = reference_dynamics(robot)
    names = ref.robot.joint_names
    q, v = random_state(ref.robot, rng)
    base = ref.inverse_dynamics(q, v)
    jac = ref.jacobian(q)
    _, rot = ref.frame_pose(q)
    local = np.zeros_like(jac)
    local[:3], local[3:] = rot.T @ jac[:3], rot.T @ jac[3:]
    clock = [20.0]

    def torques_become(expected):
        def check():
            clock[0] += 0.01
            t = clock[0]
            out = harness.exchange(pub, joint_state(names, q, v, t), torques)
            return np.allclose(out.effort, expected, rtol=1e-9, atol=1e-9)
        deadline = 50
        return any(check() for _ in range(deadline))

    assert torques_become(base)
    w = rng.normal(0.0, 20.0, 6)
    msg = WrenchStamped()
    msg.header.frame_id = "tool0"
    msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = w[:3]
    msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z = w[3:]
    wrench_pub.publish(msg)
    assert torques_become(base - local.T @ w)
    assert harness.spin_until(lambda: with_stamp(wrench_out, clock[0]) is not None)
    out = with_stamp(wrench_out, clock[0])
    got = [out.wrench.force.x, out.wrench.force.y, out.wrench.force.z,
           out.wrench.torque.x, out.wrench.torque.y, out.wrench.torque.z]
    np.testing.assert_allclose(got, ref.base_wrench(q, v, None, [ExternalWrench("tool0", tuple(w))]),
                               rtol=1e-9, atol=1e-9)
    # an unknown frame is rejected (counted) and the previous wrench stays
    bad = WrenchStamped()
    bad.header.frame_id = "no_such_link"
    bad.wrench.force.z = 100.0
    wrench_pub.publish(bad)

    def counted():
        values = diagnostic_values(diagnostics, dut)
        return values is not None and values.get("rejected.external_wrench") == "1"
    assert harness.spin_until(counted, 5.0)
    assert torques_become(base - local.T @ w)
    # an empty frame_id is the tip frame; zeros clear the wrench
    msg.header.frame_id = ""
    wrench_pub.publish(msg)
    assert torques_become(base - local.T @ w)
    wrench_pub.publish(WrenchStamped())
    assert torques_become(base)


def test_manipulability_is_rate_limited_by_input_stamps(harness):
    robot = "panda"
    dut = harness.start(params=overrides(robot, qos__joint_states="reliable",
                                         manipulability__max_rate_hz=10.0))
    out = harness.outputs(dut, "joint_torques", "manipulability", "manipulability_markers")
    torques, manip, markers = (out[k] for k in ("joint_torques", "manipulability",
                                                "manipulability_markers"))
    pub = harness.joint_states()
    names = [f"panda_joint{i}" for i in range(1, 8)]
    q = [0.0, -0.5, 0.0, -2.0, 0.0, 1.5, 0.8]
    stamps = [30.0 + 0.01 * i for i in range(51)]
    for t in stamps:
        harness.exchange(pub, joint_state(names, q, [0.0] * 7, t), torques)
    assert len(torques) == 51
    assert harness.spin_until(lambda: len(manip) >= 6 and len(markers) >= 6, 2.0)
    got = [seconds(m.header.stamp) for m in manip]
    np.testing.assert_allclose(got, [30.0 + 0.1 * k for k in range(6)], atol=1e-6)
    assert not harness.spin_until(lambda: len(manip) > 6 or len(markers) > 6, 0.3)
    assert len(markers) == 6


def test_incompatible_qos_is_logged(harness, capfd):
    """A best-effort robot_description publisher cannot reach the reliable, latched subscription."""
    params = overrides("two_link_planar", with_description=False, urdf_path=None)
    harness.start(params=params)
    harness.node.create_publisher(String, f"{harness.namespace}/robot_description", BEST_EFFORT)
    log = []

    def logged():
        log.append(capfd.readouterr().err)
        return "robot_description: a publisher has incompatible QoS" in "".join(log)
    assert harness.spin_until(logged, 10.0), "".join(log)
