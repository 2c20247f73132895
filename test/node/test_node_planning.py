"""~/retime and ~/linearize of a real armdyn_node: answers re-checked through the node's own
~/inverse_dynamics and ~/forward_simulate, finite differences, and every kind of bad request."""

from __future__ import annotations

import numpy as np
import pytest
from armdyn_interfaces.srv import ForwardSimulate, InverseDynamics, Linearize, Retime
from builtin_interfaces.msg import Duration
from rclpy.parameter import Parameter
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from armdyn_ros.core import Payload
from node_helpers import ROBOTS, joint_state, overrides, reference_dynamics
from planning_models import assert_close, central, pendulum_urdf

PANDA_PATH = np.array([[0.0, -0.5, 0.0, -2.0, 0.0, 1.5, 0.8],
                       [0.8, 0.3, 0.2, -1.2, 0.3, 1.8, 0.8],
                       [1.5, 0.0, 0.0, -1.8, 0.0, 2.2, 0.8],
                       [0.5, 0.6, -0.4, -1.0, 0.5, 1.2, 0.0],
                       [-0.3, 0.2, 0.3, -1.6, -0.4, 1.9, 1.2]])
PAYLOAD = dict(payload__mass=3.0, payload__com=[0.0, 0.0, 0.05])


def path_msg(names, points) -> JointTrajectory:
    traj = JointTrajectory(joint_names=list(names))
    traj.points = [JointTrajectoryPoint(positions=[float(x) for x in q],
                                        time_from_start=Duration(sec=i)) for i, q in enumerate(points)]
    return traj


def field(traj: JointTrajectory, name: str) -> np.ndarray:
    return np.array([list(getattr(p, name)) for p in traj.points])


def times(traj: JointTrajectory) -> np.ndarray:
    return np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in traj.points])


def test_panda_heavy_payload_retimed_and_confirmed_by_inverse_dynamics(harness):
    dut = harness.start(params=overrides("panda", **PAYLOAD))
    node = dut.get_fully_qualified_name()
    ref = reference_dynamics("panda", payload__mass=3.0, payload__com=[0.0, 0.0, 0.05])
    robot = ref.robot
    # the path's joints in a shuffled order with an extra joint
    names = list(reversed(robot.joint_names)) + ["panda_finger_joint1"]
    points = np.column_stack([PANDA_PATH[:, ::-1], np.full(len(PANDA_PATH), 0.02)])
    request = Retime.Request(path=path_msg(names, points), effort_scaling=0.9, sample_rate=200.0)
    response = harness.call(Retime, f"{node}/retime", request)
    assert response.success, response.message
    assert "panda_finger_joint1" in response.message
    traj = response.trajectory
    assert list(traj.joint_names) == robot.joint_names
    t = times(traj)
    assert t[0] == 0.0
    assert t[-1] == pytest.approx(response.duration.sec + 1e-9 * response.duration.nanosec, abs=1e-9)
    np.testing.assert_allclose(np.diff(t)[:-1], 1 / 200.0, atol=2e-9)
    q, qd, qdd = field(traj, "positions"), field(traj, "velocities"), field(traj, "accelerations")
    np.testing.assert_allclose(q[0], PANDA_PATH[0], atol=1e-12)
    np.testing.assert_allclose(q[-1], PANDA_PATH[-1], atol=1e-9)
    # every sample through the node's ~/inverse_dynamics (the predicted efforts are its answer)
    check = harness.call(InverseDynamics, f"{node}/inverse_dynamics",
                         InverseDynamics.Request(trajectory=traj))
    assert check.success, check.message
    assert check.within_limits and check.first_violation_index == -1
    tau = field(check.torques, "effort")
    np.testing.assert_allclose(tau, field(traj, "effort"), rtol=1e-9, atol=1e-9)
    assert (np.abs(tau) <= 0.9 * robot.effort_limits + 1e-9).all()
    assert (np.abs(qd) <= robot.velocity_limits + 1e-9).all()
    # and by the independent core reference (friction and payload from the YAML and overrides)
    np.testing.assert_allclose(ref.inverse_dynamics_batch(q, qd, qdd), tau, rtol=1e-9, atol=1e-9)
    ratio = np.array(response.peak_effort_ratio)
    np.testing.assert_allclose(ratio, np.abs(tau).max(axis=0) / (0.9 * robot.effort_limits), rtol=1e-9)
    assert ratio.max() <= 1.0 and ratio.max() > 0.95
    assert response.limiting_joint == robot.joint_names[int(np.argmax(ratio))]
    # without the payload the same path is faster
    light = harness.call(Retime, f"{node}/retime", Retime.Request(
        path=path_msg(names, points), effort_scaling=0.9, include_payload=False))
    assert light.success, light.message
    assert times(light.trajectory)[-1] < t[-1]


