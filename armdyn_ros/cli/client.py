"""ROS side of ``armdyn call`` and ``armdyn echo``: a small rclpy client.

Talks to a running ``armdyn_node`` by its fully qualified name (``--node``,
default ``/armdyn``): services ``<node>/inverse_dynamics``,
``<node>/dynamics_terms``, ``<node>/forward_simulate`` and the action
``<node>/simulate`` (docs/interfaces.md).  Units are SI throughout; times are s.

The client runs in its own ``rclpy.Context`` without rclpy's signal handlers,
so that Ctrl-C reaches this code: during a simulation it cancels the goal and
returns ``EXIT_CANCELLED`` once the server has acknowledged the cancel.
Waiting is ``spin_once`` on a single-threaded executor until a condition or a
deadline.
"""

from __future__ import annotations

import contextlib
import importlib
import math
import os
import re
import signal
import sys
import time
import uuid

import numpy as np
import rclpy
from builtin_interfaces.msg import Duration
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from .trajectory_io import (FIELDS, ContactColumns, JointStateData, Trajectory, format_matrix,
                            format_number, format_table, to_yaml, trajectory_table,
                            trajectory_to_csv, trajectory_to_dict)

EXIT_OK = 0
EXIT_FAILED = 1        # the node answered success=False, or rejected the goal
EXIT_INPUT = 2         # unreadable input file or bad option value
EXIT_UNAVAILABLE = 3   # node/service/topic not found, or no answer in time
EXIT_CANCELLED = 130   # Ctrl-C (simulation goal cancelled)


class ClientError(Exception):
    """A failure with the exit code the command should end with."""

    def __init__(self, code: int, message: str):
        super().__init__(message)
        self.code = code


