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
from .joint_state_layout import CDR_LE, Duplicate, NameField, NameMap, arrays_at, name_field, values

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
_HEAD = struct.Struct("<iII")                  # stamp, then frame_id's length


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


class Ignored(Rejected):
    """A joint_states message that names no model joint: ignored (another driver's), not counted
    as a rejection."""

    def __init__(self, detail: str):
        super().__init__("no_model_joint", detail)


#: most distinct name lists a reader keeps (several drivers publish on one topic)
MAX_LAYOUTS = 16


class JointStateReader:
    """Reads sensor_msgs/JointState into the values of the model joints it names.

    A message may name any subset of the model joints, in any order, and
    other names (ignored, their values too, NaN included; mimic joints are
    gathered after the model joints, for the caller's check).  ``read``
    returns (q, v): positions and velocities of ``layout.read_index`` (the
    model joints it names, in model order, then its mimic joints), with
    ``layout`` (a ``joint_state_layout.NameMap``) the mapping of the message
    just read.  An empty ``velocity`` array means zero velocity.  Raises
    ``Ignored`` (no model joint named) and ``Rejected`` with reason
    ``missing_joint`` (a model joint named twice), ``length_mismatch`` or
    ``non_finite`` (in a model joint's value), and ``malformed`` for bytes
    that do not deserialise.  The arrays are read-only for the caller and valid
    until the next call.

    ``read_serialized`` takes the bytes of a raw subscription.  Its fast path
    handles the usual stream — plain little-endian CDR whose ``name`` field
    has the bytes of a name list read before (padding aside; so the names are
    already matched), as many positions and velocities as names — by walking
    the arrays after the names (``joint_state_layout.arrays_at``) and reading
    the values with ``np.frombuffer``; anything else is deserialised by rclpy
    and read by ``read``, so both accept and reject exactly the same messages.
    """

    def __init__(self, robot: RobotModel):
        self.robot = robot
        self.n = robot.n
        self._layouts: dict[tuple, NameMap] = {}
        self._fields: list[tuple[NameField, NameMap]] = []   # known name bytes, newest first
        self.layout: NameMap | None = None
        self._zeros = np.zeros(robot.n + len(robot.mimic))

    @property
    def fields(self) -> list:
        """(``NameField``, ``NameMap``) of the name lists the fast path accepts, newest first."""
        return self._fields

    def _use_names(self, names) -> NameMap:
        key = tuple(names)
        layout = self._layouts.get(key)
        if layout is None:
            try:
                layout = NameMap(self.robot, key)
            except Duplicate as exc:
                raise Rejected("missing_joint", f"joint_states name: {exc}") from None
            if len(self._layouts) >= MAX_LAYOUTS:
                self._layouts.clear()
                self._fields.clear()
            self._layouts[key] = layout
        self.layout = layout
        if layout.empty:
            raise Ignored(f"joint_states: names no model joint ({', '.join(key[:4])}"
                          f"{', ...' if len(key) > 4 else ''})")
        return layout

    def read(self, msg: JointState) -> tuple[np.ndarray, np.ndarray]:
        layout = self._use_names(msg.name)
        count = layout.count
        position = msg.position
        velocity = msg.velocity
        if len(position) != count:
            raise Rejected("length_mismatch", f"joint_states: {count} names but {len(position)} positions")
        nvel = len(velocity)
        if nvel != count and nvel != 0:
            raise Rejected("length_mismatch", f"joint_states: {count} names but {nvel} velocities")
        return self._select(layout, np.frombuffer(position, dtype=np.float64),
                            np.frombuffer(velocity, dtype=np.float64) if nvel else None)

    def _select(self, layout: NameMap, position: np.ndarray, velocity: np.ndarray | None):
        """(q, v) of ``layout.read_index`` from the message's arrays, NaN/Inf checked."""
        if layout.leading and not layout.followers.size:
            q = position[:self.n]
            v = velocity[:self.n] if velocity is not None else self._zeros[:self.n]
        else:
            q = position[layout.read_index]
            v = velocity[layout.read_index] if velocity is not None else self._zeros[:q.size]
        k = layout.index.size
        model_q, model_v = (q, v) if k == q.size else (q[:k], v[:k])
        # a Python float sum is NaN/Inf when some value is (no numpy warning, < 1 µs); it also
        # overflows for large finite values, so only then is each value checked
        if not math.isfinite(sum(model_q.tolist()) + sum(model_v.tolist())) and not (
                np.isfinite(model_q).all() and np.isfinite(model_v).all()):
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
            layout = self.layout
            if layout is not None and layout.names == list(msg.name) and not any(
                    m is layout for _, m in self._fields):   # adopted: remember its bytes
                field = name_field(data, decode=False)
                if field is not None:
                    self._fields.insert(0, (field, layout))
        stamp = msg.header.stamp
        return q, v, stamp.sec, stamp.nanosec

    def _read_fast(self, data: bytes):
        """(q, v, sec, nanosec) of the usual message (class doc), or None for ``read``'s path."""
        if not self._fields or not data.startswith(CDR_LE):
            return None
        try:
            sec, nanosec, frame_length = _HEAD.unpack_from(data, 4)
        except struct.error:
            return None
        start = (16 + frame_length + 3) & ~3
        for field, layout in self._fields:
            # the count, then each string (padding bytes are free)
            if all(data.startswith(part, start + offset) for offset, part in field.parts):
                break
        else:
            return None
        if layout.empty:   # a name list known to hold no model joint
            self.layout = layout
            raise Ignored("joint_states: names no model joint")
        found = arrays_at(data, start + field.end - field.start)
        if found is None:
            return None
        (po, pc, _), (vo, vc, _), _ = found[0]
        count = layout.count
        if pc != count or vc != count:
            return None
        self.layout = layout
        q, v = self._select(layout, values(data, po, pc), values(data, vo, vc))
        return q, v, sec, nanosec


