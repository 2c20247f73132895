"""``~/forward_simulate`` against the core ``Simulator``; every kind of bad request; bounds.

Real nodes over the real RMW, in-process (the ``harness`` fixture): the node
under test built from config/<robot>.yaml + .urdf, the reference core built
here from the same files.  Also the helpers of the other simulation tests.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from armdyn_interfaces.srv import ForwardSimulate
from builtin_interfaces.msg import Duration
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from armdyn_ros.core.simulation.simulator import (INTEGRATORS, EffortSchedule, SimulationRequest,
                                        Simulator)
from node_helpers import joint_state, overrides, reference_dynamics

UR5E_Q = np.array([0.3, -1.2, 1.1, -0.5, 0.8, 0.2])


def duration(seconds: float) -> Duration:
    ns = int(round(seconds * 1e9))
    return Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def effort_input(names, times, efforts) -> JointTrajectory:
    traj = JointTrajectory()
    traj.joint_names = list(names)
    traj.points = [JointTrajectoryPoint(effort=[float(x) for x in e], time_from_start=duration(t))
                   for t, e in zip(times, efforts)]
    return traj


def make_goal(kind, names, q, v=None, inputs: JointTrajectory | None = None, seconds=0.5,
              **fields):
    """A ForwardSimulate.Request / Simulate.Goal (``kind``) with the given fields."""
    goal = kind()
    goal.initial_state = joint_state(names, q, v)
    if inputs is not None:
        goal.effort_input = inputs
    goal.duration = duration(seconds)
    for key, value in fields.items():
        setattr(goal, key, value)
    return goal


def arrays(traj: JointTrajectory) -> dict[str, np.ndarray]:
    """time_from_start (k,) s and each per-joint field (k, n) of a result trajectory."""
    pts = traj.points
    out = {"times": np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec
                              for p in pts])}
    for field in ("positions", "velocities", "accelerations", "effort"):
        out[field] = np.array([list(getattr(p, field)) for p in pts])
    return out


def assert_matches_core(traj: JointTrajectory, result) -> None:
    """The response trajectory equals the core's ``SimulationResult`` (same floats)."""
    got = arrays(traj)
    np.testing.assert_allclose(got["times"], result.times, rtol=0, atol=1e-9)
    for field, ref in (("positions", result.positions), ("velocities", result.velocities),
                       ("accelerations", result.accelerations), ("effort", result.efforts)):
        np.testing.assert_allclose(got[field], ref, rtol=1e-12, atol=1e-12, err_msg=field)


@pytest.fixture
def ur5e(harness):
    dut = harness.start("ur5e")
    return harness, f"{dut.get_fully_qualified_name()}/forward_simulate", reference_dynamics("ur5e")


def test_service_equals_the_core(ur5e, rng):
    """Shuffled superset initial_state, a subset of effort joints (the rest zero), defaults."""
    harness, name, ref = ur5e
    model = ref.robot
    names = list(model.joint_names) + ["gripper_joint"]
    order = rng.permutation(len(names))
    v0 = rng.uniform(-0.5, 0.5, model.n)
    q_msg = np.append(UR5E_Q, 0.7)[order]
    v_msg = np.append(v0, 9.0)[order]
    # efforts for three joints (and one unknown), in a shuffled order
    given = ["wrist_1_joint", "conveyor", "shoulder_lift_joint", "elbow_joint"]
    times = [0.0, 0.1305, 0.31]
    values = rng.uniform(-20.0, 20.0, (3, 4))
    request = make_goal(ForwardSimulate.Request, [names[i] for i in order], q_msg, v_msg,
                        effort_input(given, times, values), seconds=0.4, output_rate=50.0,
                        gravity_compensation=True)
    response = harness.call(ForwardSimulate, name, request)
    assert response.success, response.message
    assert "conveyor" in response.message  # ignored, and said so
    assert list(response.trajectory.joint_names) == list(model.joint_names)
    full = np.zeros((3, model.n))
    for c, joint in enumerate(given):
        if joint in model.joint_names:
            full[:, model.joint_names.index(joint)] = values[:, c]
    expected = Simulator(ref).run(SimulationRequest(
        UR5E_Q, v0, duration=0.4, time_step=0.001, integrator="stick_slip",
        efforts=EffortSchedule(np.array(times), full), include_friction=True,
        gravity_compensation=True, output_rate=50.0))
    assert len(response.trajectory.points) == 21
    assert_matches_core(response.trajectory, expected)
    assert arrays(response.trajectory)["positions"][0].tolist() == UR5E_Q.tolist()


