"""armdyn_sim in-process (real rclpy nodes over the real RMW) and its executable end to end.

Each test gets its own rclpy Context and a unique namespace; nodes are spun
on one executor until a condition or a deadline (no bare sleeps).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from sim_helpers import CONFIG, ROOT, made_and_closed, spin_until
from armdyn_ros.sim.sim_node import SimNode

PLANAR_URDF = os.path.join(CONFIG, "two_link_planar.urdf")


class Rig:
    """The sim node under test plus a test node (joint_states in, effort commands out)."""

    def __init__(self, context, namespace, **params):
        # the plain arm (efforts only) unless a test asks for the controller
        values = {"urdf_path": PLANAR_URDF, "publish_rate": 100.0, "controller.mode": "none"}
        values.update({k.replace("__", "."): v for k, v in params.items()})
        self.sim = SimNode(context=context, namespace=namespace, parameter_overrides=[
            Parameter(k, value=v) for k, v in values.items()])
        self.probe = rclpy.create_node("probe", namespace=namespace, context=context)
        self.states: list[JointState] = []
        self.probe.create_subscription(JointState, "joint_states", self.states.append,
                                       QoSProfile(depth=1000,
                                                  reliability=ReliabilityPolicy.RELIABLE))
        self.command = self.probe.create_publisher(
            Float64MultiArray, f"{namespace}/armdyn_sim/effort_command", 10)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.sim)
        self.executor.add_node(self.probe)

    def spin_until(self, condition, timeout: float = 10.0) -> bool:
        return spin_until(self.executor, condition, timeout)

    def send(self, values) -> None:
        self.command.publish(Float64MultiArray(data=[float(v) for v in values]))

    def wait_states(self, count: int) -> list[JointState]:
        start = len(self.states)
        assert self.spin_until(lambda: len(self.states) >= start + count)
        return self.states[start:]

    def close(self) -> None:
        self.executor.shutdown()
        self.sim.destroy_node()
        self.probe.destroy_node()


@pytest.fixture
def rig(context, namespace, request):
    yield from made_and_closed(lambda **params: Rig(context, namespace, **params))


def stamp(msg: JointState) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def test_publishes_joint_states_at_the_rate(rig):
    r = rig(publish_rate=100.0, gravity=[0.0, 0.0, -9.81])
    states = r.wait_states(60)
    assert all(list(m.name) == ["joint1", "joint2"] for m in states)
    gaps = np.diff([stamp(m) for m in states])
    assert 0.5 * 0.01 < np.median(gaps) < 2.0 * 0.01  # ≈ 100 Hz, by the stamps
    assert (np.array([m.position for m in states]) == 0.0).all()  # no torque: stays at rest
    assert (np.array([m.effort for m in states]) == 0.0).all()


def test_effort_command_accelerates_the_joint(rig):
    r = rig(gravity=[0.0, 0.0, -9.81], command_timeout=0.0)
    r.wait_states(3)
    r.send([2.0, 0.0])
    assert r.spin_until(lambda: r.states[-1].effort[0] == 2.0)
    first = r.states[-1]
    later = r.wait_states(30)[-1]
    assert later.position[0] > first.position[0] + 1e-3  # in the commanded direction
    assert later.velocity[0] > first.velocity[0] > 0.0
    r.send([-2.0, 0.0])
    assert r.spin_until(lambda: r.states[-1].velocity[0] < 0.0)


def test_zero_command_under_gravity_falls(rig):
    r = rig(gravity=[0.0, -9.81, 0.0], initial_positions=[0.0, 0.0])
    r.send([0.0, 0.0])
    states = r.wait_states(30)
    assert states[-1].position[0] < -1e-3  # the horizontal arm falls (towards -y)
    assert states[-1].velocity[0] < 0.0


def test_stale_command_is_zeroed(rig):
    r = rig(gravity=[0.0, 0.0, -9.81], command_timeout=0.2)
    r.wait_states(3)
    r.send([1.0, 0.5])
    assert r.spin_until(lambda: r.states[-1].effort[0] == 1.0)
    assert list(r.states[-1].effort) == [1.0, 0.5]
    first = stamp(r.states[-1])
    assert r.spin_until(lambda: r.states[-1].effort[0] == 0.0)
    # held for about the timeout (0.2 s by the stamps; far more than one 10 ms tick)
    assert stamp(r.states[-1]) - first > 0.1
    coasting = r.wait_states(10)
    assert all(list(m.effort) == [0.0, 0.0] for m in coasting)
    # the arm coasts on (no friction): moving, but no longer pushed
    assert coasting[-1].position[0] != coasting[0].position[0]


def test_bad_commands_rejected(rig):
    r = rig(gravity=[0.0, 0.0, -9.81])
    r.wait_states(2)
    for _ in range(5):
        r.send([1.0, 2.0, 3.0])
    r.send([float("nan"), 0.0])
    assert r.spin_until(lambda: r.sim.rejected == 6)
    assert r.sim._warned == {"length", "nan"}  # one warning per kind
    assert all(list(m.effort) == [0.0, 0.0] for m in r.wait_states(5))


def test_friction_parameters_hold_the_arm(rig):
    """friction.<joint>.static above the gravity torques: the arm does not move at all."""
    r = rig(gravity=[0.0, -9.81, 0.0], initial_positions=[0.0, 0.0],
            friction__joint1__coulomb=11.0, friction__joint1__static=12.0,
            friction__joint2__coulomb=1.5, friction__joint2__static=2.0)
    states = r.wait_states(30)
    assert all(list(m.position) == [0.0, 0.0] for m in states)


def test_initial_positions_checked(context, namespace):
    with pytest.raises(ValueError, match="^initial_positions: expected 2 values"):
        SimNode(context=context, namespace=namespace, parameter_overrides=[
            Parameter("urdf_path", value=PLANAR_URDF),
            Parameter("initial_positions", value=[0.1, 0.2, 0.3])])


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_executable_runs_and_stops_cleanly(context, namespace, sig):
    exe = os.path.join(os.path.dirname(sys.executable), "armdyn_sim")
    proc = subprocess.Popen(
        [exe, "--ros-args", "-r", f"__ns:={namespace}", "-p", f"urdf_path:={PLANAR_URDF}",
         "-p", "publish_rate:=50.0"], cwd=ROOT, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True)
    try:
        probe = rclpy.create_node("probe", namespace=namespace, context=context)
        seen = []
        probe.create_subscription(JointState, "joint_states", seen.append, 10)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(probe)
        deadline = time.monotonic() + 20.0
        while len(seen) < 5 and time.monotonic() < deadline and proc.poll() is None:
            executor.spin_once(timeout_sec=0.05)
        executor.shutdown()
        probe.destroy_node()
        assert len(seen) >= 5
    finally:
        proc.send_signal(sig)
        try:
            out, err = proc.communicate(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, err = proc.communicate()
    assert proc.returncode == 0, err
    assert "Traceback" not in err + out
