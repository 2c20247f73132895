"""Parameters of armdyn_node and armdyn_sim on a node: declarations, on-set validation.

The values, defaults and their checks are ROS-free (``core.settings``);
this module declares them on a node.  Every parameter is declared with a descriptor (description with units,
``read_only`` for the model, joints, frames, QoS, ranges for scalars).  An
on-set callback checks each change against the current values and model —
sizes of arrays, NaN, negative friction, payload inertia, unknown
``payload.frame`` or enum strings — and rejects it with a reason, keeping
the old value.  Accepted changes become a new immutable ``Settings``; the
node publishes ``ModelSnapshot`` (robot + settings + generation) objects and
each thread keeps its own ``Dynamics`` in step with them (``DynamicsCache``),
so a change is applied by the thread that computes, between two messages.

Friction parameters ``friction.<joint>.<field>`` are declared per model
joint once the model is known, with the defaults of
``core.settings.friction_defaults`` (the URDF ``<dynamics>``); YAML and
command-line values override.

With ``estimation=True`` (armdyn_node) the ``estimation.*`` parameters are
declared too, and per model joint (like friction) ``estimation.<joint>.threshold``,
``estimation.<joint>.effort_scale`` and ``estimation.<joint>.effort_offset``
with the defaults of ``core.settings.estimation_defaults``.  The older names
``estimation.<field>.<joint>`` are accepted for one release, with a warning
naming the new one: at start (a value given under the old name is the new
one's, unless the new one is given too) and in a runtime set (renamed by the
pre-set callback).

String arrays (``Spec.strings``: ``joints``, ``contact.surfaces``,
``contact.frames``, ``manipulability.frames``) are declared with that type, so that ``ros2 param
describe`` says string array when they are empty; an empty list of any type
(``'[]'`` on the command line, which ROS reads as a bool array; ``[]`` or
``null`` in a params file, which ROS reads as not set) means their default, [].
So a file written by ``ros2 param dump`` starts the node again.

Surface parameters ``contact.<surface>.point``, ``.normal`` (double[3], no
default) and ``.friction`` (default 0.5) are declared for every name in
``contact.surfaces`` at start (values from YAML or the command line) and
whenever a set lists a new name; setting ``contact.<surface>.<field>`` of a
name not declared yet declares it first (a pre-set callback), so a surface
is added at runtime by setting its point and normal, then (or in the same
atomic call) the new ``contact.surfaces``.  A listed surface without point
or normal is refused naming the missing parameter.
"""

from __future__ import annotations

import threading

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterUninitializedException)
from rclpy.parameter import Parameter

from ..core import RobotModel, read_urdf_file
from ..core.settings import (BIG, CONTACT_FIELDS, CONTACT_FRICTION_DEFAULT, CONTACT_UNITS,
                             ESTIMATION_FIELDS, ESTIMATION_UNITS, FRICTION_FIELDS, FRICTION_UNITS,
                             NODE_ONLY, SPEC_BY_NAME, SPECS, SURFACE_NAME, Settings, Spec,
                             build_settings, choice_value, contact_name, contact_surface_names,
                             deprecated_estimation_name, deprecation_warning,
                             estimation_defaults, estimation_name, friction_defaults,
                             friction_name, vector_value)
from .config import resolve_urdf_path


def descriptor(spec: Spec) -> ParameterDescriptor:
    """The rclpy descriptor of one parameter (description with units and choices, ranges)."""
    text = spec.description
    desc = ParameterDescriptor(description=text, read_only=spec.read_only,
                               dynamic_typing=spec.dynamic)
    if spec.choices:
        desc.description += f" (one of: {', '.join(spec.choices)})"
        desc.additional_constraints = f"one of: {', '.join(spec.choices)}"
    if spec.float_range:
        desc.floating_point_range = [FloatingPointRange(
            from_value=float(spec.float_range[0]), to_value=float(spec.float_range[1]))]
    if spec.int_range:
        desc.integer_range = [IntegerRange(
            from_value=int(spec.int_range[0]), to_value=int(spec.int_range[1]), step=1)]
    if spec.size:
        desc.additional_constraints = f"exactly {spec.size} values"
    return desc

