"""Linearized dynamics at one state: A, B (continuous and semi-implicit Euler) and ∂τ/∂(q, q̇).

State x = (q, q̇) (rad, rad/s; m, m/s), input u = τ (N·m, N), model joint
order (``RobotModel.joint_names``).  The forward dynamics is

    q̈ = a(q, q̇, τ) = M(q)⁻¹ (τ − C(q, q̇)q̇ − G(q) − F(q̇))

with the payload in M, C, G when asked and F the joint friction
(``friction``: viscous b·q̇ plus the dry Coulomb/Stribeck part).  Then

* continuous: ẋ = A x + B u with A = [[0, I], [∂a/∂q, ∂a/∂q̇]], B = [[0], [∂a/∂τ]]
  (∂a/∂τ = M⁻¹, ∂a/∂q̇ includes −M⁻¹ ∂F/∂q̇);
* discrete, the semi-implicit Euler step of the simulator (``EulerKernel``)
  q̇⁺ = q̇ + h a, q⁺ = q + h q̇⁺::

      A_d = [[I + h² ∂a/∂q, h (I + h ∂a/∂q̇)], [h ∂a/∂q, I + h ∂a/∂q̇]]
      B_d = [[h² M⁻¹], [h M⁻¹]]

* inverse dynamics τ = ID(q, q̇, q̈) at q̈ = a(q, q̇, τ): ∂τ/∂q and ∂τ/∂q̇
  (plus ∂F/∂q̇).  Since τ ≡ ID(q, q̇, a(q, q̇, τ)), RNEA's derivatives are
  −M ∂a/∂q and −M ∂a/∂q̇ (rigid part): they come from the ABA derivatives and
  one M(q), not a second derivative pass.

∂F/∂q̇ = b + the Stribeck curve's slope; the Coulomb level is constant, so
its derivative is zero away from q̇ = 0.  At q̇ = 0 exactly the dry friction
is set-valued and not differentiable: every joint at q̇ = 0 is listed in
``joints_at_zero_velocity`` (whatever its friction) and gets the viscous (and no dry) slope, and the
forward dynamics there uses F = b·q̇ = 0 (the friction value of
``FrictionModel.torque`` without an acceleration).  The derivatives are
Pinocchio's analytic ``computeABADerivatives`` (with gravity, the node's
``gravity``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .friction import FrictionModel
from .model import as_vector
from .rigid_body import Dynamics


@dataclass
class Linearization:
    """The linearized dynamics at one state (model joint order); see the module doc."""

    joint_names: list
    a_continuous: np.ndarray    # (2n, 2n)
    b_continuous: np.ndarray    # (2n, n)
    a_discrete: np.ndarray      # (2n, 2n)
    b_discrete: np.ndarray      # (2n, n)
    dtau_dq: np.ndarray         # (n, n)
    dtau_dqd: np.ndarray        # (n, n)
    qdd: np.ndarray             # (n,) the forward dynamics' q̈ at the state
    joints_at_zero_velocity: list


def friction_slope(friction: FrictionModel, qd: np.ndarray) -> np.ndarray:
    """∂F/∂q̇ (n,) of the friction torque, away from q̇ = 0 (at 0: the viscous b only).

    F = (Fc + (Fs − Fc)·exp(−(q̇/vs)²))·sign(q̇) + b·q̇, so
    ∂F/∂q̇ = b − 2 (Fs − Fc) |q̇| / vs² · exp(−(q̇/vs)²) (zero without a Stribeck curve).
    """
    qd = np.asarray(qd, dtype=float)
    slope = friction.viscous.copy()
    vs = friction.stribeck_velocity
    curve = (vs > 0.0) & (friction.breakaway > friction.coulomb)
    if np.any(curve):
        v = np.where(curve, vs, 1.0)
        ratio = qd / v
        peak = np.where(curve, friction.breakaway - friction.coulomb, 0.0)
        slope = slope - 2.0 * peak * np.abs(ratio) / v * np.exp(-ratio * ratio)
    return slope


_SLOPE_OF: list = [None, False]   # the last FrictionModel asked about, and its answer


def _has_slope(friction: FrictionModel) -> bool:
    """Whether ∂F/∂q̇ can be nonzero: a viscous term or a Stribeck curve (cached per model)."""
    if _SLOPE_OF[0] is not friction:
        curve = (friction.stribeck_velocity > 0.0) & (friction.breakaway > friction.coulomb)
        _SLOPE_OF[:] = [friction, bool(np.any(friction.viscous != 0.0) or np.any(curve))]
    return _SLOPE_OF[1]


class _Indices:
    """Per-size constants of ``linearize`` (made once per joint count)."""

    _by_size: dict[int, "_Indices"] = {}

    def __init__(self, n: int):
        self.eye = np.eye(n)
        self.diagonal = np.diag_indices(n)
        #: the top rows of A, [0, I] (n × 2n)
        self.top = np.hstack([np.zeros((n, n)), self.eye])
        #: the diagonal of the right n × n block of an n × 2n matrix
        self.diagonal_right = (np.arange(n), np.arange(n, 2 * n))
        self._euler: tuple[float, np.ndarray] | None = None

    def euler(self, h: float) -> np.ndarray:
        """[[I, hI], [0, I]] (2n × 2n) of the semi-implicit Euler step (the last h kept)."""
        if self._euler is None or self._euler[0] != h:
            n = self.eye.shape[0]
            mat = np.eye(2 * n)
            mat[:n, n:] = h * self.eye
            self._euler = (h, mat)
        return self._euler[1]

    @classmethod
    def of(cls, n: int) -> "_Indices":
        hit = cls._by_size.get(n)
        if hit is None:
            hit = cls._by_size[n] = cls(n)
        return hit


def _state(n: int, positions, velocities, torques) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q, q̇, τ) checked (sizes, NaN/Inf) in one pass; ``as_vector``'s errors otherwise."""
    try:
        values = [np.asarray(positions, dtype=float).reshape(-1),
                  np.zeros(n) if velocities is None else np.asarray(velocities, dtype=float).reshape(-1),
                  np.zeros(n) if torques is None else np.asarray(torques, dtype=float).reshape(-1)]
        if all(v.size == n for v in values) and np.isfinite(np.concatenate(values)).all():
            return values[0], values[1], values[2]
    except (TypeError, ValueError):
        pass
    return (as_vector(positions, n, "position"),
            np.zeros(n) if velocities is None else as_vector(velocities, n, "velocity"),
            np.zeros(n) if torques is None else as_vector(torques, n, "effort"))


