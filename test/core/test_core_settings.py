"""The one settings builder (``core.settings``): defaults, URDF friction defaults, YAML overrides.

armdyn_node, armdyn_sim, the demo plots and ``armdyn check`` build their
settings from the same parameter values here, so a params YAML without
friction entries gets the URDF ``<dynamics>`` everywhere (viscous = damping,
coulomb = static = friction).
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from armdyn_ros.cli import model_check
from armdyn_ros.core import Payload, RobotModel
from armdyn_ros.core.settings import SPECS, build_settings, settings_from_parameters

CONFIG = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))),
                      "config")


def urdf_with_dynamics(damping=(0.3, 0.05), friction=(0.2, 0.1)) -> str:
    """The bundled two-link arm with these ``<dynamics>`` of its two joints."""
    with open(os.path.join(CONFIG, "two_link_planar.urdf"), encoding="utf-8") as handle:
        xml = handle.read()
    for name, d, f in zip(("joint1", "joint2"), damping, friction):
        start = xml.index(f'<joint name="{name}"')
        old = xml.index("<dynamics", start)
        end = xml.index("/>", old) + 2
        xml = xml[:old] + f'<dynamics damping="{d}" friction="{f}"/>' + xml[end:]
    return xml


def test_missing_values_take_the_declared_defaults():
    settings = build_settings({}, None)
    defaults = {s.name: s.default for s in SPECS}
    assert settings.gravity == tuple(defaults["gravity"])
    assert settings.acceleration_mode == defaults["acceleration.mode"]
    assert settings.filter_cutoff_hz == defaults["acceleration.filter_cutoff_hz"]
    assert settings.integrator == defaults["simulation.integrator"]
    assert settings.payload == Payload()
    assert settings.friction is None


def test_friction_defaults_come_from_the_urdf_and_the_yaml_overrides_them():
    robot = RobotModel(urdf_with_dynamics())
    np.testing.assert_allclose(robot.urdf_damping, [0.3, 0.05])
    settings = settings_from_parameters({"gravity": [0.0, 0.0, -9.81],
                                         "friction": {"joint2": {"viscous": 0.7}}}, robot)
    np.testing.assert_allclose(settings.friction.viscous, [0.3, 0.7])
    np.testing.assert_allclose(settings.friction.coulomb, [0.2, 0.1])
    np.testing.assert_allclose(settings.friction.static, [0.2, 0.1])
    np.testing.assert_allclose(settings.friction.stribeck_velocity, [0.0, 0.0])


def test_the_demo_plots_read_a_yaml_as_the_node_does(tmp_path):
    """A YAML without friction entries: the plots' dynamics carry the URDF friction."""
    from armdyn_ros.demo import plots
    (tmp_path / "arm.urdf").write_text(urdf_with_dynamics())
    (tmp_path / "arm.yaml").write_text(
        "/**:\n  ros__parameters:\n    urdf_path: arm.urdf\n    gravity: [0.0, 0.0, -9.81]\n"
        "    friction:\n      joint2: {viscous: 0.7}\n")
    bundled = plots.load_bundled("arm", tmp_path)
    friction = bundled.dynamics.friction
    np.testing.assert_allclose(friction.viscous, [0.3, 0.7])
    np.testing.assert_allclose(friction.coulomb, [0.2, 0.1])
    np.testing.assert_allclose(friction.static, [0.2, 0.1])


def test_armdyn_check_refuses_what_the_builder_refuses(tmp_path):
    (tmp_path / "arm.urdf").write_text(urdf_with_dynamics())
    params = tmp_path / "arm.yaml"
    params.write_text("/**:\n  ros__parameters:\n    urdf_path: arm.urdf\n"
                      "    friction:\n      joint1: {coulomb: -1.0}\n")
    report = model_check.check_model(model_check.load_input(str(params)))
    assert any("coulomb" in f.message for f in report.findings if f.severity == "error")
    with pytest.raises(ValueError, match="friction.joint1.coulomb"):
        settings_from_parameters({"friction": {"joint1": {"coulomb": -1.0}}},
                                 RobotModel(urdf_with_dynamics()))


@pytest.mark.parametrize("inertia, reason", [
    ((1.0, 0.0, 0.0, -1.0, 0.0, 1.0), "not positive definite"),
    ((1.0, 0.0, 0.0, 1.0, 0.0, 0.0), "not positive definite"),
    ((1.0, 0.0, 0.0, 1.0, 0.0, 3.0), "triangle inequality"),
])
@pytest.mark.parametrize("mass", [0.0, 2.0])
def test_payload_inertia_has_one_rule(inertia, reason, mass):
    """The core and the parameters refuse the same payload inertias, whatever the mass."""
    with pytest.raises(ValueError, match=reason):
        Payload(mass, (0.0, 0.0, 0.0), inertia).validated()
    with pytest.raises(ValueError, match=reason):
        build_settings({"payload.mass": mass, "payload.inertia": list(inertia)}, None)
