"""``~/retime`` and ``~/linearize`` (armdyn_interfaces/srv/Retime, srv/Linearize).

Both run on the services executor with their own ``Dynamics`` (``DynamicsCache``)
and answer every request the way the other services do (``services.answer``): ``ValueError`` → ``success: false`` naming the field, any other
exception → ``internal error: <Type>``, logged once per type.

``~/retime`` (core ``dynamics.retime``): the path's joint_names are the model
joints in any order or a superset (extra joints ignored, the message lists
them); its waypoint positions (time_from_start, velocities and accelerations
ignored) are retimed with the node's model, gravity, friction
(``include_friction``) and payload (``include_payload``).  The answer's
trajectory names the model joints in model order, samples at
``sample_rate`` from 0 to ``duration`` (the last sample at the end), every
field filled, ``effort`` = the inverse dynamics of each sample;
``peak_effort_ratio`` in that joint order.  ``acceleration_limits``: one per
``path.joint_names`` joint (empty = none).  The number of samples is capped
by ``limits.max_trajectory_points``.

``~/linearize`` (core ``dynamics.linearize``): ``state`` matched by name like
joint_states (empty velocity or effort = zero); ``time_step`` 0 = parameter
``simulation.time_step``; the matrices row-major in ``joint_names`` order
(model order); gravity always on.
"""

from __future__ import annotations

import numpy as np
from armdyn_interfaces.srv import Linearize, Retime
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup

from ..core.dynamics.linearize import linearize
from ..core.dynamics.retime import retime
from ..core.settings import DynamicsCache, ModelSnapshot
from ..wire.messages import float_array
from ..wire.planning import path_arrays, request_joint_values, state_with_effort
from .services import SERVICE_QOS, answer
from .simulation_services import trajectory_message


class PlanningServices:
    """``~/retime`` and ``~/linearize`` on ``host.node`` (``Class(host, state_provider)``)."""

    def __init__(self, host, state_provider):
        node = host.node
        callback_group = MutuallyExclusiveCallbackGroup()
        self._cache = DynamicsCache()
        logged: set[str] = set()

        def serve(work, response_type):
            return lambda req, resp: answer(state_provider, node, logged, work, req, response_type)

        self.retime_service = node.create_service(
            Retime, host.service_name("retime"), serve(self.retime, Retime.Response),
            qos_profile=SERVICE_QOS, callback_group=callback_group)
        self.linearize_service = node.create_service(
            Linearize, host.service_name("linearize"), serve(self.linearize, Linearize.Response),
            qos_profile=SERVICE_QOS, callback_group=callback_group)

    def retime(self, snapshot: ModelSnapshot, req, resp) -> None:
        """The time-optimal trajectory along ``req.path`` within the scaled limits."""
        robot = snapshot.robot
        max_points = snapshot.settings.max_trajectory_points
        arrays = path_arrays(req.path, robot, max_points)
        alim = request_joint_values(req.acceleration_limits, arrays.index,
                                    len(req.path.joint_names), "acceleration_limits")
        result = retime(self._cache.get(snapshot), arrays.positions,
                        velocity_scaling=req.velocity_scaling, effort_scaling=req.effort_scaling,
                        acceleration_limits=alim, sample_rate=req.sample_rate,
                        include_payload=req.include_payload,
                        include_friction=req.include_friction, max_points=max_points)
        resp.trajectory = trajectory_message(robot.joint_names, result)
        resp.duration = resp.trajectory.points[-1].time_from_start
        resp.peak_effort_ratio = float_array(result.peak_effort_ratio)
        resp.limiting_joint = result.limiting_joint
        notes = [f"{result.duration:.4f} s, limited by {result.limiting_joint or 'velocity'}"]
        if arrays.ignored:
            notes.append(f"ignored joints not in the model: {', '.join(arrays.ignored)}")
        resp.message = "; ".join(notes)

    def linearize(self, snapshot: ModelSnapshot, req, resp) -> None:
        """A, B (continuous, semi-implicit Euler), ∂τ/∂q, ∂τ/∂q̇ at ``req.state``."""
        robot = snapshot.robot
        q, v, tau = state_with_effort(req.state, robot, "state")
        step = req.time_step if req.time_step != 0.0 else snapshot.settings.time_step
        result = linearize(self._cache.get(snapshot), q, v, tau, step,
                           include_friction=req.include_friction,
                           include_payload=req.include_payload)
        for name in ("a_continuous", "b_continuous", "a_discrete", "b_discrete",
                     "dtau_dq", "dtau_dqd"):
            value = getattr(result, name)
            if not np.isfinite(value).all():
                raise ValueError(f"state: {name} is not finite (inputs too large)")
            setattr(resp, name, float_array(value))
        resp.joint_names = list(result.joint_names)
        resp.joints_at_zero_velocity = list(result.joints_at_zero_velocity)
        resp.message = ""
