"""armdyn_sim's sim time and lockstep (``publish_clock``, ``lockstep``, ``lockstep.timeout``).

In-process tests (real rclpy nodes over the real RMW, a unique namespace and ``/clock``
remapped into it) check the protocol: one period per command, the timeout with the last
command and its count in /diagnostics, ``/clock`` equal to the stamps, armdyn_node's rates
in simulated time.  The end-to-end test runs the real ``armdyn_sim`` executable against a
computed-torque controller deliberately slowed to a fifth of the publish rate: in lockstep
it holds the arm, in real time it loses it (the discrete loop with 10 ms of delay and 10 ms
of zero-order hold is unstable at the demo's 8 Hz bandwidth, whatever the machine's load:
the delay is the controller's own).
"""

from __future__ import annotations

import subprocess
import time
import uuid

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from sim_helpers import CONFIG, ROOT, made_and_closed, spin_until
from armdyn_ros.demo.demo import MOTIONS, Child, ComputedTorque, executable
from armdyn_ros.demo import plots
from armdyn_ros.sim.sim_node import SimNode

PLANAR_URDF = f"{CONFIG}/two_link_planar.urdf"
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def stamp(msg) -> float:
    s = msg.header.stamp if hasattr(msg, "header") else msg.clock
    return s.sec + 1e-9 * s.nanosec


def distinct(states: list[JointState]) -> list[JointState]:
    """The states with a stamp not seen before (the first one may come more than once)."""
    seen, out = set(), []
    for msg in states:
        if stamp(msg) not in seen:
            seen.add(stamp(msg))
            out.append(msg)
    return out


class Rig:
    """An in-process sim (two-link arm, no gravity torque: axes vertical) and a probe that
    records joint_states, /clock and /diagnostics and sends commands when told."""

    def __init__(self, context, namespace, extra_nodes=(), **params):
        values = {"urdf_path": PLANAR_URDF, "publish_rate": 100.0,
                  "gravity": [0.0, 0.0, -9.81], "lockstep": True, "lockstep.timeout": 30.0,
                  "controller.mode": "none"}   # the plain arm: efforts are the commands only
        values.update({k.replace("__", "."): v for k, v in params.items()})
        self.ns = namespace
        remap = ["--ros-args", "-r", f"/clock:={namespace}/clock"]
        self.sim = SimNode(context=context, namespace=namespace, cli_args=remap,
                           parameter_overrides=[Parameter(k, value=v) for k, v in values.items()])
        self.probe = rclpy.create_node(f"probe_{uuid.uuid4().hex[:6]}", namespace=namespace,
                                       context=context)
        self.states: list[JointState] = []
        self.clock: list[Clock] = []
        self.diagnostics: list[DiagnosticArray] = []
        self.probe.create_subscription(JointState, "joint_states", self.states.append, RELIABLE)
        self.probe.create_subscription(Clock, f"{namespace}/clock", self.clock.append, RELIABLE)
        self.probe.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append,
                                       RELIABLE)
        self.command = self.probe.create_publisher(
            Float64MultiArray, f"{namespace}/armdyn_sim/effort_command", RELIABLE)
        self.executor = SingleThreadedExecutor(context=context)
        for node in (self.sim, self.probe, *extra_nodes):
            self.executor.add_node(node)

    def spin_until(self, condition, timeout: float = 30.0) -> bool:
        return spin_until(self.executor, condition, timeout)

    def spin_wall(self, seconds: float) -> None:
        """Spin ``seconds`` of wall time (to see that nothing comes)."""
        self.spin_until(lambda: False, seconds)

    def send(self, values) -> None:
        self.command.publish(Float64MultiArray(data=[float(v) for v in values]))

    def lockstep_status(self):
        name = f"{self.sim.get_fully_qualified_name()}: lockstep"
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name == name:
                    return status, {kv.key: kv.value for kv in status.values}
        return None, {}

    def close(self) -> None:
        self.executor.shutdown()
        self.sim.destroy_node()
        self.probe.destroy_node()


@pytest.fixture
def rig(context, namespace):
    yield from made_and_closed(lambda **params: Rig(context, namespace, **params))


