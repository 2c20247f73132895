"""Settings of armdyn_node and armdyn_sim: every parameter's default, and values → core objects.

ROS-free: ``build_settings(values, robot)`` turns parameter values (flat
names as rclpy declares them, e.g. ``payload.mass``, ``friction.<joint>.viscous``)
into an immutable ``Settings``; ``settings_from_parameters`` does the same
for a params YAML's nested ``ros__parameters``.  The node, the simulated
arm, the demo plots and ``armdyn check`` all build their settings here, so
they agree on every default:

* the scalar and vector parameters default to ``SPECS``;
* friction ``friction.<joint>.viscous`` [N·m·s/rad], ``.coulomb`` [N·m],
  ``.static`` [N·m], ``.stribeck_velocity`` [rad/s] defaults to the URDF
  ``<dynamics>`` (viscous = damping, coulomb = static = friction, else 0);
* contact: ``contact.surfaces`` names the planes of the simulations, each
  defined by ``contact.<surface>.point`` (double[3], base frame, m; no
  default), ``.normal`` (double[3], into free space, normalised; no default)
  and ``.friction`` (Coulomb μ ≥ 0, default 0.5); ``contact.frames`` the
  robot frames whose origins touch them ([] = the tip frame);
* estimation (armdyn_node only, ``NODE_ONLY``): the ``estimation.*`` scalars
  of ``SPECS`` and per joint ``estimation.threshold.<joint>`` (N·m or N, >= 0,
  0 = off; default ``THRESHOLD_FRACTION`` = 10 % of the URDF effort limit, 0
  without one), ``estimation.effort_scale.<joint>`` (1, nonzero) and
  ``estimation.effort_offset.<joint>`` (0) (``estimation_defaults``), built
  into ``Settings.estimation`` (a ``live_estimation.EstimationSettings``).

``ModelSnapshot`` (robot + settings + generation) is what the executables
hand to each computing thread; ``DynamicsCache`` keeps one thread's
``Dynamics`` in step with it.
"""

from __future__ import annotations

import re
from collections import ChainMap
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .dynamics.rigid_body import TORQUE_WEIGHTINGS, Dynamics, torque_weighting_limits
from .dynamics.friction import FrictionModel
from .dynamics.live import ACCELERATION_MODES
from .estimation.live_estimation import EstimationSettings
from .dynamics.model import Payload, RobotModel
from .simulation.contact import MAX_CONTACTS, ContactSurface
from .simulation.simulator import INTEGRATORS

QOS_CHOICES = ("reliable", "best_effort")
FRICTION_FIELDS = FrictionModel.FIELDS
FRICTION_UNITS = {"viscous": "N m s/rad (N s/m)", "coulomb": "N m (N)",
                  "static": "N m (N), breakaway", "stribeck_velocity": "rad/s (m/s)"}
BIG = 1e6
#: the per-surface parameters ``contact.<surface>.<field>`` and their units
CONTACT_FIELDS = ("point", "normal", "friction")
CONTACT_UNITS = {"point": "a point of the plane, base frame, m (3 values)",
                 "normal": "the plane's normal into free space, base axes (3 values, "
                           "normalised; zero refused)",
                 "friction": "Coulomb friction coefficient μ >= 0"}
CONTACT_FRICTION_DEFAULT = 0.5
#: a surface name: letters, digits and _ (it is one segment of a parameter name)
SURFACE_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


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


