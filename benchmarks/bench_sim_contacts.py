"""What ``~/contacts`` adds to each armdyn_sim tick: build + publish, against joint_states.

The Panda (config/panda.urdf + YAML, stick_slip at 1 ms) in a ``Stepper``
as armdyn_sim holds it; per tick the sim fills and publishes one JointState
and one ContactArray from ``Stepper.contacts``.  Timed per call, medians of
``--blocks`` blocks of ``--calls`` calls, in one process on a real rclpy
publisher (no subscriber):

* joint_states: ``JointStateWriter.fill`` + publish (the reference);
* contacts without surfaces: ``Stepper.contacts`` + ``ContactArrayWriter.fill`` + publish;
* contacts with one table under the flange (one pair; ``Stepper.contacts``
  computes the frame's position and gap now).

Nothing here asserts: it prints a table with each row's ratio to the
joint_states row of the same run.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import rclpy
from armdyn_interfaces.msg import ContactArray
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from armdyn_ros.core.simulation.contact import ContactSurface
from armdyn_ros.core.simulation.simulator import Stepper
from armdyn_ros.demo.plots import load_bundled
from armdyn_ros.wire.contacts import ContactArrayWriter
from armdyn_ros.wire.messages import JointStateWriter

READY = np.array([0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398])
CONFIG = Path(__file__).resolve().parents[1] / "config"


def timed(call, calls: int) -> float:
    start = time.perf_counter()
    for _ in range(calls):
        call()
    return (time.perf_counter() - start) / calls * 1e6


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--blocks", type=int, default=5)
    parser.add_argument("--calls", type=int, default=5000)
    args = parser.parse_args(argv)
    bundled = load_bundled("panda", CONFIG)
    tip, _ = bundled.dynamics.frame_pose(READY)
    table = ContactSurface("table", tuple(tip - [0, 0, 1e-3]), (0.0, 0.0, 1.0), 0.5)
    free = Stepper(bundled.dynamics, "stick_slip", 1e-3)
    touching = Stepper(load_bundled("panda", CONFIG).dynamics, "stick_slip", 1e-3,
                       contact_surfaces=(table,), contact_frames=("panda_link8",))
    for stepper in (free, touching):
        stepper.reset(READY)
        stepper.advance(bundled.dynamics.gravity_torques(READY), 5)
    rclpy.init()
    node = rclpy.create_node("bench_sim_contacts")
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    pub_js = node.create_publisher(JointState, "bench_joint_states", qos)
    pub_c = node.create_publisher(ContactArray, "bench_contacts", qos)
    js, cw = JointStateWriter(bundled.robot, ""), ContactArrayWriter(bundled.robot.base_frame)
    stamp = node.get_clock().now().to_msg()
    q, z = free.positions, np.zeros(7)
    rows = {
        "joint_states fill + publish": lambda: pub_js.publish(js.fill(stamp, q, z, z)),
        "~/contacts, no surfaces": lambda: pub_c.publish(cw.fill(stamp, free.contacts)),
        "~/contacts, one pair (table)": lambda: pub_c.publish(cw.fill(stamp, touching.contacts)),
    }
    results = {name: [] for name in rows}
    for _ in range(args.blocks):
        for name, call in rows.items():
            results[name].append(timed(call, args.calls))
    base = float(np.median(results["joint_states fill + publish"]))
    print(f"armdyn_sim per-tick publishing, Panda, {args.blocks} blocks x {args.calls} calls")
    print(f"{'row':<32}{'median us':>10}{'best us':>10}{'x joint_states':>16}")
    for name, values in results.items():
        med = float(np.median(values))
        print(f"{name:<32}{med:>10.2f}{min(values):>10.2f}{med / base:>16.2f}")
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
