"""armdyn_sim's joint controller: hold a pose, follow ``~/joint_trajectory``, step aside for efforts.

A real arm under ros2_control has a controller that holds it and follows a
JointTrajectory; this is the simulated arm's.  Parameters (changeable at
runtime):

* ``controller.mode`` (``hold`` default | ``none``): ``hold`` runs the
  computed-torque PD below; ``none`` applies ``~/effort_command`` only (zeros
  when there is none or it is stale), as in the first two rounds.
* ``controller.frequency`` (Hz, default 5): the natural frequency f of the
  closed loop.  Each joint's error e = q_d − q obeys ë + 2ζω ė + ω² e = 0 with
  ω = 2πf (Kp = ω², Kd = 2ζω, in 1/s² and 1/s), so a disturbance dies out in
  about 1/(ζω) s and a static load τ deflects the arm by about M⁻¹τ/ω².
* ``controller.damping_ratio`` (ζ, default 1 = critically damped: no
  overshoot).

The law, with the sim's own model (gravity, payload, friction as simulated)::

    τ = M(q) a + C(q, q̇) q̇ + G(q) + F(q̇, a),   a = q̈_d + Kd (q̇_d − q̇) + Kp (q_d − q)

evaluated at every simulation step (``simulation.time_step``) and clipped to
the URDF effort limits; a clipped step is counted per joint (``saturated``) in
the sim's /diagnostics status ``<node>: controller``.  Without a model error
the arm then follows the reference exactly up to the discretisation; an
external wrench on the sim (``~/external_wrench``) is a disturbance it
resists with stiffness M ω².

What it holds or follows (``SimController``):

* at start (and after a new model): the initial pose;
* a ``~/joint_trajectory`` (trajectory_msgs/JointTrajectory, every model joint
  named, in any order; extra joints ignored): followed from the arm's state
  when it arrives (or at ``header.stamp`` when set: its time_from_start counts
  from that stamp, on the clock that stamps joint_states), then its last point
  is held.  The points are joined by quintic polynomials when they give
  accelerations, cubic ones when they give velocities, else cubic ones with the
  velocity at an inner point the mean of the two adjacent segments' slopes
  (zero at the last point); the first segment starts from the arm's position
  and velocity at the start.  A first point at time 0 is reached at once (a
  step the controller pulls the arm through, saturating if it is far).  A new
  trajectory replaces the one being followed.  A bad one (joint names, sizes,
  NaN, times not increasing) is rejected and counted, the previous reference
  stays; so is one that arrives while effort commands are in force, or with
  ``controller.mode`` none;
* while ``~/effort_command`` messages arrive (none stale: ``command_timeout``)
  they are the efforts and the controller steps aside (a trajectory being
  followed is dropped); when they stop, it holds the arm where it is at that
  step (position now, zero velocity): no step in position;
* ``controller.mode`` changed to ``hold`` at runtime: holds where the arm is.
"""

from __future__ import annotations

import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from trajectory_msgs.msg import JointTrajectory

from ..core.dynamics.rigid_body import Dynamics
from ..wire.trajectory import trajectory_arrays

MODES = ("hold", "none")
#: seconds between two /diagnostics reports of the controller
REPORT_PERIOD = 1.0
#: most points a trajectory may have
MAX_POINTS = 100_000


