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
"""

from __future__ import annotations

import threading

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterUninitializedException)
from rclpy.parameter import Parameter

from ..core import RobotModel, read_urdf_file
from ..core.settings import (BIG, FRICTION_FIELDS, FRICTION_UNITS, SPEC_BY_NAME, SPECS, Settings, Spec,
                             build_settings, choice_value, friction_defaults, friction_name,
                             vector_value)
from .config import resolve_urdf_path


def descriptor(spec: Spec) -> ParameterDescriptor:
    """The rclpy descriptor of one parameter (description with units and choices, ranges)."""
    text = spec.description
    if spec.choices:
        text += f" (one of: {', '.join(spec.choices)})"
    desc = ParameterDescriptor(description=text, read_only=spec.read_only,
                               dynamic_typing=spec.dynamic)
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

    def __init__(self, node, on_change, robot):
        self.node = node
        self._on_change = on_change
        self._robot = robot
        self.lock = threading.RLock()
        self._quiet = False
        for spec in SPECS:
            node.declare_parameter(spec.name, spec.default, descriptor(spec))
        self.check_startup()
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._applied)

    @property
    def robot(self) -> RobotModel | None:
        return self._robot()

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
                if spec is not None and spec.size is not None:
                    try:
                        vector_value(param.value, spec.size, param.name)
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
                for joint in robot.joint_names:
                    for field in FRICTION_FIELDS:
                        name = friction_name(joint, field)
                        if node.has_parameter(name):
                            continue
                        desc = ParameterDescriptor(
                            description=f"friction of joint {joint}: {field}, {FRICTION_UNITS[field]}",
                            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=BIG)])
                        try:
                            node.declare_parameter(name, defaults[name], desc)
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
            return settings
