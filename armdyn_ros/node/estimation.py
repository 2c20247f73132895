"""The node's ``estimation.*`` outputs: external torques, estimated wrench, collision state.

Runs in the live (joint_states) thread, only while ``estimation.enabled`` is
true (``LivePath.estimation`` is None otherwise, and the callback then does
not read the effort field at all).  Per accepted joint_states message:

* the ``effort`` field is read (``wire.live_io.message_effort``) and merged
  per joint like the positions (``LiveIO.model_effort``; while some joint has
  no effort yet, there is no estimate); ``LiveEstimation.update`` converts it
  (τ_meas = effort_scale·effort + effort_offset), runs the momentum observer
  and the collision detector on every message;
* when the outputs are due (``estimation.max_rate_hz`` by input stamps, 0 =
  every message): ``~/external_torques`` (sensor_msgs/JointState: model
  joints, position = q, effort = τ_ext; input stamp; frame_id = base frame)
  and ``~/estimated_wrench`` (geometry_msgs/WrenchStamped at
  ``estimation.frame`` ("" = tip frame) in its axes, BY the environment ON the
  robot: the ``~/external_wrench`` convention);
* ``~/collision`` (armdyn_interfaces/CollisionState) on every change of
  ``detected`` and at least every ``COLLISION_PERIOD`` s of input stamps.

A message whose effort is empty, shorter or longer than its names, or has
NaN/Inf in a model joint's effort gives no estimate: it is skipped with a
reason (``skipped.<reason>`` on /diagnostics: ``no_effort``,
``effort_length``, ``effort_non_finite``; logged once, then rarely), the
node's other outputs carry on.  An empty effort also restarts the observer
(no spike when efforts come back).
"""

from __future__ import annotations

import numpy as np
from armdyn_interfaces.msg import CollisionState
from builtin_interfaces.msg import Time

from ..core.estimation.live_estimation import EstimationSettings, LiveEstimation
from ..core.settings import DynamicsCache, ModelSnapshot
from ..wire.live_io import Rejected, message_effort
from ..wire.messages import JointStateWriter, WrenchWriter

COLLISION_PERIOD = 1.0   # s of input stamps between two ~/collision messages without a change


def estimation_key(settings: EstimationSettings) -> tuple:
    """What ``LiveEstimation.configure`` depends on, comparable (arrays as tuples)."""
    return (settings.frame, settings.damping, settings.max_rate_hz,
            tuple(np.asarray(settings.thresholds).tolist()),
            tuple(np.atleast_1d(settings.effort_scale).tolist()),
            tuple(np.atleast_1d(settings.effort_offset).tolist()))


def dynamics_key(snapshot: ModelSnapshot) -> tuple:
    """What the observer's model depends on (gravity, payload, friction), comparable."""
    s = snapshot.settings
    friction = s.friction
    coeffs = () if friction is None else tuple(
        tuple(np.asarray(getattr(friction, f)).tolist())
        for f in ("viscous", "coulomb", "static", "stribeck_velocity"))
    return (s.gravity, s.payload, coeffs)


class EstimationPublishers:
    """The node's three estimation publishers and its ``LiveStats`` (shared by every model)."""

    def __init__(self, torques, wrench, collision, stats):
        self.torques, self.wrench, self.collision, self.stats = torques, wrench, collision, stats


class EstimationPath:
    """Estimation of one model on the live thread (see module doc)."""

    def __init__(self, snapshot: ModelSnapshot, publishers: EstimationPublishers):
        robot = self.robot = snapshot.robot
        self.publishers = publishers
        self.cache = DynamicsCache()     # its own Dynamics: the pipeline's data stay untouched
        settings = snapshot.settings.estimation
        self.live = LiveEstimation(self.cache.get(snapshot), settings)
        self._key = estimation_key(settings)
        self._dynamics_key = dynamics_key(snapshot)
        self._writers(settings)
        self.collision_msg = CollisionState()
        self.collision_msg.joint_names = list(robot.joint_names)
        self._last_collision: float | None = None

    def _writers(self, settings: EstimationSettings) -> None:
        robot = self.robot
        self.frame = settings.frame or robot.tip_frame
        self.torques_writer = JointStateWriter(robot, robot.base_frame, velocity=False)
        self.wrench_writer = WrenchWriter(self.frame)
        self.thresholds = np.asarray(settings.thresholds, dtype=float).tolist()

    def apply(self, snapshot: ModelSnapshot) -> None:
        """New settings (same robot): a new gain carries on; other estimation settings
        reconfigure (the observer restarts); a new gravity, payload or friction restarts it."""
        dynamics = self.cache.get(snapshot)
        settings = snapshot.settings.estimation
        key = estimation_key(settings)
        if key != self._key:
            self.live.configure(settings)
            self._writers(settings)
            self._key = key
            self._last_collision = None
        elif settings.gain != self.live.settings.gain:
            self.live.observer.set_gain(settings.gain)
            self.live.settings = settings
        new_dynamics = dynamics_key(snapshot)
        if new_dynamics != self._dynamics_key:
            self._dynamics_key = new_dynamics
            self.live.dynamics = dynamics
            self.live.refresh()

    def update(self, msg, io, sec: int, nanosec: int, t: float) -> None:
        """One accepted joint_states message (``io`` holds its q and q̇ in model order)."""
        stats = self.publishers.stats
        try:
            effort = message_effort(msg)
        except Rejected as exc:
            stats.skip(exc.reason, str(exc))
            return
        try:   # merged per joint, as the positions (several drivers on one topic)
            model_effort = io.model_effort(effort)
        except Rejected as exc:
            stats.skip(exc.reason, str(exc))
            return
        live = self.live
        try:
            due = live.update(t, io.q, io.v, model_effort)
        except ValueError as exc:
            stats.skip("effort_non_finite", f"joint_states: {exc}")
            return
        out = live.outputs
        if out.skipped:
            stats.skip("no_effort", f"{out.skipped} (no estimate; the observer restarts "
                                    "when efforts come)")
            return
        pubs = self.publishers
        if due:
            pubs.torques.publish(self.torques_writer.serialized(sec, nanosec, io.q, None,
                                                                out.external_torques))
            pubs.wrench.publish(self.wrench_writer.serialized(sec, nanosec, out.wrench))
        last = self._last_collision
        if (out.detection_changed or last is None or t < last
                or t - last >= COLLISION_PERIOD - 1e-9):
            self._last_collision = t
            self.publish_collision(sec, nanosec)

    def publish_collision(self, sec: int, nanosec: int) -> None:
        out = self.live.outputs
        msg = self.collision_msg
        msg.header.stamp = Time(sec=sec, nanosec=nanosec)
        msg.header.frame_id = self.robot.base_frame
        msg.detected = bool(out.detected)
        msg.external_torques = out.external_torques.tolist()
        msg.thresholds = self.thresholds
        msg.over_threshold = list(out.over_threshold)
        self.publishers.collision.publish(msg)

    def diagnostics(self) -> list[tuple[str, str]]:
        """(key, value) pairs for the estimation status of /diagnostics."""
        observer = self.live.observer
        out = self.live.outputs
        return [("observer_initialized", str(observer.initialized).lower()),
                ("restart_reason", observer.restart_reason or "none"),
                ("restarts", str(observer.restarts)),
                ("detected", str(bool(out.detected)).lower()),
                ("over_threshold", ", ".join(out.over_threshold)),
                ("estimation_frame", self.frame)]
