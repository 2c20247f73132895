"""A bag recorded from a real armdyn_sim run, analysed offline, against armdyn_node live.

``armdyn_sim`` (UR5e, 200 Hz, gravity-compensating oscillating efforts from
this test) and ``armdyn_node`` (reliable joint_states) run as executables in a
private namespace; an rclpy node here records ``joint_states`` and the node's
outputs serialised (``raw=True``) as a rosbag2 recorder does, and rosbags
writes them, with the URDF on ``robot_description``, in both storage formats.

* ``armdyn bag analyze --output-bag`` gives, for every recorded input from
  the node's first one on (up to a message that only one of the node and the
  recorder received, if the load makes one drop), the τ, G and base wrench
  the node published for that stamp, to 1e-12 relative to the value's size;
* the effort column is the sim's motor effort plus a known 20 N·m push on
  the shoulder-lift joint in [t₁, t₂]: the residual (measured − model) and
  the momentum observer's external torque find that interval and that joint
  (the observer with the opposite sign: τ_ext = τ_model − τ_meas).
"""

from __future__ import annotations

import os
import time
import uuid

import numpy as np
import pytest
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from geometry_msgs.msg import WrenchStamped
from std_msgs.msg import Float64MultiArray

from bag_helpers import (CONFIG, JS, ROOT, STRING, read_json, read_table, read_topic,
                         run_cli, string_bytes, write_bag)
from armdyn_ros.recordings.model import load_dynamics
from node_helpers import start_executable, stop_executable

UR5E_YAML = str(CONFIG / "ur5e.yaml")
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
WRENCH = "geometry_msgs/msg/WrenchStamped"
Q0 = [0.0, -1.2, 1.2, -1.5, -1.5, 0.0]
PUSH, PUSH_JOINT = 20.0, 1


@pytest.fixture(scope="module")
def sim_run():
    """{topic: [(receive ns, bytes)]} of a ~3 s run, recorded here (module doc)."""
    ns = f"/bag{os.getpid()}_{uuid.uuid4().hex[:6]}"
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("recorder", context=ctx)
    topics = {f"{ns}/joint_states": JointState, f"{ns}/armdyn/joint_torques": JointState,
              f"{ns}/armdyn/gravity_torques": JointState, f"{ns}/armdyn/base_wrench": WrenchStamped}
    recorded: dict[str, list] = {t: [] for t in topics}
    for topic, kind in topics.items():
        node.create_subscription(kind, topic, lambda raw, t=topic: recorded[t].append(
            (time.time_ns(), raw)), RELIABLE, raw=True)
    command = node.create_publisher(Float64MultiArray, f"{ns}/armdyn_sim/effort_command", 10)
    dyn = load_dynamics(params_file=UR5E_YAML).dynamics
    procs = []
    try:
        procs.append(start_executable("armdyn_node", UR5E_YAML, ns, "qos.joint_states:=reliable"))
        deadline = time.monotonic() + 60
        while node.count_publishers(f"{ns}/armdyn/base_wrench") < 1 or \
                node.count_subscribers(f"{ns}/joint_states") < 2:
            assert time.monotonic() < deadline, "armdyn_node did not come up"
            rclpy.spin_once(node, executor=None, timeout_sec=0.05) if False else \
                _spin(ctx, node, 0.05)
        procs.append(start_executable("armdyn_sim", UR5E_YAML, ns, "publish_rate:=200.0", "command_timeout:=0.0",
                            f"initial_positions:={Q0}"))
        states = recorded[f"{ns}/joint_states"]
        start = None
        amplitude = np.array([12.0, 12.0, 9.0, 3.5, 3.5, 3.5])   # above each breakaway friction
        damping = np.array([6.0, 6.0, 4.0, 0.5, 0.5, 0.2])
        seen = 0
        deadline = time.monotonic() + 120
        while len(states) < 700 or len(recorded[f"{ns}/armdyn/base_wrench"]) < 650:
            assert time.monotonic() < deadline, f"only {len(states)} joint states"
            _spin(ctx, node, 0.01)
            if len(states) > seen:   # gravity compensation + damped oscillation, from the last state
                seen = len(states)
                msg = deserialize_message(states[-1][1], JointState)
                t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
                start = t if start is None else start
                q, v = np.array(msg.position), np.array(msg.velocity)
                effort = dyn.gravity_torques(q) + amplitude * np.sin(2 * np.pi * 0.7 * (t - start)) \
                    - damping * v
                command.publish(Float64MultiArray(data=effort.tolist()))
    finally:
        for proc in reversed(procs):
            stop_executable(proc)
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    if os.environ.get("ARMDYN_KEEP_SIM_RUN"):   # for debugging a mismatch offline
        import pickle
        with open(os.environ["ARMDYN_KEEP_SIM_RUN"], "wb") as handle:
            pickle.dump((ns, recorded), handle)
    return ns, recorded


