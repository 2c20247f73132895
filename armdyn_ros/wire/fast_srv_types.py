"""InverseDynamics classes for rclpy that skip its per-point Python message objects.

rclpy (7.1, ``rclpy/src/rclpy/utils.cpp``) converts a service's messages
with four capsules it reads from the message class's metaclass (through
the class for an instance): ``_CREATE_ROS_MESSAGE``, ``_CONVERT_FROM_PY``,
``_CONVERT_TO_PY``, ``_DESTROY_ROS_MESSAGE``; the service type gives
``_TYPE_SUPPORT``.  ``FastTypes`` builds a service type with rosidl's own
create/destroy and type support (so the wire format and the C messages are
exactly armdyn_interfaces/srv/InverseDynamics) and the conversions of the C
kernel ``armdyn_ros.wire._native_srv_codec``:

* server: a taken request becomes a ``RequestView`` (the C message, moved,
  nothing copied; arrays read from it on demand, so a request over
  ``limits.max_trajectory_points`` is refused before any array is built);
  the answer is a ``FastResponse`` whose torques trajectory the kernel
  builds from the viewed request (header, joint_names, points echoed) and a
  (k, width) effort array;
* client: ``FastRequest`` carries numpy arrays (``wire``), and a taken
  response is a tuple of plain values and buffers (``decode_response``).

Taking a long request this way costs a small fraction of rclpy's own
conversion (docs/performance.md).  Callers get the types from
``fast_srv_check.fast_types()``, which is None when the kernel is not built,
``ARMDYN_NATIVE=0``, or the start-up self-check finds any difference from
rclpy's own (de)serialisation; callers then use the plain types.

What this relies on that is not public API of rclpy or rosidl:

* rclpy 7 converts through the four capsules ``_CREATE_ROS_MESSAGE``,
  ``_CONVERT_FROM_PY``, ``_CONVERT_TO_PY``, ``_DESTROY_ROS_MESSAGE`` of a
  message class's metaclass (the generated ``Metaclass_*`` sets them in
  ``__import_type_support__``), with the signatures the generated Python
  bindings use;
* the memory of strings and sequences that rosidl's ``fini`` frees comes
  from rcutils' default allocator, i.e. malloc/free, so the kernel
  allocates with malloc;
* rosidl's fini accepts all-zero sequence elements (points, strings with
  NULL data, wrenches), so the kernel calloc's them instead of calling init.

The C message layout is not assumed: the kernel includes the generated
struct headers of armdyn_interfaces and the common interfaces (setup.py
finds them), so the compiler checks every field.  A change of either
behaviour above is caught by the start-up self-check, which then falls back.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from armdyn_interfaces.srv import InverseDynamics
from geometry_msgs.msg import WrenchStamped

from .trajectory import checked_trajectory, stacked_field

KERNEL = "armdyn_ros.wire._native_srv_codec"
FIELDS = {"positions": 0, "velocities": 1, "accelerations": 2, "effort": 3}


class RequestView:
    """A taken InverseDynamics request held as its C message (server side).

    ``count`` points; ``joint_names``; ``header`` (sec, nanosec, frame_id);
    the three ``include_*`` flags; ``lengths(field)`` and ``stack(field,
    width)`` read one float64[] field of every point.
    """

    def __init__(self, kernel, capsule):
        self._kernel = kernel
        self.capsule = capsule
        (self.count, self.joint_names, self.header, self.include_gravity,
         self.include_friction, self.include_payload, self._wrenches) = kernel.view_info(capsule)

    def lengths(self, field: str) -> np.ndarray:
        """Number of values of ``field`` at each point, (count,) int64."""
        return np.frombuffer(self._kernel.view_lengths(self.capsule, FIELDS[field]), np.int64)

    def stack(self, field: str, width: int) -> np.ndarray:
        """``field`` of every point as a (count, width) float64 array (every point has width)."""
        data = self._kernel.view_stack(self.capsule, FIELDS[field], width)
        return np.frombuffer(data, np.float64).reshape(self.count, width)

    def external_wrenches(self) -> list[WrenchStamped]:
        """The request's wrenches as messages (for ``conversions.external_wrench``)."""
        return [wrench_message(*w) for w in self._wrenches]

    def trajectory_arrays(self, robot, max_points: int):
        """``conversions.trajectory_arrays`` of the viewed trajectory: same checks and messages."""
        def stack(field, width, optional):
            return stacked_field(self.lengths(field), lambda: self.stack(field, width),
                                 field, width, optional)
        return checked_trajectory(list(self.joint_names), self.count, stack, robot, max_points)


def wrench_message(frame_id: str, sec: int, nanosec: int, fx: float, fy: float, fz: float,
                   tx: float, ty: float, tz: float) -> WrenchStamped:
    """A WrenchStamped of the kernel's wrench tuple (force N, torque N·m, in ``frame_id``)."""
    msg = WrenchStamped()
    msg.header.frame_id = frame_id
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    f, t = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z, t.x, t.y, t.z = fx, fy, fz, tx, ty, tz
    return msg


