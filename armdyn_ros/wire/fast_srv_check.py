"""Start-up self-check of ``fast_srv_types`` against rclpy's own (de)serialisation.

Every conversion of the kernel runs on a request and a response whose every
field holds a distinct value (non-ASCII strings, ragged effort, both flag
values, two wrenches): bytes serialised by rclpy from its own message
classes are taken through the fast classes, and bytes serialised through the
fast classes are read back with rclpy's classes, and everything must be
equal to the typed messages.  A wrong C layout or allocation shows here as a
difference, and the node then uses rclpy's types.

``fast_types()`` is the one entry point for callers: the checked types,
built once per process, or None (``fallback_reason()`` says why).
"""

from __future__ import annotations

import numpy as np
from armdyn_interfaces.srv import InverseDynamics
from rclpy.serialization import deserialize_message, serialize_message
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ..core import native
from .fast_srv_types import KERNEL, FastTypes, decode_response, wire, wrench_message

NAMES = ["j1", "jöint_2", "j3"]
HEADER = (123, 456_789, "base ü")
WRENCHES = [("tool", 1.0, -2.0, 3.5, 0.25, -0.5, 7.0), ("", -1e-3, 0.0, 2e6, 1.0, 2.0, 3.0)]


def _arrays():
    q = np.arange(9.0).reshape(3, 3) * 0.1 - 0.3
    return q, q * 2 + 1e-7, -q - 5.0, np.array([0.0, 0.001, 1.5])


def _typed_request(velocities: bool = True) -> InverseDynamics.Request:
    q, v, a, t = _arrays()
    req = InverseDynamics.Request(include_gravity=False, include_friction=True,
                                  include_payload=False)
    req.trajectory.header.stamp.sec, req.trajectory.header.stamp.nanosec = HEADER[:2]
    req.trajectory.header.frame_id = HEADER[2]
    req.trajectory.joint_names = list(NAMES)
    for i in range(3):
        p = JointTrajectoryPoint(positions=q[i].tolist(), accelerations=a[i].tolist())
        if velocities:
            p.velocities = v[i].tolist()
        ns = int(round(t[i] * 1e9))
        p.time_from_start.sec, p.time_from_start.nanosec = divmod(ns, 1_000_000_000)
        req.trajectory.points.append(p)
    req.external_wrenches = [wrench_message(frame, 0, 0, *values) for frame, *values in WRENCHES]
    return req


def _typed_response(req, effort, message: str) -> InverseDynamics.Response:
    traj = JointTrajectory(header=req.trajectory.header, joint_names=list(NAMES))
    for point, row in zip(req.trajectory.points, effort):
        traj.points.append(JointTrajectoryPoint(
            positions=point.positions, velocities=point.velocities,
            accelerations=point.accelerations, effort=row.tolist(),
            time_from_start=point.time_from_start))
    return InverseDynamics.Response(success=True, message=message, torques=traj,
                                    peak_effort=[1.0, -2.0, 3.0], within_limits=True,
                                    first_violation_index=-1)


def _server(types) -> str | None:
    req = _typed_request()
    req.trajectory.points[0].effort = [4.0]          # ragged effort: read, never used
    view = types.view(deserialize_message(serialize_message(req), types.Request))
    if (view.count, view.joint_names, view.header) != (3, NAMES, HEADER):
        return f"request view: {(view.count, view.joint_names, view.header)}"
    if (view.include_gravity, view.include_friction, view.include_payload) != (False, True, False):
        return "request view: include_* flags differ"
    if view.external_wrenches() != list(req.external_wrenches):
        return "request view: external_wrenches differ"
    for field in ("positions", "velocities", "accelerations", "effort"):
        if view.lengths(field).tolist() != [len(getattr(p, field)) for p in req.trajectory.points]:
            return f"request view: lengths of {field} differ"
    q, v, a, _ = _arrays()
    for field, expected in (("positions", q), ("velocities", v), ("accelerations", a)):
        if not np.array_equal(view.stack(field, 3), expected):
            return f"request view: {field} differ"
    req.trajectory.points[0].effort = []
    effort = np.arange(9.0).reshape(3, 3) * 1.5 - 2.0
    fast = types.Response(success=True, message="nöte")
    fast.peak_effort = np.array([1.0, -2.0, 3.0])
    fast.within_limits, fast.first_violation_index = True, -1
    fast.echo(view, effort)
    got = deserialize_message(serialize_message(fast), InverseDynamics.Response)
    if got != _typed_response(req, effort, "nöte"):
        return "response: differs from rclpy's"
    failed = deserialize_message(serialize_message(types.Response(success=False, message="no")),
                                 InverseDynamics.Response)
    if failed != InverseDynamics.Response(success=False, message="no"):
        return "failure response: differs from rclpy's"
    return None


def _client(types) -> str | None:
    q, v, a, t = _arrays()
    for velocities in (v, None):
        fast = types.Request(wire(NAMES, q, velocities, a, t, include_gravity=False,
                                  include_friction=True, include_payload=False,
                                  external_wrenches=WRENCHES, header=HEADER))
        got = deserialize_message(serialize_message(fast), InverseDynamics.Request)
        if got != _typed_request(velocities is not None):
            return "client request: differs from rclpy's"
    effort = np.arange(9.0).reshape(3, 3) - 4.0
    typed = _typed_response(_typed_request(), effort, "ok ü")
    typed.torques.points[2].effort = [1.0]            # ragged: no (k, width) array
    for ragged in (True, False):
        answer = decode_response(deserialize_message(serialize_message(typed), types.Response))
        expected_effort = None if ragged else effort
        if ((answer.success, answer.message, answer.joint_names, answer.within_limits,
             answer.first_violation_index) != (True, "ok ü", NAMES, True, -1)
                or answer.peak_effort.tolist() != [1.0, -2.0, 3.0]
                or answer.effort_lengths.tolist() != [3, 3, 1 if ragged else 3]
                or (answer.effort is None) != ragged
                or (not ragged and not np.array_equal(answer.effort, expected_effort))):
            return "client response: differs from rclpy's"
        typed.torques.points[2].effort = effort[2].tolist()
    return None


def self_check(types) -> str | None:
    """None when every fast conversion matches rclpy's own, else what differs."""
    return _server(types) or _client(types)


_STATE: dict = {}


def fast_types() -> FastTypes | None:
    """The checked fast types, or None (then ``fallback_reason()`` says why); built once."""
    if "types" not in _STATE:
        kernel = native.load(KERNEL)
        types, reason = None, None
        if kernel is None:
            reason = ("disabled by ARMDYN_NATIVE=0" if not native.enabled()
                      else f"{KERNEL} is not built")
        else:
            try:
                types = FastTypes(kernel)
                reason = self_check(types)
            except Exception as exc:   # any failure means: use rclpy's own types
                reason = f"{type(exc).__name__}: {exc}"
            if reason is not None:
                types = None
        _STATE["types"], _STATE["reason"] = types, reason
    return _STATE["types"]


def fallback_reason() -> str | None:
    """Why ``fast_types()`` is None (None when it is not)."""
    fast_types()
    return _STATE["reason"]
