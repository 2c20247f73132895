"""The robot model of one executable (armdyn_node or armdyn_sim): input, reload, generation, snapshot.

The model comes from the ``robot_description`` parameter, else ``urdf_path``
(resolved by ``config.resolve_urdf_path``), else the ``robot_description``
topic (std_msgs/String, reliable, transient local, depth 1; every new
message replaces the model).  A model is built with the ``base_frame``,
``tip_frame`` and ``joints`` parameters and adopted by ``NodeParameters``
(friction parameters declared for its joints, every setting checked);
``ValueError`` naming the cause leaves the previous model in force.

What is in force is one immutable ``core.settings.ModelSnapshot`` (robot +
settings + generation + source), replaced by reference: at every new model
and every accepted parameter change, ``generation`` grows by one.  The
robot is held only here (``snapshot().robot``); the parameters read it from
this source.
"""

from __future__ import annotations

from typing import Callable

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from ..core import RobotModel
from ..core.settings import ModelSnapshot, Settings
from .params import NodeParameters

#: QoS of the robot_description topic (as robot_state_publisher offers it)
DESCRIPTION_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)


class ModelSource:
    """Declares the parameters on ``node`` and keeps the ``ModelSnapshot`` in force.

    ``on_model(snapshot)`` runs after a new model was adopted (a ``ValueError``
    from it propagates to whoever loaded the model); ``on_settings(snapshot)``
    after an accepted parameter change (same robot), in the thread that set
    the parameters.  Both run under ``params.lock``.
    """

    def __init__(self, node: Node, on_model: Callable[[ModelSnapshot], None] = lambda s: None,
                 on_settings: Callable[[ModelSnapshot], None] = lambda s: None,
                 estimation: bool = False):
        self.node = node
        self._on_model = on_model
        self._on_settings_hook = on_settings
        #: the snapshot in force (None while waiting for robot_description); replaced, never changed
        self.current: ModelSnapshot | None = None
        self._generation = 0
        self.description_sub = None
        self.params = NodeParameters(node, self._on_settings, lambda: self.robot,
                                     estimation=estimation)

    # ------------------------------------------------------------ reading
    def snapshot(self) -> ModelSnapshot | None:
        """The model and settings in force (None while waiting for robot_description)."""
        return self.current

    @property
    def robot(self) -> RobotModel | None:
        snapshot = self.current
        return None if snapshot is None else snapshot.robot

    # ------------------------------------------------------------ loading
    def start(self, wrap: Callable = lambda callback: callback, event_callbacks=None) -> bool:
        """Load the startup model; without one, subscribe to the topic. True if a model loaded.

        ``wrap`` wraps the topic callback (e.g. the node's error guard);
        ``event_callbacks`` go to the subscription.  ``ValueError`` from a bad
        startup model.
        """
        startup = self.params.startup_urdf()
        if startup is not None:
            self.load(*startup)
            return True
        self.description_sub = self.node.create_subscription(
            String, "robot_description", wrap(self._on_description), DESCRIPTION_QOS,
            event_callbacks=event_callbacks)
        return False

    def load(self, xml: str, source: str) -> ModelSnapshot:
        """Build, check and adopt a model; ``ValueError`` naming the cause leaves the old one."""
        robot = self.params.build_model(xml)
        with self.params.lock:
            settings = self.params.adopt_model(robot)
            snapshot = self._publish(robot, settings, source)
            self._on_model(snapshot)
        for warning in robot.summary.warnings:   # e.g. an inertia breaking the triangle inequality
            self.node.get_logger().warning(f"robot model from {source}: {warning}")
        return snapshot

    def _on_description(self, msg: String) -> None:
        try:
            self.load(msg.data, "topic robot_description")
        except ValueError as exc:
            keep = ("keeping the previous model" if self.current is not None
                    else "still waiting for a valid one")
            self.node.get_logger().error(f"rejected the robot_description message: {exc}; {keep}")

    def _on_settings(self, settings: Settings) -> None:
        """After an accepted parameter change (called under the parameter lock)."""
        snapshot = self.current
        if snapshot is None:
            return
        self._on_settings_hook(self._publish(snapshot.robot, settings, snapshot.source))

    def _publish(self, robot: RobotModel, settings: Settings, source: str) -> ModelSnapshot:
        self._generation += 1
        self.current = ModelSnapshot(robot, settings, self._generation, source)
        return self.current