# ------------------------------------------------------------ reference (ROS-free)
class Reference:
    """q_d(t), q̇_d(t), q̈_d(t) (model order) from knots joined by polynomials of degree <= 5.

    ``times`` (k,) s from the reference's start (increasing, the first may be
    0), ``positions`` (k, n), ``coeffs`` (k-1, 6, n): segment i is
    Σ_j coeffs[i, j] (t − times[i])^j.  Before the first knot: the first knot;
    after the last: its position, at rest.
    """

    def __init__(self, times: np.ndarray, positions: np.ndarray, coeffs: np.ndarray):
        self.times = np.asarray(times, dtype=float)
        self.positions = np.asarray(positions, dtype=float)
        self.coeffs = coeffs

    @classmethod
    def quintic(cls, times, positions, velocities, accelerations) -> "Reference":
        """Quintic Hermite segments: position, velocity and acceleration match at every knot."""
        times = np.asarray(times, dtype=float)
        p0, p1 = positions[:-1], positions[1:]
        v0, v1 = velocities[:-1], velocities[1:]
        a0, a1 = accelerations[:-1], accelerations[1:]
        T = np.diff(times)[:, None]
        d = p1 - p0
        coeffs = np.stack([
            p0, v0, a0 / 2.0,
            (20 * d - (8 * v1 + 12 * v0) * T - (3 * a0 - a1) * T ** 2) / (2 * T ** 3),
            (-30 * d + (14 * v1 + 16 * v0) * T + (3 * a0 - 2 * a1) * T ** 2) / (2 * T ** 4),
            (12 * d - 6 * (v1 + v0) * T - (a0 - a1) * T ** 2) / (2 * T ** 5)], axis=1)
        return cls(times, positions, coeffs)

    @classmethod
    def cubic(cls, times, positions, velocities) -> "Reference":
        """Cubic Hermite segments: position and velocity match at every knot."""
        times = np.asarray(times, dtype=float)
        p0, p1 = positions[:-1], positions[1:]
        v0, v1 = velocities[:-1], velocities[1:]
        T = np.diff(times)[:, None]
        d = p1 - p0
        zero = np.zeros_like(p0)
        coeffs = np.stack([p0, v0, (3 * d - (2 * v0 + v1) * T) / T ** 2,
                           (-2 * d + (v0 + v1) * T) / T ** 3, zero, zero], axis=1)
        return cls(times, positions, coeffs)

    @classmethod
    def hold(cls, positions) -> "Reference":
        q = np.atleast_2d(np.asarray(positions, dtype=float))
        return cls(np.zeros(1), q, np.zeros((0, 6, q.shape[1])))

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_d, q̇_d, q̈_d) at ``t`` s from the start."""
        times = self.times
        if t <= times[0] or t >= times[-1]:
            q = self.positions[0] if t <= times[0] else self.positions[-1]
            return q, np.zeros_like(q), np.zeros_like(q)
        i = int(np.searchsorted(times, t, side="right")) - 1
        c = self.coeffs[i]
        s = t - times[i]
        q = c[0] + s * (c[1] + s * (c[2] + s * (c[3] + s * (c[4] + s * c[5]))))
        qd = c[1] + s * (2 * c[2] + s * (3 * c[3] + s * (4 * c[4] + s * 5 * c[5])))
        qdd = 2 * c[2] + s * (6 * c[3] + s * (12 * c[4] + s * 20 * c[5]))
        return q, qd, qdd


def estimated_velocities(times: np.ndarray, positions: np.ndarray, first: np.ndarray) -> np.ndarray:
    """Knot velocities of a position-only trajectory: ``first`` at knot 0, the mean of
    the adjacent segments' slopes inside, zero at the last knot."""
    slopes = np.diff(positions, axis=0) / np.diff(times)[:, None]
    v = np.zeros_like(positions)
    v[0] = first
    if len(times) > 2:
        v[1:-1] = 0.5 * (slopes[:-1] + slopes[1:])
    return v


def trajectory_reference(times, positions, velocities, accelerations,
                         start_q: np.ndarray, start_qd: np.ndarray) -> Reference:
    """The reference of a trajectory whose time 0 is now, from the arm's state (start_q, start_qd).

    ``times`` (k,) s, strictly increasing, >= 0; ``velocities``/``accelerations``
    (k, n) or None.  A first point later than 0 is reached from the arm's
    state (its velocity kept, zero acceleration); quintic segments with
    accelerations, cubic ones without.
    """
    times = np.asarray(times, dtype=float)
    n = start_q.size
    if times[0] > 0.0:
        times = np.concatenate([[0.0], times])
        positions = np.vstack([start_q, positions])
        head_v = start_qd
        if velocities is not None:
            velocities = np.vstack([start_qd, velocities])
        if accelerations is not None:
            accelerations = np.vstack([np.zeros(n), accelerations])
    else:
        head_v = np.zeros(n) if velocities is None else velocities[0]
    if len(times) == 1:
        return Reference.hold(positions[0])
    if velocities is None:
        velocities = estimated_velocities(times, positions, head_v)
    if accelerations is None:
        return Reference.cubic(times, positions, velocities)
    return Reference.quintic(times, positions, velocities, accelerations)


# -------------------------------------------------------- the law (ROS-free)
class ComputedTorque:
    """τ = M a + C q̇ + G + F(q̇, a), a = q̈_d + Kd ė + Kp e, clipped to the URDF effort limits.

    The friction term is the model's at the arm's velocity; at q̇ = 0 (a joint
    stuck) it is the breakaway torque in the direction of a, which frees the
    joint.  So a joint that comes to rest a little off its target can stay
    there with its static friction loaded by up to the breakaway torque (the
    stiction holds it; the effort then differs from G(q) by that much), as a
    real stiff position loop leaves it.
    """

    def __init__(self, dynamics: Dynamics, frequency: float = 5.0, damping_ratio: float = 1.0):
        self.dynamics = dynamics
        self.set_gains(frequency, damping_ratio)

    def set_gains(self, frequency: float, damping_ratio: float) -> None:
        omega = 2.0 * math.pi * float(frequency)
        self.kp = omega * omega
        self.kd = 2.0 * float(damping_ratio) * omega

    def effort(self, q, qd, q_ref, qd_ref, qdd_ref) -> tuple[np.ndarray, np.ndarray]:
        """(clipped τ, bool mask of the joints clipped) at the state (q, q̇)."""
        acc = qdd_ref + self.kd * (qd_ref - qd) + self.kp * (q_ref - q)
        tau = self.dynamics.inverse_dynamics(q, qd, acc)
        limits = self.dynamics.robot.effort_limits
        clipped = np.clip(tau, -limits, limits)
        return clipped, clipped != tau


