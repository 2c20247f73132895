"""``armdyn check``: broken URDFs written here, and the three bundled robots.

Every broken model is also given to the core loader (RobotModel): whatever the
checker calls an error must be something armdyn refuses (or a model whose
mass matrix is singular), so the two cannot drift apart silently.
"""

from __future__ import annotations

import os
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import yaml

from armdyn_ros.cli import commands as cli
from armdyn_ros.core import RobotModel

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CONFIG = os.path.join(ROOT, "config")
G = 9.81
UNIT = 'ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"'
LIMIT = '<limit lower="-3" upper="3" effort="50" velocity="2"/>'


def link(name, mass="1.0", inertia=UNIT, com="0 0 0"):
    if mass is None:
        return f'<link name="{name}"/>'
    return (f'<link name="{name}"><inertial><origin xyz="{com}"/><mass value="{mass}"/>'
            f'<inertia {inertia}/></inertial></link>')


def joint(name, parent, child, jtype="revolute", extra=LIMIT, xyz="0 0 0.3"):
    return (f'<joint name="{name}" type="{jtype}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}"/><axis xyz="0 1 0"/>{extra}</joint>')


def robot(*parts):
    return '<?xml version="1.0"?>\n<robot name="t">' + "".join(parts) + "</robot>"


def arm(**links):
    """A 2-joint chain base -> l1 -> l2 with per-link overrides (mass/inertia/com)."""
    spec = {"base": {}, "l1": {}, "l2": {}}
    for name, kwargs in links.items():
        spec[name] = kwargs
    return [link(n, **kw) for n, kw in spec.items()] + [joint("j1", "base", "l1"), joint("j2", "l1", "l2")]


def run(tmp_path, xml, *args, name="robot.urdf"):
    path = tmp_path / name
    path.write_text(xml)
    return run_file(str(path), *args)


def run_file(path, *args):
    """(exit code, report dict) of ``armdyn check --format yaml`` run in-process."""
    import contextlib
    import io
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = cli.main(["check", path, "--format", "yaml", *args])
    return code, (yaml.safe_load(out.getvalue()) if out.getvalue() else None)


def messages(report, severity):
    """'subject: message' of every finding of ``severity``."""
    return [f"{f['subject']}: {f['message']}" for f in report["findings"] if f["severity"] == severity]


def core_refuses(xml):
    try:
        RobotModel(xml)
    except ValueError:
        return True
    return False


# ------------------------------------------------------------- broken models
def test_negative_mass_is_an_error(tmp_path):
    xml = robot(*arm(l1={"mass": "-2.0"}))
    code, rep = run(tmp_path, xml)
    assert code == 1
    assert any("link 'l1'" in m and "mass must be positive" in m for m in messages(rep, "error"))
    assert core_refuses(xml)


def test_indefinite_inertia_is_an_error(tmp_path):
    bad = 'ixx="0.01" ixy="0.02" ixz="0" iyy="0.01" iyz="0" izz="0.01"'  # eigenvalues -0.01, 0.01, 0.03
    xml = robot(*arm(l2={"inertia": bad}))
    code, rep = run(tmp_path, xml)
    assert code == 1
    err = [m for m in messages(rep, "error") if "link 'l2'" in m]
    assert err and "not positive definite" in err[0] and "-0.01" in err[0]
    assert core_refuses(xml)


def test_triangle_inequality_violation_is_a_warning_as_in_the_node(tmp_path):
    # principal moments 0.01, 0.01, 0.05: positive definite but 0.05 > 0.01 + 0.01
    thin = 'ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.05"'
    xml = robot(*arm(l1={"inertia": thin}))
    code, rep = run(tmp_path, xml)
    assert code == 0 and rep["dynamics_evaluated"]
    warned = [f["message"] for f in rep["findings"] if f["severity"] == "warning"]
    assert len(warned) == 1 and "l1" in warned[0] and "triangle inequality" in warned[0]
    # the node loads it and logs the very same words
    assert RobotModel(xml).summary.warnings == warned


