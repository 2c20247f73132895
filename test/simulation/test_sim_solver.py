"""The per-step set-valued problem (``friction_solver``) against brute force.

For v⁺ = u + hW r with the per-joint law of the module doc the solution is
unique (a strictly convex problem).  Brute force: try every assignment of
modes (stuck / forwards / backwards / at a stop), solve the linear system of
each with numpy and keep the ones satisfying the law: exactly one must, and
``solve_reactions`` (active set) and the projected Gauss–Seidel fallback
must find it.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from armdyn_ros.core.simulation import friction_solver as fs

MODES = (fs.STUCK, fs.FORWARD, fs.BACKWARD, fs.AT_UPPER, fs.AT_LOWER)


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
    for modes in itertools.product(MODES, repeat=n):
        fixed, target, r = [], [], np.zeros(n)
        valid = True
        for i, mode in enumerate(modes):
            if mode == fs.FORWARD:
                r[i] = -mu[i]
            elif mode == fs.BACKWARD:
                r[i] = mu[i]
            else:
                goal = {fs.STUCK: 0.0, fs.AT_UPPER: hi[i], fs.AT_LOWER: lo[i]}[mode]
                if not np.isfinite(goal) or (mode != fs.STUCK and goal == 0.0):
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
    mu = list(rng.uniform(0.0, 4.0, n))
    if limits:
        lo = [-float(x) if rng.random() < 0.6 else -np.inf for x in rng.uniform(0, 0.2, n)]
        hi = [float(x) if rng.random() < 0.6 else np.inf for x in rng.uniform(0, 0.2, n)]
        lo = [0.0 if rng.random() < 0.2 else x for x in lo]
    else:
        lo, hi = [-np.inf] * n, [np.inf] * n
    return hw, u, mu, lo, hi


@pytest.mark.parametrize("n", [1, 2, 3, 4])
@pytest.mark.parametrize("limits", [False, True])
def test_active_set_matches_brute_force(rng, n, limits):
    for _ in range(25):
        hw, u, mu, lo, hi = problem(rng, n, limits)
        solutions = brute_force(hw, u, mu, lo, hi)
        assert len(solutions) >= 1
        ref_vp, ref_r = solutions[0]
        for vp, r in solutions[1:]:  # unique up to rounding
            np.testing.assert_allclose(vp, ref_vp, atol=1e-9)
        r0 = np.zeros(n)
        modes = [fs.STUCK if x == 0.0 else (fs.FORWARD if x > 0 else fs.BACKWARD) for x in u]
        vp, r = fs.solve_reactions(hw.tolist(), u.tolist(), r0.tolist(), mu, lo, hi, modes)
        assert law_holds(vp, r, mu, lo, hi)
        np.testing.assert_allclose(vp, ref_vp, atol=1e-9)
        np.testing.assert_allclose(r, ref_r, atol=1e-7)
        for i, mode in enumerate(modes):  # fixed-velocity joints hit their target exactly
            if mode == fs.STUCK:
                assert vp[i] == 0.0


@pytest.mark.parametrize("n", [2, 4, 7])
def test_projected_gauss_seidel_finds_the_same(rng, n):
    for _ in range(10):
        hw, u, mu, lo, hi = problem(rng, n, limits=True)
        modes = [fs.STUCK] * n
        vp, r = fs.solve_reactions(hw.tolist(), u.tolist(), [0.0] * n, mu, lo, hi, modes)
        r_pgs, pgs_modes = fs._pgs(hw.tolist(), u.tolist(), mu, lo, hi, [0.0] * n)
        np.testing.assert_allclose(u + hw @ np.array(r_pgs), vp, atol=1e-9)
        assert pgs_modes == modes


def test_start_under_a_reaction_r0(rng):
    """u may be given under a reaction r0 already applied (as the kernel does)."""
    hw, u0, mu, lo, hi = problem(rng, 5, limits=False)
    r0 = rng.normal(size=5)
    u = u0 + hw @ r0
    a = fs.solve_reactions(hw.tolist(), u0.tolist(), [0.0] * 5, mu, lo, hi, [fs.STUCK] * 5)
    b = fs.solve_reactions(hw.tolist(), u.tolist(), r0.tolist(), mu, lo, hi, [fs.FORWARD] * 5)
    np.testing.assert_allclose(a[0], b[0], atol=1e-12)
    np.testing.assert_allclose(a[1], b[1], atol=1e-10)


def test_solve_spd(rng):
    for d in range(1, 8):
        a = rng.normal(size=(d, d))
        mat = a @ a.T + d * np.eye(d)
        rhs = rng.normal(size=d)
        np.testing.assert_allclose(fs.solve_spd(mat.tolist(), rhs.tolist()),
                                   np.linalg.solve(mat, rhs), rtol=1e-12, atol=1e-14)
