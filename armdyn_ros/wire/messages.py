"""Live half of the wire: JointState, WrenchStamped and Manipulability <-> numpy.

Units are SI (rad, rad/s, rad/s², N·m, N, m); joint vectors are in
``RobotModel.joint_names`` order once read.  Hot-path readers and writers
prepare their buffers once: message ``float64[]`` fields are ``array.array('d')``
objects, so they are read with ``np.frombuffer`` (no copy) and written through
a numpy view of an ``array.array`` that the output message keeps, so that
publishing allocates nothing per message.

The live path goes one step further and skips rclpy's Python message
conversion, which costs more than the dynamics (benchmarks/bench_node.py,
docs/performance.md): ``JointStateReader.read_serialized`` reads the bytes of
a raw subscription, and the writers' ``serialized`` methods patch the stamp
and the float64 values into a message serialised once (``SerializedTemplate``)
and give bytes for ``Publisher.publish``.  Both are checked against rclpy's
own (de)serialisation, and fall back to it for anything unexpected, so what
goes over the wire is byte for byte what a typed publish would send.

Validation errors are ``ValueError`` whose text names the field; they never
contain file paths.  Trajectories of service requests are in ``trajectory``.
"""

from __future__ import annotations

import array
import math
import struct

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from ..core import ExternalWrench, Manipulability, RobotModel

# ------------------------------------------------------------------- basics


def float_array(values) -> array.array:
    """A numpy array (any shape) as a flat ``array.array('d')`` for a float64[] field."""
    out = array.array("d")
    out.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return out


def float_view(buffer: array.array) -> np.ndarray:
    """A writable numpy view of an ``array.array('d')`` (shares its memory)."""
    return np.frombuffer(buffer, dtype=np.float64)


# ------------------------------------------------------ serialised messages

_STAMP = struct.Struct("<iI")                  # builtin_interfaces/Time: int32 sec, uint32 nanosec
_STAMP_SENTINEL = (0x5A5AA5A5, 0xA5A55A5A)
_U32 = struct.Struct("<I")
_HEAD = struct.Struct("<iII")                  # stamp, then frame_id's length
_CDR_LE = b"\x00\x01\x00\x00"                 # encapsulation: plain CDR, little endian


def _sentinels(count: int, tag: int) -> np.ndarray:
    """``count`` distinct finite doubles (exponent 0x7FE) that no output value is."""
    first = np.uint64((0x7FE5A5A5 << 32) | (tag << 16))
    return (np.arange(count, dtype=np.uint64) + first).view(np.float64)


def _find_once(data: bytes, pattern: bytes) -> int:
    at = data.find(pattern)
    if at < 0 or data.find(pattern, at + 1) >= 0:
        raise ValueError("sentinel not found exactly once")
    return at


class SerializedTemplate:
    """A message serialised once whose stamp and float64 blocks are then patched in place.

    ``msg`` carries the stamp ``_STAMP_SENTINEL`` and, in each block, the values
    ``blocks[i]`` (``_sentinels``); their offsets in rclpy's serialisation are
    found by search, so nothing here assumes the encoding.  ``views[i]`` is a
    writable numpy view of block i in ``buffer``.  ``ValueError`` if a sentinel
    is not found exactly once.
    """

    def __init__(self, msg, blocks: list[np.ndarray]):
        data = serialize_message(msg)
        self.buffer = bytearray(data)
        self._stamp_at = _find_once(data, _STAMP.pack(*_STAMP_SENTINEL))
        self.views = [np.frombuffer(self.buffer, np.float64, b.size, _find_once(data, b.tobytes()))
                      if b.size else np.zeros(0) for b in blocks]

    @property
    def stamp_at(self) -> int:
        """Byte offset of header.stamp (sec, nanosec: little-endian int32, uint32) in ``buffer``."""
        return self._stamp_at

    def bytes(self, sec: int, nanosec: int) -> bytes:
        """The message with this stamp and the values now in ``views``."""
        _STAMP.pack_into(self.buffer, self._stamp_at, sec, nanosec)
        return bytes(self.buffer)


def _checked_template(writer, blocks: list[np.ndarray], fill_typed) -> SerializedTemplate | None:
    """``writer``'s template if patching it gives exactly rclpy's bytes for test values, else None.

    ``fill_typed(stamp, values)`` fills and returns ``writer.msg`` (the typed
    message) with the block values; it is called with the sentinels first,
    then with test values.
    """
    try:
        fill_typed(Time(sec=_STAMP_SENTINEL[0], nanosec=_STAMP_SENTINEL[1]), blocks)
        template = SerializedTemplate(writer.msg, blocks)
    except ValueError:
        return None
    tests = [np.linspace(-1.5, 2.5, b.size) + k for k, b in enumerate(blocks)]
    for view, values in zip(template.views, tests):
        view[:] = values
    typed = fill_typed(Time(sec=12, nanosec=345), tests)
    # compared by value: the serialiser leaves padding bytes undefined
    return template if deserialize_message(template.bytes(12, 345), type(typed)) == typed else None


