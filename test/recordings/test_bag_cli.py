"""``armdyn bag analyze`` as the user runs it (the console script): summary, files, errors.

Synthetic UR5e recordings with known events, checked against the core's
per-message path (``LivePipeline``, ``Dynamics``) rather than the batch code:

* a gravity peak at a known pose and stamp, and a velocity step that drives
  τ over the URDF effort limit: ``peak_gravity``, ``peak_effort`` and the
  violation episode at the right stamps and values;
* several recordings one by one, through the process pool and through
  Dask's ``LocalCluster``: the same merged summary;
* bad input: truncated and corrupted MCAP (analysed up to the break, the
  summary says where, exit 3), no joint_states, joint names not matching the
  model, no model, several JointState topics (exit 2, one line, no traceback,
  nothing written).
"""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from bag_helpers import (CONFIG, JS, STRING, UR5E, read_json, read_table, run_cli, storage_file,
                         split_stamp, string_bytes, synthetic_states, write_bag)
from armdyn_ros.core import LivePipeline
from armdyn_ros.recordings import fleet
from armdyn_ros.recordings.analyze import Options
from armdyn_ros.recordings.model import load_dynamics
from armdyn_ros.recordings.summary import merge

UR5E_YAML = str(CONFIG / "ur5e.yaml")
T0 = 1700000000.0
DT = 0.002


def _recording(k: int = 600, spike_at: int | None = 300, pose_at: int | None = 150,
               offset: float = 0.0, seed: int = 1):
    rng = np.random.default_rng(seed)
    t = T0 + offset + DT * np.arange(k)
    q = np.tile([0.0, -1.57, 0.0, -1.57, 0.0, 0.0], (k, 1)) + 0.01 * rng.standard_normal((k, 6))
    v = np.zeros((k, 6)) + 0.01 * rng.standard_normal((k, 6))
    if pose_at is not None:
        q[pose_at] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]      # arm stretched horizontally: largest G
    if spike_at is not None:
        v[spike_at:, 0] += 20.0                          # shoulder-pan velocity step → τ spike
    return t, q, v


def _reference(t, q, v):
    """The core's per-message path on the stamps as recorded (sec + 1e-9·nanosec)."""
    t = [sec + 1e-9 * nsec for sec, nsec in map(split_stamp, t)]
    dyn = load_dynamics(params_file=UR5E_YAML).dynamics
    live = LivePipeline(dyn, "differentiate", 20.0)
    out = [tuple(x.copy() for x in live.compute(q[i], v[i], t[i])) for i in range(len(t))]
    return np.array([o[0] for o in out]), np.array([o[1] for o in out]), dyn


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_peaks_and_violations_at_the_right_stamps(tmp_path, storage):
    t, q, v = _recording()
    bag = write_bag(tmp_path / "rec", storage, {"/ns/joint_states": (JS, synthetic_states(UR5E, t, q, v))})
    code, out, err = run_cli(bag, "--params-file", UR5E_YAML, "--json", tmp_path / "s.json",
                             "--no-progress")
    assert code == 0, err
    doc = read_json(tmp_path / "s.json")
    tau, grav, dyn = _reference(t, q, v)
    assert doc["messages"] == len(t) and doc["joint_names"] == UR5E
    lift = doc["peak_gravity"]["shoulder_lift_joint"]
    assert lift["stamp"] == pytest.approx(t[150], abs=1e-9)
    assert lift["value"] == pytest.approx(dyn.gravity_torques(q[150])[1], abs=1e-9)
    pan = doc["peak_effort"]["shoulder_pan_joint"]
    assert pan["stamp"] == pytest.approx(t[300], abs=1e-9)
    assert pan["value"] == pytest.approx(tau[300, 0], rel=1e-12)
    over = np.flatnonzero(np.abs(tau[:, 0]) > 150.0)
    assert over[0] == 300 and np.all(np.diff(over) == 1)          # one episode from the step on
    pan_v = [e for e in doc["effort_limit_violations"] if e["joint"] == "shoulder_pan_joint"]
    assert len(pan_v) == 1
    episode = pan_v[0]
    assert episode["start"] == pytest.approx(t[over[0]], abs=1e-9)
    assert episode["end"] == pytest.approx(t[over[-1]], abs=1e-9)
    assert episode["messages"] == over.size and episode["limit"] == 150.0
    assert episode["effort"] == pytest.approx(tau[300, 0], rel=1e-12)
    assert doc["violations_total"] == sum(
        1 for j in range(6) for _ in [0] if (np.abs(tau[:, j]) > dyn.robot.effort_limits[j]).any())
    assert "shoulder_pan_joint" in out and "effort-limit violations: " in out


