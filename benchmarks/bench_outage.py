"""What a link outage does, by its length: STALE, the publishers matched, resumption, old outputs.

Run (as root: two network namespaces joined by a veth pair, as test/multihost):
``.venv/bin/python benchmarks/bench_outage.py [--outages 2,30]``

Host A runs ``armdyn_sim`` (500 Hz) and a client subscribed to the node's
outputs (reliable, as a controller on the robot side would be); host B runs
``armdyn_node`` and a second client.  For each outage length the link is
taken down (A's end) and up again; printed: when the node reported STALE
(from the last input B received), the ``publishers`` value of its input
status at the end of the outage (1 = the sim is still matched, 0 = its
participant lease expired), when outputs were back on B and on A after the
link came up, and how many outputs A then received with a stamp from before
the outage (the node's reliable writers keep the last 10 per topic and
resend what A missed).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "test" / "multihost"))

from mh_hosts import TwoHosts, ros_env, run_domain_id, unavailable_reason  # noqa: E402
from mh_rig import Client, start_node, start_sim  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--outages", default="2,30", help="outage lengths, s")
    args = parser.parse_args()
    reason = unavailable_reason()
    if reason:
        print(f"bench_outage: {reason}", file=sys.stderr)
        return 2
    logs = Path(os.environ.get("TMPDIR", "/tmp")) / f"bench_outage_{os.getpid()}"
    logs.mkdir(parents=True, exist_ok=True)
    env = ros_env(run_domain_id())
    with TwoHosts("bo") as hosts:
        sim = start_sim(hosts, env, logs)
        node = start_node(hosts, env, logs)
        on_b = Client(hosts, "b", env, logs, tag="_b")
        on_a = Client(hosts, "a", env, logs, tag="_a")
        try:
            for client in (on_a, on_b):
                if not client.wait_outputs(0.0, 60.0)["count"]:
                    raise SystemExit("no outputs")
            print(f"{'outage s':>9} {'STALE after last input s':>25} {'publishers at end':>18} "
                  f"{'B outputs back s':>17} {'A outputs back s':>17} {'old outputs on A':>17}")
            for outage in (float(x) for x in args.outages.split(",")):
                on_b.wait_until(time.monotonic() + 2.0)
                down_wall = time.time_ns()     # the clock of the stamps (the sim's ROS time)
                down = hosts.link(False)
                on_b.wait_until(down + outage)
                diag = on_b.call("diag", after=down)["input"]
                up = hosts.link(True)
                stale = next((r for r in diag if r["level"] == 3), None)
                last_in = on_b.call("times", topic="joint_states", after=down - 5, before=down + outage)["last"]
                publishers = diag[-1]["message"] if diag else "?"
                back_b = on_b.wait_outputs(up, 60.0)
                back_a = on_a.wait_outputs(up, 60.0)
                on_a.wait_until(time.monotonic() + 1.0)
                late = on_a.call("old_outputs", since=up, before_ns=down_wall)
                print(f"{outage:9.1f} {stale['t'] - last_in if stale else float('nan'):25.3f} "
                      f"{publishers!s:>18} {back_b['first'] - up:17.3f} {back_a['first'] - up:17.3f} "
                      f"{late['count']:17d}")
        finally:
            on_a.close()
            on_b.close()
            node.stop()
            sim.stop()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