#: relative step of the central differences of ``rnea_differences``
RNEA_STEP = 1e-6


def rnea_differences(robot, model: pin.Model, data: pin.Data, angles: np.ndarray, v: np.ndarray,
                     tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(∂a/∂q, ∂a/∂q̇, M⁻¹, a) in Pinocchio's v order, from RNEA and CRBA alone.

    For models whose joints Pinocchio's ABA and its derivatives do not support
    (mimic joints): a = M⁻¹(τ − RNEA(q, q̇, 0)) and ∂a/∂x = −M⁻¹ ∂RNEA(q, q̇, a)/∂x
    by central differences of RNEA (step ``RNEA_STEP`` × max(1, |x|); their error
    is ~1e-10 relative, far below the 1e-6 the service promises).  ``angles`` are the
    joint coordinates (model order), perturbed as coordinates (continuous joints too).
    """
    q = robot.configuration(angles)
    mass = pin.crba(model, data, q)
    mass = np.triu(mass) + np.triu(mass, 1).T
    zero = np.zeros(model.nv)
    qdd = np.linalg.solve(mass, tau - pin.rnea(model, data, q, v, zero))
    n = angles.size
    d_dq = np.empty((model.nv, n))
    d_dv = np.empty((model.nv, model.nv))
    for i in range(n):
        step = RNEA_STEP * max(1.0, abs(angles[i]))
        e = np.zeros(n)
        e[i] = step
        plus = pin.rnea(model, data, robot.configuration(angles + e), v, qdd).copy()
        minus = pin.rnea(model, data, robot.configuration(angles - e), v, qdd).copy()
        d_dq[:, i] = (plus - minus) / (2.0 * step)
    d_dq = d_dq[:, np.argsort(robot.v_index)] if not robot.identity_order else d_dq
    for i in range(model.nv):
        step = RNEA_STEP * max(1.0, abs(v[i]))
        e = np.zeros(model.nv)
        e[i] = step
        plus = pin.rnea(model, data, q, v + e, qdd).copy()
        minus = pin.rnea(model, data, q, v - e, qdd).copy()
        d_dv[:, i] = (plus - minus) / (2.0 * step)
    m_inv = np.linalg.inv(mass)
    return -m_inv @ d_dq, -m_inv @ d_dv, m_inv, qdd


def linearize(dynamics: Dynamics, positions, velocities, torques, time_step: float,
              include_friction: bool = True, include_payload: bool = True) -> Linearization:
    """The linearization of ``dynamics`` at (q, q̇) under the applied ``torques`` (see module doc).

    ``time_step`` h (s) > 0 for the discrete matrices.  ``ValueError`` naming
    the field (``position``, ``velocity``, ``effort``, ``time_step``) for bad input.
    """
    robot = dynamics.robot
    n = robot.n
    angles, qd, tau = _state(n, positions, velocities, torques)
    const = _Indices.of(n)
    h = float(time_step)
    if not (math.isfinite(h) and h > 0.0):
        raise ValueError(f"time_step: must be a finite number > 0 s, got {time_step}")
    model, data = dynamics.context(include_payload, True)
    q = robot.configuration(angles)
    v = robot.to_pin_v(qd)
    friction = dynamics.friction
    use_friction = include_friction and not friction.is_zero
    slope = None
    if use_friction:
        applied = tau - friction.torque(qd)
        if _has_slope(friction):          # viscous or a Stribeck curve (Coulomb alone: none)
            slope = friction_slope(friction, qd)
    else:
        applied = tau
    try:
        ddq_dq, ddq_dv, ddq_dtau = pin.computeABADerivatives(model, data, q, v,
                                                             robot.to_pin_v(applied))
        qdd_pin = data.ddq.copy()
    except (RuntimeError, ValueError):    # e.g. mimic joints: "does not support Joint Mimic"
        ddq_dq, ddq_dv, ddq_dtau, qdd_pin = rnea_differences(
            robot, model, data, angles, v, robot.to_pin_v(applied))
    back = robot.from_pin_matrix
    m_inv = back(ddq_dtau)      # full and symmetric (Pinocchio's Python binding fills both halves)
    # τ = ID(q, q̇, a(q, q̇, τ)) for every state, so ∂ID/∂x = −M ∂a/∂x (x = q, q̇; the
    # rigid-body part): RNEA's derivatives from ABA's and one M(q) (CRBA) instead of a
    # second derivative pass (the same to round-off as computeRNEADerivatives; tested)
    mass = pin.crba(model, data, q)   # as Dynamics.mass_matrix: the binding returns the full M
    # A = [[0, I], [∂a/∂q, ∂a/∂q̇]] (the applied τ held: friction added below) and
    # [∂τ/∂q, ∂τ/∂q̇] = −M [∂a/∂q, ∂a/∂q̇]
    a_cont = np.empty((2 * n, 2 * n))
    a_cont[:n] = const.top
    a_low = a_cont[n:]
    a_low[:, :n] = back(ddq_dq)
    a_low[:, n:] = back(ddq_dv)
    dtau = np.matmul(back(mass), a_low)
    np.negative(dtau, out=dtau)
    if slope is not None:
        a_low[:, n:] -= m_inv * slope
        dtau[const.diagonal_right] += slope
    b_cont = np.zeros((2 * n, n))
    b_cont[n:] = m_inv
    # semi-implicit Euler v⁺ = v + h a, q⁺ = q + h v⁺:
    # A_d = [[I, hI], [0, I]] + [[h² ∂a/∂x], [h ∂a/∂x]], B_d = [[h² M⁻¹], [h M⁻¹]]
    a_disc = np.empty((2 * n, 2 * n))
    np.multiply(a_low, h, out=a_disc[n:])
    np.multiply(a_disc[n:], h, out=a_disc[:n])
    a_disc += const.euler(h)
    b_disc = np.empty((2 * n, n))
    np.multiply(m_inv, h, out=b_disc[n:])
    np.multiply(b_disc[n:], h, out=b_disc[:n])
    at_rest = ([] if qd.all() else
               [name for name, value in zip(robot.joint_names, qd) if value == 0.0])
    return Linearization(list(robot.joint_names), a_cont, b_cont, a_disc, b_disc,
                         dtau[:, :n], dtau[:, n:], robot.from_pin_v(qdd_pin), at_rest)
