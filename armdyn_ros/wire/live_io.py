"""The live path's per-message conversions in as few Python-level calls as possible.

``LiveIO`` composes the conversions of one model (``JointStateReader``, two
``JointStateWriter``, ``WrenchWriter``) and gives the joint_states callback
two calls per message:

* ``read(msg)`` → ``(sec, nanosec, t)`` (stamp: int32 s, uint32 ns, and
  t = sec + 1e-9·nanosec in s), the model joints' positions (rad or m) and
  velocities then in ``q`` and ``v`` (model order, float64[n], valid until the
  next call: the kernel's buffers, or without it the reader's arrays); raises
  ``conversions.Rejected`` as ``JointStateReader`` does;
* ``patch(sec, nanosec, tau, gravity, wrench)`` → ``(torques, gravity,
  wrench, over_limit)``: what to publish on ~/joint_torques (τ in N·m with
  ``q``, ``v`` echoed), ~/gravity_torques (G in N·m, ``q``) and ~/base_wrench
  ([f; τ] in N, N·m, base frame), and whether some |τᵢ| exceeds its URDF effort
  limit; None when τ, G or the wrench has a NaN/Inf (nothing to publish).

With the C kernel (``armdyn_ros.wire._native_live_io``, loaded by
``native.load``) ``fast_read`` is its ``Reader.read``, which takes the usual
serialised message with ``_read_fast``'s acceptance rules in one call and
returns None for anything else, and ``patch`` is its ``Outputs.patch``, which
writes the writers' own templates (rclpy's serialisation, offsets found by
``SerializedTemplate``) and returns their bytes.  Without the kernel (not
built, ``ARMDYN_NATIVE=0``, or a writer without a template) ``fast_read``
always gives None and ``read``/``patch`` are the conversions module's Python
paths; both ways give the same bytes and accept and reject the same
messages (test/node/test_live_io.py).
"""

from __future__ import annotations

import math
import struct

import numpy as np

from ..core import native
from .messages import (JointStateReader, JointStateWriter, Rejected, WrenchWriter,
                       deserialize_joint_state)
from ..core import RobotModel

KERNEL = native.load("armdyn_ros.wire._native_live_io")
# sources of the kernel's template blocks
_Q, _V, _TAU, _GRAVITY, _WRENCH = range(5)

__all__ = ["KERNEL", "LiveIO", "Rejected", "message_effort"]
_CDR_LE = b"\x00\x01\x00\x00"
_U32 = struct.Struct("<I")
_EMPTY = np.zeros(0)


def _no_fast_read(msg) -> None:
    """The fallback's ``fast_read``: every message takes ``read_python``."""
    return None


def _offset(view: np.ndarray, buffer: bytearray) -> int:
    """Byte offset of a numpy view into ``buffer``."""
    base = np.frombuffer(buffer, np.uint8).__array_interface__["data"][0]
    return view.__array_interface__["data"][0] - base


