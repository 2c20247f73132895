"""Parameters of armdyn_node: declarations, validation, model loading, settings → core objects.

Every parameter is declared with a descriptor (description with units,
``read_only`` for the model, joints, frames, QoS, ranges for scalars).  An
on-set callback checks each change against the current values and model —
sizes of arrays, NaN, negative friction, payload inertia, unknown
``payload.frame`` or enum strings — and rejects it with a reason, keeping
the old value.  Accepted changes become a new immutable ``Settings``; the
node publishes ``ModelSnapshot`` (robot + settings + generation) objects and
each thread keeps its own ``Dynamics`` in step with them (``DynamicsCache``),
so a change is applied by the thread that computes, between two messages.

Friction parameters ``friction.<joint>.viscous`` [N·m·s/rad],
``.coulomb`` [N·m], ``.static`` [N·m], ``.stribeck_velocity`` [rad/s] are
declared per model joint once the model is known (defaults from the URDF
``<dynamics>``: viscous = damping, coulomb = static = friction, else 0;
YAML/command-line values override).

Payload inertia: all zeros (a point mass) or positive definite and obeying
the triangle inequality of principal moments; anything else is rejected.
"""

from __future__ import annotations

import os
import sys
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterUninitializedException)
from rclpy.parameter import Parameter

from .core import Dynamics, FrictionModel, Payload, RobotModel, read_urdf_file
from .core.simulation import INTEGRATORS

ACCELERATION_MODES = ("differentiate", "zero")
TORQUE_WEIGHTINGS = ("none", "effort_limits")
QOS_CHOICES = ("reliable", "best_effort")
FRICTION_FIELDS = FrictionModel.FIELDS
FRICTION_UNITS = {"viscous": "N m s/rad (N s/m)", "coulomb": "N m (N)",
                  "static": "N m (N), breakaway", "stribeck_velocity": "rad/s (m/s)"}
BIG = 1e6


@dataclass(frozen=True)
class Spec:
    """One parameter: default value, description (with units) and constraints."""

    name: str
    default: object
    description: str
    read_only: bool = False
    float_range: tuple | None = None
    int_range: tuple | None = None
    choices: tuple | None = None
    size: int | None = None
    dynamic: bool = False

    def descriptor(self) -> ParameterDescriptor:
        text = self.description
        if self.choices:
            text += f" (one of: {', '.join(self.choices)})"
        desc = ParameterDescriptor(description=text, read_only=self.read_only,
                                   dynamic_typing=self.dynamic)
        if self.float_range:
            desc.floating_point_range = [FloatingPointRange(
                from_value=float(self.float_range[0]), to_value=float(self.float_range[1]))]
        if self.int_range:
            desc.integer_range = [IntegerRange(
                from_value=int(self.int_range[0]), to_value=int(self.int_range[1]), step=1)]
        if self.size:
            desc.additional_constraints = f"exactly {self.size} values"
        return desc


