#!/usr/bin/env python3
"""Gravity-compensation feed-forward: armdyn_node's ~/gravity_torques → a ros2_control effort controller.

Subscribes ``armdyn/gravity_torques`` (sensor_msgs/JointState from armdyn_node:
``effort`` = G(q) in N·m (N for prismatic joints), payload included) and, for
every message, publishes ``effort_controller/commands``
(std_msgs/Float64MultiArray, what ros2_controllers' JointGroupEffortController
takes) with the efforts in the controller's joint order, times ``scale``.

Both names are relative, so ``-r __ns:=/left`` moves them with the robot;
remap them for other names: ``-r effort_controller/commands:=armdyn_sim/effort_command``
feeds armdyn's simulated arm instead of a ros2_control controller (docs/recipes.md),
``-r armdyn/gravity_torques:=/arm/armdyn/gravity_torques`` reads another node.

Parameters:
  joints            (string[], default: the order armdyn publishes) the controller's
                    ``joints`` list; a joint missing from armdyn's message is an error, logged once
  scale             (double, default 1.0) factor on G, e.g. 0.9 while trying it out
  watchdog_timeout  (double, s, default 0.1) the watchdog: when no gravity torques have come
                    for this long (armdyn_node stopped, joint_states stopped, the network),
                    it logs an error once and publishes nothing until they resume (logged too)

Latency: every message's age when its command goes out (the relay's clock minus the
``header.stamp`` armdyn_node copies from the joint_states it answers: the two hops
joint_states -> armdyn_node -> this relay) is kept; every 5 s the relay logs the median and
the largest, and ``latencies()`` returns them (s).

Run (no sourcing needed in the project venv):
  .venv/bin/python docs/examples/gravity_relay.py --ros-args \\
      -p joints:="[shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]"

A JointGroupEffortController keeps applying its last command: if this relay
or armdyn_node stops, the last G stays commanded (the watchdog cannot help when
the relay itself is gone): stop the controller or engage the brakes before
stopping them, or rely on the driver's own watchdog where it has one.
"""

from __future__ import annotations

import collections
import signal
import statistics

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray


class GravityRelay(Node):
    """JointState efforts (any joint order) → Float64MultiArray in ``joints`` order, × ``scale``."""

    def __init__(self, **kwargs):
        super().__init__("gravity_relay", **kwargs)
        self.declare_parameter("joints", Parameter.Type.STRING_ARRAY)
        self.declare_parameter("scale", 1.0)
        self.declare_parameter("watchdog_timeout", 0.1)
        self._order: list[int] | None = None
        self._names: tuple = ()
        self._warned = False
        self._ages = collections.deque(maxlen=5000)
        self._last_input: float | None = None     # relay clock (s) of the last message
        self.stale = False
        self.pub = self.create_publisher(Float64MultiArray, "effort_controller/commands", 10)
        self.create_subscription(JointState, "armdyn/gravity_torques", self._on_gravity, 10)
        self.create_timer(0.02, self._watchdog)
        self.create_timer(5.0, self._report)

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def latencies(self) -> list[float]:
        """Ages (s) of the recent inputs when their commands went out (joint_states stamp → command)."""
        return list(self._ages)

    def _watchdog(self) -> None:
        if self._last_input is None:
            return
        silent = self._now() - self._last_input
        if not self.stale and silent > float(self.get_parameter("watchdog_timeout").value):
            self.stale = True
            self.get_logger().error(f"no gravity torques for {silent:.3f} s: no commands sent "
                                    "until they resume (the controller keeps its last command)")

    def _report(self) -> None:
        if self._ages:
            ages = sorted(self._ages)
            self.get_logger().info(f"latency joint_states stamp -> command: median "
                                   f"{1e3 * statistics.median(ages):.2f} ms, max "
                                   f"{1e3 * ages[-1]:.2f} ms over {len(ages)} messages")

    def _joints(self) -> list[str] | None:
        try:
            joints = self.get_parameter("joints").value
        except rclpy.exceptions.ParameterUninitializedException:
            return None
        return list(joints) if joints else None

    def _on_gravity(self, msg: JointState) -> None:
        self._last_input = self._now()
        if self.stale:
            self.stale = False
            self.get_logger().info("gravity torques resumed: relaying again")
        if tuple(msg.name) != self._names:       # index the controller's joints once per name list
            joints = self._joints() or list(msg.name)
            missing = [j for j in joints if j not in msg.name]
            if missing:
                if not self._warned:
                    self.get_logger().error(f"joints {missing} are not in armdyn's message "
                                            f"({list(msg.name)}); nothing is published")
                    self._warned = True
                return
            self._order = [list(msg.name).index(j) for j in joints]
            self._names = tuple(msg.name)
        scale = float(self.get_parameter("scale").value)
        self.pub.publish(Float64MultiArray(data=[scale * msg.effort[i] for i in self._order]))
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        self._ages.append(self._now() - stamp)


def main(args=None) -> None:
    # Ctrl-C and SIGTERM set a flag that the spin_once loop sees within 0.1 s: rclpy's own
    # handler may shut the context down while spin() builds a wait set (an RCLError), and a
    # KeyboardInterrupt raised inside rclpy's C++ (taking a message) comes out as a RuntimeError
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.append(True))
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = GravityRelay()
    try:
        while not stop:
            rclpy.spin_once(node, timeout_sec=0.1)
    except ExternalShutdownException:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