SPECS = (
    Spec("robot_description", "", "URDF XML of the robot; takes precedence over urdf_path. "
         "When both are empty the model comes from the robot_description topic", read_only=True),
    Spec("urdf_path", "", "URDF file; a relative path is looked up in the working directory, "
         "the folders of the --params-file arguments, then the package's config/", read_only=True),
    Spec("base_frame", "", "frame (URDF link rigid to the root) of every Cartesian output; "
         "'' = the URDF root link", read_only=True),
    Spec("tip_frame", "", "frame where a frame is left empty (external wrench, payload.frame, "
         "estimation.frame, dynamics_terms); '' = the first arm's end (URDF order; tool0, "
         "*_tcp, flange when rigidly attached)", read_only=True),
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
    Spec("manipulability.frames", [], "frames of ~/manipulability and its markers, one message "
         "each (string array; [] = every arm's end)", dynamic=True),
    Spec("joint_states.max_age", 0.5, "oldest joint value (s, by stamps) the outputs may use: "
         "while a joint's last value is older, outputs are withheld (several publishers on "
         "joint_states are merged per joint)", float_range=(1e-6, BIG)),
    Spec("manipulability.torque_weighting", "none", "joint-torque weighting of the "
         "acceleration ellipsoid and dynamic index", choices=TORQUE_WEIGHTINGS),
    Spec("qos.joint_states", "best_effort", "reliability of the joint_states subscription "
         "(best_effort also receives from reliable publishers)", read_only=True,
         choices=QOS_CHOICES),
    Spec("qos.external_wrench", "reliable", "reliability of the ~/external_wrench subscription: "
         "reliable (a wrench sent once is never lost) or best_effort (streaming F/T sensors)",
         read_only=True, choices=QOS_CHOICES),
    Spec("contact.surfaces", [], "names of the contact planes of the simulations (string "
         "array; [] = no contact); each is defined by contact.<name>.point, .normal, .friction",
         dynamic=True),
    Spec("contact.frames", [], "robot frames whose origins touch the contact surfaces (string "
         "array; [] = tip_frame)", dynamic=True),
    Spec("simulation.time_step", 0.001, "forward-simulation time step, s",
         float_range=(1e-6, 1.0)),
    Spec("simulation.integrator", "stick_slip", "forward-simulation integrator",
         choices=INTEGRATORS),
    Spec("limits.max_trajectory_points", 100000, "largest accepted trajectory, points",
         int_range=(1, 100_000_000)),
    Spec("limits.max_simulation_steps", 10_000_000, "largest accepted simulation, steps",
         int_range=(1, 10_000_000_000)),
    Spec("estimation.enabled", False, "estimate external torques, the wrench at "
         "estimation.frame and collisions from joint_states.effort (armdyn_node only)"),
    Spec("estimation.observer_gain", 50.0, "gain K of the momentum observer, 1/s (> 0; "
         "τ_ext is low-passed with time constant 1/K)", float_range=(0.0, BIG)),
    Spec("estimation.frame", "", "frame of ~/estimated_wrench; '' = tip_frame"),
    Spec("estimation.max_rate_hz", 100.0, "highest rate of ~/external_torques and "
         "~/estimated_wrench, Hz, by input stamps (0 = every message)", float_range=(0.0, BIG)),
    Spec("estimation.wrench_damping", 0.01, "damping λ of the least-squares wrench "
         "(mixed units, >= 0)", float_range=(0.0, BIG)),
    Spec("diagnostics.rate_hz", 1.0, "rate of /diagnostics reports, Hz", read_only=True,
         float_range=(0.01, 100.0)),
)
SPEC_BY_NAME = {s.name: s for s in SPECS}
#: parameters only armdyn_node declares (armdyn_sim does not estimate)
NODE_ONLY = tuple(s.name for s in SPECS if s.name.startswith("estimation."))
#: the per-joint parameters ``estimation.<field>.<joint>`` and their units
ESTIMATION_FIELDS = ("threshold", "effort_scale", "effort_offset")
ESTIMATION_UNITS = {
    "threshold": "collision threshold on |τ_ext|, N m (N); >= 0, 0 = no detection on this "
                 "joint; default 10 % of the URDF effort limit (0 without one)",
    "effort_scale": "τ_meas = effort_scale·effort + effort_offset: N m (N) per effort unit "
                    "(e.g. N m/A for motor current); nonzero",
    "effort_offset": "offset of the measured effort, N m (N)"}
#: default collision threshold as a fraction of the URDF effort limit (docs/estimation.md)
THRESHOLD_FRACTION = 0.10


#: parameter name -> default (friction defaults depend on the robot: ``friction_defaults``)
DEFAULTS = {s.name: s.default for s in SPECS}


