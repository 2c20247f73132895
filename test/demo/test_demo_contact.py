"""``armdyn_demo --scenario contact`` end to end: the real executable starts the real
armdyn_node, simulates the Panda's flange pressed on the table of config/panda_table.yaml
and dragged across it through ``~/simulate``, and writes contact.png and its summary.

Checked on the written numbers (from the action's ContactArray[]): the cone holds
(|f_t| ≤ μ f_n), sliding happens at the cone's edge (ratio 1 to 1e-9), the flange
both sticks and slides, and never goes more than 1e-6 m into the table.
"""

from __future__ import annotations

import json
import re
import subprocess

from test_demo_e2e import DEMO, HANG_GUARD, ROOT, assert_gone, environment


def test_contact_scenario_writes_its_figure_and_obeys_coulomb(tmp_path):
    proc = subprocess.run([str(DEMO), "--scenario", "contact", "--output", str(tmp_path)],
                          cwd=ROOT, env=environment(), capture_output=True, text=True,
                          timeout=HANG_GUARD)
    text = proc.stdout + proc.stderr
    assert proc.returncode == 0, text
    assert "Traceback" not in text
    pids = [int(p) for p in re.findall(r"started armdyn_node \(pid (\d+)\)", text)]
    assert len(pids) == 1, text
    assert_gone(pids)
    assert (tmp_path / "contact.png").stat().st_size > 10_000
    summary = json.loads((tmp_path / "contact_summary.json").read_text())
    assert summary["pair"] == ["panda_link8", "table"]
    assert summary["sticking_s"] > 0.5 and summary["sliding_s"] > 0.1
    assert summary["max_cone_ratio"] <= 1.0 + 1e-9
    assert all(abs(r - 1.0) < 1e-9 for r in summary["cone_ratio_while_sliding"])
    assert summary["min_gap_m"] >= -1e-6
    assert summary["slid_m"] > 1e-3