def test_all_problems_are_collected_not_only_the_first(tmp_path):
    bad = 'ixx="0.01" ixy="0.02" ixz="0" iyy="0.01" iyz="0" izz="0.01"'
    xml = robot(link("base"), link("l1", mass="-1"), link("l2", inertia=bad), link("l3"),
                joint("j1", "base", "l1"), joint("j2", "l1", "l2"),
                joint("j3", "l2", "l3", extra=LIMIT + '<mimic joint="nowhere"/>'))
    code, rep = run(tmp_path, xml)
    errors = messages(rep, "error")
    assert code == 1
    assert any("'l1'" in m and "mass" in m for m in errors)
    assert any("'l2'" in m and "positive definite" in m for m in errors)
    assert any("j3" in f["subject"] and "mimic" in f["message"]
               for f in rep["findings"] if f["severity"] == "error")
    assert rep["dynamics_evaluated"] is False


def test_mimic_joint_loads_and_is_noted(tmp_path):
    xml = robot(*arm(), link("finger"), joint("j3", "l2", "finger", extra=LIMIT + '<mimic joint="j2" multiplier="2"/>'))
    code, rep = run(tmp_path, xml)
    assert code == 0 and rep["dynamics_evaluated"]
    notes = [f for f in rep["findings"] if f["severity"] == "note" and "j3" in f["subject"]]
    assert any("follows 'j2'" in f["message"] for f in notes)
    # the mimic joint has no state: the node's model names j1 and j2 only
    assert RobotModel(xml).joint_names == ["j1", "j2"]


def test_massless_moving_subtree_is_an_error(tmp_path):
    # j2 moves l2 and tool, both without inertial: M has a zero row and column
    xml = robot(link("base"), link("l1"), link("l2", mass=None), link("tool", mass=None),
                joint("j1", "base", "l1"), joint("j2", "l1", "l2"),
                joint("tj", "l2", "tool", jtype="fixed", extra=""))
    code, rep = run(tmp_path, xml)
    assert code == 1
    err = [f for f in rep["findings"] if f["severity"] == "error"]
    assert len(err) == 1 and err[0]["subject"] == "joint 'j2'" and "singular" in err[0]["message"]
    assert core_refuses(xml)
    row = {r["name"]: r for r in rep["links"]}
    assert row["l2"]["subtree_mass"] == 0.0 and row["l1"]["subtree_mass"] == 1.0


def test_massless_link_carrying_joints_is_a_warning(tmp_path):
    # l1 is massless but l2 (1 kg) hangs behind j2: M stays regular, armdyn loads it
    xml = robot(*arm(l1={"mass": None}))
    code, rep = run(tmp_path, xml)
    assert code == 0
    assert any("'l1'" in f["subject"] and "massless" in f["message"]
               for f in rep["findings"] if f["severity"] == "warning")
    assert not core_refuses(xml)


def test_missing_limits(tmp_path):
    """urdfdom refuses revolute/prismatic joints without effort or velocity: errors.

    A continuous joint may have no <limit> at all: a warning (nothing to check against).
    """
    xml = robot(*arm()[:3], joint("j1", "base", "l1", extra='<limit lower="-1" upper="1" velocity="1"/>'),
                joint("j2", "l1", "l2", jtype="prismatic", extra=""))
    code, rep = run(tmp_path, xml)
    errors = [f for f in rep["findings"] if f["severity"] == "error"]
    assert code == 1 and core_refuses(xml)
    assert {f["subject"] for f in errors} == {"joint 'j1'", "joint 'j2'"}
    assert errors[0]["message"].endswith(": effort missing")
    assert errors[1]["message"].endswith(": effort and velocity missing")
    with pytest.raises(ValueError) as refused:   # the node's loader: the same words
        RobotModel(xml)
    assert str(refused.value) == errors[0]["message"]
    xml = robot(*arm()[:3], joint("j1", "base", "l1", jtype="continuous", extra=""),
                joint("j2", "l1", "l2", extra='<limit lower="-1" upper="1" effort="0" velocity="1"/>'))
    code, rep = run(tmp_path, xml)
    warnings = [f for f in rep["findings"] if f["severity"] == "warning"]
    assert code == 0 and not core_refuses(xml)
    assert [f["subject"] for f in warnings] == ["joint 'j1'", "joint 'j2'"]
    rows = {r["name"]: r for r in rep["joints"]}
    assert rows["j1"]["effort"] is None and rows["j1"]["percent_of_effort"] is None
    assert rows["j2"]["percent_of_effort"] is None  # effort 0 = no limit
    assert rows["j1"]["gravity_torque"] is not None


