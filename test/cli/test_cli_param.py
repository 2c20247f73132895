"""``armdyn param list|get|set`` against a real armdyn_node (rclpy's parameter services)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from armdyn_ros.cli import param as cp
from node_helpers import overrides
from test_cli_echo import finish

ARMDYN = os.path.join(os.path.dirname(sys.executable), "armdyn")


def param(harness, *args) -> tuple[int, str, str]:
    """Run the console script while the harness spins the node under test."""
    return finish(harness, subprocess.Popen([ARMDYN, "param", *map(str, args)],
                                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                            text=True))


@pytest.fixture
def dut(harness):
    return harness.start(params=overrides("two_link_planar"))


def test_list_and_get(harness, dut):
    name = dut.get_fully_qualified_name()
    code, out, err = param(harness, "list", name)
    assert code == 0, err
    names = out.splitlines()
    assert names == sorted(names) and set(names) == set(dut._parameters)
    assert {"gravity", "qos.external_wrench", "friction.joint2.viscous"} <= set(names)
    code, out, _ = param(harness, "get", name, "gravity")
    assert code == 0 and out == "[0.0, -9.81, 0.0]\n"
    code, out, _ = param(harness, "get", name, "qos.external_wrench")
    assert code == 0 and out == "reliable\n"
    code, _, err = param(harness, "get", name, "no.such")
    assert code == 1 and "no.such is not set" in err


def test_set_converts_yaml_to_the_declared_type(harness, dut):
    name = dut.get_fully_qualified_name()
    code, out, err = param(harness, "set", name, "gravity", "[0, 0, -9.81]")   # integers
    assert code == 0, err
    assert list(dut.get_parameter("gravity").value) == [0.0, 0.0, -9.81]
    assert dut.snapshot().settings.gravity == (0.0, 0.0, -9.81)   # the node applied it
    code, _, err = param(harness, "set", name, "payload.mass", "2")
    assert code == 0, err
    assert dut.get_parameter("payload.mass").value == 2.0
    code, _, err = param(harness, "set", name, "acceleration.mode", "zero")
    assert code == 0 and dut.snapshot().settings.acceleration_mode == "zero", err


@pytest.mark.parametrize("name, value, code, words", [
    ("gravity", "[0, 0]", 1, "refused gravity = [0.0, 0.0]: gravity: expected 3 values, got 2"),
    ("friction.joint1.viscous", "-1", 1, "friction.joint1.viscous"),
    ("qos.external_wrench", "best_effort", 1, "read-only"),
    ("acceleration.mode", "sometimes", 1, "acceleration.mode: 'sometimes' is not one of"),
    ("payload.mass", "heavy", 2, "expected a double, got 'heavy'"),
    ("gravity", "up", 2, "expected a double[]"),
    ("no.such", "1", 1, "no.such is not declared"),
])
def test_refusals_print_the_reason(harness, dut, name, value, code, words):
    before = dut.get_parameter(name).value if dut.has_parameter(name) else None
    got, out, err = param(harness, "set", dut.get_fully_qualified_name(), name, value)
    assert got == code and words in err and out == ""
    if before is not None:
        assert dut.get_parameter(name).value == before


def test_unknown_node_exits_3_within_the_timeout(harness, namespace):
    code, _, err = param(harness, "list", f"{namespace}/nobody", "--timeout", 2)
    assert code == 3
    assert f"node {namespace}/nobody: its parameter service list_parameters did not answer " \
           "within 2 s" in err


@pytest.mark.parametrize("text, kind, expected", [
    ("0.5", cp.DOUBLE, 0.5), ("1", cp.DOUBLE, 1.0), ("[0,0,-9.81]", cp.DOUBLE_ARRAY, [0, 0, -9.81]),
    ("true", cp.BOOL, True), ("3", cp.INTEGER, 3), ("3.0", cp.INTEGER, 3),
    ("tool0", cp.STRING, "tool0"), ("1", cp.STRING, "1"), ("true", cp.STRING, "true"),
    ("[a, b]", cp.STRING_ARRAY, ["a", "b"]), ("[1, 2]", cp.INTEGER_ARRAY, [1, 2]),
])
def test_parse_value(text, kind, expected):
    value = cp.parse_value(text, kind)
    assert value == expected and type(value) is type(expected)


@pytest.mark.parametrize("text, kind", [
    ("3.5", cp.INTEGER), ("true", cp.DOUBLE), ("yes please", cp.BOOL), ("[1, x]", cp.DOUBLE_ARRAY),
    ("1", cp.DOUBLE_ARRAY),
])
def test_parse_value_refuses_what_does_not_fit(text, kind):
    with pytest.raises(ValueError, match="expected a"):
        cp.parse_value(text, kind)