# ---------------------------------------------------------------- ROS glue
class SimController:
    """The controller of one SimNode: parameters, ``~/joint_trajectory``, /diagnostics.

    The node calls ``new_model`` with each new stepper and ``advance`` from
    its timer (under its lock) instead of stepping with a fixed effort.
    """

    def __init__(self, node, stepper_of, diagnostics_publisher=None):
        self.node = node
        self._stepper_of = stepper_of          # () -> the node's current Stepper or None
        node.declare_parameter("controller.mode", "hold", ParameterDescriptor(
            description="hold: computed-torque PD holding the pose or following "
                        "~/joint_trajectory when no effort command is in force; "
                        "none: effort commands only"))
        node.declare_parameter("controller.frequency", 5.0, ParameterDescriptor(
            description="closed-loop natural frequency f, Hz (Kp = (2 pi f)^2, "
                        "Kd = 2 zeta 2 pi f)",
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=100.0)]))
        node.declare_parameter("controller.damping_ratio", 1.0, ParameterDescriptor(
            description="closed-loop damping ratio zeta (1 = critically damped)",
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=10.0)]))
        node.add_on_set_parameters_callback(self._check)
        start_mode = node.get_parameter("controller.mode").value
        if start_mode not in MODES:     # a start value bypasses the on-set callback
            raise ValueError(f"controller.mode: expected one of {', '.join(MODES)}, "
                             f"got {start_mode!r}")
        self.law: ComputedTorque | None = None
        self.reference: Reference | None = None
        self.reference_start = 0.0             # simulated time (s) of the reference's t = 0
        self.state = "holding"                 # holding | following | commanded | off
        self.saturated = np.zeros(0, dtype=np.int64)
        self.trajectories = 0
        self.rejected: dict[str, int] = {}
        self._pending: tuple | None = None
        self._mode = node.get_parameter("controller.mode").value
        self._period_saturated = 0
        self._stamp_offset: float | None = None  # joint_states stamp − simulated time (s)
        self._warned: set[str] = set()
        node.create_subscription(JointTrajectory, "~/joint_trajectory", self._on_trajectory, 10)
        self._diag = diagnostics_publisher or node.create_publisher(
            DiagnosticArray, "/diagnostics", 10)
        node.create_timer(REPORT_PERIOD, self.report)

    # ------------------------------------------------------------ parameters
    @staticmethod
    def _check(params) -> SetParametersResult:
        for p in params:
            if p.name == "controller.mode" and p.value not in MODES:
                return SetParametersResult(successful=False, reason=(
                    f"controller.mode: expected one of {', '.join(MODES)}, got {p.value!r}"))
        return SetParametersResult(successful=True)

    def _gains(self) -> None:
        get = self.node.get_parameter
        self.law.set_gains(get("controller.frequency").value, get("controller.damping_ratio").value)

    def new_model(self, stepper) -> None:
        """A new simulation (model or start): hold its initial pose."""
        self.law = ComputedTorque(stepper.dynamics)
        self._gains()
        self.saturated = np.zeros(stepper.dynamics.n, dtype=np.int64)
        self._pending = None
        self._hold(stepper.positions, stepper.time)

    def new_dynamics(self, stepper) -> None:
        """Changed model parameters (gravity, payload, friction): same reference, new model."""
        self.law = ComputedTorque(stepper.dynamics)
        self._gains()

    def _hold(self, q, now: float) -> None:
        self.reference = Reference.hold(np.array(q, dtype=float))
        self.reference_start = now
        self.state = "holding" if self._mode == "hold" else "off"

    # ------------------------------------------------------------ trajectory
    def _reject(self, kind: str, text: str) -> None:
        self.rejected[kind] = self.rejected.get(kind, 0) + 1
        if kind not in self._warned:
            self._warned.add(kind)
            self.node.get_logger().warning(f"~/joint_trajectory rejected: {text} (logged once; "
                                           "later rejections are only counted)")

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        stepper = self._stepper_of()
        if stepper is None:
            self._reject("no_model", "no robot model loaded yet")
            return
        if self._mode != "hold":
            self._reject("mode", "controller.mode is none (set it to hold to follow trajectories)")
            return
        if self.state == "commanded":
            self._reject("commanded", "effort commands are in force (the controller takes "
                                      "over command_timeout s after the last one)")
            return
        try:
            arrays = trajectory_arrays(msg, stepper.dynamics.robot, MAX_POINTS)
            times = np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec
                              for p in msg.points])
            if times[0] < 0.0 or (np.diff(times) <= 0.0).any():
                bad = int(np.argmax(np.diff(times) <= 0.0)) + 1 if times[0] >= 0.0 else 0
                raise ValueError(f"trajectory.points[{bad}].time_from_start: times must be "
                                 f">= 0 and strictly increasing")
        except ValueError as exc:
            self._reject("invalid", str(exc))
            return
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        self._pending = (times, arrays, stamp if stamp > 0.0 else None)

    def _start_pending(self, stepper) -> None:
        times, arrays, stamp = self._pending
        self._pending = None
        start = stepper.time
        if stamp is not None and self._stamp_offset is not None:
            start = stamp - self._stamp_offset
        # the reference counts from now; its first segment starts from the state now
        ref_times = times + (start - stepper.time)
        keep = ref_times > 0.0
        if not keep.any():   # entirely in the past: hold its last point
            self.reference = Reference.hold(arrays.positions[-1])
            self.reference_start = stepper.time
        else:
            first = int(np.argmax(keep))
            sel = slice(first, None)
            ref = trajectory_reference(
                ref_times[sel], arrays.positions[sel],
                None if arrays.velocities is None else arrays.velocities[sel],
                None if arrays.accelerations is None else arrays.accelerations[sel],
                stepper.positions, stepper.velocities)
            self.reference = ref
            self.reference_start = stepper.time
        self.trajectories += 1
        self.state = "following"

    # ------------------------------------------------------------------ step
    def stamped(self, stamp_seconds: float, sim_time: float) -> None:
        """The stamp of the joint_states just published for the state at ``sim_time``."""
        self._stamp_offset = stamp_seconds - sim_time

    def advance(self, stepper, command, steps: int):
        """Advance ``steps`` steps; ``command`` = the effort command in force or None.

        Returns (q, q̇, effort of the last step).  With a command: the command
        (the controller steps aside); without: the controller's effort each
        step (mode hold) or zeros (mode none).
        """
        mode = self.node.get_parameter("controller.mode").value
        if mode != self._mode:
            self._mode = mode
            self._hold(stepper.positions, stepper.time)
        if command is not None:
            if self.state != "commanded":
                self.state = "commanded"
                self._pending = None
            q, qd, _ = stepper.advance(command, steps)
            return q, qd, command
        if self.state == "commanded":       # the commands stopped: hold where the arm is
            self._hold(stepper.positions, stepper.time)
        if mode != "hold":
            effort = np.zeros(stepper.dynamics.n)
            q, qd, _ = stepper.advance(effort, steps)
            return q, qd, effort
        if self._pending is not None:
            self._start_pending(stepper)
        self._gains()
        q, qd = stepper.positions, stepper.velocities
        effort = np.zeros(stepper.dynamics.n)
        for _ in range(steps):
            q_ref, qd_ref, qdd_ref = self.reference.at(stepper.time - self.reference_start)
            effort, clipped = self.law.effort(q, qd, q_ref, qd_ref, qdd_ref)
            if clipped.any():
                self.saturated += clipped
                self._period_saturated += 1
            q, qd, _ = stepper.advance(effort, 1)
        if self.state == "following" and stepper.time - self.reference_start >= self.reference.duration:
            self.state = "holding"
        return q, qd, effort

    # ----------------------------------------------------------- diagnostics
    def report(self) -> None:
        """One /diagnostics status ``<node>: controller``; WARN after saturation or rejections."""
        status = DiagnosticStatus()
        status.name = f"{self.node.get_fully_qualified_name()}: controller"
        status.hardware_id = "armdyn_sim"
        saturated, self._period_saturated = self._period_saturated, 0
        rejected = sum(self.rejected.values())
        status.level = DiagnosticStatus.WARN if saturated else DiagnosticStatus.OK
        status.message = (f"effort limits clipped the controller in {saturated} step(s)"
                          if saturated else f"{self.state}")
        values = [("mode", self._mode), ("state", self.state),
                  ("frequency_hz", self.node.get_parameter("controller.frequency").value),
                  ("damping_ratio", self.node.get_parameter("controller.damping_ratio").value),
                  ("trajectories", self.trajectories), ("trajectories_rejected", rejected),
                  ("saturated_steps", int(self.saturated.sum()) if self.saturated.size else 0)]
        values += [(f"trajectories_rejected.{k}", v) for k, v in sorted(self.rejected.items())]
        stepper = self._stepper_of()
        if stepper is not None and self.saturated.size == stepper.dynamics.n:
            values += [(f"saturated_steps.{name}", int(count)) for name, count in
                       zip(stepper.dynamics.robot.joint_names, self.saturated)]
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values]
        msg = DiagnosticArray()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.status = [status]
        self._diag.publish(msg)
