"""Fixed-step integrators of M(q)q̈ + C(q,q̇)q̇ + G(q) = τ + Σ Jₖᵀwₖ − friction.

Everything here works in Pinocchio's velocity order on "angles" x (one
coordinate per joint, rad or m; continuous joints unwrapped) and velocities v,
with a zero-order-hold torque τ (N·m or N) per step.  ``simulation`` converts
from and to model joint order.  Each kernel advances its own state in place
with ``step(tau, out)`` and, when ``out`` (a row of 3n or 5n floats) is given,
writes what that step started from (see ``record`` of each class).

* ``Rk4Kernel`` — classical 4-stage Runge–Kutta (4 ABA calls per step).
  Friction, if any, is the smooth F(q̇) of ``friction`` (sign(0) = 0), so it
  cannot hold a joint still: use it for smooth problems.
* ``EulerKernel`` — semi-implicit Euler, 1 ABA call per step,
  friction explicit as in rk4.
* ``StickSlipKernel`` — Moreau–Jean time stepping: viscous friction implicit
  (h·B added to the armature of a private copy of the model, so ABA and M⁻¹
  give (M + hB)⁻¹), dry Coulomb/Stribeck friction and joint stops as
  set-valued reactions solved exactly per step (the step's problem of
  ``contact_solver`` with only joint rows: the one solver of contact steps
  too), q⁺ = q + h v⁺.  A stuck joint has v = 0.0 exactly and keeps its
  position bit for bit.

Joint stops: ``StickSlipKernel`` treats a position limit as a unilateral
constraint coupled through M (the joint lands exactly on the limit and the
velocity into it is removed by the stop's reaction, which is part of the
recorded reaction r).  ``Rk4Kernel``/``EulerKernel`` apply an inelastic stop
after the step: position clamped to the limit, that joint's velocity into the
limit set to 0 (no reaction torque is recorded for it).
"""

from __future__ import annotations

import functools

import numpy as np
import pinocchio as pin

from ..dynamics.model import forward_dynamics, has_mimic, inverse_mass
from ..dynamics.rigid_body import Dynamics
from ..dynamics.friction import FrictionModel
from . import contact_solver as cs


class Plant:
    """The Pinocchio model one simulation integrates, and its data in velocity order.

    A private copy of the dynamics' model (payload included); gravity is set
    to zero when ``gravity_compensation`` is on, which is the same as adding
    G(q) to the input at every instant.  ``wrenches`` (``ExternalWrench`` list)
    are constant in their frames.
    """

    def __init__(self, dynamics: Dynamics, include_friction: bool = True,
                 gravity_compensation: bool = False, wrenches=()):
        robot = dynamics.robot
        base, _ = dynamics.context(True, True)  # payload + gravity, shared cache
        self.model = pin.Model(base)
        if gravity_compensation:
            self.model.gravity = pin.Motion.Zero()
        self.data = self.model.createData()
        self.fext = dynamics.compile_wrenches(wrenches)
        self.n = n = robot.n
        if self.model.nv != n:
            raise ValueError("robot_description: only 1-DoF joints can be simulated")
        #: model-order index i lives at Pinocchio index v_index[i]; to_pin = x[inv]
        self.v_index = robot.v_index
        self.inv = np.argsort(robot.v_index)
        fr = dynamics.friction if include_friction else FrictionModel.zeros(n)
        if not robot.identity_order:
            fr = FrictionModel(*(getattr(fr, f)[self.inv] for f in FrictionModel.FIELDS))
        self.friction = fr
        self.lower = robot.lower_limits[self.inv].astype(float)
        self.upper = robot.upper_limits[self.inv].astype(float)
        self.has_limits = bool(np.isfinite(self.lower).any() or np.isfinite(self.upper).any())
        # configuration from angles: identity unless continuous joints (nq = 2 each)
        self.robot = robot
        self.q_is_x = bool(self.model.nq == n)

    def to_pin(self, x: np.ndarray) -> np.ndarray:
        """(…, n) model order → Pinocchio velocity order (a copy)."""
        return x[..., self.inv]

    def from_pin(self, x: np.ndarray) -> np.ndarray:
        """(…, n) Pinocchio velocity order → model order (a copy)."""
        return x[..., self.v_index]

    def configuration(self, x: np.ndarray) -> np.ndarray:
        """Pinocchio q (nq,) from angles x (velocity order); x itself when they coincide."""
        return x if self.q_is_x else self.robot.configuration(self.from_pin(x))

    def accel_function(self):
        """a(x, v, τ) = M⁻¹(τ − F(v) + Σ Jᵀw − C v − G) by ABA, specialised once."""
        model, data, fext = self.model, self.data, self.fext
        aba = forward_dynamics if has_mimic(model) else pin.aba   # ABA has no mimic joints
        fr = None if self.friction.is_zero else self.friction.torque
        cfg = None if self.q_is_x else self.configuration
        if fr is None and cfg is None and fext is None:
            return functools.partial(aba, model, data)
        cfg = cfg or (lambda x: x)
        if fext is None:
            if fr is None:
                return lambda x, v, tau: aba(model, data, cfg(x), v, tau)
            return lambda x, v, tau: aba(model, data, cfg(x), v, tau - fr(v))
        if fr is None:
            return lambda x, v, tau: aba(model, data, cfg(x), v, tau, fext)
        return lambda x, v, tau: aba(model, data, cfg(x), v, tau - fr(v), fext)

    def clamp_to_limits(self, x: np.ndarray, v: np.ndarray) -> None:
        """Inelastic stop in place: x clamped into [lower, upper], velocity into a limit zeroed."""
        below = x < self.lower
        above = x > self.upper
        x[below] = self.lower[below]
        x[above] = self.upper[above]
        v[below & (v < 0.0)] = 0.0
        v[above & (v > 0.0)] = 0.0


