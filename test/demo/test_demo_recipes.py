"""The examples and recipes of docs/ against a real armdyn_node (in this process, real RMW).

* the external-wrench and base-wrench numbers of docs/conventions.md
  (parsed from it) are what the node publishes;
* docs/examples/gravity_relay.py turns ~/gravity_torques into the
  Float64MultiArray of an effort controller: G(q) of the core, in the
  controller's joint order, times ``scale`` (that it starts as the recipe
  says and stops cleanly on Ctrl-C: test/docs runs the recipe as written);
* the numpy-client fragment of docs/recipes.md with its inputs, against the core.
"""

from __future__ import annotations

import importlib.util
import os
import re
import time
import uuid
from pathlib import Path

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import WrenchStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter, parameter_dict_from_yaml_file
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from armdyn_ros.demo import plots
from armdyn_ros.node.node import ArmDynNode

ROOT = Path(__file__).resolve().parents[2]
CONVENTIONS = (ROOT / "docs" / "conventions.md").read_text(encoding="utf-8")
RECIPES = (ROOT / "docs" / "recipes.md").read_text(encoding="utf-8")
UPRIGHT = [0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0]
RELIABLE = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)


def ur5e_parameters() -> list[Parameter]:
    msgs = parameter_dict_from_yaml_file(str(ROOT / "config" / "ur5e.yaml"), use_wildcard=True)
    params = {name: Parameter.from_parameter_msg(msg) for name, msg in msgs.items()}
    params.pop("urdf_path")
    params["robot_description"] = Parameter(
        "robot_description", value=(ROOT / "config" / "ur5e.urdf").read_text())
    return list(params.values())


def numbers(text: str) -> np.ndarray:
    return np.array([float(x.replace("−", "-")) for x in text.split(",")])


def readme_vector(pattern: str) -> np.ndarray:
    match = re.search(pattern, CONVENTIONS, re.S)
    assert match, f"docs/conventions.md lacks {pattern}"
    return numbers(match.group(1))


class Bench:
    """The node under test, a test node and one executor in a fresh context and namespace."""

    def __init__(self):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.ns = f"/x{os.getpid()}_{uuid.uuid4().hex[:6]}"
        self.node = ArmDynNode(namespace=self.ns, context=self.context,
                               parameter_overrides=ur5e_parameters())
        self.test = rclpy.create_node("recipe_test", namespace=self.ns, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.test)
        self.joint_pub = self.test.create_publisher(JointState, "joint_states", RELIABLE)
        self.names = list(self.node.params.robot.joint_names)

    def add(self, node) -> None:
        self.executor.add_node(node)

    def spin_until(self, done, what: str, timeout: float = 20.0, publish=None) -> None:
        deadline = time.monotonic() + timeout
        while not done():
            assert time.monotonic() < deadline, f"no {what} within {timeout} s"
            if publish is not None:
                publish()
            self.executor.spin_once(timeout_sec=0.02)

    def joint_state(self, q) -> JointState:
        msg = JointState(name=self.names, position=list(map(float, q)),
                         velocity=[0.0] * len(self.names))
        msg.header.stamp = self.test.get_clock().now().to_msg()
        return msg

    def close(self) -> None:
        self.executor.shutdown()
        for node in list(self.executor.get_nodes()):
            node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def bench():
    b = Bench()
    try:
        yield b
    finally:
        b.close()


def test_readme_wrench_examples(bench):
    """UR5e straight up, at rest; a 10 N push along base +x at tool0 (force.x = −10 in tool0 axes)."""
    tau_push = readme_vector(r"τ = −Jᵀw = \[([^\]]+)\] N·m")
    rest = readme_vector(r"straight up at rest:\s*force \[([^\]]+)\] N")
    rest_moment = readme_vector(r"moment \[([^\]]+)\] N·m\s*\(c_y")
    push_force = readme_vector(r"force becomes \[([^\]]+)\] N")
    push_moment = readme_vector(r"and the moment \[([^\]]+)\]\s*N·m")
    got = {}
    bench.test.create_subscription(JointState, "armdyn/joint_torques",
                                   lambda m: got.__setitem__("tau", np.array(m.effort)), RELIABLE)
    bench.test.create_subscription(WrenchStamped, "armdyn/base_wrench",
                                   lambda m: got.__setitem__("wrench", m), RELIABLE)
    send = lambda: bench.joint_pub.publish(bench.joint_state(UPRIGHT))  # noqa: E731
    bench.spin_until(lambda: "wrench" in got, "base wrench", publish=send)
    w = got["wrench"].wrench
    np.testing.assert_allclose([w.force.x, w.force.y, w.force.z], rest, atol=1e-3)
    np.testing.assert_allclose([w.torque.x, w.torque.y, w.torque.z], rest_moment, atol=1e-3)
    np.testing.assert_allclose(got["tau"], 0.0, atol=1e-9)     # G = 0 straight up
    assert got["wrench"].header.frame_id == "base_link"

    push = WrenchStamped()
    push.header.frame_id = "tool0"
    push.wrench.force.x = -10.0
    wrench_pub = bench.test.create_publisher(WrenchStamped, "armdyn/external_wrench", 10)

    def send_both():
        wrench_pub.publish(push)
        send()
    got.clear()
    bench.spin_until(lambda: "tau" in got and abs(got["tau"][1]) > 1.0, "pushed torques",
                     publish=send_both)
    np.testing.assert_allclose(got["tau"], tau_push, atol=1e-3)
    bench.spin_until(lambda: abs(got["wrench"].wrench.force.x) > 1.0, "pushed base wrench",
                     publish=send)
    w = got["wrench"].wrench
    np.testing.assert_allclose([w.force.x, w.force.y, w.force.z], push_force, atol=1e-3)
    np.testing.assert_allclose([w.torque.x, w.torque.y, w.torque.z], push_moment, atol=1e-3)