def test_lockstep_advances_one_period_per_command(rig):
    r = rig(command_timeout=0.0)
    # the first period needs no command; the sim then waits for one (with a command publisher
    # matched, however long), sending that state again every 0.2 s
    assert r.spin_until(lambda: len(r.states) >= 1)
    assert r.spin_until(lambda: r.command.get_subscription_count() > 0)
    r.spin_wall(0.7)
    assert {stamp(m) for m in r.states} == {stamp(r.states[0])}, [stamp(m) for m in r.states]
    assert len(r.states) >= 2    # sent again
    assert stamp(r.states[0]) == pytest.approx(0.01, abs=1e-9)   # one period of 10 ms
    for k in range(1, 6):
        r.send([0.5 * k, -0.25 * k])
        count = len(r.states)
        assert r.spin_until(lambda: len(r.states) >= count + 1)
        r.spin_wall(0.3)
        assert len(r.states) == count + 1   # one state per command, no more (no resending)
        msg = r.states[-1]
        assert stamp(msg) == pytest.approx(0.01 * (k + 1), abs=1e-9)
        assert list(msg.effort) == [0.5 * k, -0.25 * k]   # the command applied over that period
    # /clock went out with every state, same time (the sim's clock, from 0)
    assert r.spin_until(lambda: len(r.clock) >= 6)
    assert [stamp(c) for c in r.clock[-6:]] == [stamp(m) for m in r.states[-6:]]
    assert len(r.clock) == 6   # once per period
    # the motion follows the commands: joint1 accelerates in the commanded direction
    assert r.states[-1].velocity[0] > r.states[-2].velocity[0] > 0.0


def test_lockstep_timeout_advances_with_the_last_command_and_counts_misses(rig):
    r = rig(**{"lockstep.timeout": 0.2, "command_timeout": 0.0})
    assert r.spin_until(lambda: len(r.states) >= 1)
    assert r.spin_until(lambda: r.command.get_subscription_count() > 0)
    r.send([0.3, 0.1])
    # no more commands: after the timeout the sim runs on with the last one, each a miss
    assert r.spin_until(lambda: len(distinct(r.states)) >= 30)
    states = distinct(r.states)
    assert all(list(m.effort) == [0.3, 0.1] for m in states[1:])
    stamps = np.array([stamp(m) for m in states])
    periods = np.diff(stamps) / 0.01
    assert np.allclose(periods, np.round(periods), atol=1e-6) and periods.min() >= 1 - 1e-6
    assert r.spin_until(lambda: int(r.lockstep_status()[1].get("missed", 0)) >= 20)
    status, values = r.lockstep_status()
    assert status.level == status.WARN, status
    assert int(values["periods"]) >= int(values["missed"]) + 1


def test_lockstep_without_a_controller_still_runs(rig):
    r = rig(**{"lockstep.timeout": 0.1})
    r.executor.remove_node(r.probe)
    r.probe.destroy_publisher(r.command)     # no ~/effort_command publisher: nobody to wait for
    r.executor.add_node(r.probe)
    assert r.spin_until(lambda: len({stamp(m) for m in r.states}) >= 50)
    assert list(r.states[-1].effort) == [0.0, 0.0]


def test_publish_clock_in_real_time(rig):
    r = rig(lockstep=False, publish_clock=True)
    assert r.spin_until(lambda: len(r.states) >= 20 and len(r.clock) >= 20)
    stamps = np.array([stamp(m) for m in r.states])
    assert stamps[0] < 1.0                     # simulated time since the start, not the epoch
    assert (np.diff(stamps) > 0).all()         # every state once
    clocks = {stamp(c) for c in r.clock}
    assert all(s in clocks for s in stamps[:10])
    # the steps are whole 1 ms steps
    assert np.allclose(np.round(stamps * 1e3), stamps * 1e3, atol=1e-6)


def test_parameters_declared_with_descriptors(rig):
    r = rig(lockstep=False)
    for name in ("publish_clock", "lockstep.enabled", "lockstep.timeout"):
        (d,) = r.sim.describe_parameters([name])
        assert d.description
    assert r.sim.describe_parameters(["lockstep.enabled"])[0].read_only
    assert not r.sim.set_parameters([Parameter("lockstep.timeout", value=-1.0)])[0].successful


