"""``armdyn call simulate``: goal fields, feedback progress bar, result output, Ctrl-C cancel.

Most tests use as peer a small
real rclpy action server of type armdyn_interfaces/action/Simulate, run in
this process over the real RMW: it integrates a unit double integrator
q̈ = τ per joint exactly (zero-order-hold efforts are piecewise constant), so
its trajectory has a closed form the client's output is checked against.
The round trip against the real armdyn_node (simulate, then inverse
dynamics of the result) is at the end of this file.
"""

from __future__ import annotations

import os
import queue
import signal
import subprocess
import sys
import threading
import uuid

import numpy as np
import pytest
import rclpy
from armdyn_interfaces.action import Simulate
from rclpy.action import ActionServer, CancelResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from trajectory_msgs.msg import JointTrajectoryPoint

from armdyn_ros.cli import commands as cli
from armdyn_ros.cli.client import duration_msg, duration_seconds
from armdyn_ros.cli.trajectory_io import read_trajectory, trajectory_from_csv

ARMDYN = os.path.join(os.path.dirname(sys.executable), "armdyn")


class DoubleIntegratorServer:
    """A Simulate action server at ``<node>/simulate`` for q̈ = τ (unit inertia per joint).

    ``hold_at``: after the feedback at that progress, wait until a cancel
    request arrives (a simulation that runs until the client gives up).
    """

    def __init__(self, context, node_fqn: str, hold_at: float | None = None):
        self.node = rclpy.create_node(f"sim_peer_{uuid.uuid4().hex[:6]}", context=context)
        self.goals: list = []
        self.hold_at = hold_at
        self.cancel_requested = threading.Event()
        self.cancelled = threading.Event()
        self.server = ActionServer(self.node, Simulate, f"{node_fqn}/simulate", self._execute,
                                   cancel_callback=self._cancel,
                                   callback_group=ReentrantCallbackGroup())
        self.executor = MultiThreadedExecutor(num_threads=2, context=context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while not self._stop.is_set() and self.node.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def _cancel(self, goal_handle):
        self.cancel_requested.set()
        return CancelResponse.ACCEPT

    def _execute(self, goal_handle):
        goal = goal_handle.request
        self.goals.append(goal)
        names = list(goal.initial_state.name)
        q = np.array(goal.initial_state.position, dtype=float)
        v = np.array(goal.initial_state.velocity or [0.0] * len(names), dtype=float)
        dt = goal.time_step or 0.001
        steps = int(round(duration_seconds(goal.duration) / dt))
        every = max(1, int(round(1.0 / (goal.output_rate * dt)))) if goal.output_rate else 1
        inputs = [(duration_seconds(p.time_from_start), np.array(p.effort)) for p in goal.effort_input.points]
        result = Simulate.Result()
        result.trajectory.joint_names = names
        fed = -1
        for k in range(steps + 1):
            t = k * dt
            tau = np.zeros(len(names))
            for start, effort in inputs:
                if start <= t + 1e-12:
                    tau = effort
            if k % every == 0:
                result.trajectory.points.append(JointTrajectoryPoint(
                    positions=q.tolist(), velocities=v.tolist(), accelerations=tau.tolist(),
                    effort=tau.tolist(), time_from_start=duration_msg(t)))
            tenth = int(10 * k / steps)
            if tenth != fed:
                fed = tenth
                feedback = Simulate.Feedback(progress=k / steps, simulated_time=t, steps_done=k)
                goal_handle.publish_feedback(feedback)
                if self.hold_at is not None and k / steps >= self.hold_at:
                    # repeat the feedback until the client cancels (the first copy may go out
                    # before the client's feedback subscription is matched)
                    for _ in range(600):
                        if self.cancel_requested.wait(0.1):
                            break
                        goal_handle.publish_feedback(feedback)
            if goal_handle.is_cancel_requested:
                goal_handle.canceled()
                self.cancelled.set()
                return Simulate.Result(success=False, message="cancelled")
            q, v = q + v * dt + 0.5 * tau * dt * dt, v + tau * dt
        goal_handle.succeed()
        result.success = True
        return result

    def close(self):
        self._stop.set()
        self.thread.join(timeout=5.0)
        self.server.destroy()
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()


@pytest.fixture
def peer(context, namespace):
    servers = []

    def start(**kwargs):
        servers.append(DoubleIntegratorServer(context, f"{namespace}/armdyn", **kwargs))
        return servers[-1]

    yield start
    for server in servers:
        server.close()


def closed_form(t, q0, v0, switch, tau_a, tau_b):
    """q(t) of q̈ = τa for t < switch, τb after."""
    t1 = np.minimum(t, switch)
    q = q0 + v0 * t1[:, None] + 0.5 * tau_a * t1[:, None] ** 2
    v = v0 + tau_a * t1[:, None]
    t2 = np.maximum(t - switch, 0.0)[:, None]
    return q + v * t2 + 0.5 * tau_b * t2 ** 2, v + tau_b * t2


def test_simulate_sends_the_goal_and_prints_the_trajectory(peer, namespace, tmp_path, capsys):
    server = peer()
    effort = tmp_path / "effort.csv"
    effort.write_text("time,a.eff,b.eff\n0.0,1.0,-2.0\n0.25,0.0,4.0\n")
    code = cli.main(["call", "simulate", "--node", f"{namespace}/armdyn", "--positions", "a=0.5,b=-1",
                     "--velocities", "b=0.25", "--input", str(effort), "--duration", "0.5",
                     "--time-step", "0.005", "--output-rate", "20", "--integrator", "rk4",
                     "--gravity-compensation", "--no-friction", "--format", "csv"])
    out, err = capsys.readouterr()
    assert code == 0, err
    goal = server.goals[0]
    assert list(goal.initial_state.name) == ["a", "b"]
    assert list(goal.initial_state.position) == [0.5, -1.0] and list(goal.initial_state.velocity) == [0.0, 0.25]
    assert (goal.duration.sec, goal.duration.nanosec) == (0, 500_000_000)
    assert goal.time_step == 0.005 and goal.output_rate == 20.0 and goal.integrator == "rk4"
    assert goal.gravity_compensation is True and goal.include_friction is False
    assert [list(p.effort) for p in goal.effort_input.points] == [[1.0, -2.0], [0.0, 4.0]]
    traj = trajectory_from_csv(out)
    np.testing.assert_allclose(traj.times, np.arange(11) * 0.05, atol=1e-9)  # 20 Hz over 0.5 s
    q, v = closed_form(traj.times, np.array([0.5, -1.0]), np.array([0.0, 0.25]), 0.25,
                       np.array([1.0, -2.0]), np.array([0.0, 4.0]))
    np.testing.assert_allclose(traj.positions, q, atol=1e-12)
    np.testing.assert_allclose(traj.velocities, v, atol=1e-12)
    # the progress bar went to stderr (not a terminal here: one line per 10 % step). Feedback
    # may be lost before the feedback topic is matched or overtaken by the result; the bar
    # still ends at 100 % for a goal that succeeded.
    bars = [line for line in err.splitlines() if line.startswith("[")]
    percents = [int(line.split("]")[1].split("%")[0]) for line in bars]
    assert percents == sorted(set(percents)) and percents[-1] == 100
    assert bars[-1].startswith("[" + "#" * 30 + "] 100%") and "t = 0.5000 s" in bars[-1]


def test_simulate_yaml_output_round_trips(peer, namespace, tmp_path, capsys):
    peer()
    state = tmp_path / "state.yaml"
    state.write_text("name: [a]\nposition: [1.0]\nvelocity: [2.0]\n")
    out_file = tmp_path / "sim.yaml"
    code = cli.main(["call", "simulate", "--node", f"{namespace}/armdyn", "--state", str(state),
                     "--duration", "0.1", "--time-step", "0.01", "--no-progress", "--format", "yaml",
                     "-o", str(out_file)])
    out, err = capsys.readouterr()
    assert code == 0 and out == "" and err == ""
    traj = read_trajectory(str(out_file))
    np.testing.assert_allclose(traj.positions[:, 0], 1.0 + 2.0 * traj.times, atol=1e-12)  # no effort
    assert len(traj.times) == 11


def test_ctrl_c_cancels_the_goal_and_exits_130(peer, namespace):
    """SIGINT to the real console script: cancel_goal_async, acknowledged, exit code 130."""
    server = peer(hold_at=0.3)
    proc = subprocess.Popen([ARMDYN, "call", "simulate", "--node", f"{namespace}/armdyn",
                             "--positions", "a=0", "--duration", "1.0", "--time-step", "0.01"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines: queue.Queue = queue.Queue()
    reader = threading.Thread(target=lambda: [lines.put(x) for x in proc.stderr], daemon=True)
    reader.start()
    try:
        seen = []
        while not any("30%" in line for line in seen):
            seen.append(lines.get(timeout=60))  # the feedback of 30 % reached the progress bar
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=60) == 130
    finally:
        if proc.poll() is None:
            proc.kill()
    reader.join(timeout=10)
    rest = "".join(seen) + "".join(list(lines.queue))
    assert server.cancel_requested.is_set()
    assert server.cancelled.wait(10.0)
    assert "goal cancelled" in rest and "Traceback" not in rest
    assert proc.stdout.read() == ""


def test_missing_action_server(namespace, capsys, context):
    code = cli.main(["call", "simulate", "--node", f"{namespace}/armdyn", "--positions", "a=0",
                     "--duration", "1", "--timeout", "0.5"])
    assert code == 3 and "action" in capsys.readouterr().err


def test_simulate_against_the_real_node(harness, tmp_path, capsys):
    """Forward then inverse dynamics through the node: the torques of the simulated motion
    equal the effort the simulator applied (two-link arm, friction zero).

    Runs once armdyn_node serves ~/simulate (module armdyn_ros.node.simulation_services).
    """
    pytest.importorskip("armdyn_ros.node.simulation_services")
    node = harness.start("two_link_planar").get_fully_qualified_name()
    effort = tmp_path / "effort.csv"
    effort.write_text("time,joint1.eff,joint2.eff\n0.0,14.0,1.0\n0.2,9.0,3.0\n")
    sim = tmp_path / "sim.csv"
    code = cli.main(["call", "simulate", "--node", node, "--positions", "joint1=0.2,joint2=-0.4",
                     "--input", str(effort), "--duration", "0.4", "--time-step", "0.001",
                     "--output-rate", "50", "--format", "csv", "-o", str(sim), "--timeout", "30"])
    assert code == 0, capsys.readouterr().err
    traj = trajectory_from_csv(sim.read_text())
    assert traj.accelerations is not None and traj.effort is not None
    np.testing.assert_allclose(traj.times, np.arange(21) * 0.02, atol=1e-9)
    assert traj.positions[0].tolist() == [0.2, -0.4]
    code = cli.main(["call", "inverse-dynamics", str(sim), "--node", node, "--format", "csv"])
    torques = trajectory_from_csv(capsys.readouterr().out)
    assert code == 0
    np.testing.assert_allclose(torques.effort, traj.effort, rtol=1e-6, atol=1e-6)