class LiveIO:
    """Input reading and output patching of the live path for one model (see module doc)."""

    def __init__(self, robot: RobotModel, kernel=KERNEL):
        n = robot.n
        base = robot.base_frame
        self.reader = JointStateReader(robot)
        self.torques = JointStateWriter(robot, base)
        self.gravity = JointStateWriter(robot, base, velocity=False)
        self.wrench = WrenchWriter(base)
        self.limits = np.ascontiguousarray(robot.effort_limits, dtype=np.float64)
        self._limit_list = self.limits.tolist()
        self.q = np.zeros(n)
        self.v = np.zeros(n)
        self._names = None            # the reader's name bytes the kernel reader has
        #: True when ``patch`` gives bytes (every writer has its template), else typed messages
        self.serialized = all(w.template is not None for w in (self.torques, self.gravity, self.wrench))
        self.native_reader = self.native_outputs = None
        self.fast_read = _no_fast_read
        self.patch = self.patch_python
        if kernel is not None:
            self.native_reader = kernel.Reader(self.q, self.v)
            self.fast_read = self.native_reader.read
            self.native_outputs = self._outputs(kernel)
            if self.native_outputs is not None:
                self.patch = self.native_outputs.patch

    # ------------------------------------------------------------ input
    def read(self, msg) -> tuple[int, int, float]:
        """One joint_states message (serialised bytes or a JointState) → (sec, nanosec, t)."""
        stamp = self.fast_read(msg)
        return stamp if stamp is not None else self.read_python(msg)

    def read_python(self, msg) -> tuple[int, int, float]:
        """``read`` by ``JointStateReader`` (any message; the kernel reader follows its names)."""
        reader = self.reader
        try:
            if type(msg) is bytes:
                q, v, sec, nanosec = reader.read_serialized(msg)
            else:
                q, v = reader.read(msg)
                sec, nanosec = msg.header.stamp.sec, msg.header.stamp.nanosec
        finally:
            if reader.name_bytes is not self._names:   # new bytes only where rclpy deserialised
                self._set_names()
        if self.native_reader is None:   # the reader's arrays, valid until its next call
            self.q, self.v = q, v
        else:                            # the kernel's buffers (its Outputs reads them)
            self.q[:] = q
            self.v[:] = v
        return sec, nanosec, sec + 1e-9 * nanosec

    def _set_names(self) -> None:
        """Give the kernel reader the name field the Python fast path now accepts."""
        reader = self.reader
        names, known = reader.name_bytes, self._names
        self._names = names
        if self.native_reader is None or names == known:
            return
        if names is None or reader.count < 1:
            self.native_reader.set_names(None)
            return
        length, parts = names
        pattern = bytearray(length)
        for offset, part in parts:
            pattern[offset:offset + len(part)] = part
        self.native_reader.set_names(bytes(pattern), tuple((o, len(p)) for o, p in parts),
                                     reader.count, tuple(reader.index.tolist()))

    # ----------------------------------------------------------- outputs
    def patch_python(self, sec: int, nanosec: int, tau: np.ndarray, gravity: np.ndarray,
                     wrench: np.ndarray):
        """``patch`` by the writers' ``serialized`` (bytes, or typed messages without a template)."""
        efforts = tau.tolist()
        # a Python float sum is NaN/Inf when some value is; it also overflows for large
        # finite values, so only then is each value checked
        if not math.isfinite(sum(efforts) + sum(gravity.tolist()) + sum(wrench.tolist())) and not (
                np.isfinite(tau).all() and np.isfinite(gravity).all() and np.isfinite(wrench).all()):
            return None
        q = self.q
        over = False
        for value, limit in zip(efforts, self._limit_list):
            if abs(value) > limit:
                over = True
                break
        return (self.torques.serialized(sec, nanosec, q, self.v, tau),
                self.gravity.serialized(sec, nanosec, q, None, gravity),
                self.wrench.serialized(sec, nanosec, wrench), over)

    def _outputs(self, kernel):
        """The kernel's ``Outputs`` on the writers' templates, or None (a writer has none, or the
        kernel's bytes differ from the writers' own for test values)."""
        templates = [w.template for w in (self.torques, self.gravity, self.wrench)]
        if any(t is None for t in templates):
            return None
        sources = ((_Q, _V, _TAU), (_Q, _V, _GRAVITY), (_WRENCH,))
        specs = tuple(
            (t.buffer, t.stamp_at, tuple((_offset(view, t.buffer), src)
                                          for view, src in zip(t.views, srcs) if view.size))
            for t, srcs in zip(templates, sources))
        outputs = kernel.Outputs(self.q, self.v, self.limits, specs)
        # check: the kernel's bytes are the writers' own for distinct test values
        n = self.q.size
        self.q[:], self.v[:] = np.linspace(-1.0, 1.0, n), np.linspace(2.0, 3.0, n)
        tau, gravity, wrench = np.linspace(4.0, 5.0, n), np.linspace(6.0, 7.0, n), np.arange(8.0, 14.0)
        got = outputs.patch(7, 8, tau, gravity, wrench)
        want = self.patch_python(7, 8, tau, gravity, wrench)
        self.q[:] = self.v[:] = 0.0
        return outputs if got == want else None


def message_effort(msg) -> np.ndarray:
    """The ``effort`` array of one joint_states message (serialised bytes or a JointState), in
    the message's order (float64, maybe empty; a view of the bytes, valid while they live).

    Read only by the estimation path (``estimation.enabled``): the bytes are walked field by
    field (header, names, position, velocity) in plain little-endian CDR, as
    ``JointStateReader`` reads them; anything else (big-endian, a truncated message) is
    deserialised by rclpy, so both ways give the same values (test/node/test_live_io.py).
    ``Rejected`` ("malformed") for bytes that do not deserialise.
    """
    if type(msg) is not bytes:
        return np.frombuffer(msg.effort, dtype=np.float64) if len(msg.effort) else _EMPTY
    fast = _effort_fast(msg)
    if fast is not None:
        return fast
    return message_effort(deserialize_joint_state(msg))


def _effort_fast(data: bytes) -> np.ndarray | None:
    """``message_effort`` of little-endian CDR bytes, or None (another encoding, truncated)."""
    if not data.startswith(_CDR_LE):
        return None
    unpack = _U32.unpack_from
    try:
        (frame_length,) = unpack(data, 12)
        at = (16 + frame_length + 3) & ~3
        (count,) = unpack(data, at)
        at += 4
        for _ in range(count):
            at = (at + 3) & ~3
            (length,) = unpack(data, at)
            at += 4 + length
        for field in range(3):   # position, velocity, effort
            at = (at + 3) & ~3
            (size,) = unpack(data, at)
            if field == 2:
                if size == 0:
                    return _EMPTY
                at = 4 + ((at + 7) & ~7)
                return np.frombuffer(data, np.float64, size, at)
            at = 4 + ((at + 7) & ~7) + 8 * size
    except (struct.error, ValueError):
        return None
    return None
