"""Forward-simulation speed on the 7-DoF Panda (config/panda.urdf) at 1 ms steps.

Run: ``.venv/bin/python benchmarks/bench_simulation.py [--json out.json] [--blocks N]
[--seconds S] [--contact-only] [--baseline DIR]``

Scenario: the Panda from its ready pose, floating (gravity zero; the same
motion as ``gravity_compensation`` under real gravity, which one extra case
measures: it costs one G(q) per output sample), driven by joint torques
τᵢ(t) = Aᵢ cos(ωᵢ t) (ω/2π = 0.5…0.9 Hz) held at 1 kHz, so every joint
swings back and forth and, with friction, sticks for a while at each reversal
(the run reports the fraction of samples with a stuck joint).  Amplitudes:
0.05·Mᵢᵢ(q₀)·ωᵢ² (+1.3× the breakaway friction with friction), which keeps
every joint inside its limits.  Friction = config/panda.yaml (Coulomb =
static per joint, no viscous).

Cases (each followed at once by its floor, so both share the machine's state):

(a) ``stick_slip`` with the Panda's friction (set-valued stick-slip), output
    every step and at 100 Hz;
(b) ``stick_slip`` without friction;
(c) ``rk4`` without friction, output every step and at 100 Hz;
(d) ``semi_implicit_euler`` without friction;
(e) (a) under real gravity with ``gravity_compensation`` (same trajectory).

The floor is a bare Python loop making the same number of ``pinocchio.aba``
calls on the same model (4 per step for rk4, 1 otherwise).  Figures: the
median over blocks of (block time / steps), and the median over blocks of
(block time / its floor's time).  Also timed: refusing a 1e9-step request.
Targets: (a) >= 50x real time (<= 20 µs per step); (c) <= 1.5x its floor.
Contact and stop rows (``--contact-only`` runs just these; scenes in
``bench_contact_scene``), each block 0.25 s of 1 ms steps, output every step:

(f) the Panda's flange pressed on a table and stuck (one active contact, the
    joint friction and stops in the same problem), with MuJoCo's ``mj_step``
    on the same scene timed in the same block, and both tip displacements;
    the same run again on the kernel's Python path (``contact_kernel`` without
    the C kernel ``_native_contact``) as the "Python fallback" row;
(g) the same, dragged above the cone: sliding;
(h) (a) with a table 1 m below the base: no contact within reach, vs (a),
    output every step (each sample adds the contact geometry: one forward
    kinematics) and at 100 Hz;
(i) ``Stepper`` of armdyn_sim's start (q = 0 clipped into the limits, real
    gravity, YAML friction): it falls onto a joint stop and keeps a joint on it,
    vs the same ``Stepper`` moving freely (gravity compensated, the sinusoid
    of (a), no joint at a limit).
(j) a violent scene: the issue's drag of the flange (f = (10, 0, 10) N held,
    2 s: it slides, swings into the stops, lands again), its µs/step against
    MuJoCo's ``mj_step`` on the same scene and its contact solver fallback
    count (``SimulationResult.solver``), and the other scenes of the issue
    (drags, a limp fall onto a table 3 cm below) with their fallback counts.
Targets: (f), (g) >= 20x real time and <= 5x MuJoCo's step; (f) our tip
displacement 0 (MuJoCo's creep printed); (h) within ±10 % of (a); (i) <= 1.5x.

``--baseline DIR`` (a tree with its C kernels built, e.g. an archive of an
older commit plus ``setup.py build_ext --inplace``): the no-contact cases
(a)–(e) and (h)'s far table on this tree's ``armdyn_ros.core`` and the
baseline's (imported beside it as ``armdyn_base.core``), in one process, run
in turn per case and block (A/B in one run); printed as the median over
blocks of this tree's µs/step over the baseline's.

Nothing here asserts: it prints a table (and writes JSON when asked).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time

import numpy as np
import pinocchio as pin
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from armdyn_ros.core import Dynamics, FrictionModel, RobotModel  # noqa: E402
from armdyn_ros.core.simulation.simulator import (EffortSchedule, SimulationRequest,  # noqa: E402
                                        Simulator)

CONFIG = os.path.join(ROOT, "config")
READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
OMEGA = 2 * np.pi * np.array([0.5, 0.4, 0.6, 0.5, 0.7, 0.8, 0.9])
STEP = 1e-3
TARGETS = {"stick_slip_realtime_factor": 50.0, "rk4_floor_ratio": 1.5,
           "contact_realtime_factor": 20.0, "contact_mujoco_ratio": 5.0,
           "no_contact_ratio": 1.10, "stop_free_ratio": 1.5}
CONTACT_BLOCK_S = 0.25


def load_panda(gravity=None) -> Dynamics:
    """The Panda with the friction and (unless given) the gravity of config/panda.yaml."""
    with open(os.path.join(CONFIG, "panda.yaml"), encoding="utf-8") as handle:
        params = yaml.safe_load(handle)["/**"]["ros__parameters"]
    robot = RobotModel.from_urdf_file(os.path.join(CONFIG, params["urdf_path"]))
    table = params["friction"]
    coeffs = {name: [float(table[j][name]) for j in robot.joint_names]
              for name in FrictionModel.FIELDS}
    return Dynamics(robot, gravity=params["gravity"] if gravity is None else gravity,
                    friction=FrictionModel(**coeffs))


def request(dyn: Dynamics, integrator: str, friction: bool, seconds: float,
            output_rate: float, compensate: bool = False) -> SimulationRequest:
    """The benchmark scenario (module doc) for one case."""
    times = np.arange(0.0, seconds, STEP)
    amp = 0.05 * np.diag(dyn.mass_matrix(READY)) * OMEGA ** 2
    if friction:
        amp = amp + 1.3 * dyn.friction.breakaway
    efforts = amp * np.cos(OMEGA * times[:, None])
    return SimulationRequest(READY, None, seconds, STEP, integrator,
                             EffortSchedule(times, efforts), include_friction=friction,
                             gravity_compensation=compensate, output_rate=output_rate)


def floor_loop(dyn: Dynamics, calls: int) -> float:
    """Seconds for ``calls`` bare ``pinocchio.aba`` calls on the simulated model."""
    model = pin.Model(dyn.context(True, True)[0])
    data = model.createData()
    q, v, tau = READY.copy(), np.zeros(7), np.full(7, 0.1)
    aba = pin.aba
    start = time.perf_counter()
    for _ in range(calls):
        aba(model, data, q, v, tau)
    return time.perf_counter() - start


CASES = (  # name, integrator, friction, output every step (else 100 Hz), aba calls per step
    ("stick_slip_friction", "stick_slip", True, True, 1),
    ("stick_slip_friction_gravity_compensation", "stick_slip", True, True, 1),
    ("stick_slip_friction_100Hz_output", "stick_slip", True, False, 1),
    ("stick_slip_frictionless", "stick_slip", False, True, 1),
    ("rk4_frictionless", "rk4", False, True, 4),
    ("rk4_frictionless_100Hz_output", "rk4", False, False, 4),
    ("semi_implicit_euler_frictionless", "semi_implicit_euler", False, True, 1),
)


def contact_rows(blocks: int) -> dict:
    """The contact and stop rows (module doc (f)–(i)); figures as a dict."""
    from armdyn_ros.core.simulation import contact_kernel as ck
    from armdyn_ros.core.simulation.contact import SLIDING, STICKING, ContactSurface
    from armdyn_ros.core.simulation.simulator import Stepper
    import bench_contact_scene as scene
    try:
        import mujoco
    except ImportError:  # the rows without MuJoCo's column
        mujoco = None
    dyn = load_panda()
    steps = round(CONTACT_BLOCK_S / STEP)
    tip0, _ = dyn.frame_pose(READY)
    out = {}
    for name, tangential, want in (("contact_stuck", 3.0, STICKING),
                                   ("contact_sliding", 10.0, SLIDING)):
        surface, tau = scene.table_scene(dyn, READY, tangential)
        req = SimulationRequest(READY, None, CONTACT_BLOCK_S, STEP, "stick_slip",
                                EffortSchedule(np.zeros(1), tau[None]),
                                contact_surfaces=(surface,))
        sim = Simulator(dyn)
        ours, theirs, moved, creep, states, fallback = [], [], [], [], [], []
        for _ in range(blocks):
            if ck._KERNEL is not None:  # the same step with the Python path of the kernel
                kernel, ck._KERNEL = ck._KERNEL, None
                try:
                    start = time.perf_counter()
                    result = sim.run(req)
                    fallback.append((time.perf_counter() - start) / result.steps)
                finally:
                    ck._KERNEL = kernel
            start = time.perf_counter()
            result = sim.run(req)
            ours.append((time.perf_counter() - start) / result.steps)
            tips = np.array([dyn.frame_pose(q)[0] for q in result.positions])
            moved.append(float(np.abs(tips[:, :2] - tip0[:2]).max()))
            states.append(float((result.contacts.state[:-1, 0] == want).mean()))
            if mujoco is not None:
                model, data, idx, body = scene.mujoco_table(mujoco, scene.urdf_path(ROOT), dyn,
                                                            READY)
                data.qpos[idx] = READY
                mujoco.mj_forward(model, data)
                data.qfrc_applied[idx] = tau
                first = data.xpos[body].copy()
                start = time.perf_counter()
                for _ in range(steps):
                    mujoco.mj_step(model, data)
                theirs.append((time.perf_counter() - start) / steps)
                creep.append(float(np.linalg.norm(data.xpos[body][:2] - first[:2])))
        med = statistics.median(ours)
        row = {"per_step_us": med * 1e6, "realtime_factor": STEP / med,
               "tip_displacement_m": max(moved), "fraction_in_state": min(states)}
        if fallback:
            row["python_fallback_per_step_us"] = statistics.median(fallback) * 1e6
        if theirs:
            row["mujoco_per_step_us"] = statistics.median(theirs) * 1e6
            row["mujoco_ratio"] = med / statistics.median(theirs)
            if fallback:
                row["python_fallback_mujoco_ratio"] = statistics.median(fallback) / \
                    statistics.median(theirs)
            row["mujoco_tip_displacement_m"] = statistics.median(creep)
            row["mujoco_creep_mm_per_s"] = statistics.median(creep) / CONTACT_BLOCK_S * 1e3
        out[name] = row
    # (h) no contact within reach vs today's path
    free_dyn = load_panda(gravity=[0.0, 0.0, 0.0])
    base = request(free_dyn, "stick_slip", True, CONTACT_BLOCK_S * 4, 0.0)
    far = SimulationRequest(**{**base.__dict__, "contact_surfaces": (
        ContactSurface("floor", (0.0, 0.0, -1.0), (0.0, 0.0, 1.0), 0.5),)})
    for label, rate in (("no_contact_in_reach", 0.0), ("no_contact_in_reach_100Hz_output", 100.0)):
        today = SimulationRequest(**{**base.__dict__, "output_rate": rate})
        far_table = SimulationRequest(**{**far.__dict__, "output_rate": rate})
        pair = {"today": [], "far_table": []}
        ratios = []
        for _ in range(blocks):
            times = {}
            for key, req in (("today", today), ("far_table", far_table)):
                start = time.perf_counter()
                result = Simulator(free_dyn).run(req)
                times[key] = (time.perf_counter() - start) / result.steps
                pair[key].append(times[key])
            ratios.append(times["far_table"] / times["today"])
        out[label] = {"per_step_us": statistics.median(pair["far_table"]) * 1e6,
                      "today_per_step_us": statistics.median(pair["today"]) * 1e6,
                      "ratio": statistics.median(ratios)}
    # (i) a joint resting on a stop vs moving freely (Stepper, as armdyn_sim steps it)
    lower, upper = dyn.robot.lower_limits, dyn.robot.upper_limits
    amp = 0.05 * np.diag(dyn.mass_matrix(READY)) * OMEGA ** 2 + 1.3 * dyn.friction.breakaway
    stop = Stepper(dyn, time_step=STEP)
    stop.reset(np.clip(np.zeros(dyn.n), lower, upper))
    stop.advance(np.zeros(dyn.n), 1000)  # falls onto the stop
    free = Stepper(dyn, time_step=STEP, gravity_compensation=True)
    free.reset(READY)
    stop_t, free_t, at_stop, at_limit_free, ratios = [], [], [], [], []
    t_free = 0.0
    for _ in range(blocks):
        start = time.perf_counter()
        hits = 0
        for _ in range(steps):
            q, _, _ = stop.advance(np.zeros(dyn.n), 1)
            hits += bool(((q <= lower) | (q >= upper)).any())
        stop_t.append((time.perf_counter() - start) / steps)
        at_stop.append(hits / steps)
        start = time.perf_counter()
        hits = 0
        for _ in range(steps):
            q, _, _ = free.advance(amp * np.cos(OMEGA * t_free), 1)
            t_free += STEP
            hits += bool(((q <= lower) | (q >= upper)).any())
        free_t.append((time.perf_counter() - start) / steps)
        at_limit_free.append(hits / steps)
        ratios.append(stop_t[-1] / free_t[-1])
    out["stop_vs_free"] = {"stop_per_step_us": statistics.median(stop_t) * 1e6,
                           "free_per_step_us": statistics.median(free_t) * 1e6,
                           "ratio": statistics.median(ratios),
                           "stop_steps_with_a_joint_at_a_limit": min(at_stop),
                           "free_steps_with_a_joint_at_a_limit": max(at_limit_free)}
    return out


ISSUE_SCENES = (("drag (10,0,10) N", (10.0, 0.0, 10.0), 0.0),
                ("drag (20,0,10) N", (20.0, 0.0, 10.0), 0.0),
                ("drag (8,8,10) N", (8.0, 8.0, 10.0), 0.0),
                ("drag (-25,5,2) N", (-25.0, 5.0, 2.0), 0.0),
                ("limp fall 3 cm", None, 0.03))
VIOLENT_S = 2.0


def violent_rows(blocks: int) -> dict:
    """(j) of the module doc: the issue's scenes, their fallbacks, and MuJoCo on the first."""
    import bench_contact_scene as scene
    from armdyn_ros.core.simulation.contact import ContactSurface
    try:
        import mujoco
    except ImportError:
        mujoco = None
    dyn = load_panda()
    tip, _ = dyn.frame_pose(READY)
    out = {}
    for label, force, drop in ISSUE_SCENES:
        tau = np.zeros(dyn.n) if force is None else \
            dyn.gravity_torques(READY) - dyn.jacobian(READY)[:3].T @ np.asarray(force)
        table = ContactSurface("table", tuple(tip - [0.0, 0.0, drop]), (0.0, 0.0, 1.0), 0.5)
        req = SimulationRequest(READY, None, VIOLENT_S, STEP, "stick_slip",
                                EffortSchedule(np.zeros(1), tau[None]),
                                contact_surfaces=(table,))
        ours, theirs = [], []
        for _ in range(blocks if label == ISSUE_SCENES[0][0] else 1):
            start = time.perf_counter()
            result = Simulator(dyn).run(req)
            ours.append((time.perf_counter() - start) / result.steps)
            if mujoco is not None and label == ISSUE_SCENES[0][0]:
                model, data, idx, _ = scene.mujoco_table(mujoco, scene.urdf_path(ROOT), dyn,
                                                         READY)
                data.qpos[idx] = READY
                mujoco.mj_forward(model, data)
                data.qfrc_applied[idx] = tau
                start = time.perf_counter()
                for _ in range(result.steps):
                    mujoco.mj_step(model, data)
                theirs.append((time.perf_counter() - start) / result.steps)
        solver = getattr(result, "solver", None)
        row = {"per_step_us": statistics.median(ours) * 1e6, "steps": result.steps,
               "fallbacks": None if solver is None else solver.fallbacks,
               "recovered": None if solver is None else solver.recovered,
               "max_residual": None if solver is None else solver.max_residual,
               "min_gap_m": float(result.contacts.gap.min())}
        if theirs:
            row["mujoco_per_step_us"] = statistics.median(theirs) * 1e6
            row["mujoco_ratio"] = statistics.median(ours) / statistics.median(theirs)
        out[label] = row
    return out


