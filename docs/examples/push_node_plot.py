#!/usr/bin/env python3
"""Figure docs/images/estimation_push_node.png: a push through armdyn_sim against what
armdyn_node estimates over DDS.

Runs the real executables (``armdyn_sim`` and ``armdyn_node`` next to this interpreter,
``--params-file config/ur5e.yaml``, one private namespace, dry friction off in both so that
static friction carries none of the push) and, in this process, the demo's computed-torque
controller answering every joint_states of the sim with an effort command that holds the
start pose (gravity compensated).  From ``ON`` to ``OFF`` s a wrench ``PUSH`` (N, at tool0
in its axes, BY the environment ON the robot) goes to the sim's ``~/external_wrench``; the
node (``estimation.enabled``, K = 50 1/s) sees only joint_states (positions, velocities,
the sim's motor efforts).  Plotted: the push, the node's ``~/estimated_wrench`` force and
its ``~/collision`` state, against the sim's stamps.

Run: ``.venv/bin/python docs/examples/push_node_plot.py [--output PATH]`` (about 10 s; uses
its own ROS_DOMAIN_ID unless one is set).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import uuid
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import yaml  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import rclpy  # noqa: E402
from armdyn_interfaces.msg import CollisionState  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from armdyn_ros.core import Dynamics, RobotModel  # noqa: E402
from armdyn_ros.core.settings import settings_from_parameters  # noqa: E402
from armdyn_ros.demo.demo import Child, ComputedTorque, executable  # noqa: E402

POSE = [0.3, -1.2, 1.4, -1.8, -1.4, 0.2]
PUSH = (25.0, -15.0, 30.0)       # N at tool0, tool0 axes
ON, OFF, END = 0.5, 1.5, 2.5     # s after the first held second
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def stamp(msg) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", default=str(ROOT / "docs" / "images" / "estimation_push_node.png"))
    args = parser.parse_args(argv)
    os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    yaml_path = ROOT / "config" / "ur5e.yaml"
    values = yaml.safe_load(yaml_path.read_text())["/**"]["ros__parameters"]
    robot = RobotModel((ROOT / "config" / values["urdf_path"]).read_text(), tip_frame="tool0")
    values["friction"] = {j: {**f, "coulomb": 0.0, "static": 0.0}
                          for j, f in values["friction"].items()}
    settings = settings_from_parameters(values, robot)
    controller = ComputedTorque(Dynamics(robot, gravity=settings.gravity,
                                         friction=settings.friction))
    dry = [f"friction.{j}.{k}:=0.0" for j in robot.joint_names for k in ("coulomb", "static")]
    ns = f"/push_{uuid.uuid4().hex[:8]}"
    logs = Path(tempfile.mkdtemp(prefix="push_node_"))
    common = ["--params-file", str(yaml_path), "-r", f"__ns:={ns}"]
    children = [
        Child("sim", [executable("armdyn_sim"), "--ros-args", *common, "-r", "__node:=sim",
                      "-p", f"initial_positions:={POSE}", *sum((["-p", d] for d in dry), [])],
              logs / "sim.log", ROOT),
        Child("node", [executable("armdyn_node"), "--ros-args", *common, "-p",
                       "estimation.enabled:=true", *sum((["-p", d] for d in dry), [])],
              logs / "node.log", ROOT)]
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("push_plot", namespace=ns, context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    command = node.create_publisher(Float64MultiArray, f"{ns}/sim/effort_command", 10)
    push = node.create_publisher(WrenchStamped, f"{ns}/sim/external_wrench", RELIABLE)
    states, wrenches, collisions = [], [], []
    target = np.array(POSE)

    def on_state(msg):
        states.append(msg)
        q, qd = np.asarray(msg.position), np.asarray(msg.velocity)
        zero = np.zeros_like(q)
        command.publish(Float64MultiArray(data=controller(q, qd, target, zero, zero).tolist()))
    node.create_subscription(JointState, f"{ns}/joint_states", on_state, RELIABLE)
    node.create_subscription(WrenchStamped, f"{ns}/armdyn/estimated_wrench", wrenches.append,
                             RELIABLE)
    node.create_subscription(CollisionState, f"{ns}/armdyn/collision", collisions.append,
                             QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                                        durability=DurabilityPolicy.TRANSIENT_LOCAL))

    def spin_until(condition, timeout=60.0):
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline or not all(c.alive() for c in children):
                raise RuntimeError("no outputs; logs in " + str(logs))
            executor.spin_once(timeout_sec=0.02)

    def send(force):
        msg = WrenchStamped()
        msg.header.frame_id = "tool0"
        msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = (float(v) for v in force)
        push.publish(msg)
    try:
        spin_until(lambda: len(states) > 50 and len(wrenches) > 50)
        t0 = stamp(states[-1]) + 1.0
        spin_until(lambda: stamp(states[-1]) >= t0 + ON)
        on = node.get_clock().now().nanoseconds * 1e-9 - t0
        send(PUSH)
        spin_until(lambda: stamp(states[-1]) >= t0 + OFF)
        off = node.get_clock().now().nanoseconds * 1e-9 - t0
        send((0.0, 0.0, 0.0))
        spin_until(lambda: stamp(states[-1]) >= t0 + END)
    finally:
        for child in children:
            child.stop()
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)

    t = np.array([stamp(m) for m in wrenches]) - t0
    keep = (t >= 0.0) & (t <= END)
    force = np.array([[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z] for m in wrenches])
    fig, ax = plt.subplots(figsize=(8.0, 3.6))
    colors = ("tab:red", "tab:green", "tab:blue")
    for i, (axis, color) in enumerate(zip("xyz", colors)):
        applied = np.where((t >= on) & (t < off), PUSH[i], 0.0)
        ax.plot(t[keep], applied[keep], color=color, lw=1.0, ls="--",
                label=f"push f{axis} (sim ~/external_wrench)")
        ax.plot(t[keep], force[keep, i], color=color, lw=1.6,
                label=f"node ~/estimated_wrench f{axis}")
    changes = sorted((stamp(c) - t0, c.detected) for c in collisions)
    start = None
    for when, detected in changes:
        if detected and start is None:
            start = when
        elif not detected and start is not None:
            ax.axvspan(start, when, color="0.85", zorder=0)
            start = None
    ax.axvspan(0, 0, color="0.85", label="~/collision detected")
    ax.set_xlim(0.0, END)
    ax.set_xlabel("time (s, sim stamps)")
    ax.set_ylabel("force at tool0 (N, tool0 axes)")
    ax.set_title("UR5e in armdyn_sim pushed at tool0; armdyn_node's estimate over DDS (K = 50 1/s)")
    ax.legend(fontsize=7, ncol=2, loc="center right")
    fig.tight_layout()
    fig.savefig(args.output, dpi=110)
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