SPECS = (
    Spec("robot_description", "", "URDF XML of the robot; takes precedence over urdf_path. "
         "When both are empty the model comes from the robot_description topic", read_only=True),
    Spec("urdf_path", "", "URDF file; a relative path is looked up in the working directory, "
         "the folders of the --params-file arguments, then the package's config/", read_only=True),
    Spec("base_frame", "", "frame (URDF link rigid to the root) of every Cartesian output; "
         "'' = the URDF root link", read_only=True),
    Spec("tip_frame", "", "tip link for manipulability and dynamics_terms; '' = end of the "
         "single chain (required for trees)", read_only=True),
    # default [] (rclpy can only type an empty list as a byte array, hence dynamic typing)
    Spec("joints", [], "model joints and their order (string array); empty = all "
         "movable joints; other joints are locked at 0", read_only=True, dynamic=True),
    Spec("gravity", [0.0, 0.0, -9.81], "gravity vector in base_frame, m/s^2", size=3),
    Spec("payload.mass", 0.0, "payload mass, kg (0 = no payload)", float_range=(0.0, BIG)),
    Spec("payload.com", [0.0, 0.0, 0.0], "payload centre of mass in payload.frame, m", size=3),
    Spec("payload.inertia", [0.0] * 6, "payload inertia about its centre of mass, axes of "
         "payload.frame, [ixx, ixy, ixz, iyy, iyz, izz] kg m^2", size=6),
    Spec("payload.frame", "", "link the payload is fixed to; '' = tip_frame"),
    Spec("acceleration.mode", "differentiate", "joint accelerations for ~/joint_torques: "
         "differentiate the velocities, or zero (quasi-static)", choices=ACCELERATION_MODES),
    Spec("acceleration.filter_cutoff_hz", 20.0, "first-order low-pass cutoff of the "
         "differentiated accelerations, Hz (0 = unfiltered)", float_range=(0.0, BIG)),
    Spec("manipulability.max_rate_hz", 10.0, "highest rate of ~/manipulability and "
         "~/manipulability_markers, Hz, measured by input stamps (0 = every message)",
         float_range=(0.0, BIG)),
    Spec("manipulability.torque_weighting", "none", "joint-torque weighting of the "
         "acceleration ellipsoid and dynamic index", choices=TORQUE_WEIGHTINGS),
    Spec("qos.joint_states", "best_effort", "reliability of the joint_states subscription "
         "(best_effort also receives from reliable publishers)", read_only=True,
         choices=QOS_CHOICES),
    Spec("qos.external_wrench", "reliable", "reliability of the ~/external_wrench subscription: "
         "reliable (a wrench sent once is never lost) or best_effort (streaming F/T sensors)",
         read_only=True, choices=QOS_CHOICES),
    Spec("simulation.time_step", 0.001, "forward-simulation time step, s",
         float_range=(1e-6, 1.0)),
    Spec("simulation.integrator", "stick_slip", "forward-simulation integrator",
         choices=INTEGRATORS),
    Spec("limits.max_trajectory_points", 100000, "largest accepted trajectory, points",
         int_range=(1, 100_000_000)),
    Spec("limits.max_simulation_steps", 10_000_000, "largest accepted simulation, steps",
         int_range=(1, 10_000_000_000)),
    Spec("diagnostics.rate_hz", 1.0, "rate of /diagnostics reports, Hz", read_only=True,
         float_range=(0.01, 100.0)),
)
SPEC_BY_NAME = {s.name: s for s in SPECS}


def friction_name(joint: str, field: str) -> str:
    return f"friction.{joint}.{field}"


@dataclass(frozen=True)
class Settings:
    """Runtime-changeable settings as core objects (friction None while no model is known)."""

    gravity: tuple
    payload: Payload
    friction: FrictionModel | None
    acceleration_mode: str
    filter_cutoff_hz: float
    max_rate_hz: float
    torque_weighting: str
    time_step: float
    integrator: str
    max_trajectory_points: int
    max_simulation_steps: int


@dataclass(frozen=True)
class ModelSnapshot:
    """The model and the settings in force; ``generation`` grows with every change."""

    robot: RobotModel
    settings: Settings
    generation: int
    source: str = ""

    def make_dynamics(self) -> Dynamics:
        """A new ``Dynamics`` with these settings (one per thread: Pinocchio Data is not thread-safe)."""
        s = self.settings
        return Dynamics(self.robot, gravity=s.gravity, payload=s.payload, friction=s.friction)


class DynamicsCache:
    """Keeps one thread's ``Dynamics`` in step with the latest ``ModelSnapshot``."""

    def __init__(self):
        self.dynamics: Dynamics | None = None
        self._robot = None
        self._generation = -1

    def get(self, snapshot: ModelSnapshot) -> Dynamics:
        if snapshot.robot is not self._robot or self.dynamics is None:
            self.dynamics = snapshot.make_dynamics()
            self._robot = snapshot.robot
        elif snapshot.generation != self._generation:
            s = snapshot.settings
            self.dynamics.configure(gravity=s.gravity, payload=s.payload, friction=s.friction)
        self._generation = snapshot.generation
        return self.dynamics