def test_two_roots_is_an_error(tmp_path):
    xml = robot(*arm(), link("stray"))
    code, rep = run(tmp_path, xml)
    assert code == 1
    err = [m for m in messages(rep, "error") if "root" in m]
    assert err and "found 2" in err[0] and "base" in err[0] and "stray" in err[0]
    assert core_refuses(xml)


def test_garbage_xml_is_unreadable(tmp_path, capsys):
    code, rep = run(tmp_path, "<robot name='x'><link name='a'></robot")
    assert code == 2 and rep is None
    assert "not well-formed XML" in capsys.readouterr().err


@pytest.mark.parametrize("text", ["", "not xml at all", "<sdf version='1.6'/>"])
def test_non_urdf_inputs_are_unreadable(tmp_path, text):
    assert run(tmp_path, text)[0] == 2


def test_missing_file_is_unreadable(tmp_path):
    assert run_file(str(tmp_path / "nope.urdf"))[0] == 2


def test_unsupported_type_negative_limit_and_bad_range(tmp_path):
    xml = robot(link("base"), link("l1"), link("l2"),
                joint("j1", "base", "l1", jtype="planar"),
                joint("j2", "l1", "l2", extra='<limit lower="2" upper="1" effort="-5" velocity="1"/>'))
    code, rep = run(tmp_path, xml)
    errors = messages(rep, "error")
    assert code == 1
    assert any("'planar' is not supported" in m for m in errors)
    assert any("effort must be >= 0" in m for m in errors)
    assert any("lower 2 > upper 1" in m for m in errors)


def test_com_far_outside_the_link_is_a_warning(tmp_path):
    # child joint origin 0.3 m away: bound 2*0.3 + 0.5 = 1.1 m; COM at 1.5 m (mm typed as m?)
    xml = robot(*arm(l1={"com": "0 0 1.5"}))
    code, rep = run(tmp_path, xml)
    assert code == 0
    warn = [m for m in messages(rep, "warning") if "centre of mass" in m]
    assert len(warn) == 1 and "l1" in warn[0]
    # just inside the bound: no warning
    assert not [m for m in messages(run(tmp_path, robot(*arm(l1={"com": "0 0 1.09"})))[1], "warning")
                if "centre of mass" in m]


def test_inertia_in_wrong_units_is_a_warning(tmp_path):
    # 1 kg with I = 1e4 kg m^2 (kg mm^2 typed as kg m^2): radius of gyration 100 m
    huge = 'ixx="1e4" ixy="0" ixz="0" iyy="1e4" iyz="0" izz="1e4"'
    code, rep = run(tmp_path, robot(*arm(l2={"inertia": huge})))
    assert code == 0
    assert any("radius of gyration" in m and "l2" in m for m in messages(rep, "warning"))


def test_continuous_joint_is_noted(tmp_path):
    xml = robot(*arm()[:3], joint("j1", "base", "l1", jtype="continuous",
                                  extra='<limit effort="50" velocity="2"/>'), joint("j2", "l1", "l2"))
    code, rep = run(tmp_path, xml)
    assert code == 0
    assert any("continuous" in m for m in messages(rep, "note"))


