"""armdyn_node: live joint torques, gravity torques, base wrench and manipulability (docs/interfaces.md).

Threads and executors (each thread owns its own core ``Dynamics``, since
Pinocchio ``Data`` is not thread-safe; all share one immutable ``RobotModel``):

* the **live path** — this node (``joint_states``, ``~/external_wrench``,
  ``robot_description``, parameters, the outputs and /diagnostics) — runs in
  the main thread on ``rclpy.experimental.EventsExecutor``, driven by a
  loop of ``spin_until_future_complete(<never done>, timeout_sec=0.1)``
  (``ros.spin.spin_live``);
* the **services** and the action are this node's own (created on its handle:
  they remap with ``-r`` like its topics and ``ros2 node info`` lists them),
  but they are served by a ``MultiThreadedExecutor`` in a background thread
  (``ServicesHost``), so a long request never delays the live outputs.  That
  executor needs a node to wait on: a hidden helper node ``_<name>_services``
  (a leading underscore hides it from ``ros2 node list`` and ``ros2 param list``;
  no parameter services, no global arguments) lists them as its own
  (``ServicesNode``), and this node leaves them out of what its executor waits
  on (``ArmDynNode.services``).

Settings reach both threads as immutable ``ModelSnapshot`` objects (model +
settings + generation) swapped by reference; each thread reconfigures its
own ``Dynamics`` when it sees a new generation.

Services: ``ServicesHost`` creates ``DynamicsServices``, ``SimulationServices``
and ``PlanningServices``, each as ``Class(host, state_provider)`` with ``host``
the ``ServicesHost`` (``.node`` the services node, whose ``create_service``
creates the service on the main node; ``.action_node`` what an rclpy
``ActionServer`` takes as its node for the same; ``.service_name(suffix)``
the main node's private name for a service, ``.action_name(suffix)`` for an
action, remapped) and
``state_provider()`` returning the current ``ModelSnapshot`` or None (each
keeps its own ``Dynamics`` with a ``DynamicsCache``).

QoS: ``joint_states`` keep-last ``JOINT_STATES_DEPTH`` (1000), best effort by
default (``qos.joint_states``; receives from reliable and best-effort
publishers alike); ``robot_description`` reliable, transient local, depth 1;
``~/external_wrench`` reliable by default (``qos.external_wrench``: a
wrench applies until replaced, so one sent once must not be lost), depth 10;
outputs reliable, depth 10.
Incompatible-QoS events are logged.

Hot path: ``joint_states`` is a raw subscription (the callback gets the
serialised bytes; it also accepts a JointState object) and the three
per-message outputs are published as bytes patched into templates, one call
each way (``wire.live_io.LiveIO``: the C kernel ``_native_live_io`` when built,
else ``wire.messages``' ``read_serialized`` and ``serialized``) and handed to
rclpy's ``publish_raw``, because rclpy's Python message conversion costs more
than the dynamics; bytes that do not deserialise as a JointState are rejected
with reason ``malformed``.  NaN/Inf in τ, G or the base wrench (each value
checked, not their sum) rejects the message as ``non_finite_result``.
benchmarks/bench_node.py measures the path against a bare rclpy echo node
(docs/performance.md).

Estimation (``estimation.enabled``, off by default): ``LivePath.estimation``
is an ``estimation.EstimationPath`` (its own ``Dynamics``) while enabled,
else None; the callback then does one attribute test per message and never
reads the effort field.  Enabled, the effort is read from the same bytes
after the three outputs are published, and ~/external_torques,
~/estimated_wrench and ~/collision follow (node/estimation.py); these three
topics exist only while estimation is enabled (``_estimation_topics``).
``~/identify_payload`` runs on the services thread (node/payload_service.py)
and reads the live buffer through ``live_estimation()``.

Decisions documented here: an empty ``velocity`` array in joint_states means
zero velocity (the q̈ estimate is then fed zeros); NaN/Inf only rejects a message when it is
in a model joint's value; ~/manipulability is rate-limited by input stamps
(messages with a zero stamp use the node clock);
~/manipulability and the markers are computed only when due and subscribed; the
latest ~/external_wrench applies until replaced (publish zeros to clear it; an
invalid one is rejected and the previous one stays); an empty wrench
frame_id means the tip frame.
"""

from __future__ import annotations

import threading
from time import perf_counter

