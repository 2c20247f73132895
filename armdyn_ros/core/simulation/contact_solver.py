"""One time step's coupled contact / joint-friction / joint-stop problem (an NCP).

The step (``contact_kernel``) stacks every constraint row into H (m × n) and
writes the end-of-step constraint velocities as ::

    y = H v⁺ + b = D z + c,     D = H (hW) Hᵀ,   c = H u + b

with u the end velocity without any reaction, hW = h (M + hB)⁻¹ and z the
stacked reactions (N or N·m; the joints feel Hᵀz).  Blocks:

* ``BOX`` (joint dry friction, one row, y = v⁺ᵢ): lo ≤ z ≤ hi with
  y > 0 → z = lo, y < 0 → z = hi, y = 0 → anything in [lo, hi];
* ``UNI`` (a joint stop, one row, y = ±v⁺ᵢ + distance/h): z ≥ 0, y ≥ 0, z·y = 0;
* ``CONE`` (a point contact, rows t1, t2, n in the plane's axes, y_t the
  step's mean slip, y_n = normal velocity + gap/h; ``contact_kernel``):
  z_n ≥ 0, y_n ≥ 0, z_n·y_n = 0 (the NCP: no de Saxcé shift, so a sliding
  contact does not lift off), ‖z_t‖ ≤ μ z_n, and if y_t ≠ 0 then
  z_t = −μ z_n y_t/‖y_t‖ (maximal dissipation).

``solve`` runs an active-set method from a guess of the modes (the previous
step's): for fixed modes the problem is linear (a sliding contact's friction
is −μ z_n ŝ with ŝ the slip direction, refined a few times), solved exactly,
then checked and the violating blocks switched.  Sticking rows come out with
y = 0 to rounding.  When the modes cycle, projected Gauss–Seidel (exact per
row, the cone by normal-then-tangential projection) finds them and the
active-set method polishes.  Redundant rows (e.g. a stuck joint and a sticking
contact holding the same motion) make the linear systems singular: the
minimum-norm solution is taken, which is one of the valid reaction sets.

``solve_step`` is the whole step's problem from hW, H, u and b (Delassus
assembly, ``solve``, v⁺ = u + hW Hᵀ z) in one call: the compiled kernel
``_native_contact.c`` when it is built (the same algorithm; dense LU solves,
results equal to rounding, ``test/core/test_native_contact.py``), this module's
``solve`` otherwise or when a linear solve there is singular (this module
then takes the minimum-norm solution).
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass

import numpy as np

from .. import native

BOX, UNI, CONE = 0, 1, 2
#: modes: BOX 0 stuck, +1 sliding with y > 0 (z = lo), −1 (z = hi); UNI 0 off, 1 on;
#: CONE SEP, STICK, SLIDE (the values of contact.SEPARATED/STICKING/SLIDING)
SEP, STICK, SLIDE = 0, 1, 2
#: a sliding contact's friction direction agrees with its slip to this (``_switch``)
DIR_TOL = 1e-6
#: active-set iterations on D itself after a solve with the compliance (``_solve``)
EXACT_ITERATIONS = 8
#: the layouts an active-set attempt remembers to notice a cycle (``_break_cycle``)
CYCLE_MEMORY = 16


@dataclass
class SolverSettings:
    """Iteration limits and tolerances of ``solve`` (velocities m/s or rad/s, forces N)."""

    max_iterations: int = 60      # active-set mode switches
    max_sweeps: int = 3000        # projected Gauss–Seidel sweeps when the modes cycle
    velocity_tol: float = 1e-10   # relative to 1 + max |c|
    force_tol: float = 1e-9       # relative to 1 + max |z|

    def bind(self, step, h: float) -> None:
        """These limits and the step length h (s) into a compiled ``_native_contact.Step``."""
        step.h = h
        step.max_iterations = self.max_iterations
        step.max_sweeps = self.max_sweeps
        step.velocity_tol = self.velocity_tol
        step.force_tol = self.force_tol


@dataclass
class SolveStats:
    """The fallbacks of a run: steps whose problem the exact (active-set) method did not
    solve, answered by projected Gauss–Seidel's last iterate after ``max_sweeps``.

    ``residual`` of such an answer: the largest change of a row's constraint velocity
    in the last sweep (m/s or rad/s), an upper bound of how far the answer is from the
    step's laws in velocity.  ``last``: that of the last step taken (0 when exact).
    ``recovered``: steps the active set did not solve from its guess but did from
    Gauss–Seidel's modes (exact answers).
    """

    fallbacks: int = 0
    max_residual: float = 0.0
    last: float = 0.0
    recovered: int = 0

    def exact(self, recovered: bool = False) -> None:
        self.last = 0.0
        self.recovered += bool(recovered)

    def fallback(self, residual: float) -> None:
        self.fallbacks += 1
        self.last = float(residual)
        if not self.max_residual >= self.last:  # NaN wins
            self.max_residual = self.last

    def count(self, status: int, residual: float) -> None:
        """A compiled solve's answer (``_native_contact``'s status): 5 the fallback with its
        residual, 2 and 3 recovered from Gauss–Seidel's modes, else exact."""
        if status == 5:
            self.fallback(residual)
        else:
            self.exact(status in (2, 3))

    def count_info(self, info: list) -> None:
        """The answer of ``solve`` given ``info``: nothing appended exact, None recovered,
        a residual the fallback."""
        if info and info[-1] is not None:
            self.fallback(info[-1])
        else:
            self.exact(bool(info))

    def summary(self) -> str:
        return (f"contact solver fallbacks: {self.fallbacks} steps (largest residual "
                f"{self.max_residual:.3g} m/s), {self.recovered} recovered exactly")