class _FastResponseBase:
    """Server answer: the fields of InverseDynamics.Response, the torques as ``echo``."""

    __slots__ = ("success", "message", "peak_effort", "within_limits", "first_violation_index",
                 "_echo", "_effort")

    def __init__(self, success: bool = False, message: str = ""):
        self.success = success
        self.message = message
        self.peak_effort = None            # float64 buffer (request width) or None = empty
        self.within_limits = False
        self.first_violation_index = -1   # -1 = no violation found
        self._echo = None
        self._effort = None

    def echo(self, view: RequestView, effort: np.ndarray) -> None:
        """torques := the viewed request's trajectory with ``effort`` (count, width) filled."""
        self._effort = np.ascontiguousarray(effort, dtype=np.float64)
        if self._effort.shape != (view.count, len(view.joint_names)):
            raise ValueError(f"effort: expected shape {(view.count, len(view.joint_names))}, "
                             f"got {self._effort.shape}")
        self._echo = view.capsule


class _FastRequestBase:
    """Client request: ``_wire`` is what the kernel's request_from_py reads (see ``wire``)."""

    __slots__ = ("_wire",)

    def __init__(self, wire: tuple = None):
        self._wire = wire


def wire(joint_names, positions, velocities=None, accelerations=None, times=None,
         include_gravity=True, include_friction=True, include_payload=True,
         external_wrenches=(), header=(0, 0, "")) -> tuple:
    """The kernel's request tuple: (k, n) float64 arrays, ``times`` (k,) seconds (None = 0).

    ``external_wrenches``: (frame_id, fx, fy, fz, tx, ty, tz) each, in N and N·m.
    """
    names = [str(name) for name in joint_names]
    q = np.ascontiguousarray(positions, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != len(names):
        raise ValueError(f"positions: expected shape (k, {len(names)}), got {q.shape}")
    k = q.shape[0]
    arrays = [q]
    for name, values in (("velocities", velocities), ("accelerations", accelerations)):
        if values is not None:
            values = np.ascontiguousarray(values, dtype=np.float64)
            if values.shape != q.shape:
                raise ValueError(f"{name}: expected shape {q.shape}, got {values.shape}")
        arrays.append(values)
    stamps = np.zeros((k, 2), np.int64)
    if times is not None:
        times = np.asarray(times, dtype=np.float64)
        if times.shape != (k,) or not np.isfinite(times).all():
            raise ValueError(f"times: expected {k} finite values (s)")
        stamps[:, 0], stamps[:, 1] = np.divmod(np.round(times * 1e9).astype(np.int64),
                                               1_000_000_000)
    wrenches = [(str(w[0]), 0, 0, *map(float, w[1:7])) for w in external_wrenches]
    sec, nanosec, frame = header
    return (names, (int(sec), int(nanosec), str(frame)), *arrays, stamps,
            bool(include_gravity), bool(include_friction), bool(include_payload), wrenches)


def decode_response(answer: tuple) -> SimpleNamespace:
    """A response tuple of the kernel as numpy: efforts (k, width) or None if ragged."""
    success, message, names, lengths, efforts, peak, within, first = answer
    lengths = np.frombuffer(lengths, np.int64)
    flat = np.frombuffer(efforts, np.float64)
    width = len(names)
    uniform = bool((lengths == width).all())
    return SimpleNamespace(
        success=success, message=message, joint_names=names,
        effort=flat.reshape(lengths.size, width) if uniform else None,
        effort_lengths=lengths, peak_effort=np.frombuffer(peak, np.float64),
        within_limits=within, first_violation_index=first)


class FastTypes:
    """The service type and its two message classes on one kernel (see module doc)."""

    def __init__(self, kernel):
        self.kernel = kernel
        real = type(InverseDynamics)
        real.__import_type_support__()
        request_meta, response_meta = type(InverseDynamics.Request), type(InverseDynamics.Response)
        kernel.configure(request_meta._CREATE_ROS_MESSAGE, request_meta._DESTROY_ROS_MESSAGE)
        self.Request = self._message("FastInverseDynamicsRequest", _FastRequestBase, request_meta,
                                     kernel.REQUEST_TO_VIEW, kernel.REQUEST_FROM_PY)
        self.Response = self._message("FastInverseDynamicsResponse", _FastResponseBase,
                                      response_meta, kernel.RESPONSE_TO_PY,
                                      kernel.RESPONSE_FROM_PY)
        meta = type("Metaclass_FastInverseDynamics", (type,),
                    {"_TYPE_SUPPORT": real._TYPE_SUPPORT})
        self.srv = meta("FastInverseDynamics", (), {"Request": self.Request,
                                                    "Response": self.Response})

    @staticmethod
    def _message(name, base, real_meta, to_py, from_py):
        meta = type(f"Metaclass_{name}", (type,), {
            "_CREATE_ROS_MESSAGE": real_meta._CREATE_ROS_MESSAGE,
            "_DESTROY_ROS_MESSAGE": real_meta._DESTROY_ROS_MESSAGE,
            "_TYPE_SUPPORT": real_meta._TYPE_SUPPORT,
            "_CONVERT_TO_PY": to_py, "_CONVERT_FROM_PY": from_py})
        return meta(name, (base,), {"__slots__": ()})

    def view(self, capsule) -> RequestView:
        return RequestView(self.kernel, capsule)
