"""The test client on a host: watches armdyn_node's topics and calls its services; JSON over stdio.

Run as ``python mh_client.py --node /armdyn [--urdf U] [--no-outputs]``
inside a namespace (``ip netns exec``).  It subscribes to ``joint_states``
(best effort) and, unless ``--no-outputs``, to the node's ``~/joint_torques``,
``~/gravity_torques``, ``~/base_wrench`` (reliable) and ``/diagnostics``;
raw, keeping for each message its receipt time (``time.monotonic()``, the
same clock in every namespace of the machine) and header stamp.  One JSON
object per line:

stdout, events: ``{"event": "ready"}``; ``{"event": "input", "level": L,
"message": M, "t": T}`` when the node's ``<node>: joint_states input`` level
changes (L = 0 OK, 3 STALE); answers to commands, each with the command's ``id``.

stdin, commands: ``{"cmd": "match", "since": T0, "until": T1}`` → for the
joint_states received in [T0, T1]: their count and rate (by receipt, and by
their stamps: the publisher's rate), and per output the
count received in that window and the share of those stamps it carries;
``{"cmd": "times", "topic": name, "after": T, "before": T2, "stamp_after": S}``
→ the first and last receipt time in (T, T2) of the messages stamped after S
(ns, optional) and their count; ``{"cmd": "old_outputs", "since": T, "before_ns": S}`` → the count of
~/joint_torques received after T whose stamp is before S (ns); ``{"cmd": "diag", "after": T}`` →
input-status records and ``input_rate_hz`` values since T; ``{"cmd":
"inverse_dynamics"}`` (a two-point trajectory at the last received pose, zero
velocity and acceleration) → success, message, the torques and, with
``--urdf``, the gravity torques of Pinocchio at that pose (τ = G(q) there:
Coulomb and viscous friction vanish at zero velocity); ``{"cmd": "simulate",
"duration": s}`` → the ``~/simulate`` action's success and trajectory length;
``{"cmd": "gravity_check"}`` → the largest |G_node − G_pinocchio| over the
last received ``~/gravity_torques``; ``{"cmd": "quit"}``.
"""

from __future__ import annotations

import argparse
import queue
import time

import rclpy
from armdyn_interfaces.action import Simulate
from armdyn_interfaces.srv import InverseDynamics
from builtin_interfaces.msg import Duration
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from mh_stdio import emit, stamp_of, stdin_commands

OUTPUTS = ("joint_torques", "gravity_torques", "base_wrench")


