"""config/armdyn.rviz: a valid RViz 2 configuration showing what armdyn_node publishes, installed
with the package (setup.py's data_files take every file of config/)."""

from __future__ import annotations

import re
from glob import glob
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]
RVIZ = ROOT / "config" / "armdyn.rviz"


def displays() -> dict[str, dict]:
    doc = yaml.safe_load(RVIZ.read_text(encoding="utf-8"))
    return {d["Class"]: d for d in doc["Visualization Manager"]["Displays"]}


def test_rviz_config_shows_the_robot_the_frames_and_the_ellipsoids():
    shown = displays()
    assert {"rviz_default_plugins/RobotModel", "rviz_default_plugins/TF",
            "rviz_default_plugins/MarkerArray"} <= set(shown)
    # the node's markers topic as docs/interfaces.md names it (~ = /armdyn)
    table = (ROOT / "docs" / "interfaces.md").read_text(encoding="utf-8")
    assert re.search(r"\| `~/manipulability_markers` \| publication \| `visualization_msgs/msg/MarkerArray`",
                     table)
    assert shown["rviz_default_plugins/MarkerArray"]["Topic"]["Value"] == "/armdyn/manipulability_markers"
    model = shown["rviz_default_plugins/RobotModel"]["Description Topic"]
    assert model["Value"] == "/robot_description" and model["Durability Policy"] == "Transient Local"
    assert "config/armdyn.rviz" in table


def test_rviz_config_is_installed():
    setup = (ROOT / "setup.py").read_text(encoding="utf-8")
    # named, or taken with every file of config/
    assert "config/armdyn.rviz" in setup or ("glob('config/*')" in setup and str(RVIZ) in glob(
        str(ROOT / "config" / "*")))
