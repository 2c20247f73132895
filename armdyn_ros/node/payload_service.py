"""``~/identify_payload`` (armdyn_interfaces/srv/IdentifyPayload) on the services thread.

The payload is identified against the node's robot and friction WITHOUT the
configured ``payload.*`` (the estimate is the whole load at ``payload.frame``,
"" = tip frame; ``core.estimation.payload_identification.identify_payload``); efforts are
converted to torques with ``estimation.<joint>.effort_scale`` and
``.effort_offset``, as the live estimation does.

Samples:

* ``samples`` given: its ``joint_names`` are the model joints in any order (or
  a superset); every point needs ``positions`` and ``effort``; empty
  ``velocities``/``accelerations`` mean zero (static poses).
* ``samples`` empty: the last ``duration`` s of the live joint_states kept by
  the estimation (only while ``estimation.enabled`` is true: without it there
  is no buffer, and the request is refused saying so; at most
  ``EstimationSettings.buffer_seconds`` = 10 s are kept; the buffer starts
  with the first joint_states message, so a request before it is refused
  saying no joint_states have come yet).  Without
  ``estimate_inertia`` only the samples at rest (every |q̇| ≤
  ``REST_VELOCITY``) are used, as static holds with q̇ = 0 (the measured
  velocity's noise would flip the Coulomb friction of the model); with it all
  samples, q̈ by differentiating q̇ over the stamps.

Refusals answer ``success: false`` with a message naming what is missing (the
core's "all samples at one pose", a joint missing from ``samples``, no live
buffer, ...).  ``apply`` on success sets ``payload.mass``, ``payload.com`` and
``payload.inertia`` (zeros unless ``estimate_inertia``) in one atomic set
through the main node's own parameter API, so they are validated and announced on
/parameter_events like a user's set.
"""

from __future__ import annotations

import numpy as np
from armdyn_interfaces.srv import IdentifyPayload
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.parameter import Parameter

from ..core import Dynamics
from ..core.estimation.observer import MeasuredEffort
from ..core.estimation.payload_identification import identify_payload
from ..wire.trajectory import trajectory_arrays
from .service_errors import InternalErrors
from .services import SERVICE_QOS

#: rad/s (m/s): live samples slower than this on every joint count as a static hold
REST_VELOCITY = 0.01


class PayloadService:
    """``~/identify_payload`` on ``host.node``; ``main`` is the ArmDynNode (snapshot, buffer,
    parameters)."""

    def __init__(self, host, main):
        self._main = main
        self.service = host.node.create_service(
            IdentifyPayload, host.service_name("identify_payload"), self._callback,
            qos_profile=SERVICE_QOS, callback_group=MutuallyExclusiveCallbackGroup())
        self._errors = InternalErrors(host.node.get_logger())

    def _callback(self, request, response):
        try:
            self.identify(request, response)
        except ValueError as exc:
            response.success, response.message = False, str(exc)
        except Exception as exc:   # a bug: answer, log once per type
            response.success = False
            response.message = self._errors.report("~/identify_payload", exc)
        return response

    def identify(self, request, response) -> None:
        snapshot = self._main.snapshot()
        if snapshot is None:
            raise ValueError("no robot model loaded yet (waiting for robot_description)")
        robot, s = snapshot.robot, snapshot.settings
        dynamics = Dynamics(robot, gravity=s.gravity, friction=s.friction)   # no payload
        est = s.estimation
        measured = MeasuredEffort(est.effort_scale, est.effort_offset, n=robot.n)
        if request.samples.points:
            q, qd, qdd, tau = self._request_samples(request.samples, robot, measured,
                                                    s.max_trajectory_points)
        else:
            q, qd, qdd, tau = self._live_samples(request.duration, request.estimate_inertia)
        result = identify_payload(dynamics, s.payload.frame, q, qd, qdd, tau,
                                  request.estimate_inertia)
        response.mass = float(result.mass)
        response.com.x, response.com.y, response.com.z = (float(v) for v in result.com)
        response.inertia = [float(v) for v in result.inertia]
        response.residual_rms = float(result.residual_rms)
        response.condition_number = float(result.condition_number)
        response.samples_used = int(result.samples_used)
        response.success = True
        response.message = (f"{result.mass:.4g} kg at ({', '.join(f'{v:.4g}' for v in result.com)})"
                            f" m in {result.frame} from {result.samples_used} samples")
        if request.apply:
            self._apply(result, request.estimate_inertia)
            response.message += "; applied to payload.*"

    @staticmethod
    def _request_samples(samples, robot, measured: MeasuredEffort, max_points: int):
        arrays = trajectory_arrays(samples, robot, max_points)
        width = len(samples.joint_names)
        for i, point in enumerate(samples.points):
            if len(point.effort) != width:
                raise ValueError(f"samples.points[{i}].effort: expected {width} values "
                                 f"(measured efforts), got {len(point.effort)}")
        effort = np.array([np.asarray(p.effort, dtype=float) for p in samples.points])
        if not np.isfinite(effort).all():
            raise ValueError("samples.effort: contains NaN or Inf")
        tau = measured.torques(effort[:, arrays.index], "samples.effort")
        return arrays.positions, arrays.velocities, arrays.accelerations, tau

    def _live_samples(self, duration: float, estimate_inertia: bool):
        if not (np.isfinite(duration) and duration > 0.0):
            raise ValueError(f"duration: with samples empty, the seconds of live joint_states to "
                             f"use (> 0), got {duration}")
        live = self._main.live_estimation()
        if live is None:
            snapshot = self._main.snapshot()
            if snapshot is not None and snapshot.settings.estimation_enabled:
                # enabled, but the live path starts with the first joint_states message
                raise ValueError("samples empty and no live joint_states with efforts in the "
                                 "buffer yet (hold the poses, or send samples)")
            raise ValueError("samples empty and estimation.enabled is false: no live buffer "
                             "(enable estimation and hold the poses, or send samples)")
        t, q, qd, tau = live.buffer.recent(duration)
        if len(t) > 1:   # the oldest row may be the one the live thread overwrites now
            t, q, qd, tau = t[1:], q[1:], qd[1:], tau[1:]
        if t.size == 0:
            raise ValueError("no live joint_states with efforts in the buffer yet")
        if estimate_inertia:
            if t.size < 3:
                raise ValueError(f"estimate_inertia: {t.size} live samples, need at least 3")
            return q, qd, np.gradient(qd, t, axis=0), tau
        rest = np.all(np.abs(qd) <= REST_VELOCITY, axis=1)
        if not rest.any():
            raise ValueError(f"no live sample at rest (all |velocity| <= {REST_VELOCITY} rad/s) "
                             f"in the last {duration:g} s: hold the poses")
        return q[rest], None, None, tau[rest]

    def _apply(self, result, estimate_inertia: bool) -> None:
        inertia = [float(v) for v in result.inertia] if estimate_inertia else [0.0] * 6
        result = self._main.set_parameters_atomically([
            Parameter("payload.mass", Parameter.Type.DOUBLE, float(result.mass)),
            Parameter("payload.com", Parameter.Type.DOUBLE_ARRAY, [float(v) for v in result.com]),
            Parameter("payload.inertia", Parameter.Type.DOUBLE_ARRAY, inertia)])
        if not result.successful:
            raise ValueError(f"apply: the payload parameters were refused: {result.reason}")