# ------------------------------------------------------------------ manager


class NodeParameters:
    """Declares the parameters on ``node`` and turns accepted changes into ``Settings``.

    ``on_change(settings)`` is called (in the thread that set the
    parameters) after every accepted runtime change; ``robot()`` gives the
    model in force (held by the ``ModelSource``), None before the first.
    """

    def __init__(self, node, on_change, robot, estimation: bool = False):
        self.node = node
        self._on_change = on_change
        self._robot = robot
        self.estimation = estimation
        self.lock = threading.RLock()
        self._quiet = False
        self._specs = tuple(s for s in SPECS if estimation or s.name not in NODE_ONLY)
        self._quiet = True
        for spec in self._specs:
            if spec.strings:
                declare_string_array(node, spec.name, descriptor(spec))
            else:
                node.declare_parameter(spec.name, spec.default, descriptor(spec))
        try:
            self.declare_surfaces(contact_surface_names(self.value("contact.surfaces")))
        finally:
            self._quiet = False
        self.check_startup()
        node.add_pre_set_parameters_callback(self._pre_set)
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._applied)

    @property
    def robot(self) -> RobotModel | None:
        return self._robot()

    @property
    def declaring(self) -> bool:
        """True while this object declares parameters (their sets are not user changes)."""
        return self._quiet

    # ---------------------------------------------------------- values
    def value(self, name: str):
        try:
            return self.node.get_parameter(name).value
        except ParameterUninitializedException:
            return None

    def values(self) -> dict:
        names = [s.name for s in self._specs]
        if self.robot is not None:
            names += self.joint_parameter_names(self.robot)
        names += self.surface_parameter_names()
        return {name: self.value(name) for name in names}

    def joint_parameter_names(self, robot: RobotModel) -> list[str]:
        """The per-joint parameters of ``robot``: friction (and estimation on the node)."""
        names = [friction_name(j, f) for j in robot.joint_names for f in FRICTION_FIELDS]
        if self.estimation:
            names += [estimation_name(f, j) for j in robot.joint_names for f in ESTIMATION_FIELDS]
        return names

    # ------------------------------------------------------- surfaces
    def surface_parameter_names(self) -> list[str]:
        """The declared ``contact.<surface>.<field>`` parameters."""
        names = (f"contact.{key}" for key in self.node.get_parameters_by_prefix("contact"))
        return [name for name in names if _surface_field(name) is not None]

    def declare_surfaces(self, names) -> None:
        """Declare ``contact.<name>.*`` (not yet declared) for ``names``; overrides apply."""
        for name in names:
            for field in CONTACT_FIELDS:
                self._declare_surface_field(name, field)

    def _declare_surface_field(self, surface: str, field: str) -> None:
        param = contact_name(surface, field)
        if self.node.has_parameter(param):
            return
        desc = ParameterDescriptor(description=f"contact surface {surface}: {CONTACT_UNITS[field]}")
        if field == "friction":
            desc.floating_point_range = [FloatingPointRange(from_value=0.0, to_value=BIG)]
            default = CONTACT_FRICTION_DEFAULT
        else:
            # no default (a plane must be given); any numbers, so that [0, 0, 1] works
            desc.additional_constraints = "exactly 3 values"
            desc.dynamic_typing = True
            default = None
        try:
            self.node.declare_parameter(param, default, desc)
        except (InvalidParameterValueException, InvalidParameterTypeException) as exc:
            raise ValueError(f"{param}: invalid value ({type(exc).__name__})") from None

    def _pre_set(self, params: list[Parameter]) -> list[Parameter]:
        """Declare the surface parameters a set names (a new surface, or one newly listed);
        an empty list for a string array is one; a deprecated name becomes the new one."""
        params = [self._renamed(_as_string_array(p)) for p in params]
        with self.lock:
            self._quiet = True
            try:
                for param in params:
                    parts = _surface_field(param.name)
                    if parts is not None:
                        self._declare_surface_field(*parts)
                    elif param.name == "contact.surfaces" and isinstance(param.value, (list, tuple)):
                        self.declare_surfaces(n for n in param.value
                                              if isinstance(n, str) and SURFACE_NAME.match(n))
            except ValueError:
                pass  # the on-set validation then names the problem
            finally:
                self._quiet = False
        return params

    def _renamed(self, param: Parameter) -> Parameter:
        """``param`` under its new name when it has a deprecated one (with a warning)."""
        robot = self.robot
        if not self.estimation or robot is None or not param.name.startswith("estimation."):
            return param
        for joint in robot.joint_names:
            for field in ESTIMATION_FIELDS:
                if param.name == deprecated_estimation_name(field, joint):
                    new = estimation_name(field, joint)
                    self.node.get_logger().warning(deprecation_warning(param.name, new))
                    return Parameter(new, param.type_, param.value)
        return param

    def check_startup(self) -> None:
        """Check the read-only startup values and the initial settings; ``ValueError`` otherwise."""
        choice_value(self.value("qos.joint_states"), "qos.joint_states")
        choice_value(self.value("qos.external_wrench"), "qos.external_wrench")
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
                size = spec.size if spec is not None else (
                    3 if (_surface_field(param.name) or ("", ""))[1] in ("point", "normal")
                    else None)
                if size is not None:
                    if isinstance(param.value, (str, bytes, bool)) or not hasattr(
                            param.value, "__len__"):
                        return SetParametersResult(successful=False, reason=(
                            f"{param.name}: expected {size} numbers, got {param.value!r}"))
                    try:
                        vector_value(param.value, size, param.name)
                    except (ValueError, TypeError) as exc:
                        return SetParametersResult(successful=False, reason=str(exc))
                proposal[param.name] = param.value
            try:
                build_settings(proposal, self.robot, strict_frame=True)
            except (ValueError, TypeError) as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _applied(self, params: list[Parameter]) -> None:
        """After an accepted change: new ``Settings`` to the owner."""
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
        """Declare friction for ``robot``'s joints and check all settings for it.

        The caller holds ``lock`` and makes ``robot`` the model in force.  On
        failure (``ValueError`` naming the parameter) the previous model's
        friction parameters stay as they were.
        """
        with self.lock:
            node = self.node
            added = []
            self._quiet = True
            try:
                defaults = friction_defaults(robot)
                defaults.update(estimation_defaults(robot))
                defaults.update(self._deprecated_overrides(robot))
                for name in self.joint_parameter_names(robot):
                    if node.has_parameter(name):
                        continue
                    desc = _joint_descriptor(name)
                    try:
                        node.declare_parameter(name, defaults[name], desc)
                    except (InvalidParameterValueException, InvalidParameterTypeException) as exc:
                        raise ValueError(f"{name}: invalid value ({type(exc).__name__})") from None
                    finally:
                        if node.has_parameter(name) and name not in added:
                            added.append(name)
                values = {spec.name: self.value(spec.name) for spec in self._specs}
                values.update({name: self.value(name) for name in self.joint_parameter_names(robot)})
                values.update({name: self.value(name) for name in self.surface_parameter_names()})
                settings = build_settings(values, robot, strict_frame=False)
            except Exception:
                for name in added:
                    node.undeclare_parameter(name)
                raise
            finally:
                self._quiet = False
            keep = set(self.joint_parameter_names(robot))
            if self.robot is not None:
                for name in self.joint_parameter_names(self.robot):
                    if name not in keep and node.has_parameter(name):
                        node.undeclare_parameter(name)
            return settings

    def _deprecated_overrides(self, robot: RobotModel) -> dict:
        """Values given (--params-file, -p) under the deprecated estimation names of ``robot``'s
        joints, under their new names, each with a warning; the old names are not kept."""
        if not self.estimation:
            return {}
        node = self.node
        out = {}
        for joint in robot.joint_names:
            for field in ESTIMATION_FIELDS:
                old, new = deprecated_estimation_name(field, joint), estimation_name(field, joint)
                if node.has_parameter(old):
                    continue
                node.declare_parameter(old, None, ParameterDescriptor(dynamic_typing=True))
                value = self.value(old)   # None unless given
                node.undeclare_parameter(old)
                if value is None:
                    continue
                node.get_logger().warning(deprecation_warning(old, new))
                out[new] = value
        return out



