"""``~/forward_simulate`` (service) and ``~/simulate`` (action) of armdyn_node.

Both integrate the node's current model, gravity, payload and friction with
the core ``Simulator`` (``core/simulation/simulator.py``: integrators, zero-order hold,
``efforts = motor − friction + stop efforts``) and answer with the sampled
trajectory: positions (rad, m), velocities, accelerations and the net effort
actually applied (N·m, N) at each ``time_from_start`` (s), joints in model
order.  Request fields (srv/ForwardSimulate, action/Simulate):

* ``initial_state`` — matched by name like joint_states (any order, extra
  names ignored); a missing model joint is an error naming it; an empty
  ``velocity`` means zero; positions outside the URDF limits are refused.
* ``effort_input`` — efforts over ``time_from_start``, held until the next
  point (zero before the first point); joints in any order, extra joints
  ignored (the message lists them), **missing joints get zero**; no points
  = zero effort.  ``time_from_start`` must be >= 0 and strictly increasing
  (else an error naming the point index).
* ``time_step`` 0 → parameter ``simulation.time_step``; ``integrator`` "" →
  parameter ``simulation.integrator`` (an unknown name lists the valid ones);
  ``output_rate`` Hz, 0 = every step.
* ``external_wrenches`` — WrenchStamped, BY the environment ON the robot at
  the origin of ``header.frame_id`` ("" = tip frame), in its axes, applied
  throughout (as in InverseDynamics).  The live ``~/external_wrench`` is
  *not* applied: a simulation is self-contained (the live wrench describes
  the robot now, not the hypothetical motion).
* ``contact_surfaces`` (ContactSurface[]; empty = the ``contact.*``
  parameters) touched by the origins of ``contact_frames`` (empty =
  ``contact.frames``; both empty = the tip frame); needs the ``stick_slip``
  integrator.  A bad surface is refused naming it, e.g.
  ``contact_surfaces[0].normal: must be non-zero …``.  The answer's
  ``contacts`` has one ContactArray per trajectory point (header.stamp =
  its time_from_start, frame_id = base frame; every (frame, surface) pair,
  frame-major; force BY the surface ON the robot, base axes).

Bounds, checked before any work: duration/time_step above
``limits.max_simulation_steps`` steps, and more output samples (or
``effort_input`` points) than ``limits.max_trajectory_points``, are refused
at once with the reason.

**One simulation at a time.**  While one runs (service or action), another
request is answered at once with ``success: false``, message ``"busy: …"``;
a second action goal is accepted and aborted with that result (a rejected
goal could carry no reason).  Requests are checked on a thread of the
services executor (``node.ServicesHost``) with its own ``Dynamics``, used
only by the holder of the busy lock; the integration itself runs in a worker
process (``core.simulation.worker``: started at the first simulation, so that
one takes longer), so it never holds the GIL of the live path.

The action publishes feedback (progress 0..1, simulated_time s, steps_done)
at every 5 % of the steps and at most every 0.1 s of wall time in between; a
cancel request is honoured at the next output sample (or 5 % mark): the
result is the partial trajectory with ``success: false``, message
``"cancelled"`` and goal state CANCELED.  A node shutting down cancels a
running simulation the same way.

**Contact solver fallbacks.**  With contact surfaces the success message
says how many steps the contact solver answered by its fallback (projected
Gauss–Seidel's last iterate, ``core.simulation.contact_solver.SolveStats``)
and the largest residual of those: ``contact solver fallbacks: N steps
(largest residual R m/s)`` (after the ignored joints, ``; ``-separated; the
interfaces have no field for it).  A simulation whose numbers stop being
finite answers ``success: false`` naming the step and what grew; inputs
beyond physical bounds (``core.simulation.bounds``) are refused up front.

Every code path answers: ``ValueError`` → ``success: false`` with its message
(naming the field, e.g. ``initial_state.position: expected 6 values, got
5``); any other exception → ``internal error: <Type>``, logged once per type;
messages carry no paths or tracebacks.
"""

from __future__ import annotations

import math
import threading

