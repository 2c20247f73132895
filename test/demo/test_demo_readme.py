"""The interface tables (docs/interfaces.md) against the running code, so that they cannot drift.

Real nodes in this process (armdyn_node and armdyn_sim on the UR5e URDF, and
each once without a model, which subscribes to ``robot_description``), a probe
node reading the ROS graph: every topic, service and action the nodes offer
must be a row of the table with the same kind and type, and every row
must exist; every declared parameter must be a row with the same type,
default and read-only flag, and every row must be declared.  Also: every
image and file that README.md and docs/*.md link to exists, images under 300 kB.
"""

from __future__ import annotations

import os
import re
import time
import uuid
from pathlib import Path

import numpy as np
import pytest
import rclpy
import yaml
from rcl_interfaces.msg import ParameterType
from rclpy.action import get_action_server_names_and_types_by_node
from rclpy.exceptions import ParameterUninitializedException
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from armdyn_ros.core import RobotModel
from armdyn_ros.node.node import ArmDynNode
from armdyn_ros.sim.sim_node import SimNode

ROOT = Path(__file__).resolve().parents[2]
INTERFACES = (ROOT / "docs" / "interfaces.md").read_text(encoding="utf-8")
URDF = (ROOT / "config" / "ur5e.urdf").read_text(encoding="utf-8")
STANDARD_SERVICES = {"describe_parameters", "get_parameters", "get_parameter_types",
                     "list_parameters", "set_parameters", "set_parameters_atomically",
                     "get_type_description"}
STANDARD_TOPICS = {"/rosout", "/parameter_events"}
TYPE_NAMES = {ParameterType.PARAMETER_BOOL: "bool", ParameterType.PARAMETER_INTEGER: "integer",
              ParameterType.PARAMETER_DOUBLE: "double", ParameterType.PARAMETER_STRING: "string",
              ParameterType.PARAMETER_DOUBLE_ARRAY: "double[]",
              ParameterType.PARAMETER_STRING_ARRAY: "string[]",
              ParameterType.PARAMETER_INTEGER_ARRAY: "integer[]",
              ParameterType.PARAMETER_BOOL_ARRAY: "bool[]"}


def readme_table(key: str) -> list[list[str]]:
    """Rows (cells, backticks of the first cell removed) of the table after ``<!-- interface-table: key -->``."""
    marker = f"<!-- interface-table: {key} -->"
    assert marker in INTERFACES, f"docs/interfaces.md lacks the marker {marker}"
    lines = INTERFACES.split(marker, 1)[1].strip().splitlines()
    rows = []
    for line in lines:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if set(cells[0]) <= set("-: "):
            continue
        rows.append(cells)
    header, body = rows[0], rows[1:]
    assert body, f"table {key} is empty"
    for row in body:
        assert len(row) == len(header), f"{key}: row {row} has {len(row)} cells, not {len(header)}"
        row[0] = row[0].strip("`")
    return body


def unquote(cell: str) -> str:
    return cell.strip().strip("`")


@pytest.fixture(scope="module")
def graph():
    """The nodes under test in fresh namespaces and what the probe sees of them."""
    context = rclpy.Context()
    rclpy.init(context=context)
    tag = f"/r{os.getpid()}_{uuid.uuid4().hex[:6]}"
    model = [Parameter("robot_description", value=URDF)]
    nodes = {
        "node": ArmDynNode(namespace=tag + "a", context=context, parameter_overrides=model + [
            Parameter("contact.surfaces", value=["table"]),
            Parameter("contact.table.point", value=[0.0, 0.0, -1.0]),
            Parameter("contact.table.normal", value=[0.0, 0.0, 1.0])]),
        "node_waiting": ArmDynNode(namespace=tag + "b", context=context),
        "node_estimating": ArmDynNode(namespace=tag + "e", context=context, parameter_overrides=model
                                      + [Parameter("estimation.enabled", value=True)]),
        "sim": SimNode(namespace=tag + "c", context=context, parameter_overrides=model),
        "sim_waiting": SimNode(namespace=tag + "d", context=context),
    }
    probe = rclpy.create_node("readme_probe", namespace=tag, context=context)
    executor = SingleThreadedExecutor(context=context)
    for node in [probe, *nodes.values()]:
        executor.add_node(node)
    expected = {(n.get_name(), n.get_namespace()) for n in nodes.values()}
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
        seen = set(probe.get_node_names_and_namespaces())
        if expected <= seen and get_action_server_names_and_types_by_node(
                probe, "armdyn", tag + "a"):
            break
    for _ in range(20):       # let every endpoint of the known nodes be discovered
        executor.spin_once(timeout_sec=0.05)
    try:
        yield probe, nodes
    finally:
        for node in nodes.values():
            node.destroy_node()
        probe.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=context)


