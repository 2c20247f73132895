"""All four benchmarks in one run, one table: core, simulation, live node, services (7-DoF Panda).

Run: ``.venv/bin/python benchmarks/run_all.py [--quick]``  (full ≈ 7 min,
``--quick`` ≈ 1 min on a 2-CPU machine)

Runs bench_core.py, bench_simulation.py, bench_node.py and bench_services.py
one after the other, each in its own process with ``--json`` (so none shares
a process, an rclpy context or a heap with another), then prints one table
— measure, value, its floor, the ratio and the target — plus, in the full run
and if py-spy is installed in the venv, where the live node's Python time goes
at 1 kHz (``bench_node.py --profile``), and writes every
figure, the table and the machine (``nproc``, CPU model, Python, rclpy,
Pinocchio, numpy, RMW) to ``benchmarks/results/<UTC timestamp>.json``
(git-ignored).  A benchmark that fails or times out is reported as such and
the others still run.  Nothing here asserts.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from importlib import metadata

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
RESULTS = os.path.join(HERE, "results")

#: name -> (arguments of the full run, of the quick run, timeout s full, quick)
BENCHES = {
    "core": ([], ["--blocks", "7", "--calls", "1000"], 300, 120),
    "simulation": ([], ["--blocks", "3"], 300, 120),
    "node": (["--repeats", "3", "--seconds", "2.5", "--profile"], ["--quick"], 900, 300),
    "services": ([], ["--quick"], 600, 300),
}


def machine() -> dict:
    """nproc, CPU model and the versions that matter for these figures."""
    model = ""
    with open("/proc/cpuinfo", encoding="utf-8") as handle:
        for line in handle:
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break

    def version(dist: str) -> str:
        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:
            return "?"
    import numpy
    import pinocchio
    import rclpy.utilities
    return {"nproc": os.cpu_count(), "cpu_model": model, "platform": platform.platform(),
            "python": platform.python_version(), "rclpy": version("ros-jazzy-rclpy"),
            "pinocchio": pinocchio.__version__, "numpy": numpy.__version__,
            "rmw": rclpy.utilities.get_rmw_implementation_identifier(),
            "loadavg_at_start": open("/proc/loadavg", encoding="ascii").read().split()[:3]}


def run_bench(name: str, quick: bool) -> tuple[dict | None, str, float]:
    """(figures or None, its printed output, seconds) of one benchmark script."""
    full_args, quick_args, full_timeout, quick_timeout = BENCHES[name]
    with tempfile.TemporaryDirectory() as tmp:
        out_path = os.path.join(tmp, f"{name}.json")
        cmd = [sys.executable, os.path.join(HERE, f"bench_{name}.py"),
               *(quick_args if quick else full_args), "--json", out_path]
        start = time.perf_counter()
        try:
            proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True,
                                  timeout=quick_timeout if quick else full_timeout)
            text = proc.stdout + (f"\n(exit code {proc.returncode})\n{proc.stderr[-3000:]}"
                                  if proc.returncode else "")
        except subprocess.TimeoutExpired as exc:
            text = f"timed out after {exc.timeout} s"
        elapsed = time.perf_counter() - start
        if os.path.exists(out_path):
            with open(out_path, encoding="utf-8") as handle:
                return json.load(handle), text, elapsed
    return None, text, elapsed


# ------------------------------------------------------------------ the table


def rows_core(r: dict) -> list:
    t = r["targets"]
    return [
        ("core", "compute + manipulability per message", r["full_us"], "µs",
         f"{r['rnea_us']:.2f} µs rnea", f"{r['full_ratio']:.1f}x",
         f"<= {t['full_us']:g} µs, <= {t['full_ratio']:g}x"),
        ("core", "  same on the numpy fallback path (no C kernel)", r["full_fallback_us"], "µs",
         f"{r['rnea_us']:.2f} µs rnea", f"{r['full_fallback_us'] / r['rnea_us']:.1f}x", ""),
        ("core", "compute only per message", r["no_manip_us"], "µs",
         f"{r['rnea_us']:.2f} µs rnea", f"{r['no_manip_ratio']:.1f}x", f"<= {t['no_manip_us']:g} µs"),
        ("core", f"batch inverse dynamics, {r['batch_points']:,} points", r["batch_ms"], "ms",
         "", "", f"<= {t['batch_ms']:g} ms"),
    ] + ([("core", "momentum observer update per message (estimation)", r["observer_us"], "µs",
           f"{r['rnea_us']:.2f} µs rnea", f"{r['observer_ratio']:.1f}x",
           f"<= {t['observer_us']:g} µs")] if "observer_us" in r else [])   # runs before it lack it


def rows_simulation(r: dict) -> list:
    t = r["targets"]
    out = []
    labels = {"stick_slip_friction": "stick_slip, friction",
              "stick_slip_friction_gravity_compensation": "stick_slip, friction, gravity comp.",
              "rk4_frictionless": "rk4, no friction",
              "semi_implicit_euler_frictionless": "semi_implicit_euler, no friction"}
    for case, label in labels.items():
        calls = "4_aba" if case.startswith("rk4") else "1_aba"
        target = {"stick_slip_friction": f">= {t['stick_slip_realtime_factor']:g}x real time",
                  "rk4_frictionless": f"<= {t['rk4_floor_ratio']:g}x floor"}.get(case, "")
        out.append(("simulation", f"{label}: 1 ms step ({r['realtime_factor'][case]:.0f}x real time)",
                    r["per_step_us"][case], "µs", f"{r['floor_per_step_us'][calls]:.2f} µs {calls}",
                    f"{r['floor_ratio_median_of_blocks'][case]:.2f}x", target))
    return out


def rows_node(r: dict) -> list:
    med, ratios = r["median"], r["ratios"]
    node, floor, floor3 = med.get("node/events"), med.get("floor/events"), med.get("floor3/events")
    out = []
    if not (node and floor):
        return out
    versus = ratios.get("node/events / floor/events", {})
    versus3 = ratios.get("node/events / floor3/events", {})
    for phase in (p for p in node if isinstance(node[p], dict)):
        n, f, q = node[phase], floor[phase], versus.get(phase, {})
        label = "closed loop" if phase == "closed" else f"{phase} Hz"
        k1 = phase == "1000"
        out.append(("node", f"{label}: delivered", 100 * n["delivered"], "%",
                    f"{100 * f['delivered']:.2f} %", "",
                    ">= floor and >= 99.9 %" if k1 else ""))
        out.append(("node", f"{label}: latency p50 / p99 / max",
                    n["latency_p50_us"], "µs",
                    f"{f['latency_p50_us']:.0f} / {f['latency_p99_us']:.0f} / "
                    f"{f['latency_max_us']:.0f} µs",
                    f"{q.get('latency_p50', float('nan')):.2f}x / "
                    f"{q.get('latency_p99', float('nan')):.2f}x",
                    "p50 <= 1.25x, p99 <= 1.5x" if k1 else "",
                    f"{n['latency_p50_us']:.0f} / {n['latency_p99_us']:.0f} / "
                    f"{n['latency_max_us']:.0f}"))
        out.append(("node", f"{label}: CPU per message", n["cpu_us"], "µs", f"{f['cpu_us']:.0f} µs",
                    f"{q.get('cpu_minus_floor_us', float('nan')):+.0f} µs",
                    "<= floor + 60 µs" if k1 else ""))
        if floor3 and phase in floor3:
            q3 = versus3.get(phase, {})
            out.append(("node", f"{label}: CPU per message vs the 3-output floor", n["cpu_us"],
                        "µs", f"{floor3[phase]['cpu_us']:.0f} µs",
                        f"{q3.get('cpu_minus_floor_us', float('nan')):+.0f} µs", ""))
        if phase == "closed":
            out.append(("node", "closed loop: sustained rate", n["rate_hz"], "Hz",
                        f"{f['rate_hz']:.0f} Hz", f"{q.get('rate', float('nan')):.2f}x", ">= 0.8x"))
            if floor3 and phase in floor3:
                out.append(("node", "closed loop: sustained rate vs the 3-output floor", n["rate_hz"],
                            "Hz", f"{floor3[phase]['rate_hz']:.0f} Hz",
                            f"{versus3.get(phase, {}).get('rate', float('nan')):.2f}x", ""))
    future = med.get("floor/events+future", {})
    versus_f = ratios.get("node/events / floor/events+future", {})
    if future:
        out.append(("node", "1000 Hz: CPU per message vs the floor on the node's spin loop",
                    node["1000"]["cpu_us"], "µs", f"{future['1000']['cpu_us']:.0f} µs",
                    f"{versus_f.get('1000', {}).get('cpu_minus_floor_us', float('nan')):+.0f} µs", ""))
        out.append(("node", "closed loop: rate vs the floor on the node's spin loop",
                    node["closed"]["rate_hz"], "Hz", f"{future['closed']['rate_hz']:.0f} Hz",
                    f"{versus_f.get('closed', {}).get('rate', float('nan')):.2f}x", ""))
    for name in ("floor/events", "floor3/events", "node/events"):
        m = med.get(name, {}).get("1000")
        if m:
            threads = ", ".join(f"{k.split('.', 1)[1]} {v:.0f}" for k, v in m.items()
                                if k.startswith("cpu_us.") and v >= 1.0)
            out.append(("node", f"{name}, 1 kHz: CPU per message by thread", m["cpu_us_sched"],
                        "µs", threads, f"idle {med[name]['idle_cpu_ms_per_s']:.1f} ms/s", ""))
    for name in ("floor/events+future", "node/events+once", "floor/single", "node/single",
                 "floor/multi", "node/multi"):
        m = med.get(name, {}).get("1000")
        if m:
            c = med[name]["closed"]["rate_hz"] if "closed" in med[name] else float("nan")
            out.append(("executors", f"{name}, 1 kHz: CPU per message", m["cpu_us"], "µs",
                        f"delivered {100 * m['delivered']:.1f} %, p50 {m['latency_p50_us']:.0f} µs",
                        f"closed loop {c:.0f} Hz", ""))
    return out


def rows_services(r: dict) -> list:
    out = []
    for k, row in r["inverse_dynamics"].items():
        big = int(k) == 10_000
        if "fast_ms" in row:
            out.append(("services", f"~/inverse_dynamics {int(k):,} points: numpy client",
                        row["fast_ms"], "ms", f"core {row['core_ms']:.1f} ms",
                        f"{row['fast_over_core']:.2f}x core", "<= 3x core, <= 150 ms" if big else ""))
        out.append(("services", f"~/inverse_dynamics {int(k):,} points: typed rclpy client",
                    row["node_ms"], "ms", f"core {row['core_ms']:.1f} ms; echo {row['echo_ms']:.0f} ms",
                    f"{row['node_over_core']:.1f}x core; {row['node_over_echo']:.2f}x echo", ""))
        if big:
            out.append(("services", "  rclpy's own message conversion (ser+deser, req+resp)",
                        row["messages_ms"], "ms", "", "", ""))
            out.append(("services", "  node handler in-process (checks, arrays, batch, response)",
                        row["handler_ms"], "ms", f"core {row['core_ms']:.1f} ms",
                        f"{row['handler_ms'] / row['core_ms']:.2f}x", ""))
    for s, row in r["forward_simulate"].items():
        if "node_ms" in row:
            out.append(("services", f"~/forward_simulate {float(s):g} s (1 ms steps): round trip",
                        row["node_ms"], "ms", f"core {row['core_ms']:.0f} ms",
                        f"{row['node_over_core']:.2f}x", ""))
    if "forward_simulate_error" in r:
        out.append(("services", f"~/forward_simulate: {r['forward_simulate_error']}", float("nan"),
                    "", "", "", ""))
    return out


def table(rows: list) -> str:
    lines = [f"{'bench':<11}{'measure':<58}{'value':>19} {'unit':<4} {'floor':<44}{'ratio':<24}target"]
    for bench, measure, value, unit, floor, ratio, target, *shown in rows:
        text = shown[0] if shown else f"{value:.2f}" if value < 100 else f"{value:.0f}"
        lines.append(f"{bench:<11}{measure:<58}{text:>19} {unit:<4} {floor:<44}{ratio:<24}{target}")
    return "\n".join(lines)


BUILDERS = {"core": rows_core, "simulation": rows_simulation, "node": rows_node,
            "services": rows_services}


def full_table(results: dict) -> str:
    """The table of a run's figures (``results``: bench name -> its JSON), with the profiles."""
    rows = [row for name, result in results.items() for row in BUILDERS[name](result)]
    text = table(rows)
    for name, prof in results.get("node", {}).get("profiles", {}).items():
        text += (f"\n\npy-spy --gil, {name} at 1 kHz ({prof['samples']} samples of the "
                 "thread holding the GIL; native code counts to its Python caller):\n")
        text += "\n".join(f"  {share:5.1f} %  {group}" for share, group in prof["groups"])
    return text


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter runs (~1 min)")
    parser.add_argument("--only", help="comma-separated subset of core,simulation,node,services")
    parser.add_argument("--show", metavar="JSON", help="print the table of a saved run and exit")
    args = parser.parse_args(argv)
    if args.show:
        with open(args.show, encoding="utf-8") as handle:
            saved = json.load(handle)
        print(f"{saved['command']}\nmachine: {saved['machine']}\n")
        print(full_table(saved["results"]))
        return 0
    names = args.only.split(",") if args.only else list(BENCHES)
    report = {"command": " ".join([".venv/bin/python", "benchmarks/run_all.py", *sys.argv[1:]]),
              "machine": machine(), "quick": args.quick, "results": {}, "seconds": {},
              "output": {}}
    print(f"machine: {report['machine']}")
    for name in names:
        print(f"running bench_{name} ...", flush=True)
        result, text, seconds = run_bench(name, args.quick)
        report["output"][name], report["seconds"][name] = text, seconds
        if result is None:
            print(f"bench_{name} gave no figures:\n{text[-2000:]}")
            continue
        report["results"][name] = result
    report["table"] = full_table(report["results"])
    print()
    print(report["table"])
    print("\nseconds per bench: " + ", ".join(f"{k} {v:.0f}" for k, v in report["seconds"].items()))
    os.makedirs(RESULTS, exist_ok=True)
    path = os.path.join(RESULTS, time.strftime("%Y%m%dT%H%M%SZ", time.gmtime()) + ".json")
    with open(path, "w", encoding="utf-8") as handle:
        json.dump(report, handle, indent=2, default=str)
    print(f"written {os.path.relpath(path, ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
