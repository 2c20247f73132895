"""Network traffic of one robot across a real interface: joint_states in, the three outputs out.

Run (as root: it makes two network namespaces joined by a veth pair, as
test/multihost does, and removes them):
``.venv/bin/python benchmarks/bench_deployment.py [--rates 500,1000] [--seconds 5] [--robot ur5e]
[--json out.json]``

Host A (the robot side) runs ``armdyn_sim`` at the rate and a subscriber of
the node's ``~/joint_torques``, ``~/gravity_torques`` and ``~/base_wrench``
(test/multihost/mh_client.py, which also counts the messages); host B runs
``armdyn_node``.  So the veth carries exactly what a deployment carries:
joint_states A→B and the three outputs B→A (plus discovery, heartbeats and
acknowledgements, and /diagnostics at 1 Hz).  B's veth byte counters
(``/sys/class/net/<veth>/statistics``, L2 frames: Ethernet header included,
no preamble/FCS) are read over a window of ``--seconds`` s:

* idle baseline: node on B and subscriber on A running, no sim;
* each rate: the sim running; ``in`` = B rx − baseline rx (joint_states, plus
  the subscriber's acknowledgements), ``out`` = B tx − baseline tx (the outputs);
* then the same with a subscriber of joint_states only on A (``mh_client.py
  --no-outputs``, for the count): ``js-only`` = the joint_states alone.

Per message figures divide by the message rates counted on A (joint_states
as published, outputs as received).  UDP only (FASTDDS_BUILTIN_TRANSPORTS=UDPv4,
as between two machines; test/multihost/mh_hosts.py says why).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "test" / "multihost"))

from mh_hosts import TwoHosts, ros_env, run_domain_id, unavailable_reason  # noqa: E402
from mh_rig import CLIENT, Client, start_node, start_sim  # noqa: E402


def rates_of(client: Client, start: float, end: float) -> tuple[float, float]:
    got = client.call("match", since=start, until=end)
    return got["rate_hz"], got["joint_torques"]["rate_hz"]


def measure(hosts: TwoHosts, client: Client, seconds: float) -> dict:
    """Bytes and packets per second through B's veth end over ``seconds`` s, and message rates."""
    before, start = hosts.counters("b"), time.monotonic()
    client.wait_until(start + seconds)
    after, end = hosts.counters("b"), time.monotonic()
    span = end - start
    doc = {k: (after[k] - before[k]) / span for k in after}
    doc["joint_states_hz"], doc["outputs_hz"] = rates_of(client, start, end)
    return doc


def run_rates(hosts: TwoHosts, client: Client, env: dict, logs: Path, args, rates: list[float],
              into: dict, prefix: str) -> dict:
    """The idle baseline, then a sim at each rate: figures into ``into[rate]`` keyed ``prefix…``."""
    client.wait_until(time.monotonic() + 3.0)   # discovery settles
    idle = measure(hosts, client, args.seconds)
    for rate in rates:
        sim = start_sim(hosts, env, logs, rate, robot=args.robot, name=f"sim{int(rate)}")
        try:
            topic = "joint_states" if prefix else "joint_torques"
            if not client.wait_outputs(time.monotonic(), 60.0, topic)["count"]:
                raise SystemExit(f"no {topic} on A at {rate} Hz")
            client.wait_until(time.monotonic() + 1.0)   # past start-up
            busy = measure(hosts, client, args.seconds)
        finally:
            sim.stop()
        inb = busy["rx_bytes"] - idle["rx_bytes"]
        doc = into.setdefault(rate, {})
        doc[prefix + "joint_states_hz"] = busy["joint_states_hz"]
        doc[prefix + "in_bytes_per_s"] = inb
        doc[prefix + "in_bytes_per_joint_state"] = inb / busy["joint_states_hz"]
        doc[prefix + "in_packets_per_joint_state"] = (busy["rx_packets"] - idle["rx_packets"]) \
            / busy["joint_states_hz"]
        if not prefix:
            outb = busy["tx_bytes"] - idle["tx_bytes"]
            doc.update(outputs_hz=busy["outputs_hz"], out_bytes_per_s=outb,
                       out_bytes_per_input=outb / busy["outputs_hz"],
                       out_packets_per_input=(busy["tx_packets"] - idle["tx_packets"])
                       / busy["outputs_hz"])
        client.wait_until(time.monotonic() + 1.0)   # the sim's goodbye has passed
    return idle


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rates", default="500,1000", help="sim publish rates, Hz")
    parser.add_argument("--seconds", type=float, default=5.0, help="measurement window, s")
    parser.add_argument("--robot", default="ur5e", help="config/<robot>.yaml")
    parser.add_argument("--json", help="write the figures here")
    args = parser.parse_args()
    reason = unavailable_reason()
    if reason:
        print(f"bench_deployment: {reason}", file=sys.stderr)
        return 2
    rates = [float(r) for r in args.rates.split(",")]
    logs = Path(os.environ.get("TMPDIR", "/tmp")) / f"bench_deployment_{os.getpid()}"
    logs.mkdir(parents=True, exist_ok=True)
    env = ros_env(run_domain_id())
    results = {"robot": args.robot, "seconds": args.seconds, "loadavg": os.getloadavg(),
               "cpus": os.cpu_count(), "rates": {}}
    with TwoHosts("bd") as hosts:
        node = start_node(hosts, env, logs, robot=args.robot)
        try:
            # 1: a subscriber of the three outputs on A: joint_states in, outputs (and acks) both ways
            client = Client(hosts, "a", env, logs, robot=args.robot, tag="_outputs")
            try:
                results["idle"] = run_rates(hosts, client, env, logs, args, rates, results["rates"], "")
            finally:
                client.close()
            # 2: joint_states only (no subscriber of the outputs anywhere off B)
            argv = [sys.executable, str(CLIENT), "--no-outputs"]
            client = Client(hosts, "a", env, logs, tag="_inputs", argv=argv)
            try:
                results["idle_inputs_only"] = run_rates(hosts, client, env, logs, args, rates,
                                                        results["rates"], "inputs_only_")
            finally:
                client.close()
        finally:
            node.stop()
    idle = results["idle"]
    print(f"robot {args.robot}, window {args.seconds:g} s, load average "
          f"{results['loadavg'][0]:.2f} on {results['cpus']} CPUs")
    print(f"idle baseline through B's veth: in {idle['rx_bytes']:.0f} B/s, out {idle['tx_bytes']:.0f} B/s")
    header = ("rate Hz", "js Hz", "out Hz", "in kB/s", "out kB/s", "total Mbit/s", "B/js in",
              "B/input out", "pkts in/js", "pkts out/in", "js-only Hz", "js-only B/js", "pkts/js")
    print("  ".join(f"{h:>12}" for h in header))
    for rate, r in results["rates"].items():
        total = r["in_bytes_per_s"] + r["out_bytes_per_s"]
        row = (rate, r["joint_states_hz"], r["outputs_hz"], r["in_bytes_per_s"] / 1e3,
               r["out_bytes_per_s"] / 1e3, total * 8 / 1e6, r["in_bytes_per_joint_state"],
               r["out_bytes_per_input"], r["in_packets_per_joint_state"], r["out_packets_per_input"],
               r["inputs_only_joint_states_hz"], r["inputs_only_in_bytes_per_joint_state"],
               r["inputs_only_in_packets_per_joint_state"])
        print("  ".join(f"{v:12.2f}" if i in (5, 8, 9, 12) else f"{v:12.1f}"
                        for i, v in enumerate(row)))
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
