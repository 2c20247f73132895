"""SIGINT and SIGTERM end armdyn_node and armdyn_sim quietly, also while they are busy at 1 kHz.

Both executables run as real subprocesses in a private namespace: armdyn_sim
publishes the UR5e's joint_states at 1000 Hz and armdyn_node computes on
every one of them.  Once the node's ~/joint_torques are seen here (so a
signal lands while callbacks run), one of them receives the signal, then
the other.  Each must exit with code 0 and write no FATAL line, traceback,
rclpy "Error occurred at" excerpt, or internal-error rejection to stderr.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
FORBIDDEN = ("FATAL", "Traceback", "Error occurred at", "internal_error")


def start(executable: str, namespace: str, *params: str) -> subprocess.Popen:
    return subprocess.Popen(
        [str(BIN / executable), "--ros-args", "--params-file", "config/ur5e.yaml",
         "-r", f"__ns:={namespace}", *params],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def stop(proc: subprocess.Popen, sig: int) -> tuple[int, str]:
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
        pytest.fail(f"{proc.args[0]} did not stop on {signal.Signals(sig).name}:\n{err}")
    return proc.returncode, err


@pytest.mark.parametrize("first, sig", [("node", signal.SIGINT), ("sim", signal.SIGINT),
                                        ("node", signal.SIGTERM)])
def test_stop_under_load_is_quiet(context, first, sig):
    namespace = f"/q{os.getpid()}_{uuid.uuid4().hex[:6]}"
    procs = {"sim": start("armdyn_sim", namespace, "-p", "publish_rate:=1000.0"),
             "node": start("armdyn_node", namespace)}
    try:
        probe = rclpy.create_node("probe", namespace=namespace, context=context)
        seen: list = []
        probe.create_subscription(JointState, f"{namespace}/armdyn/joint_torques", seen.append,
                                  QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(probe)
        deadline = time.monotonic() + 40.0
        while (len(seen) < 200 and time.monotonic() < deadline
               and all(p.poll() is None for p in procs.values())):
            executor.spin_once(timeout_sec=0.05)
        executor.shutdown()
        probe.destroy_node()
        assert len(seen) >= 200, "armdyn_node never got busy on armdyn_sim's joint_states"
    finally:
        order = [first] + [name for name in procs if name != first]
        results = {name: stop(procs[name], sig) for name in order}
    for name, (code, err) in results.items():
        assert code == 0, f"armdyn_{name} exited {code}:\n{err}"
        bad = [line for line in err.splitlines() if any(word in line for word in FORBIDDEN)]
        assert not bad, f"armdyn_{name} on {signal.Signals(sig).name}:\n{err}"