class Rejected(ValueError):
    """A topic message that cannot be used; ``reason`` is the diagnostics key."""

    def __init__(self, reason: str, detail: str):
        super().__init__(detail)
        self.reason = reason


# -------------------------------------------------------------- joint_states


def deserialize_joint_state(data: bytes) -> JointState:
    """rclpy's own reading of serialised joint_states bytes; ``Rejected`` ("malformed") for
    bytes that do not deserialise as sensor_msgs/JointState."""
    try:
        return deserialize_message(data, JointState)
    except Exception:   # whatever the RMW raises for bytes it cannot decode
        raise Rejected("malformed", "joint_states: a message that does not deserialise "
                       f"as sensor_msgs/JointState ({len(data)} bytes)") from None


class JointStateReader:
    """Reads sensor_msgs/JointState into model-order position/velocity arrays.

    Joints are matched by name in any order (``RobotModel.index_of``) and
    extra names are ignored (their values too, NaN included).  An empty
    ``velocity`` array means zero velocity.  Raises ``Rejected`` with reason
    ``missing_joint`` (also a duplicated model joint), ``length_mismatch`` or
    ``non_finite`` (and ``malformed`` for bytes that do not deserialise).  The
    returned arrays are read-only for the caller and valid until the next
    call: views of the message when its first joints are the model's in model
    order, else small gathered copies.

    ``read_serialized`` takes the bytes of a raw subscription.  Its fast path
    handles the usual stream — plain little-endian CDR whose ``name`` field
    has the bytes of the last message read (padding aside; so the names are
    already matched), as many positions and velocities as names — by reading the
    stamp with ``struct`` and the values with ``np.frombuffer`` at the CDR
    offsets; anything else is deserialised by rclpy and read by ``read``, so
    both accept and reject exactly the same messages.
    """

    def __init__(self, robot: RobotModel):
        self.robot = robot
        self.n = robot.n
        self._zeros = np.zeros(robot.n)
        self._names: list[str] | None = None
        self._index = np.arange(robot.n)
        self._leading = True   # model joints are the message's first n, in order
        self._count = 0
        self._name_bytes = None   # ``_cdr_names`` of the message that set ``_names`` (fast path)

    @property
    def name_bytes(self):
        """``_cdr_names`` of the name field the fast path accepts now, or None (none yet)."""
        return self._name_bytes

    @property
    def count(self) -> int:
        """Number of names in the adopted name list (0 before any)."""
        return self._count

    @property
    def index(self) -> np.ndarray:
        """Index into the adopted name list of each model joint (model order)."""
        return self._index

    def _use_names(self, names) -> None:
        try:
            index = self.robot.index_of(names)
        except ValueError as exc:
            raise Rejected("missing_joint", f"joint_states {exc}") from None
        self._index = index
        self._leading = bool(np.array_equal(index, np.arange(self.n)))
        self._names = list(names)
        self._count = len(names)
        self._name_bytes = None

    def read(self, msg: JointState) -> tuple[np.ndarray, np.ndarray]:
        names = msg.name
        if names != self._names:
            self._use_names(names)
        count = self._count
        position = msg.position
        velocity = msg.velocity
        if len(position) != count:
            raise Rejected("length_mismatch", f"joint_states: {count} names but {len(position)} positions")
        nvel = len(velocity)
        if nvel != count and nvel != 0:
            raise Rejected("length_mismatch", f"joint_states: {count} names but {nvel} velocities")
        return self._select(np.frombuffer(position, dtype=np.float64),
                            np.frombuffer(velocity, dtype=np.float64) if nvel else None)

    def _select(self, position: np.ndarray, velocity: np.ndarray | None):
        """Model-order (q, v) from the message's arrays (names already matched), NaN/Inf checked."""
        if self._leading:
            q = position[:self.n]
            v = velocity[:self.n] if velocity is not None else self._zeros
        else:
            q = position[self._index]
            v = velocity[self._index] if velocity is not None else self._zeros
        # a Python float sum is NaN/Inf when some value is (no numpy warning, < 1 µs); it also
        # overflows for large finite values, so only then is each value checked
        if not math.isfinite(sum(q.tolist()) + sum(v.tolist())) and not (
                np.isfinite(q).all() and np.isfinite(v).all()):
            raise Rejected("non_finite", "joint_states: NaN or Inf in a model joint's position or velocity")
        return q, v

    def read_serialized(self, data: bytes) -> tuple[np.ndarray, np.ndarray, int, int]:
        """Like ``read`` for a serialised JointState: (q, v, stamp sec, stamp nanosec)."""
        fast = self._read_fast(data)
        if fast is not None:
            return fast
        msg = deserialize_joint_state(data)
        try:
            q, v = self.read(msg)
        finally:
            if self._names == msg.name:   # the names were adopted: remember their bytes
                self._name_bytes = _cdr_names(data)
        stamp = msg.header.stamp
        return q, v, stamp.sec, stamp.nanosec

    def _read_fast(self, data: bytes):
        """(q, v, sec, nanosec) of the usual message (class doc), or None for ``read``'s path."""
        names = self._name_bytes
        if names is None or not data.startswith(_CDR_LE):
            return None
        count = self._count
        try:
            sec, nanosec, frame_length = _HEAD.unpack_from(data, 4)
            start = (16 + frame_length + 3) & ~3
            length, parts = names
            for offset, part in parts:   # the count, then each string (padding bytes are free)
                if not data.startswith(part, start + offset):
                    return None
            arrays = []
            at = start + length
            for _ in range(3):   # position, velocity, effort
                at = (at + 3) & ~3
                (size,) = _U32.unpack_from(data, at)
                at = 4 + ((at + 7) & ~7)   # doubles: 8-aligned from the payload start (byte 4)
                if len(arrays) < 2:
                    if size != count:
                        return None
                    arrays.append(np.frombuffer(data, np.float64, size, at))
                at += 8 * size
            # a non-empty effort must fit; an empty one ends at its count (no alignment padding)
            if count == 0 or (size and at > len(data)):
                return None
        except (struct.error, ValueError):
            return None
        q, v = self._select(*arrays)
        return q, v, sec, nanosec


