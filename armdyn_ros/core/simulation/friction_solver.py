"""The per-step set-valued friction and joint-stop problem of the ``stick_slip`` scheme.

One time step h of the Moreau–Jean scheme gives the end-of-step joint
velocities v⁺ (rad/s or m/s, Pinocchio velocity order) as ::

    v⁺ = u + h W r

with u the velocity the step would reach without any reaction, W = (M + hB)⁻¹
(B = diag(viscous), implicit) and r (N·m or N) the unknown reaction of dry
friction and joint stops.  Each joint i obeys a set-valued law (μᵢ = the dry
friction magnitude: breakaway Fs for a joint at rest, the Stribeck value at its
current speed for a sliding one; [loᵢ, hiᵢ] the velocity window that keeps the
joint inside its position limits during the step, loᵢ ≤ 0 ≤ hiᵢ)::

    loᵢ < v⁺ᵢ < 0    →  rᵢ = +μᵢ            (sliding backwards)
    0 < v⁺ᵢ < hiᵢ    →  rᵢ = −μᵢ            (sliding forwards)
    v⁺ᵢ = 0          →  −μᵢ ≤ rᵢ ≤ μᵢ      (stuck; unbounded on the side of a stop
                                              the joint rests against)
    v⁺ᵢ = loᵢ < 0    →  rᵢ ≥ μᵢ             (arriving at the lower stop)
    v⁺ᵢ = hiᵢ > 0    →  rᵢ ≤ −μᵢ            (arriving at the upper stop)

These are the optimality conditions of the strictly convex problem
min ½ (v − u)ᵀ (hW)⁻¹ (v − u) + Σ μᵢ|vᵢ| subject to lo ≤ v ≤ hi, so the
solution exists and is unique.  ``solve_reactions`` finds it with an active-set
method started from a guess of the joint modes (exact: stuck joints get
v⁺ᵢ = 0.0 exactly) and falls back to projected Gauss–Seidel on r, polished by
the active-set method, if the guesses cycle.  Everything works on Python lists:
for the 1–10 joints of an arm that is several times faster than numpy's
per-call overhead.
"""

from __future__ import annotations

import math

#: joint modes of the active-set method
STUCK, FORWARD, BACKWARD, AT_UPPER, AT_LOWER = 0, 1, -1, 2, -2

_INF = math.inf


def solve_spd(mat: list[list[float]], rhs: list[float]) -> list[float]:
    """Solve a small symmetric positive definite system by LDLᵀ (d ≤ ~10 unknowns).

    Plain Python: for the 1–7 unknowns of one step it is several times faster
    than ``numpy.linalg.solve``'s call overhead.  Inputs are not modified.
    """
    d = len(rhs)
    if d == 1:
        return [rhs[0] / mat[0][0]]
    if d == 2:
        (a, b), (_, c) = mat
        det = a * c - b * b
        return [(c * rhs[0] - b * rhs[1]) / det, (a * rhs[1] - b * rhs[0]) / det]
    low = [[0.0] * d for _ in range(d)]  # unit lower triangle L
    diag = [0.0] * d
    for i in range(d):
        li, mi = low[i], mat[i]
        for j in range(i):
            lj = low[j]
            acc = mi[j]
            for k in range(j):
                acc -= li[k] * lj[k] * diag[k]
            li[j] = acc / diag[j]
        acc = mi[i]
        for k in range(i):
            acc -= li[k] * li[k] * diag[k]
        diag[i] = acc
        li[i] = 1.0
    y = [0.0] * d
    for i in range(d):
        acc = rhs[i]
        li = low[i]
        for k in range(i):
            acc -= li[k] * y[k]
        y[i] = acc
    out = [0.0] * d
    for i in range(d - 1, -1, -1):
        acc = y[i] / diag[i]
        for k in range(i + 1, d):
            acc -= low[k][i] * out[k]
        out[i] = acc
    return out


def _axpy(base: list[float], row: list[float], scale: float) -> list[float]:
    return [b + c * scale for b, c in zip(base, row)]


def _exact(hw, u, r0, mu, lo, hi, modes) -> tuple[list[float], list[float]]:
    """v⁺ and r for fixed modes: sliding joints get r = ∓μ, the others their target v⁺.

    ``u`` is the end velocity under the reaction ``r0``; hw rows = columns (symmetric).
    """
    n = len(modes)
    base = list(u)
    r = [0.0] * n
    fixed = []
    for i, mode in enumerate(modes):
        if mode == FORWARD:
            ri = -mu[i]
        elif mode == BACKWARD:
            ri = mu[i]
        else:
            fixed.append(i)
            ri = 0.0
        change = ri - r0[i]
        if change != 0.0:
            base = _axpy(base, hw[i], change)
        r[i] = ri
    if fixed:
        target = [0.0 if modes[i] == STUCK else (hi[i] if modes[i] == AT_UPPER else lo[i])
                  for i in fixed]
        sub = [[hw[i][j] for j in fixed] for i in fixed]
        r_fixed = solve_spd(sub, [t - base[i] for t, i in zip(target, fixed)])
        for i, ri in zip(fixed, r_fixed):
            r[i] = ri
            base = _axpy(base, hw[i], ri)
        for i, t in zip(fixed, target):
            base[i] = t  # exactly, not up to rounding
    return base, r