import numpy as np
from armdyn_interfaces.msg import CollisionState
from armdyn_interfaces.msg import Manipulability as ManipulabilityMsg
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

from ..wire.messages import Ignored, Rejected, external_wrench, fill_manipulability
from ..core import LivePipeline
from .diagnostics import WATCHDOG_PERIOD, LiveStats, node_clock
from .estimation import EstimationPath, EstimationPublishers
from .payload_service import PayloadService
from ..wire.live_io import LiveIO
from .markers import MarkerBuilder
from .whole_robot import MIMIC_TOLERANCE, ManipulabilityFrames, arms_log
from ..core.settings import DynamicsCache, ModelSnapshot, Settings
from ..ros.graph_checks import warn_if_name_taken
from ..ros.model_source import ModelSource
from ..ros.spin import run_main
from .services import DynamicsServices
from .simulation_services import SimulationServices
from .planning_services import PlanningServices

JOINT_STATES_DEPTH = 1000  # 1 s at 1 kHz: rides out GIL stalls while a large request is (de)serialised
OUTPUT_DEPTH = 10
#: ~/collision: a late subscriber gets the current state
COLLISION_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)


class LivePath:
    """What the joint_states callback needs for one model, prepared once (buffers, messages)."""

    def __init__(self, snapshot: ModelSnapshot, estimation: EstimationPublishers):
        robot = self.robot = snapshot.robot
        self.estimation_publishers = estimation
        #: the estimation outputs while ``estimation.enabled`` (None: effort never read)
        self.estimation: EstimationPath | None = None
        base = robot.base_frame
        self.cache = DynamicsCache()
        # joint_states in (merged per joint), the three per-input outputs out
        self.io = LiveIO(robot, max_age=snapshot.settings.joint_states_max_age)
        self.frames = ManipulabilityFrames(robot, ManipulabilityMsg, MarkerBuilder)
        self.limits = self.io.limits
        self.wrenches: list = []
        self.last_manipulability: float | None = None
        self._acc_key = None
        self.apply(snapshot)

    def apply(self, snapshot: ModelSnapshot) -> None:
        """Take the snapshot's settings (same robot); rebuilds q̈ estimation only if it changed."""
        settings: Settings = snapshot.settings
        dynamics = self.cache.get(snapshot)
        key = (settings.acceleration_mode, settings.filter_cutoff_hz)
        if key != self._acc_key:
            self.pipeline = LivePipeline(dynamics, *key)
            self.pipeline.set_external_wrenches(self.wrenches)
            self._acc_key = key
        else:
            self.pipeline.refresh()
        self.settings = settings
        self.io.merge.max_age = settings.joint_states_max_age
        self.frames.use(settings.manipulability_frames)
        self.period = 1.0 / settings.max_rate_hz if settings.max_rate_hz > 0.0 else 0.0
        self.generation = snapshot.generation
        stats = self.estimation_publishers.stats
        if settings.estimation_enabled and settings.estimation is not None:
            if self.estimation is None:
                self.estimation = EstimationPath(snapshot, self.estimation_publishers)
            else:
                self.estimation.apply(snapshot)
            stats.estimation = self.estimation.diagnostics
        else:
            self.estimation = None
            stats.estimation = None

    def set_wrenches(self, wrenches: list) -> None:
        self.wrenches = wrenches
        self.pipeline.set_external_wrenches(wrenches)

    def manipulability_due(self, t: float) -> bool:
        last = self.last_manipulability
        if last is None or t < last or t - last >= self.period - 1e-9:
            self.last_manipulability = t
            return True
        return False


class ServicesNode(Node):
    """The hidden node the services' executor waits on; its services are the main node's.

    ``create_service`` creates the service on ``main`` (its names, remaps and
    graph entry) and lists it here instead of there (``main.hosted``), so this
    node's executor serves it; ``destroy_service`` undoes that.
    """

    def __init__(self, main: "ArmDynNode"):
        super().__init__(f"_{main.get_name()}_services", namespace=main.get_namespace(),
                         context=main.context, use_global_arguments=False,
                         start_parameter_services=False)
        self.main = main

    def create_service(self, srv_type, srv_name, callback, **kwargs):
        kwargs.setdefault("callback_group", self.default_callback_group)
        # (the services are made in ArmDynNode.__init__, before its executor exists)
        service = self.main.create_service(srv_type, srv_name, callback, **kwargs)
        self.main.hosted.append(service)
        self._wake_executor()
        return service

    def destroy_service(self, service) -> bool:
        if service in self.main.hosted:
            self.main.hosted.remove(service)
            return self.main.destroy_service(service)
        return super().destroy_service(service)

    @property
    def services(self):
        yield from super().services
        yield from self.main.hosted