def _cdr_names(data: bytes) -> tuple[int, list[tuple[int, bytes]]] | None:
    """Where a serialised JointState's ``name`` field is (little-endian CDR), or None.

    (length of the field, [(offset from its start, bytes)] of its count and of
    each string's length + characters): everything but the padding between
    strings, whose bytes the serialiser leaves undefined.
    """
    if not data.startswith(_CDR_LE):
        return None
    try:
        (frame_length,) = _U32.unpack_from(data, 12)
        start = at = (16 + frame_length + 3) & ~3
        (count,) = _U32.unpack_from(data, at)
        parts = [(0, data[at:at + 4])]
        at += 4
        for _ in range(count):
            at = (at + 3) & ~3
            (length,) = _U32.unpack_from(data, at)
            parts.append((at - start, data[at:at + 4 + length]))
            at += 4 + length
    except struct.error:
        return None
    return (at - start, parts) if at <= len(data) else None


class _TemplatedWriter:
    """An output whose message may have a checked pre-serialised template."""

    _template: SerializedTemplate | None = None

    @property
    def template(self) -> SerializedTemplate | None:
        """The template ``serialized`` patches (None: it returns typed messages)."""
        return self._template


class JointStateWriter(_TemplatedWriter):
    """A reusable sensor_msgs/JointState output (names fixed, arrays written in place)."""

    def __init__(self, robot: RobotModel, frame_id: str, velocity: bool = True):
        n = robot.n
        self.msg = JointState()
        self.msg.header.frame_id = frame_id
        self.msg.name = list(robot.joint_names)
        self.msg.position = array.array("d", bytes(8 * n))
        self.msg.velocity = array.array("d", bytes(8 * n)) if velocity else array.array("d")
        self.msg.effort = array.array("d", bytes(8 * n))
        self.position = float_view(self.msg.position)
        self.velocity = float_view(self.msg.velocity)
        self.effort = float_view(self.msg.effort)
        blocks = [_sentinels(n, 1), _sentinels(n if velocity else 0, 2), _sentinels(n, 3)]
        self._template = _checked_template(self, blocks, lambda stamp, b: self.fill(stamp, *b))
        if self._template is not None:
            self._position, self._velocity, self._effort = self._template.views

    def fill(self, stamp, positions, velocities, efforts) -> JointState:
        self.msg.header.stamp = stamp
        self.position[:] = positions
        if velocities is not None and self.velocity.size:
            self.velocity[:] = velocities
        self.effort[:] = efforts
        return self.msg

    def serialized(self, sec: int, nanosec: int, positions, velocities, efforts):
        """The message as bytes for ``Publisher.publish`` (the typed message if no template)."""
        template = self._template
        if template is None:
            return self.fill(Time(sec=sec, nanosec=nanosec), positions, velocities, efforts)
        self._position[:] = positions
        if velocities is not None and self._velocity.size:
            self._velocity[:] = velocities
        self._effort[:] = efforts
        return template.bytes(sec, nanosec)


# ----------------------------------------------------------------- wrenches


