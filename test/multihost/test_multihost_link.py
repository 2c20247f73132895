"""armdyn across two hosts: host A runs armdyn_sim (the robot), host B armdyn_node and a client.

The hosts are network namespaces joined by a veth pair (mh_hosts), discovery
is Fast DDS's default multicast SPDP over that link (SUBNET), and every
program is the installed executable.  The tests run in file order on one rig
(sim, node, client): the stream, the services, the CLI across the link, an
outage of the link, a simulation cut off by the link, and a restart of the
node.  Measured times are printed (``-s`` shows them) and checked against
the documented bounds: the node reports the input STALE at most
``STALE_AFTER + WATCHDOG_PERIOD`` = 0.6 s after the last joint_states message
(the node's diagnostics module; README interface table; docs/deployment.md),
seen by the client on B within ``DELIVERY_ALLOWANCE`` more; the outputs are
back within 1 s of the link's carrier (``ip link set up`` is followed by the
carrier up to about 1 s later, as the kernel reports it).
"""

from __future__ import annotations

import subprocess
import time

import numpy as np
import pinocchio as pin
import pytest
import yaml

from mh_rig import BIN, CONFIG, NODE, Client, armdyn, start_node, start_sim

RATE = 500.0
STALE_BOUND = 0.6        # s after the last input (documented)
DELIVERY_ALLOWANCE = 0.1   # s for the diagnostic to travel and be handled by the client
RESUME_BOUND = 1.0       # s after the link is back (the requirement)
OUTAGE = 2.0             # s the link is down
STALE, OK = 3, 0

JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
          "wrist_2_joint", "wrist_3_joint"]
POSE = (0.3, -1.0, 1.2, -0.8, 0.5, 0.1)


class Rig:
    def __init__(self, hosts, env, logs):
        self.hosts, self.env, self.logs = hosts, env, logs
        self.sim = start_sim(hosts, env, logs, RATE)
        self.node = start_node(hosts, env, logs)
        self.client = Client(hosts, "b", env, logs)

    def wait_streaming(self, after: float, timeout: float = 60.0) -> dict:
        """Wait until the client on B receives joint_states and ~/joint_torques after ``after``."""
        for topic in ("joint_states", "joint_torques"):
            got = self.client.wait_outputs(after, timeout, topic)
            assert got["count"] > 0, (f"no {topic} on B within {timeout} s\nnode:\n"
                                      f"{self.node.tail()}\nsim:\n{self.sim.tail()}")
        return got

    def close(self) -> None:
        self.client.close()
        self.node.stop()
        self.sim.stop()


@pytest.fixture(scope="module")
def rig(hosts, env, logs):
    r = Rig(hosts, env, logs)
    try:
        start = time.monotonic()
        r.wait_streaming(0.0)
        print(f"\n[multihost] rig streaming on B {time.monotonic() - start:.1f} s after the client")
        yield r
    finally:
        r.close()


def window(rig, seconds: float = 1.5) -> dict:
    """The match report of a window of ``seconds`` that has just ended (the client's clock)."""
    start = time.monotonic()
    # until an output 0.5 s past the window: the outputs of its last inputs have then come too
    rig.client.wait_outputs(start + seconds + 0.5, seconds + 30.0)
    return rig.client.call("match", since=start, until=start + seconds)


def test_stream_crosses_the_link(rig):
    """joint_states from A reach the node on B; each one gives the three outputs, at its rate."""
    got = window(rig)
    print(f"\n[multihost] on B over 1.5 s: joint_states {got['rate_hz']:.1f} Hz, "
          + ", ".join(f"{t} {got[t]['rate_hz']:.1f} Hz ({100 * got[t]['share_of_inputs']:.2f} % "
                      f"of the inputs' stamps)" for t in ("joint_torques", "gravity_torques",
                                                          "base_wrench")))
    assert got["joint_states"] > 0
    for topic in ("joint_torques", "gravity_torques", "base_wrench"):
        # one output per input: the stamps received on B are echoed by every output
        assert got[topic]["share_of_inputs"] >= 0.99, (topic, got)
    # the outputs carry G(q) of the pose they echo (Pinocchio on this URDF, in the client)
    check = rig.client.call("gravity_check")
    assert check["max_abs_gravity"] > 1.0 and check["max_abs_error"] < 1e-9, check


