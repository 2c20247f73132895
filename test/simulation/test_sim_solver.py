"""The joint-only per-step problem (``contact_solver`` without contact rows) against brute
force.

For v⁺ = u + hW r with the per-joint law below the solution is unique (the
optimality conditions of min ½(v − u)ᵀ(hW)⁻¹(v − u) + Σ μᵢ|vᵢ| subject to
lo ≤ v ≤ hi, strictly convex).  Per joint i (μᵢ the dry friction, [loᵢ, hiᵢ]
the velocity window that keeps it within its limits in the step)::

    loᵢ < v⁺ᵢ < 0 → rᵢ = +μᵢ;   0 < v⁺ᵢ < hiᵢ → rᵢ = −μᵢ;
    v⁺ᵢ = 0 → −μᵢ ≤ rᵢ ≤ μᵢ (unbounded on the side of a stop it rests against);
    v⁺ᵢ = loᵢ < 0 → rᵢ ≥ μᵢ;   v⁺ᵢ = hiᵢ > 0 → rᵢ ≤ −μᵢ.

Brute force: every assignment of modes (stuck / forwards / backwards / at a
stop), the linear system of each solved with numpy, kept if it satisfies the
law: exactly one must, and the step's solver (its active set, and its
projected Gauss–Seidel with the polish when the active set gets no
iteration) must find it.  The problem is posed as the kernel poses it: a BOX
row per joint with friction, a UNI row per finite window side (y = v − lo or
hi − v ≥ 0).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from armdyn_ros.core.simulation import contact_solver as cs

STUCK, FORWARD, BACKWARD, AT_UPPER, AT_LOWER = 0, 1, -1, 2, -2
MODES = (STUCK, FORWARD, BACKWARD, AT_UPPER, AT_LOWER)


def joint_only(hw, u, mu, lo, hi, settings=None, guess=None):
    """(v⁺, r) of the step's solver on the joint-only problem (module doc)."""
    n = len(u)
    blocks, rows, b, box_of = [], [], [], {}
    for i in range(n):
        if mu[i] > 0.0:
            box_of[i] = len(blocks)
            blocks.append(cs.Block(cs.BOX, len(rows), lo=-mu[i], hi=mu[i]))
            rows.append((i, 1.0))
            b.append(0.0)
    for i in range(n):
        for side, bound in ((-1, lo[i]), (1, hi[i])):
            if np.isfinite(bound):
                box = box_of.get(i)
                blocks.append(cs.Block(cs.UNI, len(rows),
                                       partner=-1 if box is None else 2 * box + (side > 0)))
                rows.append((i, -float(side)))
                b.append(-bound if side < 0 else bound)
    if not blocks:
        return np.array(u, float), np.zeros(n)
    H = np.zeros((len(rows), n))
    for k, (i, sign) in enumerate(rows):
        H[k, i] = sign
    modes = np.array([(0 if u[rows[blk.row][0]] == 0.0 else 1 if u[rows[blk.row][0]] > 0 else -1)
                      if blk.kind == cs.BOX else (1 if b[blk.row] == 0.0 else 0)
                      for blk in blocks], dtype=np.int64) if guess is None else guess(blocks)
    dirs = np.tile([1.0, 0.0], (len(blocks), 1))
    _, _, vp, r, _ = cs.solve_step(np.ascontiguousarray(hw), H, np.asarray(u, float),
                                   np.array(b), cs.Layout.of(blocks), modes, dirs,
                                   settings or cs.SolverSettings())
    return vp, r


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
        vp, r = joint_only(hw, u, mu, lo, hi)
        assert law_holds(vp, r, mu, lo, hi)
        np.testing.assert_allclose(vp, ref_vp, atol=1e-9)
        np.testing.assert_allclose(r, ref_r, atol=1e-7)


@pytest.mark.parametrize("n", [2, 4, 7])
def test_projected_gauss_seidel_finds_the_same(rng, n):
    """No active-set iteration: Gauss–Seidel, then the polish from its modes (friction
    only: a stop and the friction of one joint make a redundant pair on which
    Gauss–Seidel converges slowly, the active set's case)."""
    for _ in range(10):
        hw, u, mu, lo, hi = problem(rng, n, limits=False)
        vp, r = joint_only(hw, u, mu, lo, hi)
        vp_pgs, r_pgs = joint_only(hw, u, mu, lo, hi,
                                   cs.SolverSettings(max_iterations=0, max_sweeps=20000))
        np.testing.assert_allclose(vp_pgs, vp, atol=1e-9)
        np.testing.assert_allclose(r_pgs, r, atol=1e-6)


def test_any_guess_gives_the_same_answer(rng):
    """The warm start is only a guess: every joint guessed stuck, or all sliding."""
    hw, u, mu, lo, hi = problem(rng, 5, limits=True)
    ref = joint_only(hw, u, mu, lo, hi)
    for fill in (0, 1):
        got = joint_only(hw, u, mu, lo, hi,
                         guess=lambda blocks: np.array([fill if blk.kind == cs.BOX else 0
                                                        for blk in blocks], dtype=np.int64))
        np.testing.assert_allclose(got[0], ref[0], atol=1e-12)
        np.testing.assert_allclose(got[1], ref[1], atol=1e-9)