def load_relay():
    spec = importlib.util.spec_from_file_location("gravity_relay",
                                                  ROOT / "docs" / "examples" / "gravity_relay.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_gravity_relay_publishes_scaled_gravity_in_controller_order(bench):
    relay_module = load_relay()
    order = list(reversed(bench.names))                      # the controller's own order
    relay = relay_module.GravityRelay(namespace=bench.ns, context=bench.context,
                                      parameter_overrides=[Parameter("joints", value=order),
                                                           Parameter("scale", value=0.9)])
    bench.add(relay)
    commands = []
    bench.test.create_subscription(Float64MultiArray, "effort_controller/commands",
                                   lambda m: commands.append(np.array(m.data)), RELIABLE)
    rng = np.random.default_rng(7)
    robot = bench.node.params.robot
    q = rng.uniform(np.maximum(robot.lower_limits, -np.pi), np.minimum(robot.upper_limits, np.pi))
    bench.spin_until(lambda: commands, "effort command",
                     publish=lambda: bench.joint_pub.publish(bench.joint_state(q)))
    reference = plots.load_bundled("ur5e").dynamics.gravity_torques(q)
    expected = 0.9 * reference[[bench.names.index(j) for j in order]]
    np.testing.assert_allclose(commands[-1], expected, atol=1e-9)
    assert np.abs(expected).max() > 1.0


def test_gravity_relay_refuses_unknown_joints(bench):
    relay = load_relay().GravityRelay(namespace=bench.ns, context=bench.context,
                                      parameter_overrides=[Parameter("joints",
                                                                     value=["no_such_joint"])])
    bench.add(relay)
    commands, gravity = [], []
    bench.test.create_subscription(Float64MultiArray, "effort_controller/commands",
                                   lambda m: commands.append(m), RELIABLE)
    bench.test.create_subscription(JointState, "armdyn/gravity_torques",
                                   lambda m: gravity.append(m), RELIABLE)
    bench.spin_until(lambda: len(gravity) >= 20, "gravity torques",
                     publish=lambda: bench.joint_pub.publish(bench.joint_state(UPRIGHT)))
    for _ in range(20):
        bench.executor.spin_once(timeout_sec=0.01)
    assert commands == []


def readme_block(after: str) -> str:
    """The first ```python block of docs/recipes.md after the text ``after``."""
    start = RECIPES.index(after)
    match = re.search(r"```python\n(.*?)```", RECIPES[start:], re.S)
    assert match, f"no python block after {after!r}"
    return match.group(1)


def test_readme_numpy_client_recipe():
    """The recipe's numpy-client snippet, run as written (default context) against a real node."""
    from armdyn_ros.client import InverseDynamicsClient
    snippet = readme_block("`armdyn_ros.client` sends")
    rclpy.init()
    try:
        ns = f"/x{os.getpid()}_{uuid.uuid4().hex[:6]}"
        dut = ArmDynNode(namespace=ns, parameter_overrides=ur5e_parameters())
        node = rclpy.create_node("readme_client", namespace=ns)
        snapshot = dut.snapshot()
        robot = snapshot.robot
        names = list(reversed(robot.joint_names))           # any order the caller likes
        rng = np.random.default_rng(7)
        q, qd, qdd = (rng.uniform(-1.0, 1.0, (50, robot.n)) for _ in range(3))
        scope = {"node": node, "joint_names": names, "q": q, "qd": qd, "qdd": qdd,
                 "print": lambda *args: None}
        exec(snippet.replace('"/armdyn/inverse_dynamics_arrays"',
                             f'"{ns}/armdyn/inverse_dynamics_arrays"'), scope)
        result = scope["result"]
        assert isinstance(scope["ids"], InverseDynamicsClient)
        assert result.success, result.message
        assert result.joint_names == names and result.torques.shape == (50, robot.n)
        order = robot.index_of(names)      # model joint i is column order[i] of the request
        expected = snapshot.make_dynamics().inverse_dynamics_batch(q[:, order], qd[:, order], qdd[:, order])
        np.testing.assert_allclose(result.torques[:, order], expected, rtol=1e-9, atol=1e-9)
        node.destroy_node()
        dut.destroy_node()
    finally:
        rclpy.try_shutdown()