class WrenchWriter(_TemplatedWriter):
    """A reusable geometry_msgs/WrenchStamped output from [fx, fy, fz, τx, τy, τz]."""

    def __init__(self, frame_id: str):
        self.msg = WrenchStamped()
        self.msg.header.frame_id = frame_id
        self._force = self.msg.wrench.force
        self._torque = self.msg.wrench.torque
        self._template = _checked_template(self, [_sentinels(6, 4)],
                                           lambda stamp, b: self.fill(stamp, b[0]))

    def fill(self, stamp, wrench: np.ndarray) -> WrenchStamped:
        self.msg.header.stamp = stamp
        fx, fy, fz, tx, ty, tz = wrench.tolist()
        force, torque = self._force, self._torque
        force.x, force.y, force.z = fx, fy, fz
        torque.x, torque.y, torque.z = tx, ty, tz
        return self.msg

    def serialized(self, sec: int, nanosec: int, wrench: np.ndarray):
        """The message as bytes for ``Publisher.publish`` (the typed message if no template)."""
        template = self._template
        if template is None:
            return self.fill(Time(sec=sec, nanosec=nanosec), wrench)
        template.views[0][:] = wrench
        return template.bytes(sec, nanosec)


def wrench_message(frame_id: str, sec: int, nanosec: int, fx: float, fy: float, fz: float,
                   tx: float, ty: float, tz: float) -> WrenchStamped:
    """A WrenchStamped of (frame_id, stamp, force N, torque N·m in ``frame_id``)."""
    msg = WrenchStamped()
    msg.header.frame_id = frame_id
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    f, t = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z, t.x, t.y, t.z = fx, fy, fz, tx, ty, tz
    return msg


def external_wrench(msg: WrenchStamped, robot: RobotModel, what: str = "external_wrench") -> ExternalWrench:
    """WrenchStamped → core ``ExternalWrench``; an empty frame_id means the tip frame.

    The wrench acts BY the environment ON the robot at the frame's origin,
    expressed in that frame (N, N·m).  ``ValueError`` names an unknown frame
    or a NaN/Inf value.
    """
    frame = msg.header.frame_id or robot.tip_frame
    if not robot.has_frame(frame):
        raise ValueError(f"{what}.header.frame_id: unknown frame '{frame}'")
    f, t = msg.wrench.force, msg.wrench.torque
    values = np.array([f.x, f.y, f.z, t.x, t.y, t.z])
    if not np.isfinite(values).all():
        raise ValueError(f"{what}.wrench: contains NaN or Inf")
    return ExternalWrench(frame, tuple(values.tolist()))


# --------------------------------------------------------- manipulability


def fill_manipulability(msg, result: Manipulability, stamp, base_frame: str, tip_frame: str):
    """Write a core ``Manipulability`` into an armdyn_interfaces/Manipulability message."""
    msg.header.stamp = stamp
    msg.header.frame_id = base_frame
    msg.tip_frame = tip_frame
    x, y, z = result.tip_position.tolist()
    msg.tip_position.x, msg.tip_position.y, msg.tip_position.z = x, y, z
    msg.kinematic_index = float(result.kinematic_index)
    msg.dynamic_index = float(result.dynamic_index)
    for out, ell in ((msg.velocity, result.velocity), (msg.acceleration, result.acceleration),
                     (msg.inertia, result.inertia)):
        out.eigenvalues = np.ascontiguousarray(ell.eigenvalues, dtype=np.float64)
        for vec, column in zip(out.axes, ell.axes.T.tolist()):
            vec.x, vec.y, vec.z = column
    msg.near_singular = bool(result.near_singular)
    return msg


# ------------------------------------------------------------ joint vectors


def joint_state_arrays(msg: JointState, robot: RobotModel, what: str = "state") -> tuple[np.ndarray, np.ndarray]:
    """Position and velocity (model order) of a request's JointState; empty velocity = zero."""
    try:
        index = robot.index_of(msg.name)
    except ValueError as exc:
        raise ValueError(f"{what}.{exc}") from None
    count = len(msg.name)
    if len(msg.position) != count:
        raise ValueError(f"{what}.position: expected {count} values, got {len(msg.position)}")
    if len(msg.velocity) not in (0, count):
        raise ValueError(f"{what}.velocity: expected {count} values (or none), got {len(msg.velocity)}")
    q = np.frombuffer(msg.position, dtype=np.float64)[index] if count else np.zeros(0)
    v = (np.frombuffer(msg.velocity, dtype=np.float64)[index] if len(msg.velocity)
         else np.zeros(robot.n))
    if not np.isfinite(q).all():
        raise ValueError(f"{what}.position: contains NaN or Inf")
    if not np.isfinite(v).all():
        raise ValueError(f"{what}.velocity: contains NaN or Inf")
    return q, v
