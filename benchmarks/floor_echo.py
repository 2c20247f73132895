"""The bare ROS 2 floor: an rclpy node that does nothing but republish (the benches' baseline).

Run: ``.venv/bin/python benchmarks/floor_echo.py [--executor events|single|multi]
[--spin once|future] [--outputs 1|3] [--service] --ros-args -r __ns:=/<unique>``

Node ``floor`` (in the namespace given by ``-r __ns:=``):

* subscribes ``joint_states`` (sensor_msgs/JointState) with armdyn_node's QoS
  (best effort, keep last ``JOINT_STATES_DEPTH``) and republishes every
  message unchanged — the same Python object, no copy, no computation — on
  ``~/echo`` with armdyn_node's output QoS (reliable, depth 10);
* with ``--outputs 3``: also on ``~/echo_gravity`` and, as a prepared
  geometry_msgs/WrenchStamped carrying the input's stamp, on
  ``~/echo_wrench`` — the three messages armdyn_node must publish for every
  input (~/joint_torques, ~/gravity_torques, ~/base_wrench), with nothing
  computed;
* with ``--service``: an echo ``~/inverse_dynamics`` of armdyn's srv type
  that answers a same-sized response without computing: the request's
  trajectory with each point's ``effort`` set to its ``positions`` (what
  armdyn's response carries, less the dynamics), ``peak_effort`` of the
  request's width, ``success`` true.

So what it costs per message is what rclpy and the RMW cost for a message
that armdyn_node must take in and give out: message (de)serialisation in
Python, the executor's dispatch and the DDS transport.

Executors: ``events`` = ``rclpy.experimental.EventsExecutor`` (armdyn_node's
choice), ``single`` = ``SingleThreadedExecutor``, ``multi`` =
``MultiThreadedExecutor`` (2 threads).  Spin loops: ``once`` =
``executor.spin_once(timeout_sec=0.1)`` in a loop, ``future`` =
``executor.spin_until_future_complete`` on a future that never completes,
with a 0.1 s timeout, in a loop (armdyn_node's ``spin_live``).

SIGINT and SIGTERM stop it with exit code 0 (the EventsExecutor ignores
SIGTERM, so a handler sets a stop flag the loop checks every 0.1 s).
``run_node`` is also used by bench_node.py to host armdyn's node on another
executor.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from armdyn_ros.node.node import JOINT_STATES_DEPTH, OUTPUT_DEPTH  # noqa: E402

EXECUTORS = ("events", "single", "multi")
SPINS = ("once", "future")
PERIOD = 0.1   # s: longest wait of one spin call (how fast a stop request is seen)


def make_executor(kind: str, context=None):
    """The executor named ``kind`` (one of ``EXECUTORS``)."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    if kind == "single":
        return SingleThreadedExecutor(context=context)
    if kind == "multi":
        return MultiThreadedExecutor(num_threads=2, context=context)
    raise ValueError(f"executor: expected one of {EXECUTORS}, got {kind!r}")


def spin_loop(executor, context, should_stop, spin: str = "once") -> None:
    """Spin ``executor`` until shutdown or ``should_stop()`` with the ``spin`` loop kind."""
    if spin == "once":
        while context.ok() and not should_stop():
            executor.spin_once(timeout_sec=PERIOD)
    elif spin == "future":   # a fresh future per call: rclpy's Executor adds a callback to it
        while context.ok() and not should_stop():
            executor.spin_until_future_complete(Future(), timeout_sec=PERIOD)
    else:
        raise ValueError(f"spin: expected one of {SPINS}, got {spin!r}")


class FloorEcho(Node):
    """Republishes ``joint_states`` on ``~/echo`` unchanged (and an optional echo service)."""

    def __init__(self, outputs: int = 1, service: bool = False, **kwargs):
        super().__init__("floor", **kwargs)
        self._pub = self.create_publisher(JointState, "~/echo", OUTPUT_DEPTH)
        if outputs == 1:
            callback = self._pub.publish   # nothing of ours between take and publish
        elif outputs == 3:
            self._pub_gravity = self.create_publisher(JointState, "~/echo_gravity", OUTPUT_DEPTH)
            self._pub_wrench = self.create_publisher(WrenchStamped, "~/echo_wrench", OUTPUT_DEPTH)
            self._wrench = WrenchStamped()
            callback = self._echo3
        else:
            raise ValueError(f"outputs: expected 1 or 3, got {outputs}")
        self.create_subscription(
            JointState, "joint_states", callback,
            QoSProfile(depth=JOINT_STATES_DEPTH, history=HistoryPolicy.KEEP_LAST,
                       reliability=ReliabilityPolicy.BEST_EFFORT))
        if service:
            from armdyn_interfaces.srv import InverseDynamics
            self.create_service(InverseDynamics, "~/inverse_dynamics", self._echo_service)

    def _echo3(self, msg: JointState) -> None:
        self._pub.publish(msg)
        self._pub_gravity.publish(msg)
        wrench = self._wrench
        wrench.header.stamp = msg.header.stamp
        self._pub_wrench.publish(wrench)

    @staticmethod
    def _echo_service(request, response):
        traj = request.trajectory
        for point in traj.points:
            point.effort = point.positions
        response.torques = traj
        response.peak_effort = [0.0] * len(traj.joint_names)
        response.within_limits = True
        response.first_violation_index = -1
        response.success = True
        return response


def run_node(node_factory, executor_kind: str, spin: str, argv: list[str]) -> int:
    """rclpy.init(argv), spin ``node_factory()`` on the named executor until SIGINT/SIGTERM; 0."""
    rclpy.init(args=argv)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda signum, frame: stop.set())
    node = executor = None
    try:
        node = node_factory()
        executor = make_executor(executor_kind, node.context)
        executor.add_node(node)
        spin_loop(executor, node.context, stop.is_set, spin)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main(argv=None) -> int:
    argv = sys.argv if argv is None else argv
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--executor", choices=EXECUTORS, default="events")
    parser.add_argument("--spin", choices=SPINS, default="once")
    parser.add_argument("--outputs", type=int, choices=(1, 3), default=1,
                        help="messages published per input")
    parser.add_argument("--service", action="store_true", help="also serve the echo service")
    args = parser.parse_args(rclpy.utilities.remove_ros_args(argv)[1:])
    return run_node(lambda: FloorEcho(outputs=args.outputs, service=args.service),
                    args.executor, args.spin, argv)


if __name__ == "__main__":
    sys.exit(main())
