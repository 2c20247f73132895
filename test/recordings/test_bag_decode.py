"""Reading and decoding: the vectorised paths against rosbags' reader and the node's reader.

* ``McapScan`` yields the same messages, log times and order as rosbags'
  own reader, for a bag whose chunks mix topics and one with a single topic
  (the reshaped fast path);
* ``Decoder`` gives the values and accept/reject decisions of the node's
  ``conversions.JointStateReader`` (rclpy deserialisation) for a stream of
  regular messages with irregular ones mixed in: other joint order, extra
  joints, empty velocity, missing joint, NaN, wrong lengths, garbage bytes, and
  messages serialised by rclpy (whose CDR ends in a few undefined bytes);
* ``Stream`` gives q̈, τ, G and the base wrench of ``core.LivePipeline`` bit for
  bit, with jitter, repeated and backward stamps, a long gap and a zero stamp,
  across block boundaries.
"""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from bag_helpers import CONFIG, JS, UR5E, joint_state_bytes, split_stamp, storage_file, write_bag
from armdyn_ros.wire.messages import JointStateReader, Rejected
from armdyn_ros.core import LivePipeline
from armdyn_ros.recordings.compute import Stream
from armdyn_ros.recordings.joint_states import IGNORED, OK, REASONS, Decoder
from armdyn_ros.recordings.model import load_dynamics
from armdyn_ros.recordings.storage import Recording, find_recordings

UR5E_YAML = str(CONFIG / "ur5e.yaml")


def _mixed_stream(rng, k=400):
    names = list(UR5E)
    t = 50.0 + 0.002 * np.arange(k)
    msgs = []
    for i in range(k):
        q, v, e = rng.uniform(-2, 2, 6), rng.uniform(-1, 1, 6), rng.uniform(-9, 9, 6)
        if i % 31 == 3:      # serialised by rclpy (the rmw's CDR: undefined trailing bytes)
            msg = JointState(name=names, position=q.tolist(), velocity=[] if i % 2 else v.tolist(),
                             effort=[] if i % 3 else e.tolist())
            msg.header.stamp.sec, msg.header.stamp.nanosec = split_stamp(t[i])
            raw = serialize_message(msg)
        elif i % 37 == 5:      # other order plus an extra joint
            order = rng.permutation(6)
            raw = joint_state_bytes([names[j] for j in order] + ["gripper"], t[i],
                                    list(q[order]) + [0.3], list(v[order]) + [np.nan],
                                    list(e[order]) + [1.0])
        elif i % 41 == 7:    # empty velocity and effort
            raw = joint_state_bytes(names, t[i], q)
        elif i % 43 == 9:    # a model joint missing (another driver has it: merged later)
            raw = joint_state_bytes(names[:5], t[i], q[:5], v[:5])
        elif i % 61 == 19:   # a model joint named twice
            raw = joint_state_bytes(names + names[:1], t[i], list(q) + [0.0], list(v) + [0.0])
        elif i % 67 == 21:   # no model joint: ignored
            raw = joint_state_bytes(["conveyor"], t[i], [0.0], [0.0])
        elif i % 47 == 11:   # NaN in a model joint
            q[2] = np.nan
            raw = joint_state_bytes(names, t[i], q, v, e)
        elif i % 53 == 13:   # fewer velocities than names
            raw = joint_state_bytes(names, t[i], q, v[:4], e)
        elif i % 59 == 17:   # not a JointState at all
            raw = bytes(rng.integers(0, 256, 40, dtype=np.uint8))
        else:
            raw = joint_state_bytes(names, t[i], q, v, e)
        msgs.append((int(t[i] * 1e9), raw))
    return msgs


