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

* inverse dynamics τ = ID(q, q̇, q̈) at q̈ = a(q, q̇, τ): ∂τ/∂q (RNEA
  derivatives) and ∂τ/∂q̇ (RNEA's plus ∂F/∂q̇).

∂F/∂q̇ = b + the Stribeck curve's slope; the Coulomb level is constant, so
its derivative is zero away from q̇ = 0.  At q̇ = 0 exactly the dry friction
is set-valued and not differentiable: every joint at q̇ = 0 is listed in
``joints_at_zero_velocity`` (whatever its friction) and gets the viscous (and no dry) slope, and the
forward dynamics there uses F = b·q̇ = 0 (the friction value of
``FrictionModel.torque`` without an acceleration).  The derivatives are
Pinocchio's analytic ``computeABADerivatives`` and
``computeRNEADerivatives`` (with gravity, the node's ``gravity``).
"""

from __future__ import annotations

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


def symmetric_from_upper(mat: np.ndarray) -> np.ndarray:
    """The symmetric matrix whose upper triangle ``mat`` holds (Pinocchio fills only that part)."""
    upper = np.triu(mat)
    return upper + np.triu(upper, 1).T


def linearize(dynamics: Dynamics, positions, velocities, torques, time_step: float,
              include_friction: bool = True, include_payload: bool = True) -> Linearization:
    """The linearization of ``dynamics`` at (q, q̇) under the applied ``torques`` (see module doc).

    ``time_step`` h (s) > 0 for the discrete matrices.  ``ValueError`` naming
    the field (``position``, ``velocity``, ``effort``, ``time_step``) for bad input.
    """
    robot = dynamics.robot
    n = robot.n
    angles = as_vector(positions, n, "position")
    qd = as_vector(velocities, n, "velocity") if velocities is not None else np.zeros(n)
    tau = as_vector(torques, n, "effort") if torques is not None else np.zeros(n)
    h = float(time_step)
    if not (np.isfinite(h) and h > 0.0):
        raise ValueError(f"time_step: must be a finite number > 0 s, got {time_step}")
    model, data = dynamics.context(include_payload, True)
    q = robot.configuration(angles)
    v = robot.to_pin_v(qd)
    friction = dynamics.friction
    use_friction = include_friction and not friction.is_zero
    if use_friction:
        applied = tau - friction.torque(qd)
        slope = friction_slope(friction, qd)
    else:
        applied = tau
        slope = np.zeros(n)
    ddq_dq, ddq_dv, ddq_dtau = pin.computeABADerivatives(model, data, q, v, robot.to_pin_v(applied))
    qdd_pin = data.ddq.copy()
    back = robot.from_pin_matrix
    m_inv = back(symmetric_from_upper(np.array(ddq_dtau)))
    da_dq = back(np.array(ddq_dq))
    da_dqd = back(np.array(ddq_dv)) - m_inv * slope[np.newaxis, :]
    dtau_dq, dtau_dv, _ = pin.computeRNEADerivatives(model, data, q, v, qdd_pin)
    dtau_dq = back(np.array(dtau_dq))
    dtau_dqd = back(np.array(dtau_dv)) + np.diag(slope)
    eye, zero = np.eye(n), np.zeros((n, n))
    a_cont = np.block([[zero, eye], [da_dq, da_dqd]])
    b_cont = np.vstack([zero, m_inv])
    dv_dq, dv_dqd = h * da_dq, eye + h * da_dqd
    a_disc = np.block([[eye + h * dv_dq, h * dv_dqd], [dv_dq, dv_dqd]])
    b_disc = np.vstack([h * h * m_inv, h * m_inv])
    at_rest = [name for name, value in zip(robot.joint_names, qd) if value == 0.0]
    return Linearization(list(robot.joint_names), a_cont, b_cont, a_disc, b_disc,
                         dtau_dq, dtau_dqd, robot.from_pin_v(qdd_pin), at_rest)
