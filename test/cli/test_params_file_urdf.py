"""One params-file rule for ``urdf_path`` everywhere: the node, the sim, ``armdyn check``,
the demo plots and ``armdyn bag analyze``.

A YAML with a relative ``urdf_path`` (``arm.urdf``) is used from another working
directory, as a user runs ``--params-file robots/arm.yaml``.  The node's rule is
the working directory, then the ``--params-file`` folders, then the package
config: with an ``arm.urdf`` in the working directory too, every reader loads
that one; without it, every reader loads the YAML folder's.  The two URDFs
differ in their joint names, which each reader reports (the executables
through their real ROS interfaces: the node's ``~/dynamics_terms`` and the
sim's ``joint_states``).
"""

from __future__ import annotations

import os
import time
import uuid
from pathlib import Path

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from armdyn_interfaces.srv import DynamicsTerms
from sensor_msgs.msg import JointState

from armdyn_ros.cli import model_check
from armdyn_ros.demo import plots
from armdyn_ros.recordings.model import load_dynamics
from armdyn_ros.ros.config import read_params_file
from node_helpers import start_executable, stop_executable

ROOT = Path(__file__).resolve().parents[2]
YAML = ("/**:\n  ros__parameters:\n    urdf_path: arm.urdf\n    base_frame: base_link\n"
        "    tip_frame: tool\n")


def arm_urdf(prefix: str) -> str:
    """config/two_link_planar.urdf with its joints renamed ``<prefix>_joint1`` / ``_joint2``."""
    text = (ROOT / "config" / "two_link_planar.urdf").read_text()
    for name in ("joint1", "joint2"):
        text = text.replace(f'"{name}"', f'"{prefix}_{name}"')
    return text


@pytest.fixture
def layout(tmp_path, monkeypatch):
    """tmp/robots/{arm.yaml, arm.urdf (yaml_*)}, tmp/work (the working directory)."""
    robots, work = tmp_path / "robots", tmp_path / "work"
    robots.mkdir()
    work.mkdir()
    (robots / "arm.yaml").write_text(YAML)
    (robots / "arm.urdf").write_text(arm_urdf("yaml"))
    monkeypatch.chdir(work)
    return robots / "arm.yaml", work


def names_of(xml: str) -> list[str]:
    from armdyn_ros.core import RobotModel
    return list(RobotModel(xml).joint_names)


def executables_joint_names(yaml: Path, cwd: Path) -> tuple[list[str], list[str]]:
    """(the node's model joints via ~/dynamics_terms, the sim's joint_states names)."""
    namespace = f"/pf{os.getpid()}_{uuid.uuid4().hex[:6]}"
    relative = os.path.relpath(yaml, cwd)
    procs = [start_executable(name, relative, namespace, cwd=cwd)
             for name in ("armdyn_node", "armdyn_sim")]
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("params_file_probe", context=context)
    try:
        states: list[JointState] = []
        node.create_subscription(JointState, f"{namespace}/joint_states", states.append, 10)
        client = node.create_client(DynamicsTerms, f"{namespace}/armdyn/dynamics_terms")
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        answer, future = None, None
        deadline = time.monotonic() + 60.0
        while (answer is None or not states) and time.monotonic() < deadline:
            assert all(p.poll() is None for p in procs), [stop_executable(p)[-2000:] for p in procs]
            if future is None and client.service_is_ready():
                request = DynamicsTerms.Request()
                request.state = states[-1] if states else JointState()
                if states:
                    future = client.call_async(request)
            if future is not None and future.done():
                answer = future.result()
            executor.spin_once(timeout_sec=0.05)
        assert answer is not None and states, "no answer from the node or no joint_states"
        executor.shutdown()
        return list(answer.joint_names) if answer.success else [answer.message], \
            list(states[-1].name)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        for p in procs:
            stop_executable(p)


@pytest.mark.parametrize("decoy", [False, True], ids=["yaml folder", "working directory first"])
def test_every_reader_loads_the_same_urdf(layout, decoy):
    yaml, work = layout
    if decoy:
        (work / "arm.urdf").write_text(arm_urdf("cwd"))
    expected = ["cwd_joint1", "cwd_joint2"] if decoy else ["yaml_joint1", "yaml_joint2"]
    resolved = read_params_file(str(yaml)).urdf_path()
    assert Path(resolved) == (work if decoy else yaml.parent) / "arm.urdf"
    checked = model_check.load_input(str(yaml))
    assert checked.urdf_source == resolved and names_of(checked.urdf_xml) == expected
    assert list(plots.load_bundled("arm", yaml.parent).robot.joint_names) == expected
    assert load_dynamics(params_file=str(yaml)).joint_names == expected
    node_names, sim_names = executables_joint_names(yaml, work)
    assert node_names == expected and sim_names == expected


def test_a_missing_urdf_is_named_by_every_reader(layout):
    yaml, _ = layout
    (yaml.parent / "arm.urdf").unlink()
    with pytest.raises(ValueError, match="urdf_path: 'arm.urdf' not found"):
        read_params_file(str(yaml)).urdf_path()
    with pytest.raises(model_check.UnreadableInput, match="urdf_path: 'arm.urdf' not found"):
        model_check.load_input(str(yaml))
    with pytest.raises(ValueError, match="urdf_path: 'arm.urdf' not found"):
        load_dynamics(params_file=str(yaml))
