"""Two network hosts on one machine: two network namespaces joined by a veth pair.

``TwoHosts`` makes host A (namespace ``<PREFIX><pid>_<tag>a``, address
``10.231.0.1/30`` on veth ``mh<pid><tag>a``) and host B (``...b``,
``10.231.0.2/30``), each with ``lo`` up, and runs programs in them with
``ip netns exec``.  The addresses exist only inside these namespaces, so
parallel runs (other pids) reuse them without clashing.  No multicast route is
needed: Fast DDS picks the interface for its SPDP multicast itself (checked:
a talker on A reaches a listener on B with the default settings).

The namespaces share the file system, so also ``/dev/shm``, and Fast DDS
numbers the participants of each host from 0 and names its shared-memory
ports by that number: the first participant on A and the first on B would
share segments, a coupling two machines do not have.  ``ros_env`` gives
every program ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``, so all traffic is UDP:
over the veth between the hosts, over ``lo`` within one (docs/deployment.md:
the same holds for containers that share ``/dev/shm`` but not the network).

A participant created before its interface is RUNNING leaves it out for
good (``wait_running``), which ``create()`` waits for.

Cleanup, whatever ends the run:

* ``close()`` (fixture finalizer, also after a failure or Ctrl-C): stops the
  programs, deletes both namespaces (which deletes the veth pair);
* a **guard** process started with the hosts (own session, so a Ctrl-C or a
  process-group kill of pytest does not reach it) blocks reading a pipe whose
  only writer is this process: when this process ends in any way (SIGKILL
  included) the pipe closes and the guard kills every process left in the
  namespaces and deletes them;
* ``sweep_stale()`` deletes namespaces of this prefix whose pid is dead (a
  guard killed too, e.g. by ``kill -9`` of every process).

Link loss is made by taking A's end down (``link(False)``): B then sees no
carrier, as after a pulled cable; ``tc netem`` is not available here.

Each end has a permanent (static) neighbour entry for the other
(``static_neighbours``), as on a point-to-point link with static ARP.  Without
it the first packets after the link comes back wait for ARP: taking A's end
down flushes A's neighbour table (permanent entries too), the first packet
after ``link set up`` sends an ARP request which is lost when the carrier is
not up yet, and the kernel retries only ``retrans_time_ms`` (1000 ms) later —
measured here under load: UDP from A back at B 1.135 s after ``link set up``
in one of 8 outages (0.04-0.10 s in the others), none over 0.11 s in 24
outages with the entries.  ``link(True)`` therefore puts A's entry back
before taking the link up, so a test of the link measures armdyn and DDS, not
ARP (docs/deployment.md: the same ~1 s on a real link).
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

PREFIX = "armdyn_mh"
ADDRESSES = {"a": "10.231.0.1", "b": "10.231.0.2"}
PREFIX_LEN = 30

_GUARD = r"""
import subprocess, sys
sys.stdin.buffer.read()          # EOF: the owner has ended, however it ended
for ns in sys.argv[1:]:
    pids = subprocess.run(["ip", "netns", "pids", ns], capture_output=True, text=True).stdout.split()
    for pid in pids:
        subprocess.run(["kill", "-9", pid], capture_output=True)
    subprocess.run(["ip", "netns", "delete", ns], capture_output=True)
