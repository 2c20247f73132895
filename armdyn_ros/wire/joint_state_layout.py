"""Where the fields of a serialised sensor_msgs/JointState are: the one layout parser.

Plain little-endian CDR (encapsulation ``00 01 00 00``, what rclpy and
rosbag2 write): header (stamp int32 sec, uint32 nanosec; frame_id string),
``name`` (count, then each string: uint32 length including the NUL, bytes,
4-aligned), then ``position``, ``velocity``, ``effort`` (each a uint32 count,
4-aligned, then float64 values 8-aligned from the payload start, byte 4).

``name_field`` walks the header and the names, ``arrays_at`` the three arrays
after them, ``parse`` both: the live path (``messages.JointStateReader``, whose
compiled fast path is the C kernel ``_native_live_io``: the same walk over the
arrays after a known name field) and the recordings
(``recordings.joint_states.Layout``) read every message through them.
Anything that is not such a message gives None and is left to a full
deserialiser (rclpy or rosbags).

``NameMap`` is how one name list maps onto a model: which message entries
are model joints (any subset: several drivers publish on one topic) and
which are mimic joints (ignored, but compared with their joint).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

CDR_LE = b"\x00\x01\x00\x00"
_U32 = struct.Struct("<I")


@dataclass(frozen=True)
class NameField:
    """The ``name`` field: [start, end) in the bytes, its count and each string's
    (offset from start, bytes of length + characters) — everything but the padding
    between strings, which the serialiser leaves undefined — and the names."""

    start: int
    end: int
    parts: tuple
    names: tuple


def name_field(data: bytes, decode: bool = True) -> NameField | None:
    """The name field of little-endian CDR JointState bytes, or None."""
    if not data.startswith(CDR_LE):
        return None
    try:
        (frame_length,) = _U32.unpack_from(data, 12)
        start = at = (16 + frame_length + 3) & ~3
        (count,) = _U32.unpack_from(data, at)
        parts = [(0, bytes(data[at:at + 4]))]
        names = []
        at += 4
        for _ in range(count):
            at = (at + 3) & ~3
            (length,) = _U32.unpack_from(data, at)
            if length < 1 or at + 4 + length > len(data):
                return None
            parts.append((at - start, bytes(data[at:at + 4 + length])))
            if decode:
                names.append(bytes(data[at + 4:at + 3 + length]).decode("utf-8"))
            at += 4 + length
    except (struct.error, UnicodeDecodeError):
        return None
    return NameField(start, at, tuple(parts), tuple(names))


def arrays_at(data: bytes, at: int):
    """((offset, count, count_at) of position, velocity, effort; end) from the end of the
    names, or None: each array's values start at ``offset``, its uint32 count at ``count_at``.

    A count whose values do not fit in the bytes gives None; an empty array
    ends at its count (no alignment padding after it).
    """
    arrays = []
    try:
        for _ in range(3):
            at = (at + 3) & ~3
            (size,) = _U32.unpack_from(data, at)
            count_at = at
            at += 4
            if size:
                at = 4 + ((at - 4 + 7) & ~7)
                if at + 8 * size > len(data):
                    return None
            arrays.append((at, size, count_at))
            at += 8 * size
    except struct.error:
        return None
    return tuple(arrays), at


@dataclass(frozen=True)
class Parsed:
    """One message's layout: stamp, name field, arrays ((offset, count, count_at) x 3), end."""

    sec: int
    nanosec: int
    names: NameField
    arrays: tuple
    end: int


_STAMP = struct.Struct("<iI")


def parse(data: bytes) -> Parsed | None:
    """The layout of little-endian CDR JointState bytes, or None."""
    names = name_field(data)
    if names is None:
        return None
    found = arrays_at(data, names.end)
    if found is None:
        return None
    sec, nanosec = _STAMP.unpack_from(data, 4)
    return Parsed(sec, nanosec, names, found[0], found[1])


def values(data: bytes, offset: int, count: int) -> np.ndarray:
    """``count`` float64 at ``offset`` (a read-only view of the bytes)."""
    return np.frombuffer(data, np.float64, count, offset)


class Duplicate(ValueError):
    """A name list naming one model joint twice."""


class NameMap:
    """One name list against a model: the model joints it carries, and its mimic joints.

    ``index`` are the message positions of the model joints it names, in model
    order, ``joints`` their model positions (``full``: every model joint, then
    ``joints`` is None); ``followers`` the message positions of mimic joints
    it names, ``leaders`` the model positions of their joints, ``multiplier``
    and ``offset`` their rule.  ``read_index`` = ``index`` then ``followers``:
    what a reader gathers.  ``Duplicate`` for a model joint named twice.
    """

    def __init__(self, robot, names):
        names = list(names)
        position: dict[str, int] = {}
        model = robot.joint_names
        wanted = set(model) | {m.name for m in robot.mimic}
        for i, name in enumerate(names):
            if name in position and name in wanted:
                raise Duplicate(f"joint '{name}' appears twice")
            position.setdefault(name, i)
        self.names = names
        self.count = len(names)
        pairs = [(j, position[name]) for j, name in enumerate(model) if name in position]
        self.index = np.array([i for _, i in pairs], dtype=np.intp)
        self.full = len(pairs) == len(model)
        self.joints = None if self.full else np.array([j for j, _ in pairs], dtype=np.intp)
        #: message positions are the model's, in order (the message starts with the model joints)
        self.leading = self.full and bool(np.array_equal(self.index, np.arange(len(model))))
        mimic = [m for m in robot.mimic if m.name in position]
        self.followers = np.array([position[m.name] for m in mimic], dtype=np.intp)
        self.leaders = np.array([model.index(m.joint) for m in mimic], dtype=np.intp)
        self.multiplier = np.array([m.multiplier for m in mimic])
        self.offset = np.array([m.offset for m in mimic])
        self.read_index = np.concatenate([self.index, self.followers])

    @property
    def empty(self) -> bool:
        """No model joint named (the message is ignored)."""
        return self.index.size == 0

    def disagreeing(self, q_model: np.ndarray, q_followers: np.ndarray,
                    tolerance: float) -> int:
        """How many named mimic joints' positions differ from multiplier·q + offset of
        their joint (``q_model``, model order) by more than ``tolerance`` (NaN counts)."""
        if not self.followers.size:
            return 0
        expected = self.multiplier * q_model[self.leaders] + self.offset
        return int(np.count_nonzero(~(np.abs(q_followers - expected) <= tolerance)))