def endpoints(probe, name: str, namespace: str, main: str) -> set[tuple[str, str, str]]:
    """(table name, kind, type) of everything node ``namespace/name`` offers, standard ones left out."""
    def readme_name(full: str) -> str:
        if full.startswith(f"{namespace}/{main}/"):
            return "~/" + full[len(f"{namespace}/{main}/"):]
        if full.startswith(namespace + "/"):
            return full[len(namespace) + 1:]
        return full

    out = set()
    for kind, items in (("publication", probe.get_publisher_names_and_types_by_node(name, namespace)),
                        ("subscription", probe.get_subscriber_names_and_types_by_node(name, namespace)),
                        ("service", probe.get_service_names_and_types_by_node(name, namespace)),
                        ("action", get_action_server_names_and_types_by_node(probe, name, namespace))):
        for full, types in items:
            if full in STANDARD_TOPICS or "/_action/" in full:
                continue
            if kind == "service" and full.rsplit("/", 1)[-1] in STANDARD_SERVICES:
                continue
            for kind_type in types:
                out.add((readme_name(full), kind, kind_type))
    return out


def table_endpoints(key: str, condition: str = "robot_description") -> tuple[set, set]:
    """(always, conditional) endpoints of a docs/interfaces.md table; a kind 'subscription (only
    while ...)' naming ``condition`` is conditional (one naming another condition is in neither)."""
    always, conditional = set(), set()
    for name, kind, kind_type, *_ in readme_table(key):
        entry = (name, kind.split(" (")[0], unquote(kind_type))
        if "(only" not in kind:
            always.add(entry)
        elif condition in kind:
            conditional.add(entry)
    return always, conditional


def test_node_topics_services_action_match_the_readme(graph):
    probe, nodes = graph
    node, waiting = nodes["node"], nodes["node_waiting"]
    offered = endpoints(probe, "armdyn", node.get_namespace(), "armdyn")
    offered_waiting = endpoints(probe, "armdyn", waiting.get_namespace(), "armdyn")
    always, conditional = table_endpoints("armdyn_node")
    assert offered == always, (f"in the code, not in docs/interfaces.md: {sorted(offered - always)}; "
                               f"in docs/interfaces.md, not in the code: {sorted(always - offered)}")
    extra = offered_waiting - always   # (the services and the action are there without a model too)
    assert extra == conditional, f"without a model the node also has {sorted(extra)}"
    # the estimation outputs exist only while estimation.enabled
    estimating = endpoints(probe, "armdyn", nodes["node_estimating"].get_namespace(), "armdyn")
    _, estimation = table_endpoints("armdyn_node", "estimation.enabled")
    assert len(estimation) == 3
    assert estimating - offered == estimation, sorted(estimating - offered)


def test_sim_topics_match_the_readme(graph):
    probe, nodes = graph
    offered = endpoints(probe, "armdyn_sim", nodes["sim"].get_namespace(), "armdyn_sim")
    waiting = endpoints(probe, "armdyn_sim", nodes["sim_waiting"].get_namespace(), "armdyn_sim")
    always, conditional = table_endpoints("armdyn_sim")
    assert offered == always, (f"in the code, not in docs/interfaces.md: {sorted(offered - always)}; "
                               f"in docs/interfaces.md, not in the code: {sorted(always - offered)}")
    assert waiting - offered == conditional