@dataclass
class Block:
    kind: int
    row: int
    lo: float = 0.0   # BOX
    hi: float = 0.0   # BOX
    mu: float = 0.0   # CONE
    #: UNI (a stop): 2·(index of the BOX block of the same joint) + (1 upper, 0 lower
    #: stop), −1 when the joint has no dry friction (``_pair_stops``)
    partner: int = -1


@dataclass
class Layout:
    """The blocks of one problem layout and their fields as arrays (for the kernel)."""

    blocks: list
    kinds: np.ndarray   # int64 (nb,)
    rows: np.ndarray    # int64 (nb,)
    lo: np.ndarray      # (nb,)
    hi: np.ndarray      # (nb,)
    mu: np.ndarray      # (nb,)
    cone_rows: np.ndarray  # bool (m,): the rows of CONE blocks

    @classmethod
    def of(cls, blocks: list) -> "Layout":
        m = max((b.row + (3 if b.kind == CONE else 1) for b in blocks), default=0)
        cone_rows = np.zeros(m, dtype=bool)
        for b in blocks:
            if b.kind == CONE:
                cone_rows[b.row:b.row + 3] = True
        return cls(list(blocks), np.array([b.kind for b in blocks], dtype=np.int64),
                   np.array([b.row for b in blocks], dtype=np.int64),
                   np.array([b.lo for b in blocks], dtype=float),
                   np.array([b.hi for b in blocks], dtype=float),
                   np.array([b.mu for b in blocks], dtype=float), cone_rows)


KERNEL = native.load("armdyn_ros.core.simulation._native_contact")


#: warm-start entry of a block that was not in the last solved layout
ABSENT = -9


def joint_blocks(eye: np.ndarray, mu: list, frict, stops) -> tuple[list, list, list, list]:
    """The joint rows of a step's problem, one row per block from row 0.

    A ``BOX`` per joint i in ``frict`` (y = v⁺ᵢ, |z| ≤ μᵢ), then a ``UNI`` per
    stop (i, side) of ``stops`` (side −1 lower, +1 upper: y = −side·v⁺ᵢ +
    distance/h ≥ 0; the caller fills b).  ``eye``: the n × n identity.
    Returns (blocks, keys ("f", i) / ("s", i, side), H parts, the stops' rows).
    """
    blocks, keys, parts, stop_rows = [], [], [], []
    if frict:
        parts.append(eye[list(frict)])
    for row, i in enumerate(frict):
        blocks.append(Block(BOX, row, lo=-mu[i], hi=mu[i]))
        keys.append(("f", i))
    box_of = {i: b for b, i in enumerate(frict)}
    for i, side in stops:
        row = len(blocks)
        parts.append(-float(side) * eye[i:i + 1])
        box = box_of.get(i)
        blocks.append(Block(UNI, row, partner=-1 if box is None else 2 * box + (side > 0)))
        keys.append(("s", i, side))
        stop_rows.append(row)
    return blocks, keys, parts, stop_rows


