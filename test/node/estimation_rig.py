"""armdyn_sim and armdyn_node as real executables (subprocesses, one private namespace) with a
test-side controller: for each joint_states of the sim it publishes an effort command
(computed torque on the core ``Dynamics`` of the sim's own parameters, the demo's law), and
records the node's estimation outputs.  Spins until a condition or a deadline.

The sim runs in lockstep (``lockstep: true``, ``/clock`` remapped into the namespace) and the
node on its clock (``use_sim_time: true``): the sim advances one period only after the
controller has answered the last state, so the machine's load slows the run but does not
change the loop (``LOCKSTEP_TIMEOUT`` is far beyond any starvation seen, so no period goes by
without an answer).  Times in the tests are the sim's stamps.
"""

from __future__ import annotations

import time
import uuid
from pathlib import Path

import numpy as np
import rclpy
from armdyn_interfaces.msg import CollisionState
from geometry_msgs.msg import WrenchStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

import yaml as pyyaml

from armdyn_ros.core import Dynamics, RobotModel
from armdyn_ros.core.settings import settings_from_parameters
from armdyn_ros.demo.demo import Child, ComputedTorque, executable

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "config"
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
CONTROL = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE)
REST_VELOCITY = 1e-3    # rad/s: every |q̇| below this is the arm at rest
LOCKSTEP_TIMEOUT = 30.0   # s of wall time the sim waits for the controller's answer


def ros_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(ros_value(v) for v in value) + "]"
    return repr(float(value)) if isinstance(value, float) else str(value)


def stamp(msg) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


