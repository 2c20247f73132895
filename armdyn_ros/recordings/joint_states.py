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
The layout of one message is read by the live path's own parser
(``wire.joint_state_layout.parse``), and names are matched by its ``NameMap``.

The rules are the node's (``wire.messages.JointStateReader``): joints matched by
name, extra names ignored, an empty ``velocity`` means zero velocity; a
message may name any subset of the model joints (``present`` says which: a
bag holds every driver's messages, merged per joint by ``merge``, as the node
merges them); a message naming no model joint is ``IGNORED``; naming one
twice, with a position or velocity count other than the names' (velocity may
be empty), with NaN/Inf in a model joint's position or velocity, or that does
not deserialise, it is rejected (``status`` ≠ 0) and not used.  ``effort`` is
NaN unless the message has as many efforts as names.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

from ..core import RobotModel
from ..core.dynamics.live import JointMerge
from ..wire.joint_state_layout import CDR_LE, Duplicate, NameMap, parse

OK, MISSING_JOINT, LENGTH_MISMATCH, NON_FINITE, MALFORMED, IGNORED, WITHHELD = range(7)
REASONS = {MISSING_JOINT: "missing_joint", LENGTH_MISMATCH: "length_mismatch",
           NON_FINITE: "non_finite", MALFORMED: "malformed"}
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
        found = parse(bytes(data))
        if found is None:
            return None
        field = found.names
        # rmw serialisers may leave a few undefined bytes after the last field (rclpy does)
        if not 0 <= len(data) - found.end < TRAILING:
            return None
        (flen,) = struct.unpack_from("<I", data, 12)
        key = [range(0, 4), range(12, 16 + flen)]
        key += [range(field.start + offset, field.start + offset + len(part))
                for offset, part in field.parts]
        key += [range(count_at, count_at + 4) for _, _, count_at in found.arrays]
        index = np.fromiter((i for r in key for i in r), dtype=np.intp)
        return cls(len(data), field.names, tuple(a[:2] for a in found.arrays), index,
                   np.frombuffer(data, np.uint8)[index].copy())


@dataclass
class JointStates:
    """Decoded messages in input order; rows with ``status`` ≠ 0 are rejected."""

    sec: np.ndarray        # int64
    nanosec: np.ndarray    # int64
    q: np.ndarray          # (k, n) rad or m, model order
    v: np.ndarray          # (k, n)
    effort: np.ndarray     # (k, n), NaN where not recorded
    status: np.ndarray     # int8, OK or a REASONS key (IGNORED: no model joint named)
    unmatched: list        # name lists that lacked a model joint (for the error message)
    present: np.ndarray | None = None   # (k, n) bool: the joints each message named (None: all)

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
        self._maps: dict[tuple, NameMap | None] = {}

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
                          np.zeros((k, n)), np.full((k, n), np.nan), np.zeros(k, np.int8), self._bad_names,
                          np.ones((k, n), dtype=bool))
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

    def _map(self, names) -> NameMap | None:
        """The node's mapping of a name list (``wire.joint_state_layout.NameMap``), or None when
        it names a model joint twice; one naming none is remembered for the error message."""
        key = tuple(names)
        found = self._maps.get(key, False)
        if found is not False:
            return found
        try:
            found = NameMap(self.robot, key)
        except Duplicate:
            found = None
        if found is not None and found.empty and len(self._bad_names) < 3 \
                and list(names) not in self._bad_names:
            self._bad_names.append(list(names))
        if len(self._maps) > 64:
            self._maps.clear()
        self._maps[key] = found
        return found

    def _place(self, mapping: NameMap, where, out: JointStates):
        """Rows ``where`` carry ``mapping``'s joints only: mark the others absent; their columns."""
        if mapping.full:
            return slice(None)
        out.present[where] = False
        out.present[np.ix_(np.atleast_1d(where), mapping.joints)] = True
        return mapping.joints

    def _fast(self, layout: Layout, rows: np.ndarray, where: np.ndarray, out: JointStates) -> None:
        out.sec[where] = np.ascontiguousarray(rows[:, 4:8]).view("<i4")[:, 0]
        out.nanosec[where] = np.ascontiguousarray(rows[:, 8:12]).view("<u4")[:, 0]
        mapping = self._map(layout.names)
        if mapping is None:
            out.status[where] = MISSING_JOINT
            return
        if mapping.empty:
            out.status[where] = IGNORED
            return
        count = len(layout.names)
        (po, pc), (vo, vc), (eo, ec) = layout.arrays
        if pc != count or vc not in (0, count):
            out.status[where] = LENGTH_MISMATCH
            return
        cols = self._place(mapping, where, out)
        index = mapping.index

        def values(offset: int) -> np.ndarray:
            return np.ascontiguousarray(rows[:, offset:offset + 8 * count]).view("<f8")[:, index]
        block = np.ix_(where, np.arange(self.n)[cols])
        out.q[block] = values(po)
        if vc:
            out.v[block] = values(vo)
        if ec == count:
            out.effort[block] = values(eo)
        bad = ~(np.isfinite(out.q[block]).all(axis=1) & np.isfinite(out.v[block]).all(axis=1))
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
        mapping = self._map(msg.name)
        if mapping is None:
            out.status[i] = MISSING_JOINT
            return
        if mapping.empty:
            out.status[i] = IGNORED
            return
        count = len(msg.name)
        position, velocity, effort = (np.asarray(a, dtype=np.float64)
                                      for a in (msg.position, msg.velocity, msg.effort))
        if position.size != count or velocity.size not in (0, count):
            out.status[i] = LENGTH_MISMATCH
            return
        cols = np.arange(self.n)[self._place(mapping, i, out)]
        index = mapping.index
        out.q[i, cols] = position[index]
        if velocity.size:
            out.v[i, cols] = velocity[index]
        if effort.size == count:
            out.effort[i, cols] = effort[index]
        if not (np.isfinite(out.q[i, cols]).all() and np.isfinite(out.v[i, cols]).all()):
            out.status[i] = NON_FINITE


class Merge:
    """Decoded messages merged per joint across blocks, as the node merges joint_states.

    ``apply(js)`` leaves every row with all joints named as it is; a row that
    names some joints only gets the others' last values (``core.dynamics.live.
    JointMerge``, the node's), and becomes ``WITHHELD`` while some joint is
    older than ``max_age`` s (or was never seen), as the node withholds its
    outputs then.  Efforts merge the same way.
    """

    def __init__(self, robot: RobotModel, max_age: float):
        self.state = JointMerge(robot.joint_names, max_age)
        self.used = False   # some message named a subset of the joints
        self.last_t = 0.0

    def never_seen(self) -> list[str]:
        """The joints no message has named so far."""
        return [name for name, age in self.state.stale(self.last_t) if age is None]

    def apply(self, js: JointStates) -> None:
        state = self.state
        stamps = js.stamps
        partial = ~js.present.all(axis=1)
        self.used = self.used or bool((partial & (js.status == OK)).any())
        for i in np.flatnonzero(js.status == OK).tolist():
            t = self.last_t = float(stamps[i])
            if not partial[i]:
                state.put(t, None, js.q[i], js.v[i])
                state.put_effort(None, js.effort[i])
                continue
            cols = np.flatnonzero(js.present[i])
            state.put(t, cols, js.q[i, cols], js.v[i, cols])
            state.put_effort(cols, js.effort[i, cols])
            if not state.fresh(t):
                js.status[i] = WITHHELD
                continue
            js.q[i], js.v[i], js.effort[i] = state.q, state.v, state.effort
