"""Time-optimal retiming of a joint path under torque, velocity and acceleration limits.

The path is the cubic spline (``toppra.SplineInterpolator``, not-a-knot) through
the waypoints (k, n), model joint order, parameterised by the cumulative
joint-space distance s.  TOPP-RA (toppra, reachability analysis) finds the
fastest rest-to-rest ṡ(s) on a grid of s under

* |q̇ⱼ| ≤ ``velocity_scaling`` × URDF velocity limit,
* |q̈ⱼ| ≤ the given acceleration limit (optional, per joint),
* |τⱼ| ≤ ``effort_scaling`` × URDF effort limit, with τ from this package's
  inverse dynamics (``Dynamics.inverse_dynamics``: the robot, gravity and,
  when asked, the payload) plus the dry friction as toppra models it
  (breakaway magnitude × sign(q'(s)), a conservative bound of
  Coulomb/Stribeck).

The torque constraint is toppra's canonical form a(s)s̈ + b(s)ṡ² + c(s) with
a = ID(q, 0, q'), b = ID(q, q', q'') − c, c = ID(q, 0, 0) (this package's
RNEA in batch, no friction) and the friction added: the dry part (breakaway
× sign(q')) to c; the viscous part β√x (β = b·q', x = ṡ², outside toppra's
form) bounded by its tangent at a previous solution x₀, √x ≤ (x + x₀)/(2√x₀),
on the side where it adds to the torque (``VISCOUS_ROUNDS`` solves move x₀
to the last solution).  Limits are given per grid point.

toppra's answer is only enforced at its grid points, so it is then **checked
and repaired**: the trajectory is sampled at ``sample_rate`` (constant s̈ per
grid interval, as toppra's own solution; q̇ = q'ṡ, q̈ = q's̈ + q''ṡ²), every
sample's torque is computed by ``Dynamics.inverse_dynamics_batch`` (the code
of ``~/inverse_dynamics``, friction and payload as requested) and, where a
sample exceeds a limit, the limits of the grid points around it are tightened
by the excess and toppra solves again, until every sample is within (at most
``MAX_REPAIRS`` rounds; then the whole time axis is slowed: ṡ² × λ², which
scales the inertial and Coriolis torques and q̈ by λ² and q̇ by λ).  The result is guaranteed: every returned sample is within
the scaled limits (``RetimeResult.peak_effort_ratio`` ≤ 1), or a
``ValueError`` is raised.

The spline may overshoot between waypoints; a path whose spline leaves a joint's
position limits is refused naming the two waypoints.

A path that no speed makes feasible, because gravity (with the payload)
alone exceeds ``effort_scaling`` × limit at some waypoint, is refused naming
the waypoint index and the joint (``path.points[i]``).

Units: rad, rad/s, rad/s², m for prismatic joints, N·m (N), s, Hz.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from time import perf_counter

import numpy as np

from .model import as_batch
from .rigid_body import Dynamics

#: rounds of local slow-down before the whole time axis is slowed
MAX_REPAIRS = 40
#: rounds in all (local then global) before giving up
MAX_ROUNDS = 80
#: repairs aim at this fraction of a limit (sampling moves between rounds)
REPAIR_TARGET = 0.995
#: stand-ins for absent (infinite) URDF limits in toppra's linear programs
NO_VELOCITY_LIMIT = 1e4
NO_EFFORT_LIMIT = 1e9
#: toppra solves that move the tangent bound of the viscous friction
VISCOUS_ROUNDS = 3
#: most grid points of one retiming
MAX_GRID = 4000


@dataclass
class RetimeResult:
    """A retimed trajectory (model joint order), sampled at the requested rate from t = 0."""

    times: np.ndarray            # (k,) s, 0 .. duration
    positions: np.ndarray        # (k, n)
    velocities: np.ndarray       # (k, n)
    accelerations: np.ndarray    # (k, n)
    efforts: np.ndarray          # (k, n) inverse dynamics of each sample
    duration: float              # s
    peak_effort_ratio: np.ndarray  # (n,) max |τ| / (effort_scaling × limit); 0 without a limit
    limiting_joint: str
    grid_points: int
    repairs: int                 # rounds of slow-down after toppra
    toppra_seconds: float        # time spent in toppra (constraints + solve)


def _import_toppra():
    try:
        import toppra
        import toppra.algorithm
        import toppra.constraint
    except ImportError as exc:   # a dependency of requirements.txt
        raise RuntimeError(f"toppra is not installed ({exc})") from None
    logging.getLogger("toppra").setLevel(logging.ERROR)
    return toppra


def _scaling(value, name: str) -> float:
    value = float(value)
    if not (np.isfinite(value) and 0.0 < value <= 1.0):
        raise ValueError(f"{name}: must be in (0, 1], got {value}")
    return value


class _Profile:
    """ṡ²(s) on the grid (x), constant s̈ per interval; times and samples of it."""

    def __init__(self, grid: np.ndarray, x: np.ndarray):
        self.grid = grid
        self.ds = np.diff(grid)
        self.x = np.maximum(x, 0.0)

    def timing(self) -> np.ndarray:
        sd = np.sqrt(self.x)
        dt = 2.0 * self.ds / (sd[:-1] + sd[1:])
        return np.concatenate([[0.0], np.cumsum(dt)])

    def sample(self, times: np.ndarray, t_grid: np.ndarray):
        """(interval index, s, ṡ, s̈) at ``times``."""
        i = np.clip(np.searchsorted(t_grid, times, side="right") - 1, 0, len(self.ds) - 1)
        sdd_all = (self.x[1:] - self.x[:-1]) / (2.0 * self.ds)
        tau = times - t_grid[i]
        sd0 = np.sqrt(self.x[i])
        sdd = sdd_all[i]
        s = np.minimum(self.grid[i] + sd0 * tau + 0.5 * sdd * tau * tau, self.grid[i + 1])
        sd = np.sqrt(np.maximum(self.x[i] + 2.0 * sdd * (s - self.grid[i]), 0.0))
        return i, s, sd, sdd


def spline_path(points: np.ndarray, grid_points: int | None = None):
    """(toppra path, grid, kept) of waypoints (k, n): the not-a-knot cubic spline through the
    distinct consecutive waypoints over s = cumulative joint-space distance, the grid
    (``grid_points`` uniform in s, default max(201, 4 × waypoints), plus the waypoints' s)
    and the indices into ``points`` of the waypoints kept."""
    toppra = _import_toppra()
    step = np.linalg.norm(np.diff(points, axis=0), axis=1)
    kept = np.flatnonzero(np.concatenate([[True], step > 1e-12]))
    path_pts = points[kept]
    if len(path_pts) < 2:
        raise ValueError("path.points: the waypoints do not move (need two distinct positions)")
    ss = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path_pts, axis=0), axis=1))])
    path = toppra.SplineInterpolator(ss, path_pts)
    count = int(min(max(grid_points or max(201, 4 * len(path_pts)), 2), MAX_GRID))
    return path, np.unique(np.concatenate([np.linspace(0.0, ss[-1], count), ss])), kept


class _GridConstraint:
    """Factory of toppra constraints with per-grid-point limits (toppra imported lazily)."""

    def __init__(self, toppra):
        base = toppra.constraint.LinearConstraint
        colloc_to_interp = toppra.constraint.linear_constraint.canlinear_colloc_to_interpolate

        class Linear(base):
            """a u + b⁺ x + c⁺ <= limit and a u + b⁻ x + c⁻ >= −limit per grid point
            (u = s̈, x = ṡ²; (N+1, n) arrays), interpolation scheme."""

            def __init__(self, a, upper, lower, limit):
                super().__init__()
                self.dof = a.shape[1]
                (b_up, c_up), (b_lo, c_lo) = upper, lower
                self.abc = (np.hstack([a, a]), np.hstack([b_up, b_lo]), np.hstack([c_up, c_lo]))
                self.limit = limit
                self.set_discretization_type(toppra.constraint.DiscretizationType.Interpolation)

            def compute_constraint_params(self, path, gridpoints):
                a, b, c = self.abc
                n = self.dof
                F = np.zeros((len(gridpoints), 2 * n, 2 * n))
                F[:, :n, :n] = np.eye(n)
                F[:, n:, n:] = -np.eye(n)
                g = np.concatenate([self.limit, self.limit], axis=1)
                return colloc_to_interp(a, b, c, F, g, None, None, gridpoints, identical=False)

        class SpeedBound(base):
            """0 <= ṡ² <= bound per grid point."""

            def __init__(self, bound):
                super().__init__()
                self.dof = 1
                self.bound = bound

            def compute_constraint_params(self, path, gridpoints):
                xbound = np.column_stack([np.zeros(len(gridpoints)), self.bound])
                return None, None, None, None, None, None, xbound

        self.Linear, self.SpeedBound = Linear, SpeedBound


def _speed_bound(dp: np.ndarray, vel: np.ndarray) -> np.ndarray:
    """Largest ṡ² per grid point with |q'ⱼ ṡ| <= velⱼ (vel (N+1, n))."""
    with np.errstate(divide="ignore"):
        ratio = np.where(np.abs(dp) > 1e-12, vel / np.abs(dp), np.inf)
    return np.minimum(np.min(ratio, axis=1) ** 2, NO_VELOCITY_LIMIT ** 2)


def retime(dynamics: Dynamics, waypoints, velocity_scaling: float = 1.0,
           effort_scaling: float = 1.0, acceleration_limits=None, sample_rate: float = 100.0,
           include_payload: bool = True, include_friction: bool = True,
           max_points: int | None = None, grid_points: int | None = None) -> RetimeResult:
    """The time-optimal trajectory along ``waypoints`` (k, n) within the limits (module doc).

    ``acceleration_limits`` (n,) rad/s² (m/s²) or None; ``max_points`` caps the
    number of output samples; ``grid_points`` overrides the grid size
    (default max(201, 4 × waypoints)).  ``ValueError`` naming the field
    (``path.points[i]``, ``velocity_scaling``, ``effort_scaling``,
    ``acceleration_limits``, ``sample_rate``) for a refusal.
    """
    robot = dynamics.robot
    n = robot.n
    velocity_scaling = _scaling(velocity_scaling, "velocity_scaling")
    effort_scaling = _scaling(effort_scaling, "effort_scaling")
    rate = float(sample_rate)
    if not (np.isfinite(rate) and 0.0 < rate <= 1e5):
        raise ValueError(f"sample_rate: must be in (0, 100000] Hz, got {sample_rate}")
    points = as_batch(waypoints, n, "path.points")
    if acceleration_limits is not None and len(acceleration_limits):
        alim = np.asarray(acceleration_limits, dtype=float).reshape(-1)
        if alim.size != n or np.isnan(alim).any() or (alim <= 0.0).any():
            raise ValueError(f"acceleration_limits: expected {n} values > 0 (one per joint, "
                             "rad/s^2 or m/s^2), or none")
    else:
        alim = None
    tau_limit = effort_scaling * robot.effort_limits
    vel_limit = velocity_scaling * robot.velocity_limits
    for name, lo, hi, column in zip(robot.joint_names, robot.lower_limits, robot.upper_limits,
                                    points.T):
        bad = np.flatnonzero((column < lo - 1e-9) | (column > hi + 1e-9))
        if bad.size:
            raise ValueError(f"path.points[{int(bad[0])}]: joint {name} at {column[bad[0]]:.6g} "
                             f"is outside its limits [{lo:.6g}, {hi:.6g}]")
    gravity = dynamics.inverse_dynamics_batch(points, include_friction=False,
                                              include_payload=include_payload)
    over = np.abs(gravity) > tau_limit
    if over.any():
        i, j = (int(v) for v in np.argwhere(over)[0])
        raise ValueError(
            f"path.points[{i}]: gravity alone needs |tau| = {abs(gravity[i, j]):.4f} at joint "
            f"{robot.joint_names[j]}, more than effort_scaling x limit = {tau_limit[j]:.4f}; "
            "no timing can follow this path")
    toppra = _import_toppra()
    started = perf_counter()
    path, grid, kept = spline_path(points, grid_points)
    kinds = _GridConstraint(toppra)
    # the canonical coefficients on the grid (our inverse dynamics, batch)
    p, dp, ddp = path(grid), path(grid, 1), path(grid, 2)
    outside = (p < robot.lower_limits - 1e-9) | (p > robot.upper_limits + 1e-9)
    if outside.any():
        row, j = (int(v) for v in np.argwhere(outside)[0])
        after = int(np.searchsorted(path.ss_waypoints, grid[row], side="right")) - 1
        after = min(max(after, 0), len(kept) - 2)
        raise ValueError(
            f"path.points: the spline through the waypoints leaves the position limits of joint "
            f"{robot.joint_names[j]} between path.points[{int(kept[after])}] and "
            f"[{int(kept[after + 1])}] (it overshoots there: add waypoints)")
    ident = dict(include_friction=False, include_payload=include_payload)
    c = dynamics.inverse_dynamics_batch(p, **ident)
    a = dynamics.inverse_dynamics_batch(p, None, dp, **ident) - c
    b = dynamics.inverse_dynamics_batch(p, dp, ddp, **ident) - c
    friction = dynamics.friction
    use_friction = include_friction and not friction.is_zero
    if use_friction:
        c = c + friction.breakaway * np.sign(dp)
    torque_bound = np.tile(np.where(np.isfinite(tau_limit), tau_limit, NO_EFFORT_LIMIT)
                           * (1.0 - 1e-9), (len(grid), 1))
    vel_bound = np.tile(np.where(np.isfinite(vel_limit), vel_limit, NO_VELOCITY_LIMIT)
                        * (1.0 - 1e-9), (len(grid), 1))
    acc_bound = None if alim is None else np.tile(
        np.where(np.isfinite(alim), alim, NO_EFFORT_LIMIT) * (1.0 - 1e-9), (len(grid), 1))
    beta = friction.viscous * dp if use_friction else np.zeros_like(dp)
    has_viscous = bool(np.any(beta != 0.0))

    def solve(x0: np.ndarray | None) -> np.ndarray:
        """toppra under the current bounds; viscous β√x bounded by its tangent at ``x0``."""
        upper, lower = (b, c), (b, c)
        if has_viscous and x0 is not None:
            # √x <= (x + x₀)/(2√x₀) for every x >= 0 (tangent of a concave function), and
            # β√x has the sign of β: an upper bound where β > 0, a lower one where β < 0
            r0 = np.sqrt(np.maximum(x0, 1e-6 * max(float(x0.max()), 1e-12)))[:, None]
            slope, offset = beta / (2.0 * r0), beta * r0 / 2.0
            upper = (b + np.where(beta > 0, slope, 0.0), c + np.where(beta > 0, offset, 0.0))
            lower = (b + np.where(beta < 0, slope, 0.0), c + np.where(beta < 0, offset, 0.0))
        limits = [kinds.SpeedBound(_speed_bound(dp, vel_bound)),
                  kinds.Linear(a, upper, lower, torque_bound)]
        if acc_bound is not None:
            zero = np.zeros_like(dp)
            limits.append(kinds.Linear(dp, (ddp, zero), (ddp, zero), acc_bound))
        solver = toppra.algorithm.TOPPRA(limits, path, gridpoints=grid)
        _, sd_vec, _ = solver.compute_parameterization(0.0, 0.0)
        if sd_vec is None or not np.isfinite(sd_vec).all():
            raise ValueError(
                "path: no timing within the limits was found (toppra: the path is not "
                "controllable; gravity plus friction may exceed effort_scaling x limit between "
                "waypoints, or the limits leave no motion)")
        x = np.maximum(np.asarray(sd_vec, dtype=float) ** 2, 0.0)
        if not (x[1:-1] > 0.0).all():
            raise ValueError("path: toppra found a zero path velocity inside the path (a pose "
                             "where the limits leave no motion)")
        return x

    x = solve(None)
    if has_viscous:
        # start from a slower guess (the tangent at a too-fast x₀ may leave no motion), then
        # move the tangent to each solution: every solve is feasible for the next one
        guess = x / 4.0
        for _ in range(VISCOUS_ROUNDS):
            x = solve(guess)
            guess = x
    tangent = x
    toppra_seconds = perf_counter() - started
    profile = _Profile(grid, x)
    effort_finite = np.isfinite(tau_limit)
    safe_tau = np.where(effort_finite, tau_limit, np.inf)
    safe_vel = np.where(np.isfinite(vel_limit), vel_limit, np.inf)
    safe_acc = np.full(n, np.inf) if alim is None else alim
    repairs = 0
    for round_ in range(MAX_ROUNDS + 1):
        t_grid = profile.timing()
        duration = float(t_grid[-1])
        if not np.isfinite(duration):
            raise ValueError("path: the retimed duration is not finite")
        count = int(np.floor(duration * rate + 1e-9)) + 1
        times = np.arange(count) / rate
        if times[-1] < duration - 1e-12:
            times = np.append(times, duration)
            count += 1
        if max_points is not None and count > max_points:
            raise ValueError(
                f"sample_rate: {count} output samples ({duration:.3f} s at {rate:g} Hz), more "
                f"than limits.max_trajectory_points = {max_points}")
        interval, s, sd, sdd = profile.sample(times, t_grid)
        q = path(s)
        dq = path(s, 1)
        qd = dq * sd[:, None]
        qdd = dq * sdd[:, None] + path(s, 2) * (sd * sd)[:, None]
        tau = dynamics.inverse_dynamics_batch(q, qd, qdd, include_friction=include_friction,
                                              include_payload=include_payload)
        if not np.isfinite(tau).all():
            raise ValueError("path: the torques along the path are not finite")
        excess = (np.abs(tau) - safe_tau, np.abs(qd) / safe_vel, np.abs(qdd) / safe_acc)
        bad = (excess[0] > 0.0).any(axis=1) | (excess[1] > 1.0).any(axis=1) | \
            (excess[2] > 1.0).any(axis=1)
        if not bad.any():
            break
        if round_ == MAX_ROUNDS:
            raise ValueError("path: the retimed trajectory could not be brought within the "
                             "limits (repair did not converge)")
        repairs += 1
        rows = np.flatnonzero(bad)
        if round_ < MAX_REPAIRS:
            # tighten the limits of the grid points around each bad sample by its excess
            margin = 1e-3 * (round_ + 1)
            for k in rows:
                lo, hi = max(interval[k] - 1, 0), min(interval[k] + 3, len(grid))
                over_tau = np.maximum(excess[0][k], 0.0) + np.where(
                    excess[0][k] > 0.0, margin * safe_tau, 0.0)
                torque_bound[lo:hi] = np.minimum(torque_bound[lo:hi],
                                                 torque_bound[lo:hi] - over_tau)
                vel_bound[lo:hi] /= np.maximum(excess[1][k] * (1.0 + margin), 1.0)
                if acc_bound is not None:
                    acc_bound[lo:hi] /= np.maximum(excess[2][k] * (1.0 + margin), 1.0)
            tangent = solve(tangent if has_viscous else None)
            profile = _Profile(grid, tangent)
        else:
            # slow the whole time axis: ṡ² x λ² with λ from the worst sample
            lam = _global_lambda(dynamics, q[rows], tau[rows], qd[rows], qdd[rows], safe_tau,
                                 safe_vel, safe_acc, include_payload,
                                 friction if include_friction else None)
            profile.x = profile.x * lam * lam
    ratio = np.where(effort_finite,
                     np.abs(tau).max(axis=0) / np.where(effort_finite, tau_limit, 1.0), 0.0)
    limiting = robot.joint_names[int(np.argmax(ratio))] if effort_finite.any() else ""
    return RetimeResult(times, q, qd, qdd, tau, duration, ratio, limiting, len(grid), repairs,
                        toppra_seconds)


def _global_lambda(dynamics, q, tau, qd, qdd, limit, vel, acc, include_payload, friction):
    """The largest λ (bisection, ≤ 0.999) with every given sample within its limits after
    ṡ → λṡ: τ = c + λ²(τ − c − F) + λ·viscous + dry, q̇ → λq̇, q̈ → λ²q̈."""
    c = dynamics.inverse_dynamics_batch(q, include_friction=False, include_payload=include_payload)
    if friction is not None:
        fric = friction.torque(qd, qdd)
        viscous = friction.viscous * qd
    else:
        fric = viscous = np.zeros_like(c)
    d = tau - c - fric
    dry = fric - viscous
    lo, hi = 0.0, 0.999
    for _ in range(50):
        lam = 0.5 * (lo + hi)
        ok = ((np.abs(c + lam * lam * d + lam * viscous + dry) <= limit).all()
              and (lam * np.abs(qd) <= vel).all() and (lam * lam * np.abs(qdd) <= acc).all())
        lo, hi = (lam, hi) if ok else (lo, lam)
    if lo <= 0.0:
        raise ValueError("path: gravity and friction alone exceed the limits along the path")
    return lo
