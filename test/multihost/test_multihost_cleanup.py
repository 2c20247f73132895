"""The hosts leave nothing behind when their owner is killed outright (SIGKILL: no finalizer runs).

Ctrl-C and SIGTERM unwind through the fixtures' finalizers (conftest); a
SIGKILL leaves only the hosts' guard process to clean up (mh_hosts module doc).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mh_hosts import namespaces, unavailable_reason

HERE = Path(__file__).resolve().parent

OWNER = f"""
import sys
sys.path.insert(0, {str(HERE)!r})
from mh_hosts import TwoHosts
hosts = TwoHosts("k").create()
worker = hosts.run("b", ["sleep", "600"], None)
print(hosts.ns["a"], hosts.ns["b"], worker.pid, flush=True)
sys.stdin.read()
"""


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    # a zombie of the owner (our child) is gone for our purpose
    return Path(f"/proc/{pid}/stat").read_text().split()[2] == "Z"


def test_sigkill_of_the_owner_removes_namespaces_and_their_processes():
    reason = unavailable_reason()
    if reason:
        pytest.skip(f"multihost: {reason}")
    owner = subprocess.Popen([sys.executable, "-c", OWNER], stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = owner.stdout.readline().split()
        if len(line) != 3:
            pytest.skip(f"multihost: cannot create network namespaces here: {owner.stderr.read()}")
        ns_a, ns_b, worker = line[0], line[1], int(line[2])
        assert {ns_a, ns_b} <= set(namespaces())
        owner.send_signal(signal.SIGKILL)
        owner.wait(10.0)
        deadline = time.monotonic() + 15.0
        while time.monotonic() < deadline and (
                {ns_a, ns_b} & set(namespaces()) or not _gone(worker)):
            time.sleep(0.05)   # polling the guard's work: namespaces have no event to wait on
        assert not {ns_a, ns_b} & set(namespaces()), namespaces()
        assert _gone(worker), f"process {worker} in the namespace survived"
    finally:
        if owner.poll() is None:
            owner.kill()
        owner.wait(10.0)
        for stream in (owner.stdin, owner.stdout, owner.stderr):
            stream.close()
