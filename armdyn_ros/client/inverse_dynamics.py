"""A numpy client of ``~/inverse_dynamics_arrays`` (armdyn_interfaces/srv/InverseDynamicsArrays).

``InverseDynamicsClient(node, "/armdyn/inverse_dynamics_arrays").call(joint_names, q, v, a)``
sends (k, n) arrays and returns an ``InverseDynamicsResult`` with the torques
as a (k, n) array.  The arrays travel as the service's flat row-major
``float64[]`` fields, which rclpy converts through the buffer protocol (no
Python object per point), so 10,000 points cost about what the dynamics cost
(docs/performance.md).

Units: rad (m), rad/s, rad/s², s; torques N·m (N); columns in ``joint_names``
order.  ``external_wrenches``: ``geometry_msgs/WrenchStamped`` messages or
(frame_id, fx, fy, fz, tx, ty, tz) tuples (N, N·m), the wrench on the robot at
the frame's origin, in that frame; an empty frame_id means the tip frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import rclpy
from armdyn_interfaces.srv import InverseDynamicsArrays
from geometry_msgs.msg import WrenchStamped

from ..wire.messages import float_array, wrench_message


@dataclass
class InverseDynamicsResult:
    """A response as numpy.  ``torques`` (k, n) N·m (N) in ``joint_names`` order ((0, n)
    when the call failed); ``peak_effort`` (n,) max |τ| per joint (empty when it failed);
    ``first_violation_index`` -1 within limits and when the call failed."""

    success: bool
    message: str
    joint_names: list[str]
    torques: np.ndarray
    peak_effort: np.ndarray
    within_limits: bool
    first_violation_index: int


def request(joint_names, positions, velocities=None, accelerations=None, include_gravity=True,
            include_friction=True, include_payload=True,
            external_wrenches=()) -> InverseDynamicsArrays.Request:
    """The request of (k, n) arrays in ``joint_names`` order (velocities/accelerations None = zero).

    ``ValueError`` names an argument of the wrong shape.
    """
    names = [str(name) for name in joint_names]
    q = np.asarray(positions, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != len(names):
        raise ValueError(f"positions: expected shape (k, {len(names)}), got {q.shape}")
    req = InverseDynamicsArrays.Request(
        joint_names=names, positions=float_array(q), include_gravity=bool(include_gravity),
        include_friction=bool(include_friction), include_payload=bool(include_payload))
    for field, values in (("velocities", velocities), ("accelerations", accelerations)):
        if values is not None:
            values = np.asarray(values, dtype=np.float64)
            if values.shape != q.shape:
                raise ValueError(f"{field}: expected shape {q.shape}, got {values.shape}")
            setattr(req, field, float_array(values))
    req.external_wrenches = [w if isinstance(w, WrenchStamped)
                             else wrench_message(str(w[0]), 0, 0, *map(float, w[1:7]))
                             for w in external_wrenches]
    return req


def result_of(response: InverseDynamicsArrays.Response, joint_names) -> InverseDynamicsResult:
    """An ``InverseDynamicsResult`` of a response to a request with ``joint_names``."""
    names = list(joint_names)
    efforts = np.asarray(response.efforts, dtype=np.float64)
    width = max(len(names), 1)
    return InverseDynamicsResult(response.success, response.message, names,
                                 efforts.reshape(efforts.size // width, len(names)) if names
                                 else efforts.reshape(0, 0),
                                 np.asarray(response.peak_effort, dtype=np.float64),
                                 response.within_limits, response.first_violation_index)


class InverseDynamicsClient:
    """Calls ``service_name`` (an ``~/inverse_dynamics_arrays``) from ``node`` with numpy arrays."""

    def __init__(self, node, service_name: str, qos_profile=None):
        self.node = node
        kwargs = {} if qos_profile is None else {"qos_profile": qos_profile}
        self.client = node.create_client(InverseDynamicsArrays, service_name, **kwargs)

    def call_async(self, joint_names, positions, velocities=None, accelerations=None, **options):
        """rclpy Future of the request (arguments of ``request``); pass its result and the
        joint names to ``result_of``."""
        return self.client.call_async(request(joint_names, positions, velocities, accelerations,
                                              **options))

    def call(self, joint_names, positions, velocities=None, accelerations=None, *,
             executor=None, timeout_sec: float = 30.0, **options) -> InverseDynamicsResult:
        """Send, spin ``executor`` (default: rclpy's global one) until answered; TimeoutError."""
        future = self.call_async(joint_names, positions, velocities, accelerations, **options)
        if executor is None:
            rclpy.spin_until_future_complete(self.node, future, timeout_sec=timeout_sec)
        else:
            executor.spin_until_future_complete(future, timeout_sec=timeout_sec)
        if not future.done():
            self.client.remove_pending_request(future)
            raise TimeoutError(f"{self.client.srv_name}: no answer within {timeout_sec} s")
        return result_of(future.result(), joint_names)

    def wait_for_service(self, timeout_sec: float | None = None) -> bool:
        return self.client.wait_for_service(timeout_sec=timeout_sec)

    def destroy(self) -> None:
        self.node.destroy_client(self.client)
