"""armdyn_ros.wire.live_io: the C kernel, the Python path and rclpy's own (de)serialisation agree.

Three readers of the same serialised sensor_msgs/JointState stream: ``LiveIO``
with the kernel (``armdyn_ros.wire._native_live_io``), ``LiveIO`` without it (the
conversions module's Python path), and a reference written here from
rclpy's ``deserialize_message`` and a name → value dictionary.  The outputs:
the bytes of ``patch`` against ``serialize_message`` of the equivalent typed
message, byte for byte except the CDR padding (which the serialiser leaves
undefined; the padding map is computed here from the CDR rules).  No ROS
graph is needed: this is (de)serialisation only, with fixed seeds.
"""

from __future__ import annotations

import math
import os
import struct
import subprocess
import sys

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from armdyn_ros.wire import live_io
from armdyn_ros.core import native
from armdyn_ros.wire.messages import Ignored, Rejected
from armdyn_ros.core import RobotModel
from armdyn_ros.wire.live_io import LiveIO
from node_helpers import urdf_text
from test_rel_cdr import mutations

KERNEL_NAME = "armdyn_ros.wire._native_live_io"
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


@pytest.fixture(scope="module")
def panda() -> RobotModel:
    return RobotModel(urdf_text("panda"), base_frame="panda_link0", tip_frame="panda_link8")


@pytest.fixture(scope="module")
def kernel():
    module = native.load(KERNEL_NAME)
    if module is None:
        pytest.fail(f"{KERNEL_NAME} is not built (bash scripts/setup.sh) or ARMDYN_NATIVE=0")
    return module


def test_kernel_built():
    assert KERNEL_NAME in native.kernel_modules()
    assert KERNEL_NAME not in native.missing()


# ------------------------------------------------------------------ reference


def reference_read(data: bytes, joints: list[str]):
    """(outcome, named model joints, q, v, sec, nanosec) of serialised bytes, from rclpy's
    deserialisation and a name → value dictionary (a message may name any subset)."""
    try:
        msg = deserialize_message(data, JointState)
    except Exception:
        return "malformed", None, None, None, None, None
    names = list(msg.name)
    where = {}
    for i, name in enumerate(names):
        if name in where:
            where[name] = None          # a duplicated name: ambiguous
        else:
            where[name] = i
    if any(j in where and where[j] is None for j in joints):
        return "missing_joint", None, None, None, None, None
    named = [j for j in joints if j in where]
    if not named:
        return "no_model_joint", None, None, None, None, None
    if len(msg.position) != len(names) or len(msg.velocity) not in (0, len(names)):
        return "length_mismatch", None, None, None, None, None
    index = [where[j] for j in named]
    q = np.array([msg.position[i] for i in index])
    v = np.array([msg.velocity[i] for i in index]) if len(msg.velocity) else np.zeros(len(named))
    if not (np.isfinite(q).all() and np.isfinite(v).all()):
        return "non_finite", None, None, None, None, None
    return "ok", named, q, v, msg.header.stamp.sec, msg.header.stamp.nanosec


def read(io: LiveIO, msg):
    """The node's two calls: the kernel's readers, else the Python path."""
    stamp = io.fast_read(msg)
    return stamp if stamp is not None else io.read_python(msg)


def outcome(io: LiveIO, msg):
    """(outcome, named model joints, q, v, sec, nanosec, t) of a read; q, v of the joints the
    message named, copied from the merged state."""
    try:
        sec, nanosec, t = read(io, msg)
    except Rejected as exc:
        return exc.reason, None, None, None, None, None, None
    layout = io.layout
    sel = np.arange(io.q.size) if layout.full else layout.joints
    names = [io.merge.names[i] for i in sel]
    return "ok", names, io.q[sel].copy(), io.v[sel].copy(), sec, nanosec, t


def same(a, b) -> bool:
    """Two outcomes equal (arrays by value, bit for bit)."""
    if a[0] != b[0]:
        return False
    if a[0] != "ok":
        return True
    return (a[1] == b[1] and a[2].tobytes() == b[2].tobytes() and a[3].tobytes() == b[3].tobytes()
            and a[4:6] == b[4:6])