import numpy as np
from armdyn_interfaces.action import Simulate
from armdyn_interfaces.srv import ForwardSimulate
from builtin_interfaces.msg import Duration
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.qos import QoSProfile
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ..wire.contacts import contact_arrays, surface_from_message
from ..wire.messages import external_wrench, float_array, joint_state_arrays
from ..core import Dynamics, RobotModel
from ..core.simulation import bounds
from ..core.simulation.simulator import (EffortSchedule, SimulationRequest, SimulationResult, Simulator,
                              check_integrator, check_within_limits)
from ..core.settings import DynamicsCache, ModelSnapshot
from .service_errors import InternalErrors
from .services import SERVICE_QOS  # request queues deep enough for many concurrent clients

#: the feedback of a goal (every 5 % and at least every 0.1 s) kept for a client that is slow
#: to take it (a busy machine): deeper than one goal's 21 progress steps, reliable
FEEDBACK_QOS = QoSProfile(depth=100)
from ..core.simulation.worker import SimulationWorker, WorkerError

CANCELLED = "cancelled"
BUSY = "busy: a simulation is already running (one at a time)"
SHUTDOWN = "cancelled: the node is shutting down"


# ------------------------------------------------------------- conversions


def duration_seconds(msg: Duration) -> float:
    """builtin_interfaces/Duration → float seconds."""
    return msg.sec + 1e-9 * msg.nanosec


def effort_schedule(traj: JointTrajectory, robot: RobotModel,
                    max_points: int) -> tuple[EffortSchedule, list[str]]:
    """``effort_input`` as a model-order ``EffortSchedule`` and the ignored joint names.

    Missing model joints get zero effort; ``ValueError`` names the field and
    point index (sizes, NaN/Inf, time_from_start negative or not increasing).
    """
    names = list(traj.joint_names)
    model = {name: i for i, name in enumerate(robot.joint_names)}
    seen: set[str] = set()
    columns, targets, ignored = [], [], []
    for c, name in enumerate(names):
        if name in seen:
            raise ValueError(f"effort_input.joint_names: joint '{name}' appears twice")
        seen.add(name)
        if name in model:
            columns.append(c)
            targets.append(model[name])
        else:
            ignored.append(name)
    points = traj.points
    m, width = len(points), len(names)
    if m > max_points:
        raise ValueError(f"effort_input.points: {m} points, more than "
                         f"limits.max_trajectory_points = {max_points}")
    times = np.array([duration_seconds(p.time_from_start) for p in points], dtype=float)
    for i in range(m):
        if times[i] < 0.0:
            raise ValueError(f"effort_input.points[{i}].time_from_start: negative ({times[i]} s)")
        if i and times[i] <= times[i - 1]:
            raise ValueError(f"effort_input.points[{i}].time_from_start: {times[i]} s is not "
                             f"after that of points[{i - 1}] ({times[i - 1]} s)")
        if len(points[i].effort) != width:
            raise ValueError(f"effort_input.points[{i}].effort: expected {width} values "
                             f"(one per joint name), got {len(points[i].effort)}")
    data = np.frombuffer(b"".join(p.effort.tobytes() for p in points), dtype=np.float64)
    data = data.reshape(m, width)
    finite = np.isfinite(data).all(axis=1)
    if not finite.all():
        raise ValueError(f"effort_input.points[{int(np.argmin(finite))}].effort: contains NaN or Inf")
    efforts = np.zeros((m, robot.n))
    efforts[:, targets] = data[:, columns]
    return EffortSchedule(times, efforts), ignored