def test_diagnostics_arrive_on_b(rig):
    """/diagnostics of the node on B: the input OK, and the input rate it reports = the sim's rate."""
    start = time.monotonic()
    rates = []
    deadline = start + 15.0
    while len(rates) < 4 and time.monotonic() < deadline:
        rig.client.wait_outputs(time.monotonic() + 0.3, 5.0)
        rates = rig.client.call("diag", after=start)["rates"]
    assert len(rates) >= 4, f"fewer than four /diagnostics reports in 15 s: {rates}"
    # the sim's publishing rate from its stamps over the same reports (delays on the way and the
    # reports' own timing then average out); the node counts what it received per period
    sim_rate = rig.client.call("match", since=rates[0]["t"], until=rates[-1]["t"])["stamp_rate_hz"]
    reported = sum(r["input_rate_hz"] for r in rates[1:]) / (len(rates) - 1)
    print(f"\n[multihost] /diagnostics input_rate_hz (mean of {len(rates) - 1}) {reported:.1f}, "
          f"sim publishing {sim_rate:.1f} Hz (its stamps, received on B)")
    assert abs(reported - sim_rate) <= 0.15 * sim_rate, (reported, sim_rate, rates)
    assert rig.client.call("diag", after=start)["input"][-1]["level"] == OK


def test_services_answer_on_b(rig):
    """~/inverse_dynamics (= G(q) at rest, by Pinocchio) and the ~/simulate action, from B."""
    answer = rig.client.call("inverse_dynamics")
    assert answer.get("success"), answer
    assert answer["max_abs_error_vs_gravity"] < 1e-9, answer
    sim = rig.client.call("simulate", duration=0.05)
    assert sim.get("success"), sim
    assert sim["points"] == 51, sim     # 0.05 s at the config's 1 ms step, both ends


def test_cli_on_a_reaches_the_node_on_b(rig):
    """``armdyn call`` and ``armdyn echo`` on host A against the node on host B."""
    pose = ",".join(f"{j}={q}" for j, q in zip(JOINTS, POSE))
    done = armdyn(rig.hosts, "a", rig.env, "call", "dynamics-terms", "--node", NODE,
                  "--positions", pose, "--format", "yaml", "--timeout", "20")
    assert done.returncode == 0, done.stderr
    terms = yaml.safe_load(done.stdout)
    assert terms["joint_names"] == JOINTS
    # M(q) and G(q) as Pinocchio computes them here from the URDF (the UR5e's joints are in
    # URDF order, one q and v entry each)
    model = pin.buildModelFromUrdf(str(CONFIG / "ur5e.urdf"))
    data = model.createData()
    q = np.array(POSE)
    assert np.allclose(np.array(terms["mass_matrix"]).reshape(6, 6), pin.crba(model, data, q),
                       atol=1e-9)
    assert np.allclose(terms["gravity"], pin.computeGeneralizedGravity(model, data, q), atol=1e-9)
    n = len(JOINTS)
    echo = armdyn(rig.hosts, "a", rig.env, "echo", f"{NODE}/joint_torques", "--count", "2",
                  "--timeout", "20")
    assert echo.returncode == 0, echo.stderr
    docs = [d for d in yaml.safe_load_all(echo.stdout) if d]
    assert len(docs) == 2 and docs[0]["name"] == JOINTS and len(docs[0]["effort"]) == n