def random_message(joints: list[str], rng, base_names: list[str] | None = None) -> JointState:
    """A JointState of one of many shapes: the usual, permuted, supersets, missing joints,
    empty or short velocity, NaN/Inf in a model or an extra joint, efforts or none."""
    kind = rng.choice(["same", "same", "same", "same", "permuted", "superset", "missing",
                       "no_velocity", "short", "nan_model", "inf_extra", "duplicate"])
    names = list(base_names if base_names is not None else joints)
    if kind == "permuted":
        names = [names[i] for i in rng.permutation(len(names))]
    elif kind in ("superset", "inf_extra"):
        names = names + [f"extra_{k}" for k in range(int(rng.integers(1, 4)))]
        names = [names[i] for i in rng.permutation(len(names))]
    elif kind == "missing":
        names.pop(int(rng.integers(len(names))))
    elif kind == "duplicate":
        names.append(names[int(rng.integers(len(names)))])
    count = len(names)
    position = rng.uniform(-2.0, 2.0, count)
    velocity = rng.uniform(-1.0, 1.0, count)
    if kind == "nan_model":
        which = [i for i, name in enumerate(names) if name in joints]
        (position if rng.random() < 0.5 else velocity)[int(rng.choice(which))] = \
            [math.nan, math.inf, -math.inf][int(rng.integers(3))]
    if kind == "inf_extra":
        which = [i for i, name in enumerate(names) if name not in joints]
        position[int(rng.choice(which))] = math.inf
        velocity[int(rng.choice(which))] = math.nan
    msg = JointState()
    msg.header.stamp = Time(sec=int(rng.integers(0, 2**31 - 1)), nanosec=int(rng.integers(0, 10**9)))
    msg.header.frame_id = "x" * int(rng.integers(0, 6))
    msg.name = names
    msg.position = position.tolist()
    msg.velocity = [] if kind == "no_velocity" else (
        velocity[:-1].tolist() if kind == "short" else velocity.tolist())
    msg.effort = rng.uniform(-5.0, 5.0, count).tolist() if rng.random() < 0.5 else []
    return msg


# --------------------------------------------------------------------- input


def test_random_joint_states_against_rclpy(panda, kernel, rng):
    """With the kernel and without it, every message of a mixed stream (several name lists
    alternating, as from several drivers) reads as rclpy's deserialisation says."""
    joints = list(panda.joint_names)
    native_io, python_io = LiveIO(panda, kernel), LiveIO(panda, None)
    assert python_io.fast_read(b"") is None
    fast = 0
    outcomes = set()
    bases = [joints, joints[:4], joints[4:] + ["gripper"]]
    for k in range(3000):
        if k % 400 == 0:   # now and then new usual name orders (the readers follow them)
            bases[0] = ([joints[i] for i in rng.permutation(len(joints))]
                        + (["gripper"] if k % 800 else []))
        msg = random_message(joints, rng, bases[k % 3])
        data = serialize_message(msg)
        ref = reference_read(data, joints)
        took = native_io.fast_read(data)
        if took is not None:
            fast += 1
            assert same(("ok", *outcome_of_layout(native_io), *took[:2]), ref), (k, ref[0])
        got_native, got_python = outcome(native_io, data), outcome(python_io, data)
        assert same(got_native, ref), (k, got_native[0], ref[0])
        assert same(got_python, ref), (k, got_python[0], ref[0])
        if ref[0] == "ok":
            assert got_native[6] == ref[4] + 1e-9 * ref[5]
        # the typed message gives the same too
        assert same(outcome(native_io, msg), ref), k
        outcomes.add(ref[0])
    assert outcomes == {"ok", "missing_joint", "length_mismatch", "non_finite"}
    assert fast > 700   # the kernel took the usual streams (a third of each base's messages)


def outcome_of_layout(io: LiveIO):
    layout = io.layout
    sel = np.arange(io.q.size) if layout.full else layout.joints
    return [io.merge.names[i] for i in sel], io.q[sel].copy(), io.v[sel].copy()


