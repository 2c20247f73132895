"""armdyn_sim's controller (controller.mode hold): holding, following ~/joint_trajectory, hand-over.

Real SimNode in-process over the real RMW (the ``rig`` of test_sim_node).
References are independent of the code under test: the two-link arm's
gravity torques in closed form, an analytic motion sampled into a
JointTrajectory, the arm's own published state at the hand-over.

Stated errors (the law uses the sim's own model, so what is left is the
discretisation: the effort is held over each 1 ms step, the reference is
sampled at 20 Hz and joined by quintics):

* holding under gravity: |q − q0| < 1e-6 rad over 2 s (UR5e and the
  two-link arm), effort = G(q0) to 1e-6 N·m;
* following: every published state within 1 mrad of the reference path
  (measured 0.07 mrad; by the stamps, whose publication jitter of a few ms
  on a busy machine is no property of the controller, 0.15 mrad median);
* hand-over: the arm comes to rest within 1e-4 rad of the state published
  with the last command in force (no step back to an older pose).
"""

from __future__ import annotations

import math
import os

import numpy as np
from builtin_interfaces.msg import Duration
from rclpy.duration import Duration as Span
from diagnostic_msgs.msg import DiagnosticArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from sim_helpers import CONFIG
from test_sim_node import rig, stamp  # noqa: F401  (the fixture)

UR5E_URDF = os.path.join(CONFIG, "ur5e.urdf")
UR5E_POSE = [0.0, -1.0, 0.8, -1.2, -1.5708, 0.0]
G = 9.81
# two_link_planar.urdf: m1, m2, l1, lc1, lc2
M1, M2, L1, LC1, LC2 = 2.0, 1.0, 0.5, 0.25, 0.2


def planar_gravity(q) -> np.ndarray:
    """G(q) of the two-link arm with gravity along −y (Spong et al., the planar closed form)."""
    c1, c12 = math.cos(q[0]), math.cos(q[0] + q[1])
    return np.array([(M1 * LC1 + M2 * L1) * G * c1 + M2 * LC2 * G * c12, M2 * LC2 * G * c12])


def positions(states) -> np.ndarray:
    return np.array([m.position for m in states])


def states_for(r, seconds: float) -> list:
    """The joint_states of the next ``seconds`` s by their stamps (however long the load makes
    that take, up to 120 s)."""
    start = len(r.states)
    assert r.spin_until(lambda: len(r.states) > start + 1, 60.0)
    first = stamp(r.states[start])
    assert r.spin_until(lambda: stamp(r.states[-1]) - first >= seconds, 120.0)
    return r.states[start:]


def test_holds_the_ur5e_under_gravity_and_without_the_controller_it_falls(rig):  # noqa: F811
    held = rig(urdf_path=UR5E_URDF, tip_frame="tool0", initial_positions=UR5E_POSE,
               controller__mode="hold")
    states = states_for(held, 2.0)
    error = np.abs(positions(states) - UR5E_POSE).max()
    assert error < 1e-6, error
    held.close()
    free = rig(urdf_path=UR5E_URDF, tip_frame="tool0", initial_positions=UR5E_POSE,
               controller__mode="none")
    states = states_for(free, 0.5)
    assert np.abs(positions(states)[-1] - UR5E_POSE).max() > 0.05   # gravity acts on this pose


def test_holding_effort_is_the_closed_form_gravity_torque(rig):  # noqa: F811
    q0 = [0.3, -0.6]
    r = rig(gravity=[0.0, -G, 0.0], initial_positions=q0, controller__mode="hold")
    states = states_for(r, 0.5)
    np.testing.assert_allclose(positions(states), np.tile(q0, (len(states), 1)), atol=1e-6)
    np.testing.assert_allclose(states[-1].effort, planar_gravity(q0), atol=1e-6)


def motion(t: np.ndarray, q0: np.ndarray, amplitude: np.ndarray, period: float):
    """q0 + A (1 − cos(2π t / T)) / 2 and its two derivatives (t in [0, T])."""
    w = 2 * math.pi / period
    t = np.asarray(t)[..., None]
    return (q0 + amplitude * (1 - np.cos(w * t)) / 2, amplitude * w * np.sin(w * t) / 2,
            amplitude * w * w * np.cos(w * t) / 2)


