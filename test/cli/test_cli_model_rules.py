"""One set of model rules: ``armdyn check`` and the node say the same about the same URDF.

Each broken URDF goes through ``armdyn check`` and through a real
armdyn_node (in-process): an error of check is what stops the node (same
text as the node's ValueError); the warnings of check are the node's WARN
lines, word for word; a note is check's only.  docs/cli.md's rule table is
the code's ``RULES``.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from armdyn_ros.core import RobotModel
from armdyn_ros.core.dynamics.urdf_checks import RULES
from node_helpers import overrides
from test_cli_check import LIMIT, arm, joint, link, robot, run

DOCS = Path(__file__).resolve().parents[2] / "docs" / "cli.md"
THIN = 'ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.05"'   # breaks I3 <= I1 + I2

CASES = {
    "triangle inequality": robot(*arm(l1={"inertia": THIN})),
    "massless carrier": robot(*arm(l1={"mass": None})),
    "centre of mass far out": robot(*arm(l1={"com": "0 0 1.5"})),
    "continuous without limit, effort 0": robot(
        *arm()[:3], joint("j1", "base", "l1", jtype="continuous", extra=""),
        joint("j2", "l1", "l2", extra='<limit lower="-1" upper="1" effort="0" velocity="1"/>')),
    "limit without effort": robot(
        *arm()[:3], joint("j1", "base", "l1", extra='<limit lower="-1" upper="1" velocity="1"/>'),
        joint("j2", "l1", "l2")),
    "lower above upper": robot(
        *arm()[:3], joint("j1", "base", "l1"),
        joint("j2", "l1", "l2", extra='<limit lower="2" upper="1" effort="5" velocity="1"/>')),
    "negative mass": robot(*arm(l2={"mass": "-1"})),
    "mimic of a fixed joint": robot(*arm(), link("l3"), link("l4"), joint("j3", "l2", "l3", jtype="fixed", extra=""),
                                    joint("j4", "l2", "l4", extra=LIMIT + '<mimic joint="j3"/>')),
    "round-off inertia": robot(*arm(l2={"inertia": 'ixx="-1e-9" ixy="0" ixz="0" iyy="0.01" '
                                                  'iyz="0" izz="0.01"'})),
    "massless moving subtree": robot(link("base"), link("l1"), link("l2", mass=None),
                                     joint("j1", "base", "l1"), joint("j2", "l1", "l2")),
}


def findings(tmp_path, xml, severity):
    _, report = run(tmp_path, xml)
    return [f["message"] for f in report["findings"] if f["severity"] == severity]


@pytest.mark.parametrize("case", sorted(CASES))
def test_check_and_the_node_agree(case, tmp_path, harness, capfd):
    xml = CASES[case]
    errors = findings(tmp_path, xml, "error")
    warnings = findings(tmp_path, xml, "warning")
    params = overrides("two_link_planar", robot_description=xml, base_frame="", tip_frame="")
    capfd.readouterr()
    if errors:
        with pytest.raises(ValueError) as refused:
            harness.start(params=params)
        assert str(refused.value) == errors[0]          # the node stops at check's first error
        return
    dut = harness.start(params=params)
    assert dut.snapshot() is not None                    # loaded
    logged = [line.split("robot model from parameter robot_description: ", 1)[1]
              for line in capfd.readouterr().err.splitlines()
              if "[WARN]" in line and "robot model from parameter robot_description: " in line]
    assert warnings and logged == warnings
    assert RobotModel(xml).summary.warnings == warnings


def test_the_docs_rule_table_is_the_code():
    text = DOCS.read_text()
    table = text.split("<!-- rules-table: core.dynamics.urdf_checks.RULES -->", 1)[1]
    rows = re.findall(r"^\| `(\w+)` \| (\w+) \| (.*) \|$", table.split("\n\n")[0], flags=re.M)
    assert {name: (severity, words) for name, severity, words in rows} == RULES


def test_the_root_link_is_not_judged_by_the_size_rules(tmp_path, harness, capfd):
    """The root never moves (its inertia enters no joint torque): a pedestal's COM far from its
    origin is not a units mistake of the arm; the same COM on a moving link is one."""
    pedestal = robot(*arm(base={"com": "0 0 -3.0"}))
    assert findings(tmp_path, pedestal, "warning") == []
    assert RobotModel(pedestal).summary.warnings == []
    moving = robot(*arm(l2={"com": "0 0 -3.0"}))
    assert [m for m in findings(tmp_path, moving, "warning") if "centre of mass" in m]
