"""Sim time and lockstep for armdyn_sim: ``/clock``, simulated stamps, and a sim that waits.

Parameters (declared by ``SimSync``; read once at start):

* ``publish_clock`` (bool, default false) — publish ``/clock`` (rosgraph_msgs/Clock) and stamp
  ``joint_states`` and ``~/contacts`` with the simulated time: seconds simulated since the sim
  started (across model reloads; the first state is one step or period after 0).  Nodes with
  ``use_sim_time: true`` then run on the sim's clock.
* ``lockstep.enabled`` (bool, default false; implies ``publish_clock``; ``-p lockstep:=true`` at
  start is the same, see ``_short_form``) — after publishing the state of
  a period (``1/publish_rate`` s, a whole number of ``simulation.time_step`` steps, at least
  one), the sim advances to the next period only when an ``~/effort_command`` has arrived
  after that publish — or, when none has arrived for ``lockstep.timeout`` s of wall time, with
  the last command, counting a miss.  Without a controller the sim thus waits
  ``lockstep.timeout`` once and then runs in real time (every period a miss) until a command
  comes.  Before the first command (after the start or a new model) it waits as long as an
  ``~/effort_command`` publisher is matched (a controller still being discovered), sending the
  first state again every 0.2 s (same stamp): answer each stamp once.  It never runs ahead of
  the wall clock (a fast controller gives real time, a slow one a slower sim); after a stall
  of more than 0.1 s the sim skips that wall time instead of racing to catch it up.  In
  lockstep ``command_timeout`` counts in simulated time (a command older than that much
  simulated time gives zero efforts).
* ``lockstep.timeout`` (s of wall time, default 1.0, > 0; runtime-settable).

In lockstep the sim publishes on ``/diagnostics`` (diagnostic_msgs/DiagnosticArray, 1 Hz of
wall time) a status ``<sim fully qualified name>: lockstep``: ``periods``, ``missed`` (periods
advanced after the timeout), ``simulated_time``, ``real_time_factor`` (simulated over wall time
in the last report period); level WARN when periods were missed in that period.

``/clock`` is an absolute name: run one clock per ROS domain, or remap it per robot
(``-r /clock:=/robot1/clock`` on the sim and on the nodes that follow it).
"""

from __future__ import annotations

import time

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg

#: the longest wall-time lag (s) the lockstep sim catches up; more is skipped (as in real time)
MAX_CATCH_UP = 0.1
DIAGNOSTICS_PERIOD = 1.0   # s of wall time between two lockstep reports
RESEND = 0.2   # s of wall time between two sends of the first state while no command came
#: /clock: keep-last 1 (what rclpy's and rclcpp's time sources ask for), reliable (matches both
#: reliable and best-effort subscribers)
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)


def steady_clock() -> Clock:
    """A steady (wall) clock for timers that must run whatever ``use_sim_time`` says."""
    return Clock(clock_type=ClockType.STEADY_TIME)