def test_merged_state_keeps_each_joints_last_value(panda, kernel, rng):
    """Two drivers (arm joints 1-4, joints 5-7 with a gripper): the merged q is each joint's
    last published value, whichever path read it; ages by stamp."""
    joints = list(panda.joint_names)
    for io in (LiveIO(panda, kernel, max_age=0.05), LiveIO(panda, None, max_age=0.05)):
        last = {}
        for k in range(200):
            names = joints[:4] if k % 3 else joints[4:] + ["gripper"]
            q = rng.uniform(-1, 1, len(names))
            msg = JointState(name=names, position=q.tolist(), velocity=(2 * q).tolist())
            msg.header.stamp = Time(sec=1, nanosec=10_000_000 * k)
            sec, nanosec, t = read(io, serialize_message(msg))
            last.update(zip(names, q.tolist()))
            # every joint seen (from k = 1 on): no joint's value older than 20 ms < max_age
            assert io.merge.fresh(t) == (k >= 1)
            want = np.array([last.get(j, 0.0) for j in joints])
            assert io.q.tolist() == want.tolist() and io.v.tolist() == (2 * want).tolist()
        # the gripper driver stops: joints 5-7 age, named with their ages
        for k in range(200, 210):
            msg = JointState(name=joints[:4], position=[0.0] * 4, velocity=[0.0] * 4)
            msg.header.stamp = Time(sec=1, nanosec=10_000_000 * k)
            sec, nanosec, t = read(io, serialize_message(msg))
        stale = io.merge.stale(t)
        assert [name for name, _ in stale] == joints[4:] and not io.merge.fresh(t)
        assert all(age == pytest.approx(t - (1.0 + 0.01 * 198)) for _, age in stale)


def test_mutated_bytes_against_rclpy(panda, kernel, rng):
    """Truncated, overwritten, flipped, garbage, big-endian and trailing-junk bytes after a
    good message: whatever the kernel takes, rclpy reads the same; both paths give rclpy's
    outcome."""
    joints = list(panda.joint_names)
    q = rng.uniform(-1.0, 1.0, panda.n)
    good_msg = JointState(name=joints, position=q.tolist(), velocity=(q / 2).tolist(),
                          effort=[0.5] * panda.n)
    good_msg.header.stamp = Time(sec=12, nanosec=345)
    good_msg.header.frame_id = "base"
    good = serialize_message(good_msg)
    native_io, python_io = LiveIO(panda, kernel), LiveIO(panda, None)
    taken = 0
    for data in mutations(good, rng):
        for io in (native_io, python_io):   # back to the usual names each time
            assert outcome(io, good)[0] == "ok"
        ref = reference_read(data, joints)
        fast = native_io.fast_read(data)
        if fast is not None:
            taken += 1   # (a cut-short effort was once taken: no more)
            assert same(("ok", *outcome_of_layout(native_io), *fast[:2]), ref), ref[0]
        for io in (native_io, python_io):
            got = outcome(io, data)
            assert same(got, ref) or (got[0] == "malformed" == ref[0]), (got[0], ref[0])
    assert taken > 100   # flips of values and trailing junk keep the usual layout


def test_big_endian_and_other_frames_take_the_python_path(panda, kernel):
    joints = list(panda.joint_names)
    msg = JointState(name=joints, position=[0.1] * panda.n, velocity=[0.2] * panda.n)
    io = LiveIO(panda, kernel)
    data = serialize_message(msg)
    assert io.fast_read(data) is None           # names not learnt yet
    assert io.read_python(data)[:2] == (0, 0)
    assert io.fast_read(data) is not None
    assert io.fast_read(b"\x00\x00" + data[2:]) is None     # big-endian encapsulation
    msg.header.frame_id = "other_frame"         # the names move: found again by the pattern
    assert io.fast_read(serialize_message(msg)) is not None
    assert io.fast_read(bytearray(data)) is None and io.fast_read(msg) is None
    with pytest.raises(Rejected) as exc:
        io.read_python(b"\x00\x01\x00\x00garbage")
    assert exc.value.reason == "malformed"
    other = JointState(name=["gripper"], position=[0.1], velocity=[0.2])
    with pytest.raises(Ignored):   # no model joint: ignored, not rejected
        io.read_python(serialize_message(other))


