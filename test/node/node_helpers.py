"""Helpers of the node tests: parameter overrides from the bundled config/<robot>.yaml and
.urdf files, the independent core reference, and a harness that spins the node under
test and a test node until a condition or a deadline (no bare sleeps).
"""

from __future__ import annotations

import signal
import subprocess
import sys
import uuid
from pathlib import Path

import numpy as np
import rclpy
from armdyn_interfaces.msg import Manipulability
from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter, parameter_dict_from_yaml_file
from rclpy.qos import QoSProfile, ReliabilityPolicy

from armdyn_ros.core import Dynamics, FrictionModel, Payload, RobotModel
from armdyn_ros.node.node import ArmDynNode

CONFIG = Path(__file__).resolve().parents[2] / "config"
BIN = Path(sys.executable).parent
ROBOTS = ("two_link_planar", "ur5e", "panda")
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
#: private output name -> (message type, attribute of the node's publisher)
OUTPUTS = {
    "joint_torques": (JointState, "_pub_torques"),
    "gravity_torques": (JointState, "_pub_gravity"),
    "base_wrench": (WrenchStamped, "_pub_wrench"),
    "manipulability": (Manipulability, "_pub_manipulability"),
    "manipulability_markers": (MarkerArray, "_pub_markers"),
}


def urdf_text(robot: str) -> str:
    return (CONFIG / f"{robot}.urdf").read_text()


def yaml_parameters(robot: str) -> dict[str, Parameter]:
    """The YAML's values as rclpy Parameters, by name."""
    msgs = parameter_dict_from_yaml_file(str(CONFIG / f"{robot}.yaml"), use_wildcard=True)
    return {name: Parameter.from_parameter_msg(msg) for name, msg in msgs.items()}


def overrides(robot: str, with_description: bool = True, **extra) -> list[Parameter]:
    """Parameter overrides for ``robot``: its YAML, robot_description from its URDF, ``extra``.

    ``extra`` keys use '__' for '.', e.g. ``acceleration__mode="zero"``; a value of
    None removes the parameter.
    """
    params = yaml_parameters(robot)
    if with_description:
        params["robot_description"] = Parameter("robot_description", value=urdf_text(robot))
    for key, value in extra.items():
        name = key.replace("__", ".")
        if value is None:
            params.pop(name, None)
        else:
            params[name] = Parameter(name, value=value)
    return list(params.values())


def reference_dynamics(robot: str, xml: str | None = None, **changes) -> Dynamics:
    """The core, built independently of the node from the same URDF and YAML values."""
    values = {n: p.value for n, p in yaml_parameters(robot).items()}
    values.update({k.replace("__", "."): v for k, v in changes.items()})
    model = RobotModel(xml or urdf_text(robot), base_frame=values["base_frame"],
                       tip_frame=values["tip_frame"])
    friction = FrictionModel(*[
        [values[f"friction.{j}.{field}"] for j in model.joint_names]
        for field in FrictionModel.FIELDS])
    payload = Payload(values["payload.mass"], tuple(values["payload.com"]),
                      tuple(values["payload.inertia"]), values["payload.frame"])
    return Dynamics(model, gravity=values["gravity"], payload=payload, friction=friction)


def stamp(t: float) -> Time:
    sec = int(np.floor(t))
    return Time(sec=sec, nanosec=int(round((t - sec) * 1e9)))


def seconds(time_msg) -> float:
    return time_msg.sec + 1e-9 * time_msg.nanosec


def joint_state(names, positions, velocities=None, t: float = 0.0) -> JointState:
    msg = JointState()
    msg.header.stamp = stamp(t)
    msg.name = list(names)
    msg.position = [float(x) for x in positions]
    msg.velocity = [] if velocities is None else [float(x) for x in velocities]
    return msg


def with_stamp(received: list, t: float):
    """The received message whose header stamp is ``t`` (None if none)."""
    target = stamp(t)
    for msg in received:
        if msg.header.stamp.sec == target.sec and msg.header.stamp.nanosec == target.nanosec:
            return msg
    return None


def diagnostic_values(received: list, dut) -> dict[str, str] | None:
    """Key → value of the latest /diagnostics status of ``dut`` (None if none yet)."""
    name = f"{dut.get_fully_qualified_name()}: dynamics"
    for array in reversed(received):
        for status in array.status:
            if status.name == name:
                values = {kv.key: kv.value for kv in status.values}
                values["__level__"] = int.from_bytes(status.level, "little") \
                    if isinstance(status.level, bytes) else int(status.level)
                values["__message__"] = status.message
                return values
    return None