def friction_name(joint: str, field: str) -> str:
    """The parameter name of one friction coefficient, ``friction.<joint>.<field>``."""
    return f"friction.{joint}.{field}"


def contact_name(surface: str, field: str) -> str:
    """The parameter name of one surface field, ``contact.<surface>.<field>``."""
    return f"contact.{surface}.{field}"


def contact_surface_names(values) -> list[str]:
    """``contact.surfaces`` as a list of valid, distinct names; else ValueError naming it."""
    names = _string_list(values, "contact.surfaces")
    for i, name in enumerate(names):
        if not SURFACE_NAME.match(name):
            raise ValueError(f"contact.surfaces[{i}]: '{name}' is not a valid surface name "
                             f"(letters, digits and _, not starting with a digit)")
        if name in names[:i]:
            raise ValueError(f"contact.surfaces[{i}]: '{name}' given twice")
    return names


def _string_list(values, name: str) -> list[str]:
    if values is None:
        return []
    if isinstance(values, str) or not all(isinstance(v, str) for v in values):
        raise ValueError(f"{name}: expected a list of names (string array)")
    return list(values)


def contact_settings(values: Mapping, robot: RobotModel | None) -> tuple[tuple, tuple]:
    """(surfaces, frames) of the ``contact.*`` values; ``ValueError`` naming the parameter.

    Every listed surface needs ``contact.<s>.point`` and ``.normal``
    (``.friction`` defaults to 0.5); the frames are checked against ``robot``
    when given, and the pairs against ``MAX_CONTACTS``.
    """
    names = contact_surface_names(values.get("contact.surfaces"))
    frames = _string_list(values.get("contact.frames"), "contact.frames")
    surfaces = []
    for name in names:
        point, normal = (values.get(contact_name(name, f)) for f in ("point", "normal"))
        missing = [contact_name(name, f) for f, v in (("point", point), ("normal", normal))
                   if v is None]
        if missing:
            raise ValueError(f"contact.surfaces: surface '{name}' has no {' and no '.join(missing)} "
                             f"(double[3]; set them first, or in the same call)")
        mu = values.get(contact_name(name, "friction"))
        mu = CONTACT_FRICTION_DEFAULT if mu is None else mu
        surfaces.append(ContactSurface(name, tuple(point), tuple(normal), mu)
                        .checked(f"contact.{name}"))
    for i, frame in enumerate(frames):
        if frame in frames[:i]:
            raise ValueError(f"contact.frames[{i}]: '{frame}' given twice")
        if robot is not None and not robot.has_frame(frame):
            raise ValueError(f"contact.frames[{i}]: unknown frame '{frame}'")
    count = max(len(frames), 1) * len(surfaces)
    if count > MAX_CONTACTS:
        raise ValueError(f"contact.frames × contact.surfaces: {max(len(frames), 1)} × "
                         f"{len(surfaces)} = {count} contacts, more than the limit of "
                         f"{MAX_CONTACTS}")
    return tuple(surfaces), tuple(frames)


def estimation_name(field: str, joint: str) -> str:
    """The parameter name of one per-joint estimation value, ``estimation.<field>.<joint>``."""
    return f"estimation.{field}.{joint}"


def estimation_defaults(robot: RobotModel) -> dict[str, float]:
    """``estimation.<field>.<joint>`` defaults: threshold ``THRESHOLD_FRACTION`` of the URDF
    effort limit (0 = off without a limit), effort_scale 1, effort_offset 0."""
    out = {}
    for joint, limit in zip(robot.joint_names, robot.effort_limits.tolist()):
        threshold = THRESHOLD_FRACTION * limit if np.isfinite(limit) and limit > 0.0 else 0.0
        out[estimation_name("threshold", joint)] = float(threshold)
        out[estimation_name("effort_scale", joint)] = 1.0
        out[estimation_name("effort_offset", joint)] = 0.0
    return out