# -------------------------------------------------------------------- output


def _align(at: int, size: int) -> int:
    return 4 + (at - 4 + size - 1) // size * size   # CDR: aligned from the payload start


def cdr_meaning(data: bytes, kind: str) -> np.ndarray:
    """Mask of the bytes of a serialised JointState/WrenchStamped that are not padding
    (nor the undefined bytes that may follow the last field)."""
    mask = np.zeros(len(data), dtype=bool)
    mask[:4] = True                                   # encapsulation

    def take(at: int, size: int, align: int) -> int:
        at = _align(at, align)
        mask[at:at + size] = True
        return at + size

    def u32(at: int) -> tuple[int, int]:
        at = _align(at, 4)
        mask[at:at + 4] = True
        return struct.unpack_from("<I", data, at)[0], at + 4

    at = take(4, 8, 4)                                # stamp
    length, at = u32(at)
    at = take(at, length, 1)                          # frame_id
    if kind == "JointState":
        count, at = u32(at)
        for _ in range(count):
            length, at = u32(at)
            at = take(at, length, 1)
        for _ in range(3):
            count, at = u32(at)
            if count:
                at = take(at, 8 * count, 8)
    else:
        at = take(at, 48, 8)                          # force, torque
    # rclpy's buffer may end in a few bytes more (its size estimate aligns empty sequences)
    assert len(data) - 8 <= at <= len(data)
    return mask


def assert_same_cdr(got: bytes, want: bytes, kind: str):
    assert len(got) == len(want)
    mask = cdr_meaning(want, kind)
    a, b = np.frombuffer(got, np.uint8), np.frombuffer(want, np.uint8)
    assert (a[mask] == b[mask]).all(), np.flatnonzero((a != b) & mask)


def typed_outputs(robot: RobotModel, sec, nanosec, q, v, tau, gravity, wrench):
    stamp = Time(sec=sec, nanosec=nanosec)
    torques = JointState(name=list(robot.joint_names), position=q.tolist(), velocity=v.tolist(),
                         effort=tau.tolist())
    grav = JointState(name=list(robot.joint_names), position=q.tolist(), effort=gravity.tolist())
    for msg in (torques, grav):
        msg.header.stamp, msg.header.frame_id = stamp, robot.base_frame
    out = WrenchStamped()
    out.header.stamp, out.header.frame_id = stamp, robot.base_frame
    f, t = out.wrench.force, out.wrench.torque
    f.x, f.y, f.z, t.x, t.y, t.z = wrench.tolist()
    return torques, grav, out


@pytest.mark.parametrize("robot_name", ["panda", "ur5e", "two_link_planar"])
def test_patched_outputs_are_rclpy_serialisation(robot_name, kernel, rng):
    robot = RobotModel(urdf_text(robot_name))
    native_io, python_io = LiveIO(robot, kernel), LiveIO(robot, None)
    assert native_io.native_outputs is not None and native_io.patch == native_io.native_outputs.patch
    limits = robot.effort_limits
    overs = set()
    for k in range(300):
        n = robot.n
        q, v = rng.uniform(-3.0, 3.0, n), rng.uniform(-2.0, 2.0, n)
        tau = rng.uniform(-1.5, 1.5, n) * limits
        gravity, wrench = rng.uniform(-50.0, 50.0, n), rng.uniform(-100.0, 100.0, 6)
        sec = int(rng.integers(-2**31, 2**31))
        nanosec = int(rng.integers(0, 2**32))
        want = typed_outputs(robot, sec, nanosec, q, v, tau, gravity, wrench)
        over = bool((np.abs(tau) > limits).any())
        overs.add(over)
        for io in (native_io, python_io):
            io.q[:], io.v[:] = q, v
            *got, got_over = io.patch(sec, nanosec, tau, gravity, wrench)
            assert got_over is over
            for data, typed in zip(got, want):
                assert type(data) is bytes
                assert_same_cdr(data, serialize_message(typed), type(typed).__name__)
                assert deserialize_message(data, type(typed)) == typed
    assert overs == {True, False}


