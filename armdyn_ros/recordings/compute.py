"""What armdyn_node would publish for each recorded joint state, computed over arrays.

For the accepted messages of a recording, in order (stamps t in s, positions
q, velocities q̇ in model order):

* q̈ by the node's estimator (``core.dynamics.live.AccelerationEstimator``): the
  reset and restart rules (first message, zero stamp, stamp not after the
  previous, gap > ``max_gap``) are found with array operations, the
  coefficients a = 1 − Δt·g and b = g·Δq̇ (g = 1/(Δt + 1/(2π f_c))) are
  computed for all messages at once with the node's operations, and only the
  recursion q̈ₖ = a·q̈ₖ₋₁ + b runs as a loop, fused with the RNEA loop below,
  so the values are the node's bit for bit;
* τ = RNEA(q, q̇, q̈) + F(q̇, q̈) (payload and gravity as configured), G(q), and
  the base wrench read by the node's own ``core.dynamics.rigid_body.BaseWrench``
  (``Dynamics.base_wrench_reader``) after each row's RNEA, exactly as
  ``core.dynamics.live.LivePipeline.compute`` builds them;
* the manipulability (kinematic and dynamic index, near-singular flag) at
  the node's reduced rate: a message is due when ``manipulability.max_rate_hz``
  says so by input stamps (the node's ``LivePath.manipulability_due`` rule;
  messages with a zero stamp use the log time here, the node clock there);
  the other rows are NaN;
* rows with a non-finite τ, G or base wrench (inputs too large) are dropped
  and counted as ``non_finite_result``, as the node rejects them; the node
  also restarts its q̈ estimate there, which this batch form does not (the
  next messages' q̈ can differ from the node's until the filter forgets, a
  few 1/(2π f_c));
* where efforts were recorded (τ_meas = scale·effort + offset, the node's
  ``estimation.effort_scale``/``effort_offset``): the residual τ_meas − τ
  (N·m or N), and what the node's ``core.estimation.live_estimation.LiveEstimation``
  gives: the momentum observer's external torques on every message, the
  rows at which the node publishes them with the estimated wrench
  (``estimation.max_rate_hz`` on the stamps), and the collision flag
  (``estimation.threshold.<joint>``).  A message without usable efforts
  restarts the observer and gives NaN.  It runs message by message, so its
  state carries across blocks exactly as in the node; its cost per message is
  its Pinocchio pass, which ``core.estimation.observer.observe_batch`` makes per
  sample too.

A recording whose messages name some joints each (several drivers, merged by
``joint_states.Merge``) gives ``compute`` the ``present`` mask: from then on q̈
comes from the node's own per-joint estimator (``AccelerationEstimator``, each
joint differentiated over its own messages), message by message.

``Stream`` carries the estimator and rate state from one block to the next,
so a recording can be processed in blocks of any size with the same result.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from ..core import Dynamics
from ..core.dynamics.live import ACCELERATION_MODES, AccelerationEstimator
from ..core.estimation.observer import MeasuredEffort
from ..core.estimation.live_estimation import EstimationSettings, LiveEstimation

MAX_GAP = 0.1   # s, the node's AccelerationEstimator default


@dataclass
class Outputs:
    """Per-message results (k rows, model order); rows align with the input arrays given."""

    t: np.ndarray            # header stamps, s
    q: np.ndarray
    v: np.ndarray
    acceleration: np.ndarray  # q̈ estimate
    torque: np.ndarray        # τ, N·m / N
    gravity: np.ndarray       # G
    base_wrench: np.ndarray   # (k, 6) [fx fy fz tx ty tz], base frame
    effort: np.ndarray        # recorded, NaN where absent
    residual: np.ndarray      # effort − τ, NaN where no effort
    kinematic_index: np.ndarray   # NaN where not due
    dynamic_index: np.ndarray
    near_singular: np.ndarray     # bool, False where not due
    external: np.ndarray | None = None   # momentum-observer τ_ext (NaN where no effort)
    estimation_due: np.ndarray | None = None   # bool: the node publishes τ_ext and the wrench here
    estimated_wrench: np.ndarray | None = None   # (k, 6) at estimation.frame, NaN where not due
    collision: np.ndarray | None = None   # bool: the node's CollisionDetector says detected


def finite_rows(out: Outputs) -> np.ndarray:
    """Rows whose τ, G and base wrench are all finite (the node rejects the others)."""
    return (np.isfinite(out.torque).all(axis=1) & np.isfinite(out.gravity).all(axis=1)
            & np.isfinite(out.base_wrench).all(axis=1))


def select(out: Outputs, rows: np.ndarray) -> Outputs:
    """The outputs of some rows only."""
    return Outputs(**{name: (value[rows] if isinstance(value, np.ndarray) else value)
                      for name, value in vars(out).items()})


class Stream:
    """The node's outputs for consecutive blocks of one recording (one thread)."""

    def __init__(self, dynamics: Dynamics, acceleration_mode: str = "differentiate",
                 cutoff_hz: float = 20.0, manipulability_rate_hz: float = 10.0,
                 torque_weighting: str = "none", max_gap: float = MAX_GAP,
                 observer_gain=None, effort: MeasuredEffort | None = None,
                 estimation: EstimationSettings | None = None):
        if acceleration_mode not in ACCELERATION_MODES:
            raise ValueError("acceleration.mode: expected 'differentiate' or 'zero'")
        self.dynamics = dynamics
        self.robot = dynamics.robot
        self.differentiate = acceleration_mode == "differentiate"
        self.cutoff_hz = float(cutoff_hz)
        self.max_gap = float(max_gap)
        self.period = 1.0 / manipulability_rate_hz if manipulability_rate_hz > 0.0 else 0.0
        self.torque_weighting = torque_weighting
        dynamics.effort_weights(torque_weighting)   # ValueError now rather than per message
        n = self.robot.n
        # estimator state: the previous message's stamp (None = restart) and velocity, q̈
        self._prev_t: float | None = None
        self._prev_v = np.zeros(n)
        self._acc = np.zeros(n)
        self._last_manip: float | None = None
        self._per_joint: AccelerationEstimator | None = None   # once messages name subsets
        self.measured = effort or MeasuredEffort(n=n)
        self.estimation = None
        if observer_gain is not None:
            settings = estimation or EstimationSettings(
                effort_scale=self.measured.scale, effort_offset=self.measured.offset,
                buffer_seconds=0.0)
            self.estimation = LiveEstimation(dynamics, replace(
                settings, gain=observer_gain, max_gap=max_gap, buffer_seconds=0.0))

    # ----------------------------------------------------------- q̈ pieces
    def _coefficients(self, t: np.ndarray, v: np.ndarray):
        """(a (k,), b (k, n), zero (k,) bool): q̈ₖ = a·q̈ₖ₋₁ + b, or 0 where ``zero``."""
        k = t.shape[0]
        prev_t = np.empty(k)
        prev_t[1:] = t[:-1]
        prev_t[0] = self._prev_t if self._prev_t is not None else np.nan
        prev_v = np.empty_like(v)
        prev_v[1:] = v[:-1]
        prev_v[0] = self._prev_v
        dt = t - prev_t
        # zero stamp: reset; no previous (first, or after a zero stamp), stamp not after it, long gap
        zero = (t <= 0.0) | ~(prev_t > 0.0) | (dt <= 0.0) | (dt > self.max_gap)
        if self._prev_t is None:
            zero[0] = True
        with np.errstate(invalid="ignore", divide="ignore"):
            if self.cutoff_hz > 0.0:
                gain = 1.0 / (dt + 1.0 / (2.0 * math.pi * self.cutoff_hz))   # α/Δt
                a = 1.0 - dt * gain
                b = (v - prev_v) * gain[:, None]
            else:
                a = np.zeros(k)
                b = (v - prev_v) * (1.0 / dt)[:, None]
        a[zero] = 0.0
        b[zero] = 0.0
        # carry the state to the next block (the node's rules: a zero stamp clears prev_t)
        last = float(t[-1])
        self._prev_t = last if last > 0.0 else None
        self._prev_v = v[-1].copy()
        return a, b, zero

    def _due(self, t: np.ndarray, log_t: np.ndarray) -> np.ndarray:
        """Rows at which the node computes the manipulability (its rate rule by stamps)."""
        due = np.zeros(t.shape[0], dtype=bool)
        period = self.period - 1e-9
        last = self._last_manip
        for i, ti in enumerate(np.where(t > 0.0, t, log_t).tolist()):
            if last is None or ti < last or ti - last >= period:
                last = ti
                due[i] = True
        self._last_manip = last
        return due

    # ---------------------------------------------------------------- block
    def compute(self, t: np.ndarray, q: np.ndarray, v: np.ndarray, effort: np.ndarray,
                log_t: np.ndarray | None = None, manipulability: bool = True,
                present: np.ndarray | None = None) -> Outputs:
        """The node's outputs for accepted messages (t (k,), q, v, effort (k, n); ``present``
        (k, n): the joints each message named, the others merged from earlier ones)."""
        k, n = q.shape
        robot, dyn = self.robot, self.dynamics
        model, data = dyn.context(True, True)
        qs = np.ascontiguousarray(q) if robot.q_is_angles else robot.configurations(q)
        identity = robot.identity_order
        vs = np.ascontiguousarray(v) if identity else robot.to_pin_v(v)
        tau = np.empty((k, model.nv))
        grav = np.empty((k, model.nv))
        acc = np.zeros((k, n))
        read_wrench = dyn.base_wrench_reader().read   # the node's, on this context's RNEA
        wrench = np.empty((k, 6))
        rnea, gravity = pin.rnea, pin.computeGeneralizedGravity
        if present is not None and not present.all() and self._per_joint is None:
            self._per_joint = AccelerationEstimator(n, self.cutoff_hz, self.max_gap)
        if k and self.differentiate and self._per_joint is not None:
            update = self._per_joint.update
            full = present is None
            for i, ti in enumerate(t.tolist()):
                joints = None if full or present[i].all() else np.flatnonzero(present[i])
                acc[i] = update(v[i], ti, joints)
                y = acc[i] if identity else robot.to_pin_v(acc[i])
                tau[i] = rnea(model, data, qs[i], vs[i], y)
                wrench[i] = read_wrench()
                grav[i] = gravity(model, data, qs[i])
        elif k and self.differentiate:
            a, b, _ = self._coefficients(t, v)
            if not identity:
                b = robot.to_pin_v(b)
            y = self._acc if identity else robot.to_pin_v(self._acc)
            a_list = a.tolist()
            for i in range(k):
                y = y * a_list[i] + b[i]   # the estimator's (1 − Δt·g)·q̈ + g·Δq̇
                acc[i] = y
                tau[i] = rnea(model, data, qs[i], vs[i], y)
                wrench[i] = read_wrench()
                grav[i] = gravity(model, data, qs[i])
            self._acc = y.copy() if identity else robot.from_pin_v(y)
            if not identity:
                acc = robot.from_pin_v(acc)
        elif k:
            zero = np.zeros(model.nv)
            for i in range(k):
                tau[i] = rnea(model, data, qs[i], vs[i], zero)
                wrench[i] = read_wrench()
                grav[i] = gravity(model, data, qs[i])
        if not identity:
            tau, grav = robot.from_pin_v(tau), robot.from_pin_v(grav)
        if not dyn.friction.is_zero:
            tau += dyn.friction.torque(v, acc)
        kin = np.full(k, np.nan)
        dyn_index = np.full(k, np.nan)
        singular = np.zeros(k, dtype=bool)
        if manipulability and k:
            for i in np.flatnonzero(self._due(t, t if log_t is None else log_t)):
                m = dyn.manipulability(q[i], torque_weighting=self.torque_weighting)
                kin[i], dyn_index[i], singular[i] = m.kinematic_index, m.dynamic_index, m.near_singular
        tau_meas = effort if self.measured.is_identity else effort * self.measured.scale + self.measured.offset
        result = Outputs(t, q, v, acc, tau, grav, wrench, effort, tau_meas - tau, kin, dyn_index,
                         singular)
        if self.estimation is not None:
            self._estimate(t, q, v, effort, result)
        return result

    def _estimate(self, t, q, v, effort, result: Outputs) -> None:
        """The node's ``LiveEstimation`` per message: τ_ext, due rows, wrench, collision flag.

        A message without (usable) efforts is given as ``effort=None``: the observer
        restarts and the row is NaN / not due.
        """
        k, n = q.shape
        external = np.full((k, n), np.nan)
        due = np.zeros(k, dtype=bool)
        wrench = np.full((k, 6), np.nan)
        collision = np.zeros(k, dtype=bool)
        est = self.estimation
        outputs = est.outputs
        have = np.isfinite(effort).all(axis=1).tolist()
        update = est.update
        for i, ok in enumerate(have):
            if not ok:
                update(float(t[i]), q[i], v[i], None)
                continue
            if update(float(t[i]), q[i], v[i], effort[i]):
                due[i] = True
                wrench[i] = outputs.wrench
            external[i] = outputs.external_torques
            collision[i] = outputs.detected
        result.external, result.estimation_due = external, due
        result.estimated_wrench, result.collision = wrench, collision