def estimation_settings(values: Mapping, robot: RobotModel) -> EstimationSettings:
    """The ``estimation.*`` values as ``EstimationSettings``; ``ValueError`` naming the parameter."""
    gain = finite_value(values["estimation.observer_gain"], "estimation.observer_gain")
    if gain <= 0.0:
        raise ValueError(f"estimation.observer_gain: must be > 0 (1/s), got {gain}")
    rate = finite_value(values["estimation.max_rate_hz"], "estimation.max_rate_hz")
    damping = finite_value(values["estimation.wrench_damping"], "estimation.wrench_damping")
    if rate < 0.0 or damping < 0.0:
        name = "estimation.max_rate_hz" if rate < 0.0 else "estimation.wrench_damping"
        raise ValueError(f"{name}: must be >= 0, got {min(rate, damping)}")
    frame = values["estimation.frame"] or None
    if frame is not None:
        robot.frame_id(frame, "estimation.frame")
    per_joint = {}
    for field in ESTIMATION_FIELDS:
        column = []
        for joint in robot.joint_names:
            name = estimation_name(field, joint)
            value = finite_value(values[name], name)
            if field == "threshold" and value < 0.0:
                raise ValueError(f"{name}: must be >= 0 (0 = off), got {value}")
            if field == "effort_scale" and value == 0.0:
                raise ValueError(f"{name}: must be nonzero")
            column.append(value)
        per_joint[field] = np.array(column)
    return EstimationSettings(gain=gain, frame=frame, damping=damping, max_rate_hz=rate,
                              thresholds=per_joint["threshold"],
                              effort_scale=per_joint["effort_scale"],
                              effort_offset=per_joint["effort_offset"])


def friction_defaults(robot: RobotModel) -> dict[str, float]:
    """``friction.<joint>.<field>`` defaults from the URDF ``<dynamics>`` of every model joint.

    viscous = damping, coulomb = static = friction, stribeck_velocity = 0.
    """
    out = {}
    for index, joint in enumerate(robot.joint_names):
        defaults = {"viscous": robot.urdf_damping[index], "coulomb": robot.urdf_friction[index],
                    "static": robot.urdf_friction[index], "stribeck_velocity": 0.0}
        out.update({friction_name(joint, f): float(defaults[f]) for f in FRICTION_FIELDS})
    return out


def flatten(parameters: Mapping, prefix: str = "") -> dict:
    """Nested ``ros__parameters`` of a params YAML as flat dotted names, as rclpy declares them."""
    out = {}
    for key, value in parameters.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, name + "."))
        else:
            out[name] = value
    return out


def settings_from_parameters(parameters: Mapping, robot: RobotModel | None,
                             strict_frame: bool = True) -> Settings:
    """``build_settings`` of a params YAML's (nested or flat) ``ros__parameters``."""
    return build_settings(flatten(parameters), robot, strict_frame)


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
    #: validated ``ContactSurface`` planes (unit normals) and contact frames (() = tip frame)
    contact_surfaces: tuple = ()
    contact_frames: tuple = ()
    #: ``estimation.enabled`` and the other ``estimation.*`` values (None while no model is known)
    estimation_enabled: bool = False
    estimation: EstimationSettings | None = None
    #: ``manipulability.frames`` (() = every arm's end) and ``joint_states.max_age`` (s)
    manipulability_frames: tuple = ()
    joint_states_max_age: float = 0.5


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


#: largest magnitude accepted per component (finite but absurd values would overflow
#: every later product and silence the live outputs): m/s², m, kg·m²
VECTOR_BOUNDS = {"gravity": 1000.0, "payload.com": 100.0, "payload.inertia": BIG}


