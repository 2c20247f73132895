"""sensor_msgs/msg/JointState from raw CDR bytes to model-order arrays, many messages at once.

A recorded ``joint_states`` stream is nearly always regular: the same frame
id and joint names in every message, so every message has the same length
and the float64 arrays sit at the same byte offsets.  ``decode`` reads the
layout of one message (``Layout.parse``, little-endian CDR as rosbag2
records it), checks for every message of that length that the bytes which
fix the layout (encapsulation, frame id, names, array counts; not the stamp,
the padding or the values) are the same, and reads stamps and values of all
of them with numpy views.  Any other little-endian message is read by its
own layout, and anything else (big-endian CDR) is deserialised by rosbags'
typestore, so all paths give the same values (test/recordings/test_joint_states_decode.py).

The rules are the node's (``conversions.JointStateReader``): joints matched by
name, extra names ignored, an empty ``velocity`` means zero velocity; a
message missing a model joint (or naming one twice), with a position or
velocity count other than the names' (velocity may be empty), with NaN/Inf
in a model joint's position or velocity, or that does not deserialise, is
rejected (``status`` ≠ 0) and not used.  ``effort`` is NaN unless the
message has as many efforts as names.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

from ..core import RobotModel

CDR_LE = b"\x00\x01\x00\x00"
OK, MISSING_JOINT, LENGTH_MISMATCH, NON_FINITE, MALFORMED = 0, 1, 2, 3, 4
REASONS = {MISSING_JOINT: "missing_joint", LENGTH_MISMATCH: "length_mismatch",
           NON_FINITE: "non_finite", MALFORMED: "malformed"}
_U32 = struct.Struct("<I")
TRAILING = 16   # bytes after the last field tolerated (and ignored)
_TYPESTORE = None


def typestore():
    """rosbags' typestore of the ROS 2 Jazzy message types (made once per process)."""
    global _TYPESTORE
    if _TYPESTORE is None:
        from rosbags.typesys import Stores, get_typestore
        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    return _TYPESTORE


@dataclass
class Layout:
    """Where the fields of one little-endian JointState message are."""

    length: int
    names: tuple
    arrays: tuple      # ((offset, count) for position, velocity, effort)
    key: np.ndarray    # byte indices that must match for another message to share this layout
    template: np.ndarray   # their values in the parsed message

    def matches(self, rows: np.ndarray) -> np.ndarray:
        """(k,) bool: rows whose layout bytes equal this message's (k, length) uint8."""
        head = self._head
        eq = rows[:, :head] == self._head_values
        np.logical_or(eq, self._head_free, out=eq)
        same = eq.all(axis=1)
        if self._tail.size:
            same &= (rows[:, self._tail] == self._tail_values).all(axis=1)
        return same

    def __post_init__(self) -> None:
        # the layout bytes up to the end of the position count are compared as one slice
        # (padding masked), the two later counts column by column
        (po, _), _, _ = self.arrays
        head = po if po else int(self.key[self.key < self.length].max()) + 1
        head = min(head, self.length)
        full = np.zeros(self.length, np.uint8)
        full[self.key] = self.template
        in_head = self.key < head
        free = np.ones(head, dtype=bool)
        free[self.key[in_head]] = False
        free[4:12] = True   # the stamp
        self._head, self._head_values, self._head_free = head, full[:head], free
        self._tail = self.key[~in_head]
        self._tail_values = self.template[~in_head]

    @classmethod
    def parse(cls, data: bytes) -> "Layout | None":
        """The layout of ``data``, or None if it is not a plain little-endian JointState."""
        if not data.startswith(CDR_LE):
            return None
        key = [range(0, 4)]
        try:
            (flen,) = _U32.unpack_from(data, 12)
            key.append(range(12, 16 + flen))
            at = 16 + flen
            at = (at + 3) & ~3
            (count,) = _U32.unpack_from(data, at)
            key.append(range(at, at + 4))
            at += 4
            names = []
            for _ in range(count):
                at = (at + 3) & ~3
                (slen,) = _U32.unpack_from(data, at)
                if slen < 1 or at + 4 + slen > len(data):
                    return None
                key.append(range(at, at + 4 + slen))
                names.append(bytes(data[at + 4:at + 3 + slen]).decode("utf-8"))
                at += 4 + slen
            arrays = []
            for _ in range(3):
                at = (at + 3) & ~3
                (size,) = _U32.unpack_from(data, at)
                key.append(range(at, at + 4))
                at += 4
                if size:
                    at = 4 + ((at - 4 + 7) & ~7)
                arrays.append((at, size))
                at += 8 * size
            # rmw serialisers may leave a few undefined bytes after the last field (rclpy does)
            if not 0 <= len(data) - at < TRAILING:
                return None
        except (struct.error, UnicodeDecodeError):
            return None
        index = np.fromiter((i for r in key for i in r), dtype=np.intp)
        return cls(len(data), tuple(names), tuple(arrays), index,
                   np.frombuffer(data, np.uint8)[index].copy())


