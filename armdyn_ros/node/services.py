"""Handlers of ``~/inverse_dynamics``, ``~/inverse_dynamics_arrays`` and ``~/dynamics_terms``.

They run on the services node's executor thread with their own ``Dynamics``
(``DynamicsCache``), never on the live path's.  Every request is checked
before any work — joint names, array sizes, NaN/Inf, the number of points
against ``limits.max_trajectory_points`` — and every code path answers:
``ValueError`` becomes ``success: false`` with its message (naming the field
and the point index); any other exception becomes ``internal error:
<ExceptionType>`` and is logged once per type.  Messages never contain file
paths or tracebacks.

Request queue: each service keeps up to ``SERVICE_QUEUE_DEPTH`` (100) requests
waiting (reliable, keep-last), so that many concurrent clients are all
answered while the executor is busy (with the ROS default of 10, the
middleware would overwrite requests beyond the tenth before any callback
saw them, and their clients would wait forever).  Beyond 100 waiting
requests the oldest are dropped there, which no callback can refuse:
clients should call with a timeout.

Bulk requests: ``~/inverse_dynamics_arrays`` (InverseDynamicsArrays) takes
the points as flat row-major ``float64[]`` arrays, which rclpy converts
through the buffer protocol (no Python object per point); it runs the same
checks, limits and dynamics as ``~/inverse_dynamics`` (the JointTrajectory
shape MoveIt uses), with errors naming its own fields (``joint_names``,
``positions``, ``velocities``, ``accelerations``, ``external_wrenches[i]``)
and ``first_violation_index`` -1 when none (also when ``success`` is false).

Joint names: the model joints in any order, or a superset (extra joints are
ignored; their efforts are 0 and the message lists them).  A subset is an
error naming the missing joints (torques of a partial arm would be silently
wrong; set the ``joints`` parameter to model a sub-chain).
"""

from __future__ import annotations

import numpy as np
from armdyn_interfaces.msg import Manipulability as ManipulabilityMsg
from armdyn_interfaces.srv import DynamicsTerms, InverseDynamics, InverseDynamicsArrays
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..wire.messages import external_wrench, fill_manipulability, float_array, joint_state_arrays
from ..wire.trajectory import (flat_arrays, per_request_joint, request_columns, torque_trajectory,
                               trajectory_arrays)
from ..core.settings import DynamicsCache, ModelSnapshot
from .service_errors import InternalErrors

SERVICE_QUEUE_DEPTH = 100
#: services default QoS (reliable, volatile) with a deeper request queue (see module doc)
SERVICE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=SERVICE_QUEUE_DEPTH,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)