class Rig:
    """Children + controller; ``target`` (rad) is what the controller holds or a callable
    t -> (qr, q̇r, q̈r)."""

    def __init__(self, tmp: Path, robot: str = "ur5e", sim: dict | None = None,
                 node: dict | None = None, effort_relay_scale: float | None = None):
        self.ns = f"/est_{uuid.uuid4().hex[:8]}"
        sim = {"lockstep": True, "lockstep__timeout": LOCKSTEP_TIMEOUT, **(sim or {})}
        node = {"use_sim_time": True, **(node or {})}
        yaml = CONFIG / f"{robot}.yaml"
        values = pyyaml.safe_load(yaml.read_text())["/**"]["ros__parameters"]
        urdf = (CONFIG / values["urdf_path"]).read_text()
        self.model = RobotModel(urdf, base_frame=values.get("base_frame") or None,
                                tip_frame=values.get("tip_frame") or None)
        sim = dict(sim or {})
        node = dict(node or {})
        flat = {k.replace("__", "."): v for k, v in sim.items()}
        settings = settings_from_parameters({**_flat(values), **flat}, self.model)
        # the controller's model: the sim's own (payload included)
        self.sim_dynamics = Dynamics(self.model, gravity=settings.gravity,
                                     payload=settings.payload, friction=settings.friction)
        # the demo's law and bandwidth (8 Hz), one period of delay (lockstep)
        self.controller = ComputedTorque(self.sim_dynamics)
        self.target = np.array(sim.get("initial_positions", np.zeros(self.model.n)), dtype=float)
        self.children = []
        for name, extra, exe in (("sim", sim, "armdyn_sim"), ("node", node, "armdyn_node")):
            argv = [executable(exe), "--ros-args", "--params-file", str(yaml),
                    "-r", f"__ns:={self.ns}", "-r", f"__node:={'sim' if name == 'sim' else 'armdyn'}",
                    "-r", f"/clock:={self.ns}/clock"]
            if name == "node":
                argv += ["-r", f"joint_states:={self.ns}/{'relay' if effort_relay_scale else 'joint_states'}"]
            for key, value in extra.items():
                argv += ["-p", f"{key.replace('__', '.')}:={ros_value(value)}"]
            self.children.append(Child(name, argv, tmp / f"{name}.log", ROOT))
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.probe = rclpy.create_node(f"probe_{uuid.uuid4().hex[:6]}", namespace=self.ns,
                                       context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.probe)
        p = self.probe
        self.command_pub = p.create_publisher(Float64MultiArray, f"{self.ns}/sim/effort_command", 10)
        self.wrench_pub = p.create_publisher(WrenchStamped, f"{self.ns}/sim/external_wrench", RELIABLE)
        self.states: list[JointState] = []
        self.torques: list[JointState] = []
        self.wrenches: list[WrenchStamped] = []
        self.collisions: list[CollisionState] = []
        self.gravity: list[JointState] = []
        self.reference = None     # callable t -> (qr, qdr, qddr), else hold self.target
        self.feedforward = np.zeros(self.model.n)   # joint torques added to every command
        self.t0 = None
        self.moving_stamp = None
        self.answered = None      # stamp of the state the controller answered last
        self.scale = effort_relay_scale
        if effort_relay_scale:
            self.relay_pub = p.create_publisher(JointState, f"{self.ns}/relay", RELIABLE)
        # every state is recorded; the controller answers each (lockstep: one at a time)
        p.create_subscription(JointState, f"{self.ns}/joint_states", self._record_state, RELIABLE)
        p.create_subscription(JointState, f"{self.ns}/joint_states", self._on_state, CONTROL)
        p.create_subscription(JointState, f"{self.ns}/armdyn/external_torques",
                              self.torques.append, RELIABLE)
        p.create_subscription(WrenchStamped, f"{self.ns}/armdyn/estimated_wrench",
                              self.wrenches.append, RELIABLE)
        p.create_subscription(CollisionState, f"{self.ns}/armdyn/collision",
                              self.collisions.append, QoSProfile(
                                  depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                                  durability=DurabilityPolicy.TRANSIENT_LOCAL))
        p.create_subscription(JointState, f"{self.ns}/armdyn/gravity_torques",
                              self.gravity.append, RELIABLE)

    def _record_state(self, msg: JointState) -> None:
        """Every joint_states (each stamp once): recorded, and relayed to the node with
        efforts / scale."""
        if self.states and stamp(self.states[-1]) == stamp(msg):
            return
        self.states.append(msg)
        if self.moving_stamp is None or np.abs(msg.velocity).max() >= REST_VELOCITY:
            self.moving_stamp = stamp(msg)    # the last joint_states not at rest (or the first)
        if self.scale:
            relay = JointState(header=msg.header, name=msg.name, position=msg.position,
                               velocity=msg.velocity,
                               effort=(np.asarray(msg.effort) / self.scale).tolist())
            self.relay_pub.publish(relay)

    def _on_state(self, msg: JointState) -> None:
        """The controller: one effort command per joint_states stamp (the lockstep sim sends
        its first state again until the first command)."""
        if self.answered == stamp(msg):
            return
        self.answered = stamp(msg)
        q = np.asarray(msg.position)
        qd = np.asarray(msg.velocity)
        if self.reference is None:
            qr, qdr, qddr = self.target, np.zeros_like(q), np.zeros_like(q)
        else:
            t = stamp(msg)
            if self.t0 is None:
                self.t0 = t
            qr, qdr, qddr = self.reference(t - self.t0)
        tau = self.controller(q, qd, qr, qdr, qddr) + self.feedforward
        self.command_pub.publish(Float64MultiArray(data=tau.tolist()))

    def move_to(self, pose, duration: float = 1.0, settle: float = 0.6) -> None:
        """Move the held target to ``pose`` along a smoothstep over ``duration`` s of the sim's
        stamps, hold it ``settle`` s of the sim's stamps, then until the arm has been at rest
        (every |q̇| < REST_VELOCITY) for 0.2 s of them (deadlines generous: the load delays
        this loop, not the sim)."""
        start, goal = self.target.copy(), np.asarray(pose, dtype=float)
        t_start = stamp(self.states[-1])

        def reference(t):
            x = min(max((t + self.t0 - t_start) / duration, 0.0), 1.0)
            s = x ** 3 * (10 - 15 * x + 6 * x * x)
            ds = 30 * x * x * (1 - x) ** 2 / duration
            dds = 60 * x * (1 - x) * (1 - 2 * x) / duration ** 2
            d = goal - start
            return start + s * d, ds * d, dds * d
        self.t0 = None
        self.reference = reference
        self.spin_for(duration)
        self.target = goal
        self.reference = None
        self.spin_for(settle)
        # at rest over a window, not in one sample: a swinging arm passes |q̇| = 0 at each turn
        assert self.spin_until(lambda: self.at_rest_for(0.2), 60), (
            f"not at rest: |q̇| {np.abs(self.states[-1].velocity).max():.2e} rad/s")

    def at_rest_for(self, seconds: float) -> bool:
        """Every joint_states of the last ``seconds`` (sim stamps) has every |q̇| < REST_VELOCITY."""
        return self.moving_stamp is not None and stamp(self.states[-1]) - self.moving_stamp >= seconds

    def spin_until(self, condition, timeout: float = 30.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if condition():
                return True
            for child in self.children:
                if not child.alive():
                    raise RuntimeError(f"{child.name} exited:\n{child.tail()}")
            self.executor.spin_once(timeout_sec=0.02)
        return condition()

    def spin_for(self, seconds: float) -> None:
        """Spin ``seconds`` of the sim's stamps (joint_states), not wall time (the guard
        against a hang allows a lockstep sim 30 times slower than real time: the machine's load
        slows the loop, and the run, not the result; the factor is printed)."""
        start = stamp(self.states[-1])
        wall = time.monotonic()
        assert self.spin_until(lambda: stamp(self.states[-1]) - start >= seconds,
                               timeout=120 + 30 * seconds), (
            f"{stamp(self.states[-1]) - start:.3f} s of {seconds} s simulated in "
            f"{time.monotonic() - wall:.1f} s")
        print(f"[rig] {seconds:g} s simulated in {time.monotonic() - wall:.1f} s of wall time")

    def push(self, force, torque=(0.0, 0.0, 0.0), frame: str = "") -> None:
        msg = WrenchStamped()
        msg.header.frame_id = frame
        msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = (float(v) for v in force)
        msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z = (float(v) for v in torque)
        self.wrench_pub.publish(msg)

    def service(self, srv_type, name: str, request, timeout: float = 30.0):
        client = self.probe.create_client(srv_type, f"{self.ns}/armdyn/{name}")
        assert self.spin_until(lambda: client.service_is_ready(), timeout)
        future = client.call_async(request)
        assert self.spin_until(future.done, timeout)
        return future.result()

    def close(self) -> None:
        for child in self.children:
            child.stop()
        self.executor.shutdown()
        self.probe.destroy_node()
        rclpy.shutdown(context=self.context)


def _flat(values: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in values.items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


