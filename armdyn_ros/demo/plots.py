"""The demo's figures (PNG files), drawn from core computations; no ROS.

Every function takes numpy arrays (SI units: s, rad, rad/s, N·m, N, kg; joint
vectors in ``RobotModel.joint_names`` order, Cartesian vectors in the base
frame) and writes one PNG.  Matplotlib is used through ``Figure`` objects and
its Agg canvas only (no pyplot, no display, no global backend switch), so the
module is safe to import anywhere.

* ``torque_parts_figure``  τ split into M q̈, C q̇, G, F (``Dynamics.torque_terms``)
  with the node's published τ overlaid;
* ``base_wrench_figure``   the robot-on-mount wrench over time and
  ``manipulability_figure`` (kinematic and dynamic indices over time), from
  ``armdyn_ros.figures.time_series`` (shared with the recordings);
* ``ellipsoids_figure``    velocity, acceleration and inertia ellipsoids at a
  few poses in 3-D, with the hardest-to-accelerate direction as an arrow;
* ``stick_slip_figure``    a forward simulation with set-valued friction and
  its stuck phases shaded (``stick_slip_simulation`` runs it);
* ``friction_curves_figure`` F(q̇) of the friction model (the figure of docs/conventions.md);
* ``contact_figure``       a contact pair's forces, cone ratio and tip path, stick and
  slide shaded (``armdyn_demo --scenario contact``, docs/contact.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from ..core import AccelerationEstimator, Dynamics, FrictionModel, RobotModel
from ..core.settings import settings_from_parameters
from ..core.simulation.simulator import EffortSchedule, SimulationRequest, SimulationResult, Simulator
from ..ros.config import config_folder, read_params_file
from ..figures.time_series import (DPI, base_wrench_figure, finish_joint_grid, joint_grid,
                                   manipulability_figure, runs as _runs, save as _save,
                                   shade as _shade)

PART_COLORS = {"inertial": "tab:blue", "coriolis": "tab:orange", "gravity": "tab:green",
               "friction": "tab:red"}
PART_LABELS = {"inertial": "inertial M(q)q̈", "coriolis": "Coriolis C(q,q̇)q̇",
               "gravity": "gravity G(q)", "friction": "friction F(q̇)"}
ELLIPSOID_STYLE = {  # name: (colour, label, unit of a semi-axis)
    "velocity": ("tab:blue", "velocity  Jv Jvᵀ", "m/s per rad/s"),
    "acceleration": ("tab:orange", "acceleration  Jv M⁻¹M⁻ᵀ Jvᵀ", "m/s² per N·m"),
    "inertia": ("tab:green", "inertia  Mx = (Jv M⁻¹ Jvᵀ)⁻¹", "√kg"),
}
#: largest drawn semi-axis of each kind of ellipsoid in the 3-D figure, m
ELLIPSOID_SIZE = 0.2


# ------------------------------------------------------------------ robots


@dataclass
class Bundled:
    """A robot of ``config/``: its YAML parameters (flat dotted names), model and dynamics (YAML friction)."""

    name: str
    params: dict
    robot: RobotModel
    dynamics: Dynamics
    yaml_path: Path


def load_bundled(name: str, folder: Path | None = None) -> Bundled:
    """``<folder>/<name>.yaml`` (default: the package config folder) and its URDF as core
    objects, with the settings the node builds from the same file (``core.settings``)."""
    path = Path(folder or config_folder()) / f"{name}.yaml"
    yaml_file = read_params_file(path)
    params = yaml_file.parameters
    robot = RobotModel.from_urdf_file(yaml_file.urdf_path(),
                                      base_frame=params.get("base_frame") or None,
                                      tip_frame=params.get("tip_frame") or None,
                                      joints=list(params.get("joints") or []) or None)
    settings = settings_from_parameters(params, robot)
    dyn = Dynamics(robot, gravity=settings.gravity, payload=settings.payload,
                   friction=settings.friction)
    return Bundled(name, params, robot, dyn, path)


def estimate_accelerations(stamps: np.ndarray, velocities: np.ndarray,
                           cutoff_hz: float) -> np.ndarray:
    """q̈ (k, n) as the node estimates it (``AccelerationEstimator``) from a joint-state stream."""
    est = AccelerationEstimator(velocities.shape[1], cutoff_hz)
    return np.array([est.update(v, float(t)).copy() for t, v in zip(stamps, velocities)])


def torque_parts(dynamics: Dynamics, q: np.ndarray, qd: np.ndarray,
                 qdd: np.ndarray) -> dict[str, np.ndarray]:
    """{inertial, coriolis, gravity, friction, total}: (k, n) arrays from ``Dynamics.torque_terms``."""
    terms = [dynamics.torque_terms(a, b, c) for a, b, c in zip(q, qd, qdd)]
    return {name: np.array([getattr(t, name) for t in terms])
            for name in ("inertial", "coriolis", "gravity", "friction", "total")}


def joint_origins(dynamics: Dynamics, q: np.ndarray) -> np.ndarray:
    """(n + 2, 3) base origin, every joint origin and the tip, base frame (m): the arm as a polyline."""
    points = [np.zeros(3)]
    for name in dynamics.robot.joint_names:
        points.append(dynamics.frame_pose(q, name)[0])
    points.append(dynamics.frame_pose(q)[0])
    return np.array(points)


# ------------------------------------------------------------------ figures


def torque_parts_figure(path, t: np.ndarray, parts: dict, joint_names: list[str],
                        node_t: np.ndarray | None = None, node_tau: np.ndarray | None = None,
                        title: str = "Joint torques along the trajectory",
                        note: str = "") -> Path:
    """(1) Each joint's τ split into inertial, Coriolis, gravity and friction parts (N·m).

    ``parts`` as from ``torque_parts`` at times ``t`` (s); the node's published
    τ (``node_t``, ``node_tau`` (k, n)) is overlaid on the sum of the parts.
    """
    fig, axes, cols = joint_grid(len(joint_names))
    for j, ax in enumerate(axes):
        for name, color in PART_COLORS.items():
            ax.plot(t, parts[name][:, j], color=color, lw=1.2, label=PART_LABELS[name])
        ax.plot(t, parts["total"][:, j], color="black", lw=2.0, label="sum of the parts")
        if node_tau is not None and len(node_t):
            ax.plot(node_t, node_tau[:, j], color="magenta", lw=1.0, ls=(0, (3, 2)),
                    label="armdyn_node ~/joint_torques")
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.set_title(joint_names[j], fontsize=10, loc="left")
        ax.set_ylabel("τ [N·m]")
        ax.grid(alpha=0.3)
    finish_joint_grid(fig, axes, cols, "time [s]")
    fig.suptitle(title + "  —  τ = M(q)q̈ + C(q,q̇)q̇ + G(q) + F(q̇)" + (f"\n{note}" if note else ""),
                 fontsize=12)
    return _save(fig, path)


def _ellipsoid_surface(center, axes, semi, count: int = 24):
    u = np.linspace(0.0, 2.0 * np.pi, count)
    v = np.linspace(0.0, np.pi, count // 2)
    sphere = np.stack([np.outer(np.cos(u), np.sin(v)), np.outer(np.sin(u), np.sin(v)),
                       np.outer(np.ones_like(u), np.cos(v))])
    pts = np.einsum("ij,jkl->ikl", axes * semi, sphere)
    return [pts[i] + center[i] for i in range(3)]


def ellipsoids_figure(path, dynamics: Dynamics, poses: list[np.ndarray],
                      labels: list[str] | None = None,
                      title: str = "Manipulability ellipsoids at the tip") -> Path:
    """(4) The three ellipsoids (rows) at each pose (columns) in 3-D, arm as a polyline.

    Semi-axes are √eigenvalues; each kind of ellipsoid is scaled by one factor
    for all poses (its largest semi-axis over the poses is drawn
    ``ELLIPSOID_SIZE`` m), so sizes compare between poses; the row title gives
    the scale.  The red arrow is the acceleration ellipsoid's smallest axis:
    the direction in which the tip is hardest to accelerate.
    """
    results = [dynamics.manipulability(q) for q in poses]
    scale = {}
    for kind in ELLIPSOID_STYLE:
        largest = max(math.sqrt(max(float(getattr(r, kind).eigenvalues[-1]), 0.0)) for r in results)
        scale[kind] = ELLIPSOID_SIZE / largest if largest > 0 else 1.0
    arms = [joint_origins(dynamics, q) for q in poses]
    allpts = np.concatenate(arms + [r.tip_position[None] + s * ELLIPSOID_SIZE
                                    for r in results for s in (-1, 1)])
    center = 0.5 * (allpts.max(axis=0) + allpts.min(axis=0))
    half = 0.5 * float(np.max(allpts.max(axis=0) - allpts.min(axis=0)))
    meaning = {"velocity": "tip velocity per unit joint speed ‖q̇‖ = 1 rad/s",
               "acceleration": "tip acceleration per unit joint torque ‖τ‖ = 1 N·m "
                               "(red arrow: hardest direction to accelerate)",
               "inertia": "mass the tip feels when pushed in each direction"}
    fig = Figure(figsize=(4.0 * len(poses), 10.2), layout="constrained")
    rows = fig.subfigures(len(ELLIPSOID_STYLE), 1)
    for row, (kind, (color, label, unit)) in zip(rows, ELLIPSOID_STYLE.items()):
        row.suptitle(f"{label}: {meaning[kind]}   (drawn: {ELLIPSOID_SIZE:.2f} m = "
                     f"{ELLIPSOID_SIZE / scale[kind]:.3g} {unit})", fontsize=10.5, color=color)
        for p, (res, arm) in enumerate(zip(results, arms)):
            ax = row.add_subplot(1, len(poses), p + 1, projection="3d")
            ax.plot(arm[:, 0], arm[:, 1], arm[:, 2], color="0.3", lw=2.5, marker="o", ms=3.5,
                    mfc="white")
            ell = getattr(res, kind)
            tip = res.tip_position
            semi = np.maximum(np.sqrt(np.maximum(ell.eigenvalues, 0.0)) * scale[kind], 0.004)
            x, y, z = _ellipsoid_surface(tip, ell.axes, semi)
            ax.plot_surface(x, y, z, color=color, alpha=0.25, linewidth=0, shade=True)
            ax.plot_wireframe(x, y, z, color=color, alpha=0.6, linewidth=0.4, rstride=2,
                              cstride=3)
            if kind == "acceleration":
                hard = res.hardest_direction * 1.6 * ELLIPSOID_SIZE
                ax.quiver(*tip, *hard, color="red", lw=2.0, arrow_length_ratio=0.25)
                ax.quiver(*tip, *(-hard), color="red", lw=2.0, arrow_length_ratio=0.25)
            ax.set_xlim(center[0] - half, center[0] + half)
            ax.set_ylim(center[1] - half, center[1] + half)
            ax.set_zlim(center[2] - half, center[2] + half)
            ax.set_box_aspect((1, 1, 1), zoom=1.05)
            for axis, name in ((ax.xaxis, "x"), (ax.yaxis, "y"), (ax.zaxis, "z")):
                axis.set_major_locator(MaxNLocator(4))
                axis.set_label_text(f"{name} [m]", fontsize=8)
                axis.labelpad = -4
            ax.tick_params(labelsize=7, pad=-2)
            ax.view_init(elev=20, azim=-55)
            name = labels[p] if labels else f"pose {p + 1}"
            value = {"velocity": f"kinematic index {res.kinematic_index:.4f} m³/rad³",
                     "acceleration": f"dynamic index {res.dynamic_index:.3g} (m/s² per N·m)³",
                     "inertia": "λ = " + ", ".join(f"{v:.3g}" for v in ell.eigenvalues) + " kg"}
            ax.set_title(f"{name}\n{value[kind]}", fontsize=9)
    fig.suptitle(title + " (semi-axes √λ, translational Jacobian rows Jv, base frame; "
                 "grey: the arm's joint origins)", fontsize=12)
    return _save(fig, path)


def stick_slip_simulation(bundled: Bundled, joint: str = "shoulder_pan_joint",
                          amplitude: float = 6.5, frequency: float = 0.3,
                          duration: float = 5.0, positions=None) -> SimulationResult:
    """Forward simulation (``stick_slip``) of ``bundled`` with a sine torque on one joint.

    The other joints get no input; gravity compensation is on, so they stay
    stuck by static friction.  ``amplitude`` N·m above the joint's breakaway
    friction makes it stick, slip and stick again each half period.
    """
    robot = bundled.robot
    n = robot.n
    times = np.arange(0.0, duration, 0.002)
    efforts = np.zeros((times.size, n))
    efforts[:, robot.joint_names.index(joint)] = amplitude * np.sin(2 * np.pi * frequency * times)
    if positions is None:
        positions = np.clip(np.zeros(n), robot.lower_limits, robot.upper_limits)
    request = SimulationRequest(positions=np.asarray(positions, dtype=float), duration=duration,
                                time_step=0.001, integrator="stick_slip",
                                efforts=EffortSchedule(times, efforts), include_friction=True,
                                gravity_compensation=True, output_rate=0.0)
    return Simulator(bundled.dynamics).run(request)


def stuck_intervals(t: np.ndarray, velocity: np.ndarray) -> list[tuple[float, float]]:
    """(start, end) times (s) of the runs where ``velocity`` is exactly 0."""
    return [(float(t[a]), float(t[b])) for a, b in _runs(velocity == 0.0)]


def stick_slip_figure(path, result: SimulationResult, joint_names: list[str], joint: str,
                      friction: FrictionModel, robot_name: str = "") -> Path:
    """(5) Input torque, realised friction, velocity and position of ``joint``; stuck phases shaded.

    Stuck = velocity exactly 0.0 in the simulation output (the ``stick_slip``
    integrator holds a joint at rest bit for bit while the torque needed to
    hold it is within the breakaway friction Fs).
    """
    j = joint_names.index(joint)
    t = result.times
    vel = result.velocities[:, j]
    stuck = vel == 0.0
    fs, fc = float(friction.breakaway[j]), float(friction.coulomb[j])
    fig = Figure(figsize=(12, 7.4), layout="constrained")
    ax_t, ax_v, ax_q = fig.subplots(3, 1, sharex=True)
    for ax in (ax_t, ax_v, ax_q):
        _shade(ax, t, stuck, "#d9d9d9", "stuck (q̇ = 0 exactly)")
        ax.grid(alpha=0.3)
    ax_t.plot(t, result.motor_efforts[:, j], color="tab:blue", lw=1.6, label="motor torque input")
    ax_t.plot(t, result.friction[:, j], color="tab:red", lw=1.4,
              label="friction torque realised (holding force when stuck)")
    for sign in (1, -1):
        ax_t.axhline(sign * fs, color="tab:red", ls="--", lw=0.9,
                     label=f"±Fs = ±{fs:g} N·m (breakaway)" if sign > 0 else None)
        ax_t.axhline(sign * fc, color="tab:red", ls=":", lw=0.9,
                     label=f"±Fc = ±{fc:g} N·m (Coulomb)" if sign > 0 else None)
    ax_v.plot(t, vel, color="tab:purple", lw=1.6, label="velocity q̇")
    ax_q.plot(t, result.positions[:, j], color="tab:green", lw=1.6, label="position q")
    ax_t.set_ylabel("torque [N·m]")
    ax_v.set_ylabel("q̇ [rad/s]")
    ax_q.set_ylabel("q [rad]")
    ax_q.set_xlabel("time [s]")
    handles, labels = ax_t.get_legend_handles_labels()
    for ax in (ax_v, ax_q):
        extra = ax.get_legend_handles_labels()
        handles, labels = handles + extra[0][1:], labels + extra[1][1:]
    fig.legend(handles, labels, loc="outside lower center", ncol=4, fontsize=9, frameon=False)
    others = [name for k, name in enumerate(joint_names) if k != j
              and np.all(result.velocities[:, k] == 0.0)]
    note = (f"; the other {len(others)} joints stayed stuck throughout"
            if len(others) == len(joint_names) - 1 else "")
    fig.suptitle(f"Forward simulation with stick-slip friction ({robot_name}, integrator "
                 f"stick_slip): {joint} under a sine torque\ngravity compensated{note}; "
                 "shaded: stuck", fontsize=11.5)
    return _save(fig, path)


def friction_curves_figure(path, viscous: float = 1.5, coulomb: float = 2.0,
                           static: float = 3.0, stribeck_velocity: float = 0.1,
                           span: float = 0.8) -> Path:
    """F(q̇) of ``FrictionModel`` for viscous, Coulomb + viscous and Stribeck settings (N·m)."""
    qd = np.linspace(-span, span, 2001)
    qd = qd[qd != 0.0]
    cases = [
        (f"viscous only: b = {viscous:g}", FrictionModel([viscous], [0.0]), "tab:blue"),
        (f"Coulomb + viscous: Fc = {coulomb:g}, b = {viscous:g}",
         FrictionModel([viscous], [coulomb]), "tab:orange"),
        (f"Stribeck: Fs = {static:g}, Fc = {coulomb:g}, vs = {stribeck_velocity:g}, b = {viscous:g}",
         FrictionModel([viscous], [coulomb], [static], [stribeck_velocity]), "tab:red"),
    ]
    fig = Figure(figsize=(8.5, 5.2), layout="constrained")
    ax = fig.subplots()
    for label, model, color in cases:
        neg, pos = qd[qd < 0], qd[qd > 0]
        for k, part in enumerate((neg, pos)):
            ax.plot(part, model.torque(part[:, None])[:, 0], color=color, lw=2.0,
                    label=label if k else None)
        hold = float(model.breakaway[0])
        if hold > 0:
            ax.plot([0, 0], [-hold, hold], color=color, lw=4.0, alpha=0.35, solid_capstyle="butt")
    ax.annotate("at q̇ = 0: any value in [−Fs, Fs]\n(stuck; the simulator holds the joint)",
                xy=(0.0, -0.5 * static), xytext=(0.12 * span, -0.8 * static), fontsize=9,
                arrowprops=dict(arrowstyle="->", color="0.3"))
    ax.annotate("Stribeck dip: Fs → Fc\nover |q̇| ≈ vs", xy=(1.2 * stribeck_velocity,
                coulomb + 0.4 * (static - coulomb) + viscous * 1.2 * stribeck_velocity),
                xytext=(0.3 * span, 0.5 * (coulomb + viscous * 0.3 * span)), fontsize=9,
                arrowprops=dict(arrowstyle="->", color="0.3"))
    ax.axhline(0, color="0.5", lw=0.6)
    ax.axvline(0, color="0.5", lw=0.6)
    ax.set_xlabel("joint velocity q̇ [rad/s]")
    ax.set_ylabel("friction torque F(q̇) [N·m]")
    ax.set_title("Joint friction model: F = (Fc + (Fs − Fc)·exp(−(q̇/vs)²))·sign(q̇) + b·q̇\n"
                 "(illustrative values; b in N·m·s/rad, Fc and Fs in N·m, vs in rad/s)",
                 fontsize=11)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=9)
    return _save(fig, path)


def contact_figure(path, t: np.ndarray, force: np.ndarray, state: np.ndarray, tip: np.ndarray,
                   gap: np.ndarray, mu: float, input_times: np.ndarray, demanded: np.ndarray,
                   pair: tuple = ("", "")) -> Path:
    """(7) A contact pair over a simulation: normal and tangential force, cone ratio, tip path.

    ``force`` (k, 3) BY the surface ON the robot, base axes, for a surface
    with normal +z; ``state`` (k,) SEPARATED/STICKING/SLIDING (0/1/2); ``tip``
    (k, 3) the contact frame's origin (m), ``gap`` (k,) its height above the
    plane (m); ``demanded`` (m, 3) the force the
    input asks of the surface at ``input_times``.  Stick and slide shaded.
    """
    fn = force[:, 2]
    ft = np.hypot(force[:, 0], force[:, 1])
    ratio = np.where(fn > 1e-9, ft / np.maximum(mu * fn, 1e-300), np.nan)
    stick, slide = state == 1, state == 2
    fig = Figure(figsize=(12, 9), layout="constrained")
    grid = fig.add_gridspec(3, 2, width_ratios=(2.2, 1))
    ax_f = fig.add_subplot(grid[0, 0])
    ax_r = fig.add_subplot(grid[1, 0], sharex=ax_f)
    ax_x = fig.add_subplot(grid[2, 0], sharex=ax_f)
    ax_p = fig.add_subplot(grid[:, 1])
    for ax in (ax_f, ax_r, ax_x):
        _shade(ax, t, stick, "#d5ecd5", "sticking")
        _shade(ax, t, slide, "#f8dcc0", "sliding")
        ax.grid(alpha=0.3)
    ax_f.plot(t, fn, color="tab:blue", lw=1.8, label="normal force f_n")
    ax_f.plot(t, ft, color="tab:red", lw=1.8, label="tangential force |f_t|")
    ax_f.plot(t, mu * fn, color="tab:red", ls="--", lw=1.0, label=f"cone limit μ f_n (μ = {mu:g})")
    ax_f.plot(input_times, np.hypot(demanded[:, 0], demanded[:, 1]), color="0.3", ls=":",
              lw=1.4, label="drag the input asks of the table")
    ax_f.set_ylabel("force on the flange [N]")
    ax_f.text(0.01, 0.55, "while sticking, the joints' static friction\ncarries the rest of "
              "the demanded drag", transform=ax_f.transAxes, fontsize=8.5, color="0.3")
    ax_r.plot(t, ratio, color="tab:purple", lw=1.8, label="|f_t| / (μ f_n)")
    ax_r.axhline(1.0, color="tab:purple", ls="--", lw=0.9)
    ax_r.set_ylim(-0.05, 1.15)
    ax_r.set_ylabel("friction-cone ratio")
    dx = 1e3 * (tip[:, 0] - tip[0, 0])
    dy = 1e3 * (tip[:, 1] - tip[0, 1])
    ax_x.plot(t, dx, color="tab:green", lw=1.8, label="flange x − x₀")
    ax_x.plot(t, dy, color="tab:olive", lw=1.4, label="flange y − y₀")
    ax_x.set_ylabel("displacement [mm]")
    ax_x.set_xlabel("time [s]")
    gap_um = 1e6 * gap
    for mask, color, label in ((stick, "tab:green", "sticking"), (slide, "tab:orange", "sliding"),
                               (~(stick | slide), "0.5", "separated")):
        if mask.any():
            ax_p.scatter(dx[mask], gap_um[mask], s=7, color=color, label=label, zorder=3)
    ax_p.plot(dx, gap_um, color="0.6", lw=0.6)
    ax_p.axhline(0.0, color="saddlebrown", lw=2.0, label="table surface")
    ax_p.set_xlabel("flange x − x₀ [mm] (base frame)")
    ax_p.set_ylabel("flange height above the table (gap) [µm]")
    ax_p.set_title("flange path (side view)", fontsize=10)
    ax_p.grid(alpha=0.3)
    ax_p.legend(loc="upper right", fontsize=9)
    handles, labels = ax_f.get_legend_handles_labels()
    for ax in (ax_r, ax_x):
        extra = ax.get_legend_handles_labels()
        handles, labels = handles + extra[0][2:], labels + extra[1][2:]
    fig.legend(handles, labels, loc="outside lower center", ncol=4, fontsize=9, frameon=False)
    fig.suptitle(f"Contact: {pair[0]} pressed on '{pair[1]}' and dragged (forward simulation "
                 f"through armdyn_node ~/simulate, stick_slip)\nsticking: |f_t| ≤ μ f_n and no "
                 f"slip; sliding: |f_t| = μ f_n opposing the slip; shaded by the reported state",
                 fontsize=11.5)
    return _save(fig, path)
