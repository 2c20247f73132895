"""``~/simulate`` (action): result equals the service's, feedback, cancel, busy, shutdown.

Real nodes over the real RMW, in-process (``harness``); the Panda
(config/panda.yaml, stick-slip friction of Gaz et al.) makes runs long
enough in wall time to cancel them and to overlap requests.
"""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from armdyn_interfaces.action import Simulate
from armdyn_interfaces.srv import ForwardSimulate
from rclpy.action import ActionClient
from rclpy.qos import QoSProfile

from armdyn_ros.core.simulation.simulator import EffortSchedule, SimulationRequest, Simulator
from node_helpers import reference_dynamics
from test_node_simulation_live import _worker_pids
from test_node_simulation_service import arrays, assert_matches_core, effort_input, make_goal

PANDA = [f"panda_joint{i}" for i in range(1, 8)]
PANDA_Q = np.array([0.1, -0.6, 0.2, -2.0, 0.1, 1.6, 0.7])
PANDA_TAU = np.array([2.0, -3.0, 1.5, 1.0, 0.5, 0.3, 0.2])


class Goal:
    """One goal sent through ``client``: its feedback, handle and (once done) result."""

    def __init__(self, harness, client: ActionClient, goal, request_result: bool = True):
        """``request_result`` False: the result is asked for at ``wait`` only (rclpy's
        ActionClient drops a goal's feedback once its result has come in)."""
        self.harness = harness
        self.feedback: list = []
        self._sent = client.send_goal_async(goal, feedback_callback=self._on_feedback)
        assert harness.spin_until(self._sent.done, 10.0), "goal not answered"
        self.handle = self._sent.result()
        assert self.handle.accepted
        self._result = self.handle.get_result_async() if request_result else None

    def _on_feedback(self, msg) -> None:
        self.feedback.append(msg.feedback)

    def wait(self, timeout: float = 60.0):
        """(status, result) once the goal ended."""
        if self._result is None:
            self._result = self.handle.get_result_async()
        assert self.harness.spin_until(self._result.done, timeout), "no result"
        answer = self._result.result()
        return answer.status, answer.result


def action_client(harness, dut) -> ActionClient:
    name = f"{dut.get_fully_qualified_name()}/simulate"
    # the node keeps 100 feedback messages for a slow client; take them as deep on a busy machine
    client = ActionClient(harness.node, Simulate, name, feedback_sub_qos_profile=QoSProfile(depth=100))
    assert harness.spin_until(client.server_is_ready, 10.0), f"no action server {name}"
    # feedback goes on a topic: wait until its publisher is known, so no early message is lost
    assert harness.spin_until(
        lambda: harness.node.count_publishers(f"{name}/_action/feedback") >= 1, 10.0)
    return client


def panda_goal(kind, seconds: float, **fields):
    return make_goal(kind, PANDA, PANDA_Q, inputs=effort_input(PANDA, [0.0], [PANDA_TAU]),
                     seconds=seconds, **fields)


@pytest.fixture
def panda(harness):
    dut = harness.start("panda")
    return harness, dut, action_client(harness, dut)


def test_action_result_equals_the_service_and_feedback_every_5_percent(panda):
    harness, dut, client = panda
    fields = dict(seconds=2.0, output_rate=100.0, gravity_compensation=True)
    # every feedback message first: a feedback overtaken by the result would be dropped
    goal = Goal(harness, client, panda_goal(Simulate.Goal, **fields), request_result=False)
    assert harness.spin_until(lambda: goal.feedback and goal.feedback[-1].progress == 1.0, 60.0)
    status, result = goal.wait()
    assert status == GoalStatus.STATUS_SUCCEEDED and result.success, result.message
    response = harness.call(ForwardSimulate, f"{dut.get_fully_qualified_name()}/forward_simulate",
                            panda_goal(ForwardSimulate.Request, **fields))
    assert response.success, response.message
    got, want = arrays(result.trajectory), arrays(response.trajectory)
    assert len(result.trajectory.points) == 201
    for key in want:
        np.testing.assert_array_equal(got[key], want[key], err_msg=key)
    progress = np.array([f.progress for f in goal.feedback])
    print(f"\n[feedback] {len(progress)} messages for 2000 steps")
    assert len(progress) >= 21
    assert progress[0] == 0.0 and progress[-1] == 1.0
    assert np.all(np.diff(progress) > 0.0) and np.all(np.diff(progress) <= 0.05 + 1e-9)
    for f in goal.feedback:
        assert f.simulated_time == pytest.approx(2.0 * f.progress, abs=1e-9)
        assert f.steps_done == round(2000 * f.progress)


