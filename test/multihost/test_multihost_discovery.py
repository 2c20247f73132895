"""Discovery by unicast between the hosts (docs/deployment.md): static peers, a discovery server.

Each test starts armdyn_sim on A and armdyn_node on B with one discovery
setting on top of ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, which alone
does not reach the other host (measured: no joint_states on B in 11 s), and
checks that joint_states reach the node (its outputs come to a client on B)
and that ``armdyn call`` on A finds the node.  Multicast cannot be blocked on
the test machine, so this shows that these settings join the hosts, not that
they do so on a network that drops multicast.
"""

from __future__ import annotations

import shutil
import subprocess

import pytest

from mh_hosts import ADDRESSES
from mh_rig import BIN, NODE, Client, armdyn, start_node, start_sim

POSE = ",".join(f"{j}=0" for j in ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
                                   "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"))
SERVER_PORT = 11811


def _run(hosts, env_a: dict, env_b: dict, logs, tag: str, echo_env: dict | None = None) -> None:
    sim = start_sim(hosts, env_a, logs, name=f"armdyn_sim_{tag}")
    node = start_node(hosts, env_b, logs, tag=f"_{tag}")
    client = Client(hosts, "b", env_b, logs, tag=f"_{tag}")
    try:
        got = client.wait_outputs(0.0, 60.0)
        assert got["count"] > 0, f"{tag}: no outputs on B\nnode:\n{node.tail()}\nsim:\n{sim.tail()}"
        done = armdyn(hosts, "a", env_a, "call", "dynamics-terms", "--node", NODE,
                      "--positions", POSE, "--format", "yaml", "--timeout", "20")
        assert done.returncode == 0, done.stderr
        assert "mass_matrix" in done.stdout
        if echo_env is not None:
            echo = armdyn(hosts, "a", echo_env, "echo", f"{NODE}/joint_torques", "--count", "1",
                          "--timeout", "20")
            assert echo.returncode == 0, echo.stderr
            assert "effort" in echo.stdout
    finally:
        client.close()
        node.stop()
        sim.stop()


def test_static_peers_with_localhost_range(hosts, env, logs):
    """LOCALHOST discovery on both hosts plus ROS_STATIC_PEERS naming the other one."""
    env_a = dict(env, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_STATIC_PEERS=ADDRESSES["b"])
    env_b = dict(env, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_STATIC_PEERS=ADDRESSES["a"])
    _run(hosts, env_a, env_b, logs, "peers")


def test_discovery_server(hosts, env, logs):
    """A Fast DDS discovery server on B; every program a client of it (ROS_DISCOVERY_SERVER)."""
    fastdds = BIN / "fastdds" if (BIN / "fastdds").exists() else shutil.which("fastdds")
    if fastdds is None:
        pytest.skip("multihost: no `fastdds` tool (Fast DDS's discovery server) next to Python or on PATH")
    server_env = {k: v for k, v in env.items() if not k.startswith("ROS_")}
    server = hosts.run("b", [str(fastdds), "discovery", "-i", "0", "-l", ADDRESSES["b"],
                             "-p", str(SERVER_PORT)], server_env,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        client_env = dict(env, ROS_DISCOVERY_SERVER=f"{ADDRESSES['b']}:{SERVER_PORT}",
                          ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        # `armdyn call` as a plain client; `armdyn echo` reads the topic's type from the ROS
        # graph, which only a super client sees whole
        _run(hosts, client_env, client_env, logs, "server",
             echo_env=dict(client_env, ROS_SUPER_CLIENT="TRUE"))
    finally:
        hosts.stop(server)
        hosts.forget(server)
