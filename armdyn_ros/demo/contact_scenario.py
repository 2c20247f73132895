"""``armdyn_demo --scenario contact``: the Panda's flange pressed on a table and dragged across it.

What runs: the real ``armdyn_node`` executable (a subprocess, in a unique
namespace ``/demo_contact_<pid>``), started as a user would with
``--params-file config/panda.yaml --params-file config/panda_table.yaml``
(the table: ``contact.surfaces: [table]``, 0.59 m above the base, μ = 0.5,
touched by ``panda_link8``).  This process sends one goal to its
``~/simulate`` action with empty ``contact_surfaces``/``contact_frames``, so
the node's ``contact.*`` parameters apply:

* start: Franka's ready pose at rest, the flange 0.28 mm above the table;
* input: gravity compensation on, plus τ(t) = −J(q₀)ᵀ f(t) with f the force
  the table must supply to hold the flange: f_n = 10 N pressing, and f_t(t)
  along +x (the arm drags the flange towards −x) that rests at 0, ramps to
  7.5 N, holds, and ramps back to 0 (the joint friction of the YAML, coupled
  through M, helps the table hold, so the flange breaks away above μ f_n);
* ``stick_slip`` at 1 ms, output at 200 Hz.

The figure (``contact.png`` in ``--output``) shows the reported normal and
tangential force, the cone ratio |f_t|/(μ f_n) (1 while sliding), the flange
path on the table, and the stick and slide intervals shaded, all from the
action's ContactArray[] result; ``contact_summary.json`` has the numbers.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np
import rclpy
from armdyn_interfaces.action import Simulate
from builtin_interfaces.msg import Duration
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectoryPoint

from ..core.settings import settings_from_parameters
from ..ros.config import config_folder, read_params_file
from . import plots

READY = (0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398)
NORMAL = 10.0       # N, pressing
DRAG = 7.5          # N, peak tangential pull
#: (time s, drag fraction) corners of the drag profile, linear in between
PROFILE = ((0.0, 0.0), (0.3, 0.0), (1.3, 1.0), (1.5, 1.0), (2.0, 0.4), (2.6, 0.0), (3.2, 0.0))
DURATION = 3.2
INPUT_STEP = 0.005  # s between effort_input points
OUTPUT_RATE = 200.0
SERVER_TIMEOUT = 60.0
RESULT_TIMEOUT = 300.0


def _duration(t: float) -> Duration:
    ns = int(round(t * 1e9))
    return Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def drag(t: np.ndarray) -> np.ndarray:
    """The tangential force f_t(t) (N) the input asks of the table."""
    corners = np.array(PROFILE)
    return DRAG * np.interp(t, corners[:, 0], corners[:, 1])


def goal(bundled: plots.Bundled) -> tuple[Simulate.Goal, np.ndarray, np.ndarray]:
    """(goal, input times, demanded contact forces (k, 3)) of the scenario."""
    dyn, names = bundled.dynamics, bundled.robot.joint_names
    q0 = np.array(READY)
    times = np.arange(0.0, DURATION, INPUT_STEP)
    forces = np.column_stack([drag(times), np.zeros_like(times), np.full_like(times, NORMAL)])
    jt = dyn.jacobian(q0)[:3].T
    efforts = -forces @ jt.T
    g = Simulate.Goal()
    g.initial_state = JointState(name=list(names), position=list(READY),
                                 velocity=[0.0] * len(names))
    g.effort_input.joint_names = list(names)
    g.effort_input.points = [JointTrajectoryPoint(effort=e.tolist(), time_from_start=_duration(t))
                             for t, e in zip(times.tolist(), efforts)]
    g.duration = _duration(DURATION)
    g.integrator = "stick_slip"
    g.include_friction = True
    g.gravity_compensation = True
    g.output_rate = OUTPUT_RATE
    return g, times, forces


def simulate(namespace: str, g: Simulate.Goal, stop) -> Simulate.Result:
    """Send ``g`` to ``<namespace>/armdyn/simulate`` and wait for the result."""
    context = rclpy.Context()
    rclpy.init(args=["armdyn_demo_contact"], context=context,
               signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("armdyn_demo_contact", namespace=namespace, context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        client = ActionClient(node, Simulate, f"{namespace}/armdyn/simulate")
        deadline = time.monotonic() + SERVER_TIMEOUT
        while not client.server_is_ready():
            if time.monotonic() > deadline or stop():
                raise RuntimeError(f"no {namespace}/armdyn/simulate action server after "
                                   f"{SERVER_TIMEOUT:g} s")
            executor.spin_once(timeout_sec=0.05)
        sent = client.send_goal_async(g)
        deadline = time.monotonic() + RESULT_TIMEOUT
        while not sent.done():
            executor.spin_once(timeout_sec=0.05)
        handle = sent.result()
        if not handle.accepted:
            raise RuntimeError("the simulate goal was rejected")
        result = handle.get_result_async()
        while not result.done():
            if time.monotonic() > deadline or stop():
                handle.cancel_goal_async()
                raise RuntimeError("no simulation result in time (or stopped)")
            executor.spin_once(timeout_sec=0.05)
        return result.result().result
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def contact_series(result: Simulate.Result) -> dict[str, np.ndarray]:
    """Times, positions and the single pair's state/force/position/gap of the result."""
    pts = result.trajectory.points
    arrays = result.contacts
    return {
        "t": np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in pts]),
        "q": np.array([list(p.positions) for p in pts]),
        "state": np.array([a.contacts[0].state for a in arrays]),
        "force": np.array([[a.contacts[0].force.x, a.contacts[0].force.y, a.contacts[0].force.z]
                           for a in arrays]),
        "position": np.array([[a.contacts[0].position.x, a.contacts[0].position.y,
                               a.contacts[0].position.z] for a in arrays]),
        "gap": np.array([a.contacts[0].gap for a in arrays]),
        "pair": (arrays[0].contacts[0].frame, arrays[0].contacts[0].surface),
    }


