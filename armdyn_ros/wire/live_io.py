"""The live path's per-message conversions in as few Python-level calls as possible.

``LiveIO`` composes the conversions of one model (``JointStateReader``, two
``JointStateWriter``, ``WrenchWriter``) and the merge of joint_states from
several publishers (``core.dynamics.live.JointMerge``: the last value of each
joint, as robot_state_publisher keeps it), and gives the joint_states
callback two calls per message:

* ``fast_read(msg)``, else ``read_python(msg)`` → ``(sec, nanosec, t)``
  (stamp: int32 s, uint32 ns, and t = sec + 1e-9·nanosec in s); the values
  of the model joints the message names are then merged into ``q`` and ``v``
  (every model joint's last value, model order, float64[n]); ``layout`` (a
  ``joint_state_layout.NameMap``) says which joints the message carried
  (``layout.full``: all of them, else ``layout.joints``) and
  ``follower_q`` the positions of the mimic joints it names.
  ``read_python`` raises ``messages.Ignored`` (no model joint named) and
  ``Rejected`` as ``JointStateReader`` does; ``fast_read`` gives None for
  whatever it does not take;
* ``patch(sec, nanosec, tau, gravity, wrench)`` → ``(torques, gravity,
  wrench, over_limit)``: what to publish on ~/joint_torques (τ in N·m with
  ``q``, ``v`` echoed), ~/gravity_torques (G in N·m, ``q``) and ~/base_wrench
  ([f; τ] in N, N·m, base frame), and whether some |τᵢ| exceeds its URDF effort
  limit; None when τ, G or the wrench has a NaN/Inf (nothing to publish).

With the C kernel (``armdyn_ros.wire._native_live_io``, loaded by
``native.load``) ``fast_read`` tries one kernel ``Reader`` per name list the
Python path has read (newest used first): each is the compiled form of
``JointStateReader._read_fast`` (the walk of ``joint_state_layout.arrays_at``
after a known name field, then the gather of ``NameMap.read_index``) and
returns None for anything else.  A name list with every model joint and no
mimic joint is gathered straight into ``q`` and ``v``; others into the
reader's own buffers, then scattered.  ``patch`` is its ``Outputs.patch``,
which writes the writers' own templates (rclpy's serialisation, offsets
found by ``SerializedTemplate``) and returns their bytes.  Without the kernel
(not built, ``ARMDYN_NATIVE=0``, or a writer without a template)
``fast_read`` always gives None and ``read_python``/``patch`` are the
conversions module's Python paths; both ways give the same values and
accept and reject the same messages, each checked against rclpy's own
deserialisation (test/node/test_live_io.py).
"""

from __future__ import annotations

import math

import numpy as np

from ..core import native
from ..core.dynamics.live import JointMerge
from .joint_state_layout import arrays_at, name_field, values
from .messages import (Ignored, JointStateReader, JointStateWriter, Rejected, WrenchWriter,
                       deserialize_joint_state)
from ..core import RobotModel

KERNEL = native.load("armdyn_ros.wire._native_live_io")
# sources of the kernel's template blocks
_Q, _V, _TAU, _GRAVITY, _WRENCH = range(5)

__all__ = ["KERNEL", "LiveIO", "Ignored", "Rejected", "message_effort", "MAX_AGE"]
_EMPTY = np.zeros(0)
#: default of ``joint_states.max_age`` (s): see docs/interfaces.md
MAX_AGE = 0.5


def _offset(view: np.ndarray, buffer: bytearray) -> int:
    """Byte offset of a numpy view into ``buffer``."""
    base = np.frombuffer(buffer, np.uint8).__array_interface__["data"][0]
    return view.__array_interface__["data"][0] - base