def simulation_request(goal, snapshot: ModelSnapshot,
                       dynamics: Dynamics) -> tuple[SimulationRequest, list[str]]:
    """A core ``SimulationRequest`` from a ForwardSimulate request / Simulate goal.

    Refuses (``ValueError`` naming the field or limit) before any work, also a
    request of more steps than ``limits.max_simulation_steps``.
    """
    robot, settings = snapshot.robot, snapshot.settings
    q, v = joint_state_arrays(goal.initial_state, robot, "initial_state")
    q = check_within_limits(dynamics, q, "initial_state.position")
    schedule, ignored = effort_schedule(goal.effort_input, robot, settings.max_trajectory_points)
    bounds.check_velocities(robot, v, "initial_state.velocity")  # named as in the request
    bounds.check_efforts(robot, schedule.efforts, "effort_input.points")
    h = goal.time_step if goal.time_step != 0.0 else settings.time_step
    integrator = check_integrator(goal.integrator or settings.integrator)
    duration = duration_seconds(goal.duration)
    if duration > 0.0 and h > 0.0 and math.isfinite(h):
        steps = duration / h
        if steps > settings.max_simulation_steps:
            raise ValueError(f"duration: {duration:g} s at time_step {h:g} s is {steps:.3g} steps, "
                             f"more than limits.max_simulation_steps = "
                             f"{settings.max_simulation_steps}")
    wrenches = tuple(external_wrench(w, robot, f"external_wrenches[{k}]")
                     for k, w in enumerate(goal.external_wrenches))
    if goal.contact_surfaces:
        surfaces = tuple(surface_from_message(msg, f"contact_surfaces[{i}]")
                         for i, msg in enumerate(goal.contact_surfaces))
    else:
        surfaces = settings.contact_surfaces
    frames = tuple(goal.contact_frames) or settings.contact_frames
    request = SimulationRequest(
        positions=q, velocities=v, duration=duration, time_step=h, integrator=integrator,
        efforts=schedule, include_friction=bool(goal.include_friction),
        gravity_compensation=bool(goal.gravity_compensation), output_rate=goal.output_rate,
        wrenches=wrenches, contact_surfaces=surfaces, contact_frames=frames)
    return request, ignored


def trajectory_message(names, result: SimulationResult) -> JointTrajectory:
    """The result as a JointTrajectory (model joint order, every field filled)."""
    out = JointTrajectory()
    out.joint_names = list(names)
    k, n = result.positions.shape
    fields = [float_array(a) for a in (result.positions, result.velocities,
                                       result.accelerations, result.efforts)]
    stamps = np.round(result.times * 1e9).astype(np.int64).tolist()
    points = []
    for i in range(k):
        a, b = i * n, (i + 1) * n
        point = JointTrajectoryPoint()
        point.positions = fields[0][a:b]
        point.velocities = fields[1][a:b]
        point.accelerations = fields[2][a:b]
        point.effort = fields[3][a:b]
        point.time_from_start = Duration(sec=stamps[i] // 1_000_000_000,
                                         nanosec=stamps[i] % 1_000_000_000)
        points.append(point)
    out.points = points
    return out


# ----------------------------------------------------------------- server


class _Feedback:
    """Publishes the worker's progress reports of one goal as action feedback."""

    def __init__(self, goal_handle, steps: int):
        self.goal_handle = goal_handle
        self.steps = steps

    def __call__(self, fraction: float, sim_time: float) -> None:
        self.goal_handle.publish_feedback(Simulate.Feedback(
            progress=float(fraction), simulated_time=float(sim_time),
            steps_done=int(round(fraction * self.steps))))