# ------------------------------------------------------------------ checks


def check_payload_inertia(inertia) -> None:
    """All zeros (point mass) or positive definite with the triangle inequality; else ValueError."""
    values = np.asarray(inertia, dtype=float)
    if not np.any(values):
        return
    moments = np.linalg.eigvalsh(Payload.inertia_matrix(values))
    if moments[0] <= 0.0:
        raise ValueError("payload.inertia: not positive definite ([ixx, ixy, ixz, iyy, iyz, izz] "
                         "about the centre of mass, kg m^2; all zeros = point mass)")
    if moments[2] > moments[0] + moments[1] + 1e-12 * moments[2]:
        raise ValueError("payload.inertia: principal moments violate the triangle inequality "
                         "(no rigid body has them)")


#: largest magnitude accepted per component (finite but absurd values would overflow
#: every later product and silence the live outputs): m/s², m, kg·m²
VECTOR_BOUNDS = {"gravity": 1000.0, "payload.com": 100.0, "payload.inertia": BIG}


def _vector(values, size: int, name: str) -> tuple:
    arr = np.asarray(list(values) if values is not None else [], dtype=float)
    if arr.size != size:
        raise ValueError(f"{name}: expected {size} values, got {arr.size}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name}: contains NaN or Inf")
    bound = VECTOR_BOUNDS.get(name)
    if bound is not None and np.abs(arr).max() > bound:
        raise ValueError(f"{name}: each value must be within ±{bound:g}")
    return tuple(arr.tolist())


def _choice(value, name: str) -> str:
    choices = SPEC_BY_NAME[name].choices
    if value not in choices:
        raise ValueError(f"{name}: '{value}' is not one of {', '.join(choices)}")
    return value


def _finite(value, name: str) -> float:
    value = float(value)
    if not np.isfinite(value):
        raise ValueError(f"{name}: must be finite, got {value}")
    return value


def build_settings(values: dict, robot: RobotModel | None, strict_frame: bool = True) -> Settings:
    """Settings from parameter values (name → value); ``ValueError`` naming the parameter.

    With a robot, friction is built for its joints and payload.frame is
    checked; with ``strict_frame`` False an unknown payload.frame is tolerated
    while the payload mass is 0 (it is then unused).
    """
    gravity = _vector(values["gravity"], 3, "gravity")
    mass = _finite(values["payload.mass"], "payload.mass")
    if mass < 0.0:
        raise ValueError(f"payload.mass: must be >= 0, got {mass}")
    com = _vector(values["payload.com"], 3, "payload.com")
    inertia = _vector(values["payload.inertia"], 6, "payload.inertia")
    check_payload_inertia(inertia)
    frame = values["payload.frame"] or None
    friction = None
    if robot is not None:
        if frame is not None and not robot.has_frame(frame):
            if strict_frame or mass > 0.0:
                raise ValueError(f"payload.frame: unknown frame '{frame}'")
            frame = None
        coeffs = {field: [] for field in FRICTION_FIELDS}
        for joint in robot.joint_names:
            for field in FRICTION_FIELDS:
                name = friction_name(joint, field)
                value = _finite(values[name], name)
                if value < 0.0:
                    raise ValueError(f"{name}: must be >= 0, got {value}")
                coeffs[field].append(value)
        friction = FrictionModel(**coeffs)
    payload = Payload(mass, com, inertia, frame).validated()
    weighting = _choice(values["manipulability.torque_weighting"], "manipulability.torque_weighting")
    if robot is not None and weighting == "effort_limits":
        missing = [j for j, lim in zip(robot.joint_names, robot.effort_limits) if not 0 < lim < np.inf]
        if missing:
            raise ValueError("manipulability.torque_weighting: effort_limits needs a positive URDF "
                             f"effort limit on every joint (missing: {', '.join(missing)})")
    return Settings(
        gravity=gravity, payload=payload, friction=friction,
        acceleration_mode=_choice(values["acceleration.mode"], "acceleration.mode"),
        filter_cutoff_hz=_finite(values["acceleration.filter_cutoff_hz"], "acceleration.filter_cutoff_hz"),
        max_rate_hz=_finite(values["manipulability.max_rate_hz"], "manipulability.max_rate_hz"),
        torque_weighting=weighting,
        time_step=_finite(values["simulation.time_step"], "simulation.time_step"),
        integrator=_choice(values["simulation.integrator"], "simulation.integrator"),
        max_trajectory_points=int(values["limits.max_trajectory_points"]),
        max_simulation_steps=int(values["limits.max_simulation_steps"]),
    )