class SimClock:
    """The simulated time (integer ns since the sim started) and its ``/clock`` publisher."""

    def __init__(self, node):
        self.ns = 0
        self._pub = node.create_publisher(ClockMsg, "/clock", CLOCK_QOS)
        self._msg = ClockMsg()

    def seconds(self) -> float:
        return self.ns * 1e-9

    def advance(self, seconds: float) -> Time:
        """Add ``seconds``, publish ``/clock``; returns the new time as a stamp."""
        self.ns += int(round(seconds * 1e9))
        stamp = Time(sec=self.ns // 1_000_000_000, nanosec=self.ns % 1_000_000_000)
        self._msg.clock = stamp
        self._pub.publish(self._msg)
        return stamp


class Lockstep:
    """When the lockstep sim advances (module doc).

    ``step(steps)`` advances and publishes, returning what it published; ``publish(*out)``
    publishes that again; ``controllers()`` counts the ``~/effort_command`` publishers
    matched.  The first period after ``reset`` needs no command.  Before the first command
    the sim waits as long as a publisher is matched (a controller being discovered), else
    ``lockstep.timeout``, and sends the state it waits on again every ``RESEND`` s (same
    stamp), so that a controller whose subscription is discovered after the first
    publication still gets it (a reliable sample sent before the subscriber matched the sim
    is otherwise repaired only at the next DDS heartbeat, seconds later).  Once timed out,
    the sim advances by the whole periods the wall clock is ahead and publishes that state
    (real time, each period a miss) until a command comes.  Wall times are ``time.monotonic()`` s; ``period`` s and ``steps`` per
    period.
    """

    def __init__(self, step, publish, controllers, timeout: float):
        self._step = step
        self._publish = publish
        self._controllers = controllers
        self._last = None
        self._sent = 0.0
        self.started = False   # a command has come since the reset
        self.timeout = float(timeout)
        self.period = 0.0
        self.steps = 0
        self.periods = 0
        self.missed = 0
        self.answered = False
        self.last_command = self.origin = time.monotonic()
        self.elapsed = 0.0   # simulated s since ``origin`` (the wall time of the pacing)

    def reset(self, period: float, time_step: float) -> None:
        """A new model (or start): waiting for the first command, pacing from now."""
        self.steps = max(1, int(round(period / time_step)))
        self.period = self.steps * time_step
        self.answered = True
        self.started = False
        self._last = None
        self.last_command = self.origin = time.monotonic()
        self.elapsed = 0.0

    def commanded(self) -> None:
        """An accepted ``~/effort_command``: it answers the state last published."""
        now = time.monotonic()
        self.answered = self.started = True
        self.last_command = now
        self.advance_if_due(now)

    def advance_if_due(self, now: float) -> None:
        """Advance one period when answered (or timed out) and the wall clock has caught up."""
        if self.steps == 0:
            return
        if not (self.answered or now - self.last_command >= self.timeout
                and (self.started or self._controllers() == 0)):
            if not self.started and self._last is not None and now - self._sent >= RESEND:
                self._publish(*self._last)
                self._sent = now
            return
        behind = now - self.origin - self.elapsed
        if behind < 0.5 * self.period:   # the next state is not due yet (the timer comes back)
            return
        if behind > MAX_CATCH_UP + self.period:   # a stall: skip the wall time
            self.origin += behind - MAX_CATCH_UP - self.period
            behind = MAX_CATCH_UP + self.period
        # answered: one period; timed out: as many as the wall clock is ahead, in one state (as
        # in real time, rather than a burst of states the subscribers' queues may drop)
        count = 1 if self.answered else max(1, int(behind / self.period + 0.5))
        if not self.answered:
            self.missed += count
        self.answered = False
        self.periods += count
        self.elapsed += count * self.period
        self._last = self._step(count * self.steps)
        self._sent = now


def _short_form(node) -> bool:
    """The value of ``lockstep`` given at start (``-p lockstep:=true``), else False.

    ``lockstep`` is read once as the short form of ``lockstep.enabled`` and then
    undeclared: a parameter ``lockstep`` beside ``lockstep.timeout`` could not be
    written by ``ros2 param dump`` (its YAML nests ``lockstep.timeout`` under
    ``lockstep``), so the node holds the two as ``lockstep.enabled`` and
    ``lockstep.timeout`` and a dump starts the sim again as it was.
    """
    node.declare_parameter("lockstep", False, ParameterDescriptor(
        description="short form of lockstep.enabled, read at start"))
    value = bool(node.get_parameter("lockstep").value)
    node.undeclare_parameter("lockstep")
    return value


class SimSync:
    """armdyn_sim's clock parameters, ``/clock`` and the lockstep (module doc)."""

    def __init__(self, node, step, publish, controllers):
        self._node = node
        node.declare_parameter("publish_clock", False, ParameterDescriptor(
            description="publish /clock (rosgraph_msgs/Clock) and stamp joint_states and "
                        "~/contacts in simulated time", read_only=True))
        node.declare_parameter("lockstep.enabled", _short_form(node), ParameterDescriptor(
            description="advance one publish period only after an ~/effort_command answered "
                        "the last published state, or after lockstep.timeout with the last "
                        "command (a miss); implies publish_clock ('lockstep' at start is the "
                        "same)", read_only=True))
        node.declare_parameter("lockstep.timeout", 1.0, ParameterDescriptor(
            description="wall time without an effort command after which the lockstep sim "
                        "advances with the last command (counted as missed), s",
            floating_point_range=[FloatingPointRange(from_value=1e-3, to_value=3600.0)]))
        self.lockstep: Lockstep | None = None
        self.clock: SimClock | None = None
        locked = bool(node.get_parameter("lockstep.enabled").value)
        if locked or node.get_parameter("publish_clock").value:
            self.clock = SimClock(node)
        if locked:
            self.lockstep = Lockstep(step, publish, controllers,
                                     node.get_parameter("lockstep.timeout").value)
            node.add_post_set_parameters_callback(self._on_parameters)
            self._diagnostics = node.create_publisher(DiagnosticArray, "/diagnostics", 10)
            self._reported = (time.monotonic(), 0.0, 0)
            node.create_timer(DIAGNOSTICS_PERIOD, self._report, clock=steady_clock())

    def _on_parameters(self, params) -> None:
        """After an accepted change (a post-set callback): the new ``lockstep.timeout``."""
        for p in params:
            if p.name == "lockstep.timeout":
                self.lockstep.timeout = float(p.value)

    def _report(self) -> None:
        lock = self.lockstep
        now = time.monotonic()
        then, simulated, missed = self._reported
        factor = (self.clock.seconds() - simulated) / max(now - then, 1e-9)
        self._reported = (now, self.clock.seconds(), lock.missed)
        level, text = ((DiagnosticStatus.WARN, "periods advanced without an effort command "
                        "(lockstep.timeout)") if lock.missed > missed
                       else (DiagnosticStatus.OK, "ok"))
        values = [("periods", str(lock.periods)), ("missed", str(lock.missed)),
                  ("simulated_time", f"{self.clock.seconds():.3f}"),
                  ("real_time_factor", f"{factor:.3f}")]
        node = self._node
        array = DiagnosticArray(status=[DiagnosticStatus(
            level=level, name=f"{node.get_fully_qualified_name()}: lockstep",
            hardware_id=node.get_name(), message=text,
            values=[KeyValue(key=k, value=v) for k, v in values])])
        array.header.stamp = node.get_clock().now().to_msg()
        self._diagnostics.publish(array)
