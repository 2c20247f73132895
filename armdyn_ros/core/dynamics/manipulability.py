"""Kinematic and dynamic manipulability of the tip (translational part).

Jv is the 3×n linear part of the tip Jacobian in base-frame axes (the
rotational rows are left out: mixing m/s and rad/s in one ellipsoid has no
physical meaning).  With unit joint effort ‖τ̃‖ ≤ 1 and τ = W τ̃:

* velocity ellipsoid      Jv Jvᵀ                 (tip velocity per unit ‖q̇‖)
* acceleration ellipsoid  Jv M⁻¹ W Wᵀ M⁻ᵀ Jvᵀ    (tip acceleration per unit
  effort, velocity terms ignored); its smallest-eigenvalue axis is the
  direction hardest to accelerate.  W = I (``torque_weighting: none``) or
  diag(URDF effort limits) (``effort_limits``, for unequal actuators).
* inertia ellipsoid       Mx = (Jv M⁻¹ Jvᵀ)⁻¹    (translational operational-
  space inertia, kg: the mass the tip feels when pushed in each direction).

Semi-axis lengths are the square roots of the eigenvalues.  Indices are
products of those square roots — Yoshikawa √det(Jv Jvᵀ) and the dynamic
√det(Jv M⁻¹ W Wᵀ M⁻ᵀ Jvᵀ) — with eigenvalues clipped at 0, so an exact
singularity gives 0, never the NaN of √(slightly negative determinant).
Near a singularity Mx is regularised (lifted inverse; see
``damped_inverse_eigenvalues``) and ``near_singular`` is set.

numpy and Eigen's 3×3 eigensolver (via eigenpy), checked against
numpy.linalg.eigh in test/core/test_core_manipulability_eigh.py.  The node
runs it at ``manipulability.max_rate_hz`` (about 15 µs a call,
docs/performance.md).

Axis signs: each axis' largest-magnitude component is positive (the first
one when two tie exactly).  When two components tie in magnitude only up to
rounding (e.g. the axis (2, -1, -2)/3), the sign is rounding's choice.

Every result owns new arrays: a caller may keep it (plots.py keeps a list);
nothing is overwritten by the next call.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import eigenpy
import numpy as np

#: relative eigenvalue threshold (λ_min < tol·λ_max) for ``near_singular``
SINGULAR_TOLERANCE = 1e-6


@dataclass(slots=True)
class Ellipsoid:
    """Eigenvalues ascending (3,) and unit eigenvectors as the columns of ``axes`` (3×3)."""

    eigenvalues: np.ndarray
    axes: np.ndarray


@dataclass(slots=True)
class Manipulability:
    """All manipulability measures at one state; vectors in the base frame."""

    tip_position: np.ndarray
    kinematic_index: float
    dynamic_index: float
    velocity: Ellipsoid
    acceleration: Ellipsoid
    inertia: Ellipsoid
    near_singular: bool

    @property
    def hardest_direction(self) -> np.ndarray:
        """Unit vector (base frame) along which the tip accelerates least per unit effort."""
        return self.acceleration.axes[:, 0]


def damped_inverse_eigenvalues(values: np.ndarray, tolerance: float = SINGULAR_TOLERANCE):
    """Inverse of ascending eigenvalues of a PSD matrix, regularised near singularity.

    Returns (1/max(λ, t), near_singular) with t = tolerance·λ_max: exact for
    every eigenvalue above t; the ones below are lifted to t, so the result
    stays finite (≤ 1/t), continuous in λ and in descending order.
    """
    values = np.maximum(values, 0.0)
    threshold = tolerance * max(float(values[-1]), 1e-300)
    if float(values[0]) >= threshold:
        return 1.0 / values, False
    return 1.0 / np.maximum(values, threshold), True


_COLUMNS = np.arange(9)
_LOCAL = threading.local()


class _Workspace:
    """Per-thread buffers and three reusable 3×3 symmetric eigensolvers.

    The solvers are Eigen's ``SelfAdjointEigenSolver`` (via eigenpy, which
    Pinocchio's Python bindings are built on): tridiagonalisation + implicit
    symmetric QR, backward stable like LAPACK's ``syevd`` behind
    ``numpy.linalg.eigh``; they read the lower triangle, as ``eigh`` does,
    and return ascending eigenvalues with orthonormal eigenvectors
    (test/core checks them against ``eigh`` on random and degenerate
    matrices).  Three solves cost about half of one ``eigh`` call on a
    (3, 3, 3) stack, whose time is numpy's set-up, not arithmetic.
    """

    def __init__(self):
        self.solvers = tuple(eigenpy.SelfAdjointEigenSolver(3) for _ in range(3))
        self.stacks: dict[tuple[int, bool], tuple] = {}

    def stack(self, n: int, weighted: bool) -> tuple:
        """Buffers and their fixed views for n joints (slicing costs as much as arithmetic).

        (S = [Jv; Jv M⁻¹ (; Jv M⁻¹ W)] (6 or 9 × n), Sᵀ, its three row blocks,
        G = S Sᵀ, and G's velocity, acceleration and Jv M⁻¹ Jvᵀ blocks).
        """
        key = (n, weighted)
        bufs = self.stacks.get(key)
        if bufs is None:
            rows = 9 if weighted else 6
            stack, gram = np.empty((rows, n)), np.empty((rows, rows))
            bufs = self.stacks[key] = (stack, stack.T, stack[0:3], stack[3:6], stack[6:9], gram,
                                       gram[0:3, 0:3], gram[-3:, -3:], gram[3:6, 0:3])
        return bufs


def _workspace() -> _Workspace:
    work = getattr(_LOCAL, "work", None)
    if work is None:
        work = _LOCAL.work = _Workspace()
    return work


def symmetric_eig3(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(ascending eigenvalues (3,), orthonormal eigenvectors as columns) of a symmetric 3×3.

    Eigen's ``SelfAdjointEigenSolver`` (lower triangle read), the solver
    ``manipulability`` uses.  New arrays.
    """
    solver = _workspace().solvers[0]
    solver.compute(matrix)
    return solver.eigenvalues(), solver.eigenvectors()


def manipulability(jv: np.ndarray, m_inverse: np.ndarray, tip_position: np.ndarray,
                   weights: np.ndarray | None = None,
                   tolerance: float = SINGULAR_TOLERANCE) -> Manipulability:
    """Measures from Jv (3×n, base axes), M⁻¹ (n×n, same joint order) and optional W diagonal.

    Array-likes of any dtype are accepted (any strides); the result's arrays
    are new: it stays valid after later calls.  One product G = S Sᵀ of
    S = [Jv; Jv M⁻¹ (; Jv M⁻¹ W)] holds all three matrices as blocks (M⁻¹ is
    symmetric, so (Jv M⁻¹) Jvᵀ = Jv M⁻¹ Jvᵀ).
    """
    jv, m_inverse = np.asarray(jv, dtype=float), np.asarray(m_inverse, dtype=float)
    if weights is not None:
        weights = np.asarray(weights, dtype=float)
    work = _workspace()
    stack, stack_t, jv_rows, mob_rows, acc_rows, gram, g_vel, g_acc, g_mob = work.stack(
        jv.shape[1], weights is not None)
    np.copyto(jv_rows, jv)
    # np.dot with out= into C-contiguous buffers: half the call overhead of np.matmul here
    np.dot(jv, m_inverse, out=mob_rows)            # Jv M⁻¹, 3×n
    if weights is not None:
        np.multiply(mob_rows, weights, out=acc_rows)
    np.dot(stack, stack_t, out=gram)
    s_vel, s_acc, s_mob = work.solvers
    s_vel.compute(g_vel)                           # velocity      Jv Jvᵀ
    s_acc.compute(g_acc)                           # acceleration  Jv M⁻¹ W Wᵀ M⁻ᵀ Jvᵀ
    s_mob.compute(g_mob)                           # Jv M⁻¹ Jvᵀ = Mx⁻¹
    # one 3×9 array of the three eigenvector sets, signs made canonical at once
    axes = np.concatenate((s_vel.eigenvectors(), s_acc.eigenvectors(), s_mob.eigenvectors()), axis=1)
    axes *= np.sign(axes[np.abs(axes).argmax(axis=0), _COLUMNS])  # |largest| >= 1/√3: never 0
    values = np.concatenate((s_vel.eigenvalues(), s_acc.eigenvalues(), s_mob.eigenvalues()))
    np.maximum(values, 0.0, out=values)            # clip rounding below 0
    v0, v1, v2, a0, a1, a2, m0, m1, m2 = values.tolist()
    # damped_inverse_eigenvalues, on floats
    threshold = tolerance * max(m2, 1e-300)
    singular_mob = m0 < threshold
    if singular_mob:
        m0, m1, m2 = max(m0, threshold), max(m1, threshold), max(m2, threshold)
    near = singular_mob or v0 < tolerance * max(v2, 1e-300)
    return Manipulability(
        tip_position=np.array(tip_position, dtype=float),
        kinematic_index=math.sqrt(v0) * math.sqrt(v1) * math.sqrt(v2),
        dynamic_index=math.sqrt(a0) * math.sqrt(a1) * math.sqrt(a2),
        velocity=Ellipsoid(values[0:3], axes[:, 0:3]),
        acceleration=Ellipsoid(values[3:6], axes[:, 3:6]),
        inertia=Ellipsoid(np.array((1.0 / m2, 1.0 / m1, 1.0 / m0)), axes[:, 8:5:-1]),
        near_singular=bool(near),
    )