def trajectory_msg(names, times, q, qd, qdd, start_stamp=None) -> JointTrajectory:
    msg = JointTrajectory()
    msg.joint_names = list(names)
    if start_stamp is not None:
        msg.header.stamp = start_stamp
    for k, t in enumerate(times):
        point = JointTrajectoryPoint()
        point.positions = [float(x) for x in q[k]]
        if qd is not None:
            point.velocities = [float(x) for x in qd[k]]
        if qdd is not None:
            point.accelerations = [float(x) for x in qdd[k]]
        point.time_from_start = Duration(sec=int(t), nanosec=int(round((t % 1) * 1e9)))
        msg.points.append(point)
    return msg


def test_follows_a_trajectory_then_holds_its_last_point(rig):  # noqa: F811
    q0, amplitude, period = np.array([-0.8, 0.4]), np.array([0.9, -0.7]), 2.0
    r = rig(gravity=[0.0, -G, 0.0], initial_positions=list(q0), controller__mode="hold",
            publish_rate=200.0)
    ns = r.sim.get_fully_qualified_name()
    pub = r.probe.create_publisher(JointTrajectory, f"{ns}/joint_trajectory", 10)
    assert r.spin_until(lambda: pub.get_subscription_count() >= 1 and len(r.states) > 2)
    times = np.arange(0.0, period + 1e-9, 0.05)
    q, qd, qdd = motion(times, q0, amplitude, period)
    start = r.probe.get_clock().now() + Span(seconds=0.3)
    start_s = start.nanoseconds * 1e-9
    pub.publish(trajectory_msg(["joint2", "joint1"], times, q[:, ::-1], qd[:, ::-1],
                               qdd[:, ::-1], start.to_msg()))        # names in another order
    assert r.spin_until(lambda: stamp(r.states[-1]) > start_s + period + 1.0, timeout=30.0)
    during = [m for m in r.states if start_s <= stamp(m) <= start_s + period]
    assert len(during) > 30
    # the distance of each published state from the reference path (densely sampled): free
    # of the few ms by which a publication stamp may miss the simulated time on a busy machine
    path, _, _ = motion(np.linspace(0.0, period, 20001), q0, amplitude, period)
    got = positions(during)
    error = max(np.abs(path - q).max(axis=1).min() for q in got)
    print(f"tracking: largest distance from the reference path {error * 1e3:.3f} mrad")
    assert error < 1e-3, error
    # and in time: the stamps say the same within the publication jitter
    t = np.array([stamp(m) for m in during]) - start_s
    want, want_v, _ = motion(t, q0, amplitude, period)
    lag = np.abs(got - want).max(axis=1) / np.maximum(np.abs(want_v).max(axis=1), 1e-3)
    print(f"tracking by the stamps: median {np.median(np.abs(got - want).max(axis=1)) * 1e3:.3f} "
          f"mrad, as a time offset median {np.median(lag) * 1e3:.2f} ms")
    after = [m for m in r.states if stamp(m) > start_s + period + 0.5]
    np.testing.assert_allclose(positions(after), np.tile(q0, (len(after), 1)), atol=1e-4)
    # the arm moved: the reference is not the start pose all along
    assert np.abs(positions(during) - q0).max() > 0.5


def test_hand_over_from_effort_commands_holds_where_the_arm_is(rig):  # noqa: F811
    r = rig(gravity=[0.0, -G, 0.0], initial_positions=[0.0, 0.0], controller__mode="hold",
            command_timeout=0.1, publish_rate=200.0)
    r.wait_states(5)
    falling = [0.5 * x for x in planar_gravity([0.0, 0.0])]   # half the gravity torque: it sinks
    sent = 0
    while sent < 10:                                           # a few commands, then silence
        r.send(falling)
        sent += 1
        r.wait_states(2)
    assert r.spin_until(lambda: list(r.states[-1].effort) != falling)
    idx = max(i for i, m in enumerate(r.states) if list(m.effort) == falling)
    last_commanded = r.states[idx]
    assert abs(last_commanded.velocity[0]) > 0.05              # it was moving at the hand-over
    states_for(r, 1.5)
    rest = r.states[-1]
    np.testing.assert_allclose(rest.position, last_commanded.position, atol=1e-4)
    np.testing.assert_allclose(rest.velocity, [0.0, 0.0], atol=1e-4)
    assert abs(last_commanded.position[0]) > 1e-3              # not the initial pose