def table_bundle() -> tuple[plots.Bundled, Path, float]:
    """The Panda with the overlay's settings: (bundled, overlay path, table μ)."""
    folder = config_folder()
    bundled = plots.load_bundled("panda", folder)
    overlay = Path(folder) / "panda_table.yaml"
    extra = read_params_file(overlay).parameters
    settings = settings_from_parameters({**bundled.params, **extra}, bundled.robot)
    (surface,) = settings.contact_surfaces
    return bundled, overlay, surface.friction


def run(out: Path, make_plots: bool, start_child, say, stop) -> int:
    """The scenario (module doc); ``start_child(name, argv, log)`` starts an executable."""
    bundled, overlay, mu = table_bundle()
    namespace = f"/demo_contact_{os.getpid()}"
    ros = ["--ros-args", "--params-file", str(bundled.yaml_path), "--params-file", str(overlay),
           "-r", f"__ns:={namespace}"]
    say(f"contact scenario: Panda on a table (μ = {mu:g}), namespace {namespace}, params "
        f"{bundled.yaml_path} + {overlay}")
    child = start_child("armdyn_node", ros, out / "armdyn_node.log")
    try:
        g, times, demanded = goal(bundled)
        say(f"~/simulate: {DURATION:g} s pressed with {NORMAL:g} N, dragged towards −x with up "
            f"to {DRAG:g} N (contact from the node's contact.* parameters)")
        started = time.monotonic()
        result = simulate(namespace, g, stop)
        if not result.success:
            raise RuntimeError(f"the node answered: {result.message}")
        say(f"simulated in {time.monotonic() - started:.2f} s wall time")
    finally:
        rc = child.stop()
        if rc not in (0, None):
            say(f"armdyn_node exited with code {rc} (log: {child.log_path})")
    s = contact_series(result)
    tip = np.array([bundled.dynamics.frame_pose(q)[0] for q in s["q"]])
    fn = s["force"][:, 2]
    ft = np.hypot(s["force"][:, 0], s["force"][:, 1])
    sliding = s["state"] == 2
    summary = {
        "scenario": "contact", "pair": list(s["pair"]), "mu": mu,
        "samples": int(s["t"].size),
        "sticking_s": float(np.sum(s["state"] == 1) / OUTPUT_RATE),
        "sliding_s": float(np.sum(sliding) / OUTPUT_RATE),
        "max_cone_ratio": float(np.max(ft / np.maximum(mu * fn, 1e-12))),
        "cone_ratio_while_sliding": [float(x) for x in
                                     (ft[sliding] / (mu * fn[sliding]))[[0, -1]]]
        if sliding.any() else [],
        "min_gap_m": float(s["gap"].min()),
        "slid_m": float(np.linalg.norm(tip[-1, :2] - tip[0, :2])),
        "files": [],
    }
    if make_plots:
        path = plots.contact_figure(out / "contact.png", s["t"], s["force"], s["state"], tip,
                                    s["gap"], mu, times, demanded, s["pair"])
        summary["files"].append(path.name)
    with open(out / "contact_summary.json", "w", encoding="utf-8") as handle:
        json.dump(summary, handle, indent=2)
    summary["files"].append("contact_summary.json")
    say(f"sticking {summary['sticking_s']:.2f} s, sliding {summary['sliding_s']:.2f} s, "
        f"max |f_t|/(μ f_n) = {summary['max_cone_ratio']:.6f}, flange slid "
        f"{1e3 * summary['slid_m']:.1f} mm, min gap {summary['min_gap_m']:.2g} m")
    for name in summary["files"]:
        say(f"wrote {out / name}")
    return 0