def test_non_finite_outputs_give_none(panda, kernel, rng):
    n = panda.n
    for io in (LiveIO(panda, kernel), LiveIO(panda, None)):
        for which in range(3):
            for bad in (math.nan, math.inf, -math.inf):
                arrays = [np.ones(n), np.ones(n), np.ones(6)]
                arrays[which][int(rng.integers(arrays[which].size))] = bad
                assert io.patch(1, 2, *arrays) is None
        huge = np.full(n, 1e308)   # finite, only their sum overflows: published
        out = io.patch(1, 2, huge, huge, np.full(6, 1e308))
        assert out is not None and out[3] is True
        assert list(deserialize_message(out[0], JointState).effort) == huge.tolist()


# ------------------------------------------------------------------ the kernel


def test_kernel_checks_its_arguments(kernel):
    q, v = np.zeros(3), np.zeros(3)
    with pytest.raises(TypeError, match="float64"):
        kernel.Reader(np.zeros(3, np.float32), v)
    with pytest.raises(TypeError, match="writable"):
        kernel.Reader(b"\x00" * 24, v)
    with pytest.raises(ValueError, match="expected 3 float64 values, got 2"):
        kernel.Reader(q, np.zeros(2))
    with pytest.raises(TypeError):
        kernel.Reader(np.zeros((3, 2))[:, 0], v)   # not contiguous
    reader = kernel.Reader(q, v)
    with pytest.raises(ValueError, match="outside"):
        reader.set_names(b"abcd", ((2, 4),), 3, (0, 1, 2))
    with pytest.raises(ValueError, match=r"index\[1\] = 3 outside"):
        reader.set_names(b"abcd", ((0, 4),), 3, (0, 3, 2))
    with pytest.raises(ValueError, match="index has 2 entries"):
        reader.set_names(b"abcd", ((0, 4),), 3, (0, 1))
    with pytest.raises(TypeError):
        reader.set_names(b"abcd", ([0, 4],), 3, (0, 1, 2))
    assert reader.read(b"\x00\x01\x00\x00" + bytes(100)) is None   # still no names
    template = bytearray(64)
    with pytest.raises(ValueError, match="outside"):
        kernel.Outputs(q, v, np.ones(3), ((template, 60, ()),))
    with pytest.raises(ValueError, match="outside"):
        kernel.Outputs(q, v, np.ones(3), ((template, 4, ((48, 0),)),))
    with pytest.raises(ValueError, match="source 7"):
        kernel.Outputs(q, v, np.ones(3), ((template, 4, ((8, 7),)),))
    with pytest.raises(TypeError, match="bytearray"):
        kernel.Outputs(q, v, np.ones(3), ((bytes(64), 4, ()),))
    # blocks are written in their order: the wrench (16..64) over tau's last two values
    outputs = kernel.Outputs(q, v, np.ones(3), ((template, 0, ((8, 2), (16, 4))),))
    with pytest.raises(ValueError, match="expected 6 float64"):
        outputs.patch(1, 2, q, q, q)
    with pytest.raises(ValueError, match="stamp"):
        outputs.patch(2**31, 0, q, q, np.zeros(6))
    with pytest.raises(TypeError, match="5 arguments"):
        outputs.patch(1, 2, q)
    data, over = outputs.patch(-3, 7, np.array([1.0, 2.0, 3.0]), q, np.arange(6.0))
    assert over is True and data == bytes(template)
    assert struct.unpack_from("<iI", data, 0) == (-3, 7)
    assert np.frombuffer(data, np.float64, 6, 16).tolist() == list(range(6))
    assert np.frombuffer(data, np.float64, 1, 8).tolist() == [1.0]