def print_violent_rows(rows: dict) -> None:
    print(f"violent scenes (the issue's): Panda, {VIOLENT_S:g} s of {STEP * 1e3:g} ms steps")
    print(f"{'scene':20s} {'us/step':>8s} {'MuJoCo us':>10s} {'/MuJoCo':>8s} {'fallbacks':>9s} "
          f"{'recovered':>9s} {'min gap (m)':>12s}")
    for label, r in rows.items():
        mj = r.get('mujoco_per_step_us', float('nan'))
        print(f"{label:20s} {r['per_step_us']:8.2f} {mj:10.2f} "
              f"{r.get('mujoco_ratio', float('nan')):8.2f} {str(r['fallbacks']):>9s} "
              f"{str(r['recovered']):>9s} {r['min_gap_m']:12.3e}")


def baseline_package(baseline: str):
    """The baseline tree's ``armdyn_ros.core`` importable beside this one, as
    ``armdyn_base.core`` (a copy under /tmp with its compiled kernels; the core only
    names its own package in its kernels' dotted names).  Returns the core module."""
    import importlib
    import shutil
    import tempfile
    src = os.path.join(os.path.abspath(baseline), "armdyn_ros")
    root = tempfile.mkdtemp(prefix="armdyn_base_")
    dst = os.path.join(root, "armdyn_base")
    os.makedirs(dst)
    shutil.copy(os.path.join(src, "__init__.py"), dst)
    shutil.copytree(os.path.join(src, "core"), os.path.join(dst, "core"))
    for folder, _, files in os.walk(os.path.join(dst, "core")):
        for name in files:
            if name.endswith(".py"):
                path = os.path.join(folder, name)
                with open(path, encoding="utf-8") as handle:
                    text = handle.read()
                with open(path, "w", encoding="utf-8") as handle:
                    handle.write(text.replace('"armdyn_ros.core.', '"armdyn_base.core.'))
    sys.path.insert(0, root)
    return importlib.import_module("armdyn_base.core")