def _outside(values: list[float], lower: list[float], upper: list[float]) -> bool:
    """True if any value is outside [lower, upper] (plain Python: faster than numpy for n ≤ 10)."""
    for x, lo, hi in zip(values, lower, upper):
        if x < lo or x > hi:
            return True
    return False


class _BufferedKernel:
    """State in two alternating (rows, n) buffers; row 0 = x, row 1 = v.

    The next state is one ``ndarray.dot`` of a small coefficient matrix with
    the current buffer (the cheapest numpy call for these tiny vectors).
    ``_pair`` = (current, next), each a tuple (buffer, its rows..., its first
    two rows as one (2, n) view).
    """

    rows = 3
    record_rows = 3

    def __init__(self, plant: Plant, h: float):
        self.plant = plant
        self.n = n = plant.n
        bufs = [np.zeros((self.rows, n)), np.zeros((self.rows, n))]
        self._pair = tuple((b,) + tuple(b[i] for i in range(self.rows)) + (b[:2],) for b in bufs)
        self._lower = plant.lower.tolist()
        self._upper = plant.upper.tolist()
        self._has_limits = plant.has_limits
        self.set_step(h)

    @property
    def x(self) -> np.ndarray:
        return self._pair[0][1]

    @property
    def v(self) -> np.ndarray:
        return self._pair[0][2]

    def reset(self, x: np.ndarray, v: np.ndarray) -> None:
        buf = self._pair[0][0]
        buf[0] = x
        buf[1] = v

    def new_records(self, count: int) -> np.ndarray:
        """Output rows for ``count`` samples, (count, record_rows, n)."""
        return np.empty((count, self.record_rows, self.n))