class ActionNode:
    """What an rclpy ``ActionServer`` uses of its node: the main node's handle and clock
    (names, remaps, graph entry), the services node's waitables and executor."""

    def __init__(self, main: Node, services: Node):
        self.handle = main.handle
        self.context = services.context
        self._main = main
        self._services = services

    def get_clock(self):
        return self._main.get_clock()

    def get_logger(self):
        return self._main.get_logger()

    @property
    def default_callback_group(self):
        return self._services.default_callback_group

    @property
    def executor(self):
        return self._services.executor

    def add_waitable(self, waitable) -> None:
        self._services.add_waitable(waitable)

    def remove_waitable(self, waitable) -> None:
        self._services.remove_waitable(waitable)


class ServicesHost:
    """The services node, its executor and background thread (see module doc for the hook)."""

    def __init__(self, main: "ArmDynNode"):
        self.main_name = main.get_fully_qualified_name()
        self.node = ServicesNode(main)
        self.action_node = ActionNode(main, self.node)
        self.services = DynamicsServices(self, main.snapshot)
        self.payload = PayloadService(self, main)
        self.simulation = SimulationServices(self, main.snapshot)   # close() ends a running one
        self.planning = PlanningServices(self, main.snapshot)
        self.executor = MultiThreadedExecutor(num_threads=2, context=main.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._stopped = Future()   # done in stop(): ends the executor's wait at once
        self.thread = threading.Thread(target=self._spin, name="armdyn_services", daemon=True)
        self.thread.start()

    def service_name(self, suffix: str) -> str:
        return f"{self.main_name}/{suffix}"

    def action_name(self, suffix: str) -> str:
        """The main node's private action name with its ``-r`` remap rules applied.

        (rcl_action does not apply the node's remap rules to an action's name; as
        a topic name, ``~/simulate:=/x`` and ``/ns/armdyn/simulate:=/x`` rules match.)
        """
        return self.node.main.resolve_topic_name(self.service_name(suffix))

    def _spin(self) -> None:
        """Serve until ``stop()`` or shutdown.

        One ``spin_until_future_complete`` on a future that ``stop()`` completes
        (which wakes the executor), not a ``spin_once`` poll, which would
        rebuild the wait set at every poll in an idle node.
        """
        try:
            while not self._stop.is_set() and self.node.context.ok():
                self.executor.spin_until_future_complete(self._stopped)
        except ExternalShutdownException:
            pass
        except Exception:
            # stop() gave up waiting for a long callback and tore the node down under it
            if not (self._stop.is_set() or not self.node.context.ok()):
                raise

    def stop(self) -> None:
        self.simulation.close()
        self._stop.set()
        if not self._stopped.done():
            self._stopped.set_result(True)
        self.thread.join(timeout=5.0)
        self.executor.shutdown(timeout_sec=1.0)
        for service in list(self.node.main.hosted):
            self.node.destroy_service(service)
        self.node.destroy_node()


class ArmDynNode(Node):
    """The dynamics node; construction fails with ``ValueError`` naming the cause of a bad setup."""

    def __init__(self, node_name: str = "armdyn", **kwargs):
        super().__init__(node_name, **kwargs)
        self._live: LivePath | None = None
        #: services created on this node but served by ``ServicesHost`` (see ``services``)
        self.hosted: list = []
        self._wrench_msg: WrenchStamped | None = None
        self.services_host: ServicesHost | None = None
        self._publish_lock = threading.Lock()   # see _create_outputs
        log = self.get_logger()
        self.stats = LiveStats(log, node_clock(self))   # rates, staleness: the node's clock
        try:
            self.model = ModelSource(self, on_model=self._on_model,
                                     on_settings=self._estimation_topics, estimation=True)
            self.params = self.model.params
            self._create_outputs()
            if not self.model.start(self._guarded, self._sub_events("robot_description")):
                log.info(f"waiting for the robot model on topic "
                         f"{self.model.description_sub.topic_name} (std_msgs/String, transient local)")
            self._create_inputs()
            rate = self.params.value("diagnostics.rate_hz")
            self._diag_timer = self.create_timer(1.0 / rate, self._guarded(self._publish_diagnostics))
            self._watchdog = self.create_timer(WATCHDOG_PERIOD, self._guarded(self._check_input))
            self.services_host = ServicesHost(self)
            warn_if_name_taken(self)   # a few looks after discovery: two nodes with one name
        except BaseException:
            self._teardown()
            super().destroy_node()
            raise

    @property
    def services(self):
        """This node's services but those ``ServicesHost`` serves (what this node's executor takes)."""
        hosted = self.hosted
        return (s for s in super().services if s not in hosted)

    # ------------------------------------------------------------- wiring
    def _sub_events(self, topic: str) -> SubscriptionEventCallbacks:
        log = self.get_logger()
        return SubscriptionEventCallbacks(incompatible_qos=lambda info: log.warning(
            f"{topic}: a publisher has incompatible QoS (policy {info.last_policy_kind}, "
            f"{info.total_count} in total); its messages are not received"))

    def _pub_events(self, topic: str) -> PublisherEventCallbacks:
        log = self.get_logger()
        return PublisherEventCallbacks(incompatible_qos=lambda info: log.warning(
            f"{topic}: a subscriber requests incompatible QoS (policy {info.last_policy_kind})"))

    def _output(self, kind, name: str, qos=OUTPUT_DEPTH):
        return self.create_publisher(kind, name, qos, event_callbacks=self._pub_events(name))

    def _create_outputs(self) -> None:
        pub = self._output
        self._pub_torques = pub(JointState, "~/joint_torques")
        self._pub_gravity = pub(JointState, "~/gravity_torques")
        self._pub_wrench = pub(WrenchStamped, "~/base_wrench")
        self._pub_manipulability = pub(ManipulabilityMsg, "~/manipulability")
        self._pub_markers = pub(MarkerArray, "~/manipulability_markers")
        self._pub_diagnostics = pub(DiagnosticArray, "/diagnostics")
        # created while estimation.enabled (_estimation_topics)
        self._estimation_publishers = EstimationPublishers(None, None, None, self.stats)
        # the live outputs' bytes go straight to rclpy's C++ publish_raw (what Publisher.publish
        # calls for bytes, without its Python frame, isinstance checks and handle context);
        # the lock keeps destroy_node from another thread off them
        self._publish_raw = tuple(p.handle.publish_raw
                                  for p in (self._pub_torques, self._pub_gravity, self._pub_wrench))

    def _reliability(self, name: str) -> ReliabilityPolicy:
        """The reliability chosen by the ``qos.<name>`` parameter."""
        return (ReliabilityPolicy.RELIABLE if self.params.value(f"qos.{name}") == "reliable"
                else ReliabilityPolicy.BEST_EFFORT)

    def _create_inputs(self) -> None:
        self._joint_sub = self.create_subscription(   # raw: bytes, see _on_joint_state
            JointState, "joint_states", self._on_joint_state,   # guarded itself
            QoSProfile(depth=JOINT_STATES_DEPTH, history=HistoryPolicy.KEEP_LAST,
                       reliability=self._reliability("joint_states")),
            event_callbacks=self._sub_events("joint_states"), raw=True)
        self._wrench_sub = self.create_subscription(
            WrenchStamped, "~/external_wrench", self._guarded(self._on_external_wrench),
            QoSProfile(depth=10, reliability=self._reliability("external_wrench")),
            event_callbacks=self._sub_events("external_wrench"))

    def _teardown(self) -> None:
        if self.services_host is not None:
            self.services_host.stop()
            self.services_host = None

    def destroy_node(self) -> None:
        self._teardown()
        with self._publish_lock:   # not while the live callback publishes (_create_outputs)
            super().destroy_node()

    # -------------------------------------------------------------- model
    def snapshot(self) -> ModelSnapshot | None:
        """The model and settings in force (None while waiting for robot_description)."""
        return self.model.snapshot()

    def _on_model(self, snapshot: ModelSnapshot) -> None:
        robot = snapshot.robot
        self.stats.model_ready = True
        self._estimation_topics(snapshot)
        self.get_logger().info(
            f"robot model '{robot.name}' from {snapshot.source}: {robot.n} joints "
            f"[{', '.join(robot.joint_names)}], base_frame {robot.base_frame}, "
            f"tip_frame {robot.tip_frame} ({robot.tip_reason}), total mass {robot.total_mass:.3f} kg"
            + arms_log(robot))

    def _estimation_topics(self, snapshot: ModelSnapshot) -> None:
        """~/external_torques, ~/estimated_wrench and ~/collision exist while estimation.enabled.

        Called with every new model and accepted parameter change, in the thread
        that made it (the live thread when set through the parameter services);
        the live path stops using them at its next message (a new generation).
        """
        pubs = self._estimation_publishers
        enabled = snapshot.settings.estimation_enabled
        if enabled and pubs.torques is None:
            pubs.torques = self._output(JointState, "~/external_torques")
            pubs.wrench = self._output(WrenchStamped, "~/estimated_wrench")
            pubs.collision = self._output(CollisionState, "~/collision", COLLISION_QOS)
        elif not enabled and pubs.torques is not None:
            old = (pubs.torques, pubs.wrench, pubs.collision)
            pubs.torques = pubs.wrench = pubs.collision = None
            for publisher in old:
                self.destroy_publisher(publisher)

    def _live_path(self, snapshot: ModelSnapshot) -> LivePath:
        live = self._live
        if live is None or live.robot is not snapshot.robot:
            live = LivePath(snapshot, self._estimation_publishers)
            self.stats.set_model(snapshot.robot.joint_names)
            if self._wrench_msg is not None:
                self._apply_wrench(live, self._wrench_msg, new_model=True)
            self._live = live
        else:
            live.apply(snapshot)
        return live

    def live_estimation(self):
        """The running ``LiveEstimation`` (its buffer, for ~/identify_payload), or None."""
        live = self._live
        path = None if live is None else live.estimation
        return None if path is None else path.live

    # ----------------------------------------------------------- live path
    def _guarded(self, callback):
        """``callback`` that never raises: an unexpected exception is counted and logged once."""
        def run(*args):
            try:
                callback(*args)
            except Exception as exc:  # keep the node running whatever happens in one message
                self._internal_error(callback.__name__, exc)
        return run

    def _internal_error(self, where: str, exc: Exception) -> None:
        self.stats.reject(f"internal_error_{type(exc).__name__}",
                          f"{where}: {type(exc).__name__}: {exc}")

    def _on_joint_state(self, msg: bytes | JointState) -> None:
        """One joint_states message: serialised (the raw subscription) or a JointState.

        The hot path: rclpy's Python message conversion costs more than the
        dynamics, so the input is read from its bytes and the three outputs
        are published as bytes patched into templates, each in one call of
        ``LiveIO`` (the C kernel ``_native_live_io`` when built; live_io module
        doc); no logging, no clock reading (unless the stamp is zero), no
        allocation that can be prepared once.  Guarded as ``_guarded`` does,
        without its extra call per message.
        """
        start = perf_counter()
        stats = self.stats
        stats.received += 1
        try:
            snapshot = self.model.current
            if snapshot is None:
                stats.reject("no_model", "joint_states before any robot model was loaded")
                return
            live = self._live
            if live is None or live.generation != snapshot.generation:
                live = self._live_path(snapshot)
            io = live.io
            stamp = io.fast_read(msg)
            if stamp is None:
                try:
                    stamp = io.read_python(msg)
                except Ignored:   # another driver's joints only
                    stats.ignored += 1
                    return
                except Rejected as exc:
                    stats.reject(exc.reason, str(exc))
                    return
            sec, nanosec, t = stamp
            layout = io.layout
            if layout.followers.size:   # mimic joints named: ignored, counted when they disagree
                stats.mimic_disagreements += layout.disagreeing(io.q, io.follower_q,
                                                                MIMIC_TOLERANCE)
            now = t
            if t <= 0.0:   # unstamped: the node's clock, also as its joints' stamp in the merge
                now = self.get_clock().now().nanoseconds * 1e-9
                io.merge.restamp(layout.joints, now)
            if not layout.full:   # some joints only: the others' last values, if fresh enough
                merge = io.merge
                if not merge.fresh(now):
                    stats.withhold(merge, now)
                    return
            tau, gravity, wrench, _ = live.pipeline.compute(io.q, io.v, t, layout.joints)
            out = io.patch(sec, nanosec, tau, gravity, wrench)
            if out is None:
                live.pipeline.estimator.reset()
                stats.reject("non_finite_result", "joint_states gave non-finite torques (values too large)")
                return
            torques, gravity_out, wrench_out, over = out
            self._publish_outputs(io.serialized, torques, gravity_out, wrench_out)
            if over:
                stats.over_limit(np.abs(tau) > live.limits)
            estimation = live.estimation
            if estimation is not None:
                estimation.update(msg, io, sec, nanosec, t)
            if t <= 0.0:
                t = self.get_clock().now().nanoseconds * 1e-9
            if live.manipulability_due(t):
                self._publish_manipulability(live, Time(sec=sec, nanosec=nanosec))
            stats.accepted += 1
            stats.latency(perf_counter() - start)
        except Exception as exc:  # keep the node running whatever happens in one message
            self._internal_error("_on_joint_state", exc)

    def _publish_outputs(self, serialized: bool, torques, gravity, wrench) -> None:
        """The three per-message outputs: bytes to ``publish_raw``, else typed messages.

        (Its own function so that a profile can tell DDS writes from the callback.)
        """
        if serialized:
            raw_torques, raw_gravity, raw_wrench = self._publish_raw
            with self._publish_lock:
                raw_torques(torques)
                raw_gravity(gravity)
                raw_wrench(wrench)
        else:   # typed messages (a writer without a template)
            self._pub_torques.publish(torques)
            self._pub_gravity.publish(gravity)
            self._pub_wrench.publish(wrench)

    def _publish_manipulability(self, live: LivePath, stamp) -> None:
        """Compute and publish manipulability and markers (one message and four markers per
        frame of ``manipulability.frames``), each only if someone subscribes."""
        to_msg = self._pub_manipulability.get_subscription_count() > 0
        to_markers = self._pub_markers.get_subscription_count() > 0
        if not (to_msg or to_markers):
            return
        frames = live.frames
        results = live.pipeline.manipulability(live.settings.torque_weighting, frames.ids)
        robot = live.robot
        drawn = False
        for result, name, msg, markers in zip(results, frames.names, frames.messages,
                                              frames.markers):
            values = np.concatenate([result.tip_position, result.velocity.eigenvalues,
                                     result.acceleration.eigenvalues, result.inertia.eigenvalues,
                                     [result.kinematic_index, result.dynamic_index]])
            if not np.isfinite(values).all():
                continue
            if to_msg:
                self._pub_manipulability.publish(fill_manipulability(
                    msg, result, stamp, robot.base_frame, name))
            if to_markers:
                markers.update(result, stamp)
                drawn = True
        if drawn:
            self._pub_markers.publish(frames.marker_array)

    def _apply_wrench(self, live: LivePath, msg: WrenchStamped, new_model: bool = False) -> None:
        """Use ``msg`` from now on; a bad one is ignored (the previous wrench stays)."""
        try:
            wrench = external_wrench(msg, live.robot)
        except ValueError as exc:
            if new_model:
                live.set_wrenches([])
                exc = f"{exc} (for the new model; the external wrench is cleared)"
            self.stats.reject("external_wrench", str(exc))
            return
        live.set_wrenches([wrench] if any(wrench.wrench) else [])

    def _on_external_wrench(self, msg: WrenchStamped) -> None:
        self._wrench_msg = msg
        snapshot = self.model.current
        if snapshot is None:
            return
        live = self._live
        if live is None or live.generation != snapshot.generation:
            live = self._live_path(snapshot)
        self._apply_wrench(live, msg)

    def _diagnostics_args(self) -> tuple:
        snapshot = self.model.current
        return (self.get_fully_qualified_name(), snapshot.robot.name if snapshot is not None else "",
                self.get_clock().now().to_msg(), self._joint_sub.get_publisher_count())

    def _publish_diagnostics(self) -> None:
        self._pub_diagnostics.publish(self.stats.report(*self._diagnostics_args()))

    def _check_input(self) -> None:
        """Publish the input status at once when joint_states has just stopped or resumed."""
        if self.stats.check_stale(self.stats.now()):
            self._pub_diagnostics.publish(self.stats.input_report(*self._diagnostics_args()))


def main(args=None) -> int:
    """Console entry point ``armdyn_node``."""
    return run_main(ArmDynNode, "armdyn_node", args)


if __name__ == "__main__":
    raise SystemExit(main())