def ab_rows(baseline: str, blocks: int, seconds: float) -> dict:
    """This tree vs ``baseline`` in this process (module doc): per case and block each
    tree's run in turn, alternating which goes first; per case the median over blocks
    of the ratio this / baseline."""
    import importlib
    trees = {"this": importlib.import_module("armdyn_ros.core"),
             "baseline": baseline_package(baseline)}
    plans = {}
    for key, core in trees.items():
        sim_mod = importlib.import_module(core.__name__ + ".simulation.simulator")
        contact_mod = importlib.import_module(core.__name__ + ".simulation.contact")
        with open(os.path.join(CONFIG, "panda.yaml"), encoding="utf-8") as handle:
            params = yaml.safe_load(handle)["/**"]["ros__parameters"]
        robot = core.RobotModel.from_urdf_file(os.path.join(CONFIG, params["urdf_path"]))
        table = params["friction"]
        friction = core.FrictionModel(**{name: [float(table[j][name]) for j in robot.joint_names]
                                         for name in core.FrictionModel.FIELDS})
        floating = core.Dynamics(robot, gravity=[0.0, 0.0, 0.0], friction=friction)
        real = core.Dynamics(core.RobotModel.from_urdf_file(
            os.path.join(CONFIG, params["urdf_path"])), gravity=params["gravity"],
            friction=friction)
        times = np.arange(0.0, seconds, STEP)
        cases = {}
        for name, integ, fric, every, _ in CASES:
            compensate = name == "stick_slip_friction_gravity_compensation"
            dyn = real if compensate else floating
            amp = 0.05 * np.diag(dyn.mass_matrix(READY)) * OMEGA ** 2
            if fric:
                amp = amp + 1.3 * dyn.friction.breakaway
            req = sim_mod.SimulationRequest(
                READY, None, seconds, STEP, integ,
                sim_mod.EffortSchedule(times, amp * np.cos(OMEGA * times[:, None])),
                include_friction=fric, gravity_compensation=compensate,
                output_rate=0.0 if every else 100.0)
            cases[name] = (sim_mod.Simulator(dyn), req)
        sim, req = cases["stick_slip_friction"]
        far = sim_mod.SimulationRequest(**{**req.__dict__, "contact_surfaces": (
            contact_mod.ContactSurface("floor", (0.0, 0.0, -1.0), (0.0, 0.0, 1.0), 0.5),)})
        cases["no_contact_in_reach"] = (sim_mod.Simulator(floating), far)
        plans[key] = cases
    samples = {name: {"this": [], "baseline": []} for name in plans["this"]}
    for block in range(blocks):
        order = ("this", "baseline") if block % 2 == 0 else ("baseline", "this")
        for name in samples:
            for key in order:
                sim, req = plans[key][name]
                if block == 0:
                    sim.run(req)  # warm: caches, the kernels' first calls
                start = time.perf_counter()
                result = sim.run(req)
                samples[name][key].append((time.perf_counter() - start) / result.steps * 1e6)
    out = {}
    for name, pair in samples.items():
        ratios = [a / b for a, b in zip(pair["this"], pair["baseline"])]
        out[name] = {"this_us": statistics.median(pair["this"]),
                     "baseline_us": statistics.median(pair["baseline"]),
                     "ratio": statistics.median(ratios)}
    return out


