"""Physical bounds of a simulation's inputs, and the check that its output stayed finite.

A request is refused up front (``ValueError`` naming the field and the bound)
when a number in it is beyond what any arm it describes can meet:

* initial joint velocities beyond ``VELOCITY_FACTOR`` × the URDF velocity limit
  (``VELOCITY_UNLIMITED`` rad/s or m/s for a joint without one);
* effort inputs beyond ``EFFORT_FACTOR`` × the URDF effort limit
  (``EFFORT_UNLIMITED`` N·m or N without one);
* external wrenches with a force or moment component beyond ``WRENCH_BOUND``
  (N, N·m);
* contact surfaces whose point is farther than ``SURFACE_DISTANCE`` m from the base;
* a time step longer than ``MAX_TIME_STEP`` s.

Within these bounds a simulation can still grow without limit (an unstable
input, a stiff joint at a coarse step): ``first_non_finite`` then names the
first recorded sample whose numbers are not finite, and the simulation ends
with an error naming that step and what grew instead of answering Inf or NaN.
"""

from __future__ import annotations

import numpy as np

VELOCITY_FACTOR = 100.0
VELOCITY_UNLIMITED = 1e4
EFFORT_FACTOR = 1000.0
EFFORT_UNLIMITED = 1e7
WRENCH_BOUND = 1e7
SURFACE_DISTANCE = 1e6
MAX_TIME_STEP = 1.0


def check_time_step(h: float, what: str = "time_step") -> None:
    """``ValueError`` when the step is longer than ``MAX_TIME_STEP``."""
    if h > MAX_TIME_STEP:
        raise ValueError(f"{what}: {h:.6g} s is beyond {MAX_TIME_STEP:g} s (a step that "
                         f"long resolves no arm dynamics)")


def _bound(limits: np.ndarray, factor: float, unlimited: float) -> np.ndarray:
    limits = np.asarray(limits, dtype=float)
    ok = np.isfinite(limits) & (limits > 0.0)
    return np.where(ok, factor * np.where(ok, limits, 1.0), unlimited)


def check_velocities(robot, velocities: np.ndarray, what: str = "velocities") -> None:
    """``ValueError`` naming the first joint whose |velocity| exceeds its bound."""
    bound = _bound(robot.velocity_limits, VELOCITY_FACTOR, VELOCITY_UNLIMITED)
    over = np.abs(velocities) > bound
    if over.any():
        i = int(np.argmax(over))
        raise ValueError(f"{what}: joint '{robot.joint_names[i]}' at {velocities[i]:.6g} is "
                         f"beyond {bound[i]:.6g} ({VELOCITY_FACTOR:g} x its URDF velocity "
                         f"limit, or {VELOCITY_UNLIMITED:g} without one)")


def check_efforts(robot, efforts: np.ndarray, what: str = "efforts.efforts") -> None:
    """``ValueError`` naming the first (index, joint) whose |effort| exceeds its bound."""
    if efforts.size == 0:
        return
    bound = _bound(robot.effort_limits, EFFORT_FACTOR, EFFORT_UNLIMITED)
    over = np.abs(efforts) > bound
    if over.any():
        k, i = (int(a) for a in np.argwhere(over)[0])
        raise ValueError(f"{what}: index {k}, joint '{robot.joint_names[i]}' at "
                         f"{efforts[k, i]:.6g} is beyond {bound[i]:.6g} ({EFFORT_FACTOR:g} x "
                         f"its URDF effort limit, or {EFFORT_UNLIMITED:g} without one)")


def _beyond(values, bound: float) -> float | None:
    """The largest |value| of a finite vector of numbers when it exceeds ``bound``; None
    otherwise (malformed or non-finite input is left to the field's own check)."""
    try:
        vec = np.asarray(values, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        return None
    if vec.size and np.isfinite(vec).all() and np.abs(vec).max() > bound:
        return float(np.abs(vec).max())
    return None


def _check_items(items, field: str, attr: str, bound: float, unit: str) -> None:
    for k, item in enumerate(items):
        big = _beyond(getattr(item, attr, None), bound)
        if big is not None:
            raise ValueError(f"{field}[{k}].{attr}: {big:.6g} {unit} is beyond {bound:g} {unit}")


def check_wrenches(wrenches) -> None:
    """``ValueError`` naming the first wrench with a component beyond ``WRENCH_BOUND``."""
    _check_items(wrenches, "external_wrenches", "wrench", WRENCH_BOUND, "N (N m)")


def check_surfaces(surfaces) -> None:
    """``ValueError`` naming the first surface whose point is beyond ``SURFACE_DISTANCE``."""
    _check_items(surfaces, "contact_surfaces", "point", SURFACE_DISTANCE, "m")


def first_non_finite(rows: np.ndarray, fields: tuple) -> tuple[int, str] | None:
    """(row index, field name) of the first row with a non-finite number; None if all finite.

    ``fields``: (name, start, stop) column ranges of a row, checked in order (the
    columns after the last one are not checked).
    """
    rows = rows.reshape(rows.shape[0], -1)
    stop = max((f[2] for f in fields), default=0)
    bad = ~np.isfinite(rows[:, :stop]).all(axis=1)
    if not bad.any():
        return None
    i = int(np.argmax(bad))
    for name, start, end in fields:
        if not np.isfinite(rows[i, start:end]).all():
            return i, name
    return i, fields[-1][0]
