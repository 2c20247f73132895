"""The programs of the multihost tests on ``TwoHosts``: armdyn_sim, armdyn_node, the test client, the CLI.

Only the installed executables (``armdyn_sim``, ``armdyn_node``, ``armdyn``
next to this Python) and the public topics/services are used.  ``Client``
drives ``mh_client.py`` (its module doc has the protocol); every wait is for
a condition with a deadline.
"""

from __future__ import annotations

import itertools
import json
import queue
import subprocess
import sys
import threading
import time
from pathlib import Path

from mh_hosts import TwoHosts

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
CONFIG = ROOT / "config"
CLIENT = Path(__file__).resolve().parent / "mh_client.py"

ROBOT = "ur5e"
#: a pose away from the rest position, so the simulated arm swings and the torques vary
INITIAL_POSITIONS = "[0.3, -1.0, 1.2, -0.8, 0.5, 0.1]"
NODE = "/armdyn"


class Program:
    """A program on a host with its stderr (and stdout unless piped) in a log file."""

    def __init__(self, hosts: TwoHosts, host: str, argv: list[str], env: dict, log: Path,
                 stdio: bool = False):
        self.log_path = log
        self.log = open(log, "w", encoding="utf-8")
        pipes = dict(stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1) if stdio \
            else dict(stdin=subprocess.DEVNULL, stdout=self.log)
        self.proc = hosts.run(host, argv, env, stderr=self.log, **pipes)
        self.hosts = hosts

    def stop(self, kill: bool = False) -> int | None:
        if kill and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(5.0)
        code = self.hosts.stop(self.proc)
        self.hosts.forget(self.proc)
        self.log.close()
        return code

    def tail(self, lines: int = 20) -> str:
        self.log.flush()
        text = self.log_path.read_text(encoding="utf-8", errors="replace").splitlines()
        return "\n".join(text[-lines:])


def start_sim(hosts: TwoHosts, env: dict, logs: Path, rate: float = 500.0, robot: str = ROBOT,
              name: str = "armdyn_sim", host: str = "a", namespace: str = "") -> Program:
    """armdyn_sim at ``rate`` Hz (the UR5e from ``INITIAL_POSITIONS``) in ROS ``namespace``."""
    argv = [str(BIN / "armdyn_sim"), "--ros-args", "-r", f"__node:={name}",
            "--params-file", str(CONFIG / f"{robot}.yaml"), "-p", f"publish_rate:={rate}"]
    if namespace:
        argv += ["-r", f"__ns:={namespace}"]
    if robot == ROBOT:
        argv += ["-p", f"initial_positions:={INITIAL_POSITIONS}"]
    tag = namespace.strip("/").replace("/", "_")
    return Program(hosts, host, argv, env, logs / f"{name}{'_' + tag if tag else ''}.log")


def start_node(hosts: TwoHosts, env: dict, logs: Path, robot: str = ROBOT, host: str = "b",
               tag: str = "", namespace: str = "") -> Program:
    """armdyn_node (default name ``armdyn``) with ``config/<robot>.yaml`` in ROS ``namespace``."""
    argv = [str(BIN / "armdyn_node"), "--ros-args", "--params-file", str(CONFIG / f"{robot}.yaml")]
    if namespace:
        argv += ["-r", f"__ns:={namespace}"]
    return Program(hosts, host, argv, env, logs / f"armdyn_node{tag}.log")


class Client:
    """``mh_client.py`` on a host: ``call(cmd, **args)`` → its answer; ``events`` → its events."""

    def __init__(self, hosts: TwoHosts, host: str, env: dict, logs: Path, node: str = NODE,
                 robot: str = ROBOT, tag: str = "", argv: list[str] | None = None):
        """``argv``: another program speaking the same protocol (JSON lines, ``ready`` first)."""
        argv = argv or [sys.executable, str(CLIENT), "--node", node,
                        "--urdf", str(CONFIG / f"{robot}.urdf")]
        self.program = Program(hosts, host, argv, env, logs / f"client{tag}.log", stdio=True)
        self._ids = itertools.count(1)
        self._answers: queue.Queue = queue.Queue()
        self.events: list[dict] = []
        self._event_added = threading.Condition()
        threading.Thread(target=self._read, daemon=True).start()
        self.wait_event(lambda e: e.get("event") == "ready", 60.0, "client ready")

    def _read(self) -> None:
        for line in self.program.proc.stdout:
            doc = json.loads(line)
            if "event" in doc:
                with self._event_added:
                    self.events.append(doc)
                    self._event_added.notify_all()
            else:
                self._answers.put(doc)
        with self._event_added:
            self.events.append({"event": "exit"})
            self._event_added.notify_all()

    def call(self, cmd: str, timeout: float = 30.0, **args) -> dict:
        ident = next(self._ids)
        self.program.proc.stdin.write(json.dumps({"cmd": cmd, "id": ident, **args}) + "\n")
        self.program.proc.stdin.flush()
        deadline = time.monotonic() + timeout
        while True:
            try:
                doc = self._answers.get(timeout=max(deadline - time.monotonic(), 0.0))
            except queue.Empty:
                raise AssertionError(f"client: no answer to {cmd} within {timeout} s; log:\n"
                                     f"{self.program.tail()}") from None
            if doc.get("id") == ident:
                return doc

    def wait_event(self, predicate, timeout: float, what: str) -> dict:
        deadline = time.monotonic() + timeout
        with self._event_added:
            while True:
                for event in self.events:
                    if event.get("event") == "exit":
                        raise AssertionError(f"client ended while waiting for {what}; log:\n"
                                             f"{self.program.tail()}")
                    if predicate(event):
                        return event
                left = deadline - time.monotonic()
                if left <= 0:
                    raise AssertionError(f"{what}: not within {timeout} s")
                self._event_added.wait(left)

    def wait_outputs(self, after: float, timeout: float, topic: str = "joint_torques",
                     stamp_after: int = -1) -> dict:
        """Poll until ``topic`` has a message received after ``after`` (and stamped after
        ``stamp_after`` ns); its ``times`` answer."""
        deadline = time.monotonic() + timeout
        while True:
            got = self.call("times", topic=topic, after=after, stamp_after=stamp_after)
            if got["count"] > 0 or time.monotonic() >= deadline:
                return got
            self._event_added.acquire()
            self._event_added.wait(0.05)   # any event wakes earlier; else poll again
            self._event_added.release()

    def wait_until(self, when: float) -> None:
        """Wait until time.monotonic() reaches ``when`` (events keep arriving meanwhile)."""
        with self._event_added:
            while time.monotonic() < when:
                self._event_added.wait(when - time.monotonic())

    def close(self) -> None:
        if self.program.proc.poll() is None:
            try:
                self.program.proc.stdin.write(json.dumps({"cmd": "quit"}) + "\n")
                self.program.proc.stdin.flush()
                self.program.proc.wait(5.0)
            except (OSError, subprocess.TimeoutExpired):
                pass
        self.program.stop()


def armdyn(hosts: TwoHosts, host: str, env: dict, *args: str, timeout: float = 60.0
           ) -> subprocess.CompletedProcess:
    """Run the ``armdyn`` CLI on ``host``; a hang past ``timeout`` s is an AssertionError."""
    proc = hosts.run(host, [str(BIN / "armdyn"), *args], env, stdout=subprocess.PIPE,
                     stderr=subprocess.PIPE, text=True)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        hosts.stop(proc)
        raise AssertionError(f"armdyn {' '.join(args)} on host {host}: still running after "
                             f"{timeout} s (a hang)") from None
    finally:
        hosts.forget(proc)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)