class Rk4Kernel(_BufferedKernel):
    """Classical RK4; record = [x, v, a] at the step start (a of the first stage).

    Buffer rows [x₀, v₀, a₁, a₂, a₃, a₄]: each stage state and the final
    update are linear combinations of them, one ``dot`` each.
    """

    rows = 6

    def __init__(self, plant: Plant, h: float):
        n = plant.n
        self._stage = [np.zeros((2, n)) for _ in range(3)]
        self._stage_rows = [(st, st[0], st[1]) for st in self._stage]
        self.accel = plant.accel_function()
        super().__init__(plant, h)

    def set_step(self, h: float) -> None:
        self.h = h = float(h)
        hh = 0.5 * h
        self._coef = [
            np.array([[1.0, hh, 0.0, 0.0, 0.0, 0.0], [0.0, 1.0, hh, 0.0, 0.0, 0.0]]),
            np.array([[1.0, hh, hh * hh, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, hh, 0.0, 0.0]]),
            np.array([[1.0, h, 0.0, h * hh, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0, h, 0.0]]),
        ]
        c = h * h / 6.0
        final = np.array([[1.0, h, c, c, c, 0.0], [0.0, 1.0, h / 6.0, h / 3.0, h / 3.0, h / 6.0]])
        self._fixed = (self.accel, *self._coef, final, *(a for row in self._stage_rows for a in row))

    def step(self, tau: np.ndarray, out: np.ndarray | None = None) -> None:
        cur, nxt = self._pair
        self._pair = (nxt, cur)
        buf, x, v, a1, a2, a3, a4, _ = cur
        accel, c2, c3, c4, cf, s2, x2, v2, s3, x3, v3, s4, x4, v4 = self._fixed
        a1[...] = accel(x, v, tau)
        if out is not None:
            out[...] = buf[:3]
        c2.dot(buf, out=s2)
        a2[...] = accel(x2, v2, tau)
        c3.dot(buf, out=s3)
        a3[...] = accel(x3, v3, tau)
        c4.dot(buf, out=s4)
        a4[...] = accel(x4, v4, tau)
        cf.dot(buf, out=nxt[-1])
        if self._has_limits and _outside(nxt[1].tolist(), self._lower, self._upper):
            self.plant.clamp_to_limits(nxt[1], nxt[2])


class EulerKernel(_BufferedKernel):
    """Semi-implicit Euler: v⁺ = v + h a(q, v), q⁺ = q + h v⁺; record = [x, v, a]."""

    def __init__(self, plant: Plant, h: float):
        self.accel = plant.accel_function()
        super().__init__(plant, h)

    def set_step(self, h: float) -> None:
        self.h = h = float(h)
        self._coef = np.array([[1.0, h, h * h], [0.0, 1.0, h]])

    def step(self, tau: np.ndarray, out: np.ndarray | None = None) -> None:
        cur, nxt = self._pair
        self._pair = (nxt, cur)
        buf = cur[0]
        cur[3][...] = self.accel(cur[1], cur[2], tau)
        if out is not None:
            out[...] = buf
        self._coef.dot(buf, out=nxt[-1])
        if self._has_limits and _outside(nxt[1].tolist(), self._lower, self._upper):
            self.plant.clamp_to_limits(nxt[1], nxt[2])