def vector_value(values, size: int, name: str) -> tuple:
    """``values`` as a tuple of ``size`` finite floats within ``VECTOR_BOUNDS``; else ValueError."""
    try:
        arr = np.asarray(list(values) if values is not None else [], dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected {size} numbers") from None
    if arr.size != size:
        raise ValueError(f"{name}: expected {size} values, got {arr.size}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name}: contains NaN or Inf")
    bound = VECTOR_BOUNDS.get(name)
    if bound is not None and np.abs(arr).max() > bound:
        raise ValueError(f"{name}: each value must be within ±{bound:g}")
    return tuple(arr.tolist())


def choice_value(value, name: str) -> str:
    """``value`` if it is one of the parameter's choices; else ValueError listing them."""
    choices = SPEC_BY_NAME[name].choices
    if value not in choices:
        raise ValueError(f"{name}: '{value}' is not one of {', '.join(choices)}")
    return value


def finite_value(value, name: str) -> float:
    """``value`` as a finite float; else ValueError naming the parameter."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number, got {value!r}") from None
    if not np.isfinite(value):
        raise ValueError(f"{name}: must be finite, got {value}")
    return value


def build_settings(values: Mapping, robot: RobotModel | None, strict_frame: bool = True) -> Settings:
    """Settings from parameter values (flat name → value); ``ValueError`` naming the parameter.

    A name missing from ``values`` takes its default: ``SPECS`` for the
    scalar and vector settings, the URDF ``<dynamics>`` of ``robot`` for
    friction (``friction_defaults``).  With a robot, friction is built for its
    joints and payload.frame is checked; with ``strict_frame`` False an
    unknown payload.frame is tolerated while the payload mass is 0 (it is
    then unused).
    """
    values = ChainMap(dict(values), DEFAULTS, friction_defaults(robot) if robot is not None else {},
                      estimation_defaults(robot) if robot is not None else {})
    gravity = vector_value(values["gravity"], 3, "gravity")
    mass = finite_value(values["payload.mass"], "payload.mass")
    if mass < 0.0:
        raise ValueError(f"payload.mass: must be >= 0, got {mass}")
    com = vector_value(values["payload.com"], 3, "payload.com")
    inertia = vector_value(values["payload.inertia"], 6, "payload.inertia")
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
                value = finite_value(values[name], name)
                if value < 0.0:
                    raise ValueError(f"{name}: must be >= 0, got {value}")
                coeffs[field].append(value)
        friction = FrictionModel(**coeffs)
    payload = Payload(mass, com, inertia, frame).validated()
    weighting = choice_value(values["manipulability.torque_weighting"], "manipulability.torque_weighting")
    if robot is not None:
        torque_weighting_limits(robot, weighting)
    surfaces, frames = contact_settings(values, robot)
    enabled = values["estimation.enabled"]
    if not isinstance(enabled, (bool, np.bool_)):
        raise ValueError(f"estimation.enabled: expected true or false, got {enabled!r}")
    estimation = estimation_settings(values, robot) if robot is not None else None
    manip_frames = tuple(_string_list(values.get("manipulability.frames"), "manipulability.frames"))
    for i, frame in enumerate(manip_frames if robot is not None else ()):
        if not robot.has_frame(frame):
            raise ValueError(f"manipulability.frames[{i}]: unknown frame '{frame}'")
    max_age = finite_value(values["joint_states.max_age"], "joint_states.max_age")
    if not max_age > 0.0:
        raise ValueError(f"joint_states.max_age: must be > 0 s, got {max_age}")
    return Settings(
        gravity=gravity, payload=payload, friction=friction,
        acceleration_mode=choice_value(values["acceleration.mode"], "acceleration.mode"),
        filter_cutoff_hz=finite_value(values["acceleration.filter_cutoff_hz"], "acceleration.filter_cutoff_hz"),
        max_rate_hz=finite_value(values["manipulability.max_rate_hz"], "manipulability.max_rate_hz"),
        torque_weighting=weighting,
        time_step=finite_value(values["simulation.time_step"], "simulation.time_step"),
        integrator=choice_value(values["simulation.integrator"], "simulation.integrator"),
        max_trajectory_points=int(values["limits.max_trajectory_points"]),
        max_simulation_steps=int(values["limits.max_simulation_steps"]),
        contact_surfaces=surfaces, contact_frames=frames,
        estimation_enabled=bool(enabled), estimation=estimation,
        manipulability_frames=manip_frames, joint_states_max_age=max_age,
    )


