"""armdyn across two hosts: host A runs armdyn_sim (the robot), host B armdyn_node and a client.

The hosts are network namespaces joined by a veth pair (mh_hosts), discovery
is Fast DDS's default multicast SPDP over that link (SUBNET), and every
program is the installed executable.  The tests run in file order on one rig
(sim, node, client): the stream, the services, the CLI across the link, an
outage of the link, and a restart of the node.  Measured times (to STALE, to
resume) are printed (``-s`` shows them) and checked against the documented
bounds: the node reports the input STALE at most ``STALE_AFTER +
WATCHDOG_PERIOD`` = 0.6 s after the last joint_states message
(armdyn_ros/diagnostics.py, README interfaces, docs/deployment.md), and the
outputs are back within 1 s of the link.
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
DELIVERY_ALLOWANCE = 0.25  # s for the diagnostic to travel and be handled by the client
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
        self.restarts = 0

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
    rig.client.wait_outputs(start + seconds, seconds + 30.0)   # ends when a message is past the window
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
        assert abs(got[topic]["count"] - got["joint_states"]) <= max(3, 0.01 * got["joint_states"])
    # the outputs carry G(q) of the pose they echo (Pinocchio on this URDF, in the client)
    check = rig.client.call("gravity_check")
    assert check["max_abs_gravity"] > 1.0 and check["max_abs_error"] < 1e-9, check


def test_diagnostics_arrive_on_b(rig):
    """/diagnostics of the node on B: the input OK and its rate = the rate the client measures."""
    start = time.monotonic()
    rates = []
    deadline = start + 10.0
    while len(rates) < 2 and time.monotonic() < deadline:
        rates = rig.client.call("diag", after=start)["rates"]
        rig.client.wait_outputs(time.monotonic() + 0.3, 5.0)
    assert len(rates) >= 2, "fewer than two /diagnostics reports in 10 s"
    measured = rig.client.call("match", since=rates[0]["t"], until=rates[1]["t"])["rate_hz"]
    reported = rates[1]["input_rate_hz"]
    print(f"\n[multihost] /diagnostics input_rate_hz {reported:.1f}, client on B {measured:.1f} Hz")
    assert abs(reported - measured) <= 0.1 * measured + 5.0, (reported, measured)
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
        quiet = client.call("times", topic="joint_torques", after=stale["t"], before=time.monotonic())
    finally:
        up = hosts.link(True)
    last_input = client.call("times", topic="joint_states", after=down - 5.0, before=stale["t"])["last"]
    back = client.wait_outputs(up, 10.0)
    ok = client.wait_event(lambda e: e.get("event") == "input" and e["level"] == OK and e["t"] > up,
                           10.0, "the input reported OK again")
    figures = {"outage_s": up - down, "stale_after_last_input_s": stale["t"] - last_input,
               "stale_after_link_down_s": stale["t"] - down,
               "outputs_back_after_link_up_s": (back["first"] - up) if back["first"] else None,
               "ok_after_link_up_s": ok["t"] - up, "cli_seconds": cli_seconds}
    print("\n[multihost] outage: " + ", ".join(
        f"{k} {v:.3f}" for k, v in figures.items() if v is not None))
    assert cli.returncode == 3, (cli.returncode, cli.stdout, cli.stderr)
    assert "not available after 1 s" in cli.stderr or "no answer within 1 s" in cli.stderr, cli.stderr
    assert "Traceback" not in cli.stderr
    assert "no joint_states for" in stale["message"], stale
    assert figures["stale_after_last_input_s"] <= STALE_BOUND + DELIVERY_ALLOWANCE, figures
    assert answer.get("success"), answer
    assert quiet["count"] == 0, f"outputs during the outage: {quiet}"
    assert back["count"] > 0, f"no outputs within 10 s of the link coming back\n{rig.node.tail()}"
    assert figures["outputs_back_after_link_up_s"] <= RESUME_BOUND, figures
    assert rig.node.proc.poll() is None, "the node exited"
    after = window(rig, 1.0)     # and the stream is whole again
    assert after["joint_torques"]["share_of_inputs"] >= 0.99, after


def test_simulation_in_flight_when_the_link_drops(rig):
    """``armdyn call simulate`` on A, running on B when the link drops: exit 3 after --timeout s."""
    hosts = rig.hosts
    cli = hosts.run("a", [str(BIN / "armdyn"), "call", "simulate", "--node", NODE, "--positions",
                          ",".join(f"{j}=0" for j in JOINTS), "--duration", "300",
                          "--output-rate", "10", "--timeout", "1.5"], rig.env,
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
            up = hosts.link(True)
        hosts.stop(cli)
        hosts.forget(cli)
    print(f"\n[multihost] simulate in flight: exit {cli.returncode} {ended:.2f} s into the outage")
    assert cli.returncode == 3, err
    assert "no feedback or result for 1.5 s" in err and "Traceback" not in err, err
    rig.wait_streaming(up, 10.0)


def test_node_restart(rig):
    """armdyn_node killed and started again on B while the sim keeps publishing: all resumes."""
    rig.node.stop(kill=True)           # a crash: no goodbye to the other participants
    gone = time.monotonic()
    rig.node = start_node(rig.hosts, rig.env, rig.logs, tag="_restarted")
    got = rig.client.wait_outputs(gone, 60.0)
    assert got["count"] > 0, f"no outputs after the restart\n{rig.node.tail()}"
    print(f"\n[multihost] restart: outputs again {got['first'] - gone:.2f} s after the kill")
    after = window(rig, 1.0)
    assert after["joint_torques"]["share_of_inputs"] >= 0.99, after
    done = armdyn(rig.hosts, "a", rig.env, "call", "dynamics-terms", "--node", NODE,
                  "--positions", ",".join(f"{j}=0" for j in JOINTS), "--format", "yaml",
                  "--timeout", "20")
    assert done.returncode == 0, done.stderr
    assert yaml.safe_load(done.stdout)["joint_names"] == JOINTS
