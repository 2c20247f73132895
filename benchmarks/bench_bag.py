"""Speed of ``armdyn bag analyze`` on a generated 10-minute 1 kHz Panda recording.

Run: ``.venv/bin/python benchmarks/bench_bag.py [--minutes 10] [--rate 1000] [--keep DIR]
[--json out.json]``

Generates once, into a temporary folder, 600,000 sensor_msgs/JointState
messages (7 joints, smooth motion within the limits, efforts recorded as zeros) as two MCAP
recordings of 5 minutes each (rosbags' writer), then measures in one run:

(a) the bare read of both recordings with the library (rosbags ``Reader.messages``,
    raw bytes, no deserialisation), and rosbags' deserialisation on a sample;
(b) this package's read (``storage.McapScan``) alone, and read + decode
    (``joint_states.Decoder``);
(c) the bare batch core on the same arrays: ``Dynamics.inverse_dynamics_batch``
    (τ only), and the floor loop of one ``pin.rnea`` + one
    ``computeGeneralizedGravity`` per message;
(d) the analysis, read + q̈ + τ + G + base wrench (no manipulability, no
    observer, no files), in one process over both recordings; and with the
    manipulability at the node's 10 Hz;
(e) the same as (d) with the process pool on 2 workers (one recording each);
    (d) and (e) interleaved over ``--rounds`` rounds (medians, best ratio), with the
    CPU time each took (what the pool costs regardless of the machine's load);
(f) (d) with the manipulability at 10 Hz, and with it and the observer (one recording,
    as if efforts had been recorded: zeros).

Figures are messages per second (wall clock).  Targets: (d) ≥ 100,000 msg/s
on one core; (e) ≥ 1.7 × (d).  The machine is shared: the ratios measured
in the same run are the robust figures.  Nothing here asserts.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from armdyn_ros.recordings import fleet  # noqa: E402
from armdyn_ros.recordings.analyze import Options  # noqa: E402
from armdyn_ros.recordings.joint_states import Decoder, typestore  # noqa: E402
from armdyn_ros.recordings.model import load_dynamics  # noqa: E402
from armdyn_ros.recordings.output_bag import _joint_state_template  # noqa: E402
from armdyn_ros.recordings.storage import find_recordings  # noqa: E402

PANDA = str(ROOT / "config" / "panda.yaml")


def trajectory(robot, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Smooth motion inside the joint limits: q = c + a sin(ωt + φ), q̇ analytic."""
    lo, hi = robot.lower_limits, robot.upper_limits
    centre, amp = (lo + hi) / 2, 0.35 * (hi - lo) / 2
    omega = 2 * np.pi * np.linspace(0.11, 0.37, robot.n)
    phase = np.linspace(0.0, 2.0, robot.n)
    arg = omega[None, :] * t[:, None] + phase[None, :]
    return centre + amp * np.sin(arg), amp * omega * np.cos(arg)


def generate(folder: Path, minutes: float, rate: float, settings) -> list[Path]:
    from rosbags.rosbag2 import StoragePlugin, Writer
    robot = settings.dynamics.robot
    total = int(minutes * 60 * rate)
    template = _joint_state_template(robot.joint_names, "", velocity=True)
    ts = typestore()
    paths = []
    t_all = 1.7e9 + np.arange(total) / rate
    for part, rows in enumerate(np.array_split(np.arange(total), 2)):
        path = folder / f"panda_{part}"
        t = t_all[rows]
        q, qd = trajectory(robot, t - t_all[0])
        ns = np.round(t * 1e9).astype(np.int64)
        sec, nsec = ns // 1_000_000_000, ns % 1_000_000_000
        data = template.rows(sec, nsec, [q, qd, np.zeros_like(q)])
        with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
            conn = writer.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=ts)
            for i, stamp in enumerate(ns.tolist()):
                writer.write(conn, stamp, data[i].tobytes())
        paths.append(path)
    return paths


