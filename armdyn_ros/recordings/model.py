"""The robot model and node settings a recording is analysed with (one adapter).

``load_dynamics`` turns the analysis input into core objects by the node's
own rules (docs/interfaces.md, "Robot model" and "Parameters"):

* the URDF comes from ``--urdf``, else from the per-robot YAML's
  ``robot_description`` / ``urdf_path`` (``ros.config.read_params_file``: the
  node's rule, the working directory, then the YAML's folder, then the
  package config), else
  from a ``robot_description`` message found in the recording;
* ``base_frame``, ``tip_frame`` and ``joints`` of the YAML select the model
  as the node's ``NodeParameters.build_model`` does;
* every other setting (gravity, payload, friction, ``acceleration.*``,
  ``manipulability.*``, ``estimation.*``) is
  ``core.settings.settings_from_parameters`` of the YAML's
  ``ros__parameters``: the node's defaults (friction from the URDF
  ``<dynamics>``, collision thresholds from the effort limits), its checks and
  its words.  The payload frame is checked as at the node's startup (an
  unknown frame is tolerated while the payload mass is 0).

Errors are ``ModelError`` (a ``ValueError``) with a one-line reason: where the
input came from, then the core's reason.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..core import Dynamics, RobotModel, read_urdf_file
from ..core.estimation.observer import MeasuredEffort, observer_gain
from ..core.estimation.live_estimation import EstimationSettings
from ..core.settings import ModelSnapshot, Settings, settings_from_parameters
from ..ros.config import ParamsFile
from ..ros.config import read_params_file as read_yaml


class ModelError(ValueError):
    """No usable model (missing, unreadable, or settings that the node would reject)."""


@dataclass
class ModelSettings:
    """What the node would compute with: the dynamics and the node's ``Settings`` of the YAML."""

    dynamics: Dynamics
    source: str
    settings: Settings
    params: dict = field(default_factory=dict)   # the YAML's flat ros__parameters

    @property
    def acceleration_mode(self) -> str:
        return self.settings.acceleration_mode

    @property
    def filter_cutoff_hz(self) -> float:
        return self.settings.filter_cutoff_hz

    @property
    def manipulability_rate_hz(self) -> float:
        return self.settings.max_rate_hz

    @property
    def torque_weighting(self) -> str:
        return self.settings.torque_weighting

    @property
    def estimation(self) -> EstimationSettings:
        """The node's ``estimation.*`` in core form."""
        return self.settings.estimation

    @property
    def observer_gain(self) -> np.ndarray:
        """K per joint (n,), 1/s (``estimation.observer_gain``)."""
        return observer_gain(self.estimation.gain, self.dynamics.n)

    @property
    def measured(self) -> MeasuredEffort:
        """τ_meas = scale·effort + offset (``estimation.effort_scale`` / ``effort_offset``)."""
        return MeasuredEffort(self.estimation.effort_scale, self.estimation.effort_offset)

    @property
    def joint_names(self) -> list[str]:
        return list(self.dynamics.robot.joint_names)

    @property
    def effort_limits(self) -> np.ndarray:
        """URDF ``<limit effort>`` per joint (inf where absent), N·m or N."""
        return self.dynamics.robot.effort_limits.copy()


def read_params_file(path: str) -> ParamsFile:
    """``ros.config.read_params_file`` of ``--params-file``; ``ModelError`` naming it."""
    try:
        return read_yaml(path)
    except ValueError as exc:
        raise ModelError(f"--params-file {exc}") from None


def names_a_model(params: Mapping) -> bool:
    """True when a YAML's (flat) parameters give the URDF: robot_description or urdf_path."""
    return bool(str(params.get("robot_description") or "").strip() or params.get("urdf_path"))


def _urdf_xml(urdf: str | None, params_file: ParamsFile | None,
              robot_description: str | None) -> tuple[str, str]:
    """(URDF XML, its source): --urdf, the YAML's robot_description / urdf_path, the bag's."""
    xml, source = None, ""
    params = params_file.parameters if params_file else {}
    try:
        if urdf:
            source = f"--urdf {urdf}"
            xml = read_urdf_file(urdf)
        elif params_file and params_file.robot_description:
            xml, source = params_file.robot_description, f"{params_file.path}: robot_description"
        elif params_file and params.get("urdf_path"):
            source = f"{params_file.path}: urdf_path {params['urdf_path']}"
            xml = read_urdf_file(params_file.urdf_path())
        elif robot_description:
            xml, source = robot_description, "robot_description recorded in the bag"
    except (ValueError, OSError) as exc:
        raise ModelError(f"{source}: {exc}") from None
    if xml is None:
        raise ModelError("no robot model: give --urdf or --params-file, or record the "
                         "robot_description topic (std_msgs/msg/String) in the bag")
    return xml, source


def load_dynamics(urdf: str | None = None, params_file: str | None = None,
                  robot_description: str | None = None) -> ModelSettings:
    """The model and settings to analyse with; ``ModelError`` with a one-line reason.

    ``urdf``: a URDF file (wins over the YAML's model); ``params_file``: a
    per-robot YAML (settings, and the URDF when ``urdf`` is None);
    ``robot_description``: URDF XML recorded in the bag (used when neither
    file gives a model).
    """
    yaml_file = read_params_file(params_file) if params_file else None
    params = yaml_file.parameters if yaml_file else {}
    xml, source = _urdf_xml(urdf, yaml_file, robot_description)
    try:   # the node's NodeParameters.build_model
        robot = RobotModel(xml, base_frame=params.get("base_frame") or None,
                           tip_frame=params.get("tip_frame") or None,
                           joints=list(params.get("joints") or []) or None)
    except ValueError as exc:
        raise ModelError(f"{source}: {exc}") from None
    try:   # the node's NodeParameters.adopt_model (startup: strict_frame=False)
        settings = settings_from_parameters(params, robot, strict_frame=False)
    except ValueError as exc:
        raise ModelError(f"--params-file {params_file}: {exc}" if params_file else str(exc)) from None
    dynamics = ModelSnapshot(robot, settings, 0, source).make_dynamics()
    return ModelSettings(dynamics, source, settings, params)