def joint_guess(key: tuple, row: int, v: list, b: list) -> int:
    """The mode guess of a joint block without a warm start: a friction row stuck at
    rest, else sliding its way (v the start velocities); a stop held when touching."""
    if key[0] == "f":
        vi = v[key[1]]
        return 0 if vi == 0.0 else (1 if vi > 0.0 else -1)
    return 1 if b[row] == 0.0 else 0


def stop_rhs(x: float, lower: float, upper: float, side: int, h: float) -> float:
    """b of a stop row (side −1 lower, +1 upper): the distance to the limit over h, 0 when
    at or past it; a held stop's joint ends with v⁺ = side·b."""
    return max(x - lower if side < 0 else upper - x, 0.0) / h


def stop_candidates(x: list, u: list, lower: list, upper: list, h: float) -> set:
    """The stops (i, side) a joint may reach within the step: at x, or reached by h·u."""
    stops = set()
    for i, (xi, ui) in enumerate(zip(x, u)):
        if xi + min(h * ui, 0.0) <= lower[i]:
            stops.add((i, -1))
        if xi + max(h * ui, 0.0) >= upper[i]:
            stops.add((i, 1))
    return stops


def grow_stops(stops: set, x: list, vp: list, lower: list, upper: list, h: float) -> bool:
    """Add to ``stops`` the limits x + h·v⁺ crosses that it lacks; True if it grew."""
    grown = False
    for i, (xi, vi) in enumerate(zip(x, vp)):
        xpi = xi + h * vi
        if xpi < lower[i] and (i, -1) not in stops:
            stops.add((i, -1))
            grown = True
        elif xpi > upper[i] and (i, 1) not in stops:
            stops.add((i, 1))
            grown = True
    return grown