# --------------------------------------------------------- gravity torques
def test_two_link_planar_gravity_torques_closed_form():
    """G1 = (m1 lc1 + m2 l1) g cos q1 + m2 lc2 g cos(q1+q2), G2 = m2 lc2 g cos(q1+q2)."""
    m1, m2, l1, lc1, lc2 = 2.0, 1.0, 0.5, 0.25, 0.2
    path = os.path.join(CONFIG, "two_link_planar.yaml")
    for q1, q2 in ((0.0, 0.0), (0.3, -0.7), (-1.2, 2.5)):
        code, rep = run_file(path, "--positions", f"joint1={q1},joint2={q2}")
        assert code == 0
        g1 = (m1 * lc1 + m2 * l1) * G * np.cos(q1) + m2 * lc2 * G * np.cos(q1 + q2)
        g2 = m2 * lc2 * G * np.cos(q1 + q2)
        rows = {r["name"]: r for r in rep["joints"]}
        assert rows["joint1"]["gravity_torque"] == pytest.approx(g1, abs=1e-12)
        assert rows["joint2"]["gravity_torque"] == pytest.approx(g2, abs=1e-12)
        assert rows["joint1"]["percent_of_effort"] == pytest.approx(100 * abs(g1) / 50.0)
        assert rows["joint2"]["percent_of_effort"] == pytest.approx(100 * abs(g2) / 20.0)


def test_gravity_override_and_unknown_pose_joint():
    path = os.path.join(CONFIG, "two_link_planar.yaml")
    code, rep = run_file(path, "--gravity", "0,0,-9.81")  # perpendicular to the plane: G = 0
    assert code == 0 and all(r["gravity_torque"] == 0.0 for r in rep["joints"] if r["type"] != "fixed")
    code, rep = run_file(path, "--positions", "elbow=0.1")
    assert code == 1 and any("unknown joint" in m for m in messages(rep, "error"))
    assert run_file(path, "--gravity", "1,2")[0] == 2


# --------------------------------------------------------------- bundled robots
@pytest.mark.parametrize("robot_name", ["two_link_planar", "ur5e", "panda"])
@pytest.mark.parametrize("suffix", [".urdf", ".yaml"])
def test_bundled_robots_pass(robot_name, suffix):
    code, rep = run_file(os.path.join(CONFIG, robot_name + suffix))
    assert code == 0, messages(rep, "error")
    assert rep["dynamics_evaluated"] and not messages(rep, "warning")
    # total mass against an independent sum over the URDF's <mass> elements
    tree = ET.parse(os.path.join(CONFIG, robot_name + ".urdf"))
    expected = sum(float(m.get("value")) for m in tree.iter("mass"))
    assert rep["total_mass"] == pytest.approx(expected, rel=1e-12)
    movable = [r for r in rep["joints"] if r["type"] != "fixed"]
    assert all(r["gravity_torque"] is not None and r["percent_of_effort"] is not None for r in movable)


def test_yaml_input_errors(tmp_path):
    broken = tmp_path / "broken.urdf"
    broken.write_text(robot(*arm(l1={"mass": "-1"})))
    cfg = tmp_path / "robot.yaml"
    cfg.write_text("/**:\n  ros__parameters:\n    urdf_path: broken.urdf\n")
    assert run_file(str(cfg))[0] == 1  # urdf_path relative to the YAML's folder
    cfg.write_text("armdyn:\n  not_parameters: {}\n")
    assert run_file(str(cfg))[0] == 2
    cfg.write_text("/**:\n  ros__parameters:\n    urdf_path: missing.urdf\n")
    assert run_file(str(cfg))[0] == 2
    good = tmp_path / "good.urdf"
    good.write_text(robot(*arm()))
    cfg.write_text("/**:\n  ros__parameters:\n    urdf_path: good.urdf\n    gravity: [0, 0]\n"
                   "    friction:\n      j1: {viscous: -1.0}\n      elbow: {viscous: 1.0}\n")
    code, rep = run_file(str(cfg))
    assert code == 1
    assert any("gravity" in m for m in messages(rep, "error"))
    assert any("friction.viscous" in m for m in messages(rep, "error"))
    assert any("friction.elbow" in m for m in messages(rep, "warning"))