def test_link_outage(rig):
    """The link down for 2 s mid-stream: STALE in time, the node serves, outputs resume, CLI times out."""
    client, hosts = rig.client, rig.hosts
    rig.wait_streaming(time.monotonic())
    down = hosts.link(False)
    down_ns = time.time_ns()   # the sim's stamps are its system clock (one machine, one clock)
    try:
        # the CLI on A during the outage: a clear message and exit code 3, not a hang
        cli_start = time.monotonic()
        cli = armdyn(hosts, "a", rig.env, "call", "dynamics-terms", "--node", NODE,
                     "--positions", ",".join(f"{j}=0" for j in JOINTS), "--timeout", "1",
                     timeout=30.0)
        cli_seconds = time.monotonic() - cli_start
        stale = client.wait_event(lambda e: e.get("event") == "input" and e["level"] == STALE
                                  and e["t"] > down, 10.0, "the input reported STALE")
        # every other function of the node keeps working (here, a service on B)
        answer = client.call("inverse_dynamics", timeout=10.0)
        # the rest of the 2 s (longer only if the CLI call above took longer)
        client.wait_until(down + OUTAGE)
        # outputs for inputs stamped after the link went down: none can exist.  Counted by the
        # stamps they carry, not by when the client handled them: on a loaded machine the
        # client's (or the node's) executor may run the diagnostics callback before a backlog
        # of outputs for inputs from before the outage, which then arrive "after" STALE
        quiet = client.call("times", topic="joint_torques", after=stale["t"], before=time.monotonic(),
                            stamp_after=down_ns)
        backlog = client.call("times", topic="joint_torques", after=stale["t"], before=time.monotonic())
    finally:
        commanded = hosts.link(True)
        hosts.wait_running()          # the carrier, as when a cable is plugged in again
        up = time.monotonic()
    last_input = client.call("times", topic="joint_states", after=down - 5.0, before=stale["t"])["last"]
    # outputs and the OK report after the outage (none came during it: ``quiet``); they may come
    # before ``wait_running`` above has seen the carrier, so they are looked for after the STALE
    back = client.wait_outputs(stale["t"], 10.0)
    ok = client.wait_event(lambda e: e.get("event") == "input" and e["level"] == OK
                           and e["t"] > stale["t"], 10.0, "the input reported OK again")
    first = back["first"]
    figures = {"outage_s": up - down, "carrier_after_link_up_s": up - commanded,
               "stale_after_last_input_s": stale["t"] - last_input,
               "stale_after_link_down_s": stale["t"] - down,
               "outputs_back_after_link_up_s": (first - commanded) if first else None,
               "outputs_back_after_carrier_s": max(first - up, 0.0) if first else None,
               "ok_after_carrier_s": max(ok["t"] - up, 0.0), "cli_seconds": cli_seconds}
    print("\n[multihost] outage: " + ", ".join(
        f"{k} {v:.3f}" for k, v in figures.items() if v is not None)
        + f", outputs of pre-outage inputs handled after STALE {backlog['count']}")
    assert cli.returncode == 3, (cli.returncode, cli.stdout, cli.stderr)
    assert "not available after 1 s" in cli.stderr or "no answer within 1 s" in cli.stderr, cli.stderr
    assert "Traceback" not in cli.stderr
    assert "no joint_states for" in stale["message"], stale
    assert figures["stale_after_last_input_s"] <= STALE_BOUND + DELIVERY_ALLOWANCE, figures
    assert answer.get("success"), answer
    assert quiet["count"] == 0, f"outputs during the outage: {quiet}"
    assert back["count"] > 0, f"no outputs within 10 s of the link coming back\n{rig.node.tail()}"
    assert figures["outputs_back_after_carrier_s"] <= RESUME_BOUND, figures
    assert rig.node.proc.poll() is None, "the node exited"
    after = window(rig, 1.0)     # and the stream is whole again
    assert after["joint_torques"]["share_of_inputs"] >= 0.99, after


def test_simulation_in_flight_when_the_link_drops(rig):
    """``armdyn call simulate`` on A, running on B when the link drops: exit 3 after --timeout s.

    The link stays down until the CLI has ended (about 4 s).
    """
    hosts = rig.hosts
    cli = hosts.run("a", [str(BIN / "armdyn"), "call", "simulate", "--node", NODE, "--positions",
                          ",".join(f"{j}=0" for j in JOINTS), "--duration", "300",
                          "--output-rate", "10", "--timeout", "4"], rig.env,
                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    down = None
    try:
        progress = cli.stderr.readline()      # the first progress line: the goal is running
        assert "%" in progress, (progress, cli.stderr.read())
        down = hosts.link(False)
        try:
            _, err = cli.communicate(timeout=30.0)
        except subprocess.TimeoutExpired:
            raise AssertionError("armdyn call simulate still waiting 30 s into the outage") from None
        ended = time.monotonic() - down
    finally:
        if down is not None:
            hosts.link(True)
        hosts.stop(cli)
        hosts.forget(cli)
    print(f"\n[multihost] simulate in flight: exit {cli.returncode} {ended:.2f} s into the outage")
    assert cli.returncode == 3, err
    assert "no feedback or result for 4 s" in err and "Traceback" not in err, err
    hosts.wait_running()
    rig.wait_streaming(time.monotonic(), 10.0)


def test_node_restart(rig):
    """armdyn_node killed and started again on B while the sim keeps publishing: all resumes."""
    rig.node.stop(kill=True)           # a crash: no goodbye to the other participants
    gone, gone_ns = time.monotonic(), time.time_ns()
    rig.node = start_node(rig.hosts, rig.env, rig.logs, tag="_restarted")
    # outputs of inputs stamped after the kill come from the new node (the sim's clock is this
    # machine's); others may still be on their way from the old one
    got = rig.client.wait_outputs(gone, 60.0, stamp_after=gone_ns)
    assert got["count"] > 0, f"no outputs after the restart\n{rig.node.tail()}"
    print(f"\n[multihost] restart: outputs again {got['first'] - gone:.2f} s after the kill")
    after = window(rig, 1.0)
    assert after["joint_torques"]["share_of_inputs"] >= 0.99, after
    done = armdyn(rig.hosts, "a", rig.env, "call", "dynamics-terms", "--node", NODE,
                  "--positions", ",".join(f"{j}=0" for j in JOINTS), "--format", "yaml",
                  "--timeout", "20")
    assert done.returncode == 0, done.stderr
    assert yaml.safe_load(done.stdout)["joint_names"] == JOINTS
