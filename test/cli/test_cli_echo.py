"""``armdyn echo``: types from the ROS graph, QoS matched to the publishers, YAML out."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
import yaml
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from armdyn_ros.cli import commands as cli
from node_helpers import joint_state
from test_core_planar import gravity

ARMDYN = os.path.join(os.path.dirname(sys.executable), "armdyn")


def documents(text: str) -> list[dict]:
    return [yaml.safe_load(part) for part in text.split("---\n") if part.strip()]


def echo_in_background(*args) -> subprocess.Popen:
    return subprocess.Popen([ARMDYN, "echo", *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def finish(harness, proc: subprocess.Popen) -> tuple[int, str, str]:
    """Spin the harness (node under test, publishers' timers) until ``proc`` exits."""
    try:
        assert harness.spin_until(lambda: proc.poll() is not None, 60.0), "armdyn echo did not finish"
    finally:
        if proc.poll() is None:
            proc.kill()
    out, err = proc.communicate(timeout=10)
    return proc.returncode, out, err


def test_echo_the_gravity_torques_of_a_running_node(harness):
    """End to end: joint_states in, armdyn_node's ~/gravity_torques out, printed by armdyn echo."""
    dut = harness.start("two_link_planar")
    q = np.array([0.4, -1.1])
    pub = harness.publisher(JointState, "joint_states")
    harness.node.create_timer(0.05, lambda: pub.publish(joint_state(["joint1", "joint2"], q)))
    proc = echo_in_background(f"{dut.get_fully_qualified_name()}/gravity_torques", "--count", 2,
                              "--timeout", 30)
    code, out, err = finish(harness, proc)
    assert code == 0, err
    docs = documents(out)
    assert len(docs) == 2
    for doc in docs:
        assert doc["name"] == ["joint1", "joint2"] and set(doc["header"]) == {"stamp", "frame_id"}
        np.testing.assert_allclose(doc["effort"], gravity(q), rtol=1e-9)
        np.testing.assert_allclose(doc["position"], q, rtol=0, atol=0)


def test_echo_best_effort_publisher_with_explicit_type(harness, namespace):
    """A best-effort publisher (sensor-data QoS) is only heard by a best-effort subscription."""
    topic = f"{namespace}/sensor_states"
    pub = harness.node.create_publisher(JointState, topic, QoSProfile(
        depth=5, reliability=ReliabilityPolicy.BEST_EFFORT))
    harness.node.create_timer(0.05, lambda: pub.publish(joint_state(["a"], [1.25], [0.5])))
    proc = echo_in_background(topic, "--type", "sensor_msgs/msg/JointState", "--count", 1,
                              "--timeout", 30)
    code, out, err = finish(harness, proc)
    assert code == 0, err
    (doc,) = documents(out)
    assert doc["name"] == ["a"] and doc["position"] == [1.25] and doc["velocity"] == [0.5]


def test_echo_latched_message_in_process(harness, namespace, capsys):
    """Published once before echo starts: only a transient-local subscription receives it."""
    topic = f"{namespace}/description"
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pub = harness.node.create_publisher(String, topic, latched)
    pub.publish(String(data="<robot name='x'/>"))
    code = cli.main(["echo", topic, "--count", "1", "--timeout", "20"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert documents(out) == [{"data": "<robot name='x'/>"}]


def test_echo_errors(namespace, capsys):
    code = cli.main(["echo", f"{namespace}/nothing_here", "--timeout", "0.5"])
    assert code == 3 and "not in the ROS graph" in capsys.readouterr().err
    code = cli.main(["echo", f"{namespace}/x", "--type", "no_such_pkg/msg/Thing", "--timeout", "0.5"])
    assert code == 2 and "not importable" in capsys.readouterr().err


@pytest.mark.parametrize("count", [3])
def test_echo_count_stops_exactly(harness, namespace, capsys, count):
    topic = f"{namespace}/strings"
    pub = harness.node.create_publisher(String, topic, 10)
    sent = iter(range(10_000))
    harness.node.create_timer(0.02, lambda: pub.publish(String(data=str(next(sent)))))
    proc = echo_in_background(topic, "--count", count, "--timeout", 30)
    code, out, err = finish(harness, proc)
    docs = documents(out)
    assert code == 0, err
    assert len(docs) == count
    values = [int(d["data"]) for d in docs]
    assert values == list(range(values[0], values[0] + count))  # consecutive, none lost or repeated