class DynamicsServices:
    """The three services on ``host.node`` under the main node's private names (``host.service_name``)."""

    def __init__(self, host, state_provider):
        self._node = node = host.node
        callback_group = MutuallyExclusiveCallbackGroup()
        self._state = state_provider
        self._cache = DynamicsCache()
        self._errors = InternalErrors(node.get_logger())
        self.inverse_dynamics_service = node.create_service(
            InverseDynamics, host.service_name("inverse_dynamics"),
            lambda req, resp: self._answer(self.inverse_dynamics, req, InverseDynamics.Response),
            qos_profile=SERVICE_QOS, callback_group=callback_group)
        self.inverse_dynamics_arrays_service = node.create_service(
            InverseDynamicsArrays, host.service_name("inverse_dynamics_arrays"),
            lambda req, resp: self._answer(self.inverse_dynamics_arrays, req,
                                           InverseDynamicsArrays.Response),
            qos_profile=SERVICE_QOS, callback_group=callback_group)
        self.dynamics_terms_service = node.create_service(
            DynamicsTerms, host.service_name("dynamics_terms"),
            lambda req, resp: self._answer(self.dynamics_terms, req, DynamicsTerms.Response),
            qos_profile=SERVICE_QOS, callback_group=callback_group)

    def _answer(self, work, request, response_type):
        response = answer(self._state, self._errors, work, request, response_type)
        if not response.success and response_type is InverseDynamicsArrays.Response:
            response.first_violation_index = -1
        return response

    # ------------------------------------------------------ inverse dynamics
    def inverse_dynamics(self, snapshot: ModelSnapshot, req, resp) -> None:
        """τ along the trajectory, its peaks and the URDF effort-limit check."""
        arrays = trajectory_arrays(req.trajectory, snapshot.robot,
                                   snapshot.settings.max_trajectory_points)
        tau, check = self._torques(snapshot, arrays, req, "trajectory.points[{}]")
        resp.torques = torque_trajectory(req.trajectory, arrays.index, tau)
        self._summary(resp, arrays, check, len(req.trajectory.joint_names), "trajectory.points[{}]")

    def inverse_dynamics_arrays(self, snapshot: ModelSnapshot, req, resp) -> None:
        """``inverse_dynamics`` of flat row-major arrays: efforts k*n in joint_names order."""
        arrays = flat_arrays(req, snapshot.robot, snapshot.settings.max_trajectory_points)
        tau, check = self._torques(snapshot, arrays, req, "point {}")
        width = len(req.joint_names)
        resp.efforts = float_array(request_columns(tau, arrays.index, width))
        self._summary(resp, arrays, check, width, "point {}")

    def _torques(self, snapshot: ModelSnapshot, arrays, req, point: str):
        """(τ (k, n) model order, effort check) of checked arrays; ``req`` has the include_*
        flags and ``external_wrenches``; ``point`` names point i in messages (``point.format(i)``)."""
        robot = snapshot.robot
        wrenches = [external_wrench(w, robot, f"external_wrenches[{k}]")
                    for k, w in enumerate(req.external_wrenches)]
        dyn = self._cache.get(snapshot)
        tau = dyn.inverse_dynamics_batch(
            arrays.positions, arrays.velocities, arrays.accelerations, wrenches,
            include_gravity=req.include_gravity, include_friction=req.include_friction,
            include_payload=req.include_payload)
        finite = np.isfinite(tau).all(axis=1)
        if not finite.all():
            raise ValueError(f"{point.format(int(np.argmin(finite)))}: the torques are not "
                             "finite (inputs too large)")
        return tau, dyn.effort_check(tau)

    @staticmethod
    def _summary(resp, arrays, check, width: int, point: str) -> None:
        """peak_effort (request joint order), the limit check and the message."""
        resp.peak_effort = per_request_joint(check.peak, arrays.index, width)
        resp.within_limits = check.within_limits
        resp.first_violation_index = check.first_violation_index
        notes = []
        if not check.within_limits:
            notes.append(f"effort limit of {check.violating_joint} exceeded first at "
                         f"{point.format(check.first_violation_index)}: "
                         f"|tau| = {abs(check.violating_effort):.4f} > {check.violating_limit:.4f}")
        if arrays.ignored:
            notes.append(f"ignored joints not in the model: {', '.join(arrays.ignored)}")
        resp.message = "; ".join(notes)

    # ------------------------------------------------------- dynamics terms
    def dynamics_terms(self, snapshot: ModelSnapshot, req, resp) -> None:
        """M, C, G, F, J, Λ, μ, p, J̄ᵀF and manipulability at one state (model joint order)."""
        robot = snapshot.robot
        q, v = joint_state_arrays(req.state, robot, "state")
        frame = req.frame or robot.tip_frame
        robot.frame_id(frame, "frame")
        dyn = self._cache.get(snapshot)
        terms = {
            "mass_matrix": dyn.mass_matrix(q),
            "coriolis_matrix": dyn.coriolis_matrix(q, v),
            "gravity": dyn.gravity_torques(q),
            "friction": dyn.friction_torques(v),
            "jacobian": dyn.jacobian(q, frame),
        }
        ops = dyn.operational_space(q, v, frame)
        terms.update(cartesian_inertia=ops.inertia, cartesian_coriolis=ops.coriolis,
                     cartesian_gravity=ops.gravity, cartesian_friction=ops.friction)
        for name, value in terms.items():
            if not np.isfinite(value).all():
                raise ValueError(f"state: {name} is not finite (inputs too large)")
            setattr(resp, name, float_array(value))
        result = dyn.manipulability(q, frame, snapshot.settings.torque_weighting)
        resp.joint_names = list(robot.joint_names)
        resp.manipulability = fill_manipulability(
            ManipulabilityMsg(), result, req.state.header.stamp, robot.base_frame, frame)
        resp.message = "near singular" if result.near_singular else ""


def answer(state_provider, errors: InternalErrors, work, request, response_type):
    """``work(snapshot, request, response)`` answered as every service here answers.

    No model yet, or a ``ValueError``: ``success: false`` with its message;
    any other exception: ``internal error: <Type>``, logged once per type by
    ``errors``; else ``success: true``.
    """
    response = response_type()
    try:
        snapshot = state_provider()
        if snapshot is None:
            raise ValueError("no robot model loaded yet (waiting for robot_description)")
        work(snapshot, request, response)
        response.success = True
        return response
    except ValueError as exc:
        failed = response_type(success=False, message=str(exc))
    except Exception as exc:  # never let an exception escape a service callback
        failed = response_type(success=False, message=errors.report(work.__name__, exc))
    if hasattr(failed, "first_violation_index"):
        failed.first_violation_index = -1   # no violation found (none looked for)
    return failed
