"""Load and faults against the real executable: the short default-run version of
benchmarks/load_faults.py (same functions), asserting counts, never times.

* 5 s of joint_states at 1 kHz (reliable): every message answered (count in = count out),
  node RSS growth after warm-up < 5 MB;
* the same stream (default best-effort QoS) while 10 s simulations and
  10,000-point inverse-dynamics requests run back to back: ≥ 95 % answered;
* 50 concurrent service calls: each answered or refused with "busy", none hangs;
* clients killed mid-call harm nothing; SIGINT/SIGTERM during a simulation
  exit 0 without a traceback; SIGKILL then a restart: outputs resume.

The figures are printed (run with -s); the long runs are
``benchmarks/load_faults.py --seconds 60`` (or ``--soak-minutes 10``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import load_faults  # noqa: E402

SIMULATION = pytest.mark.skipif(
    __import__("importlib").util.find_spec("armdyn_ros.node.simulation_services") is None,
    reason="armdyn_ros.node.simulation_services not there yet")


def test_1khz_stream_every_message_answered(context):
    r = load_faults.stream(context, 1000.0, 5.0)
    print(f"\n[load] stream {r}")
    assert r["answered"] == r["sent"] == 5000
    assert r["rss_growth_kib"] < 5 * 1024


@SIMULATION
def test_1khz_stream_under_simulation_and_inverse_dynamics_load(context):
    r = load_faults.stream_under_load(context, 1000.0, 5.0)
    print(f"\n[load] under load {r}")
    assert r["failed_calls"] == 0, r["failures"]
    assert r["simulations"] + r["inverse_dynamics"] >= 1
    assert r["fraction"] >= 0.95


@SIMULATION
def test_50_concurrent_clients_answered_or_busy(context):
    """Mixed calls; clients with a response depth of 100 (see load_faults.concurrent_clients)."""
    r = load_faults.concurrent_clients(context, 50, client_depth=100)
    print(f"\n[load] clients {r}")
    assert r["hung"] == 0, r["hung_services"]
    assert r["other"] == []
    assert r["answered"] + r["busy"] == 50
    assert r["answered"] >= 34   # all inverse_dynamics and dynamics_terms calls, ≥ 1 simulation


@SIMULATION
def test_50_concurrent_simulation_clients_answered_or_busy(context):
    r = load_faults.concurrent_clients(context, 50, only_simulations=True, client_depth=100)
    print(f"\n[load] simulation clients {r}")
    assert r["hung"] == 0, r["hung_services"]
    assert r["other"] == []
    assert r["answered"] >= 1 and r["answered"] + r["busy"] == 50


@SIMULATION
def test_vanishing_clients_harm_nothing(context):
    r = load_faults.vanishing_clients(context)
    print(f"\n[load] vanish {r}")
    assert r["node_alive"] and r["dynamics_terms_after"] and r["forward_simulate_after"]
    assert r["stream_after"]["answered"] == r["stream_after"]["sent"]


@SIMULATION
def test_sigint_sigterm_during_a_simulation(context):
    for name, r in load_faults.signals(context).items():
        print(f"\n[load] {name} {r}")
        assert r["exit_code"] == 0 and not r["traceback"], (name, r)


def test_sigkill_then_restart(context):
    r = load_faults.kill_restart(context)
    print(f"\n[load] restart {r}")
    assert r["before"] == 1.0 and r["resumed"] and r["after"] == 1.0
    assert r["exit_code_of_restarted"] == 0