class StickSlipKernel(_BufferedKernel):
    """Moreau–Jean step with set-valued dry friction and joint stops (module doc).

    record (5n floats) = [x, v, v⁺, r, μ] of the step: start state, end
    velocity, the dry-friction + stop reaction r acting on the joints, and the
    dry-friction magnitude μ used (breakaway at rest, Stribeck at the current
    speed otherwise).  The joint acceleration of the step is (v⁺ − v)/h and the
    net joint torque τ − B v⁺ + r, so that M(q)a + C(q,v)v + G(q) − Σ Jᵀw
    equals it.

    Per step, cheapest first: all moving joints sliding with the friction of
    their current direction (one ABA, accepted if no velocity changes sign and
    no limit is crossed: then no reaction but ∓μ acts); all joints at rest (one
    RNEA: held if every required torque is within ±μ); otherwise the step's
    problem — a ``BOX`` row per joint with dry friction, a ``UNI`` row per stop
    the joint may reach — solved by ``contact_solver`` (the compiled
    ``_native_contact.Step`` with no contact pairs when built), the same
    problem and solver as a contact step without its contact rows.  A stuck
    joint ends with v⁺ = 0.0 and its position bit for bit, a joint arriving at
    a stop exactly on it.
    """

    record_rows = 5

    def __init__(self, plant: Plant, h: float, settings: cs.SolverSettings | None = None,
                 stats: cs.SolveStats | None = None):
        n = plant.n
        #: the step problem's iteration limits; its fallbacks (steps answered by
        #: projected Gauss–Seidel's last iterate), shared with a ``ContactKernel``
        self.settings = settings or cs.SolverSettings()
        self.stats = stats if stats is not None else cs.SolveStats()
        fr = plant.friction
        self._viscous = fr.viscous.copy()
        self._has_viscous = bool(np.any(self._viscous > 0.0))
        self._dry = fr.has_dry
        self._fr = fr
        self._coulomb = fr.coulomb.copy()
        self._breakaway = fr.breakaway.copy()
        has_curve = fr.stribeck_velocity > 0.0
        self._curve = bool(np.any(has_curve & (fr.breakaway > fr.coulomb)))
        # without a curve a joint at rest still needs the breakaway value, not Fc
        self._rest_differs = bool(np.any(~has_curve & (fr.breakaway > fr.coulomb)))
        self._const_mu = not self._curve and not self._rest_differs
        self._neg_coulomb = -self._coulomb
        self._zero = np.zeros(n)
        self._cfg = None if plant.q_is_x else plant.configuration
        model, data, fext = plant.model, plant.data, plant.fext
        #: the model's own armature (rotor inertia); the step adds h·B to it
        self._base_armature = model.armature.copy()
        aba = forward_dynamics if has_mimic(model) else pin.aba   # ABA has no mimic joints
        if fext is None:
            self._aba = functools.partial(aba, model, data)
        else:
            self._aba = lambda q, v, tau: aba(model, data, q, v, tau, fext)
        #: (signs, sliding friction −μ·sign(v) or None) of the last verified all-sliding
        #: step, valid for the next step
        self._carry: tuple | None = None
        # the compiled step with no contact (``_native_contact.Step`` with no frames, pairs
        # or surfaces): the scene is the limits (and an identity base)
        step_type = getattr(cs.KERNEL, "Step", None)
        self._native = None if step_type is None else step_type(
            np.concatenate((plant.lower, plant.upper, np.eye(3).reshape(-1), np.zeros(3))),
            n, 0, 0, 0, plant.has_limits)
        self._none = np.zeros(0)
        self._res = np.empty(2 * n + 2)
        self._u = np.empty(n)
        self._eye = np.eye(n)
        #: M⁻¹ at q (+ h·B armature), and b(q, v) − Σ Jᵀw (RNEA at q̈ = 0)
        self._minv = functools.partial(inverse_mass, model, data)
        if not has_mimic(model):
            self._minv = functools.partial(pin.computeMinverse, model, data)
        zero = self._zero
        if fext is None:
            self._bias = lambda q, v: pin.rnea(model, data, q, v, zero)
        else:
            self._bias = lambda q, v: pin.rnea(model, data, q, v, zero, fext)
        #: every joint has constant dry friction: "all sliding" is "all moving"
        self._all_dry = self._const_mu and bool(np.all(self._coulomb > 0.0))
        super().__init__(plant, h)

    def set_step(self, h: float) -> None:
        """Step length (s); the viscous friction is folded into the armature h·B."""
        self.h = h = float(h)
        self.plant.model.armature = self._base_armature + h * self._viscous
        self._carry = None
        self._coef = np.array([[1.0, h, h * h], [0.0, 1.0, h]])
        if self._native is not None:
            self.settings.bind(self._native, h)

    def new_records(self, count: int) -> np.ndarray:
        return np.empty((count, 5 * self.n))

    def reset(self, x: np.ndarray, v: np.ndarray) -> None:
        super().reset(x, v)
        self._carry = None
        if self._native is not None:  # its warm start: the modes of the last solve
            self.settings.bind(self._native, self.h)   # (a run sees settings changed before it)
            self._native.warm[:-1] = cs.ABSENT

    # ------------------------------------------------ the public step API
    # (what ``contact_kernel.ContactKernel`` and the C ``FreeStep`` use: the state, a
    # free step, undo, and the pieces of a constrained step; nothing private)

    @property
    def previous(self) -> tuple[np.ndarray, np.ndarray]:
        """(x, v) before the last step (the state ``undo`` returns to)."""
        old = self._pair[1]
        return old[1], old[2]

    @property
    def velocity_buffers(self) -> tuple[np.ndarray, np.ndarray]:
        """The two velocity arrays ``v`` alternates between (never reallocated)."""
        return self._pair[0][2], self._pair[1][2]

    def save(self) -> tuple:
        """A token of the current state and carried guess, for ``undo`` after a step."""
        return self._pair, self._carry

    def undo(self, saved: tuple) -> None:
        """Back to the state of ``save`` (the step taken since is forgotten)."""
        self._pair, self._carry = saved

    def next_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(x⁺, v⁺) arrays of the next state, for a step computed outside (a contact step);
        ``advance`` then makes them the current state."""
        nxt = self._pair[1]
        return nxt[1], nxt[2]

    def advance(self) -> None:
        """The next state (written into ``next_state``) becomes the current one."""
        cur, nxt = self._pair
        self._pair = (nxt, cur)
        self._carry = None

    def configuration(self, x: np.ndarray) -> np.ndarray:
        """Pinocchio configuration of x (x itself when q = x)."""
        return x if self._cfg is None else self._cfg(x)

    def free_velocity(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """u = v + h q̈ without any dry friction or stop (viscous implicit)."""
        u = self._aba(q, v, tau - self._viscous * v if self._has_viscous else tau)
        u *= self.h
        u += v
        return u

    def step_inverse_inertia(self, q: np.ndarray) -> np.ndarray:
        """hW = h (M + hB)⁻¹ at q."""
        A = inverse_mass(self.plant.model, self.plant.data, q)  # or CRBA for mimic joints
        A *= self.h
        return A

    def dry_friction(self, v: np.ndarray) -> np.ndarray | None:
        """Dry friction magnitudes μ at velocity v; None without dry friction."""
        return self._mu(v) if self._dry else None

    @property
    def constant_friction(self) -> bool:
        """μ does not depend on the velocity (no Stribeck curve, breakaway = Coulomb)."""
        return self._const_mu

    def _mu(self, v: np.ndarray) -> np.ndarray:
        """Dry friction magnitude per joint: breakaway at rest, Stribeck(|v|) when sliding."""
        mu = self._fr.dry_magnitude(v) if self._curve else self._coulomb
        if self._rest_differs:
            mu = np.where(v == 0.0, self._breakaway, mu)
        return mu

    def _held(self, q, tau, mu) -> np.ndarray | None:
        """All joints at rest: the reaction holding them, or None if one exceeds ±μ."""
        plant, zero = self.plant, self._zero
        if plant.fext is None:
            r = pin.rnea(plant.model, plant.data, q, zero, zero) - tau
        else:
            r = pin.rnea(plant.model, plant.data, q, zero, zero, plant.fext) - tau
        for ri, mi in zip(r.tolist(), mu.tolist()):
            if ri > mi or ri < -mi:
                return None
        return r

    def step(self, tau: np.ndarray, out: np.ndarray | None = None) -> None:
        cur, nxt = self._pair
        self._pair = (nxt, cur)
        buf, x, v = cur[0], cur[1], cur[2]
        q = x if self._cfg is None else self._cfg(x)
        tau_v = tau - self._viscous * v if self._has_viscous else tau
        if not self._dry:
            mu = r = self._zero
            if self._has_limits and self._resting(x, v.tolist()):
                # frictionless joints resting on a stop: held there if pushed into it
                r = self._constrained(q, x, v, tau_v, mu, nxt)
            else:
                cur[3][...] = self._aba(q, v, tau_v)
                self._coef.dot(buf, out=nxt[-1])
                if self._has_limits and _outside(nxt[1].tolist(), self._lower, self._upper):
                    r = self._constrained(q, x, v, tau_v, mu, nxt)
        else:
            mu = self._coulomb if self._const_mu else self._mu(v)
            guess = self._carry
            self._carry = None
            if guess is not None:
                r = self._sliding(q, x, v, cur, nxt, tau_v, mu, *guess)
            else:
                vl = v.tolist()
                if not any(vl):  # all at rest: can the dry friction hold them all?
                    r = self._held(q, tau, mu)
                    if r is not None:
                        nxt[1][...] = x
                        nxt[2][...] = 0.0
                    else:
                        r = self._constrained(q, x, v, tau_v, mu, nxt)
                elif all(vl) if self._all_dry else \
                        all(vi != 0.0 or mi == 0.0 for vi, mi in zip(vl, mu.tolist())):
                    signs = np.sign(v)
                    r0 = self._neg_coulomb * signs if self._const_mu else None
                    r = self._sliding(q, x, v, cur, nxt, tau_v, mu, signs, r0)
                else:  # some joints stuck, some moving
                    r = self._constrained(q, x, v, tau_v, mu, nxt)
        if out is not None:
            np.concatenate((x, v, nxt[2], r, mu), out=out)

    def _resting(self, x, vl) -> bool:
        """Some joint at rest exactly on a position limit."""
        return any(vi == 0.0 and (xi == lo or xi == hi) for xi, vi, lo, hi in
                   zip(x.tolist(), vl, self._lower, self._upper))

    def _sliding(self, q, x, v, cur, nxt, tau_v, mu, signs, r0) -> np.ndarray:
        """Guess: every moving joint keeps its direction (friction ∓μ, r0); one ABA, then
        verify (no direction changes, no limit crossed), else the step's problem.  Returns r.

        A verified guess holds for the next step too (same directions), so it is
        carried over: with constant μ the sliding friction r0 is not recomputed.
        """
        if r0 is None:
            r0 = -(mu * signs)
        cur[3][...] = self._aba(q, v, tau_v + r0)
        self._coef.dot(cur[0], out=nxt[-1])
        for a, b in zip(v.tolist(), nxt[2].tolist()):
            if a * b < 0.0 or (b == 0.0 and a != 0.0):  # a direction would change
                return self._constrained(q, x, v, tau_v, mu, nxt)
        if self._has_limits and _outside(nxt[1].tolist(), self._lower, self._upper):
            return self._constrained(q, x, v, tau_v, mu, nxt)
        self._carry = (signs, r0 if self._const_mu else None)
        return r0

    def _constrained(self, q, x, v, tau_v, mu, nxt) -> np.ndarray:
        """The step's problem (class doc) from x, v; writes x⁺, v⁺ into ``nxt``, returns r
        (a view, valid until the next step)."""
        h, native, u = self.h, self._native, self._u
        A = self._minv(q)
        rhs = tau_v - self._bias(q, v)
        xp, vp = nxt[1], nxt[2]
        if native is None:
            A *= h
            np.dot(A, rhs, out=u)
            u += v
        else:
            cs.KERNEL.free_velocity(A, rhs, v, h, u)  # A becomes hW
            res = self._res
            status, _ = native(A, u, x, v, mu, self._none, self._none, self._none,
                               (vp, xp, res, None), False)
            if status >= 0:
                stats = self.stats
                if status > 1 or stats.last:  # else counting it changes nothing (hot path)
                    stats.count(status, res[-2])
                return res[:self.n]
        return self._constrained_python(A, u, x, v, mu, xp, vp)

    def _constrained_python(self, A, u, x, v, mu, xp, vp) -> np.ndarray:
        """``_constrained`` by ``contact_solver``'s Python implementation (the readable
        reference; used without the compiled kernel or on a singular system it left)."""
        h, lower, upper = self.h, self._lower, self._upper
        xl, vl = x.tolist(), v.tolist()
        frict = tuple(np.flatnonzero(mu > 0.0).tolist())
        stops = cs.stop_candidates(xl, u.tolist(), lower, upper, h) if self._has_limits \
            else set()
        while True:
            order = sorted(stops)
            blocks, keys, parts, stop_rows = cs.joint_blocks(self._eye, mu.tolist(), frict, order)
            bl = [0.0] * len(blocks)
            for j, (i, side) in zip(stop_rows, order):
                bl[j] = cs.stop_rhs(xl[i], lower[i], upper[i], side, h)
            modes = np.array([cs.joint_guess(key, row, vl, bl) for row, key in enumerate(keys)],
                             dtype=np.int64)
            if not blocks:
                vpn, r = u.copy(), np.zeros(self.n)
                break
            info = []
            _, _, vpn, r, _ = cs.solve_step(A, np.concatenate(parts), u, np.array(bl),
                                            cs.Layout.of(blocks), modes,
                                            np.tile([1.0, 0.0], (len(blocks), 1)),
                                            self.settings, kernel=None, info=info)
            self.stats.count_info(info)
            if not (self._has_limits and cs.grow_stops(stops, xl, vpn.tolist(), lower, upper, h)):
                break
        np.multiply(vpn, h, out=xp)
        xp += x
        for row, (key, mode) in enumerate(zip(keys, modes.tolist())):
            if key[0] == "f" and mode == 0:  # stuck: exactly at rest, exactly where it was
                vpn[key[1]] = 0.0
                xp[key[1]] = xl[key[1]]
            elif key[0] == "s" and mode == 1:  # on the stop: v⁺ that of the held row
                i, side = key[1], key[2]
                xp[i] = lower[i] if side < 0 else upper[i]
                vpn[i] = side * bl[row]
        vp[...] = vpn
        return r
