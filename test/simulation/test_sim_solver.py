"""The joint-only step problem (dry friction and stops) of ``contact_solver`` against brute force.

A step without contact is v⁺ = u + hW r, r the dry friction and stop reaction,
and each joint obeys a set-valued law with its velocity window [lo, hi] (the
velocities that keep it within its limits during the step, lo ≤ 0 ≤ hi)::

    lo < v⁺ < 0 → r = +μ;   0 < v⁺ < hi → r = −μ;   v⁺ = 0 → |r| ≤ μ
    (unbounded on the side of a stop it rests on);   v⁺ = lo → r ≥ μ;   v⁺ = hi → r ≤ −μ.

These are the optimality conditions of a strictly convex problem, so the
solution is unique.  Brute force: every assignment of the five modes, each a
linear system solved by numpy, keeping those obeying the law.  The solver
states the same problem its own way — a ``BOX`` row per joint (|z| ≤ μ) and a
``UNI`` row per stop (z ≥ 0, y = ∓v⁺ + distance/h ≥ 0) — and must find the
brute-force solution: the compiled kernel, the Python implementation, and the
projected Gauss–Seidel path (no active-set iterations allowed); and a whole
run with Gauss–Seidel alone is the same run, its steps counted.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from sim_helpers import robot, yaml_friction
from armdyn_ros.core import Dynamics
from armdyn_ros.core.simulation import contact_solver as cs
from armdyn_ros.core.simulation.simulator import EffortSchedule, SimulationRequest, Simulator

STUCK, FORWARD, BACKWARD, AT_UPPER, AT_LOWER = range(5)
KERNELS = [pytest.param(None, id="python")] + (
    [pytest.param(cs.KERNEL, id="compiled")] if cs.KERNEL is not None else [])


def law_holds(vp, r, mu, lo, hi, tol=1e-9) -> bool:
    for v, f, m, a, b in zip(vp, r, mu, lo, hi):
        t = tol * (1 + m + abs(f))
        if abs(v) <= 1e-12:
            upper = np.inf if a == 0.0 else m
            lower = -np.inf if b == 0.0 else -m
            ok = lower - t <= f <= upper + t
        elif b > 0.0 and abs(v - b) <= 1e-12:
            ok = f <= -m + t
        elif a < 0.0 and abs(v - a) <= 1e-12:
            ok = f >= m - t
        elif 0.0 < v < b:
            ok = abs(f + m) <= t
        elif a < v < 0.0:
            ok = abs(f - m) <= t
        else:
            ok = False
        if not ok:
            return False
    return True


def brute_force(hw, u, mu, lo, hi):
    n = len(u)
    found = []
    for modes in itertools.product(range(5), repeat=n):
        fixed, target, r = [], [], np.zeros(n)
        valid = True
        for i, mode in enumerate(modes):
            if mode == FORWARD:
                r[i] = -mu[i]
            elif mode == BACKWARD:
                r[i] = mu[i]
            else:
                goal = {STUCK: 0.0, AT_UPPER: hi[i], AT_LOWER: lo[i]}[mode]
                if not np.isfinite(goal) or (mode != STUCK and goal == 0.0):
                    valid = False
                fixed.append(i)
                target.append(goal)
        if not valid:
            continue
        base = u + hw @ r
        if fixed:
            sub = hw[np.ix_(fixed, fixed)]
            r[fixed] = np.linalg.solve(sub, np.array(target) - base[fixed])
        vp = u + hw @ r
        if law_holds(vp, r, mu, lo, hi):
            found.append((vp, r))
    return found


def problem(rng, n, limits: bool):
    a = rng.normal(size=(n, n))
    hw = (a @ a.T + 0.3 * np.eye(n)) * 1e-2
    u = rng.normal(scale=0.3, size=n)
    u[rng.random(n) < 0.3] = 0.0
    mu = list(rng.uniform(0.05, 4.0, n))
    if limits:
        lo = [-float(x) if rng.random() < 0.6 else -np.inf for x in rng.uniform(0, 0.2, n)]
        hi = [float(x) if rng.random() < 0.6 else np.inf for x in rng.uniform(0, 0.2, n)]
        lo = [0.0 if rng.random() < 0.2 else x for x in lo]
    else:
        lo, hi = [-np.inf] * n, [np.inf] * n
    return hw, u, mu, lo, hi


def solve(hw, u, mu, lo, hi, kernel, settings=None):
    """(v⁺, r, stuck joints) from the solver's own statement of the problem (module doc).

    The window [lo, hi] of a step h is a stop at distance −lo·h below and hi·h above
    (taking h = 1: b = distance/h)."""
    n = len(u)
    stops = [(i, -1) for i in range(n) if np.isfinite(lo[i])] + \
            [(i, 1) for i in range(n) if np.isfinite(hi[i])]
    stops.sort()
    blocks, keys, parts, stop_rows = cs.joint_blocks(np.eye(n), mu, tuple(range(n)), stops)
    b = np.zeros(len(blocks))
    for row, (i, side) in zip(stop_rows, stops):
        b[row] = -lo[i] if side < 0 else hi[i]
    modes = np.array([cs.joint_guess(key, row, u.tolist(), b.tolist())
                      for row, key in enumerate(keys)], dtype=np.int64)
    dirs = np.tile([1.0, 0.0], (len(blocks), 1))
    _, _, vp, r, tc = cs.solve_step(hw, np.concatenate(parts), u, b, cs.Layout.of(blocks), modes,
                                    dirs, settings or cs.SolverSettings(), kernel=kernel)
    assert not tc.any()  # no contact rows
    stuck = [key[1] for key, mode in zip(keys, modes.tolist()) if key[0] == "f" and mode == 0]
    return vp, r, stuck


@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("n", [1, 2, 3, 4])
@pytest.mark.parametrize("limits", [False, True])
def test_active_set_matches_brute_force(rng, n, limits, kernel):
    for _ in range(25):
        hw, u, mu, lo, hi = problem(rng, n, limits)
        solutions = brute_force(hw, u, mu, lo, hi)
        assert len(solutions) >= 1
        ref_vp, ref_r = solutions[0]
        for vp, r in solutions[1:]:  # unique up to rounding
            np.testing.assert_allclose(vp, ref_vp, atol=1e-9)
        vp, r, stuck = solve(hw, u, mu, lo, hi, kernel)
        np.testing.assert_allclose(vp, ref_vp, atol=1e-9)
        np.testing.assert_allclose(r, ref_r, atol=1e-7)
        for i in stuck:  # held rows: velocity 0 to rounding (the kernels then set 0.0)
            assert abs(vp[i]) <= 1e-14
            assert abs(ref_vp[i]) <= 1e-12


@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("n", [2, 4, 7])
def test_projected_gauss_seidel_finds_the_same(rng, n, kernel):
    """No active-set iteration allowed: Gauss–Seidel finds the modes, then the polish."""
    for _ in range(10):
        hw, u, mu, lo, hi = problem(rng, n, limits=True)
        exact = solve(hw, u, mu, lo, hi, kernel)
        pgs = solve(hw, u, mu, lo, hi, kernel, cs.SolverSettings(max_iterations=0))
        np.testing.assert_allclose(pgs[0], exact[0], atol=1e-9)
        np.testing.assert_allclose(pgs[1], exact[1], atol=1e-7)
        if n <= 4:
            (ref_vp, _), *_ = brute_force(hw, u, mu, lo, hi)
            np.testing.assert_allclose(pgs[0], ref_vp, atol=1e-9)


def test_a_run_by_gauss_seidel_alone_is_the_same_run_and_is_counted():
    """The Panda swinging with its friction (98 % of the steps with a stuck joint), 0.5 s:
    with no active-set iteration allowed every joint-only step goes through
    Gauss–Seidel and the polish, the same answers, and each is counted in the result."""
    model = robot("panda")
    dyn = Dynamics(model, gravity=[0.0, 0.0, 0.0], friction=yaml_friction("panda", model))
    q0 = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])
    times = np.arange(0.0, 0.5, 1e-3)
    omega = 2 * np.pi * np.linspace(0.5, 0.9, dyn.n)
    amp = 0.05 * np.diag(dyn.mass_matrix(q0)) * omega ** 2 + 1.3 * dyn.friction.breakaway
    request = SimulationRequest(q0, None, 0.5, 1e-3, "stick_slip",
                                EffortSchedule(times, amp * np.cos(omega * times[:, None])))
    exact = Simulator(dyn).run(request)
    alone = Simulator(dyn, contact_settings=cs.SolverSettings(max_iterations=0)).run(request)
    assert exact.solver.fallbacks == exact.solver.recovered == 0
    assert alone.solver.fallbacks == 0 and alone.solver.recovered > 100, alone.solver
    np.testing.assert_allclose(alone.positions, exact.positions, rtol=0, atol=1e-12)
    np.testing.assert_allclose(alone.velocities, exact.velocities, rtol=0, atol=1e-12)
    stuck = (exact.velocities[1:] == 0.0) & (exact.velocities[:-1] == 0.0)
    assert stuck.any() and (alone.velocities[1:][stuck] == 0.0).all()