# -------------------------------------------------------------- conversions
def duration_msg(seconds: float) -> Duration:
    """Non-negative seconds as builtin_interfaces/Duration (nanosecond resolution)."""
    if not math.isfinite(seconds) or seconds < 0.0:
        raise ValueError(f"duration: expected a finite time >= 0 s, got {seconds}")
    total = int(round(seconds * 1e9))
    return Duration(sec=total // 1_000_000_000, nanosec=total % 1_000_000_000)


def duration_seconds(msg: Duration) -> float:
    return msg.sec + 1e-9 * msg.nanosec


def trajectory_msg(traj: Trajectory) -> JointTrajectory:
    """trajectory_msgs/JointTrajectory from a ``Trajectory`` (absent fields left empty)."""
    msg = JointTrajectory(joint_names=list(traj.joint_names))
    for k, t in enumerate(traj.times):
        point = JointTrajectoryPoint(time_from_start=duration_msg(float(t)))
        for attr, *_ in FIELDS:
            values = getattr(traj, attr)
            if values is not None:
                setattr(point, attr, [float(x) for x in values[k]])
        msg.points.append(point)
    return msg


def trajectory_from_msg(msg: JointTrajectory) -> Trajectory:
    """A ``Trajectory``; a field is kept when every point fills it for every joint."""
    n = len(msg.joint_names)
    traj = Trajectory(list(msg.joint_names),
                      np.array([duration_seconds(p.time_from_start) for p in msg.points]))
    for attr, *_ in FIELDS:
        rows = [getattr(p, attr) for p in msg.points]
        if rows and all(len(r) == n for r in rows):
            setattr(traj, attr, np.array([list(r) for r in rows], dtype=float).reshape(len(rows), n))
    return traj


def contacts_from_msgs(arrays) -> ContactColumns | None:
    """ContactArray[] (one per point) → ``ContactColumns``; None when there are no pairs."""
    if not arrays or not arrays[0].contacts:
        return None
    pairs = [(c.frame, c.surface) for c in arrays[0].contacts]
    state = np.array([[c.state for c in a.contacts] for a in arrays], dtype=np.uint8)
    force = np.array([[[c.force.x, c.force.y, c.force.z] for c in a.contacts] for a in arrays])
    gap = np.array([[c.gap for c in a.contacts] for a in arrays])
    return ContactColumns(pairs, state, force.reshape(len(arrays), len(pairs), 3), gap)


def joint_state_msg(state: JointStateData) -> JointState:
    return JointState(name=list(state.names), position=[float(x) for x in state.position],
                      velocity=[float(x) for x in state.velocity])


def message_to_dict(msg):
    """A ROS message as nested dicts/lists of plain Python values (for YAML output)."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {name: message_to_dict(getattr(msg, name)) for name in msg.get_fields_and_field_types()}
    if isinstance(msg, (bytes, bytearray)):  # a byte field is bytes of length 1
        return msg[0] if len(msg) == 1 else list(msg)
    if isinstance(msg, np.ndarray):
        return [message_to_dict(x) for x in msg.tolist()]
    if isinstance(msg, (list, tuple)) or type(msg).__name__ == "array":
        return [message_to_dict(x) for x in msg]
    if isinstance(msg, np.generic):
        return msg.item()
    return msg


def import_message_type(type_name: str):
    """``"pkg/msg/Type"`` (or ``pkg/Type``) -> the Python message class."""
    parts = type_name.strip("/").split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise ClientError(EXIT_INPUT, f"message type {type_name!r}: expected pkg/msg/Type")
    try:
        return getattr(importlib.import_module(f"{parts[0]}.{parts[1]}"), parts[2])
    except (ImportError, AttributeError):
        raise ClientError(EXIT_INPUT, f"message type {type_name}: not importable "
                          "(is its package built into this Python?)") from None


def node_path(name: str) -> str:
    """``armdyn`` -> ``/armdyn``; ``/ns/armdyn/`` -> ``/ns/armdyn``."""
    name = "/" + name.strip().strip("/")
    if name == "/":
        raise ClientError(EXIT_INPUT, "--node: empty node name")
    return name


# ------------------------------------------------------------------ session
class Session:
    """One client node in a private context; use as a context manager.

    ``started`` (``time.monotonic()``, default now) is when the command began:
    waits for the graph (node, service, topic, first message) end at
    ``started + timeout`` together, not each after ``timeout`` of its own.
    """

    def __init__(self, timeout: float = 10.0, started: float | None = None):
        self.timeout = float(timeout)
        self.deadline = (time.monotonic() if started is None else started) + self.timeout
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(f"armdyn_cli_{os.getpid()}_{uuid.uuid4().hex[:6]}",
                                      context=self.context, start_parameter_services=False)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.interrupted = False

    def __enter__(self) -> "Session":
        return self

    def __exit__(self, *exc) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def remaining(self) -> float:
        """Seconds left until the command's deadline (>= 0)."""
        return max(self.deadline - time.monotonic(), 0.0)

    def spin_until(self, done, timeout: float | None, stop_on_interrupt: bool = True) -> bool:
        """Spin until ``done()``; False at the deadline (None = no deadline) or on Ctrl-C."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while not done():
            if stop_on_interrupt and self.interrupted:
                return False
            if deadline is not None and time.monotonic() >= deadline:
                return False
            wait = 0.05 if deadline is None else min(0.05, max(deadline - time.monotonic(), 0.0))
            self.executor.spin_once(timeout_sec=wait)
        return True

    @contextlib.contextmanager
    def catch_sigint(self):
        """While active, Ctrl-C sets ``interrupted`` (twice: KeyboardInterrupt)."""
        def handler(signum, frame):
            if self.interrupted:
                raise KeyboardInterrupt
            self.interrupted = True

        try:
            previous = signal.signal(signal.SIGINT, handler)
        except ValueError:  # not the main thread: keep the default behaviour
            yield
            return
        try:
            yield
        finally:
            signal.signal(signal.SIGINT, previous)

    def _unavailable(self, kind: str, name: str) -> ClientError:
        leaf = name.rsplit("/", 1)[-1]
        if kind == "action":
            found = [n[: -len("/_action/send_goal")] for n, _ in self.node.get_service_names_and_types()
                     if n.endswith(f"/{leaf}/_action/send_goal")]
        else:
            found = [n for n, _ in self.node.get_service_names_and_types() if n.endswith("/" + leaf)]
        found = [n for n in found if n != name]
        hint = f"; {kind}s with that name: {', '.join(sorted(found))}" if found else \
            "; is armdyn_node running (same ROS_DOMAIN_ID), and is --node its full name?"
        return ClientError(EXIT_UNAVAILABLE, f"{kind} {name} not available after {self.timeout:g} s{hint}")

    def call(self, srv_type, name: str, request):
        """Call a service; ``ClientError(EXIT_UNAVAILABLE)`` when absent or silent."""
        client = self.node.create_client(srv_type, name)
        try:
            if not self.spin_until(client.service_is_ready, self.remaining()):
                raise self._unavailable("service", name)
            future = client.call_async(request)
            if not self.spin_until(future.done, self.timeout):
                client.remove_pending_request(future)
                raise ClientError(EXIT_UNAVAILABLE, f"service {name}: no answer within {self.timeout:g} s")
            return future.result()
        finally:
            self.node.destroy_client(client)

    def run_action(self, action_type, name: str, goal, on_feedback=None):
        """Send a goal and wait for its result; Ctrl-C cancels it (ClientError EXIT_CANCELLED).

        ``on_feedback(feedback_msg.feedback)`` is called for every feedback
        message.  Waiting for the server and for the goal's acceptance is
        bounded by ``timeout``; the result is waited for as long as feedback
        keeps coming (armdyn_node sends it at least every 0.1 s while it
        simulates), but not ``timeout`` s past the last one: then the node or
        the link is gone (``ClientError(EXIT_UNAVAILABLE)``).
        """
        client = ActionClient(self.node, action_type, name)
        last_heard = [time.monotonic()]

        def feedback(msg) -> None:
            last_heard[0] = time.monotonic()
            if on_feedback:
                on_feedback(msg.feedback)

        try:
            with self.catch_sigint():
                if not self.spin_until(client.server_is_ready, self.remaining()):
                    if self.interrupted:
                        raise ClientError(EXIT_CANCELLED, "interrupted")
                    raise self._unavailable("action", name)
                sent = client.send_goal_async(goal, feedback_callback=feedback)
                # after Ctrl-C here, still wait for the answer: an accepted goal must be cancelled
                if not self.spin_until(sent.done, self.timeout, stop_on_interrupt=False):
                    raise ClientError(EXIT_CANCELLED if self.interrupted else EXIT_UNAVAILABLE,
                                      f"action {name}: goal not answered within {self.timeout:g} s")
                handle = sent.result()
                if not handle.accepted:
                    raise ClientError(EXIT_FAILED, f"action {name}: goal rejected")
                result = handle.get_result_async()
                last_heard[0] = time.monotonic()
                silent = lambda: time.monotonic() - last_heard[0] >= self.timeout  # noqa: E731
                if not self.interrupted and self.spin_until(lambda: result.done() or silent(), None):
                    if result.done():
                        return result.result()
                    raise ClientError(EXIT_UNAVAILABLE, f"action {name}: no feedback or result "
                                      f"for {self.timeout:g} s (node stopped or network down?)")
                self._cancel_and_raise(handle, name)
        finally:
            client.destroy()

    def _cancel_and_raise(self, handle, name: str):
        cancel = handle.cancel_goal_async()
        if not self.spin_until(cancel.done, self.timeout, stop_on_interrupt=False):
            raise ClientError(EXIT_CANCELLED, f"action {name}: cancel requested, "
                              f"not acknowledged within {self.timeout:g} s")
        answer = cancel.result()
        if answer.return_code != 0 or not answer.goals_canceling:
            raise ClientError(EXIT_CANCELLED, f"action {name}: cancel refused "
                              f"(return code {answer.return_code}; the goal may have finished)")
        raise ClientError(EXIT_CANCELLED, f"action {name}: goal cancelled")

    # -------------------------------------------------------------- topics
    def topic_type(self, topic: str) -> str:
        """The single type of ``topic`` in the ROS graph (waits up to ``timeout``)."""
        found: list[str] = []

        def look() -> bool:
            found[:] = [t for name, types in self.node.get_topic_names_and_types()
                        if name == topic for t in types]
            return bool(found)

        if not self.spin_until(look, self.remaining()):
            raise ClientError(EXIT_UNAVAILABLE, f"topic {topic}: not in the ROS graph after "
                              f"{self.timeout:g} s (give --type to subscribe anyway)")
        if len(found) > 1:
            raise ClientError(EXIT_INPUT, f"topic {topic} has several types ({', '.join(found)}); "
                              "choose one with --type")
        return found[0]

    def subscriber_qos(self, topic: str) -> QoSProfile:
        """QoS compatible with every current publisher (best effort / transient local if any needs it)."""
        infos = self.node.get_publishers_info_by_topic(topic)
        qos = QoSProfile(depth=10)
        if any(i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for i in infos):
            qos.reliability = ReliabilityPolicy.BEST_EFFORT
        if infos and all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos):
            qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
        return qos

    def echo(self, topic: str, type_name: str, count: int, write) -> int:
        """Print messages of ``topic`` with ``write(dict)`` until ``count`` (0 = Ctrl-C)."""
        topic = self.node.resolve_topic_name(topic)
        msg_type = import_message_type(self.topic_type(topic) if type_name == "auto" else type_name)
        # one deadline for the type, the publishers and the first message (CLI --timeout)
        self.spin_until(lambda: bool(self.node.get_publishers_info_by_topic(topic)), self.remaining())
        received = []
        sub = self.node.create_subscription(msg_type, topic, received.append,
                                            self.subscriber_qos(topic))
        printed = 0
        try:
            with self.catch_sigint():
                if not self.spin_until(lambda: bool(received), self.remaining()):
                    if self.interrupted:
                        return EXIT_OK
                    raise ClientError(EXIT_UNAVAILABLE, f"topic {topic}: no message within "
                                      f"{self.timeout:g} s")
                while not self.interrupted:
                    while received and (count == 0 or printed < count):
                        write(message_to_dict(received.pop(0)))
                        printed += 1
                    if count and printed >= count:
                        break
                    self.spin_until(lambda: bool(received), None)
        finally:
            self.node.destroy_subscription(sub)
        return EXIT_OK


class ProgressBar:
    """Feedback callback drawing ``[#####-----]  42%  t = 0.420 s`` on ``stream`` (stderr).

    On a terminal the bar is redrawn in place; elsewhere (a log file) a line is
    written at every 10 % step.  Feedback travels apart from the result and may
    be overtaken by it, so ``close(final_time)`` draws the 100 % a succeeded
    goal reached even when its last feedback was not received.
    """

    def __init__(self, stream=None, width: int = 30):
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.width = width
        self.shown = -1

    def __call__(self, feedback) -> None:
        self.draw(float(feedback.progress), float(feedback.simulated_time))

    def draw(self, fraction: float, simulated_time: float) -> None:
        fraction = min(max(fraction, 0.0), 1.0)
        step = int(fraction * 100) if self.tty else int(fraction * 10) * 10
        if step == self.shown:
            return
        self.shown = step
        filled = int(round(fraction * self.width))
        bar = (f"[{'#' * filled}{'-' * (self.width - filled)}] {100 * fraction:3.0f}%  "
               f"t = {simulated_time:.4f} s")
        self.stream.write(("\r" + bar) if self.tty else (bar + "\n"))
        self.stream.flush()

    def close(self, final_time: float | None = None) -> None:
        """End the bar; ``final_time`` (s) = the goal succeeded after that simulated time."""
        if final_time is not None:
            self.draw(1.0, final_time)
        if self.shown >= 0 and self.tty:
            self.stream.write("\n")
        self.stream.flush()


# ------------------------------------------------------------------ output
def render_trajectory(traj: Trajectory, fmt: str, table_fields: list[str]) -> str:
    if fmt == "csv":
        return trajectory_to_csv(traj)
    if fmt == "yaml":
        return to_yaml(trajectory_to_dict(traj))
    return trajectory_table(traj, table_fields) + "\n"


def render_inverse_dynamics(resp, fmt: str) -> str:
    """Torques as table/yaml/csv; the table ends with the peak |τ| and the limit verdict."""
    traj = trajectory_from_msg(resp.torques)
    names = traj.joint_names
    if fmt == "csv":
        return render_trajectory(traj, fmt, ["effort"])
    verdict = {"within_limits": bool(resp.within_limits),
               "first_violation_index": int(resp.first_violation_index)}
    if fmt == "yaml":
        return to_yaml({"torques": trajectory_to_dict(traj),
                        "peak_effort": dict(zip(names, (float(x) for x in resp.peak_effort))),
                        **verdict})
    out = ["Joint torques tau (N m; N for prismatic joints)",
           render_trajectory(traj, "table", ["effort"]).rstrip(), "",
           format_table(["joint", "peak |tau|"], [[n, float(x)] for n, x in zip(names, resp.peak_effort)])]
    if resp.within_limits:
        out.append("within the URDF effort limits")
    else:
        k = int(resp.first_violation_index)
        when = f" (t = {format_number(float(traj.times[k]))} s)" if 0 <= k < len(traj.times) else ""
        out.append(f"EXCEEDS the URDF effort limits: first at point {k}{when}"
                   f"{violation_detail(resp.message)}")
    return "\n".join(out) + "\n"


#: the node's words for the first violation (services.DynamicsServices._summary)
_VIOLATION = re.compile(r"effort limit of (?P<joint>\S+) exceeded first at trajectory\.points\[\d+\]: "
                        r"\|tau\| = (?P<tau>\S+) > (?P<limit>\S+)")


def violation_detail(message: str) -> str:
    """``: <joint> |tau| = 943.2000 N m > 150.0000 N m`` from the node's answer ('' if absent)."""
    found = _VIOLATION.search(message or "")
    if not found:
        return ""
    tau, limit = (format_number(float(found[key])) for key in ("tau", "limit"))
    return f": {found['joint']} |tau| = {tau} > {limit} (N m, or N for a prismatic joint)"


def render_dynamics_terms(resp, fmt: str, state: JointStateData) -> str:
    """M, C, G, F, J, Λ, μ, p and the manipulability, as labelled tables or YAML."""
    names = list(resp.joint_names)
    n = len(names)
    cart = ["x", "y", "z", "rx", "ry", "rz"]  # linear, then angular
    mats = {
        "mass_matrix": (np.asarray(resp.mass_matrix).reshape(n, n), names, names),
        "coriolis_matrix": (np.asarray(resp.coriolis_matrix).reshape(n, n), names, names),
        "jacobian": (np.asarray(resp.jacobian).reshape(6, n), cart, names),
        "cartesian_inertia": (np.asarray(resp.cartesian_inertia).reshape(6, 6), cart, cart),
    }
    vectors = {key: np.asarray(getattr(resp, key), dtype=float)
               for key in ("gravity", "friction", "cartesian_coriolis", "cartesian_gravity",
                           "cartesian_friction")}
    manip = message_to_dict(resp.manipulability)
    if fmt == "yaml":
        doc = {"joint_names": names}
        doc.update({key: m.tolist() for key, (m, _, _) in mats.items()})
        doc.update({key: v.tolist() for key, v in vectors.items()})
        doc["manipulability"] = manip
        return to_yaml(doc)
    qd = dict(zip(state.names, state.velocity))
    cqd = mats["coriolis_matrix"][0] @ np.array([qd.get(j, 0.0) for j in names])
    sections = [
        ("Mass matrix M(q) (kg m^2, kg)", format_matrix(*mats["mass_matrix"])),
        ("Coriolis matrix C(q, qd) (N m s)", format_matrix(*mats["coriolis_matrix"])),
        ("Joint-space vectors (N m, N)", format_matrix(
            np.column_stack([vectors["gravity"], vectors["friction"], cqd]), names,
            ["G(q)", "F(qd)", "C(q,qd) qd"])),
        (f"Jacobian J of {manip['tip_frame'] or 'the frame'} (linear rows first, base axes)",
         format_matrix(*mats["jacobian"])),
        ("Operational-space inertia Lambda (kg, kg m^2)", format_matrix(*mats["cartesian_inertia"])),
        ("Operational-space forces (N, N m)", format_matrix(
            np.column_stack([vectors["cartesian_coriolis"], vectors["cartesian_gravity"],
                             vectors["cartesian_friction"]]), cart, ["mu", "p", "Jbar^T F"])),
        ("Manipulability", format_table(["measure", "value"], [
            ["kinematic index", float(manip["kinematic_index"])],
            ["dynamic index", float(manip["dynamic_index"])],
            ["near singular", str(manip["near_singular"])],
            ["tip position [m]", " ".join(format_number(float(v)) for v in manip["tip_position"].values())],
        ], "  ")),
    ]
    return "\n\n".join(f"{title}\n{body}" for title, body in sections) + "\n"
