"""Latency through the gravity feed-forward recipe: joint_states -> armdyn_node -> relay -> command.

Run: ``.venv/bin/python benchmarks/bench_relay.py [--seconds 10] [--rate 500]``

Starts armdyn_sim (config/ur5e.yaml; its controller holds the start pose until the first
relayed command, then the commands are the efforts, as under an effort controller, with
``command_timeout`` 0: the last one held) and armdyn_node as executables in a private namespace, and runs
docs/examples/gravity_relay.py's ``GravityRelay`` in this process with its command remapped
onto the sim's ``~/effort_command`` (the recipe, closed loop: the sim is held by the relayed
G alone).  For every relayed message the relay records its age when the command goes out:
the relay's clock minus the joint_states stamp the node copied (two Python hops and two DDS
transfers).  Prints the median, 99th percentile and largest age, the messages relayed per
second, and how far the arm drifted from its start pose (gravity compensation only: it holds
itself up to the sim's friction and the latency).  Nothing here asserts; the machine is
shared, so the figures depend on its load (the median is the robust one).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--rate", type=float, default=500.0, help="sim publish rate, Hz")
    args = parser.parse_args()
    ns = f"/bench_relay_{uuid.uuid4().hex[:6]}"
    yaml_path = str(ROOT / "config" / "ur5e.yaml")
    common = ["--ros-args", "--params-file", yaml_path, "-r", f"__ns:={ns}"]
    # the sim holds its start pose (controller.mode hold) until the first relayed command,
    # then the commands are the efforts (the controller steps aside): G alone holds the arm
    procs = [subprocess.Popen([str(BIN / "armdyn_sim"), *common,
                               "-p", f"publish_rate:={args.rate}", "-p", "command_timeout:=0.0"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL),
             subprocess.Popen([str(BIN / "armdyn_node"), *common],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    spec = importlib.util.spec_from_file_location("gravity_relay",
                                                  ROOT / "docs" / "examples" / "gravity_relay.py")
    relay_module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(relay_module)
    rclpy.init(args=["bench", "--ros-args", "-r", f"__ns:={ns}",
                     "-r", "effort_controller/commands:=armdyn_sim/effort_command"])
    relay = relay_module.GravityRelay()
    states: list[JointState] = []
    probe = rclpy.create_node("probe", namespace=ns)
    probe.create_subscription(JointState, "joint_states", states.append, 100)
    executor = SingleThreadedExecutor()
    executor.add_node(relay)
    executor.add_node(probe)
    try:
        deadline = time.monotonic() + 60.0
        while (not relay.latencies() or not states) and time.monotonic() < deadline:   # all up
            executor.spin_once(timeout_sec=0.05)
        if not relay.latencies():
            print("no relayed message within 60 s", file=sys.stderr)
            return 1
        skip = len(relay.latencies())
        start_count = len(states)
        q_start = np.array(states[-1].position)
        t0 = time.monotonic()
        while time.monotonic() < t0 + args.seconds:
            executor.spin_once(timeout_sec=0.05)
        ages = np.array(relay.latencies()[skip:]) * 1e3
        drift = np.abs(np.array(states[-1].position) - q_start).max()
        print(f"relayed {ages.size} messages in {args.seconds:g} s ({ages.size / args.seconds:.0f}/s; "
              f"joint_states {(len(states) - start_count) / args.seconds:.0f}/s)")
        print(f"age at the command (joint_states stamp -> relay publish): median "
              f"{np.median(ages):.2f} ms, p99 {np.percentile(ages, 99):.2f} ms, "
              f"max {ages.max():.2f} ms")
        print(f"drift of the gravity-compensated arm over the run: {drift * 1e3:.3f} mrad")
        print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    finally:
        executor.shutdown()
        relay.destroy_node()
        probe.destroy_node()
        rclpy.try_shutdown()
        for proc in procs:
            proc.send_signal(signal.SIGINT)
        for proc in procs:
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
