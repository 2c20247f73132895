"""``armdyn call simulate`` with contact: --surface / --scene / --contact-frame / --wrench.

Against the real armdyn_node (UR5e, in-process over the real RMW): tool0
starts on a table and a wrench pushes it down with the arm floating
(gravity compensation, no friction), so the table carries the push alone;
the written CSV/YAML contact columns must say STICKING with f = −push.
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from armdyn_ros.cli import commands as cli
from armdyn_ros.cli.scene import parse_surface, parse_wrench, read_scene
from armdyn_ros.cli.trajectory_io import read_trajectory, trajectory_from_csv
from armdyn_ros.core import Dynamics, RobotModel
from node_helpers import urdf_text

PRESS = [0.0, -1.9, 1.9, -1.57, -1.57, 0.0]
NAMES = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
         "wrist_2_joint", "wrist_3_joint"]
PUSH = 15.0


def positions() -> str:
    return ",".join(f"{n}={q}" for n, q in zip(NAMES, PRESS))


def scene_numbers():
    dyn = Dynamics(RobotModel(urdf_text("ur5e"), tip_frame="tool0"))
    tip, rotation = dyn.frame_pose(np.array(PRESS))
    force_tool = rotation.T @ np.array([0.0, 0.0, -PUSH])
    return tip, force_tool


def test_surface_and_wrench_options_write_the_contact_columns(harness, tmp_path, capsys):
    node = harness.start("ur5e").get_fully_qualified_name()
    tip, force_tool = scene_numbers()
    out = tmp_path / "sim.csv"
    code = cli.main(["call", "simulate", "--node", node, "--positions", positions(),
                     "--duration", "0.1", "--output-rate", "100", "--gravity-compensation",
                     "--no-friction", "--no-progress",
                     "--surface", "table:{:.17g},{:.17g},{:.17g}:0,0,1:0.4".format(*tip),
                     "--contact-frame", "tool0",
                     "--wrench", "tool0:{:.17g},{:.17g},{:.17g}".format(*force_tool),
                     "--format", "csv", "-o", str(out), "--timeout", "30"])
    assert code == 0, capsys.readouterr().err
    header = out.read_text().splitlines()[0].split(",")
    for suffix in ("state", "fx", "fy", "fz", "gap"):
        assert f"contact.tool0.table.{suffix}" in header
    traj = trajectory_from_csv(out.read_text())
    assert traj.joint_names == NAMES  # the contact columns are not joints
    c = traj.contacts
    assert c.pairs == [("tool0", "table")]
    assert (c.state[:, 0] == 1).all()  # STICKING
    np.testing.assert_allclose(c.force[:, 0, 2], PUSH, rtol=1e-6)
    np.testing.assert_allclose(c.force[:, 0, :2], 0.0, atol=1e-6 * PUSH)
    assert np.abs(c.gap).max() < 1e-6


def test_scene_file_and_yaml_output(harness, tmp_path, capsys):
    node = harness.start("ur5e").get_fully_qualified_name()
    tip, force_tool = scene_numbers()
    scene = tmp_path / "scene.yaml"
    scene.write_text(yaml.safe_dump({
        "surfaces": [{"name": "table", "point": [float(x) for x in tip], "normal": [0, 0, 2]},
                     {"name": "wall", "point": [5.0, 0.0, 0.0], "normal": [-1, 0, 0],
                      "friction": 0.2}],
        "frames": ["tool0"],
        "wrenches": [{"frame": "tool0", "force": [float(x) for x in force_tool]}]}))
    out = tmp_path / "sim.yaml"
    code = cli.main(["call", "simulate", "--node", node, "--positions", positions(),
                     "--duration", "0.05", "--output-rate", "100", "--gravity-compensation",
                     "--no-friction", "--no-progress", "--scene", str(scene),
                     "--format", "yaml", "-o", str(out), "--timeout", "30"])
    assert code == 0, capsys.readouterr().err
    doc = yaml.safe_load(out.read_text())
    for point in doc["points"]:
        table, wall = point["contacts"]
        assert (table["frame"], table["surface"], table["state"]) == ("tool0", "table",
                                                                      "STICKING")
        assert abs(table["force"][2] - PUSH) <= 1e-6 * PUSH
        assert wall["state"] == "SEPARATED" and wall["force"] == [0.0, 0.0, 0.0]
        assert wall["gap"] > 4.0
    assert read_trajectory(str(out)).positions.shape[1] == 6


def test_bad_scene_options_are_refused_naming_them(tmp_path, capsys):
    for text, expected in [("t:0,0,0:0,0,0", "--surface t.normal"),
                           ("t:0,0,0:0,0,1:-1", "--surface t.friction"),
                           ("t:0,0:0,0,1", "--surface t point"), ("t", "NAME:px,py,pz")]:
        with pytest.raises(ValueError, match=expected):
            parse_surface(text)
    with pytest.raises(ValueError, match="3 or 6"):
        parse_wrench("tool0:1,2")
    assert parse_wrench("tool0:1,2,3") == ("tool0", [1.0, 2.0, 3.0, 0.0, 0.0, 0.0])
    bad = tmp_path / "bad.yaml"
    bad.write_text("surfaces:\n  - {name: t, point: [0, 0, 0]}\n")
    with pytest.raises(ValueError, match=r"surfaces\[0\].normal"):
        read_scene(str(bad))
    code = cli.main(["call", "simulate", "--node", "/nowhere", "--positions", "a=0",
                     "--duration", "1", "--surface", "t:0,0,0:0,0,0"])
    assert code == 2 and "--surface t.normal" in capsys.readouterr().err