def solve_step(A: np.ndarray, H: np.ndarray, u: np.ndarray, b: np.ndarray, layout: Layout,
               modes: np.ndarray, dirs: np.ndarray, settings: "SolverSettings",
               hint: list | None = None, kernel=KERNEL, info: list | None = None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(z, y, v⁺, r, τ_c) of the step's problem: D = H A Hᵀ, c = H u + b, v⁺ = u + A Hᵀ z.

    r = Hᵀz over the BOX/UNI rows (joint friction and stops), τ_c = Hᵀz over
    the CONE rows (the contacts' joint torques).

    A = hW (n × n, symmetric), H (m × n), u (n,), b (m,), all float64
    C-contiguous; ``modes`` (int64, per block) and ``dirs`` ((nb, 2)) are the
    guess and are updated in place to the solution's; ``hint`` as ``solve``.
    ``kernel`` None forces this module's implementation; ``info`` (a list, this
    module's implementation) gets what ``solve`` appends to it.
    """
    if kernel is not None:
        m = b.size
        n = u.size
        z, y, vp, r, tc = np.empty(m), np.empty(m), np.empty(n), np.empty(n), np.empty(n)
        status = kernel.solve(A, H, u, b, layout.kinds, layout.rows, layout.lo, layout.hi,
                              layout.mu, modes, dirs, settings.max_iterations,
                              settings.max_sweeps, settings.velocity_tol, settings.force_tol,
                              hint[0] if hint else 0, z, y, vp, r, tc)
        if status >= 0:
            if status <= 1 and hint is not None:
                hint[0] = status
            return z, y, vp, r, tc
        # -1: a singular linear solve; this module takes the minimum-norm solution
    AHt = A @ H.T
    D = H @ AHt
    c = H @ u
    c += b
    mode_list = modes.tolist()
    dir_list = [tuple(d) for d in dirs.tolist()]
    z, y = solve(D, c, layout.blocks, mode_list, dir_list, settings, hint, info)
    modes[:] = mode_list
    dirs[:] = dir_list
    vp = AHt @ z
    vp += u
    cone = layout.cone_rows
    joint = ~cone
    return z, y, vp, H[joint].T @ z[joint], H[cone].T @ z[cone]


try:  # LAPACK gesv without numpy.linalg's per-call wrapper (3-4x its cost for these sizes)
    from numpy.linalg._umath_linalg import solve as _gesv, solve1 as _gesv1
except ImportError:  # pragma: no cover - other numpy layouts
    _gesv = _gesv1 = None


def _solve_lin(K, rhs):
    """K w = rhs (columns allowed); the minimum-norm solution if K is singular.

    Singular: a singular value ≤ 1e-12 of the largest (the rank test of
    numpy's lstsq with rcond 1e-12), or a solution failing the residual check.
    Without the test gesv can "solve" a numerically singular consistent system
    with an arbitrary split of redundant reactions that changes with rounding.
    Called inside ``solve``'s ``np.errstate``: a singular K gives NaN, not a warning.
    """
    sv = np.linalg.svd(K, compute_uv=False)
    if sv.size and sv[-1] > 1e-12 * sv[0]:
        if _gesv is not None:
            w = _gesv1(K, rhs) if rhs.ndim == 1 else _gesv(K, rhs)
        else:
            try:
                w = np.linalg.solve(K, rhs)
            except np.linalg.LinAlgError:
                w = np.full(rhs.shape, np.nan)
        if np.isfinite(w).all() and \
                np.abs(K @ w - rhs).max() <= 1e-9 * (1.0 + np.abs(rhs).max()):
            return w
    return np.linalg.lstsq(K, rhs, rcond=1e-12)[0]


def _assemble(D, c, blocks, modes, dirs, open_slide=-1):
    """(rows, E, z_fixed, slides) of the linear problem for fixed modes.

    Block ``open_slide`` (a sliding cone) gets only its normal as unknown, its
    tangential reaction fixed at 0 (the caller varies it).
    """
    m = c.size
    z_fixed = np.zeros(m)
    rows, cols, slides = [], [], []
    for b, blk in enumerate(blocks):
        r, mode = blk.row, modes[b]
        if blk.kind == BOX:
            if mode == 0:
                rows.append(r)
                cols.append(((r, 1.0),))
            else:
                z_fixed[r] = blk.lo if mode > 0 else blk.hi
        elif blk.kind == UNI:
            if mode:
                rows.append(r)
                cols.append(((r, 1.0),))
        elif mode == STICK:
            rows.extend((r, r + 1, r + 2))
            cols.extend((((r, 1.0),), ((r + 1, 1.0),), ((r + 2, 1.0),)))
        elif mode == SLIDE:
            slides.append(b)
            rows.append(r + 2)
            if b == open_slide:
                cols.append(((r + 2, 1.0),))
            else:
                d = dirs[b]
                cols.append(((r, -blk.mu * d[0]), (r + 1, -blk.mu * d[1]), (r + 2, 1.0)))
    E = np.zeros((m, len(cols)))
    for k, col in enumerate(cols):
        for r, val in col:
            E[r, k] = val
    return rows, E, z_fixed, slides


def _one_slide(D, c, blk, rows, E, z_fixed):
    """z for one sliding contact, its friction direction solved exactly.

    With the tangential reaction z_t as a parameter every other unknown is
    affine in it, so y_t = P + Q z_t and z_n = p + q·z_t.  The slip law
    y_t = −λ z_t (λ > 0) with ‖z_t‖ = μ z_n gives z_t(λ) = −(Q + λI)⁻¹P and one
    equation in λ, solved by bisection on log λ (sliding: ‖z_t(0)‖ > μ z_n).
    """
    r = blk.row
    Dr = D[rows]
    K = Dr @ E
    rhs = np.column_stack((-(Dr @ z_fixed + c[rows]), -Dr[:, r], -Dr[:, r + 1]))
    W = _solve_lin(K, rhs)
    Z = E @ W                      # columns: z at z_t = 0, and its change per z_t1, z_t2
    Z[:, 0] += z_fixed
    Z[r, 1] += 1.0
    Z[r + 1, 2] += 1.0
    Y = D @ Z
    Y[:, 0] += c
    P, Q = Y[r:r + 2, 0], Y[r:r + 2, 1:]
    p0, q = Z[r + 2, 0], Z[r + 2, 1:]
    Q = 0.5 * (Q + Q.T)
    mu = blk.mu

    def zt_of(lam):
        a, b_, d = Q[0, 0] + lam, Q[0, 1], Q[1, 1] + lam
        det = a * d - b_ * b_
        return np.array([-(d * P[0] - b_ * P[1]) / det, -(a * P[1] - b_ * P[0]) / det])

    def g(lam):
        zt = zt_of(lam)
        return math.hypot(zt[0], zt[1]) - mu * (p0 + q @ zt), zt

    scale = max(abs(Q[0, 0]) + abs(Q[1, 1]), 1e-300)
    lo, hi = 1e-14 * scale, scale
    ghi = g(hi)[0]
    while ghi > 0.0 and hi < 1e30 * scale:
        hi *= 1e3
        ghi = g(hi)[0]
    glo = g(lo)[0]
    if glo > 0.0 and ghi <= 0.0:
        # Illinois regula falsi on t = log λ (superlinear, stays bracketed)
        a, b = math.log(lo), math.log(hi)
        fa, fb = glo, ghi
        zt = None
        for _ in range(100):
            t = b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
            ft, zt = g(math.exp(t))
            if ft == 0.0 or abs(b - a) < 1e-15 * max(1.0, abs(t)):
                break
            if ft * fb < 0.0:
                a, fa = b, fb
                b, fb = t, ft
            else:
                b, fb = t, ft
                fa *= 0.5
            if abs(ft) <= 1e-14 * (1.0 + mu * abs(p0)):
                break
    elif mu == 0.0 or ghi > 0.0:  # frictionless: no tangential reaction
        zt = np.zeros(2)
    else:
        zt = zt_of(lo)
    z = Z[:, 0] + Z[:, 1] * zt[0] + Z[:, 2] * zt[1]
    return z


def _linear(D, c, blocks, modes, dirs):
    """z, y for fixed modes (sliding directions ``dirs`` solved or refined in place)."""
    rows, E, z_fixed, slides = _assemble(D, c, blocks, modes, dirs)
    if not rows:
        return z_fixed, D @ z_fixed + c
    if not slides:
        if not z_fixed.any():  # only held rows: a principal sub-block of D
            z = np.zeros(c.size)
            z[rows] = _solve_lin(D[np.ix_(rows, rows)], -c[rows])
        else:
            Dr = D[rows]
            z = z_fixed + E @ _solve_lin(Dr @ E, -(Dr @ z_fixed + c[rows]))
        y = D @ z
        y += c
        return z, y
    if len(slides) == 1:
        b = slides[0]
        rows, E, z_fixed, _ = _assemble(D, c, blocks, modes, dirs, open_slide=b)
        z = _one_slide(D, c, blocks[b], rows, E, z_fixed)
        y = D @ z + c
        r = blocks[b].row
        norm = math.hypot(y[r], y[r + 1])
        if norm > 0.0:
            dirs[b] = (y[r] / norm, y[r + 1] / norm)
        return z, y
    for _ in range(50):  # several sliding contacts: fixed-point on the directions
        Dr = D[rows]
        z = z_fixed + E @ _solve_lin(Dr @ E, -(Dr @ z_fixed + c[rows]))
        y = D @ z + c
        moved = False
        for b in slides:
            r = blocks[b].row
            norm = math.hypot(y[r], y[r + 1])
            if norm > 0.0:
                d_new = (y[r] / norm, y[r + 1] / norm)
                d = dirs[b]
                if abs(d_new[0] - d[0]) + abs(d_new[1] - d[1]) > 1e-13:
                    moved = True
                dirs[b] = (0.5 * (d[0] + d_new[0]), 0.5 * (d[1] + d_new[1]))
                nd = math.hypot(*dirs[b]) or 1.0
                dirs[b] = (dirs[b][0] / nd, dirs[b][1] / nd)
        if not moved:
            break
        rows, E, z_fixed, _ = _assemble(D, c, blocks, modes, dirs)
    return z, y


def _switch(z, y, blocks, modes, dirs, vtol, ftol) -> bool:
    """Check every block's law; switch the violating ones. True if all hold."""
    z, y = z.tolist(), y.tolist()  # plain floats: indexing numpy arrays per row is slower
    ok = True
    for b, blk in enumerate(blocks):
        r, mode = blk.row, modes[b]
        if blk.kind == BOX:
            zi, yi = z[r], y[r]
            if mode == 0:
                if zi > blk.hi + ftol:
                    modes[b] = -1
                elif zi < blk.lo - ftol:
                    modes[b] = 1
                else:
                    continue
            elif mode > 0:
                if yi >= -vtol:
                    continue
                modes[b] = 0
            else:
                if yi <= vtol:
                    continue
                modes[b] = 0
        elif blk.kind == UNI:
            if mode:
                # held: pushes (z ≥ 0) and holds (y = 0); y > 0 on a held row means the
                # rows contradict each other (two stops of one joint within a step): release
                if z[r] >= -ftol and y[r] <= 100.0 * vtol:
                    continue
                modes[b] = 0
            else:
                if y[r] >= -vtol:
                    continue
                modes[b] = 1
        else:
            zt0, zt1, zn = z[r], z[r + 1], z[r + 2]
            if mode == SEP:
                if y[r + 2] >= -vtol:
                    continue
                modes[b] = STICK
            elif mode == STICK:
                zt = math.hypot(zt0, zt1)
                if zn < -ftol:
                    modes[b] = SEP
                elif zt > blk.mu * zn + ftol:
                    modes[b] = SLIDE
                    dirs[b] = (-zt0 / zt, -zt1 / zt)
                else:
                    continue
            else:
                d = dirs[b]
                if zn < -ftol:
                    modes[b] = SEP
                elif y[r] * d[0] + y[r + 1] * d[1] <= vtol:  # stopped or reversed
                    modes[b] = STICK
                else:
                    # the friction must oppose the slip found (several sliding contacts:
                    # the directions' fixed point may not have converged yet): else the
                    # next iteration goes on from these directions
                    yt = math.hypot(y[r], y[r + 1])
                    if abs(y[r] / yt - d[0]) + abs(y[r + 1] / yt - d[1]) <= DIR_TOL:
                        continue
        ok = False
    return ok


def _pgs(D, c, blocks, z, sweeps: int, tol: float):
    """Projected Gauss–Seidel from z; returns (z, y, True) or, not converged within
    ``sweeps``, (z, y, the last sweep's largest change)."""
    Dl = D.tolist()
    zl = z.tolist()
    yl = (D @ z + c).tolist()
    m = len(zl)

    def update(r, delta):
        col = Dl[r]  # D symmetric: column r = row r
        for i in range(m):
            yl[i] += col[i] * delta

    change = math.inf
    for _ in range(sweeps):
        change = 0.0
        for blk in blocks:
            r = blk.row
            if blk.kind != CONE:
                dii = Dl[r][r]
                if dii <= 0.0:
                    continue
                new = zl[r] - yl[r] / dii
                new = min(max(new, blk.lo), blk.hi) if blk.kind == BOX else max(new, 0.0)
                delta = new - zl[r]
                if delta != 0.0:
                    zl[r] = new
                    update(r, delta)
                    change = max(change, abs(delta) * dii)
                continue
            rn = r + 2
            dnn = Dl[rn][rn]
            new = max(zl[rn] - yl[rn] / dnn, 0.0)
            delta = new - zl[rn]
            if delta != 0.0:
                zl[rn] = new
                update(rn, delta)
                change = max(change, abs(delta) * dnn)
            dtt = max(Dl[r][r], Dl[r + 1][r + 1])
            a = zl[r] - yl[r] / dtt
            bb = zl[r + 1] - yl[r + 1] / dtt
            radius = blk.mu * zl[rn]
            norm = math.hypot(a, bb)
            if norm > radius:
                scale = radius / norm if norm > 0.0 else 0.0
                a *= scale
                bb *= scale
            for k, new in ((r, a), (r + 1, bb)):
                delta = new - zl[k]
                if delta != 0.0:
                    zl[k] = new
                    update(k, delta)
                    change = max(change, abs(delta) * dtt)
        if change <= tol:
            return np.array(zl), np.array(yl), True
    return np.array(zl), np.array(yl), change


def _modes_of(z, y, blocks, vtol, ftol):
    modes, dirs = [], []
    for blk in blocks:
        r = blk.row
        dirs.append((1.0, 0.0))
        if blk.kind == BOX:
            if abs(y[r]) <= vtol:
                modes.append(0)
            else:
                modes.append(1 if y[r] > 0.0 else -1)
        elif blk.kind == UNI:
            modes.append(1 if z[r] > ftol else 0)
        else:
            yt = math.hypot(y[r], y[r + 1])
            if z[r + 2] <= ftol:
                modes.append(SEP)
            elif yt <= vtol:
                modes.append(STICK)
            else:
                modes.append(SLIDE)
                dirs[-1] = (y[r] / yt, y[r + 1] / yt)
    return modes, dirs


def solve(D: np.ndarray, c: np.ndarray, blocks: list, modes: list, dirs: list,
          settings: SolverSettings, hint: list | None = None,
          info: list | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Reactions z and constraint velocities y of the step (module doc).

    ``modes``/``dirs`` (per block) are the initial guess and are updated in
    place to the solution's.  When the rows are redundant (more held
    directions than joints, e.g. every joint stuck and a contact sticking)
    the reactions are not unique and the active set can cycle between valid
    splits; the second attempt then adds a compliance of 1e-9 of D's largest
    diagonal entry, which picks the split of least weighted norm (the held
    motion is then still zero: stuck joints are set to rest by the caller).
    ``hint`` (a one-element list, optional) carries which attempt solved the
    last call (0 plain, 1 with compliance) and is tried first.
    When the limits are exhausted (Gauss–Seidel not converged and its polish
    failing) the last Gauss–Seidel iterate is the answer, the fallback: its
    residual (``SolveStats``) is appended to ``info`` when given (None when
    Gauss–Seidel's modes gave the answer, converged: recovered).
    """
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        return _solve(D, c, blocks, modes, dirs, settings, hint, info)


def _pair_stops(blocks, modes) -> None:
    """A held stop's joint slides into it: its friction block takes the bound opposing
    that motion (+1 at an upper stop, −1 at a lower one) instead of holding.

    A stop row (y = ∓v⁺ᵢ + dist/h) and the friction row of the same joint (y = v⁺ᵢ)
    act on one velocity: both held, they contradict each other when dist > 0 (v⁺ᵢ
    = ±dist/h and 0) and are redundant when dist = 0 (only the sum of their
    reactions is determined), so the active set cycles or a least-squares
    compromise slips in.  With the friction at its bound the stop alone holds the
    joint; if it then pulls (z < 0) the switch releases it and the friction holds.
    """
    for b, blk in enumerate(blocks):
        if blk.partner >= 0 and modes[b] == 1:
            f = blk.partner >> 1
            if modes[f] == 0:
                modes[f] = 1 if blk.partner & 1 else -1


def _without_compliance(D, c, blocks, modes, dirs, vtol, settings, z, y):
    """(z, y) solved again on D itself from the modes found with the compliance (up to
    ``EXACT_ITERATIONS`` active-set iterations): held rows then have y = 0 to rounding,
    not −ε z (a sticking contact does not creep), and the other reactions lose the
    compliance's O(ε|z|); the given (z, y) when that fails (redundant rows).  A third
    value: whether it held."""
    trial_modes, trial_dirs = list(modes), list(dirs)
    for _ in range(EXACT_ITERATIONS):
        _pair_stops(blocks, trial_modes)
        ze, ye = _linear(D, c, blocks, trial_modes, trial_dirs)
        if not np.isfinite(ze).all():
            break
        ftol = settings.force_tol * (1.0 + float(np.abs(ze).max(initial=0.0)))
        if _switch(ze, ye, blocks, trial_modes, trial_dirs, vtol, ftol):
            modes[:], dirs[:] = trial_modes, trial_dirs
            return ze, ye, True
    return z, y, False


def _break_cycle(blocks, modes, dirs, before, before_dirs, seen) -> None:
    """After a switch from (``before``, ``before_dirs``) to (modes, dirs): if the new layout
    (its stops paired) is one of ``seen`` (the last ``CYCLE_MEMORY`` solved), only the
    first switched block switches (Murty's least-index rule), in place.

    Switching every violating block at once can cycle: in the issue's drag (−25, 5, 2) N
    a joint on its stop, its friction and the sliding flange went round four layouts.
    """
    probe = list(modes)
    _pair_stops(blocks, probe)
    if tuple(probe) not in seen:
        return
    for b, (new, old) in enumerate(zip(modes, before)):
        if new != old:
            direction = dirs[b]
            modes[:], dirs[:] = before, before_dirs
            modes[b], dirs[b] = new, direction
            return


def _solve(D, c, blocks, modes, dirs, settings, hint, info=None):
    vtol = settings.velocity_tol * (1.0 + float(np.abs(c).max(initial=0.0)))
    guess = (list(modes), list(dirs))
    eps = 1e-9 * float(D.diagonal().max(initial=0.0))
    z = None
    order = (1, 0) if hint and hint[0] == 1 else (0, 1)
    for attempt in order:
        if attempt:
            Dx = D.copy()
            Dx.flat[::c.size + 1] += eps
        else:
            Dx = D
        modes[:], dirs[:] = guess[0], guess[1]
        seen = collections.deque(maxlen=CYCLE_MEMORY)
        for _ in range(max(settings.max_iterations, 0)):
            _pair_stops(blocks, modes)
            seen.append(tuple(modes))
            z, y = _linear(Dx, c, blocks, modes, dirs)
            ftol = settings.force_tol * (1.0 + float(np.abs(z).max(initial=0.0)))
            before, before_dirs = list(modes), list(dirs)
            if not _switch(z, y, blocks, modes, dirs, vtol, ftol):
                _break_cycle(blocks, modes, dirs, before, before_dirs, seen)
            else:
                if hint is not None:
                    hint[:] = [attempt]
                if attempt:
                    return _without_compliance(D, c, blocks, modes, dirs, vtol, settings, z, y)[:2]
                return z, y
    Dx = D + eps * np.eye(c.size)
    start = np.zeros(c.size) if z is None or not np.all(np.isfinite(z)) else z
    for blk in blocks:  # a feasible start for the projections
        if blk.kind == BOX:
            start[blk.row] = min(max(start[blk.row], blk.lo), blk.hi)
    zp, yp, converged = _pgs(Dx, c, blocks, start, settings.max_sweeps,
                             1e-11 * (1.0 + float(np.abs(c).max(initial=0.0))))
    ftol = settings.force_tol * (1.0 + float(np.abs(zp).max(initial=0.0)))
    modes[:], dirs[:] = _modes_of(zp, yp, blocks, 100 * vtol, ftol)
    for _ in range(4):
        _pair_stops(blocks, modes)
        z, y = _linear(Dx, c, blocks, modes, dirs)
        ftol = settings.force_tol * (1.0 + float(np.abs(z).max(initial=0.0)))
        if _switch(z, y, blocks, modes, dirs, vtol, ftol):
            if info is not None:
                info.append(None)
            return _without_compliance(D, c, blocks, modes, dirs, vtol, settings, z, y)[:2]
    # the polish on D itself (with the compliance a held stop's y = −ε z can flip the
    # sliding friction of its joint back and forth)
    modes[:], dirs[:] = _modes_of(zp, yp, blocks, 100 * vtol, ftol)
    z, y, held = _without_compliance(D, c, blocks, modes, dirs, vtol, settings, zp, yp)
    if held:
        if info is not None:
            info.append(None)
        return z, y
    if info is not None:
        info.append(None if converged is True else converged)
    return zp, yp
