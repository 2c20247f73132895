"""Fixtures of the multihost tests: two hosts (network namespaces + veth) per test module.

Where namespaces cannot be made (not root, no ``ip``, or the kernel refuses)
the tests are skipped with the reason, which ``-rs`` (setup.cfg addopts)
prints in the summary.  The hosts are removed by the fixture's finalizer
(after a failure too), on Ctrl-C (KeyboardInterrupt unwinds through it), on
SIGTERM (turned into KeyboardInterrupt while hosts exist), at interpreter
exit (atexit) and, when this process is killed outright, by the hosts' guard
process (mh_hosts module doc).
"""

from __future__ import annotations

import atexit
import signal
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from mh_hosts import TwoHosts, ros_env, run_domain_id, unavailable_reason  # noqa: E402

_LIVE: list[TwoHosts] = []


def _close_all() -> None:
    for hosts in list(_LIVE):
        hosts.close()
        _LIVE.remove(hosts)


atexit.register(_close_all)


def _on_sigterm(signum, frame):
    raise KeyboardInterrupt("SIGTERM")


def make_hosts(tag: str):
    """A context manager: created ``TwoHosts``, or ``pytest.skip`` with the reason they cannot be."""
    reason = unavailable_reason()
    if reason:
        pytest.skip(f"multihost: {reason}")
    hosts = TwoHosts(tag)
    _LIVE.append(hosts)
    try:
        hosts.create()
    except (RuntimeError, OSError) as exc:
        hosts.close()
        _LIVE.remove(hosts)
        pytest.skip(f"multihost: cannot create network namespaces here: {exc}")
    return hosts


@pytest.fixture(scope="module")
def hosts(request):
    """Hosts A and B for one test module (namespaces named after the pid and the module)."""
    tag = "".join(c for c in request.module.__name__.rsplit("_", 1)[-1] if c.isalnum())[:3] or "m"
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        h = make_hosts(tag)
        try:
            yield h
        finally:
            h.close()
            if h in _LIVE:
                _LIVE.remove(h)
    finally:
        signal.signal(signal.SIGTERM, previous)


@pytest.fixture(scope="module")
def env():
    """The environment of every program on the hosts (SUBNET discovery, this run's domain)."""
    return ros_env(run_domain_id())


@pytest.fixture(scope="module")
def logs(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("multihost")