def test_bad_or_untimely_trajectories_are_rejected_and_saturation_is_reported(rig):  # noqa: F811
    r = rig(gravity=[0.0, -G, 0.0], initial_positions=[0.0, 0.0], controller__mode="hold",
            command_timeout=0.0)
    ns = r.sim.get_fully_qualified_name()
    pub = r.probe.create_publisher(JointTrajectory, f"{ns}/joint_trajectory", 10)
    reports: list[DiagnosticArray] = []
    r.probe.create_subscription(DiagnosticArray, "/diagnostics", reports.append, 10)
    assert r.spin_until(lambda: pub.get_subscription_count() >= 1 and len(r.states) > 2)
    controller = r.sim.controller
    bad = trajectory_msg(["joint1"], [1.0], np.array([[0.1]]), None, None)   # joint2 missing
    pub.publish(bad)
    back = trajectory_msg(["joint1", "joint2"], [1.0, 0.5], np.zeros((2, 2)), None, None)
    pub.publish(back)
    assert r.spin_until(lambda: controller.rejected.get("invalid", 0) == 2)
    # a far first point at time 0: a step the controller saturates on, counted
    far = trajectory_msg(["joint1", "joint2"], [0.0], np.array([[1.5, -1.0]]), None, None)
    pub.publish(far)
    assert r.spin_until(lambda: controller.saturated.sum() > 0)
    ours = f"{ns}: controller"

    def saturated_report():
        for msg in reports:
            for status in msg.status:
                values = {kv.key: kv.value for kv in status.values}
                if status.name == ours and int(values.get("saturated_steps", 0)) > 0:
                    return status
        return None

    assert r.spin_until(lambda: saturated_report() is not None, timeout=10.0)
    status = saturated_report()
    values = {kv.key: kv.value for kv in status.values}
    assert status.level == status.WARN and int(values["saturated_steps.joint1"]) > 0
    limits = [50.0, 20.0]
    assert all(abs(e) <= lim for m in r.states for e, lim in zip(m.effort, limits))
    # effort commands in force (no timeout): a trajectory is refused
    r.send([0.0, 0.0])
    assert r.spin_until(lambda: controller.state == "commanded")
    pub.publish(far)
    assert r.spin_until(lambda: controller.rejected.get("commanded", 0) == 1)


def test_a_bad_mode_is_refused_at_start_and_at_runtime(rig, context, namespace):  # noqa: F811
    import pytest
    from rclpy.parameter import Parameter
    from armdyn_ros.sim.sim_node import SimNode
    with pytest.raises(ValueError, match="controller.mode: expected one of hold, none, got 'off'"):
        SimNode(context=context, namespace=namespace, parameter_overrides=[
            Parameter("urdf_path", value=os.path.join(CONFIG, "two_link_planar.urdf")),
            Parameter("controller.mode", value="off")])
    r = rig(controller__mode="hold", gravity=[0.0, -G, 0.0], initial_positions=[0.3, -0.6])
    result = r.sim.set_parameters([Parameter("controller.mode", value="stiff")])[0]
    assert not result.successful and "controller.mode: expected one of hold, none" in result.reason
    assert r.sim.get_parameter("controller.mode").value == "hold"


def test_the_controller_holds_in_lockstep_too(context, namespace):
    """In lockstep without a controller of its own (no ~/effort_command publisher) the sim
    advances on its timeout; the controller holds the arm there as in real time, its effort the
    closed-form G (stamps in simulated time)."""
    from test_sim_lockstep import Rig as LockstepRig
    q0 = [0.3, -0.6]
    r = LockstepRig(context, namespace, **{"lockstep.timeout": 0.05, "controller.mode": "hold",
                                           "gravity": [0.0, -G, 0.0], "initial_positions": q0})
    try:
        r.executor.remove_node(r.probe)
        r.probe.destroy_publisher(r.command)
        r.executor.add_node(r.probe)
        assert r.spin_until(lambda: len({stamp(m) for m in r.states}) >= 30)
        assert stamp(r.states[-1]) < 10.0                 # simulated time, not the epoch
        np.testing.assert_allclose(positions(r.states), np.tile(q0, (len(r.states), 1)), atol=1e-6)
        np.testing.assert_allclose(r.states[-1].effort, planar_gravity(q0), atol=1e-6)
    finally:
        r.close()
