"""CPU per simulated step of armdyn_sim: this tree against a baseline tree, side by side.

Run: ``.venv/bin/python benchmarks/bench_sim_clock.py --baseline /tmp/base [--seconds 20]``

The baseline is another checkout of the package (e.g. ``git archive <commit> | tar -x -C
/tmp/base``) whose Python sources are imported with this venv (its C kernels are copied from
this tree when it has none: the same C sources are assumed, as between two commits that change
only Python).  Started at the same time in one run (each in its own namespace, the UR5e at
500 Hz, no controller): the baseline sim, this tree's sim with its defaults (real time, no
``/clock``), and this tree's sim with ``publish_clock: true`` and with ``lockstep: true``
(without a controller it runs on after ``lockstep.timeout``, every period a miss).  Printed:
per sim the CPU time (user + system, /proc/<pid>/stat) and the simulated time it advanced
(by its joint_states stamps) over the same window, and CPU µs per simulated ms relative to
the baseline.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import time
import uuid
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
WARMUP = 5.0   # s before the window (imports, model, discovery)


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def with_kernels(baseline: Path) -> None:
    """Copy this tree's built C kernels into ``baseline`` where it has none."""
    for built in (ROOT / "armdyn_ros").rglob("*.so"):
        target = baseline / built.relative_to(ROOT)
        if not target.exists():
            shutil.copy2(built, target)


def start(tree: Path, ns: str, params: list[str]) -> subprocess.Popen:
    code = "import sys; from armdyn_ros.sim.sim_node import main; sys.exit(main())"
    argv = [sys.executable, "-c", code, "--ros-args", "--params-file",
            str(ROOT / "config" / "ur5e.yaml"), "-r", f"__ns:={ns}", "-r", f"/clock:={ns}/clock"]
    for p in params:
        argv += ["-p", p]
    env = dict(os.environ, PYTHONPATH=str(tree))
    return subprocess.Popen(argv, cwd=str(tree), env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--baseline", required=True, help="folder of the baseline tree")
    parser.add_argument("--seconds", type=float, default=20.0, help="measured window, s")
    args = parser.parse_args()
    baseline = Path(args.baseline).resolve()
    with_kernels(baseline)
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    tag = uuid.uuid4().hex[:6]
    runs = {"baseline": (baseline, []), "this tree": (ROOT, []),
            "publish_clock": (ROOT, ["publish_clock:=true"]),
            "lockstep, no controller": (ROOT, ["lockstep:=true", "lockstep.timeout:=0.5"])}
    procs = {name: start(tree, f"/bench_{tag}_{i}", params)
             for i, (name, (tree, params)) in enumerate(runs.items())}
    rclpy.init()
    node = rclpy.create_node(f"bench_sim_clock_{tag}")
    last: dict[str, float] = {}

    def recorder(name):
        def record(msg):
            last[name] = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        return record
    for i, name in enumerate(runs):
        node.create_subscription(JointState, f"/bench_{tag}_{i}/joint_states", recorder(name),
                                 QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    executor = SingleThreadedExecutor()
    executor.add_node(node)

    def spin(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
    try:
        spin(WARMUP)
        end = time.monotonic() + 60.0
        while len(last) < len(runs) and time.monotonic() < end:
            spin(0.1)
        before = {n: (cpu_seconds(p.pid), last.get(n, 0.0)) for n, p in procs.items()}
        spin(args.seconds)
        after = {n: (cpu_seconds(p.pid), last.get(n, 0.0)) for n, p in procs.items()}
    finally:
        for p in procs.values():
            p.terminate()
        for p in procs.values():
            p.wait(timeout=10)
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown()
    per_ms = {}
    print(f"{args.seconds:g} s window, UR5e at 500 Hz, {os.cpu_count()} CPUs, load "
          f"{os.getloadavg()[0]:.1f}")
    for name in runs:
        cpu = after[name][0] - before[name][0]
        simulated = after[name][1] - before[name][1]
        # stamps: wall clock for the default sims (they skip stalls), simulated time with the
        # clock; so the default sims are compared by CPU per wall second of the same window
        per_ms[name] = 1e3 * cpu / args.seconds
        print(f"  {name:26s} CPU {cpu:6.2f} s = {per_ms[name]:6.1f} ms per wall s "
              f"(x{per_ms[name] / per_ms['baseline']:.3f} of the baseline); stamps advanced "
              f"{simulated:6.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