class LiveIO:
    """Input reading, merging and output patching of the live path for one model (module doc)."""

    def __init__(self, robot: RobotModel, kernel=KERNEL, max_age: float = MAX_AGE):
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
        #: every joint's last value and stamp (``q``, ``v`` are its buffers)
        self.merge = JointMerge(robot.joint_names, max_age, self.q, self.v)
        self.layout = None            # the NameMap of the message just read
        self.follower_q = _EMPTY      # positions of the mimic joints it names
        #: True when ``patch`` gives bytes (every writer has its template), else typed messages
        self.serialized = all(w.template is not None for w in (self.torques, self.gravity, self.wrench))
        self._kernel = kernel
        self._native: list[tuple] = []   # (NameMap, Reader.read, q buffer, v buffer), newest first
        self._known: set[int] = set()    # id() of the NameMaps that have a kernel reader
        self.native_outputs = None
        self.patch = self.patch_python
        if kernel is not None:
            self.native_outputs = self._outputs(kernel)
            if self.native_outputs is not None:
                self.patch = self.native_outputs.patch

    # ------------------------------------------------------------ input
    def fast_read(self, msg):
        """(sec, nanosec, t) of a message a kernel reader takes, merged; else None."""
        for entry in self._native:
            stamp = entry[1](msg)
            if stamp is not None:
                break
        else:
            return None
        layout = entry[0]
        if entry is not self._native[0]:
            self._native.remove(entry)
            self._native.insert(0, entry)
        self.layout = layout
        if entry[2] is self.q:   # every model joint, gathered in place
            self.merge.put_all(stamp[2])
        else:
            self._store(layout, entry[2], entry[3], stamp[2])
        return stamp

    def read_python(self, msg) -> tuple[int, int, float]:
        """The message by ``JointStateReader`` (any message), merged; see the module doc."""
        reader = self.reader
        try:
            if type(msg) is bytes:
                q, v, sec, nanosec = reader.read_serialized(msg)
            else:
                q, v = reader.read(msg)
                sec, nanosec = msg.header.stamp.sec, msg.header.stamp.nanosec
        except Rejected as exc:
            if exc.reason == "non_finite":   # a kernel reader may have written them in place
                bad = ~(np.isfinite(self.q) & np.isfinite(self.v))
                if bad.any():
                    self.merge.forget(np.flatnonzero(bad))
            raise
        finally:
            if self._kernel is not None and len(reader.fields) != len(self._known):
                self._learn()
        t = sec + 1e-9 * nanosec
        self.layout = layout = reader.layout
        self._store(layout, q, v, t)
        return sec, nanosec, t

    def _store(self, layout, q: np.ndarray, v: np.ndarray, t: float) -> None:
        """Merge the values of ``layout.read_index`` (model joints, then mimic joints)."""
        k = layout.index.size
        if k != q.size:
            self.follower_q = q[k:]
            q, v = q[:k], v[:k]
        self.merge.put(t, layout.joints, q, v)

    def _learn(self) -> None:
        """A kernel reader for each name field the Python path now accepts (newest first)."""
        fields = self.reader.fields
        ids = {id(layout) for _, layout in fields}
        if not ids >= self._known:   # the reader forgot its name lists: start again
            self._native, self._known = [], set()
        for field, layout in reversed(fields):
            if id(layout) in self._known:
                continue
            self._known.add(id(layout))
            if layout.empty:   # ignored by the Python path's fast check
                continue
            if layout.full and not layout.followers.size:
                q, v = self.q, self.v
            else:
                q, v = np.zeros(layout.read_index.size), np.zeros(layout.read_index.size)
            reader = self._kernel.Reader(q, v)
            pattern = bytearray(field.end - field.start)
            for offset, part in field.parts:
                pattern[offset:offset + len(part)] = part
            reader.set_names(bytes(pattern), tuple((o, len(p)) for o, p in field.parts),
                             layout.count, tuple(layout.read_index.tolist()))
            self._native.insert(0, (layout, reader.read, q, v))

    def model_effort(self, effort: np.ndarray) -> np.ndarray | None:
        """Merge the message's ``effort`` (message order, maybe empty: not recorded) for the
        joints it carried; every joint's last effort, or None while some joint has none.
        ``Rejected`` ``effort_length`` when the message has efforts but not one per name,
        ``effort_non_finite`` for NaN/Inf in a model joint's (then nothing is merged)."""
        layout = self.layout
        if effort.size and effort.size != layout.count:
            raise Rejected("effort_length",
                           f"joint_states: {layout.count} names but {effort.size} efforts")
        mine = effort[layout.index] if effort.size else None
        if mine is not None and not np.isfinite(mine).all():
            raise Rejected("effort_non_finite", "joint_states: NaN or Inf in a model joint's effort")
        merge = self.merge
        merge.put_effort(layout.joints, mine)
        return merge.effort.copy() if np.isfinite(merge.effort).all() else None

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
    field = name_field(data, decode=False)
    found = None if field is None else arrays_at(data, field.end)
    if found is None:
        return None
    offset, size, _ = found[0][2]
    return values(data, offset, size) if size else _EMPTY
