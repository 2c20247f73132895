"""Figures over time that the demo and the recordings both draw (PNG files); no ROS, no core.

Matplotlib through ``Figure`` objects and its Agg canvas only (no pyplot, no
display, no global backend switch).  SI units; time in s; joint columns in the
caller's joint order, Cartesian vectors in the base frame.

* ``joint_grid`` / ``finish_joint_grid``  one axes per joint, x labels and one legend;
* ``base_wrench_figure``   the robot-on-mount wrench over time;
* ``manipulability_figure`` kinematic and dynamic indices over time;
* ``save`` (a figure to PNG at ``DPI``), ``runs`` and ``shade`` (shaded runs of a mask).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

DPI = 110


def save(fig: Figure, path) -> Path:
    """``fig`` as a PNG at ``path`` (folders made), ``DPI`` dots per inch."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    return path


def joint_grid(n: int) -> tuple[Figure, np.ndarray, int]:
    """A figure with one axes per joint (one column up to two joints, else two; the
    unused cell hidden): (figure, the n axes, the number of columns)."""
    cols = 1 if n <= 2 else 2
    rows = math.ceil(n / cols)
    fig = Figure(figsize=(12, 2.3 * rows + 1.2), layout="constrained")
    axes = fig.subplots(rows, cols, sharex=True, squeeze=False).ravel()
    for ax in axes[n:]:
        ax.set_visible(False)
    return fig, axes[:n], cols


def finish_joint_grid(fig: Figure, axes, cols: int, xlabel: str) -> None:
    """The x label under each column's last axes and one legend (the first axes') below."""
    for ax in axes[max(0, len(axes) - cols):]:
        ax.set_xlabel(xlabel)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=max(1, len(labels)),
               fontsize=9, frameon=False)


def base_wrench_figure(path, t: np.ndarray, wrench: np.ndarray, total_mass: float | None = None,
                       gravity=(0.0, 0.0, -9.81), frame: str = "base_link",
                       title: str = "Base wrench (the robot on its mount)") -> Path:
    """(2) Forces (N) and moments (N·m) the robot exerts on its mount, ``frame`` axes at its origin.

    The force along gravity gets its own panel with the at-rest value
    total mass × g (dashed) when ``total_mass`` is given.
    """
    gravity = np.asarray(gravity, dtype=float)
    k = int(np.argmax(np.abs(gravity)))
    colors = ("tab:red", "tab:green", "tab:blue")
    fig = Figure(figsize=(12, 7.6), layout="constrained")
    ax_g, ax_f, ax_m = fig.subplots(3, 1, sharex=True)
    ax_g.plot(t, wrench[:, k], color=colors[k], lw=1.5, label=f"F{'xyz'[k]}")
    if total_mass is not None:
        weight = total_mass * gravity[k]
        ax_g.axhline(weight, color="0.3", ls="--", lw=1.0,
                     label=f"at rest: m·g{'xyz'[k]} = {weight:.1f} N\n"
                           f"({total_mass:.2f} kg × {gravity[k]:g} m/s²)")
    for i, axis in enumerate("xyz"):
        if i != k:
            ax_f.plot(t, wrench[:, i], color=colors[i], lw=1.3, label=f"F{axis}")
        ax_m.plot(t, wrench[:, 3 + i], color=colors[i], lw=1.3, label=f"M{axis}")
    ax_g.set_ylabel("force [N]")
    ax_f.set_ylabel("force [N]")
    ax_m.set_ylabel("moment [N·m]")
    ax_m.set_xlabel("time [s]")
    for ax in (ax_g, ax_f, ax_m):
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=9, frameon=False)
    ax_g.set_title(f"force along gravity ({frame} {'xyz'[k]} axis)", fontsize=10, loc="left")
    ax_f.set_title(f"horizontal forces ({frame} axes)", fontsize=10, loc="left")
    ax_m.set_title(f"moments about the {frame} origin ({frame} axes)", fontsize=10, loc="left")
    fig.suptitle(title, fontsize=12)
    return save(fig, path)


def manipulability_figure(path, t: np.ndarray, kinematic: np.ndarray, dynamic: np.ndarray,
                          near_singular: np.ndarray | None = None,
                          title: str = "Manipulability of the tip") -> Path:
    """(3) Yoshikawa √det(Jv Jvᵀ) and dynamic √det(Jv M⁻¹M⁻ᵀ Jvᵀ) indices over time (s)."""
    fig = Figure(figsize=(12, 5.6), layout="constrained")
    ax_k, ax_d = fig.subplots(2, 1, sharex=True)
    ax_k.plot(t, kinematic, color="tab:blue", lw=1.6, marker=".", ms=3)
    ax_d.plot(t, dynamic, color="tab:orange", lw=1.6, marker=".", ms=3)
    ax_k.set_ylabel("kinematic [m³/rad³]")
    ax_d.set_ylabel("dynamic [m³/s⁶ per (N·m)³]")
    ax_k.set_title("kinematic (Yoshikawa)  √det(Jv Jvᵀ)", fontsize=10, loc="left")
    ax_d.set_title("dynamic  √det(Jv M⁻¹M⁻ᵀ Jvᵀ)", fontsize=10, loc="left")
    ax_d.set_xlabel("time [s]")
    if near_singular is not None and np.any(near_singular):
        for ax in (ax_k, ax_d):
            shade(ax, t, np.asarray(near_singular, dtype=bool), "0.85", "near_singular")
            ax.legend(loc="best", fontsize=9)
    for ax in (ax_k, ax_d):
        ax.grid(alpha=0.3)
        ax.set_ylim(bottom=0.0)
    fig.suptitle(title + " (translational Jacobian rows Jv, base frame)", fontsize=12)
    return save(fig, path)


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) index of each run of True in ``mask``."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1))


def shade(ax, t, mask, color, label) -> None:
    """Shade each run of True in ``mask`` over ``t`` on ``ax`` (one legend entry)."""
    for k, (a, b) in enumerate(runs(mask)):
        right = t[b + 1] if b + 1 < len(t) else t[b]
        ax.axvspan(t[a], right, color=color, alpha=0.6, lw=0, label=label if k == 0 else None)