class NodeOnSim:
    """armdyn_node (two-link arm, ``use_sim_time`` as given) beside a lockstep sim at 200 Hz
    on one executor; ``answer_until`` plays the controller: one command per state, only
    after it arrived (so the sim runs at the pace of this loop, far slower than real time)."""

    def __init__(self, context, namespace, use_sim_time: bool):
        from armdyn_ros.node.node import ArmDynNode
        remap = ["--ros-args", "-r", f"/clock:={namespace}/clock"]
        self.node = ArmDynNode(context=context, namespace=namespace, cli_args=remap,
                               parameter_overrides=[
                                   Parameter("urdf_path", value=PLANAR_URDF),
                                   Parameter("use_sim_time", value=use_sim_time),
                                   Parameter("qos.joint_states", value="reliable")])
        self.rig = Rig(context, namespace, extra_nodes=(self.node,), publish_rate=200.0,
                       command_timeout=0.0)
        self._answered = 0

    def reports(self, after: int = 0) -> list:
        name = f"{self.node.get_fully_qualified_name()}: dynamics"
        return [(a.header.stamp, s) for a in self.rig.diagnostics[after:] for s in a.status
                if s.name == name]

    def answer_until(self, condition, timeout: float = 120.0) -> bool:
        r = self.rig

        def step():
            if len(r.states) > self._answered:
                self._answered = len(r.states)
                r.send([0.0, 0.0])
            return condition()
        return r.spin_until(step, timeout)

    def close(self) -> None:
        self.rig.close()
        self.node.destroy_node()


def sim_time_report(reports) -> dict:
    """The values of the last report, checked to be in simulated time."""
    stamp_msg, status = reports[-1]
    values = {kv.key: kv.value for kv in status.values}
    # the node's 1 Hz report comes every simulated second: 200 states per report
    assert float(values["input_rate_hz"]) == pytest.approx(200.0, rel=0.05), values
    assert stamp_msg.sec < 1e6      # stamped in simulated time, not the epoch
    assert float(values["latency_median_us"]) > 0.0
    return values


def test_node_rates_in_sim_time(context, namespace):
    """armdyn_node with use_sim_time: /diagnostics' input rate in simulated time is the sim's
    publish rate, although the lockstep sim runs far slower than real time here."""
    both = NodeOnSim(context, namespace, use_sim_time=True)
    try:
        assert both.answer_until(lambda: len(both.reports()) >= 3)
        sim_time_report(both.reports())
        # the input status: fresh, in simulated time
        name = f"{both.node.get_fully_qualified_name()}: joint_states input"
        (status,) = [s for s in both.rig.diagnostics[-1].status if s.name == name]
        assert status.level == status.OK
    finally:
        both.close()