def _spin(ctx, node, timeout: float) -> None:
    from rclpy.executors import SingleThreadedExecutor
    executor = getattr(_spin, "executor", None)
    if executor is None or executor.context is not ctx:
        executor = _spin.executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
    executor.spin_once(timeout_sec=timeout)


def _bag(tmp_path, storage, ns, recorded, name="sim", states=None):
    topics = {topic: (WRENCH if topic.endswith("base_wrench") else JS, msgs)
              for topic, msgs in recorded.items()}
    if states is not None:
        topics[f"{ns}/joint_states"] = (JS, states)
    topics["/robot_description"] = (STRING, [(recorded[f"{ns}/joint_states"][0][0] - 1,
                                              string_bytes((CONFIG / "ur5e.urdf").read_text()))])
    return write_bag(tmp_path / f"{name}_{storage}", storage, topics)


def _by_stamp(messages) -> dict:
    return {(m.header.stamp.sec, m.header.stamp.nanosec): m for _, m in messages}


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_offline_values_equal_the_node_live(sim_run, tmp_path, storage):
    ns, recorded = sim_run
    types = {"joint_torques": JointState, "gravity_torques": JointState, "base_wrench": WrenchStamped}
    # the node's messages as it sent them (rclpy's CDR, which rosbags' strict size check refuses)
    live = {name: {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in (
        deserialize_message(raw, types[name]) for _, raw in recorded[f"{ns}/armdyn/{name}"])}
        for name in types}
    raw_inputs = recorded[f"{ns}/joint_states"]
    inputs = [deserialize_message(raw, JointState) for _, raw in raw_inputs]
    stamps = [(m.header.stamp.sec, m.header.stamp.nanosec) for m in inputs]
    # The recording starts where the node started (its first answered input restarts its q̈
    # filter as the analysis does); the recorder may have joined the sim's stream earlier.
    answered = live["joint_torques"]
    first = next(i for i, s in enumerate(stamps) if s in answered)
    stamps = stamps[first:]
    # If the node joined before the recorder, its filter remembers messages not recorded: the
    # difference decays below 1e-12 within 0.3 s, except for a joint that has not moved since
    # (its q̈ is then that decayed difference alone, and its friction at rest ±breakaway·sign(q̈)),
    # so the comparison then starts once 0.3 s have passed and every joint has moved.
    settled = 0
    if any(s < stamps[0] for s in answered):
        moved = np.zeros(6, dtype=bool)
        t0 = stamps[0][0] + 1e-9 * stamps[0][1]
        for k, m in enumerate(inputs[first:]):
            moved |= np.array(m.velocity) != 0.0
            if moved.all() and m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec - t0 >= 0.3:
                settled = k
                break
        else:
            settled = len(stamps)
    bag = _bag(tmp_path, storage, ns, recorded, states=raw_inputs[first:])
    out_bag = tmp_path / "dyn.mcap"
    code, _, err = run_cli(bag, "--params-file", UR5E_YAML, "--output-bag", out_bag,
                           "--json", tmp_path / "s.json", "--no-progress")
    assert code == 0, err
    mine = {name: _by_stamp(read_topic(out_bag, f"{ns}/armdyn/{name}", kind))
            for name, kind in (("joint_torques", JS), ("gravity_torques", JS), ("base_wrench", WRENCH))}
    assert list(mine["joint_torques"]) == stamps            # one output per recorded input
    # Compared: every input up to the first one that only one of the node and this recorder
    # received (under load a reliable keep-last writer may drop a sample for one reader): from
    # there on their q̈ histories differ (a joint at rest then shows ± its breakaway friction).
    last = max(answered)   # the recording stopped before later outputs arrived
    recorded_set = set(stamps)
    node_only = [s for s in answered if s not in recorded_set and s > stamps[0]]
    stop = min([s for s in stamps if s not in answered and s < last] + node_only + [last])
    compared = [s for s in stamps[settled:] if s <= stop and s in answered]
    assert len(compared) > 200, f"only {len(compared)} messages before the streams diverged"
    def close(a, b):
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * max(1.0, float(np.abs(b).max())))
    for s in compared:
        close(mine["joint_torques"][s].effort, live["joint_torques"][s].effort)
        close(mine["joint_torques"][s].position, live["joint_torques"][s].position)
        close(mine["gravity_torques"][s].effort, live["gravity_torques"][s].effort)
        w_mine, w_live = mine["base_wrench"][s].wrench, live["base_wrench"][s].wrench
        close([w_mine.force.x, w_mine.force.y, w_mine.force.z, w_mine.torque.x, w_mine.torque.y,
               w_mine.torque.z], [w_live.force.x, w_live.force.y, w_live.force.z, w_live.torque.x,
                                  w_live.torque.y, w_live.torque.z])
        assert mine["base_wrench"][s].header.frame_id == live["base_wrench"][s].header.frame_id
    doc = read_json(tmp_path / "s.json")
    assert doc["messages"] == len(stamps)
    peak = max(live["joint_torques"].items(), key=lambda kv: abs(kv[1].effort[1]))
    # where the node's largest |τ| lies in the compared part, the summary's peak is that message
    if peak[0] in compared:
        entry = doc["peak_effort"]["shoulder_lift_joint"]
        assert entry["stamp"] == pytest.approx(peak[0][0] + 1e-9 * peak[0][1], abs=1e-9)
        assert entry["value"] == pytest.approx(peak[1].effort[1], rel=1e-12)