# ------------------------------------------------------------ urdf_path


def params_file_folders(argv=None) -> list[Path]:
    """Folders of every ``--params-file`` argument on the command line."""
    argv = sys.argv if argv is None else argv
    return [Path(argv[i + 1]).resolve().parent for i, arg in enumerate(argv[:-1])
            if arg == "--params-file"]


def package_config_folders() -> list[Path]:
    """The installed share/armdyn_ros/config (ament index, then sys.prefix) and the source tree's."""
    folders = []
    try:
        from ament_index_python.packages import get_package_share_directory
        folders.append(Path(get_package_share_directory("armdyn_ros")) / "config")
    except Exception:  # no ament index in this environment (plain venv)
        pass
    folders.append(Path(sys.prefix) / "share" / "armdyn_ros" / "config")
    folders.append(Path(__file__).resolve().parent.parent / "config")
    return folders


def resolve_urdf_path(value: str, argv=None) -> str:
    """An absolute path for ``urdf_path``; ``ValueError`` (naming only the given value) if absent."""
    path = Path(os.path.expanduser(value))
    if path.is_absolute():
        candidates = [path]
    else:
        folders = [Path.cwd()] + params_file_folders(argv) + package_config_folders()
        candidates = [folder / path for folder in folders]
    for candidate in candidates:
        if candidate.is_file():
            return str(candidate)
    if any(candidate.is_dir() for candidate in candidates):
        raise ValueError(f"urdf_path: '{value}' is a directory, expected a URDF file")
    raise ValueError(f"urdf_path: '{value}' not found (looked in the working directory, the "
                     "--params-file folders and the armdyn_ros config folder)")


# ------------------------------------------------------------------ manager