def test_gravity_alone_too_heavy_is_refused_naming_pose_and_joint(harness):
    dut = harness.start(params=[Parameter("robot_description", value=pendulum_urdf(effort=4.0))])
    node = dut.get_fully_qualified_name()
    response = harness.call(Retime, f"{node}/retime",
                            Retime.Request(path=path_msg(["swing"], [[1.5], [0.0], [-1.5]])))
    assert not response.success
    assert "path.points[1]" in response.message and "swing" in response.message
    good = harness.call(Retime, f"{node}/retime", Retime.Request(path=path_msg(["swing"], [[1.3], [1.5]])))
    assert good.success, good.message


@pytest.mark.parametrize("change,field_name", [
    (dict(effort_scaling=0.0), "effort_scaling"), (dict(velocity_scaling=2.0), "velocity_scaling"),
    (dict(sample_rate=0.0), "sample_rate"), (dict(acceleration_limits=[1.0, 2.0]), "acceleration_limits"),
    (dict(path=path_msg(["panda_joint1"], [[0.0], [1.0]])), "path.joint_names"),
    (dict(path=path_msg([f"panda_joint{i}" for i in range(1, 8)], [[0.0] * 7])), "path.points"),
    (dict(path=path_msg([f"panda_joint{i}" for i in range(1, 8)], [[0.0] * 7, [np.nan] * 7])),
     "path.points[1]"),
    (dict(path=path_msg([f"panda_joint{i}" for i in range(1, 8)], [[0.0] * 7, [0.0] * 6])),
     "path.points[1]")])
def test_bad_retime_requests_name_the_field(harness, change, field_name):
    dut = harness.start("panda")
    node = dut.get_fully_qualified_name()
    request = Retime.Request(path=path_msg([f"panda_joint{i}" for i in range(1, 8)], PANDA_PATH[:2]))
    for key, value in change.items():
        setattr(request, key, value)
    response = harness.call(Retime, f"{node}/retime", request)
    assert not response.success
    assert field_name in response.message, response.message
    again = harness.call(Retime, f"{node}/retime", Retime.Request(
        path=path_msg([f"panda_joint{i}" for i in range(1, 8)], PANDA_PATH[:2])))
    assert again.success, again.message


@pytest.mark.parametrize("robot_name", ROBOTS)
def test_linearize_matches_finite_differences_on_the_bundled_robots(harness, robot_name, rng):
    dut = harness.start(params=overrides(robot_name, **PAYLOAD) if robot_name == "panda"
                        else overrides(robot_name))
    node = dut.get_fully_qualified_name()
    ref = (reference_dynamics("panda", payload__mass=3.0, payload__com=[0.0, 0.0, 0.05])
           if robot_name == "panda" else reference_dynamics(robot_name))
    robot = ref.robot
    n = robot.n
    lo = np.where(np.isfinite(robot.lower_limits), robot.lower_limits, -np.pi)
    hi = np.where(np.isfinite(robot.upper_limits), robot.upper_limits, np.pi)
    q = rng.uniform(lo, hi) * 0.8
    qd = rng.choice([-1.0, 1.0], n) * rng.uniform(0.2, 1.0, n)
    tau = rng.uniform(-3.0, 3.0, n)
    order = rng.permutation(n)
    state = joint_state([robot.joint_names[i] for i in order], q[order], qd[order])
    state.effort = [float(x) for x in tau[order]]
    response = harness.call(Linearize, f"{node}/linearize", Linearize.Request(state=state))
    assert response.success, response.message
    assert list(response.joint_names) == robot.joint_names
    a = np.array(response.a_continuous).reshape(2 * n, 2 * n)
    b = np.array(response.b_continuous).reshape(2 * n, n)

    def accel(x):
        return ref.forward_dynamics(x[:n], x[n:], tau, include_friction=True)

    x0 = np.concatenate([q, qd])
    assert_close(a[n:], central(accel, x0, 1e-4))
    assert_close(b[n:], central(lambda u: ref.forward_dynamics(q, qd, u, include_friction=True),
                                tau, 1e-2))
    qdd = accel(x0)
    inverse = central(lambda x: ref.inverse_dynamics(x[:n], x[n:], qdd), x0, 1e-4)
    assert_close(np.array(response.dtau_dq).reshape(n, n), inverse[:, :n])
    assert_close(np.array(response.dtau_dqd).reshape(n, n), inverse[:, n:])
    assert list(response.joints_at_zero_velocity) == []