def test_a_push_in_the_efforts_is_found_by_residual_and_observer(sim_run, tmp_path):
    ns, recorded = sim_run
    from armdyn_ros.recordings.joint_states import typestore
    ts = typestore()
    states = []
    raw_states = recorded[f"{ns}/joint_states"]
    first = deserialize_message(raw_states[0][1], JointState).header.stamp
    t_first = first.sec + 1e-9 * first.nanosec
    t1, t2 = t_first + 1.5, t_first + 2.0
    for log_ns, raw in raw_states:
        msg = ts.deserialize_cdr(raw, JS)
        t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        if t1 <= t <= t2:
            msg.effort = msg.effort.copy()
            msg.effort[PUSH_JOINT] += PUSH
        states.append((log_ns, bytes(ts.serialize_cdr(msg, JS))))
    bag = _bag(tmp_path, "mcap", ns, recorded, "push", states)
    code, _, err = run_cli(bag, "--params-file", UR5E_YAML, "--residual-threshold", "10",
                           "--json", tmp_path / "s.json", "--output", tmp_path / "out",
                           "--no-plots", "--no-progress")
    assert code == 0, err
    doc = read_json(tmp_path / "s.json")
    dt = 0.005   # one message at 200 Hz
    for key, sign, lag in (("residual_intervals", 1.0, 2 * dt), ("external_torque_intervals", -1.0, 0.06)):
        # the first 0.5 s hold the start: the arm falls until the first commands arrive
        events = [e for e in doc[key] if e["messages"] > 3 and e["end"] > t_first + 0.5]
        assert [e["joint"] for e in events] == ["shoulder_lift_joint"], (key, doc[key])
        event = events[0]
        assert t1 - dt <= event["start"] <= t1 + lag, (key, event, t1)
        assert t2 - lag <= event["end"] <= t2 + lag, (key, event, t2)
        value = event["residual" if key == "residual_intervals" else "external_torque"]
        assert sign * value > 10.0
    # the size of the push: the mean over the interval against the 0.3 s around it
    table = read_table(tmp_path / "out" / "push_mcap.csv")
    t = table["stamp"]
    inside = (t > t1 + 0.1) & (t < t2)
    around = ((t > t1 - 0.3) & (t < t1)) | ((t > t2 + 0.1) & (t < t2 + 0.4))
    for column, sign in (("residual", 1.0), ("external", -1.0)):
        values = table[f"shoulder_lift_joint.{column}"]
        step = sign * (values[inside].mean() - values[around].mean())
        assert step == pytest.approx(PUSH, abs=3.0), column