def test_cancel_returns_the_partial_trajectory(panda):
    harness, dut, client = panda
    seconds, rate = 60.0, 100.0
    goal = Goal(harness, client, panda_goal(Simulate.Goal, seconds, output_rate=rate))
    assert harness.spin_until(lambda: any(f.progress > 0.0 for f in goal.feedback), 30.0)
    last_seen = goal.feedback[-1].simulated_time
    start = time.perf_counter()
    cancel = goal.handle.cancel_goal_async()
    assert harness.spin_until(cancel.done, 10.0)
    assert len(cancel.result().goals_canceling) == 1
    status, result = goal.wait()
    latency = time.perf_counter() - start
    assert status == GoalStatus.STATUS_CANCELED
    assert not result.success and result.message == "cancelled"
    got = arrays(result.trajectory)
    end = got["times"][-1]
    print(f"\n[cancel] result {1e3 * latency:.1f} ms after the cancel request; stopped at "
          f"t = {end:.2f} s of {seconds:.0f} s (last feedback before cancelling: "
          f"t = {last_seen:.2f} s)")
    assert 0.0 < end < seconds and end >= last_seen
    # samples every 10 ms from the start, none beyond the stop
    np.testing.assert_allclose(got["times"], np.arange(len(got["times"])) / rate, atol=1e-9)
    # the partial trajectory is the core's for the same request up to that sample
    ref = reference_dynamics("panda")
    expected = Simulator(ref).run(SimulationRequest(
        PANDA_Q, None, duration=end, time_step=0.001,
        efforts=EffortSchedule(np.array([0.0]), PANDA_TAU[None, :]), output_rate=rate))
    assert_matches_core(result.trajectory, expected)


def test_one_simulation_at_a_time(panda):
    """A running goal makes the service and a second goal answer busy; a running service call
    makes a goal answer busy; afterwards the node simulates again."""
    harness, dut, client = panda
    service = f"{dut.get_fully_qualified_name()}/forward_simulate"
    first = Goal(harness, client, panda_goal(Simulate.Goal, 60.0, output_rate=10.0))
    assert harness.spin_until(lambda: bool(first.feedback), 30.0)
    busy = harness.call(ForwardSimulate, service, panda_goal(ForwardSimulate.Request, 0.01))
    assert not busy.success and busy.message.startswith("busy")
    second = Goal(harness, client, panda_goal(Simulate.Goal, 0.01))
    status, result = second.wait()
    assert status == GoalStatus.STATUS_ABORTED
    assert not result.success and result.message.startswith("busy")
    first.handle.cancel_goal_async()
    assert first.wait()[0] == GoalStatus.STATUS_CANCELED

    # a long service call in flight: probe until it holds the simulator, then send a goal
    srv = harness.node.create_client(ForwardSimulate, service)
    assert harness.spin_until(srv.service_is_ready, 10.0)
    long_call = srv.call_async(panda_goal(ForwardSimulate.Request, 10.0, output_rate=10.0))
    probe = panda_goal(ForwardSimulate.Request, 0.001)
    for _ in range(200):
        answer = srv.call_async(probe)
        assert harness.spin_until(answer.done, 10.0)
        if answer.result().message.startswith("busy"):
            break
    else:
        pytest.fail("the long service call never held the simulator")
    status, result = Goal(harness, client, panda_goal(Simulate.Goal, 0.01)).wait()
    assert status == GoalStatus.STATUS_ABORTED and result.message.startswith("busy")
    assert harness.spin_until(long_call.done, 60.0)
    assert long_call.result().success and len(long_call.result().trajectory.points) == 101
    ok = harness.call(ForwardSimulate, service, panda_goal(ForwardSimulate.Request, 0.01))
    assert ok.success, ok.message


def test_bad_goal_is_aborted_with_the_field(panda):
    harness, dut, client = panda
    goal = panda_goal(Simulate.Goal, 0.1, integrator="verlet")
    status, result = Goal(harness, client, goal).wait()
    assert status == GoalStatus.STATUS_ABORTED and not result.success
    assert result.message.startswith("integrator: unknown 'verlet'; valid: stick_slip")


def test_node_shutdown_ends_a_running_simulation(panda):
    harness, dut, client = panda
    simulation = dut.services_host.simulation
    goal = Goal(harness, client, panda_goal(Simulate.Goal, 600.0, output_rate=1.0))
    assert harness.spin_until(lambda: bool(goal.feedback), 30.0)
    assert simulation._busy.locked()
    start = time.perf_counter()
    harness.stop(dut)
    print(f"\n[shutdown] node destroyed {1e3 * (time.perf_counter() - start):.0f} ms after "
          "the request, a 600 s simulation running")
    assert not simulation._busy.locked()  # the simulation thread has returned


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="finds the worker process in /proc")
def test_a_dead_worker_is_an_internal_error_and_restarted(panda):
    harness, dut, client = panda
    goal = Goal(harness, client, panda_goal(Simulate.Goal, 600.0, output_rate=1.0))
    assert harness.spin_until(lambda: bool(goal.feedback), 30.0)
    workers = _worker_pids(os.getpid())
    assert len(workers) == 1
    os.kill(workers[0], signal.SIGKILL)
    status, result = goal.wait()
    assert status == GoalStatus.STATUS_ABORTED and not result.success
    assert result.message == "internal error: simulation worker: the process ended"
    again = harness.call(ForwardSimulate, f"{dut.get_fully_qualified_name()}/forward_simulate",
                         panda_goal(ForwardSimulate.Request, 0.01))
    assert again.success and len(again.trajectory.points) == 11, again.message