def _joint_descriptor(name: str) -> ParameterDescriptor:
    """The descriptor of a per-joint parameter (``friction.<joint>.<field>`` or
    ``estimation.<joint>.<field>``)."""
    group, rest = name.split(".", 1)
    joint, field = rest.rsplit(".", 1)
    if group == "friction":
        return ParameterDescriptor(
            description=f"friction of joint {joint}: {field}, {FRICTION_UNITS[field]}",
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=BIG)])
    desc = ParameterDescriptor(description=f"joint {joint}: {ESTIMATION_UNITS[field]}")
    if field == "threshold":
        desc.floating_point_range = [FloatingPointRange(from_value=0.0, to_value=BIG)]
    elif field == "effort_scale":
        desc.additional_constraints = "nonzero"
    return desc


def declare_string_array(node, name: str, desc: ParameterDescriptor) -> None:
    """Declare ``name`` as a string array: its override, else (none, [] or null) the empty one.

    rclpy types an empty list as a byte array (a default, or an override
    given in code) and ROS's YAML reader makes ``[]`` "not set", so the
    override is read first (a dynamically typed declaration, then undone),
    the parameter declared by type without it and set to the value; it is made
    read-only only then when ``desc`` says so (rclpy keeps ``desc`` itself as
    the parameter's descriptor).  ``ValueError`` for an override that is no
    list of strings.
    """
    node.declare_parameter(name, None, ParameterDescriptor(dynamic_typing=True))
    given = node.get_parameter(name).value
    node.undeclare_parameter(name)
    if given is None or (not isinstance(given, (str, bytes)) and hasattr(given, "__len__")
                         and len(given) == 0):
        given = []
    if not isinstance(given, (list, tuple)) or not all(isinstance(v, str) for v in given):
        raise ValueError(f"{name}: expected a list of names (string array), got {given!r}")
    read_only = desc.read_only
    desc.read_only = False
    desc.dynamic_typing = False
    node.declare_parameter(name, Parameter.Type.STRING_ARRAY, desc, ignore_override=True)
    node.set_parameters([Parameter(name, Parameter.Type.STRING_ARRAY, list(given))])
    desc.read_only = read_only


def _as_string_array(param: Parameter) -> Parameter:
    """A set of a ``Spec.strings`` parameter to an empty list (any type, or not set): [] typed."""
    spec = SPEC_BY_NAME.get(param.name)
    if (spec is not None and spec.strings and param.type_ != Parameter.Type.STRING_ARRAY
            and (param.value is None or (hasattr(param.value, "__len__")
                                         and not isinstance(param.value, str)
                                         and len(param.value) == 0))):
        return Parameter(param.name, Parameter.Type.STRING_ARRAY, [])
    return param


def _surface_field(name: str) -> tuple[str, str] | None:
    """(surface, field) of a ``contact.<surface>.<field>`` parameter name, else None."""
    parts = name.split(".")
    if (len(parts) == 3 and parts[0] == "contact" and parts[2] in CONTACT_FIELDS
            and SURFACE_NAME.match(parts[1])):
        return parts[1], parts[2]
    return None