"""


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    result = subprocess.run(["ip", *args], capture_output=True, text=True)
    if check and result.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {result.stderr.strip() or result.returncode}")
    return result


def unavailable_reason() -> str | None:
    """Why two hosts cannot be made here (None when they can, as far as can be told)."""
    if shutil.which("ip") is None:
        return "`ip` (iproute2) not found: cannot create network namespaces"
    if os.geteuid() != 0:
        return "not root: creating network namespaces and veth pairs needs root (CI runs as root)"
    return None


def namespaces() -> list[str]:
    """Names in ``ip netns list``."""
    out = _ip("netns", "list", check=False).stdout
    return [line.split()[0] for line in out.splitlines() if line.strip()]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def sweep_stale() -> list[str]:
    """Delete namespaces of this prefix left by dead runs; returns their names."""
    removed = []
    for name in namespaces():
        match = re.fullmatch(rf"{PREFIX}(\d+)_\w+", name)
        if match and not _alive(int(match.group(1))):
            for pid in _ip("netns", "pids", name, check=False).stdout.split():
                subprocess.run(["kill", "-9", pid], capture_output=True)
            _ip("netns", "delete", name, check=False)
            removed.append(name)
    return removed


class TwoHosts:
    """Hosts ``"a"`` and ``"b"``; ``create()`` then ``run()``/``link()``, ``close()`` at the end."""

    def __init__(self, tag: str = "0"):
        pid = os.getpid()
        self.ns = {h: f"{PREFIX}{pid}_{tag}{h}" for h in "ab"}
        self.veth = {h: f"mh{pid}{tag}{h}"[-15:] for h in "ab"}   # IFNAMSIZ: 15 characters
        self.procs: list[subprocess.Popen] = []
        self._guard: subprocess.Popen | None = None
        self.created = False

    # ---------------------------------------------------------- lifetime
    def create(self) -> "TwoHosts":
        sweep_stale()
        a, b = self.ns["a"], self.ns["b"]
        self._guard = subprocess.Popen([sys.executable, "-c", _GUARD, a, b], stdin=subprocess.PIPE,
                                       start_new_session=True)
        self.created = True
        _ip("netns", "add", a)
        _ip("netns", "add", b)
        _ip("link", "add", self.veth["a"], "netns", a, "type", "veth",
            "peer", "name", self.veth["b"], "netns", b)
        for h in "ab":
            ns, dev = self.ns[h], self.veth[h]
            _ip("-n", ns, "link", "set", "lo", "up")
            _ip("-n", ns, "addr", "add", f"{ADDRESSES[h]}/{PREFIX_LEN}", "dev", dev)
            _ip("-n", ns, "link", "set", dev, "up")
        self.static_neighbours()
        self.wait_running()
        return self

    def mac(self, host: str) -> str:
        """The MAC address of ``host``'s veth end."""
        out = _ip("-n", self.ns[host], "-o", "link", "show", self.veth[host]).stdout
        match = re.search(r"link/ether ([0-9a-f:]{17})", out)
        if match is None:
            raise RuntimeError(f"no MAC address of {self.veth[host]}: {out.strip()}")
        return match.group(1)

    def static_neighbours(self, hosts: str = "ab") -> None:
        """Permanent neighbour entries: on each of ``hosts``, the other end's address -> its MAC.

        Taking an interface down deletes its entries (permanent ones too); a lost carrier on the
        other end keeps them.
        """
        for h in hosts:
            peer = "b" if h == "a" else "a"
            _ip("-n", self.ns[h], "neigh", "replace", ADDRESSES[peer], "lladdr", self.mac(peer),
                "dev", self.veth[h], "nud", "permanent")

    def wait_running(self, timeout: float = 10.0) -> None:
        """Wait until both veth ends are RUNNING (carrier up), which the kernel reports up to
        about 1 s after ``link set up`` (linkwatch).

        A Fast DDS participant created before that leaves the interface out: it joins the SPDP
        multicast group on ``lo`` only and never discovers the other host (measured; it does
        not pick the interface up later).
        """
        deadline = time.monotonic() + timeout
        while True:
            states = [self._running(h) for h in "ab"]
            if all(states):
                return
            if time.monotonic() >= deadline:
                raise RuntimeError(f"veth pair not running after {timeout} s: {states}")
            time.sleep(0.02)   # polling the kernel's link state; nothing to wait on instead

    def _running(self, host: str) -> bool:
        out = _ip("-n", self.ns[host], "-o", "link", "show", self.veth[host]).stdout
        flags = re.search(r"<([^>]*)>", out)
        return bool(flags) and "LOWER_UP" in flags.group(1).split(",") and "state UP" in out

    def stop(self, proc: subprocess.Popen, timeout: float = 5.0) -> int | None:
        """SIGTERM ``proc`` (its whole session), SIGKILL after ``timeout`` s; its exit code."""
        if proc.poll() is None:
            try:
                os.killpg(proc.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
            try:
                proc.wait(timeout)
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                proc.wait(5.0)
        for stream in (proc.stdin, proc.stdout, proc.stderr):
            if stream is not None:
                stream.close()
        return proc.returncode

    def close(self) -> None:
        """Stop every program, delete both namespaces (and so the veth pair)."""
        for proc in reversed(self.procs):
            self.stop(proc, timeout=3.0)
        self.procs.clear()
        if self.created:
            for ns in self.ns.values():
                for pid in _ip("netns", "pids", ns, check=False).stdout.split():
                    subprocess.run(["kill", "-9", pid], capture_output=True)
                _ip("netns", "delete", ns, check=False)
            self.created = False
        if self._guard is not None:
            self._guard.stdin.close()      # the guard finds nothing left to do
            self._guard.wait(10.0)
            self._guard = None

    def __enter__(self) -> "TwoHosts":
        return self.create()

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------- use
    def run(self, host: str, argv: list[str], env: dict[str, str], **popen) -> subprocess.Popen:
        """Start ``argv`` on ``host`` in its own session (stdout/stderr as ``popen`` says)."""
        proc = subprocess.Popen(["ip", "netns", "exec", self.ns[host], *argv], env=env,
                                start_new_session=True, **popen)
        self.procs.append(proc)
        return proc

    def forget(self, proc: subprocess.Popen) -> None:
        if proc in self.procs:
            self.procs.remove(proc)

    def link(self, up: bool) -> float:
        """Take A's end of the link up or down; returns time.monotonic() right after the command
        (the carrier follows within about 1 s: ``wait_running``).

        Before taking it up, A's static neighbour entry (deleted with the link down) is put
        back: see the module doc (ARP)."""
        if up:
            self.static_neighbours("a")
        _ip("-n", self.ns["a"], "link", "set", self.veth["a"], "up" if up else "down")
        return time.monotonic()

    def counters(self, host: str) -> dict[str, int]:
        """``rx_bytes``, ``tx_bytes``, ``rx_packets``, ``tx_packets`` of ``host``'s veth end."""
        keys = ("rx_bytes", "tx_bytes", "rx_packets", "tx_packets")
        base = Path("/sys/class/net") / self.veth[host] / "statistics"
        out = subprocess.run(["ip", "netns", "exec", self.ns[host], "cat",
                              *(str(base / k) for k in keys)],
                             capture_output=True, text=True, check=True).stdout.split()
        return dict(zip(keys, map(int, out)))

    def leftovers(self) -> list[str]:
        """Namespaces and links of these hosts still present (in the root namespace's view)."""
        left = [n for n in namespaces() if n in self.ns.values()]
        links = _ip("-o", "link", "show", check=False).stdout
        left += [v for v in self.veth.values() if re.search(rf"\b{v}[@:]", links)]
        return left


def ros_env(domain_id: int, **extra: str) -> dict[str, str]:
    """The environment of a ROS program on a host: discovery beyond localhost, this run's domain.

    scripts/test.sh exports ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST for the rest of the suite;
    across the veth that would find nothing, so it is SUBNET here (the Jazzy default).  UDP
    only: see the module doc (shared /dev/shm).
    """
    env = dict(os.environ)
    for key in ("ROS_LOCALHOST_ONLY", "ROS_STATIC_PEERS", "ROS_DISCOVERY_SERVER"):
        env.pop(key, None)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET", ROS_DOMAIN_ID=str(domain_id),
               FASTDDS_BUILTIN_TRANSPORTS="UDPv4", PYTHONUNBUFFERED="1")
    env.update(extra)
    return env


def run_domain_id() -> int:
    """A ROS_DOMAIN_ID for this run (101-200, from the pid): test.sh picks 1-100."""
    return 101 + os.getpid() % 100