def _switch(vp, r, mu, lo, hi, modes) -> bool:
    """Check the set-valued law; switch the modes of violating joints. True if all hold."""
    ok = True
    for i, mode in enumerate(modes):
        m, ri, vi = mu[i], r[i], vp[i]
        tol = 1e-9 * (1.0 + m)
        if mode == STUCK:
            upper = _INF if lo[i] == 0.0 else m
            lower = -_INF if hi[i] == 0.0 else -m
            if ri > upper + tol:
                modes[i] = BACKWARD
            elif ri < lower - tol:
                modes[i] = FORWARD
            else:
                continue
        elif mode == FORWARD:
            if vi <= 0.0 or hi[i] == 0.0:
                modes[i] = STUCK
            elif vi > hi[i]:
                modes[i] = AT_UPPER
            else:
                continue
        elif mode == BACKWARD:
            if vi >= 0.0 or lo[i] == 0.0:
                modes[i] = STUCK
            elif vi < lo[i]:
                modes[i] = AT_LOWER
            else:
                continue
        elif mode == AT_UPPER:
            if ri > -m + tol:
                modes[i] = FORWARD
            else:
                continue
        else:  # AT_LOWER
            if ri < m - tol:
                modes[i] = BACKWARD
            else:
                continue
        ok = False
    return ok


def _pgs(hw, u0, mu, lo, hi, r, sweeps: int = 2000) -> tuple[list[float], list[int]]:
    """Projected Gauss–Seidel on r (exact 1-D solve of the law per joint); returns r, modes.

    ``u0`` is the end velocity without any reaction; ``r`` the starting guess.
    """
    n = len(mu)
    r = list(r)
    c = list(u0)
    for i, ri in enumerate(r):
        if ri != 0.0:
            c = _axpy(c, hw[i], ri)
    for _ in range(sweeps):
        change = 0.0
        for i in range(n):
            wii = hw[i][i]
            free = c[i] - wii * r[i]  # v⁺ᵢ without joint i's own reaction
            stick = -free / wii
            m = mu[i]
            upper = _INF if lo[i] == 0.0 else m
            lower = -_INF if hi[i] == 0.0 else -m
            if lower <= stick <= upper:
                new = stick
            elif stick > upper:  # needs more than +μ: slides backwards
                new = m
                if free + wii * m < lo[i]:
                    new = (lo[i] - free) / wii
            else:
                new = -m
                if free - wii * m > hi[i]:
                    new = (hi[i] - free) / wii
            delta = new - r[i]
            if delta != 0.0:
                r[i] = new
                change = max(change, abs(delta) * wii)
                c = _axpy(c, hw[i], delta)
        if change <= 1e-15 * (1.0 + max(abs(x) for x in c)):
            break
    modes = []
    for i in range(n):
        scale = 1e-12 * (1.0 + abs(u0[i]))
        if abs(c[i]) <= scale:
            modes.append(STUCK)
        elif lo[i] < 0.0 and c[i] <= lo[i] + scale:
            modes.append(AT_LOWER)
        elif hi[i] > 0.0 and c[i] >= hi[i] - scale:
            modes.append(AT_UPPER)
        else:
            modes.append(FORWARD if c[i] > 0.0 else BACKWARD)
    return r, modes


def solve_reactions(hw, u, r0, mu, lo, hi, modes) -> tuple[list[float], list[float]]:
    """End-of-step velocities v⁺ and reactions r (see module doc), as lists.

    hw: h·W as a list of n rows (symmetric positive definite); u: the end
    velocity under the reaction r0 (both n lists); mu, lo, hi: per-joint lists
    (lo ≤ 0 ≤ hi, ±inf without limits); modes: initial guess (list of the mode
    constants), updated in place to the modes of the solution.
    """
    n = len(modes)
    for _ in range(2 * n + 4):
        vp, r = _exact(hw, u, r0, mu, lo, hi, modes)
        if _switch(vp, r, mu, lo, hi, modes):
            return vp, r
    # the guesses cycle: projected Gauss–Seidel finds the modes, then polish
    u0 = list(u)
    for i, ri in enumerate(r0):
        if ri != 0.0:
            u0 = _axpy(u0, hw[i], -ri)
    r_pgs, pgs_modes = _pgs(hw, u0, mu, lo, hi, r)
    modes[:] = pgs_modes
    for _ in range(3):
        vp, r = _exact(hw, u, r0, mu, lo, hi, modes)
        if _switch(vp, r, mu, lo, hi, modes):
            return vp, r
    vp = list(u0)
    for i, ri in enumerate(r_pgs):
        vp = _axpy(vp, hw[i], ri)
    for i, mode in enumerate(pgs_modes):
        if mode == STUCK:
            vp[i] = 0.0
    modes[:] = pgs_modes
    return vp, r_pgs
