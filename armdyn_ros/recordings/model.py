"""The robot model and node settings a recording is analysed with (one adapter).

``load_dynamics`` is the only place here that turns user input into core
objects, following the node's rules (CONTRACT "Robot model", "Parameters"):

* the URDF comes from ``--urdf``, else from the per-robot YAML's
  ``robot_description`` / ``urdf_path`` (relative to the YAML's folder), else
  from a ``robot_description`` message found in the recording;
* ``base_frame``, ``tip_frame``, ``joints``, ``gravity``, ``payload.*``,
  ``acceleration.*``, ``manipulability.*`` and ``estimation.observer_gain``,
  ``estimation.effort_scale.<joint>``, ``estimation.effort_offset.<joint>``
  come from the YAML, with the node's defaults;
* friction per joint and field: the YAML value, else the URDF ``<dynamics>``
  (viscous = damping, coulomb = static = friction), else 0.

It is a thin adapter over ``armdyn_ros.core`` so that it can be redirected to
the project's ROS-free settings builder without changing its callers.  Errors
are ``ModelError`` (a ``ValueError``) with a one-line reason.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np
import yaml

from ..core import Dynamics, FrictionModel, Payload, RobotModel, read_urdf_file
from ..core.estimation import MeasuredEffort, observer_gain
from ..core.live_estimation import EstimationSettings

#: the node's parameter defaults that change the published values
NODE_DEFAULTS = {
    "gravity": [0.0, 0.0, -9.81],
    "payload.mass": 0.0, "payload.com": [0.0, 0.0, 0.0], "payload.inertia": [0.0] * 6,
    "payload.frame": "",
    "acceleration.mode": "differentiate", "acceleration.filter_cutoff_hz": 20.0,
    "manipulability.max_rate_hz": 10.0, "manipulability.torque_weighting": "none",
    "estimation.observer_gain": 50.0, "estimation.frame": "", "estimation.max_rate_hz": 100.0,
    "estimation.wrench_damping": 0.01,
}


class ModelError(ValueError):
    """No usable model (missing, unreadable, or settings that the node would reject)."""


@dataclass
class ModelSettings:
    """What the node would compute with: dynamics plus the q̈ and manipulability settings."""

    dynamics: Dynamics
    source: str
    acceleration_mode: str = "differentiate"
    filter_cutoff_hz: float = 20.0
    manipulability_rate_hz: float = 10.0
    torque_weighting: str = "none"
    params: dict = field(default_factory=dict)
    observer_gain: np.ndarray | None = None     # K (n,), 1/s
    measured: MeasuredEffort | None = None      # τ_meas = scale·effort + offset
    estimation: EstimationSettings | None = None   # the node's estimation.* in core form

    @property
    def joint_names(self) -> list[str]:
        return list(self.dynamics.robot.joint_names)

    @property
    def effort_limits(self) -> np.ndarray:
        """URDF ``<limit effort>`` per joint (inf where absent), N·m or N."""
        return self.dynamics.robot.effort_limits.copy()


def _flatten(tree: dict, prefix: str = "") -> dict:
    flat = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(_flatten(value, name + "."))
        else:
            flat[name] = value
    return flat


def read_params_file(path: str) -> dict:
    """Flat ``ros__parameters`` of a per-robot YAML (the first node section that has them)."""
    try:
        with open(path, encoding="utf-8") as handle:
            doc = yaml.safe_load(handle)
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise ModelError(f"--params-file {path}: cannot read ({type(exc).__name__})") from None
    if isinstance(doc, dict):
        for value in doc.values():
            if isinstance(value, dict) and isinstance(value.get("ros__parameters"), dict):
                return _flatten(value["ros__parameters"])
    raise ModelError(f"--params-file {path}: no '<node>: ros__parameters:' mapping")


def _vector(values, size: int, name: str) -> tuple:
    try:
        arr = np.asarray(list(values), dtype=float)
    except (TypeError, ValueError):
        raise ModelError(f"{name}: expected {size} numbers") from None
    if arr.size != size or not np.isfinite(arr).all():
        raise ModelError(f"{name}: expected {size} finite numbers")
    return tuple(arr.tolist())


def _number(value, name: str, low: float = 0.0) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ModelError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(value) or value < low:
        raise ModelError(f"{name}: must be finite and >= {low:g}, got {value}")
    return value


def _friction(params: dict, robot: RobotModel) -> FrictionModel:
    """YAML friction, else the URDF ``<dynamics>`` defaults (the node's rule)."""
    defaults = {"viscous": robot.urdf_damping, "coulomb": robot.urdf_friction,
                "static": robot.urdf_friction, "stribeck_velocity": np.zeros(robot.n)}
    coeffs = {}
    for fld in FrictionModel.FIELDS:
        coeffs[fld] = [_number(params.get(f"friction.{joint}.{fld}", defaults[fld][i]),
                               f"friction.{joint}.{fld}") for i, joint in enumerate(robot.joint_names)]
    return FrictionModel(**coeffs)


def load_dynamics(urdf: str | None = None, params_file: str | None = None,
                  robot_description: str | None = None) -> ModelSettings:
    """The model and settings to analyse with; ``ModelError`` with a one-line reason.

    ``urdf``: a URDF file (wins over the YAML's model); ``params_file``: a
    per-robot YAML (settings, and the URDF when ``urdf`` is None);
    ``robot_description``: URDF XML recorded in the bag (used when neither
    file gives a model).
    """
    params = dict(NODE_DEFAULTS)
    if params_file:
        params.update(read_params_file(params_file))
    xml, source = None, ""
    try:
        if urdf:
            source = f"--urdf {urdf}"
            xml = read_urdf_file(urdf)
        elif params_file and str(params.get("robot_description") or "").strip():
            xml, source = str(params["robot_description"]), f"{params_file}: robot_description"
        elif params_file and params.get("urdf_path"):
            source = f"{params_file}: urdf_path {params['urdf_path']}"
            path = os.path.expanduser(str(params["urdf_path"]))
            if not os.path.isabs(path):
                path = os.path.join(os.path.dirname(os.path.abspath(params_file)), path)
            xml = read_urdf_file(path)
        elif robot_description:
            xml, source = robot_description, "robot_description recorded in the bag"
    except (ValueError, OSError) as exc:
        raise ModelError(f"{source}: {exc}") from None
    if xml is None:
        raise ModelError("no robot model: give --urdf or --params-file, or record the "
                         "robot_description topic (std_msgs/msg/String) in the bag")
    joints = params.get("joints") or None
    try:
        robot = RobotModel(xml, base_frame=params.get("base_frame") or None,
                           tip_frame=params.get("tip_frame") or None,
                           joints=list(joints) if joints else None)
        mass = _number(params["payload.mass"], "payload.mass")
        payload = Payload(mass, _vector(params["payload.com"], 3, "payload.com"),
                          _vector(params["payload.inertia"], 6, "payload.inertia"),
                          params["payload.frame"] or None).validated()
        dynamics = Dynamics(robot, gravity=_vector(params["gravity"], 3, "gravity"),
                            payload=payload, friction=_friction(params, robot))
        mode = str(params["acceleration.mode"])
        weighting = str(params["manipulability.torque_weighting"])
        if mode not in ("differentiate", "zero"):
            raise ModelError(f"acceleration.mode: '{mode}' is not one of differentiate, zero")
        dynamics.effort_weights(weighting)   # ValueError naming the setting
        gain = observer_gain(params["estimation.observer_gain"], robot.n)
        scale = np.array([_number(params.get(f"estimation.effort_scale.{j}", 1.0),
                                  f"estimation.effort_scale.{j}", -math.inf) for j in robot.joint_names])
        offset = np.array([_number(params.get(f"estimation.effort_offset.{j}", 0.0),
                                   f"estimation.effort_offset.{j}", -math.inf) for j in robot.joint_names])
        measured = MeasuredEffort(scale, offset)
        estimation = EstimationSettings(
            gain=_number(params["estimation.observer_gain"], "estimation.observer_gain"),
            frame=str(params["estimation.frame"] or "") or None,
            damping=_number(params["estimation.wrench_damping"], "estimation.wrench_damping"),
            max_rate_hz=_number(params["estimation.max_rate_hz"], "estimation.max_rate_hz"),
            thresholds=np.array([_number(params.get(f"estimation.threshold.{j}", 0.0),
                                         f"estimation.threshold.{j}") for j in robot.joint_names]),
            effort_scale=scale, effort_offset=offset, buffer_seconds=0.0)
    except ModelError:
        raise
    except ValueError as exc:
        raise ModelError(f"{source}: {exc}") from None
    return ModelSettings(
        dynamics, source, mode,
        _number(params["acceleration.filter_cutoff_hz"], "acceleration.filter_cutoff_hz"),
        _number(params["manipulability.max_rate_hz"], "manipulability.max_rate_hz"),
        weighting, params, gain, measured, estimation)