class _TemplatedWriter:
    """An output whose message may have a checked pre-serialised template."""

    _template: SerializedTemplate | None = None

    @property
    def template(self) -> SerializedTemplate | None:
        """The template ``serialized`` patches (None: it returns typed messages)."""
        return self._template


class JointStateWriter(_TemplatedWriter):
    """A reusable sensor_msgs/JointState output (names fixed, arrays written in place).

    With ``mimic`` the message also names the model's mimic joints (after the
    model joints, as drivers publish them): position multiplier·q + offset and
    velocity multiplier·q̇ of their joint, effort 0 (their effort is in their
    joint's).  ``fill`` and ``serialized`` take the model joints' values only.
    """

    def __init__(self, robot: RobotModel, frame_id: str, velocity: bool = True,
                 mimic: bool = False):
        followers = robot.mimic if mimic else []
        self._leaders = np.array([robot.joint_names.index(m.joint) for m in followers], np.intp)
        self._multiplier = np.array([m.multiplier for m in followers])
        self._mimic_offset = np.array([m.offset for m in followers])
        self._model_n = robot.n
        n = robot.n + len(followers)
        self.msg = JointState()
        self.msg.header.frame_id = frame_id
        self.msg.name = list(robot.joint_names) + [m.name for m in followers]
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

    def _extend(self, positions, velocities, efforts):
        """The values of every named joint: the model joints', then the mimic joints' (values
        of every named joint already, as the template check gives them, pass as they are)."""
        if not self._leaders.size or len(positions) != self._model_n:
            return positions, velocities, efforts
        m, leaders = self._multiplier, self._leaders
        positions = np.concatenate([positions, m * np.asarray(positions)[leaders] + self._mimic_offset])
        if velocities is not None:
            velocities = np.concatenate([velocities, m * np.asarray(velocities)[leaders]])
        efforts = np.concatenate([efforts, np.zeros(leaders.size)])
        return positions, velocities, efforts

    def fill(self, stamp, positions, velocities, efforts) -> JointState:
        positions, velocities, efforts = self._extend(positions, velocities, efforts)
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
        positions, velocities, efforts = self._extend(positions, velocities, efforts)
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