def test_text_report_and_console_script(tmp_path):
    """The installed console script: readable table, exit codes 0 / 1 / 2."""
    exe = os.path.join(os.path.dirname(sys.executable), "armdyn")
    ok = subprocess.run([exe, "check", os.path.join(CONFIG, "ur5e.yaml")],
                        capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0, ok.stderr
    assert "shoulder_lift_joint" in ok.stdout and "Total mass 20.6000 kg" in ok.stdout
    assert "-> exit 0" in ok.stdout
    bad = tmp_path / "bad.urdf"
    bad.write_text(robot(*arm(l1={"mass": "0"})))
    res = subprocess.run([exe, "check", str(bad)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 1 and "ERROR" in res.stdout and "l1" in res.stdout
    bad.write_text("garbage")
    assert subprocess.run([exe, "check", str(bad)], capture_output=True, timeout=120).returncode == 2


def test_branching_movable_joints_without_tip_frame_are_evaluated(tmp_path):
    xml = robot(*arm(), link("l3"), joint("j3", "l1", "l3"))  # j2 and j3 both hang off l1
    code, rep = run(tmp_path, xml)
    assert code == 0 and rep["dynamics_evaluated"]
    notes = [m for m in messages(rep, "note") if m.startswith("model: tip_frame ")]
    assert len(notes) == 1 and notes[0].startswith("model: tip_frame l2: ")
    assert RobotModel(xml).tip_frame == rep["tip_frame"] == "l2"   # the node's choice


TIP_DATA = os.path.join(ROOT, "test", "core", "data")


@pytest.mark.parametrize("urdf, tip", [("industrial_arm.urdf", "tool0"),
                                       ("arm_fixed_fingers.urdf", "hand")])
def test_check_reports_the_nodes_default_tip(urdf, tip):
    """armdyn check and the node (RobotModel) pick the same tip on a single chain."""
    path = os.path.join(TIP_DATA, urdf)
    code, rep = run_file(path)
    assert code == 0 and rep["tip_frame"] == tip
    assert RobotModel.from_urdf_file(path).tip_frame == tip
    assert any(m.startswith(f"model: tip_frame {tip}: ") for m in messages(rep, "note"))
    assert [a["end"] for a in rep["arms"]] == [tip]
    import contextlib
    import io
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert cli.main(["check", path]) == 0
    assert f"tip_frame {tip}" in out.getvalue()


def test_faults_found_by_the_core_loader_are_errors(tmp_path):
    code, rep = run(tmp_path, robot(*arm()), "--base-frame", "l2")
    assert code == 1
    assert any(m.startswith("model: base_frame:") for m in messages(rep, "error"))
    code, rep = run(tmp_path, robot(*arm()), "--tip-frame", "nowhere")
    assert code == 1 and any("unknown frame 'nowhere'" in m for m in messages(rep, "error"))


def test_joints_of_one_arm_give_its_tip_and_a_bad_joint_is_an_error(tmp_path):
    """The joints parameter decides what is movable, as in the node: one arm of two is a chain."""
    path = os.path.join(TIP_DATA, "two_arm_torso.urdf")
    left = [f"left_{j}" for j in ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
                                  "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")]
    cfg = tmp_path / "left.yaml"
    cfg.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"urdf_path": path, "joints": left}}}))
    code, rep = run_file(str(cfg))
    assert code == 0 and rep["tip_frame"] == "left_tool0"
    cfg.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"urdf_path": path,
                                                              "joints": ["nope"]}}}))
    code, rep = run_file(str(cfg))
    assert code == 1
    assert any("'nope' is not a movable joint" in m for m in messages(rep, "error"))
    assert not any("needs tip_frame" in m for m in messages(rep, "note"))


def test_check_prints_the_arms_the_node_finds(tmp_path):
    from whole_robots import panda_gripper, two_arm_torso
    for xml in (two_arm_torso(), panda_gripper()):
        code, rep = run(tmp_path, xml)
        robot = RobotModel(xml)
        assert code == 0 and rep["dynamics_evaluated"]
        assert [(a["joints"], a["end"]) for a in rep["arms"]] == [
            (list(a.joints), a.end) for a in robot.arms]
        assert rep["tip_frame"] == robot.tip_frame
    assert [a["end"] for a in rep["arms"]] == ["panda_hand_tcp"]