@pytest.mark.parametrize("integrator", ["rk4", "semi_implicit_euler"])
def test_time_step_and_integrator_from_the_parameters(harness, integrator):
    """time_step 0 and integrator "" take simulation.time_step / simulation.integrator."""
    dut = harness.start(params=overrides("two_link_planar", simulation__time_step=0.004,
                                         simulation__integrator=integrator))
    ref = reference_dynamics("two_link_planar")
    names = ref.robot.joint_names
    request = make_goal(ForwardSimulate.Request, names, [0.4, -0.3], [1.0, 0.0],
                        effort_input(names, [0.02], [[3.0, -1.0]]), seconds=0.1,
                        include_friction=False)
    response = harness.call(ForwardSimulate, f"{dut.get_fully_qualified_name()}/forward_simulate",
                            request)
    assert response.success, response.message
    expected = Simulator(ref).run(SimulationRequest(
        np.array([0.4, -0.3]), np.array([1.0, 0.0]), duration=0.1, time_step=0.004,
        integrator=integrator, efforts=EffortSchedule(np.array([0.02]), np.array([[3.0, -1.0]])),
        include_friction=False))
    assert len(response.trajectory.points) == 26  # every step of 4 ms, both ends
    assert_matches_core(response.trajectory, expected)


def bad_requests(names):
    """(description, request, text the message must contain) for each kind of bad request."""
    n = len(names)
    q = UR5E_Q.tolist()
    R = ForwardSimulate.Request
    good = effort_input(names, [0.0], [[1.0] * n])
    return [
        ("missing joint", make_goal(R, names[:-1], q[:-1]), "initial_state.name: missing joint(s) wrist_3_joint"),
        ("position count", make_goal(R, names, q[:-1]), "initial_state.position: expected 6 values, got 5"),
        ("velocity count", make_goal(R, names, q, [0.0] * 4), "initial_state.velocity: expected 6 values"),
        ("NaN position", make_goal(R, names, [math.nan] + q[1:]), "initial_state.position: contains NaN"),
        ("outside limits", make_goal(R, names, q[:2] + [3.5] + q[3:]),
         "initial_state.position: joint 'elbow_joint' at 3.5 is outside its limits"),
        ("time not increasing", make_goal(R, names, q, inputs=effort_input(
            names, [0.0, 0.2, 0.2, 0.3], [[0.0] * n] * 4)),
         "effort_input.points[2].time_from_start: 0.2 s is not after"),
        ("time negative", make_goal(R, names, q, inputs=effort_input(names, [-0.1], [[0.0] * n])),
         "effort_input.points[0].time_from_start: negative"),
        ("effort count", make_goal(R, names, q, inputs=effort_input(
            names, [0.0, 0.1], [[0.0] * n, [0.0] * (n - 1)])),
         "effort_input.points[1].effort: expected 6 values"),
        ("effort NaN", make_goal(R, names, q, inputs=effort_input(
            names, [0.0, 0.1], [[0.0] * n, [math.inf] * n])), "effort_input.points[1].effort: contains NaN or Inf"),
        ("duplicate joint", make_goal(R, names, q, inputs=effort_input(
            names + names[:1], [0.0], [[0.0] * (n + 1)])),
         "effort_input.joint_names: joint 'shoulder_pan_joint' appears twice"),
        ("zero duration", make_goal(R, names, q, inputs=good, seconds=0.0), "duration: must be a positive"),
        ("negative time_step", make_goal(R, names, q, inputs=good, time_step=-0.001), "time_step: must be a positive"),
        ("NaN time_step", make_goal(R, names, q, inputs=good, time_step=math.nan), "time_step: must be a positive"),
        ("unknown integrator", make_goal(R, names, q, inputs=good, integrator="euler"),
         "integrator: unknown 'euler'; valid: " + ", ".join(INTEGRATORS)),
        ("negative output_rate", make_goal(R, names, q, inputs=good, output_rate=-1.0), "output_rate: must be >= 0"),
        ("too many samples", make_goal(R, names, q, inputs=good, seconds=200.0),
         "(limits.max_trajectory_points)"),
    ]


