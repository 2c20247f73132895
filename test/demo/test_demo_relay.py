"""docs/examples/gravity_relay.py's watchdog and latency record, and the recipe's controller YAML.

Real rclpy nodes in one private namespace: a publisher of stamped gravity torques (what
armdyn_node publishes: sensor_msgs/JointState, effort = G, header.stamp copied from the
joint_states it answers) feeds the relay; its commands are read back.  The relay must relay
each message, record its age from the stamp (positive, below the time the test has run),
go stale once the input stops for longer than ``watchdog_timeout`` and send nothing then,
and relay again when the input resumes.  docs/examples/effort_controllers.yaml names the
controller and the joints the recipe uses.
"""

from __future__ import annotations

import time
from pathlib import Path

import rclpy
import yaml
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from test_demo_recipes import load_relay

ROOT = Path(__file__).resolve().parents[2]
JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
          "wrist_2_joint", "wrist_3_joint"]


def test_relay_watchdog_and_latency(context, namespace):
    relay = load_relay().GravityRelay(namespace=namespace, context=context, parameter_overrides=[
        Parameter("watchdog_timeout", value=0.2)])
    probe = rclpy.create_node("probe", namespace=namespace, context=context)
    gravity = probe.create_publisher(JointState, "armdyn/gravity_torques", 10)
    commands: list[list[float]] = []
    probe.create_subscription(Float64MultiArray, "effort_controller/commands",
                              lambda m: commands.append(list(m.data)), 10)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(relay)
    executor.add_node(probe)
    started = time.monotonic()

    def spin_until(condition, timeout=20.0, feed=True):
        deadline = time.monotonic() + timeout
        while not condition() and time.monotonic() < deadline:
            if feed:
                msg = JointState(name=JOINTS, effort=[0.0, -34.9, -19.9, -1.8, 0.0, 0.0])
                msg.header.stamp = probe.get_clock().now().to_msg()
                gravity.publish(msg)
            executor.spin_once(timeout_sec=0.01)
        return condition()

    try:
        assert spin_until(lambda: len(commands) >= 20)
        assert commands[-1] == [0.0, -34.9, -19.9, -1.8, 0.0, 0.0]
        ages = relay.latencies()
        assert ages and all(0.0 <= a < time.monotonic() - started for a in ages)
        assert not relay.stale
        assert spin_until(lambda: relay.stale, feed=False)       # input stopped: stale
        count = len(commands)
        spin_until(lambda: False, timeout=0.3, feed=False)
        assert len(commands) == count                             # nothing relayed meanwhile
        assert spin_until(lambda: not relay.stale and len(commands) > count)   # resumed
    finally:
        executor.shutdown()
        relay.destroy_node()
        probe.destroy_node()


def test_controller_yaml_names_the_relay_topic_and_the_ur5e_joints():
    doc = yaml.safe_load((ROOT / "docs" / "examples" / "effort_controllers.yaml").read_text())
    manager = doc["controller_manager"]["ros__parameters"]
    assert manager["effort_controller"]["type"] == "effort_controllers/JointGroupEffortController"
    assert manager["joint_state_broadcaster"]["type"] == "joint_state_broadcaster/JointStateBroadcaster"
    assert doc["effort_controller"]["ros__parameters"]["joints"] == JOINTS
    with open(ROOT / "config" / "ur5e.urdf", encoding="utf-8") as handle:
        urdf = handle.read()
    assert all(f'joint name="{j}"' in urdf for j in JOINTS)