class NodeParameters:
    """Declares the parameters on ``node`` and turns accepted changes into ``Settings``.

    ``on_change(settings)`` is called (in the thread that set the
    parameters) after every accepted runtime change.
    """

    def __init__(self, node, on_change):
        self.node = node
        self._on_change = on_change
        self.lock = threading.RLock()
        self._quiet = False
        self.robot: RobotModel | None = None
        for spec in SPECS:
            node.declare_parameter(spec.name, spec.default, spec.descriptor())
        self.check_startup()
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._applied)

    # ---------------------------------------------------------- values
    def value(self, name: str):
        try:
            return self.node.get_parameter(name).value
        except ParameterUninitializedException:
            return None

    def values(self) -> dict:
        names = [s.name for s in SPECS]
        if self.robot is not None:
            names += [friction_name(j, f) for j in self.robot.joint_names for f in FRICTION_FIELDS]
        return {name: self.value(name) for name in names}

    def check_startup(self) -> None:
        """Check the read-only startup values and the initial settings; ``ValueError`` otherwise."""
        _choice(self.value("qos.joint_states"), "qos.joint_states")
        _choice(self.value("qos.external_wrench"), "qos.external_wrench")
        joints = self.value("joints")
        if not isinstance(joints, (list, tuple)) or not all(isinstance(j, str) for j in joints):
            raise ValueError("joints: expected a list of joint names")
        build_settings(self.values(), None)

    def settings(self) -> Settings:
        return build_settings(self.values(), self.robot)

    # ------------------------------------------------------- callbacks
    def _validate(self, params: list[Parameter]) -> SetParametersResult:
        if self._quiet:
            return SetParametersResult(successful=True)
        with self.lock:
            proposal = self.values()
            for param in params:
                spec = SPEC_BY_NAME.get(param.name)
                if param.name not in proposal:
                    continue  # e.g. use_sim_time: not ours to check
                if spec is not None and spec.size is not None:
                    try:
                        _vector(param.value, spec.size, param.name)
                    except (ValueError, TypeError) as exc:
                        return SetParametersResult(successful=False, reason=str(exc))
                proposal[param.name] = param.value
            try:
                build_settings(proposal, self.robot, strict_frame=True)
            except (ValueError, TypeError) as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _applied(self, params: list[Parameter]) -> None:
        if self._quiet:
            return
        with self.lock:
            self._on_change(self.settings())

    # ----------------------------------------------------------- model
    def startup_urdf(self) -> tuple[str, str] | None:
        """(URDF XML, source) from robot_description or urdf_path; None = wait for the topic."""
        xml = self.value("robot_description")
        if xml:
            return xml, "parameter robot_description"
        path = self.value("urdf_path")
        if path:
            return read_urdf_file(resolve_urdf_path(path)), f"urdf_path '{path}'"
        return None

    def build_model(self, xml: str) -> RobotModel:
        """A RobotModel from URDF XML with the base_frame, tip_frame and joints parameters."""
        return RobotModel(xml, base_frame=self.value("base_frame") or None,
                          tip_frame=self.value("tip_frame") or None,
                          joints=list(self.value("joints")) or None)

    def adopt_model(self, robot: RobotModel) -> Settings:
        """Declare friction for ``robot``'s joints, check all settings, make it current.

        On failure (``ValueError`` naming the parameter) the previous model and
        its friction parameters stay as they were.
        """
        with self.lock:
            node = self.node
            added = []
            self._quiet = True
            try:
                for index, joint in enumerate(robot.joint_names):
                    defaults = {"viscous": robot.urdf_damping[index],
                                "coulomb": robot.urdf_friction[index],
                                "static": robot.urdf_friction[index],
                                "stribeck_velocity": 0.0}
                    for field in FRICTION_FIELDS:
                        name = friction_name(joint, field)
                        if node.has_parameter(name):
                            continue
                        desc = ParameterDescriptor(
                            description=f"friction of joint {joint}: {field}, {FRICTION_UNITS[field]}",
                            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=BIG)])
                        try:
                            node.declare_parameter(name, float(defaults[field]), desc)
                        except (InvalidParameterValueException, InvalidParameterTypeException) as exc:
                            raise ValueError(f"{name}: invalid value ({type(exc).__name__})") from None
                        finally:
                            if node.has_parameter(name) and name not in added:
                                added.append(name)
                values = {spec.name: self.value(spec.name) for spec in SPECS}
                values.update({name: self.value(name) for name in
                               (friction_name(j, f) for j in robot.joint_names
                                for f in FRICTION_FIELDS)})
                settings = build_settings(values, robot, strict_frame=False)
            except Exception:
                for name in added:
                    node.undeclare_parameter(name)
                raise
            finally:
                self._quiet = False
            keep = {friction_name(j, f) for j in robot.joint_names for f in FRICTION_FIELDS}
            if self.robot is not None:
                for joint in self.robot.joint_names:
                    for field in FRICTION_FIELDS:
                        name = friction_name(joint, field)
                        if name not in keep and node.has_parameter(name):
                            node.undeclare_parameter(name)
            self.robot = robot
            return settings
