"""armdyn_sim: a simulated arm in real time, standing in for a robot (docs/interfaces.md).

Integrates the same model and friction as armdyn_node (``core.simulation.simulator.Stepper``,
``simulation.integrator`` at ``simulation.time_step``) against the wall clock
and publishes ``joint_states``; takes joint efforts on ``~/effort_command``.

Parameters: the model parameters of armdyn_node (``robot_description``,
``urdf_path``, ``joints``, ``gravity``, ``payload.*``, ``friction.<joint>.*``,
``simulation.time_step``, ``simulation.integrator``; declared and checked by
``ros.params.NodeParameters``, so runtime changes of gravity, payload, friction or
the integrator apply to the running simulation, keeping its state), plus

* ``initial_positions`` (rad or m, in ``joints`` order; empty = 0 clipped into
  the joint limits) — the state at start, at rest;
* ``publish_rate`` (Hz, default 500) — rate of ``joint_states`` and of the
  wall-clock timer that advances the simulation;
* ``command_timeout`` (s, default 0.1) — an effort command older than this
  is stale: the controller takes over (zero efforts with ``controller.mode``
  none); 0 = commands never expire;
* ``publish_clock``, ``lockstep``, ``lockstep.timeout`` — ``/clock`` and stamps in
  simulated time, and a sim that waits for its controller (``sim.lockstep``).

Behaviour:

* **Time.** Each timer tick advances the simulation by whole steps of
  ``simulation.time_step`` up to the wall time elapsed since start, so the
  published state lags the wall clock by less than one step.  If the process
  falls more than 0.1 s behind (a stall) the missing time is skipped, not
  caught up: the simulation then runs slower than real time.
* **joint_states** (sensor_msgs/JointState, reliable, depth 10): stamp = the
  node clock at publication, names = the model joints, then its mimic joints
  (position multiplier·q + offset, velocity multiplier·q̇, effort 0), position,
  velocity, and effort = the motor effort in force (the command; when there is
  none or it is stale, the controller's effort of the last step, or zeros with
  ``controller.mode`` none), the one applied over the steps that led to this
  state: the torque the motors apply, which is what a real arm's joint torque
  sensors report (an external wrench or friction is not in it; gravity
  compensation is in it when the controller or a command supplies it).  So
  armdyn_node's estimation sees a push through ``~/external_wrench`` as
  τ_ext = Jᵀw, and a payload set here but not on the node as a load.
* **~/effort_command** (std_msgs/Float64MultiArray, ``joints`` order, N·m or
  N, as ros2_control's effort controllers publish it): applied from the next
  step on and held until replaced.  A message of the wrong length or with
  NaN/Inf is rejected (the previous command stays); the first rejection of
  each kind is logged as a warning, later ones only counted (``rejected``).
* **Controller** (``controller.*``, ``~/joint_trajectory``; see
  ``controller.py``): with ``controller.mode`` hold (the default) a
  computed-torque PD holds the initial pose, follows ``~/joint_trajectory``
  and holds its last point, and takes over where the arm is when effort
  commands stop.
* **Contact** (parameters ``contact.surfaces``, ``contact.<surface>.point``,
  ``.normal``, ``.friction``, ``contact.frames``, as armdyn_node; needs
  ``stick_slip``): the planes the arm touches, changeable at runtime (the
  running simulation keeps its state).  ``~/contacts``
  (armdyn_interfaces/ContactArray, reliable, depth 10) goes out with every
  joint_states message, same stamp, frame_id = base frame: every (frame,
  surface) pair, state and force of the last step (BY the surface ON the
  robot, base axes), position and gap now; empty without surfaces.
* **~/external_wrench** (geometry_msgs/WrenchStamped, the node's
  convention: BY the environment ON the robot, at the origin of
  ``header.frame_id`` ("" = tip frame) in its axes; QoS
  ``qos.external_wrench``, reliable by default): applies from the next step
  until replaced; all zeros clear it.  A bad one (unknown frame, NaN) is
  rejected and counted like a bad command.
* **/diagnostics** (``sim_health``): status ``<node>: simulation`` with the
  contact solver's fallback count and whether the simulation holds its last
  finite state (a step whose numbers stopped being finite is not taken).
* The model comes from ``robot_description`` or ``urdf_path`` (absolute or
  relative to the working directory, the ``--params-file`` folders or the
  package's config/, as armdyn_node), else from the ``robot_description``
  topic (transient local); until then nothing is published.
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from armdyn_interfaces.msg import ContactArray
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ..wire.contacts import ContactArrayWriter
from ..wire.messages import JointStateWriter, external_wrench
from ..core.simulation.simulator import Stepper, contact_scene
from .sim_health import SimHealth
from ..core.settings import ModelSnapshot, build_settings
from ..ros.graph_checks import warn_if_name_taken
from ..ros.model_source import ModelSource
from ..ros.spin import run_main
from .controller import SimController
from .lockstep import SimSync, steady_clock

#: the longest wall-time gap one timer tick catches up (s); more is skipped
MAX_CATCH_UP = 0.1


class SimNode(Node):
    """The simulated arm; construction fails with ``ValueError`` naming the cause of a bad setup."""

    def __init__(self, node_name: str = "armdyn_sim", **kwargs):
        super().__init__(node_name, **kwargs)
        self.rejected = 0
        self._warned: set[str] = set()
        self._command: np.ndarray | None = None
        self._command_time = 0.0
        self._effort = np.zeros(0)
        self._stepper: Stepper | None = None
        self._writer: JointStateWriter | None = None
        self._contacts_writer: ContactArrayWriter | None = None
        self._wrenches: tuple = ()
        self._lock = threading.Lock()
        self.declare_parameter("initial_positions", Parameter.Type.DOUBLE_ARRAY,
                               ParameterDescriptor(
                                   description="start positions in joints order, rad or m "
                                               "(unset or [] = 0 clipped into the joint limits)",
                                   read_only=True))
        self.declare_parameter("publish_rate", 500.0, ParameterDescriptor(
            description="rate of joint_states and of the simulation timer, Hz", read_only=True,
            floating_point_range=[FloatingPointRange(from_value=0.1, to_value=10000.0)]))
        self.declare_parameter("command_timeout", 0.1, ParameterDescriptor(
            description="an effort command older than this is stale and the controller "
                        "takes over (zeros with controller.mode none), s (0 = never)",
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=1e6)]))
        # the joint controller (controller.py): hold / ~/joint_trajectory when no command is in force
        self.controller = SimController(self, lambda: self._stepper)
        # publish_clock, lockstep, lockstep.timeout (sim/lockstep.py); in lockstep a command's
        # age counts in simulated time
        self.sync = SimSync(self, self.step_period, self._publish_state,
                            lambda: self._sub.get_publisher_count())
        self._command_clock = (time.monotonic if self.sync.lockstep is None
                               else self.sync.clock.seconds)
        self.model = ModelSource(self, on_model=self._on_model, on_settings=self._on_settings)
        self.params = self.model.params
        self.add_on_set_parameters_callback(self._check_contacts)
        self._pub = self.create_publisher(JointState, "joint_states", QoSProfile(
            depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self._contacts_pub = self.create_publisher(ContactArray, "~/contacts", QoSProfile(
            depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self._sub = self.create_subscription(Float64MultiArray, "~/effort_command",
                                             self._on_command, 10)
        reliability = (ReliabilityPolicy.RELIABLE
                       if self.params.value("qos.external_wrench") == "reliable"
                       else ReliabilityPolicy.BEST_EFFORT)
        self._wrench_sub = self.create_subscription(
            WrenchStamped, "~/external_wrench", self._on_external_wrench,
            QoSProfile(depth=10, reliability=reliability))
        if not self.model.start():
            self.get_logger().info(f"waiting for the robot model on topic "
                                   f"{self.model.description_sub.topic_name}")
        rate = self.get_parameter("publish_rate").value
        # a steady clock: the sim is the clock source, whatever use_sim_time says
        self._timer = self.create_timer(1.0 / rate, self._tick, clock=steady_clock())
        self.health = SimHealth(self.get_fully_qualified_name())   # sim_health.py
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._diag_timer = self.create_timer(1.0 / self.params.value("diagnostics.rate_hz"),
                                             self._publish_health, clock=steady_clock())
        warn_if_name_taken(self)   # a few looks after discovery: two sims with one name

    # -------------------------------------------------------------- model
    def _on_model(self, snapshot: ModelSnapshot) -> None:
        """A new model: a new simulation at the initial positions, at rest."""
        robot, source = snapshot.robot, snapshot.source
        start = self.params.value("initial_positions")
        stepper = self._make_stepper(snapshot)
        if start is not None and len(start) > 0:
            try:
                stepper.reset(list(start))
            except ValueError as exc:
                raise ValueError(f"initial_{exc}") from None
        with self._lock:
            self._stepper = stepper
            self._writer = JointStateWriter(robot, "", mimic=True)   # the fingers too, as drivers
            self._contacts_writer = ContactArrayWriter(robot.base_frame)
            self._start = time.monotonic()
            self._command = None
            self._effort = np.zeros(stepper.dynamics.n)
            self.controller.new_model(stepper)
            if self.sync.lockstep is not None:
                self.sync.lockstep.reset(1.0 / self.get_parameter("publish_rate").value,
                                         stepper.time_step)
        self.get_logger().info(
            f"simulating '{robot.name}' from {source}: joints [{', '.join(robot.joint_names)}], "
            f"{stepper.integrator} at {stepper.time_step * 1e3:g} ms")

    def _make_stepper(self, snapshot: ModelSnapshot) -> Stepper:
        s = snapshot.settings
        return Stepper(snapshot.make_dynamics(), s.integrator, s.time_step,
                       wrenches=self._wrenches, contact_surfaces=s.contact_surfaces,
                       contact_frames=s.contact_frames)

    def _on_settings(self, snapshot: ModelSnapshot) -> None:
        """After an accepted parameter change: same state, new dynamics/integrator."""
        if self._stepper is None:
            return
        with self._lock:
            old = self._stepper
            # a surface set at the current state is checked there (no start below a plane)
            stepper = self._make_stepper(snapshot)
            stepper.reset(old.positions, old.velocities)
            try:
                stepper.set_contacts(snapshot.settings.contact_surfaces,
                                     snapshot.settings.contact_frames)
            except ValueError as exc:  # the arm moved below the new plane since the check
                self.get_logger().error(f"contact parameters not applied: {exc}; keeping "
                                        f"the previous surfaces")
                stepper.set_contacts(old.scene.surfaces if old.scene else (),
                                     old.scene.frames if old.scene else ())
            stepper.time = old.time
            self._stepper = stepper
            self.controller.new_dynamics(stepper)

    def _check_contacts(self, params: list[Parameter]) -> SetParametersResult:
        """Refuse contact parameters (or an integrator) the running simulation cannot take.

        A surface that puts a contact point more than 1e-6 m below it now, or
        surfaces with a smooth integrator (contact needs ``stick_slip``).
        """
        stepper = self._stepper
        if (stepper is None or self.params.declaring or not any(
                p.name.startswith("contact.") or p.name == "simulation.integrator"
                for p in params)):
            return SetParametersResult(successful=True)
        values = self.params.values()
        values.update({p.name: p.value for p in params})
        try:
            settings = build_settings(values, stepper.dynamics.robot)
            contact_scene(stepper.dynamics, settings.contact_surfaces, settings.contact_frames,
                          settings.integrator, stepper.positions)
        except (ValueError, TypeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------ inputs
    def _reject(self, kind: str, text: str, topic: str = "~/effort_command") -> None:
        self.rejected += 1
        if kind not in self._warned:
            self._warned.add(kind)
            self.get_logger().warning(f"{topic} rejected: {text} (logged once; "
                                      "later rejections are only counted)")

    def _on_external_wrench(self, msg: WrenchStamped) -> None:
        """The wrench in force from the next step on; zeros clear it."""
        stepper = self._stepper
        if stepper is None:
            self._reject("wrench_no_model", "no robot model loaded yet", "~/external_wrench")
            return
        try:
            wrench = external_wrench(msg, stepper.dynamics.robot)
        except ValueError as exc:
            self._reject("wrench", str(exc), "~/external_wrench")
            return
        wrenches = () if not any(wrench.wrench) else (wrench,)
        with self._lock:
            self._wrenches = wrenches
            self._stepper.set_wrenches(wrenches)

    def _on_command(self, msg: Float64MultiArray) -> None:
        stepper = self._stepper
        if stepper is None:
            self._reject("no_model", "no robot model loaded yet")
            return
        values = np.asarray(msg.data, dtype=float)
        n = stepper.dynamics.n
        if values.size != n:
            self._reject("length", f"expected {n} efforts (joints "
                                   f"{', '.join(stepper.dynamics.robot.joint_names)}), "
                                   f"got {values.size}")
            return
        if not np.isfinite(values).all():
            self._reject("nan", "NaN or Inf effort")
            return
        with self._lock:
            self._command = values
            self._command_time = self._command_clock()
        if self.sync.lockstep is not None:
            self.sync.lockstep.commanded()

    def command_in_force(self, now: float) -> np.ndarray | None:
        """The command, or None when there is none or it is older than command_timeout."""
        timeout = self.get_parameter("command_timeout").value
        command = self._command
        if command is None or (timeout > 0.0 and now - self._command_time > timeout):
            return None
        return command

    # -------------------------------------------------------------- timer
    def _tick(self) -> None:
        if self.sync.lockstep is not None:
            self.sync.lockstep.advance_if_due(time.monotonic())
            return
        with self._lock:
            stepper = self._stepper
            if stepper is None:
                return
            now = time.monotonic()
            h = stepper.time_step
            behind = now - self._start - stepper.time
            if behind > MAX_CATCH_UP:  # a stall: skip the time instead of catching it up
                self._start += behind - MAX_CATCH_UP
                behind = MAX_CATCH_UP
            command = self.command_in_force(now)
            steps = math.floor(behind / h + 1e-9)
            if steps > 0:   # the command, or the controller's effort step by step
                q, qd, effort = self._advance(stepper, command, steps)
                self._effort = effort
            elif self.sync.clock is not None:
                return   # in sim time a state is published once
            else:
                q, qd = stepper.positions, stepper.velocities
                effort = self._effort if command is None else command
            if self.sync.clock is None:
                stamp = self.get_clock().now().to_msg()
            else:
                stamp = self.sync.clock.advance(steps * h)
            self.controller.stamped(stamp.sec + 1e-9 * stamp.nanosec, stepper.time)
            out = self._state_messages(stamp, q, qd, effort, stepper)
        self._publish_state(*out)

    def _state_messages(self, stamp, q, qd, effort, stepper) -> tuple:
        return self._writer.fill(stamp, q, qd, effort), self._contacts_writer.fill(
            stamp, stepper.contacts)

    def _publish_state(self, msg: JointState, contacts: ContactArray) -> None:
        self._pub.publish(msg)
        self._contacts_pub.publish(contacts)

    def step_period(self, steps: int) -> tuple | None:
        """Lockstep: advance ``steps`` steps under the command in force (or the controller's
        efforts), publish the state and return the messages (None without a model)."""
        with self._lock:
            stepper = self._stepper
            if stepper is None:
                return None
            clock = self.sync.clock
            command = self.command_in_force(clock.seconds())
            q, qd, effort = self._advance(stepper, command, steps)
            self._effort = effort
            stamp = clock.advance(steps * stepper.time_step)
            self.controller.stamped(stamp.sec + 1e-9 * stamp.nanosec, stepper.time)
            out = self._state_messages(stamp, q, qd, effort, stepper)
        self._publish_state(*out)
        return out


    def _advance(self, stepper, command, steps: int):
        """``controller.advance``; a step that stopped being finite is not taken: the stepper
        holds its last finite state and /diagnostics says so (``sim_health``)."""
        try:
            out = self.controller.advance(stepper, command, steps)
        except ValueError as exc:
            self.health.held(str(exc))
            self._start += steps * stepper.time_step   # the held time is skipped
            return (stepper.positions, stepper.velocities,
                    self._effort if command is None else command)
        self.health.moved()
        return out

    def _publish_health(self) -> None:
        with self._lock:
            stepper = self._stepper
            report = self.health.report(self.get_clock().now().to_msg(),
                                        None if stepper is None else stepper.solver)
        self._diag_pub.publish(report)


def main(args=None) -> int:
    """Console entry point: Ctrl-C or SIGTERM stop it with exit code 0 and no traceback."""
    return run_main(SimNode, "armdyn_sim", args)


if __name__ == "__main__":
    raise SystemExit(main())
