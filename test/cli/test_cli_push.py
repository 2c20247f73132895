"""``armdyn push`` and the documented push recipe: a wrench sent once is never lost.

Against a real armdyn_node (in-process, private namespace, UR5e at rest):
each push and each clear is a new publisher created right before it
publishes (the case that lost 3 of 10 best-effort messages), done 10 times;
every time the node's ``~/joint_torques`` must change by exactly −Jᵀw, J the
6×n Jacobian of the wrench's frame in its own axes computed here with
Pinocchio directly, and return to the unloaded torques after the clear.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from rclpy.qos import ReliabilityPolicy

from armdyn_ros.cli import commands as cli
from node_helpers import joint_state, overrides, reference_dynamics

ROOT = Path(__file__).resolve().parents[2]
RECIPE_DOC = ROOT / "docs" / "conventions.md"   # the external-wrench convention and its recipe
ARMDYN = os.path.join(os.path.dirname(sys.executable), "armdyn")
Q = np.array([0.3, -1.2, 0.9, -1.4, 0.5, 0.2])   # within the UR5e limits, rad


def recipe_block() -> str:
    """The Python push recipe of docs/conventions.md (the block that waits for the match and the ack)."""
    for block in re.findall(r"```python\n(.*?)```", RECIPE_DOC.read_text(), flags=re.S):
        if "external_wrench" in block and "wait_for_all_acked" in block:
            return block
    raise AssertionError(f"the push recipe (a python block with wait_for_all_acked) is not in {RECIPE_DOC}")


def local_jacobian(frame: str) -> np.ndarray:
    """6×n Jacobian of ``frame`` in its own axes (linear rows first), by Pinocchio directly."""
    robot = reference_dynamics("ur5e").robot
    model = robot.model
    data = model.createData()
    fid = model.getFrameId(frame)
    return pin.computeFrameJacobian(model, data, Q, fid, pin.ReferenceFrame.LOCAL)


class Bench:
    """The node under test, its joint_states input and ~/joint_torques output."""

    def __init__(self, harness, **params):
        self.harness = harness
        self.dut = harness.start(params=overrides("ur5e", acceleration__mode="zero", **params))
        self.node_name = self.dut.get_fully_qualified_name()
        self.torques = harness.outputs(self.dut, "joint_torques")["joint_torques"]
        self.pub = harness.joint_states()
        self.names = reference_dynamics("ur5e").robot.joint_names
        self.t = 10.0

    def torques_become(self, expected, tries: int = 100) -> bool:
        """Send joint_states at rest until the output equals ``expected`` (or ``tries`` run out)."""
        for _ in range(tries):
            self.t += 0.01
            out = self.harness.exchange(self.pub, joint_state(self.names, Q, np.zeros(6), self.t),
                                        self.torques)
            if np.allclose(out.effort, expected, rtol=1e-9, atol=1e-9):
                return True
        return False

    def now(self) -> np.ndarray:
        """The torques for one more joint_states message at rest."""
        self.t += 0.01
        out = self.harness.exchange(self.pub, joint_state(self.names, Q, np.zeros(6), self.t),
                                    self.torques)
        return np.array(out.effort)


def push(*args) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(["push", *map(str, args)])
    return code, out.getvalue(), err.getvalue()


def run_recipe(block: str, namespace: str) -> None:
    """Run the docs' recipe as written, its topic moved into the test's namespace."""
    code = block.replace('"/armdyn/external_wrench"', f'"{namespace}/armdyn/external_wrench"')
    assert code != block, "the recipe no longer publishes on /armdyn/external_wrench"
    exec(compile(code, "push recipe", "exec"), {"__name__": "recipe"})


def test_push_and_clear_ten_times_each_reflected_in_joint_torques(harness):
    bench = Bench(harness)
    unloaded = bench.now()
    jac_tool, jac_wrist = local_jacobian("tool0"), local_jacobian("wrist_2_link")
    recipe = recipe_block()
    w_recipe = np.array([-10.0, 0, 0, 0, 0, 0])           # what the recipe sends (tool0 axes)
    w_cli = np.array([3.0, -4.0, 12.0, 0.5, -0.25, 1.0])
    for k in range(10):
        run_recipe(recipe, harness.namespace)
        assert bench.torques_become(unloaded - jac_tool.T @ w_recipe), f"recipe, run {k}: lost"
        code, out, err = push("--clear", "--node", bench.node_name, "--timeout", 10)
        assert code == 0, err
        assert "acknowledged" in out
        assert bench.torques_become(unloaded), f"clear after the recipe, run {k}: lost"
        code, _, err = push("wrist_2_link", *w_cli, "--node", bench.node_name, "--timeout", 10)
        assert code == 0, err
        assert bench.torques_become(unloaded - jac_wrist.T @ w_cli), f"armdyn push, run {k}: lost"
        code, _, err = push("--clear", "--node", bench.node_name)
        assert code == 0, err
        assert bench.torques_become(unloaded), f"armdyn push --clear, run {k}: lost"


def test_push_reaches_a_best_effort_subscription(harness):
    """``qos.external_wrench: best_effort`` (streaming F/T sensors): still one message suffices."""
    bench = Bench(harness, qos__external_wrench="best_effort")
    infos = bench.harness.node.get_subscriptions_info_by_topic(f"{bench.node_name}/external_wrench")
    assert [i.qos_profile.reliability for i in infos] == [ReliabilityPolicy.BEST_EFFORT]
    unloaded = bench.now()
    code, _, err = push("tool0", 0, 0, -20, "--node", bench.node_name)
    assert code == 0, err
    assert bench.torques_become(unloaded - local_jacobian("tool0").T @ [0, 0, -20, 0, 0, 0])


def test_reliable_is_the_default_and_bad_values_are_refused(harness):
    bench = Bench(harness)
    infos = bench.harness.node.get_subscriptions_info_by_topic(f"{bench.node_name}/external_wrench")
    assert [i.qos_profile.reliability for i in infos] == [ReliabilityPolicy.RELIABLE]
    with pytest.raises(ValueError, match="qos.external_wrench: 'sometimes' is not one of"):
        harness.start(params=overrides("ur5e", qos__external_wrench="sometimes"), name="other")


@pytest.mark.parametrize("args, message", [
    (["tool0", "1", "2"], "expected FRAME FX FY FZ"),
    (["tool0", "1", "2", "x"], "FZ: expected a number"),
    (["tool0", "1", "2", "nan"], "FZ: must be finite"),
    (["--clear", "tool0"], "--clear takes no FRAME"),
])
def test_bad_arguments_exit_2(args, message):
    code, _, err = push(*args)
    assert code == 2 and message in err


def test_console_script_exits_3_without_a_subscriber_and_0_with_one(harness, namespace):
    proc = subprocess.run([ARMDYN, "push", "--clear", "--node", f"{namespace}/nobody",
                           "--timeout", "2"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 3
    assert f"no subscription on {namespace}/nobody/external_wrench within 2 s" in proc.stderr
    bench = Bench(harness)
    unloaded = bench.now()
    proc = subprocess.Popen([ARMDYN, "push", "tool0", "0", "5", "0", "--node", bench.node_name],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert harness.spin_until(lambda: proc.poll() is not None, 60.0)
    assert proc.returncode == 0, proc.stderr.read()
    assert bench.torques_become(unloaded - local_jacobian("tool0").T @ [0, 5, 0, 0, 0, 0])