class Client:
    def __init__(self, node_name: str, urdf: str | None, outputs: bool = True):
        self.node = rclpy.create_node("mh_client", start_parameter_services=False)
        self.fqn = node_name.rstrip("/")
        self.received: dict[str, list[tuple[float, int]]] = {t: [] for t in ("joint_states", *OUTPUTS)}
        self.last_raw: dict[str, bytes] = {}
        self.input_records: list[dict] = []
        self.rates: list[dict] = []
        self.input_level: int | None = None
        best_effort = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
        reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(JointState, "/joint_states", self._raw("joint_states"),
                                      best_effort, raw=True)
        for topic in OUTPUTS if outputs else ():
            kind = WrenchStamped if topic == "base_wrench" else JointState
            self.node.create_subscription(kind, f"{self.fqn}/{topic}", self._raw(topic), reliable,
                                          raw=True)
        if outputs:
            self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 100)
        self.inv = self.node.create_client(InverseDynamics, f"{self.fqn}/inverse_dynamics")
        self.sim = ActionClient(self.node, Simulate, f"{self.fqn}/simulate")
        self.model = None
        if urdf:
            import pinocchio as pin
            self.pin = pin
            self.model = pin.buildModelFromUrdf(urdf)
            self.data = self.model.createData()

    def _raw(self, topic: str):
        log = self.received[topic]

        def callback(raw: bytes) -> None:
            log.append((time.monotonic(), stamp_of(raw)))
            self.last_raw[topic] = raw
        return callback

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        now = time.monotonic()
        for status in msg.status:
            if not status.name.startswith(self.fqn + ":"):
                continue
            level = status.level[0] if isinstance(status.level, bytes) else int(status.level)
            if status.name.endswith(": joint_states input"):
                self.input_records.append({"t": now, "level": level, "message": status.message})
                if level != self.input_level:
                    self.input_level = level
                    emit({"event": "input", "level": level, "message": status.message, "t": now})
            elif status.name.endswith(": dynamics"):
                values = {kv.key: kv.value for kv in status.values}
                self.rates.append({"t": now, "input_rate_hz": float(values.get("input_rate_hz", "nan")),
                                   "accepted": int(values.get("accepted", "0"))})

    # ------------------------------------------------------------ commands
    def match(self, since: float, until: float) -> dict:
        inputs = [s for t, s in self.received["joint_states"] if since <= t <= until]
        wanted = set(inputs)
        span = (max(inputs) - min(inputs)) * 1e-9 if len(inputs) > 1 else 0.0
        out = {"joint_states": len(inputs), "seconds": until - since,
               "rate_hz": len(inputs) / max(until - since, 1e-9),
               # the publisher's rate, from its stamps: not changed by delays on the way
               "stamp_rate_hz": (len(inputs) - 1) / span if span > 0 else 0.0}
        for topic in OUTPUTS:
            stamps = {s for _, s in self.received[topic]}
            got = [s for t, s in self.received[topic] if since <= t <= until]
            out[topic] = {"count": len(got), "rate_hz": len(got) / max(until - since, 1e-9),
                          "share_of_inputs": len(wanted & stamps) / max(len(wanted), 1)}
        return out

    def times(self, topic: str, after: float, before: float, stamp_after: int = -1) -> dict:
        ts = [t for t, s in self.received[topic] if after < t < before and s > stamp_after]
        return {"count": len(ts), "first": ts[0] if ts else None, "last": ts[-1] if ts else None}

    def last_state(self) -> JointState:
        raw = self.last_raw.get("joint_states")
        if raw is None:
            raise RuntimeError("no joint_states received yet")
        return deserialize_message(raw, JointState)

    def pin_gravity(self, names, positions) -> dict[str, float]:
        q = self.pin.neutral(self.model)
        for name, value in zip(names, positions):
            joint = self.model.joints[self.model.getJointId(name)]
            q[joint.idx_q] = value
        g = self.pin.computeGeneralizedGravity(self.model, self.data, q)
        return {name: float(g[self.model.joints[self.model.getJointId(name)].idx_v]) for name in names}

    def gravity_check(self) -> dict:
        msg = deserialize_message(self.last_raw["gravity_torques"], JointState)
        ref = self.pin_gravity(list(msg.name), list(msg.position))
        err = max(abs(e - ref[n]) for n, e in zip(msg.name, msg.effort))
        return {"max_abs_error": err, "max_abs_gravity": max(abs(v) for v in ref.values())}

    def inverse_dynamics_request(self):
        state = self.last_state()
        traj = JointTrajectory(joint_names=list(state.name))
        for k in range(2):
            traj.points.append(JointTrajectoryPoint(
                positions=list(state.position), time_from_start=Duration(sec=k)))
        return InverseDynamics.Request(trajectory=traj), state

    def answer_inverse_dynamics(self, resp, state) -> dict:
        doc = {"success": bool(resp.success), "message": resp.message}
        if resp.success:
            effort = dict(zip(resp.torques.joint_names, resp.torques.points[0].effort))
            doc["effort"] = effort
            if self.model is not None:
                ref = self.pin_gravity(list(state.name), list(state.position))
                doc["max_abs_error_vs_gravity"] = max(abs(effort[n] - ref[n]) for n in effort)
        return doc

    def simulate_goal(self, duration: float):
        state = self.last_state()
        total = int(round(duration * 1e9))
        return Simulate.Goal(initial_state=JointState(name=list(state.name),
                                                      position=list(state.position)),
                             duration=Duration(sec=total // 10**9, nanosec=total % 10**9))


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--node", default="/armdyn")
    parser.add_argument("--urdf")
    parser.add_argument("--no-outputs", action="store_true",
                        help="subscribe to joint_states only (no outputs, no /diagnostics)")
    args = parser.parse_args()
    rclpy.init()
    client = Client(args.node, args.urdf, outputs=not args.no_outputs)
    executor = SingleThreadedExecutor()
    executor.add_node(client.node)
    commands = stdin_commands()
    pending: list = []   # (id, future, finish)
    emit({"event": "ready"})
    try:
        while True:
            executor.spin_once(timeout_sec=0.005)
            for item in list(pending):
                ident, future, finish = item
                if future.done():
                    pending.remove(item)
                    try:
                        doc = finish(future.result())
                    except Exception as exc:   # report, never die: the test reads the reason
                        doc = {"error": f"{type(exc).__name__}: {exc}"}
                    if doc is not None:
                        emit({"id": ident, **doc})
            try:
                cmd = commands.get_nowait()
            except queue.Empty:
                continue
            ident, name = cmd.get("id"), cmd["cmd"]
            if name == "quit":
                break
            try:
                if name == "match":
                    emit({"id": ident, **client.match(cmd["since"], cmd["until"])})
                elif name == "times":
                    emit({"id": ident, **client.times(cmd["topic"], cmd["after"], cmd.get("before", 1e18),
                                                      cmd.get("stamp_after", -1))})
                elif name == "old_outputs":
                    emit({"id": ident, "count": sum(1 for t, s in client.received["joint_torques"]
                                                    if t > cmd["since"] and s < cmd["before_ns"])})
                elif name == "diag":
                    emit({"id": ident, "input": [r for r in client.input_records if r["t"] > cmd["after"]],
                          "rates": [r for r in client.rates if r["t"] > cmd["after"]]})
                elif name == "gravity_check":
                    emit({"id": ident, **client.gravity_check()})
                elif name == "inverse_dynamics":
                    request, state = client.inverse_dynamics_request()
                    if not client.inv.service_is_ready():
                        emit({"id": ident, "error": "inverse_dynamics not available"})
                        continue
                    pending.append((ident, client.inv.call_async(request),
                                    lambda resp, s=state: client.answer_inverse_dynamics(resp, s)))
                elif name == "simulate":
                    goal = client.simulate_goal(float(cmd.get("duration", 0.05)))
                    if not client.sim.server_is_ready():
                        emit({"id": ident, "error": "simulate not available"})
                        continue
                    sent = client.sim.send_goal_async(goal)

                    def accepted(handle, ident=ident):
                        if not handle.accepted:
                            return {"success": False, "message": "goal rejected"}
                        pending.append((ident, handle.get_result_async(), lambda r: {
                            "success": bool(r.result.success), "message": r.result.message,
                            "points": len(r.result.trajectory.points)}))
                        return None
                    pending.append((None, sent, accepted))
                else:
                    emit({"id": ident, "error": f"unknown command {name}"})
            except Exception as exc:
                emit({"id": ident, "error": f"{type(exc).__name__}: {exc}"})
    except KeyboardInterrupt:
        pass
    finally:
        client.node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
