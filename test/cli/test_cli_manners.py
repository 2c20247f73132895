"""The manners of a Unix tool: --timeout, a closed pipe, partial states refused alike.

* ``--timeout T`` bounds the whole wait of a command (node, service, topic,
  first message share one deadline counted from the start of the command):
  with nothing to talk to, every ROS command gives up after T, with exit 3
  and a message naming T.  Measured here as wall time of the console script
  (interpreter start included) at least 0.9 T and below 1.5 T — the old
  echo waited twice (2 T); the ±10 % figure is in the closing report.
* Output into a closed pipe (``armdyn echo ... | head``) ends with exit 0
  and nothing on stderr.
* A state or pose must name every model joint, in every command (the node's
  rule for joint_states): ``check --positions``, ``call dynamics-terms``,
  ``call simulate`` refuse a partial one, naming the missing joints.
"""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from sensor_msgs.msg import JointState

from armdyn_ros.cli import commands as cli
from node_helpers import joint_state

ARMDYN = os.path.join(os.path.dirname(sys.executable), "armdyn")
CONFIG = Path(__file__).resolve().parents[2] / "config"
TIMEOUT = 4.0


@pytest.mark.parametrize("command", [
    ["echo", "{ns}/silent", "--type", "std_msgs/msg/String"],
    ["echo", "{ns}/absent"],
    ["call", "dynamics-terms", "--node", "{ns}/armdyn", "--positions", "joint1=0,joint2=0"],
    ["push", "--clear", "--node", "{ns}/armdyn"],
    ["param", "list", "{ns}/armdyn"],
])
def test_timeout_is_one_deadline(namespace, command):
    args = [part.format(ns=namespace) for part in command] + ["--timeout", str(TIMEOUT)]
    start = time.monotonic()
    proc = subprocess.run([ARMDYN, *args], capture_output=True, text=True, timeout=60)
    elapsed = time.monotonic() - start
    assert proc.returncode == 3, proc.stderr
    assert f"{TIMEOUT:g} s" in proc.stderr and "Traceback" not in proc.stderr
    print(f"\n[timeout] armdyn {' '.join(command[:2])}: --timeout {TIMEOUT:g} -> {elapsed:.2f} s")
    assert 0.9 * TIMEOUT <= elapsed < 1.5 * TIMEOUT, f"{elapsed:.2f} s for --timeout {TIMEOUT}"


def test_echo_into_a_closed_pipe_ends_quietly(harness, namespace):
    topic = f"{namespace}/states"
    pub = harness.node.create_publisher(JointState, topic, 10)
    harness.node.create_timer(0.02, lambda: pub.publish(joint_state(["a"], [1.0])))
    proc = subprocess.Popen([ARMDYN, "echo", topic, "--timeout", "30"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    lines: list[str] = []

    def head() -> None:   # like `| head -3`: read three lines, then close the pipe
        for _ in range(3):
            lines.append(proc.stdout.readline())
        proc.stdout.close()

    reader = threading.Thread(target=head, daemon=True)
    reader.start()
    try:
        assert harness.spin_until(lambda: proc.poll() is not None, 60.0), "echo did not stop"
    finally:
        if proc.poll() is None:
            proc.kill()
    reader.join(10.0)
    err = proc.stderr.read()
    assert lines[0].startswith("header:")
    assert proc.returncode == 0 and err == "", err


def run_in_process(*args) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(list(map(str, args)))
    return code, out.getvalue(), err.getvalue()


def test_a_partial_state_is_refused_by_every_command(harness):
    node = harness.start("two_link_planar").get_fully_qualified_name()
    code, out, _ = run_in_process("check", CONFIG / "two_link_planar.yaml", "--positions", "joint1=0.1")
    assert code == 1 and "--positions: missing joint(s) joint2" in out
    code, _, err = run_in_process("call", "dynamics-terms", "--node", node, "--positions", "joint1=0.1")
    assert code == 1 and "missing joint(s) joint2" in err
    code, _, err = run_in_process("call", "simulate", "--node", node, "--positions", "joint1=0.1",
                                  "--duration", "0.1", "--no-progress")
    assert code == 1 and "missing joint(s) joint2" in err
    # a complete pose is taken by all three
    full = "joint1=0.1,joint2=-0.2"
    assert run_in_process("check", CONFIG / "two_link_planar.yaml", "--positions", full)[0] == 0
    assert run_in_process("call", "dynamics-terms", "--node", node, "--positions", full)[0] == 0
    assert run_in_process("call", "simulate", "--node", node, "--positions", full,
                          "--duration", "0.1", "--no-progress")[0] == 0
