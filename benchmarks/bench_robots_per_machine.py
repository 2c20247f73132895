"""How many robots at 500 Hz one machine serves: N armdyn_node, each fed by its own armdyn_sim.

Run (as root: two network namespaces joined by a veth pair, as test/multihost):
``.venv/bin/python benchmarks/bench_robots_per_machine.py [--rate 500] [--max 8] [--seconds 10]
[--robot ur5e] [--json out.json]``

Host A holds the robots: for k = 1, 2, ... an ``armdyn_sim`` in ROS namespace
``/robot<k>`` and the counter (benchmarks/robot_counter.py); host B is the
computer under test with one ``armdyn_node`` per robot in the same namespace,
so joint_states cross the veth to B and ``~/joint_torques`` come back.  Robots
are added one at a time; after each, a warm-up of 3 s and a window of
``--seconds`` s give per robot: delivery = joint_states published (counted on
A, reliable) that came back as ~/joint_torques, the input → output latency,
and the CPU share of each process (utime + stime from /proc over the
window).  It stops at the first N whose worst delivery is below 99.9 % (or at
``--max``).

Every process runs on this machine's CPUs, the sims and the counter too, so
the N found is a lower bound for a computer that runs only the nodes; the
nodes' CPU share per robot gives the estimate for such a computer.  The
machine's load average is printed: other work running meanwhile lowers N.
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
from mh_rig import Client, Program, start_node, start_sim  # noqa: E402

TICK = os.sysconf("SC_CLK_TCK")
TARGET = 0.999


def cpu_seconds(pid: int) -> float:
    """utime + stime of ``pid`` and its children that it waited for (s)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except FileNotFoundError:
        return float("nan")
    return sum(int(fields[i]) for i in (11, 12, 13, 14)) / TICK


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rate", type=float, default=500.0, help="joint_states rate of each sim, Hz")
    parser.add_argument("--max", type=int, default=8, help="most robots to try")
    parser.add_argument("--seconds", type=float, default=10.0, help="measurement window, s")
    parser.add_argument("--robot", default="ur5e", help="config/<robot>.yaml")
    parser.add_argument("--json", help="write the table here")
    args = parser.parse_args()
    reason = unavailable_reason()
    if reason:
        print(f"bench_robots_per_machine: {reason}", file=sys.stderr)
        return 2
    logs = Path(os.environ.get("TMPDIR", "/tmp")) / f"bench_robots_{os.getpid()}"
    logs.mkdir(parents=True, exist_ok=True)
    env = ros_env(run_domain_id())
    rows = []
    programs: list[tuple[str, Program]] = []
    print(f"robot {args.robot} at {args.rate:g} Hz, window {args.seconds:g} s, {os.cpu_count()} CPUs, "
          f"load average before {os.getloadavg()[0]:.2f}", flush=True)
    header = ("N", "worst delivery %", "js Hz/robot", "latency p50 ms", "p99 ms", "max ms",
              "node CPU %", "sim CPU %", "counter CPU %", "load avg")
    print("  ".join(f"{h:>15}" for h in header), flush=True)
    with TwoHosts("rp") as hosts:
        counter = Client(hosts, "a", env, logs, tag="_counter",
                         argv=[sys.executable, str(HERE / "robot_counter.py")])
        try:
            for n in range(1, args.max + 1):
                ns = f"/robot{n}"
                counter.call("add", ns=ns)
                programs.append(("node", start_node(hosts, env, logs, robot=args.robot, tag=f"_{n}",
                                                    namespace=ns)))
                programs.append(("sim", start_sim(hosts, env, logs, args.rate, robot=args.robot,
                                                  namespace=ns)))
                deadline = time.monotonic() + 60.0
                while True:   # every robot's outputs arriving
                    now = time.monotonic()
                    counter.wait_until(now + 0.5)
                    got = counter.call("window", since=now, until=now + 0.5)["robots"]
                    if all(r["delivered"] > 0 for r in got.values()):
                        break
                    if now > deadline:
                        raise SystemExit(f"robot {n}: no outputs within 60 s")
                counter.wait_until(time.monotonic() + 3.0)
                pids = [(kind, p.proc.pid) for kind, p in programs] + [("counter",
                                                                        counter.program.proc.pid)]
                cpu0, t0 = [cpu_seconds(pid) for _, pid in pids], time.monotonic()
                counter.wait_until(t0 + args.seconds)
                cpu1, t1 = [cpu_seconds(pid) for _, pid in pids], time.monotonic()
                counter.wait_until(t1 + 1.0)          # late outputs of the window's last inputs
                robots = counter.call("window", since=t0, until=t1)["robots"]
                share = {kind: [100 * (b - a) / (t1 - t0) for (k, _), a, b in zip(pids, cpu0, cpu1)
                                if k == kind] for kind in ("node", "sim", "counter")}
                lat = [r["latency_ms"] for r in robots.values() if r["latency_ms"]]
                row = {"n": n, "worst_delivery": min(r["share"] for r in robots.values()),
                       "rate_hz": sum(r["rate_hz"] for r in robots.values()) / n,
                       "latency_p50_ms": max(x["median"] for x in lat) if lat else None,
                       "latency_p99_ms": max(x["p99"] for x in lat) if lat else None,
                       "latency_max_ms": max(x["max"] for x in lat) if lat else None,
                       "node_cpu_pct": sum(share["node"]) / n, "sim_cpu_pct": sum(share["sim"]) / n,
                       "counter_cpu_pct": share["counter"][0], "loadavg": os.getloadavg()[0],
                       "robots": robots}
                rows.append(row)
                print("  ".join(f"{v:15.3f}" if isinstance(v, float) else f"{v!s:>15}" for v in (
                    n, 100 * row["worst_delivery"], row["rate_hz"], row["latency_p50_ms"],
                    row["latency_p99_ms"], row["latency_max_ms"], row["node_cpu_pct"],
                    row["sim_cpu_pct"], row["counter_cpu_pct"], row["loadavg"])), flush=True)
                if row["worst_delivery"] < TARGET:
                    break
        finally:
            counter.close()
            for _, program in reversed(programs):
                program.stop()
    served = [r["n"] for r in rows if r["worst_delivery"] >= TARGET]
    print(f"served at >= {100 * TARGET:g} % delivery: N = {max(served) if served else 0}"
          + ("" if rows[-1]["worst_delivery"] < TARGET else f" (stopped at --max {args.max})"))
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
