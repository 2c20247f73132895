"""Counts, per robot, the joint_states published and the ~/joint_torques received (JSON over stdio).

Run by benchmarks/bench_robots_per_machine.py on the robots' host.  For each
robot namespace it subscribes, raw (no deserialisation), to
``<ns>/joint_states`` (reliable, as armdyn_sim publishes it: every message
published) and ``<ns>/armdyn/joint_torques`` (reliable), keeping each
message's header stamp and receipt time (time.monotonic()).  It spins an
EventsExecutor (the cheapest rclpy executor here) in 50 ms slices and reads
commands from stdin between them:

* ``{"cmd": "add", "ns": "/robot1"}`` → ``{"added": ns}``;
* ``{"cmd": "window", "since": T0, "until": T1}`` → per robot: the joint_states
  stamps received in [T0, T1], the share of them that came back as
  ~/joint_torques, and the latency (output receipt − input receipt, ms:
  median, 99th percentile, max) of those that did;
* ``{"cmd": "quit"}``.
"""

from __future__ import annotations

import queue
import sys
import time
from pathlib import Path

import numpy as np
import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from sensor_msgs.msg import JointState

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "test" / "multihost"))
from mh_stdio import emit, stamp_of, stdin_commands  # noqa: E402


def recorder(log: dict):
    clock = time.monotonic

    def callback(raw: bytes) -> None:
        log[stamp_of(raw)] = clock()
    return callback


def window(inputs: dict, outputs: dict, since: float, until: float) -> dict:
    stamps = [s for s, t in inputs.items() if since <= t <= until]
    back = [outputs[s] - inputs[s] for s in stamps if s in outputs]
    lat = np.array(back) * 1e3
    return {"published": len(stamps), "delivered": len(back),
            "share": len(back) / max(len(stamps), 1),
            "rate_hz": len(stamps) / max(until - since, 1e-9),
            "latency_ms": {"median": float(np.median(lat)), "p99": float(np.percentile(lat, 99)),
                           "max": float(lat.max())} if lat.size else None}


def main() -> int:
    rclpy.init()
    node = rclpy.create_node("robot_counter", start_parameter_services=False)
    executor = EventsExecutor()
    executor.add_node(node)
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    robots: dict[str, tuple[dict, dict]] = {}
    commands = stdin_commands()
    emit({"event": "ready"})
    try:
        while True:
            executor.spin_until_future_complete(Future(), timeout_sec=0.05)
            try:
                cmd = commands.get_nowait()
            except queue.Empty:
                continue
            if cmd["cmd"] == "quit":
                break
            if cmd["cmd"] == "add":
                ns = cmd["ns"].rstrip("/")
                inputs, outputs = {}, {}
                robots[ns] = (inputs, outputs)
                node.create_subscription(JointState, f"{ns}/joint_states", recorder(inputs), qos, raw=True)
                node.create_subscription(JointState, f"{ns}/armdyn/joint_torques", recorder(outputs),
                                         qos, raw=True)
                emit({"id": cmd.get("id"), "added": ns})
            elif cmd["cmd"] == "window":
                emit({"id": cmd.get("id"), "robots": {
                    ns: window(i, o, cmd["since"], cmd["until"]) for ns, (i, o) in robots.items()}})
    except KeyboardInterrupt:
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