class SimulationServices:
    """The service and the action on ``host.node`` under the main node's private names."""

    def __init__(self, host, state_provider):
        self._node = host.node
        self._state = state_provider
        self._busy = threading.Lock()
        self._closing = threading.Event()
        self._cache = DynamicsCache()  # for the checks; used only while holding self._busy
        self._worker = SimulationWorker()  # started at the first simulation
        self._errors = InternalErrors(self._node.get_logger())
        group = ReentrantCallbackGroup()  # a busy answer must not wait for the running one
        self.service = self._node.create_service(
            ForwardSimulate, host.service_name("forward_simulate"), self._on_request,
            qos_profile=SERVICE_QOS, callback_group=group)
        self.action = ActionServer(
            host.action_node, Simulate, host.action_name("simulate"), self._on_goal,
            goal_callback=lambda goal: GoalResponse.ACCEPT,
            cancel_callback=lambda goal_handle: CancelResponse.ACCEPT,
            goal_service_qos_profile=SERVICE_QOS, result_service_qos_profile=SERVICE_QOS,
            cancel_service_qos_profile=SERVICE_QOS, feedback_pub_qos_profile=FEEDBACK_QOS,
            callback_group=group)

    # ------------------------------------------------------------ callbacks
    def _on_request(self, request, response):
        return self._run(request, ForwardSimulate.Response, None)

    def _on_goal(self, goal_handle):
        result = self._run(goal_handle.request, Simulate.Result, goal_handle)
        try:
            if result.message == CANCELLED and goal_handle.is_cancel_requested:
                goal_handle.canceled()
            elif result.success:
                goal_handle.succeed()
            else:
                goal_handle.abort()
        except Exception as exc:  # the context or server went away (shutdown) or a bug
            self._log_once("simulate", exc)
        return result

    # ------------------------------------------------------------------ run
    def _run(self, goal, result_type, goal_handle):
        """Validate here, simulate in the worker, convert; always returns a ``result_type``."""
        if not self._busy.acquire(blocking=False):
            return result_type(success=False, message=BUSY)
        try:
            snapshot = self._state()
            if snapshot is None:
                raise ValueError("no robot model loaded yet (waiting for robot_description)")
            dynamics = self._cache.get(snapshot)
            request, ignored = simulation_request(goal, snapshot, dynamics)
            settings = snapshot.settings
            limits = (settings.max_simulation_steps, settings.max_trajectory_points)
            steps = self._validate(Simulator(dynamics, *limits), request)
            if goal_handle is None:
                progress, stop = (lambda fraction, sim_time: None), self._closing.is_set
            else:
                progress = _Feedback(goal_handle, steps)
                stop = lambda: self._closing.is_set() or goal_handle.is_cancel_requested  # noqa: E731
            result = self._worker.run(snapshot, request, *limits, progress, stop)
            out = result_type()
            out.trajectory = trajectory_message(snapshot.robot.joint_names, result)
            out.contacts = contact_arrays(result.contacts, result.times,
                                          snapshot.robot.base_frame)
            if result.cancelled:
                out.success = False
                out.message = SHUTDOWN if self._closing.is_set() else CANCELLED
            else:
                out.success = True
                notes = [f"ignored effort_input joints not in the model: {', '.join(ignored)}"
                         ] if ignored else []
                # the .srv/.action have no field for it; a joint-only run's fallbacks too
                if result.contacts.pairs or result.solver.fallbacks:
                    notes.append(result.solver.summary())
                out.message = "; ".join(notes)
            return out
        except ValueError as exc:
            return result_type(success=False, message=str(exc))
        except WorkerError as exc:  # restarted at the next request
            if not self._closing.is_set():
                self._node.get_logger().error(f"{exc}; it restarts at the next request")
            return result_type(success=False, message=f"internal error: {exc}")
        except Exception as exc:  # never let an exception escape a callback
            self._log_once("simulation", exc)
            return result_type(success=False, message=f"internal error: {type(exc).__name__}")
        finally:
            self._busy.release()

    @staticmethod
    def _validate(simulator: Simulator, request: SimulationRequest) -> int:
        """Steps of the request; the core's sample-count refusal names the parameter."""
        try:
            return simulator.validate(request)
        except ValueError as exc:
            if "output samples" in str(exc):
                raise ValueError(f"{exc} (limits.max_trajectory_points)") from None
            raise

    def _log_once(self, what: str, exc: Exception) -> None:
        """Log an unexpected error with its traceback, once per type (not while shutting down)."""
        if self._closing.is_set() or not self._node.context.ok():
            return  # the context or the servers went away under the running simulation
        self._errors.report(what, exc)

    # ------------------------------------------------------------- shutdown
    def close(self, timeout: float = 5.0) -> None:
        """End a running simulation (within one output sample), then destroy both servers."""
        self._closing.set()
        if self._busy.acquire(timeout=timeout):
            self._busy.release()
        self._worker.close()
        self.action.destroy()
        self._node.destroy_service(self.service)