def start_executable(executable: str, params_file, namespace: str, *params: str,
                     cwd=CONFIG.parent) -> subprocess.Popen:
    """``<venv>/bin/<executable> --ros-args --params-file F [-p p ...] -r __ns:=namespace``
    started in ``cwd`` (stdout dropped, stderr kept for ``stop_executable``)."""
    return subprocess.Popen(
        [str(BIN / executable), "--ros-args", "--params-file", str(params_file),
         *[x for p in params for x in ("-p", p)], "-r", f"__ns:={namespace}"],
        cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def stop_executable(proc: subprocess.Popen) -> str:
    """SIGINT, then kill after 15 s; the process's stderr."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        return proc.communicate(timeout=15)[1]
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.communicate()[1]


class Harness:
    """The node under test and a test node on one executor, spun in the test thread."""

    def __init__(self, context, namespace: str):
        self.context = context
        self.namespace = namespace
        self.executor = SingleThreadedExecutor(context=context)
        self.node = rclpy.create_node(f"tester_{uuid.uuid4().hex[:6]}", namespace=namespace,
                                      context=context)
        self.executor.add_node(self.node)
        self.duts: list[ArmDynNode] = []

    def start(self, robot: str | None = None, params: list[Parameter] | None = None,
              name: str = "armdyn") -> ArmDynNode:
        if params is None:
            params = overrides(robot)
        dut = ArmDynNode(name, context=self.context, namespace=self.namespace,
                         parameter_overrides=params)
        self.executor.add_node(dut)
        self.duts.append(dut)
        return dut

    def stop(self, dut: ArmDynNode) -> None:
        self.executor.remove_node(dut)
        self.duts.remove(dut)
        dut.destroy_node()

    def spin_until(self, condition, timeout: float = 5.0) -> bool:
        deadline = self.node.get_clock().now().nanoseconds + int(timeout * 1e9)
        while not condition():
            if self.node.get_clock().now().nanoseconds > deadline:
                return bool(condition())
            self.executor.spin_once(timeout_sec=0.01)
        return True

    def collect(self, kind, topic: str, qos=RELIABLE) -> list:
        received: list = []
        self.node.create_subscription(kind, topic, received.append, qos)
        return received

    def publisher(self, kind, topic: str, qos=RELIABLE, subscribers: int = 1):
        pub = self.node.create_publisher(kind, topic, qos)
        assert self.spin_until(lambda: pub.get_subscription_count() >= subscribers, 10.0), \
            f"no subscriber on {topic}"
        return pub

    def outputs(self, dut, *names: str) -> dict[str, list]:
        """Collect ``dut``'s private outputs by name; returns once its publishers see us."""
        received = {}
        for name in names:
            kind, _ = OUTPUTS[name]
            received[name] = self.collect(kind, f"{dut.get_fully_qualified_name()}/{name}")
        pubs = [getattr(dut, OUTPUTS[name][1]) for name in names]
        assert self.spin_until(lambda: all(p.get_subscription_count() >= 1 for p in pubs), 10.0), \
            "the node's publishers did not match the test subscriptions"
        return received

    def joint_states(self, subscribers: int = 1):
        """A reliable JointState publisher on <namespace>/joint_states, matched."""
        return self.publisher(JointState, f"{self.namespace}/joint_states", subscribers=subscribers)

    def wait_publishers(self, topic: str, count: int = 1) -> None:
        assert self.spin_until(lambda: self.node.count_publishers(topic) >= count, 10.0), \
            f"no publisher on {topic}"

    def call(self, kind, name: str, request, timeout: float = 30.0):
        client = self.node.create_client(kind, name)
        assert self.spin_until(client.service_is_ready, 10.0), f"service {name} not ready"
        future = client.call_async(request)
        assert self.spin_until(future.done, timeout), f"no answer from {name}"
        self.node.destroy_client(client)
        return future.result()

    def exchange(self, pub, msg: JointState, received: list, timeout: float = 5.0):
        """Publish ``msg`` and spin until the output carrying its stamp arrives; returns it."""
        pub.publish(msg)
        t = seconds(msg.header.stamp)
        assert self.spin_until(lambda: with_stamp(received, t) is not None, timeout), \
            f"no output for the message stamped {t}"
        return with_stamp(received, t)

    def close(self) -> None:
        for dut in list(self.duts):
            self.stop(dut)
        self.executor.shutdown()
        self.node.destroy_node()


