"""Two nodes with one fully qualified name: the later one warns at start-up (graph_checks)."""

from __future__ import annotations

import threading

from armdyn_ros.ros.graph_checks import same_name_count
from rel_helpers import NodeProcess


def test_a_second_armdyn_with_the_same_name_warns(harness, namespace):
    dut = harness.start("ur5e")
    assert harness.spin_until(lambda: same_name_count(dut) == 1, 10.0)   # alone: itself only
    twin = NodeProcess(robot="ur5e", namespace=namespace)   # the real executable, same /ns/armdyn
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(iter(twin.proc.stderr.readline, "")),
                              daemon=True)
    reader.start()
    words = f"1 other node(s) named {namespace}/armdyn on the ROS graph"
    try:
        assert harness.spin_until(lambda: same_name_count(dut) == 2, 30.0), "twin not discovered"
        assert harness.spin_until(lambda: any(words in line and "[WARN]" in line for line in lines),
                                  30.0), "".join(lines)
    finally:
        twin.proc.terminate()
        twin.proc.wait(15.0)
        reader.join(5.0)
    assert twin.proc.returncode == 0, "".join(lines)