def print_ab_rows(rows: dict, baseline: str) -> None:
    print(f"A/B: this tree vs {baseline} (median over blocks of the per-block ratio; "
          "target within ±10 %)")
    for name, r in rows.items():
        print(f"{name:42s} {r['this_us']:8.2f} us vs {r['baseline_us']:8.2f} us: "
              f"ratio {r['ratio']:.3f}")


def print_contact_rows(rows: dict) -> None:
    print(f"contact rows: Panda, {CONTACT_BLOCK_S * 1e3:g} ms blocks of {STEP * 1e3:g} ms steps")
    print(f"{'case':22s} {'us/step':>8s} {'x real time':>12s} {'MuJoCo us':>10s} "
          f"{'/MuJoCo':>8s} {'tip moved (m)':>14s} {'MuJoCo tip (m)':>15s} {'in state':>9s}")
    for name in ("contact_stuck", "contact_sliding"):
        r = rows[name]
        print(f"{name:22s} {r['per_step_us']:8.2f} {r['realtime_factor']:12.1f} "
              f"{r.get('mujoco_per_step_us', float('nan')):10.2f} "
              f"{r.get('mujoco_ratio', float('nan')):8.2f} {r['tip_displacement_m']:14.3e} "
              f"{r.get('mujoco_tip_displacement_m', float('nan')):15.3e} "
              f"{r['fraction_in_state']:9.0%}")
    for name in ("contact_stuck", "contact_sliding"):
        r = rows[name]
        if "python_fallback_per_step_us" in r:
            print(f"{name + ', Python fallback':22s} {r['python_fallback_per_step_us']:8.2f} "
                  f"{STEP * 1e6 / r['python_fallback_per_step_us']:12.1f} "
                  f"{r.get('mujoco_per_step_us', float('nan')):10.2f} "
                  f"{r.get('python_fallback_mujoco_ratio', float('nan')):8.2f}")
    if "mujoco_creep_mm_per_s" in rows["contact_stuck"]:
        print(f"MuJoCo creep while it should stick: "
              f"{rows['contact_stuck']['mujoco_creep_mm_per_s']:.3f} mm/s; ours: "
              f"{rows['contact_stuck']['tip_displacement_m']:.1e} m")
    for label, what in (("no_contact_in_reach", "output every step"),
                        ("no_contact_in_reach_100Hz_output", "output at 100 Hz")):
        r = rows[label]
        print(f"no contact in reach (table 1 m below), {what}: {r['per_step_us']:.2f} us/step "
              f"vs today's path {r['today_per_step_us']:.2f}: ratio {r['ratio']:.3f} "
              "(target within ±10 %)")
    r = rows["stop_vs_free"]
    print(f"resting on a joint stop {r['stop_per_step_us']:.2f} us/step "
          f"({r['stop_steps_with_a_joint_at_a_limit']:.0%} of steps at a limit) vs moving "
          f"freely {r['free_per_step_us']:.2f} ({r['free_steps_with_a_joint_at_a_limit']:.0%}): "
          f"ratio {r['ratio']:.2f} (target <= 1.5)")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--json", help="write the figures to this file")
    parser.add_argument("--blocks", type=int, default=9)
    parser.add_argument("--seconds", type=float, default=1.0, help="simulated seconds per block")
    parser.add_argument("--contact-only", action="store_true",
                        help="only the contact and stop rows (f)-(j)")
    parser.add_argument("--baseline", metavar="DIR",
                        help="A/B of the no-contact cases against the tree DIR (module doc)")
    args = parser.parse_args(argv)
    if args.baseline:
        rows = ab_rows(args.baseline, args.blocks, args.seconds)
        print_ab_rows(rows, args.baseline)
        if args.json:
            with open(args.json, "w", encoding="utf-8") as handle:
                json.dump({"ab": rows, "baseline": args.baseline}, handle, indent=2)
        return 0
    if args.contact_only:
        rows = contact_rows(args.blocks)
        print_contact_rows(rows)
        violent = violent_rows(args.blocks)
        print_violent_rows(violent)
        if args.json:
            with open(args.json, "w", encoding="utf-8") as handle:
                json.dump({"contact": rows, "violent": violent, "targets": TARGETS}, handle,
                          indent=2)
        return 0
    dyn = load_panda(gravity=[0.0, 0.0, 0.0])
    sims = {name: Simulator(dyn) for name, *_ in CASES}
    requests = {name: request(dyn, integ, fric, args.seconds, 0.0 if every else 100.0)
                for name, integ, fric, every, _ in CASES}
    compensated = "stick_slip_friction_gravity_compensation"
    sims[compensated] = Simulator(load_panda())
    requests[compensated] = request(sims[compensated].dynamics, "stick_slip", True, args.seconds,
                                    0.0, compensate=True)
    sim = sims["rk4_frictionless"]
    steps = sim.validate(requests["rk4_frictionless"])
    wall = {name: [] for name, *_ in CASES}
    ratio = {name: [] for name, *_ in CASES}
    floor_us = {1: [], 4: []}
    stats = {}
    for _ in range(args.blocks):
        for name, _, _, _, calls in CASES:
            start = time.perf_counter()
            result = sims[name].run(requests[name])
            elapsed = (time.perf_counter() - start) / result.steps
            floor = floor_loop(dyn, calls * steps) / steps  # right after, same machine state
            wall[name].append(elapsed)
            ratio[name].append(elapsed / floor)
            floor_us[calls].append(floor)
            stuck = (result.velocities == 0.0).any(axis=1).mean()
            at_limit = ((result.positions <= dyn.robot.lower_limits)
                        | (result.positions >= dyn.robot.upper_limits)).any(axis=1).mean()
            stats[name] = {"samples_with_a_stuck_joint": float(stuck),
                           "samples_at_a_limit": float(at_limit)}
    refused = []
    huge = SimulationRequest(READY, None, 1e6, STEP)  # 1e9 steps
    for _ in range(5):
        start = time.perf_counter()
        try:
            sim.validate(huge)
        except ValueError:
            refused.append(time.perf_counter() - start)
    med = {name: statistics.median(values) for name, values in wall.items()}
    report = {
        "machine": platform.platform(), "python": platform.python_version(),
        "pinocchio": pin.__version__, "numpy": np.__version__, "blocks": args.blocks,
        "steps_per_block": steps, "time_step_s": STEP,
        "per_step_us": {k: v * 1e6 for k, v in med.items()},
        "realtime_factor": {k: STEP / v for k, v in med.items()},
        "floor_ratio_median_of_blocks": {k: statistics.median(v) for k, v in ratio.items()},
        "floor_per_step_us": {f"{k}_aba": statistics.median(v) * 1e6 for k, v in floor_us.items()},
        "refuse_1e9_steps_ms": statistics.median(refused) * 1e3,
        "stats": stats, "targets": TARGETS,
    }
    print(f"Panda, {steps} steps of {STEP * 1e3:g} ms per block, {args.blocks} blocks; "
          "output every step unless marked 100Hz")
    print(f"{'case':42s} {'us/step':>8s} {'x real time':>12s} {'floor (aba/step)':>17s} "
          f"{'ratio':>6s}")
    for name, _, _, _, calls in CASES:
        print(f"{name:42s} {report['per_step_us'][name]:8.2f} "
              f"{report['realtime_factor'][name]:12.1f} {calls:17d} "
              f"{report['floor_ratio_median_of_blocks'][name]:6.2f}")
    print("floor per step (us): " + ", ".join(
        f"{k} {v:.2f}" for k, v in report["floor_per_step_us"].items()))
    print(f"stick_slip_friction: {stats['stick_slip_friction']['samples_with_a_stuck_joint']:.0%}"
          " of the samples have a stuck joint; no sample at a joint limit: "
          f"{all(v['samples_at_a_limit'] == 0 for v in stats.values())}")
    print(f"1e9-step request refused in {report['refuse_1e9_steps_ms']:.3f} ms")
    print(f"targets: stick_slip_friction >= {TARGETS['stick_slip_realtime_factor']:g}x real "
          f"time (got {report['realtime_factor']['stick_slip_friction']:.1f}x); rk4 <= "
          f"{TARGETS['rk4_floor_ratio']:g}x its floor (got "
          f"{report['floor_ratio_median_of_blocks']['rk4_frictionless']:.2f}x)")
    report["contact"] = contact_rows(args.blocks)
    print_contact_rows(report["contact"])
    report["violent"] = violent_rows(args.blocks)
    print_violent_rows(report["violent"])
    if args.json:
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump(report, handle, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
