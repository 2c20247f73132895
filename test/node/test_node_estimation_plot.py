"""docs/examples/push_node_plot.py (the node figure of docs/estimation.md) still runs as
written: armdyn_sim and armdyn_node over DDS, the push estimated."""

from __future__ import annotations

import os
import runpy

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def test_push_node_plot_writes_the_figure(tmp_path):
    pytest.importorskip("matplotlib")
    script = runpy.run_path(os.path.join(ROOT, "docs", "examples", "push_node_plot.py"))
    out = tmp_path / "push_node.png"
    assert script["main"](["--output", str(out)]) == 0
    assert out.stat().st_size > 10_000