def test_cli_switches_the_node_to_sim_time(context, namespace):
    """``armdyn param set NODE use_sim_time true`` on a running node: from then on its
    reports are in simulated time."""
    both = NodeOnSim(context, namespace, use_sim_time=False)
    try:
        assert both.answer_until(lambda: len(both.reports()) >= 1)
        assert both.reports()[-1][0].sec > 1e6      # wall clock (the epoch)
        cli = subprocess.Popen([executable("armdyn"), "param", "set",
                                both.node.get_fully_qualified_name(), "use_sim_time", "true"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert both.answer_until(lambda: cli.poll() is not None)
        out, err = cli.communicate()
        assert cli.returncode == 0, err
        count = len(both.rig.diagnostics)
        assert both.answer_until(lambda: len(both.reports(count)) >= 3)
        sim_time_report(both.reports(count))
    finally:
        both.close()


# ------------------------------------------------------------------ end to end


class SlowLoop:
    """The real armdyn_sim (UR5e, config/ur5e.yaml without dry friction, whose stiction band
    would stop the arm short of the target) and, in this process, the demo's computed-torque
    law (8 Hz, the sim's own model) answering each joint_states only after five publish
    periods of wall time: a controller at a fifth of the publish rate."""

    def __init__(self, tmp, lockstep: bool):
        self.bundled = plots.load_bundled("ur5e", CONFIG)
        self.ns = f"/slow_{uuid.uuid4().hex[:8]}"
        self.start = np.array(MOTIONS["ur5e"].start)
        self.target = self.start + np.array([0.1, -0.1, 0.1, 0.0, 0.0, 0.0])
        self.period = 1.0 / 500.0
        start = ",".join(repr(float(v)) for v in self.start)
        argv = [executable("armdyn_sim"), "--ros-args", "--params-file",
                str(self.bundled.yaml_path), "-r", f"__ns:={self.ns}",
                "-r", f"/clock:={self.ns}/clock", "-p", f"initial_positions:=[{start}]",
                "-p", "publish_rate:=500.0", "-p", f"lockstep:={'true' if lockstep else 'false'}",
                "-p", "lockstep.timeout:=30.0", "-p", "command_timeout:=0.0"]
        for joint in self.bundled.robot.joint_names:
            argv += ["-p", f"friction.{joint}.coulomb:=0.0", "-p", f"friction.{joint}.static:=0.0"]
        self.child = Child("armdyn_sim", argv, tmp / "sim.log", ROOT)
        self.controller = ComputedTorque(self.bundled.dynamics)
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(f"slow_{uuid.uuid4().hex[:6]}", namespace=self.ns,
                                      context=self.context)
        self.states: list[JointState] = []
        self.pub = self.node.create_publisher(Float64MultiArray, f"{self.ns}/armdyn_sim/effort_command",
                                              RELIABLE)
        self.node.create_subscription(JointState, f"{self.ns}/joint_states", self._record,
                                      RELIABLE)
        self.node.create_subscription(JointState, f"{self.ns}/joint_states", self._control,
                                      QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def _record(self, msg: JointState) -> None:
        """Each state once: before the first command the sim resends its first state (same stamp)."""
        if not self.states or stamp(msg) != stamp(self.states[-1]):
            self.states.append(msg)

    def _control(self, msg: JointState) -> None:
        time.sleep(5 * self.period)   # the deliberately slow controller
        tau = self.controller(np.asarray(msg.position), np.asarray(msg.velocity), self.target,
                              np.zeros(6), np.zeros(6))
        self.pub.publish(Float64MultiArray(data=tau.tolist()))

    def run(self, seconds: float) -> np.ndarray:
        """Spin until ``seconds`` of the sim's stamps have passed; the error |q - target| per
        state (rad, max over joints)."""
        deadline = time.monotonic() + 60 + 10 * seconds
        while not self.states or stamp(self.states[-1]) - stamp(self.states[0]) < seconds:
            assert time.monotonic() < deadline, "the sim did not advance"
            assert self.child.alive(), self.child.tail()
            self.executor.spin_once(timeout_sec=0.02)
        return np.array([np.abs(np.asarray(m.position) - self.target).max() for m in self.states])

    def close(self) -> None:
        self.child.stop()
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.mark.parametrize("lockstep", [True, False], ids=["lockstep", "real_time"])
def test_a_controller_at_a_fifth_of_the_rate(tmp_path, lockstep):
    loop = SlowLoop(tmp_path, lockstep)
    try:
        errors = loop.run(2.0)
    finally:
        loop.close()
    stamps = np.array([stamp(m) for m in loop.states])
    late = errors[stamps - stamps[0] >= 1.5]
    print(f"lockstep={lockstep}: {len(errors)} states, error at start {errors[0]:.3f} rad, "
          f"max over the last 0.5 s {late.max():.3g} rad")
    if lockstep:
        # every state answered: the loop converges on the 0.1 rad step (the sim's viscous
        # friction, which the law does not cancel, slows the wrist's last millirad)
        assert np.allclose(np.diff(stamps), loop.period, atol=1e-9)
        assert late.max() < 0.01, late.max()
        assert np.abs(loop.states[-1].velocity).max() < 0.05
    else:
        # the same controller, 10 ms late and held 10 ms: it loses the arm
        assert errors.max() > 0.5, errors.max()


@pytest.mark.parametrize("params", [{}, {"publish_clock": True}, {"lockstep": True}],
                         ids=["real_time", "publish_clock", "lockstep"])
def test_clock_and_diagnostics_publishers_as_documented(context, namespace, params):
    """/clock with publish_clock or lockstep (docs/interfaces.md, table "armdyn_sim lockstep");
    never the clock without them. /diagnostics always (the controller's status), with the
    lockstep status in it only with lockstep."""
    r = Rig(context, namespace, **{"lockstep": False, **params})
    try:
        def topics():
            return {name for name, _ in r.probe.get_publisher_names_and_types_by_node(
                "armdyn_sim", namespace)}
        want = {"/diagnostics"}
        if params:
            want.add(f"{namespace}/clock")
        assert r.spin_until(lambda: want <= topics() and f"{namespace}/joint_states" in topics())
        assert {f"{namespace}/clock", "/diagnostics"} & topics() == want
    finally:
        r.close()
