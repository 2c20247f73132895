"""Helpers of the reliability tests: the message-leak check, the node executables in a
subprocess, a test peer spun in a background thread, RSS and deadline waits.

Nothing here mocks the system: the executables are the installed console scripts
(``armdyn_node``, ``armdyn_sim``) over the real RMW, started in a unique namespace
with this run's ROS_DOMAIN_ID.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import uuid
from pathlib import Path

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "config"
BIN = Path(sys.executable).parent
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
BEST_EFFORT = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
UR5E = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
        "wrist_2_joint", "wrist_3_joint"]
PLANAR = ["joint1", "joint2"]

#: what an error message must never contain: file-system paths and Python tracebacks
LEAKS = ("/", "Traceback", 'File "')
#: '/' is allowed in these unit and interface spellings only (not a path)
_UNIT = re.compile(r"(N m s/rad|N s/m|rad/s|m/s|kg m\^2)")


def leaks(text: str, echoed=()) -> list[str]:
    """The forbidden fragments found in ``text`` (after removing unit spellings).

    ``echoed``: the request's own strings (joint names, frame ids) that a
    message may quote back, e.g. "ignored joints not in the model: /"; they
    are removed first, longest first.
    """
    cleaned = _UNIT.sub("", text)
    for quoted in sorted((s for s in echoed if s), key=len, reverse=True):
        cleaned = cleaned.replace(quoted, "")
    return [marker for marker in LEAKS if marker in cleaned]


def assert_no_leak(text: str, seen: list | None = None, echoed=()) -> None:
    """Fail if ``text`` carries a path or a traceback (``echoed``: see ``leaks``); record it in ``seen``."""
    found = leaks(text, echoed)
    assert not found, f"message leaks {found}: {text!r}"
    if seen is not None:
        seen.append(text)


def unique_namespace(prefix: str = "r") -> str:
    return f"/{prefix}{os.getpid()}_{uuid.uuid4().hex[:6]}"


def wait(condition, timeout: float, step: float = 0.005) -> bool:
    """Poll ``condition`` until it holds or ``timeout`` s pass (no bare sleeps elsewhere)."""
    waiter = threading.Event()
    for _ in range(int(timeout / step) + 1):
        if condition():
            return True
        waiter.wait(step)
    return bool(condition())


def rss_kib(pid: int | None = None) -> int:
    """Resident set size of ``pid`` (default this process) in KiB, from /proc."""
    path = f"/proc/{pid or 'self'}/status"
    with open(path) as handle:
        for line in handle:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise RuntimeError("no VmRSS")


class NodeProcess:
    """An installed executable (``armdyn_node`` by default) in a unique namespace."""

    def __init__(self, *ros_args: str, executable: str = "armdyn_node", robot: str | None = "ur5e",
                 namespace: str | None = None, capture: bool = True):
        self.namespace = namespace or unique_namespace()
        path = BIN / executable
        assert path.exists(), f"{path} missing: run pip install -e . in the venv"
        args = [str(path), "--ros-args"]
        if robot:
            args += ["--params-file", str(CONFIG / f"{robot}.yaml")]
        args += ["-r", f"__ns:={self.namespace}", *ros_args]
        self.proc = subprocess.Popen(
            args, cwd=ROOT, stdout=subprocess.PIPE if capture else subprocess.DEVNULL,
            stderr=subprocess.PIPE if capture else subprocess.DEVNULL, text=True,
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        self.stderr = ""

    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, sig=signal.SIGINT, timeout: float = 15.0) -> tuple[int, str]:
        """Send ``sig`` and wait; (exit code, stderr). A node that does not stop is killed."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            _, err = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            _, err = self.proc.communicate()
            err = (err or "") + f"\n[test] did not stop on {sig!r}; killed"
            self.stderr = err
            return -999, err
        self.stderr = err or ""
        return self.proc.returncode, self.stderr

    def wait_exit(self, timeout: float = 30.0) -> tuple[int, str]:
        try:
            _, err = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            return self.stop(signal.SIGKILL)
        self.stderr = err or ""
        return self.proc.returncode, self.stderr


class Peer:
    """A test node spun by an EventsExecutor in a background thread (keeps up with 1 kHz)."""

    def __init__(self, context, name: str = "peer"):
        from rclpy.experimental import EventsExecutor
        self.node = rclpy.create_node(f"{name}_{uuid.uuid4().hex[:6]}", context=context)
        self.executor = EventsExecutor(context=context)
        self.executor.add_node(self.node)
        self._run = threading.Event()
        self._run.set()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while self._run.is_set():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # context shut down under us at the end of a test
                if not self._run.is_set():
                    return
                raise

    def close(self) -> None:
        self._run.clear()
        self._thread.join(timeout=2.0)
        self.node.destroy_node()