@dataclass
class JointStates:
    """Decoded messages in input order; rows with ``status`` ≠ 0 are rejected."""

    sec: np.ndarray        # int64
    nanosec: np.ndarray    # int64
    q: np.ndarray          # (k, n) rad or m, model order
    v: np.ndarray          # (k, n)
    effort: np.ndarray     # (k, n), NaN where not recorded
    status: np.ndarray     # int8, OK or a REASONS key
    unmatched: list        # name lists that lacked a model joint (for the error message)

    @property
    def stamps(self) -> np.ndarray:
        """Header stamps in s, as the node computes them (sec + 1e-9·nanosec)."""
        return self.sec.astype(np.float64) + 1e-9 * self.nanosec.astype(np.float64)

    def __len__(self) -> int:
        return int(self.sec.shape[0])


class Decoder:
    """Decodes blocks for one model (remembers layouts between blocks)."""

    def __init__(self, robot: RobotModel):
        self.robot = robot
        self.n = robot.n
        self._layouts: dict[int, list[Layout]] = {}   # by message length
        self._bad_names: list = []

    @property
    def unmatched_names(self) -> list:
        """Up to three name lists seen that lack a model joint (for the error message)."""
        return list(self._bad_names)

    def decode(self, rows: np.ndarray | None = None, items: list | None = None) -> JointStates:
        """``rows`` (k, L) uint8 of equal-length messages, or ``items`` (list of bytes)."""
        if rows is not None:
            k = rows.shape[0]
            groups = [(rows, np.arange(k))]
        else:
            k = len(items)
            lengths = np.fromiter((len(b) for b in items), dtype=np.int64, count=k)
            groups = []
            for length in np.unique(lengths):
                where = np.flatnonzero(lengths == length)
                joined = b"".join(items[i] for i in where)
                groups.append((np.frombuffer(joined, np.uint8).reshape(where.size, int(length)), where))
        n = self.n
        out = JointStates(np.zeros(k, np.int64), np.zeros(k, np.int64), np.zeros((k, n)),
                          np.zeros((k, n)), np.full((k, n), np.nan), np.zeros(k, np.int8), self._bad_names)
        for block, where in groups:
            self._decode_group(block, where, out)
        return out

    def _decode_group(self, block: np.ndarray, where: np.ndarray, out: JointStates) -> None:
        """Equal-length messages: vectorised for each known layout, rosbags for the rest."""
        layouts = self._layouts.setdefault(block.shape[1], [])
        left = np.ones(block.shape[0], dtype=bool)
        tried = 0
        while left.any():
            if tried == len(layouts):   # a layout not seen yet: learn it from the first row left
                if len(layouts) >= 4:
                    break
                layout = Layout.parse(block[np.argmax(left)].tobytes())
                if layout is None:
                    break
                layouts.append(layout)
            layout = layouts[tried]
            tried += 1
            same = left & layout.matches(block)
            if same.any():
                self._fast(layout, block[same], where[same], out)
                left &= ~same
        for i in np.flatnonzero(left):
            self._slow(block[i].tobytes(), int(where[i]), out)

    def _index(self, names) -> np.ndarray | None:
        try:
            return self.robot.index_of(list(names))
        except ValueError:
            if len(self._bad_names) < 3 and list(names) not in self._bad_names:
                self._bad_names.append(list(names))
            return None

    def _fast(self, layout: Layout, rows: np.ndarray, where: np.ndarray, out: JointStates) -> None:
        out.sec[where] = np.ascontiguousarray(rows[:, 4:8]).view("<i4")[:, 0]
        out.nanosec[where] = np.ascontiguousarray(rows[:, 8:12]).view("<u4")[:, 0]
        index = self._index(layout.names)
        if index is None:
            out.status[where] = MISSING_JOINT
            return
        count = len(layout.names)
        (po, pc), (vo, vc), (eo, ec) = layout.arrays
        if pc != count or vc not in (0, count):
            out.status[where] = LENGTH_MISMATCH
            return

        def values(offset: int) -> np.ndarray:
            return np.ascontiguousarray(rows[:, offset:offset + 8 * count]).view("<f8")[:, index]
        out.q[where] = values(po)
        if vc:
            out.v[where] = values(vo)
        if ec == count:
            out.effort[where] = values(eo)
        bad = ~(np.isfinite(out.q[where]).all(axis=1) & np.isfinite(out.v[where]).all(axis=1))
        out.status[where[bad]] = NON_FINITE

    def _slow(self, data: bytes, i: int, out: JointStates) -> None:
        layout = Layout.parse(data)
        if layout is not None:   # little-endian with another layout: read it in place
            row = np.frombuffer(data, np.uint8)[None, :]
            self._fast(layout, row, np.array([i]), out)
            return
        try:
            msg = typestore().deserialize_cdr(data, "sensor_msgs/msg/JointState")
        except Exception:   # whatever rosbags raises for bytes it cannot decode
            out.status[i] = MALFORMED
            return
        out.sec[i], out.nanosec[i] = msg.header.stamp.sec, msg.header.stamp.nanosec
        index = self._index(msg.name)
        if index is None:
            out.status[i] = MISSING_JOINT
            return
        count = len(msg.name)
        position, velocity, effort = (np.asarray(a, dtype=np.float64)
                                      for a in (msg.position, msg.velocity, msg.effort))
        if position.size != count or velocity.size not in (0, count):
            out.status[i] = LENGTH_MISMATCH
            return
        out.q[i] = position[index]
        if velocity.size:
            out.v[i] = velocity[index]
        if effort.size == count:
            out.effort[i] = effort[index]
        if not (np.isfinite(out.q[i]).all() and np.isfinite(out.v[i]).all()):
            out.status[i] = NON_FINITE
