"""A numpy client of ``~/inverse_dynamics`` (armdyn_interfaces/srv/InverseDynamics).

``InverseDynamicsClient(node, "/armdyn/inverse_dynamics").call(joint_names, q, v, a)``
sends (k, n) arrays and returns an ``InverseDynamicsResult`` with the torques
as a (k, n) array.  With the C kernel (``fast_srv_types``) the messages are
converted without rclpy's per-point Python objects (docs/performance.md);
without it (not built, ``ARMDYN_NATIVE=0``,
or a failed self-check) the same calls use rclpy's own message classes.  The
wire format is the srv type's either way, so it works with any server.

Units: rad (m), rad/s, rad/s², s; torques N·m (N); columns in ``joint_names``
order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import rclpy
from armdyn_interfaces.srv import InverseDynamics
from trajectory_msgs.msg import JointTrajectoryPoint

from ..wire.fast_srv_check import fast_types
from ..wire.fast_srv_types import decode_response, wire, wrench_message


@dataclass
class InverseDynamicsResult:
    """A response as numpy.  ``torques`` (k, n) N·m (N) in ``joint_names`` order ((0, 0)
    when the call failed: no points, no names; None if a server's efforts are ragged);
    ``peak_effort`` (n,) max |τ| per joint; ``first_violation_index`` -1 within limits."""

    success: bool
    message: str
    joint_names: list[str]
    torques: np.ndarray | None
    peak_effort: np.ndarray
    within_limits: bool
    first_violation_index: int


def typed_request(joint_names, positions, velocities=None, accelerations=None, times=None,
                  include_gravity=True, include_friction=True, include_payload=True,
                  external_wrenches=(), header=(0, 0, "")) -> InverseDynamics.Request:
    """The request of ``fast_srv_types.wire``'s arguments as rclpy's message (the fallback)."""
    names, (sec, nanosec, frame), q, v, a, stamps, g, f, p, wrenches = wire(
        joint_names, positions, velocities, accelerations, times, include_gravity,
        include_friction, include_payload, external_wrenches, header)
    req = InverseDynamics.Request(include_gravity=g, include_friction=f, include_payload=p)
    req.trajectory.header.stamp.sec, req.trajectory.header.stamp.nanosec = sec, nanosec
    req.trajectory.header.frame_id = frame
    req.trajectory.joint_names = names
    points = []
    for i in range(q.shape[0]):
        point = JointTrajectoryPoint(positions=q[i].tolist())
        if v is not None:
            point.velocities = v[i].tolist()
        if a is not None:
            point.accelerations = a[i].tolist()
        point.time_from_start.sec, point.time_from_start.nanosec = map(int, stamps[i])
        points.append(point)
    req.trajectory.points = points
    req.external_wrenches = [wrench_message(*w) for w in wrenches]
    return req


def result_of(response) -> InverseDynamicsResult:
    """An ``InverseDynamicsResult`` of either a fast response tuple or a typed response."""
    if isinstance(response, tuple):
        r = decode_response(response)
        return InverseDynamicsResult(r.success, r.message, r.joint_names, r.effort,
                                     r.peak_effort, r.within_limits, r.first_violation_index)
    names = list(response.torques.joint_names)
    points = response.torques.points
    uniform = all(len(point.effort) == len(names) for point in points)
    torques = (np.array([point.effort for point in points], dtype=np.float64).reshape(
        len(points), len(names)) if uniform else None)
    return InverseDynamicsResult(response.success, response.message, names, torques,
                                 np.array(response.peak_effort, dtype=np.float64),
                                 response.within_limits, response.first_violation_index)


class InverseDynamicsClient:
    """Calls ``service_name`` from ``node`` with numpy arrays (see module doc)."""

    def __init__(self, node, service_name: str, qos_profile=None, fast: bool = True):
        self.node = node
        self.types = fast_types() if fast else None
        srv = InverseDynamics if self.types is None else self.types.srv
        kwargs = {} if qos_profile is None else {"qos_profile": qos_profile}
        self.client = node.create_client(srv, service_name, **kwargs)

    @property
    def fast(self) -> bool:
        """True when the C conversions are in use."""
        return self.types is not None

    def request(self, joint_names, positions, velocities=None, accelerations=None, **options):
        """The request object for ``call_async`` (arguments of ``fast_srv_types.wire``)."""
        if self.types is None:
            return typed_request(joint_names, positions, velocities, accelerations, **options)
        return self.types.Request(wire(joint_names, positions, velocities, accelerations,
                                       **options))

    def call_async(self, request):
        """rclpy Future of a ``request()``; its result goes through ``result_of``."""
        return self.client.call_async(request)

    def call(self, joint_names, positions, velocities=None, accelerations=None, *,
             executor=None, timeout_sec: float = 30.0, **options) -> InverseDynamicsResult:
        """Send, spin ``executor`` (default: rclpy's global one) until answered; TimeoutError."""
        future = self.call_async(self.request(joint_names, positions, velocities, accelerations,
                                              **options))
        if executor is None:
            rclpy.spin_until_future_complete(self.node, future, timeout_sec=timeout_sec)
        else:
            executor.spin_until_future_complete(future, timeout_sec=timeout_sec)
        if not future.done():
            self.client.remove_pending_request(future)
            raise TimeoutError(f"{self.client.srv_name}: no answer within {timeout_sec} s")
        return result_of(future.result())

    def wait_for_service(self, timeout_sec: float | None = None) -> bool:
        return self.client.wait_for_service(timeout_sec=timeout_sec)

    def destroy(self) -> None:
        self.node.destroy_client(self.client)
