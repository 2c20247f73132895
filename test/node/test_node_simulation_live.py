"""The live path keeps up while a simulation runs: the real ``armdyn_node`` executable.

500 Hz joint_states go to the node (config/ur5e.yaml, in a subprocess) while a
10 s forward simulation (UR5e, stick-slip friction, 1 ms steps: 10,000
steps, joints driven onto their stops) runs in the node's simulation worker;
≥ 95 % of the inputs published during the simulation must come out as
~/joint_torques.  The figures are printed; nothing here asserts a time.
Also: Ctrl-C during a simulation stops the node and its worker.
"""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest
from armdyn_interfaces.action import Simulate
from armdyn_interfaces.srv import ForwardSimulate
from rclpy.action import ActionClient
from sensor_msgs.msg import JointState

from node_helpers import joint_state
from test_node_e2e import RELIABLE, UR5E, _wait, process  # noqa: F401 (fixture)
from test_node_simulation_service import UR5E_Q, effort_input, make_goal

PERIOD_NS = 2_000_000  # 500 Hz


def test_live_stream_keeps_up_during_a_simulation(harness, process):  # noqa: F811
    """The test node publishes at 500 Hz (paced by the clock) and spins in between."""
    node_proc = process()
    ns = node_proc.namespace
    arrival: set[int] = set()
    harness.node.create_subscription(
        JointState, f"{ns}/armdyn/joint_torques",
        lambda msg: arrival.add(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec),
        RELIABLE)
    pub = harness.publisher(JointState, f"{ns}/joint_states", RELIABLE)
    client = harness.node.create_client(ForwardSimulate, f"{ns}/armdyn/forward_simulate")
    assert harness.spin_until(client.service_is_ready, 20.0)
    for _ in range(300):   # until the stream flows (discovery)
        pub.publish(joint_state(UR5E, [0.1] * 6, [0.0] * 6, 1.0))
        if harness.spin_until(lambda: bool(arrival), 0.02):
            break
    assert arrival, "the node does not answer"
    request = make_goal(ForwardSimulate.Request, UR5E, UR5E_Q,
                        inputs=effort_input(UR5E, [0.0, 5.0], [[20.0] * 6, [-20.0] * 6]),
                        seconds=10.0, output_rate=100.0)
    sent: list[int] = []
    q = np.array([0.1, -1.0, 1.2, 0.3, 0.4, 0.5])
    start = time.perf_counter_ns()
    future = client.call_async(request)
    k = 0
    while not future.done() and k < 30_000:   # at most 60 s
        due = start + k * PERIOD_NS
        while (now := time.perf_counter_ns()) < due:
            harness.executor.spin_once(timeout_sec=(due - now) * 1e-9)
        msg = joint_state(UR5E, q + 1e-4 * k, [0.5] * 6, 10.0 + k * 0.002)
        pub.publish(msg)
        sent.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
        k += 1
    elapsed = (time.perf_counter_ns() - start) * 1e-9
    assert future.done(), "the simulation did not finish within 60 s"
    response = future.result()
    assert response.success, response.message
    assert len(response.trajectory.points) == 1001
    harness.spin_until(lambda: all(s in arrival for s in sent), 3.0)
    got = sum(s in arrival for s in sent)
    fraction = got / len(sent)
    print(f"\n[live during simulation] 10 s simulation (10,000 steps) answered after "
          f"{elapsed:.2f} s; joint_states published meanwhile {len(sent)} "
          f"({len(sent) / elapsed:.0f} Hz); ~/joint_torques received {got} "
          f"({100 * fraction:.1f} %)")
    assert len(sent) >= 100, "the stream did not overlap the simulation"
    assert fraction >= 0.95
    code, err = node_proc.stop()
    assert code == 0, err


def _worker_pids(parent: int) -> list[int]:
    """Pids of the simulation workers whose parent is ``parent`` (Linux /proc)."""
    pids = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            status = open(f"/proc/{entry}/status").read()
            cmdline = open(f"/proc/{entry}/cmdline", "rb").read()
        except OSError:
            continue
        if f"\nPPid:\t{parent}\n" in status and b"armdyn_ros.core.simulation.worker" in cmdline:
            pids.append(int(entry))
    return pids


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="finds the worker process in /proc")
def test_ctrl_c_during_a_simulation_stops_node_and_worker(harness, process):  # noqa: F811
    """SIGINT to the executable while a 600 s simulation runs: exit 0, no traceback, and the
    worker process ends too."""
    node_proc = process()
    client = ActionClient(harness.node, Simulate, f"{node_proc.namespace}/armdyn/simulate")
    assert harness.spin_until(client.server_is_ready, 20.0)
    feedback: list = []
    goal = make_goal(Simulate.Goal, UR5E, UR5E_Q, seconds=600.0, output_rate=1.0)
    sent = client.send_goal_async(goal, feedback_callback=feedback.append)
    assert harness.spin_until(lambda: bool(feedback), 30.0), "the simulation did not start"
    workers = _worker_pids(node_proc.proc.pid)
    assert len(workers) == 1
    assert sent.result().accepted
    code, err = node_proc.stop(signal.SIGINT)
    assert code == 0, err
    assert "Traceback" not in err
    assert _wait(lambda: not os.path.exists(f"/proc/{workers[0]}"), 10.0), "the worker lives on"
