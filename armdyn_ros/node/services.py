"""Handlers of ``~/inverse_dynamics`` and ``~/dynamics_terms``.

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

Fast path: ``~/inverse_dynamics`` is created with ``fast_srv_types`` (same
srv type on the wire, rclpy's per-point Python objects skipped on take and
send) when its C kernel is built and passes its start-up self-check; else
with rclpy's own types, and the reason is logged once.  Both paths run the
same checks with the same messages (``RequestView.trajectory_arrays``) and
give byte-identical answers.  The callback also takes a typed request (then
it answers a typed response), so it can be called directly.

Joint names: the model joints in any order, or a superset (extra joints are
ignored; their efforts are 0 and the message lists them).  A subset is an
error naming the missing joints (torques of a partial arm would be silently
wrong; set the ``joints`` parameter to model a sub-chain).
"""

from __future__ import annotations

import traceback

import numpy as np
from armdyn_interfaces.msg import Manipulability as ManipulabilityMsg
from armdyn_interfaces.srv import DynamicsTerms, InverseDynamics
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..wire.messages import external_wrench, fill_manipulability, float_array, joint_state_arrays
from ..wire.trajectory import per_request_joint, request_columns, torque_trajectory, trajectory_arrays
from ..wire.fast_srv_check import fallback_reason, fast_types
from ..core.settings import DynamicsCache, ModelSnapshot

SERVICE_QUEUE_DEPTH = 100
#: services default QoS (reliable, volatile) with a deeper request queue (see module doc)
SERVICE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=SERVICE_QUEUE_DEPTH,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)


class DynamicsServices:
    """The two services on ``host.node`` under the main node's private names (``host.service_name``)."""

    def __init__(self, host, state_provider):
        self._node = node = host.node
        callback_group = MutuallyExclusiveCallbackGroup()
        self._state = state_provider
        self._cache = DynamicsCache()
        self._logged: set[str] = set()
        self.fast = fast_types()
        if self.fast is None:
            node.get_logger().info(
                f"~/inverse_dynamics: rclpy's message types ({fallback_reason()})", once=True)
        self.inverse_dynamics_service = node.create_service(
            InverseDynamics if self.fast is None else self.fast.srv,
            host.service_name("inverse_dynamics"), self._inverse_dynamics_callback,
            qos_profile=SERVICE_QOS, callback_group=callback_group)
        self.dynamics_terms_service = node.create_service(
            DynamicsTerms, host.service_name("dynamics_terms"),
            lambda req, resp: self._answer(self.dynamics_terms, req, DynamicsTerms.Response),
            qos_profile=SERVICE_QOS, callback_group=callback_group)

    def _answer(self, work, request, response_type):
        return answer(self._state, self._node, self._logged, work, request, response_type)

    # ------------------------------------------------------ inverse dynamics
    def _inverse_dynamics_callback(self, req, resp):
        if isinstance(req, InverseDynamics.Request):   # typed (rclpy's types, or a direct call)
            return self._answer(self.inverse_dynamics, req, InverseDynamics.Response)
        return self._answer(self.inverse_dynamics_fast, req, self.fast.Response)

    def inverse_dynamics(self, snapshot: ModelSnapshot, req, resp) -> None:
        """τ along the trajectory, its peaks and the URDF effort-limit check."""
        arrays = trajectory_arrays(req.trajectory, snapshot.robot,
                                   snapshot.settings.max_trajectory_points)
        tau, check = self._torques(snapshot, arrays, req, req.external_wrenches)
        resp.torques = torque_trajectory(req.trajectory, arrays.index, tau)
        self._summary(resp, arrays, check, len(req.trajectory.joint_names))

    def inverse_dynamics_fast(self, snapshot: ModelSnapshot, capsule, resp) -> None:
        """``inverse_dynamics`` of a taken ``fast_srv_types`` request (a ``FastResponse``)."""
        view = self.fast.view(capsule)
        arrays = view.trajectory_arrays(snapshot.robot, snapshot.settings.max_trajectory_points)
        tau, check = self._torques(snapshot, arrays, view, view.external_wrenches())
        width = len(view.joint_names)
        resp.echo(view, request_columns(tau, arrays.index, width))
        self._summary(resp, arrays, check, width)

    def _torques(self, snapshot: ModelSnapshot, arrays, flags, wrench_msgs):
        """(τ (k, n) model order, effort check) of checked arrays; ``flags`` has the include_*."""
        robot = snapshot.robot
        wrenches = [external_wrench(w, robot, f"external_wrenches[{k}]")
                    for k, w in enumerate(wrench_msgs)]
        dyn = self._cache.get(snapshot)
        tau = dyn.inverse_dynamics_batch(
            arrays.positions, arrays.velocities, arrays.accelerations, wrenches,
            include_gravity=flags.include_gravity, include_friction=flags.include_friction,
            include_payload=flags.include_payload)
        finite = np.isfinite(tau).all(axis=1)
        if not finite.all():
            raise ValueError(f"trajectory.points[{int(np.argmin(finite))}]: the torques are not "
                             "finite (inputs too large)")
        return tau, dyn.effort_check(tau)

    @staticmethod
    def _summary(resp, arrays, check, width: int) -> None:
        """peak_effort (request joint order), the limit check and the message."""
        resp.peak_effort = per_request_joint(check.peak, arrays.index, width)
        resp.within_limits = check.within_limits
        resp.first_violation_index = check.first_violation_index
        notes = []
        if not check.within_limits:
            notes.append(f"effort limit of {check.violating_joint} exceeded first at "
                         f"trajectory.points[{check.first_violation_index}]: "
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


def answer(state_provider, node, logged: set, work, request, response_type):
    """``work(snapshot, request, response)`` answered as every service here answers.

    No model yet, or a ``ValueError``: ``success: false`` with its message;
    any other exception: ``internal error: <Type>``, logged once per type
    (``logged`` holds the types already logged); else ``success: true``.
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
        kind = type(exc).__name__
        if kind not in logged:
            logged.add(kind)
            node.get_logger().error(
                f"{work.__name__}: internal error {kind}: {exc}\n{traceback.format_exc()}")
        failed = response_type(success=False, message=f"internal error: {kind}")
    return failed