def _bags(tmp_path, count=3):
    paths = []
    for i in range(count):
        t, q, v = _recording(k=400, spike_at=100 + 50 * i, pose_at=60 + 20 * i, offset=10.0 * i, seed=i)
        paths.append(write_bag(tmp_path / f"r{i}", "mcap",
                               {"/joint_states": (JS, synthetic_states(UR5E, t, q, v))}))
    return [str(p) for p in paths]


def _comparable(doc: dict) -> str:
    return json.dumps({k: v for k, v in doc.items() if k != "failed"}, sort_keys=True)


def test_pool_and_dask_give_the_one_by_one_summary(tmp_path):
    paths = _bags(tmp_path)
    options = Options(params_file=UR5E_YAML)
    tasks = fleet.plan(paths, options, None, None, None, False)
    one_by_one = merge([fleet.run([task], workers=1) for task in tasks])
    serial = fleet.run(tasks, workers=1)
    pool = fleet.run(tasks, workers=2)
    from distributed import Client, LocalCluster
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        dask = fleet.run(tasks, scheduler=client)
    assert serial["failed"] == pool["failed"] == dask["failed"] == []
    assert _comparable(serial) == _comparable(one_by_one) == _comparable(pool) == _comparable(dask)
    assert serial["recordings"] == paths and serial["messages"] == 1200
    # the merged peak comes from the recording that has it
    peaks = [fleet.run([task], workers=1)["peak_effort"]["shoulder_pan_joint"] for task in tasks]
    best = max(peaks, key=lambda p: abs(p["value"]))
    assert serial["peak_effort"]["shoulder_pan_joint"] == best


def test_a_folder_of_recordings_through_the_cli(tmp_path):
    paths = _bags(tmp_path / "day", 2)
    code, out, err = run_cli(tmp_path / "day", "--params-file", UR5E_YAML, "--workers", "2",
                             "--json", tmp_path / "s.json", "--output", tmp_path / "out",
                             "--output-bag", tmp_path / "bags", "--no-progress")
    assert code == 0, err
    doc = read_json(tmp_path / "s.json")
    assert doc["recordings"] == paths and doc["messages"] == 800
    names = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert "r0.csv" in names and "r1_torques.png" in names and not any(".partial" in n for n in names)
    assert sorted(p.name for p in (tmp_path / "bags").iterdir()) == ["r0_armdyn.mcap", "r1_armdyn.mcap"]


def _one_line(err: str) -> str:
    assert "Traceback" not in err, err
    lines = [line for line in err.strip().splitlines() if line]
    assert len(lines) == 1, err
    return lines[0]