def test_fallback_without_the_kernel_in_a_subprocess(tmp_path):
    """ARMDYN_NATIVE=0: no kernel; LiveIO reads and patches by the Python path alone."""
    script = f"""
import numpy as np
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from armdyn_ros.wire import live_io
from armdyn_ros.core import RobotModel
robot = RobotModel(open({os.path.join(ROOT, 'config', 'ur5e.urdf')!r}).read())
io = live_io.LiveIO(robot)
msg = JointState(name=list(robot.joint_names)[::-1], position=[0.1, 0.2, 0.3, 0.4, 0.5, 0.6],
                 velocity=[1.0] * 6)
for _ in range(3):
    assert io.fast_read(serialize_message(msg)) is None
    sec, nanosec, t = io.read_python(serialize_message(msg))
out = io.patch(sec, nanosec, np.ones(6), np.ones(6), np.ones(6))
print(live_io.KERNEL is None, io.native_outputs is None, len(io.reader.fields),
      io.q.tolist() == [0.6, 0.5, 0.4, 0.3, 0.2, 0.1], type(out[0]).__name__, out[3])
"""
    env = dict(os.environ, ARMDYN_NATIVE="0")
    result = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                            text=True, timeout=60, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["True", "True", "1", "True", "bytes", "False"]


def test_module_kernel_is_loaded(kernel):
    assert live_io.KERNEL is kernel


# ------------------------------------------------------------------ in the node


@pytest.mark.parametrize("variant", ["native", "python", "typed"])
def test_node_outputs_by_every_path(harness, rng, variant):
    """The node's live outputs over DDS with the kernel, the Python path (bytes) and typed
    messages (writers without templates) match the core computed independently."""
    from node_helpers import reference_dynamics, stamp

    dut = harness.start("panda")
    out = harness.outputs(dut, "joint_torques", "gravity_torques", "base_wrench")
    callback = dut._joint_sub.callback
    joints = list(dut.snapshot().robot.joint_names)
    v = rng.uniform(-0.5, 0.5, len(joints))   # constant: the estimated q̈ stays 0

    def message(q, t: float) -> bytes:
        msg = JointState(name=joints[::-1], position=q[::-1].tolist(), velocity=v[::-1].tolist())
        msg.header.stamp = stamp(t)
        return serialize_message(msg)
    callback(message(np.zeros(len(joints)), 1.0))
    live = dut._live
    if variant != "native":
        io = LiveIO(live.robot, None)
        if variant == "typed":
            for writer in (io.torques, io.gravity, io.wrench):
                writer._template = None
            io.serialized = False
        live.io = io
    assert (live.io.native_outputs is not None) == (variant == "native")
    ref = reference_dynamics("panda")
    states = [rng.uniform(-1.0, 1.0, len(joints)) for _ in range(5)]
    for k, q in enumerate(states):
        callback(message(q, 1.0 + 0.01 * (k + 1)))
    assert harness.spin_until(lambda: all(len(x) >= 6 for x in out.values()), 10.0)
    assert dut.stats.accepted == 6 and not dut.stats.rejected
    for k, q in enumerate(states):
        t = 1.0 + 0.01 * (k + 1)
        torques, gravity, wrench = (next(m for m in out[name] if m.header.stamp == stamp(t))
                                    for name in ("joint_torques", "gravity_torques", "base_wrench"))
        assert list(torques.name) == joints and torques.header.frame_id == "panda_link0"
        assert list(torques.position) == q.tolist() and list(torques.velocity) == v.tolist()
        np.testing.assert_allclose(torques.effort, ref.inverse_dynamics(q, v, np.zeros(len(q))),
                                   rtol=1e-9, atol=1e-9)
        assert list(gravity.position) == q.tolist() and len(gravity.velocity) == 0
        np.testing.assert_allclose(gravity.effort, ref.gravity_torques(q), rtol=1e-9, atol=1e-9)
        f, m = wrench.wrench.force, wrench.wrench.torque
        np.testing.assert_allclose([f.x, f.y, f.z, m.x, m.y, m.z],
                                   ref.base_wrench(q, v, np.zeros(len(q))), rtol=1e-9, atol=1e-9)