def test_mcap_scan_equals_rosbags_reader(tmp_path, rng):
    states = _mixed_stream(rng, 300)
    other = [(ns + 1, joint_state_bytes(["a"], 1.0, [0.0])) for ns, _ in states[::3]]
    bag = write_bag(tmp_path / "mixed", "mcap", {"/js": (JS, states), "/other": (JS, other)})
    single = write_bag(tmp_path / "single", "mcap",
                       {"/js": (JS, [(ns, joint_state_bytes(UR5E, ns * 1e-9, np.ones(6), np.ones(6)))
                                     for ns, _ in states])})
    for path in (bag, single):
        rec = find_recordings([str(path)])[0]
        assert rec.topics() == ({"/js": JS, "/other": JS} if path is bag else {"/js": JS})
        blocks = list(rec.blocks("/js", size=64))
        mine = [bytes(r) for b in blocks for r in (b.rows if b.rows is not None else b.items)]
        times = np.concatenate([b.log_ns for b in blocks])
        from rosbags.rosbag2 import Reader
        with Reader(path) as reader:
            raw_ref = [(t, bytes(raw)) for _, t, raw in reader.messages(
                [c for c in reader.connections if c.topic == "/js"])]
        assert len(raw_ref) == len(mine) == len(states)
        assert [r for _, r in raw_ref] == mine
        assert times.tolist() == [t for t, _ in raw_ref]
        assert rec.stopped is None
    # the single-topic bag takes the reshaped path (rows), the mixed one the record walk
    assert all(b.rows is not None for b in find_recordings([str(single)])[0].blocks("/js"))


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_decoder_matches_the_node_reader(tmp_path, rng, storage):
    states = _mixed_stream(rng)
    bag = write_bag(tmp_path / "b", storage, {"/js": (JS, states)})
    settings = load_dynamics(params_file=UR5E_YAML)
    robot = settings.dynamics.robot
    rec = Recording(bag, [storage_file(bag)], storage)
    decoder = Decoder(robot)
    decoded = [decoder.decode(b.rows, b.items) for b in rec.blocks("/js", size=100)]
    status = np.concatenate([d.status for d in decoded])
    q = np.vstack([d.q for d in decoded])
    v = np.vstack([d.v for d in decoded])
    sec = np.concatenate([d.sec for d in decoded])
    present = np.vstack([d.present for d in decoded])
    node = JointStateReader(robot)
    reasons = []
    for i, (_, raw) in enumerate(states):
        try:
            nq, nv, nsec, _ = node.read_serialized(raw)
        except Rejected as exc:
            reasons.append(exc.reason)
            continue
        reasons.append("ok")
        named = node.layout.index.size   # the model joints the message names, model order
        np.testing.assert_array_equal(q[i][present[i]], nq[:named])
        np.testing.assert_array_equal(v[i][present[i]], nv[:named])
        assert present[i].sum() == named
        assert sec[i] == nsec
    reason = {**REASONS, IGNORED: "no_model_joint"}
    assert [reason.get(int(s), "ok") if s != OK else "ok" for s in status] == reasons
    assert {"missing_joint", "non_finite", "length_mismatch", "malformed",
            "no_model_joint"} <= set(reasons)


def test_stream_equals_live_pipeline_bit_for_bit(rng):
    for cfg in ("ur5e", "panda"):
        settings = load_dynamics(params_file=str(CONFIG / f"{cfg}.yaml"))
        n = settings.dynamics.n
        k = 2500
        t = 100.0 + np.cumsum(rng.uniform(0.0005, 0.003, k))
        t[400] = t[399]                 # repeated stamp
        t[700:] += 0.5                  # a gap longer than 0.1 s
        t[900] = 0.0                    # an unset stamp
        t[1200] = t[1199] - 0.01        # backwards
        q, v = rng.uniform(-2, 2, (k, n)), rng.uniform(-1, 1, (k, n))
        v[10, 2] = 0.0                  # a joint exactly at rest (friction's breakaway branch)
        stream = Stream(settings.dynamics, cutoff_hz=settings.filter_cutoff_hz)
        bounds = [0, 1, 333, 700, 1201, k]
        outs = [stream.compute(t[a:b], q[a:b], v[a:b], np.full((b - a, n), np.nan))
                for a, b in zip(bounds[:-1], bounds[1:])]
        live = LivePipeline(load_dynamics(params_file=str(CONFIG / f"{cfg}.yaml")).dynamics,
                            "differentiate", settings.filter_cutoff_hz)
        ref = [tuple(x.copy() for x in live.compute(q[i], v[i], t[i])) for i in range(k)]
        for j, name in enumerate(("torque", "gravity", "base_wrench", "acceleration")):
            mine = np.vstack([getattr(o, name) for o in outs])
            np.testing.assert_array_equal(mine, np.array([r[j] for r in ref]), err_msg=name)


def test_observer_across_blocks_equals_the_core_batch_observer(rng):
    """The external torques, computed block by block, equal ``observe_batch`` over the whole run."""
    from armdyn_ros.core.estimation.observer import observe_batch
    settings = load_dynamics(params_file=UR5E_YAML)
    k, n = 1500, 6
    t = 10.0 + np.cumsum(rng.uniform(0.001, 0.003, k))
    t[800:] += 0.3                   # a gap: both restart
    q = 0.5 * np.sin(np.outer(t, np.linspace(0.3, 1.1, n)))
    v = 0.5 * np.linspace(0.3, 1.1, n) * np.cos(np.outer(t, np.linspace(0.3, 1.1, n)))
    effort = rng.normal(0.0, 5.0, (k, n))
    stream = Stream(settings.dynamics, observer_gain=settings.observer_gain)
    blocks = [0, 1, 400, 801, k]
    mine = np.vstack([stream.compute(t[a:b], q[a:b], v[a:b], effort[a:b], manipulability=False).external
                      for a, b in zip(blocks[:-1], blocks[1:])])
    ref = observe_batch(load_dynamics(params_file=UR5E_YAML).dynamics, t, q, v, effort,
                        settings.observer_gain)
    np.testing.assert_allclose(mine, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    assert np.abs(ref).max() > 1.0   # not a comparison of zeros