def test_truncated_and_corrupted_mcap_are_read_up_to_the_break(tmp_path):
    t, q, v = _recording(k=30000, spike_at=None)
    bag = write_bag(tmp_path / "full", "mcap", {"/joint_states": (JS, synthetic_states(UR5E, t, q, v))},
                    compress=True)
    data = storage_file(bag).read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:len(data) // 2])
    bad = tmp_path / "bad.mcap"
    chunks, at = [], 8   # top-level MCAP records: op (1 byte), length (8), body
    while data[at] != 0x0F:
        if data[at] == 0x06:
            chunks.append(at)
        at += 9 + int.from_bytes(data[at + 1:at + 9], "little")
    corrupted = bytearray(data)
    middle = chunks[len(chunks) // 2]
    corrupted[middle + 1:middle + 9] = (2 ** 40).to_bytes(8, "little")   # a chunk length past the end
    bad.write_bytes(bytes(corrupted))
    assert len(chunks) >= 4
    code, _, err = run_cli(bag, "--params-file", UR5E_YAML, "--json", tmp_path / "full.json",
                           "--output", tmp_path / "full_out", "--no-plots", "--no-progress")
    assert code == 0, err
    full = read_table(tmp_path / "full_out" / "full.csv")
    for name, path in (("cut", cut), ("bad", bad)):
        code, out, err = run_cli(path, "--params-file", UR5E_YAML, "--json", tmp_path / f"{name}.json",
                                 "--output", tmp_path / name, "--no-plots", "--no-progress")
        assert code == 3, err
        assert "Traceback" not in err and "at byte" in err and "read up to there" in err
        doc = read_json(tmp_path / f"{name}.json")
        assert 0 < doc["messages"] < len(t)
        assert doc["incomplete"] == [str(path)]
        assert "at byte" in doc["per_recording"][0]["stopped"]
        part = read_table(tmp_path / name / f"{name}.csv")
        count = part["stamp"].size
        assert count == doc["messages"]
        for column in ("shoulder_lift_joint.tau", "fz", "stamp"):   # the same values as the full file
            np.testing.assert_array_equal(part[column], full[column][:count])


def test_bad_input_is_one_clear_line_and_writes_nothing(tmp_path):
    t, q, v = _recording(k=200, spike_at=None)
    states = synthetic_states(UR5E, t, q, v)
    no_js = write_bag(tmp_path / "no_js", "mcap", {"/chatter": (STRING, [(1, string_bytes("hi"))])})
    other_names = write_bag(tmp_path / "names", "mcap", {"/joint_states": (JS, synthetic_states(
        ["a", "shoulder_lift_joint", "b"], t, q[:, :3], v[:, :3]))})
    two = write_bag(tmp_path / "two", "sqlite3", {"/left/joint_states": (JS, states),
                                                   "/right/joint_states": (JS, states)})
    plain = write_bag(tmp_path / "plain", "mcap", {"/joint_states": (JS, states)})
    bad_yaml = tmp_path / "bad.yaml"   # a value the node refuses, refused in the node's words
    bad_yaml.write_text(f"/**:\n  ros__parameters:\n    urdf_path: {CONFIG / 'ur5e.urdf'}\n"
                        "    payload: {mass: -1.0}\n", encoding="utf-8")
    out = tmp_path / "out"
    common = ["--json", tmp_path / "s.json", "--output", out, "--output-bag", tmp_path / "o.mcap",
              "--no-progress"]
    cases = [
        ((no_js, "--params-file", UR5E_YAML), "no sensor_msgs/msg/JointState topic"),
        ((other_names, "--params-file", UR5E_YAML),
         "joint names do not match the model: missing shoulder_pan_joint, elbow_joint"),
        ((plain,), "no robot model"),
        ((two, "--params-file", UR5E_YAML), "several sensor_msgs/msg/JointState topics"),
        ((tmp_path / "nowhere", "--params-file", UR5E_YAML), "no such file or folder"),
        ((plain, "--urdf", tmp_path / "missing.urdf"), "missing.urdf"),
        ((plain, "--params-file", bad_yaml),
         f"--params-file {bad_yaml}: payload.mass: must be >= 0, got -1.0"),
    ]
    for args, expected in cases:
        code, _, err = run_cli(*args, *common)
        assert code == 2, (args, err)
        assert expected in _one_line(err), err
        assert not (tmp_path / "s.json").exists() and not (tmp_path / "o.mcap").exists()
        assert not out.exists() or not any(out.iterdir()), list(out.iterdir())
    assert not any(".partial" in p.name for p in tmp_path.rglob("*"))
    # a model from the bag itself: the robot_description message
    described = write_bag(tmp_path / "described", "mcap", {
        "/joint_states": (JS, states),
        "/robot_description": (STRING, [(1, string_bytes((CONFIG / "ur5e.urdf").read_text()))])})
    code, _, err = run_cli(described, "--json", tmp_path / "d.json", "--no-progress")
    assert code == 0, err
    dyn = load_dynamics(urdf=str(CONFIG / "ur5e.urdf")).dynamics
    doc = read_json(tmp_path / "d.json")
    lift = doc["peak_gravity"]["shoulder_lift_joint"]
    assert lift["value"] == pytest.approx(dyn.gravity_torques(q[150])[1], abs=1e-9)
    shutil.rmtree(out, ignore_errors=True)


def test_output_bag_messages_are_what_ros_reads(tmp_path):
    """rclpy (the ROS side: Foxglove's and PlotJuggler's bridges, ros2 bag play) reads the
    output bag's messages with the same content rosbags reads; the estimation topics come at
    the node's rate."""
    from rclpy.serialization import deserialize_message
    from rosbags.rosbag2 import Reader
    from sensor_msgs.msg import JointState
    from geometry_msgs.msg import WrenchStamped
    from armdyn_ros.recordings.joint_states import typestore
    t, q, v = _recording(k=300)
    e = np.random.default_rng(3).normal(0.0, 3.0, q.shape)   # efforts recorded: the estimation runs
    bag = write_bag(tmp_path / "r", "mcap", {"/arm/joint_states": (JS, synthetic_states(UR5E, t, q, v, e))})
    code, _, err = run_cli(bag, "--params-file", UR5E_YAML, "--output-bag", tmp_path / "dyn",
                           "--no-progress", "--quiet")
    assert code == 0, err
    assert (tmp_path / "dyn" / "metadata.yaml").is_file()     # a rosbag2 folder unless PATH.mcap
    ts = typestore()
    with Reader(tmp_path / "dyn") as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert sorted(counts) == ["/arm/armdyn/base_wrench", "/arm/armdyn/estimated_wrench",
                                  "/arm/armdyn/external_torques", "/arm/armdyn/gravity_torques",
                                  "/arm/armdyn/joint_torques"]
        assert counts["/arm/armdyn/joint_torques"] == counts["/arm/armdyn/base_wrench"] == 300
        # τ_ext and the wrench at estimation.max_rate_hz = 100 by the recorded stamps (the node's
        # rule: due when ≥ 10 ms − 1 ns after the last due one)
        due, last = 0, None
        for sec, nsec in map(split_stamp, t):
            stamp = sec + 1e-9 * nsec
            if last is None or stamp - last >= 0.01 - 1e-9:
                due, last = due + 1, stamp
        assert 50 <= due <= 60
        assert counts["/arm/armdyn/external_torques"] == counts["/arm/armdyn/estimated_wrench"] == due
        for conn, log_ns, raw in reader.messages():
            kind = WrenchStamped if conn.msgtype.endswith("WrenchStamped") else JointState
            ros = deserialize_message(bytes(raw), kind)
            lib = ts.deserialize_cdr(raw, conn.msgtype)
            assert ros.header.stamp.sec == lib.header.stamp.sec
            assert ros.header.stamp.nanosec == lib.header.stamp.nanosec
            frame = "tool0" if conn.topic.endswith("estimated_wrench") else "base_link"
            assert ros.header.frame_id == lib.header.frame_id == frame
            if kind is JointState:
                assert list(ros.name) == UR5E
                np.testing.assert_array_equal(ros.effort, lib.effort)
                np.testing.assert_array_equal(ros.position, lib.position)
            else:
                assert ros.wrench.force.z == lib.wrench.force.z


def test_parquet_table_or_a_clear_error(tmp_path):
    t, q, v = _recording(k=200, spike_at=None)
    bag = write_bag(tmp_path / "r", "mcap", {"/joint_states": (JS, synthetic_states(UR5E, t, q, v))})
    code, _, err = run_cli(bag, "--params-file", UR5E_YAML, "--output", tmp_path / "out",
                           "--format", "parquet", "--no-plots", "--no-progress", "--quiet")
    try:
        import pyarrow.parquet as pq
    except ImportError:
        assert code == 2 and "needs pyarrow" in _one_line(err)
        assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())
        return
    assert code == 0, err
    table = pq.read_table(tmp_path / "out" / "r.parquet")
    assert table.num_rows == 200 and "shoulder_lift_joint.tau" in table.column_names