def rate(count: int, seconds: float) -> float:
    return count / seconds if seconds > 0 else float("inf")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--rate", type=float, default=1000.0)
    parser.add_argument("--keep", help="keep (or reuse) the generated recordings in this folder")
    parser.add_argument("--json", help="write the figures as JSON")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds of (d) and (e)")
    args = parser.parse_args()
    settings = load_dynamics(params_file=PANDA)
    tmp = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench_bag_"))
    tmp.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    paths = sorted(tmp.glob("panda_*"))
    if len(paths) != 2:
        for p in paths:
            shutil.rmtree(p)
        paths = generate(tmp, args.minutes, args.rate, settings)
        print(f"generated {args.minutes:g} min at {args.rate:g} Hz in {time.perf_counter() - started:.1f} s "
              f"({sum(f.stat().st_size for p in paths for f in p.iterdir()) / 1e6:.0f} MB) in {tmp}")
    figures: dict[str, float] = {}
    try:
        # (d) the analysis in one process, (e) with the pool: first, while this process is small
        # (the pool forks it)
        base = Options(params_file=PANDA, observer=False, manipulability=False)
        tasks = fleet.plan([str(p) for p in paths], base, None, None, None, False)
        single, pool, cpu_single, cpu_pool = [], [], [], []
        for _ in range(args.rounds):   # interleaved, so that both see the same machine
            t0, c0 = time.perf_counter(), os.times()
            doc = fleet.run(tasks, workers=1)
            single.append(rate(doc["messages"], time.perf_counter() - t0))
            c1 = os.times()
            cpu_single.append(c1.user + c1.system - c0.user - c0.system)
            t0 = time.perf_counter()
            pooled = fleet.run(tasks, workers=2)
            pool.append(rate(pooled["messages"], time.perf_counter() - t0))
            c2 = os.times()
            cpu_pool.append(c2.children_user + c2.children_system - c1.children_user - c1.children_system)
            assert pooled["messages"] == doc["messages"]
        figures["analyze, 1 process"] = statistics.median(single)
        figures["analyze, pool of 2"] = statistics.median(pool)
        figures["analyze, pool of 2 / 1 process, best round"] = max(p / s for p, s in zip(pool, single))
        figures["CPU s, 1 process (median)"] = statistics.median(cpu_single)
        figures["CPU s, pool of 2 workers together (median)"] = statistics.median(cpu_pool)
        with_manip = fleet.plan([str(p) for p in paths], Options(params_file=PANDA, observer=False),
                                None, None, None, False)
        t0 = time.perf_counter()
        fleet.run(with_manip, workers=1)
        figures["analyze + manipulability 10 Hz, 1 process"] = rate(doc["messages"], time.perf_counter() - t0)
        with_observer = fleet.plan([str(p) for p in paths[:1]], Options(params_file=PANDA),
                                   None, None, None, False)
        t0 = time.perf_counter()
        observed = fleet.run(with_observer, workers=1)
        figures["analyze + manipulability + observer, 1 process"] = rate(
            observed["messages"], time.perf_counter() - t0)
        from rosbags.rosbag2 import Reader
        # (a) the library's bare read
        t0 = time.perf_counter()
        count = 0
        sample = []
        for path in paths:
            with Reader(path) as reader:
                for _, _, raw in reader.messages():
                    count += 1
                    if len(sample) < 50_000:
                        sample.append(raw)
        figures["rosbags read"] = rate(count, time.perf_counter() - t0)
        assert count == doc["messages"]
        ts = typestore()
        t0 = time.perf_counter()
        for raw in sample:
            ts.deserialize_cdr(raw, "sensor_msgs/msg/JointState")
        figures["rosbags deserialise"] = rate(len(sample), time.perf_counter() - t0)
        total = count
        # (b) this package's read, then read + decode
        t0 = time.perf_counter()
        blocks = [b for p in paths for b in find_recordings([str(p)])[0].blocks("/joint_states")]
        figures["McapScan read"] = rate(total, time.perf_counter() - t0)
        decoder = Decoder(settings.dynamics.robot)
        t0 = time.perf_counter()
        decoded = [decoder.decode(b.rows, b.items) for b in blocks]
        decode_s = time.perf_counter() - t0
        figures["McapScan read + decode"] = rate(total, total / figures["McapScan read"] + decode_s)
        q = np.vstack([d.q for d in decoded])
        v = np.vstack([d.v for d in decoded])
        del blocks, decoded
        # (c) the bare batch core
        dyn = settings.dynamics
        t0 = time.perf_counter()
        dyn.inverse_dynamics_batch(q, v, np.zeros_like(q))
        figures["core inverse_dynamics_batch (tau)"] = rate(total, time.perf_counter() - t0)
        model, data = dyn.context(True, True)
        rnea, gravity = pin.rnea, pin.computeGeneralizedGravity
        zero = np.zeros(model.nv)
        t0 = time.perf_counter()
        for i in range(total):
            rnea(model, data, q[i], v[i], zero)
            gravity(model, data, q[i])
        figures["floor: rnea + gravity per message"] = rate(total, time.perf_counter() - t0)
        del q, v
    finally:
        if not args.keep:
            shutil.rmtree(tmp, ignore_errors=True)
    one = figures["analyze, 1 process"]
    print(f"\n{total} joint states (Panda, 7 joints), {os.cpu_count()} cores; messages per second:")
    for name, value in figures.items():
        print(f"  {name:<50} {value:>12,.{2 if value < 100 else 0}f}")
    print(f"\n  decode share of (d): {total / figures['McapScan read + decode'] / (total / one):.0%}"
          f"   compute share: {1 - total / figures['McapScan read + decode'] / (total / one):.0%}")
    print(f"  target (d) >= 100,000 msg/s: {'met' if one >= 1e5 else 'NOT met'} ({one:,.0f})")
    ratio = figures["analyze, pool of 2"] / one
    print(f"  target (e) >= 1.7 x (d): {'met' if ratio >= 1.7 else 'NOT met'} ({ratio:.2f} x median, "
          f"{figures['analyze, pool of 2 / 1 process, best round']:.2f} x best round)")
    efficiency = figures["CPU s, 1 process (median)"] / figures["CPU s, pool of 2 workers together (median)"]
    print(f"  CPU time of the pool's work / one process's: {1 / efficiency:.2f} (1.00 = the pool "
          "adds no work; the wall-time gain is then bounded by the free cores)")
    if args.json:
        Path(args.json).write_text(json.dumps({"messages": total, "figures": figures,
                                               "pool_ratio": ratio}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