def test_discrete_matrices_match_forward_simulate(harness, rng):
    """a_discrete, b_discrete = central differences of one ~/forward_simulate step
    (semi_implicit_euler, the node's own simulator) in the initial state and the effort."""
    dut = harness.start("ur5e")
    node = dut.get_fully_qualified_name()
    ref = reference_dynamics("ur5e")
    names = ref.robot.joint_names
    n = len(names)
    q = np.array([0.3, -1.2, 1.1, -0.5, 0.8, 0.2])
    qd = np.array([0.4, -0.3, 0.5, 0.6, -0.7, 0.3])
    tau = np.array([2.0, -5.0, 3.0, 0.5, -0.4, 0.2])
    h = 0.002
    state = joint_state(names, q, qd)
    state.effort = [float(x) for x in tau]
    lin = harness.call(Linearize, f"{node}/linearize", Linearize.Request(state=state, time_step=h))
    assert lin.success, lin.message

    def step(x, u):
        req = ForwardSimulate.Request(initial_state=joint_state(names, x[:n], x[n:]),
                                      duration=Duration(nanosec=int(h * 1e9)), time_step=h,
                                      integrator="semi_implicit_euler")
        req.effort_input.joint_names = list(names)
        req.effort_input.points = [JointTrajectoryPoint(effort=[float(v) for v in u])]
        resp = harness.call(ForwardSimulate, f"{node}/forward_simulate", req)
        assert resp.success, resp.message
        last = resp.trajectory.points[-1]
        assert abs(last.time_from_start.nanosec * 1e-9 - h) < 1e-12
        return np.concatenate([last.positions, last.velocities])

    x0 = np.concatenate([q, qd])
    eps = 1e-5
    fd_a = np.column_stack([(step(x0 + eps * e, tau) - step(x0 - eps * e, tau)) / (2 * eps)
                            for e in np.eye(2 * n)])
    assert_close(np.array(lin.a_discrete).reshape(2 * n, 2 * n), fd_a)
    fd_b = np.column_stack([(step(x0, tau + 1e-3 * e) - step(x0, tau - 1e-3 * e)) / 2e-3
                            for e in np.eye(n)])
    assert_close(np.array(lin.b_discrete).reshape(2 * n, n), fd_b)


@pytest.mark.parametrize("change,field_name", [
    (dict(position=[0.0]), "state.position"), (dict(velocity=[1.0]), "state.velocity"),
    (dict(effort=[1.0, 2.0]), "state.effort"), (dict(effort=[np.nan] * 6), "state.effort"),
    (dict(name=["a", "b", "c", "d", "e", "f"]), "state.name")])
def test_bad_linearize_requests_name_the_field(harness, change, field_name):
    dut = harness.start("ur5e")
    node = dut.get_fully_qualified_name()
    names = reference_dynamics("ur5e").robot.joint_names
    state = joint_state(names, np.zeros(6), np.zeros(6))
    for key, value in change.items():
        setattr(state, key, value)
    response = harness.call(Linearize, f"{node}/linearize", Linearize.Request(state=state))
    assert not response.success
    assert field_name in response.message, response.message
    negative = harness.call(Linearize, f"{node}/linearize", Linearize.Request(
        state=joint_state(names, np.zeros(6), np.zeros(6)), time_step=-1.0))
    assert not negative.success and "time_step" in negative.message
    good = harness.call(Linearize, f"{node}/linearize",
                        Linearize.Request(state=joint_state(names, np.zeros(6), np.zeros(6))))
    assert good.success, good.message
    assert list(good.joints_at_zero_velocity) == list(names)   # at rest: every joint listed