def expected_default(cell: str, name: str, robot: RobotModel):
    """The default cell as a value; friction defaults come from the URDF <dynamics>."""
    if name.startswith("estimation.") and name.endswith(".threshold"):   # 10 % of the effort limit
        limit = float(robot.effort_limits[robot.joint_names.index(name.split(".")[1])])
        return 0.1 * limit if np.isfinite(limit) else 0.0
    if "URDF" in cell or name.startswith("friction."):
        joint, field = name.split(".")[1:]
        j = robot.joint_names.index(joint)
        if "damping" in cell:
            return float(robot.urdf_damping[j])
        if "friction" in cell:
            return float(robot.urdf_friction[j])
        return float(cell)
    if cell == "unset":
        return "unset"
    return yaml.safe_load(unquote(cell))


def parameter_rows(key: str, joints: list[str], surfaces=()) -> dict[str, list[str]]:
    """Rows by parameter name; ``<joint>`` rows once per joint, ``<surface>`` once per surface."""
    rows = {}
    for row in readme_table(key):
        names = [row[0].replace("<joint>", j) for j in joints] if "<joint>" in row[0] else [row[0]]
        if "<surface>" in row[0]:
            names = [row[0].replace("<surface>", s) for s in surfaces]
        for name in names:
            assert name not in rows, f"{name} twice in docs/interfaces.md"
            rows[name] = row
    return rows


def check_parameters(node, rows: dict[str, list[str]], skip_default=()) -> None:
    declared = set(node.list_parameters([], 0).names)
    assert declared == set(rows), (f"declared, not in docs/interfaces.md: {sorted(declared - set(rows))}; "
                                   f"in docs/interfaces.md, not declared: {sorted(set(rows) - declared)}")
    robot = node.params.robot
    for name, (_, type_cell, default_cell, _, runtime, _) in rows.items():
        desc = node.describe_parameter(name)
        readme_type = unquote(type_cell)
        if desc.dynamic_typing:      # an empty-list default cannot carry an array type in rclpy
            assert readme_type.endswith("[]"), name
        else:
            assert TYPE_NAMES[desc.type] == readme_type, f"{name}: {TYPE_NAMES[desc.type]}"
        assert desc.read_only == (runtime == "read-only"), f"{name}: read_only {desc.read_only}"
        assert desc.description or name in ("use_sim_time", "start_type_description_service"), name
        if name in skip_default:
            continue
        expected = expected_default(default_cell, name, robot)
        try:
            value = node.get_parameter(name).value
        except ParameterUninitializedException:
            value = "unset"
        if isinstance(expected, list):
            assert list(value) == expected, f"{name}: {value!r}"
        else:
            assert value == expected, f"{name}: default {value!r}, docs/interfaces.md {default_cell}"


def test_node_parameters_match_the_readme(graph):
    _, nodes = graph
    node = nodes["node"]
    rows = parameter_rows("armdyn_node parameters", node.params.robot.joint_names, ["table"])
    rows.update(parameter_rows("armdyn_node estimation parameters", node.params.robot.joint_names))
    check_parameters(node, rows, skip_default={"robot_description", "contact.surfaces",
                                               "contact.table.point", "contact.table.normal"})


def test_sim_parameters_match_the_readme(graph):
    _, nodes = graph
    sim = nodes["sim"]
    joints = sim.params.robot.joint_names
    rows = parameter_rows("armdyn_node parameters", joints)
    rows.update(parameter_rows("armdyn_sim parameters", joints))
    check_parameters(sim, rows, skip_default={"robot_description"})


def test_readme_links_and_images_exist():
    documents = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    found = set()
    for document in documents:
        text = document.read_text(encoding="utf-8")
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text):
            if "://" in target:
                continue
            path = (document.parent / target).resolve()
            assert path.is_file(), f"{document.name} links to {target}, which does not exist"
            if path.suffix == ".png":
                assert path.stat().st_size < 300_000, f"{target}: {path.stat().st_size} bytes"
            found.add(path.relative_to(ROOT).as_posix())
    assert {"docs/images/friction.png", "docs/images/demo_joint_torques.png",
            "docs/interfaces.md", "docs/setup.md"} <= found