def test_scheduler_address_runs_on_that_cluster_or_fails_clearly(tmp_path):
    """``--scheduler tcp://…``: the tasks run on that Dask cluster (here a LocalCluster of this
    process, over TCP) with the one-by-one summary; an address with no scheduler is exit 4."""
    from distributed import LocalCluster
    paths = _bags(tmp_path / "day", 2)
    code, _, err = run_cli(tmp_path / "day", "--params-file", UR5E_YAML, "--workers", "1",
                           "--json", tmp_path / "serial.json", "--no-progress", "--quiet")
    assert code == 0, err
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp",
                      host="127.0.0.1", dashboard_address=None) as cluster:
        code, _, err = run_cli(tmp_path / "day", "--params-file", UR5E_YAML, "--scheduler",
                               cluster.scheduler_address, "--json", tmp_path / "dask.json",
                               "--no-progress", "--quiet")
    assert code == 0, err
    serial, dask = read_json(tmp_path / "serial.json"), read_json(tmp_path / "dask.json")
    assert serial["recordings"] == dask["recordings"] == paths
    assert _comparable(serial) == _comparable(dask)
    code, _, err = run_cli(tmp_path / "day", "--params-file", UR5E_YAML, "--scheduler",
                           "tcp://127.0.0.1:9", "--json", tmp_path / "none.json", "--no-progress")
    assert code == 4 and "cannot connect" in _one_line(err)
    assert not (tmp_path / "none.json").exists()