def test_bad_requests_name_the_field(ur5e):
    harness, name, ref = ur5e
    for what, request, text in bad_requests(list(ref.robot.joint_names)):
        response = harness.call(ForwardSimulate, name, request)
        assert not response.success, what
        assert text in response.message, (what, response.message)
        assert "Traceback" not in response.message and "/" not in response.message, what
        assert len(response.trajectory.points) == 0, what
    # the node still serves after all of them
    ok = harness.call(ForwardSimulate, name, make_goal(
        ForwardSimulate.Request, ref.robot.joint_names, UR5E_Q, seconds=0.01))
    assert ok.success and len(ok.trajectory.points) == 11, ok.message


def test_no_model_yet(harness):
    dut = harness.start(params=overrides("ur5e", with_description=False, urdf_path=None))
    response = harness.call(ForwardSimulate, f"{dut.get_fully_qualified_name()}/forward_simulate",
                            make_goal(ForwardSimulate.Request, ["a"], [0.0]))
    assert not response.success and "no robot model loaded yet" in response.message


def test_oversize_request_is_refused_at_once(ur5e):
    """1e9 steps: refused naming limits.max_simulation_steps; the round trip is printed."""
    harness, name, ref = ur5e
    request = make_goal(ForwardSimulate.Request, ref.robot.joint_names, UR5E_Q,
                        seconds=1e6, time_step=0.001)
    client = harness.node.create_client(ForwardSimulate, name)
    assert harness.spin_until(client.service_is_ready, 10.0)
    times = []
    for _ in range(5):
        start = time.perf_counter()
        future = client.call_async(request)
        assert harness.spin_until(future.done, 10.0)
        times.append(time.perf_counter() - start)
        response = future.result()
        assert not response.success
        assert response.message == ("duration: 1e+06 s at time_step 0.001 s is 1e+09 steps, "
                                    "more than limits.max_simulation_steps = 10000000")
    print(f"\n[oversize] 1e9-step request refused, round trip median "
          f"{1e3 * np.median(times):.2f} ms (min {1e3 * min(times):.2f}, max "
          f"{1e3 * max(times):.2f}) over the real RMW")
    assert max(times) < 1.0  # sanity only: no work was started


def test_parameter_changes_reach_the_simulation(harness):
    """gravity set to zero at runtime: the arm at rest without input stays at rest (it fell before)."""
    from rclpy.parameter import Parameter
    dut = harness.start("two_link_planar")
    name = f"{dut.get_fully_qualified_name()}/forward_simulate"
    request = make_goal(ForwardSimulate.Request, ["joint1", "joint2"], [0.0, 0.0], seconds=0.2)
    before = arrays(harness.call(ForwardSimulate, name, request).trajectory)
    assert before["positions"][-1, 0] < -0.05  # fell under gravity along -y
    assert dut.set_parameters([Parameter("gravity", value=[0.0, 0.0, 0.0])])[0].successful
    after = harness.call(ForwardSimulate, name, request)
    assert after.success, after.message
    assert np.all(arrays(after.trajectory)["positions"] == 0.0)
