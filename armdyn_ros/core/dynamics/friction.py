"""Joint friction: viscous, Coulomb and Stribeck, per joint.

For joint velocity q̇ (rad/s or m/s) the friction torque (N·m or N) that the
motors must overcome is::

    F(q̇) = (Fc + (Fs − Fc)·exp(−(q̇/vs)²))·sign(q̇) + b·q̇

with b = ``viscous``, Fc = ``coulomb``, Fs = ``static`` (breakaway) and
vs = ``stribeck_velocity``.  vs = 0 means no Stribeck curve (pure Coulomb +
viscous); Fs below Fc is taken as Fs = Fc.

At q̇ = 0 the dry friction is set-valued: anything in [−Fs, Fs].  Inverse
dynamics must pick one value, and picks the one a motor sees when it starts
a joint from rest: ``Fs·sign(q̈)`` (breakaway opposing the commanded
acceleration), and 0 when q̈ = 0 too (holding still: the motors are not
charged for friction, the conservative choice for effort checks since
friction may or may not help to hold a load).  The forward simulator treats
the set-valued force exactly (see ``simulation``).
"""

from __future__ import annotations

import numpy as np

from .model import as_vector


class FrictionModel:
    """Per-joint friction coefficients in model joint order (all >= 0, finite)."""

    FIELDS = ("viscous", "coulomb", "static", "stribeck_velocity")

    def __init__(self, viscous, coulomb, static=None, stribeck_velocity=None):
        n = np.asarray(viscous, dtype=float).reshape(-1).size
        self.viscous = as_vector(viscous, n, "friction.viscous")
        self.coulomb = as_vector(coulomb, n, "friction.coulomb")
        self.static = as_vector(static if static is not None else self.coulomb, n, "friction.static")
        self.stribeck_velocity = as_vector(
            stribeck_velocity if stribeck_velocity is not None else np.zeros(n), n,
            "friction.stribeck_velocity")
        for name in self.FIELDS:
            values = getattr(self, name)
            if np.any(values < 0.0):
                raise ValueError(f"friction.{name}: must be >= 0 (joint {int(np.argmax(values < 0))})")
        self.n = n
        #: breakaway (static) friction magnitude actually used, >= coulomb
        self.breakaway = np.maximum(self.static, self.coulomb)
        has_curve = self.stribeck_velocity > 0.0
        self._peak = np.where(has_curve, self.breakaway - self.coulomb, 0.0)
        self._inv_vs = np.where(has_curve, 1.0 / np.where(has_curve, self.stribeck_velocity, 1.0), 0.0)
        self.has_dry = bool(np.any(self.breakaway > 0.0))
        self._has_curve = bool(np.any(self._peak > 0.0))
        self._has_viscous = bool(np.any(self.viscous > 0.0))
        self.is_zero = not self.has_dry and not self._has_viscous

    @classmethod
    def zeros(cls, n: int) -> "FrictionModel":
        return cls(np.zeros(n), np.zeros(n))

    def dry_magnitude(self, qd: np.ndarray) -> np.ndarray:
        """Magnitude of the dry (Coulomb + Stribeck) part at velocity ``qd`` (no sign, no viscous)."""
        if not self._has_curve:
            return np.broadcast_to(self.coulomb, np.shape(qd))
        ratio = qd * self._inv_vs
        return self.coulomb + self._peak * np.exp(-(ratio * ratio))

    def torque(self, qd: np.ndarray, qdd: np.ndarray | None = None) -> np.ndarray:
        """Friction torque F(q̇) for (n,) or (k, n) velocities (see module doc for q̇ = 0)."""
        if self.is_zero:
            return np.zeros(np.shape(qd))
        force = self.viscous * qd
        if self.has_dry:
            sign = np.sign(qd)
            if self._has_curve:
                ratio = qd * self._inv_vs
                ratio *= ratio
                np.negative(ratio, out=ratio)
                np.exp(ratio, out=ratio)
                ratio *= self._peak
                ratio += self.coulomb
                ratio *= sign
                force += ratio
            else:
                force += self.coulomb * sign
            if qdd is not None and not np.all(qd):
                force = np.where(qd == 0.0, self.breakaway * np.sign(qdd), force)
        return force

    def torque_into(self, out: np.ndarray, qd: np.ndarray, qdd: np.ndarray | None,
                    scratch: np.ndarray) -> np.ndarray:
        """``torque(qd, qdd)`` for one state (n,), written into ``out`` without allocating.

        The per-message form of ``torque``, the same values bit for bit for
        finite ``qd``; ``scratch`` is an (n,) work buffer.  Returns ``out``.
        """
        if not self.has_dry:
            return np.multiply(self.viscous, qd, out=out)
        if self._has_curve:
            np.multiply(qd, self._inv_vs, out=out)
            out *= out
            np.negative(out, out=out)
            np.exp(out, out=out)
            out *= self._peak
            out += self.coulomb
            np.copysign(out, qd, out=out)        # = magnitude·sign(q̇) where q̇ ≠ 0
        else:
            np.copysign(self.coulomb, qd, out=out)
        if self._has_viscous:
            np.multiply(self.viscous, qd, out=scratch)
            np.add(scratch, out, out=out)
        if np.count_nonzero(qd) != qd.size:      # a joint exactly at rest
            rest = qd == 0.0
            out[rest] = 0.0 if qdd is None else (self.breakaway * np.sign(qdd))[rest]
        return out
