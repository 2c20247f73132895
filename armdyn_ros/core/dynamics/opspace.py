"""Operational-space (Cartesian) dynamics of a frame, for 6-, 7- and fewer-DoF arms.

g_E = Λ v̇_E + μ + p + J̄ᵀF with (J: 6×n frame Jacobian, linear rows first,
base axes; v̇_E = J q̈ + J̇ q̇):

* Λ = (J M⁻¹ Jᵀ)⁻¹ (6×6), the Cartesian inertia — written this way, not as
  J⁻ᵀ M J⁻¹, so that redundant arms (n > 6) work;
* J̄ = M⁻¹ Jᵀ Λ, the dynamically consistent generalised inverse;
* μ = J̄ᵀ C q̇ − Λ J̇ q̇ (Coriolis/centrifugal), p = J̄ᵀ G (gravity), J̄ᵀ F (friction).

Λ mixes translational (kg) and rotational (kg·m²) blocks, so its singularity
threshold (relative eigenvalues of J M⁻¹ Jᵀ, see
``manipulability.damped_inverse_eigenvalues``) compares mixed units; arms
with n < 6 (the planar arm) are always flagged ``near_singular`` and get the
regularised inverse in the directions they cannot move in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .manipulability import SINGULAR_TOLERANCE, damped_inverse_eigenvalues


@dataclass
class OperationalSpace:
    """Cartesian dynamics at one state (6-vectors linear first, base axes)."""

    inertia: np.ndarray      # Λ, 6×6
    coriolis: np.ndarray     # μ, 6
    gravity: np.ndarray      # p, 6
    friction: np.ndarray     # J̄ᵀ F, 6
    jbar: np.ndarray         # J̄, n×6
    near_singular: bool


def operational_space(jac: np.ndarray, m_inverse: np.ndarray, coriolis_torque: np.ndarray,
                      gravity_torque: np.ndarray, friction_torque: np.ndarray,
                      jdot_qd: np.ndarray,
                      tolerance: float = SINGULAR_TOLERANCE) -> OperationalSpace:
    """Λ, μ, p and J̄ᵀF from J (6×n), M⁻¹, C q̇, G, F (n,) and J̇ q̇ (6,)."""
    mobility = jac @ m_inverse @ jac.T
    mobility = 0.5 * (mobility + mobility.T)
    values, vectors = np.linalg.eigh(mobility)
    inv_values, near = damped_inverse_eigenvalues(values, tolerance)
    lam = (vectors * inv_values) @ vectors.T
    jbar = m_inverse @ jac.T @ lam
    mu = jbar.T @ coriolis_torque - lam @ jdot_qd
    return OperationalSpace(lam, mu, jbar.T @ gravity_torque, jbar.T @ friction_torque, jbar, near)
