"""Moreau–Jean time stepping with point-on-plane contacts, joint friction and stops, coupled.

``ContactKernel`` is the ``stick_slip`` scheme (``integrators.StickSlipKernel``)
with a ``ContactScene``.  A step whose contact points cannot reach any plane
within the step is the plain stick-slip step (same result): a frame origin
moves at most h·Σᵢ Lᵢ|v⁺ᵢ| in a step (``contact.reach_lengths``), and the
kernel keeps a budget — the smallest gap when it was last computed, minus
those bounds since — and only recomputes the gaps when the budget runs out.
That free step is one C call when the kernel is built
(``_native_contact.FreeStep``: the inner step, the record's head, the budget;
the Python ``step`` below is the same), and the contact steps' state is made
at the first contact step, so far from every surface a simulation costs the
plain one plus that call per step.  Otherwise the step is one problem
(``contact_solver``): rows for the dry friction of every joint that has some,
for the stops a joint may reach in the step, and a 3-row block [t1, t2, n]
per (frame, surface) pair that may touch (gap − h·Σ Lᵢ|vᵢ| ≤ 0 for the
start, free and end velocities; the set grows until the end velocities
confirm it), all coupled through hW = h(M + hB)⁻¹.

Drift correction: the normal row's velocity is y_n = n·ṗ⁺ + gap/h ≥ 0, i.e.
the first-order gap at the end of the step gap + h·n·ṗ⁺ is ≥ 0 and, while in
contact, exactly 0: a closing contact lands on the plane within the step
(inelastic, no bounce) and a penetration left by the curvature of the
frame's path (second order, ~h²|ṗ|²/radius while sliding fast) is removed in
the next step (the rows carry ½h·a_c, the curvature term ``_curvature``).
The tangential rows carry it too: y_t = t·(ṗ⁺ + ½h a_c) is the step's mean
slip, (p(q⁺) − p(q))/h to second order, so a sticking contact (y_t = 0)
keeps its point while the arm turns about it, and at rest it moves 0 m.  A
stuck joint ends with velocity 0.0 exactly.

The Pinocchio calls of a contact step (``aba`` for u, ``computeMinverse``,
one ``computeFrameJacobian`` per frame, the curvature term when moving) are
made here; everything after them — candidates, rows, solve, end state,
record — is one call of the compiled kernel's ``_native_contact.Step`` when it
is built (``native.load``; ``ARMDYN_NATIVE=0`` forces the Python path): made at
the first contact step with the kernel's constants (the scene array, the
counts, h and the solver settings), it holds the warm start and its scratch,
and each call takes only the step's quantities.  The
Python path below computes the same step (``test/core/test_native_contact.py``)
and takes over a step the kernel returns (a singular system it could not
decompose).  Both share the warm start: per joint, per (joint, side) stop and
per pair, the modes of the last solved layout.

Record (6n + 8p floats): the stick-slip record [x, v, v⁺, r, μ], then the
contact joint torques Σ J_cᵀ f_c (Pinocchio velocity order) of the step, then
per pair [state, position (3), force (3), gap] in base frame and axes
(position and gap at the step start, force of the step).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from . import contact_solver as cs
from .contact import PAIR_FIELDS, ContactScene
from .integrators import Plant, StickSlipKernel

_KERNEL = cs.KERNEL


def _py_speed(v: np.ndarray) -> float:
    """Σ|vᵢ| in index order (``FreeStep`` sums the same way: same rounding)."""
    return sum(map(abs, v.tolist()))


class _Budget:
    """The free steps' budget of the Python path (``FreeStep.left`` when built)."""

    __slots__ = ("left",)

    def __init__(self):
        self.left = -math.inf


ABSENT = cs.ABSENT
#: the end-gap error (m) of the curvature term taken at v instead of v⁺ that makes a
#: contact step be solved again with the term at v⁺ (``ContactKernel._end_bias``)
END_GAP_TOL = 3e-7

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
#: the frame's Jacobian at q, also placing the frame (data.oMf) on the way
_frame_jacobian = pin.computeFrameJacobian


class ContactKernel:
    """``StickSlipKernel`` plus contacts (module doc); same ``step``/``reset`` interface."""

    def __init__(self, plant: Plant, h: float, scene: ContactScene,
                 settings: cs.SolverSettings | None = None):
        self.settings = settings or cs.SolverSettings()
        #: the steps answered by the solver's fallback (``contact_solver.SolveStats``), the
        #: contact steps' and the inner kernel's joint-only ones
        self.stats = cs.SolveStats()
        self.inner = StickSlipKernel(plant, h, self.settings, self.stats)
        self._inner_step = self.inner.step
        self.plant = plant
        self.scene = scene
        self.n = plant.n
        self._lower, self._upper = plant.lower.tolist(), plant.upper.tolist()
        self.p = len(scene.pairs)
        self._nf = len(scene.frames)
        self._ns = len(scene.surfaces)
        self._reach = scene.reach
        n, p = self.n, self.p
        #: the budget, and the step while it lasts: ``FreeStep`` (compiled, module doc)
        #: replaces the Python ``step`` when built (it calls ``spent``/``checked``)
        #: floats per record row: the inner step's 5n, contact torques n, the pairs
        self._row = 6 * n + PAIR_FIELDS * p
        free_step = getattr(_KERNEL, "FreeStep", None)
        if free_step is not None:
            self._free = self.step = free_step(self.inner, 5 * n, self._row, self)
        else:
            self._free = _Budget()
        #: the last step's pair records (p, PAIR_FIELDS) (``last_pairs``)
        self._free_rec = scene.free_records
        self._pairs_rec = self._free_rec
        self._raw = None
        self._zero = np.zeros(n)
        self._head = 5 * n
        #: a free step's record after its head: zero contact torques, the free pairs
        #: (``ContactScene.free_records``: position and gap filled after the run)
        self._free_tail = np.concatenate((self._zero, self._free_rec.reshape(-1)))
        self._lever_max = float(self._reach.max(initial=0.0))
        self._reach_h = h * self._lever_max
        #: the state of the contact steps, made at the first one (``_prepare``): a
        #: simulation that never comes near a surface does not pay for it
        self._prepared = False
        #: the compiled contact step (``_native_contact.Step``), made there when built
        self._native = None

    def _prepare(self) -> None:
        """The contact steps' state and constants (module doc), once."""
        plant, scene, n, p = self.plant, self.scene, self.n, self.p
        self._structure = None
        self._pair_surface = [k % self._ns for k in range(p)]
        self._pair_frame = np.array([k // self._ns for k in range(p)], dtype=np.intp)
        self._pair_frame_list = self._pair_frame.tolist()
        self._jac = np.zeros((self._nf, 6, n))
        step_type = getattr(_KERNEL, "Step", None)
        if step_type is not None:
            #: the C kernel's step, bound to the constant scene data (one array)
            self._native = step_type(np.concatenate((
                plant.lower, plant.upper, scene.reach.reshape(-1),
                self._pair_frame.astype(float), np.array(self._pair_surface, dtype=float),
                scene.bases_t.reshape(-1), scene.normals.reshape(-1), scene.offsets, scene.mu,
                scene.base_rotation.reshape(-1), scene.base_translation)),
                n, self._nf, p, self._ns, plant.has_limits)
            self._bind_settings()
            #: its warm start (below), shared with the Python path
            self._warm, self._warm_d = self._native.warm, self._native.warm_d
        else:
            self._warm = np.full(3 * n + p + 1, ABSENT, dtype=np.int64)
            self._warm[3 * n + p] = 0
            self._warm_d = np.tile([1.0, 0.0], (p, 1))
        #: warm start: the last solved layout's modes per joint (friction), per
        #: (joint, side) stop (2i lower, 2i + 1 upper) and per pair (+ its slip
        #: direction, ``_warm_d``); ABSENT where that block was not in the layout
        #: (one array: [friction n, stops 2n, pairs p, hint 1])
        self._warm_f = self._warm[:n]
        self._warm_s = self._warm[n:3 * n]
        self._warm_c = self._warm[3 * n:3 * n + p]
        self._hint = self._warm[3 * n + p:]
        self._frict = tuple(np.flatnonzero(plant.friction.coulomb > 0.0).tolist())
        self._eye = np.eye(n)
        self._no_curvature = np.zeros((self._nf, 3))
        self._prepared = True

    def _bind_settings(self) -> None:
        """h and ``settings`` into the compiled step (made, at a reset: a run sees settings
        changed in place before it)."""
        self.settings.bind(self._native, self.inner.h)

    # ------------------------------------------------------------ interface
    @property
    def last_pairs(self) -> np.ndarray:
        """The last step's pair records (p, PAIR_FIELDS), base frame and axes."""
        if self._raw is not None:
            pos, gaps, state, force = self._raw
            scene = self.scene
            rec = np.empty((self.p, PAIR_FIELDS))
            rec[:, 0] = state
            rec[:, 1:4] = scene.to_base_point(pos)[self._pair_frame]
            rec[:, 4:7] = scene.to_base_vector(force)
            rec[:, 7] = gaps
            self._pairs_rec, self._raw = rec, None
        return self._pairs_rec

    def _set_free(self) -> None:
        self._pairs_rec, self._raw = self._free_rec, None

    @property
    def _budget(self) -> float:
        """The distance (m) the contact points may still move before a gap can close.

        Kept as ``_free.left`` = budget / (h·max L), what the free step subtracts
        Σ|v⁺ᵢ| from (one sum, no product per step); ≤ 0 means the next step checks
        contacts.
        """
        left = self._free.left
        return left * self._reach_h if left > 0.0 else left

    @_budget.setter
    def _budget(self, budget: float) -> None:
        free = self._free
        if budget <= 0.0 or math.isnan(budget):
            free.left = -math.inf
        elif self._reach_h == 0.0:
            free.left = math.inf
        else:
            free.left = budget / self._reach_h

    @property
    def h(self) -> float:
        return self.inner.h

    def set_step(self, h: float) -> None:
        self.inner.set_step(h)
        self._reach_h = self.inner.h * self._lever_max
        if self._native is not None:
            self._bind_settings()
        self._budget = -math.inf

    @property
    def x(self) -> np.ndarray:
        return self.inner.x

    @property
    def v(self) -> np.ndarray:
        return self.inner.v

    def reset(self, x: np.ndarray, v: np.ndarray, gaps: np.ndarray | None = None) -> None:
        """State (x, v), no contact modes; ``gaps``: the scene's gaps at x when known."""
        self.inner.reset(x, v)
        self._forget_modes()
        if self._native is not None:
            self._bind_settings()
        self._set_free()
        if gaps is None:
            _, gaps = self.gaps(self._cfg(self.inner.x))
        budget = min(gaps.tolist(), default=math.inf)
        self._budget = budget if budget > 0.0 else -math.inf

    def _forget_modes(self) -> None:
        if self._prepared:
            for warm in (self._warm_f, self._warm_s, self._warm_c):
                warm.fill(ABSENT)

    def new_records(self, count: int) -> np.ndarray:
        """Rows pre-filled as free steps (a free step then writes only its head)."""
        rows = np.empty((count, self._row))
        rows[:, self._head:] = self._free_tail
        return rows

    # ------------------------------------------------------------- geometry
    def gaps(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(frame origins (F, 3) world, gaps (p,)) at configuration q."""
        return self.scene.geometry(self.plant.model, self.plant.data, q)

    def _reach_of(self, v: np.ndarray) -> np.ndarray:
        """Per frame: the most its origin can move in a step at joint velocities v."""
        return self.inner.h * (self._reach @ np.abs(v))

    # ----------------------------------------------------------------- step
    def step(self, tau: np.ndarray, out: np.ndarray | None = None) -> None:
        """One step (the Python path; ``_native_contact.FreeStep`` replaces it when built).

        While the budget lasts, the plain step, then the budget spends Σ|v⁺ᵢ|
        (|ṗ| ≤ Σ Lᵢ|v⁺ᵢ| ≤ max L·Σ|v⁺ᵢ|: the farthest a contact point moves in the
        step, in units of h·max L); ``out``'s tail is pre-filled as a free step
        (``new_records``).  When it runs out, ``spent``; without budget, ``checked``.
        """
        free = self._free
        left = free.left
        if left > 0.0:
            inner = self.inner
            saved = inner.save()
            if out is None:
                self._inner_step(tau)
            else:
                self._inner_step(tau, out[:self._head])
            speed = _py_speed(inner.v)
            left -= speed
            if left > 0.0:
                free.left = left
                return
            self.spent(tau, out, saved, speed)
            return
        self.checked(tau, out)

    def spent(self, tau: np.ndarray, out: np.ndarray | None, saved, speed: float) -> None:
        """The plain step just taken used up the budget: keep it if the gaps at its start
        still exceed its reach (new budget), else undo it and take the contact step.

        ``saved``: the inner kernel's ``save()`` before the step; ``speed``: its Σ|v⁺ᵢ|.
        Called by ``FreeStep`` (public: the C kernel reaches no private name).
        """
        inner = self.inner
        reach = self._reach_h * speed
        x0, v0 = inner.previous
        q0 = self._cfg(x0)
        _, gaps = self.gaps(q0)
        budget = min(gaps.tolist(), default=math.inf)
        if budget > reach:
            self._budget = budget - reach
            self._set_free()
            return
        inner.undo(saved)
        self._contact_step(tau, out, q0, x0, v0)

    def checked(self, tau: np.ndarray, out: np.ndarray | None) -> None:
        """No budget: the contact step from the current state (a free step if nothing is
        within its reach).  Called by ``FreeStep``."""
        x = self.inner.x
        self._contact_step(tau, out, self._cfg(x), x, self.inner.v)

    def _cfg(self, x: np.ndarray) -> np.ndarray:
        return self.inner.configuration(x)

    def _contact_step(self, tau, out, q, x, v) -> None:
        if not self._prepared:
            self._prepare()
        inner, plant, h = self.inner, self.plant, self.inner.h
        model, data, scene = plant.model, plant.data, self.scene
        u = inner.free_velocity(q, v, tau)
        A = inner.step_inverse_inertia(q)
        mu = inner.dry_friction(v)
        if mu is None:
            mu = self._zero
        # per frame: its Jacobian (6 × n, world axes, linear rows first) and origin
        # (one call each; the translation is a copy)
        if self._nf == 1:
            f = scene.frame_ids[0]
            jac = _frame_jacobian(model, data, q, f, LWA)[None]
            pos = data.oMf[f].translation.reshape(1, 3)
        else:
            jac, pos = self._jac, np.empty((self._nf, 3))
            for row, f in enumerate(scene.frame_ids):
                jac[row] = _frame_jacobian(model, data, q, f, LWA)
                pos[row] = data.oMf[f].translation
        if self._native is not None and self._native_step(tau, out, q, x, v, u, A, mu, jac, pos):
            return
        gaps = (pos @ scene.normals.T - scene.offsets).reshape(-1)
        lower, upper = self._lower, self._upper
        reach = self._reach @ np.maximum(np.abs(u), np.abs(v))
        reach *= h
        gl = gaps.tolist()
        frame_of = self._pair_frame_list
        rl = reach.tolist()
        pairs = {k for k, g in enumerate(gl) if g - rl[frame_of[k]] <= 0.0}
        if not pairs and self._free_step(tau, out, q, x, gaps, reach):
            return
        xl = x.tolist()
        # candidate stops and contacts, grown until the end velocities confirm them
        stops = cs.stop_candidates(xl, u.tolist(), lower, upper, h) if plant.has_limits \
            else set()
        frict = self._frict if inner.constant_friction else \
            tuple(np.flatnonzero(mu > 0.0).tolist())
        bias = self._curvature(q, v) if pairs else None

        redo = True
        while True:
            sol = self._solve(A, u, xl, v, mu, frict, sorted(stops), sorted(pairs), gl, jac,
                              bias)
            vp = sol[0]
            grown = plant.has_limits and cs.grow_stops(stops, xl, vp.tolist(), lower, upper, h)
            reach = np.maximum(reach, self._reach_of(vp))
            rl = reach.tolist()
            for k, g in enumerate(gl):
                if g - rl[frame_of[k]] <= 0.0 and k not in pairs:
                    pairs.add(k)
                    grown = True
                    if bias is None:
                        bias = self._curvature(q, v)
            if not grown:
                mid = self._end_bias(q, v, vp, bool(pairs), bias) if redo else None
                if mid is None:
                    break
                bias, redo = mid, False  # the curvature at v⁺ (``_native_step``)
        vp, r, tc, (state, force), stuck, landed = sol
        xp, vp_next = inner.next_state()
        self.stats.count_info(self._info)  # the last solve's answer is the step's
        np.multiply(vp, h, out=xp)
        xp += x
        for i in stuck:
            vp[i] = 0.0
            xp[i] = xl[i]
        for i, side in landed:  # on the limit, v⁺ the held row's own (y = ∓v⁺ᵢ + dist/h = 0)
            xp[i] = lower[i] if side < 0 else upper[i]
            vp[i] = side * cs.stop_rhs(xl[i], lower[i], upper[i], side, h)
        vp_next[...] = vp
        inner.advance()
        self._budget = min(gl, default=math.inf) - max(rl, default=0.0)
        self._raw = (pos, gaps, state, force)
        if out is not None:
            np.concatenate((x, v, vp, r, mu, tc, self.last_pairs.reshape(-1)), out=out)

    def _native_step(self, tau, out, q, x, v, u, A, mu, jac, pos) -> bool:
        """The step by the C kernel (``_native_contact.Step``: candidates, problem, solve,
        the end state and the record); False leaves it to the Python path (a singular
        solve the kernel could not handle)."""
        inner, n, p, nf, step = self.inner, self.n, self.p, self._nf, self._native
        xp, vp = inner.next_state()
        # r, τ_c, gaps, reach, states, forces, residual, the curvature bound (``_end_bias``)
        res = np.empty(2 * n + 5 * p + nf + 2)
        outputs = (vp, xp, res, out)
        bias = self._curvature(q, v)
        status, budget = step(A, u, x, v, mu, jac, pos, bias, outputs, True)
        gaps = res[2 * n:2 * n + p]
        if status == 4:  # no pair within reach at the start
            reach = res[2 * n + p:2 * n + p + nf]
            if self._free_step(tau, out, q, x, gaps.copy(), reach.copy()):
                return True
            xp, vp = inner.next_state()
            outputs = (vp, xp, res, out)
            status, budget = step(A, u, x, v, mu, jac, pos, bias, outputs, False)
        if status < 0:
            return False
        end = self._end_bias(q, v, vp, (gaps, res[2 * n + p:2 * n + p + nf]), bias, res[-1])
        if end is not None:  # the step again with the curvature at v⁺
            status, budget = step(A, u, x, v, mu, jac, pos, end, outputs, False)
            if status < 0:
                return False
        self.stats.count(status, res[-2])
        inner.advance()
        self._budget = budget
        state = res[2 * n + p + nf:2 * n + 2 * p + nf]
        self._raw = (pos, gaps, state, res[2 * n + 2 * p + nf:-2].reshape(p, 3))
        return True

    def _end_bias(self, q, v, vp, near, bias, bound=None) -> np.ndarray | None:
        """The curvature term at the end velocity v⁺ when a pair is within the step's reach
        and it differs from ``bias`` (the one the step took) by more than ``END_GAP_TOL``
        in the end gap; None otherwise.  ``near``: True/False, or (gaps (p,), reach (F,))
        to decide it from (only computed when the velocity changed enough); ``bound``: the
        bound below when known (the C step computes it).

        q⁺ = q + h v⁺ moves the frame origin by h J v⁺ + ½h² a_c(v⁺) + O(h³): the term
        belongs to v⁺; the step takes it at v (``_curvature``) and, when the bound
        |a_c(v⁺) − a_c(v)| ≤ 2 max L · Σ|v⁺ⱼ − vⱼ| · (Σ|vⱼ| + Σ|v⁺ⱼ|) (a_c quadratic in
        the velocity) times ½h² exceeds ``END_GAP_TOL`` (an impact, a stop, a whip of
        the arm) and the term at v⁺ itself differs by more than that, once more at v⁺.
        """
        h = self.inner.h
        if bound is None:
            change = float(np.abs(vp - v).sum())
            bound = h * h * self._lever_max * change * float(np.abs(v).sum() + np.abs(vp).sum())
        if not bound > END_GAP_TOL:
            return None
        if not isinstance(near, bool):
            gaps, reach = near
            near = bool((gaps - reach[self._pair_frame] <= 0.0).any())
        if not near:
            return None
        end = self._curvature(q, vp.copy()).copy()
        if bias is None or not 0.5 * h * h * float(np.abs(end - bias).max(initial=0.0)) <= \
                END_GAP_TOL:
            return end
        return None

    def _free_step(self, tau, out, q, x, gaps, reach) -> bool:
        """The plain stick-slip step if no contact is within its reach; False otherwise."""
        inner = self.inner
        saved = inner.save()
        inner.step(tau, None if out is None else out[:self._head])
        reach = np.maximum(reach, self._reach_of(inner.v))
        budget = float(gaps.min(initial=math.inf)) - float(reach.max(initial=0.0))
        if budget <= 0.0:
            inner.undo(saved)
            return False
        self._budget = budget
        if out is not None:  # no contact in the step: the free tail (``new_records``)
            out[self._head:] = self._free_tail
        self._set_free()
        return True

    def _curvature(self, q, v) -> np.ndarray:
        """(F, 3) world: each frame origin's acceleration at velocity v with q̈ = 0.

        The end-of-step gap of q⁺ = q + h v⁺ is, to second order,
        gap + h n·ṗ⁺ + ½h² n·a_c with this a_c (v for v⁺: third-order error),
        so the normal row carries ½h n·a_c besides gap/h.  a_c is quadratic in
        v, |a_c| ≤ 2 Σ|vⱼ| · Σ Lᵢ|vᵢ|: below 1e-12 m/s² it is taken as 0 (its
        effect on a step's gap < 1e-18 m), which saves the kinematics at rest.
        """
        total = sum(map(abs, v.tolist()))
        if 2.0 * total * total * self._lever_max < 1e-12:  # the bound with max Lᵢ for each Lᵢ
            return self._no_curvature
        model, data = self.plant.model, self.plant.data
        pin.forwardKinematics(model, data, q, v, self._zero)
        get = pin.getFrameClassicalAcceleration
        if self._nf == 1:
            return get(model, data, self.scene.frame_ids[0], LWA).linear.reshape(1, 3)
        return np.array([get(model, data, f, LWA).linear for f in self.scene.frame_ids])

    def _build_structure(self, mu, frict, stops, pairs):
        """Blocks, their warm-start keys and the constant rows of a problem layout.

        Returns (blocks, keys, (constant H parts, row kinds, stop b rows,
        normal b rows)); the friction rows and bounds stay valid while the
        layout and μ are unchanged.
        """
        scene = self.scene
        blocks, keys, parts, stop_rows = cs.joint_blocks(self._eye, mu.tolist(), frict, stops)
        kinds = [blk.kind for blk in blocks]
        normal_rows = []
        row = len(blocks)
        for k in pairs:
            s = self._pair_surface[k]
            blocks.append(cs.Block(cs.CONE, row, mu=float(scene.mu[s])))
            keys.append(("c", k))
            kinds.extend((cs.CONE,) * 3)
            normal_rows.append(row + 2)
            row += 3
        return blocks, keys, (parts, kinds, stop_rows, normal_rows), cs.Layout.of(blocks)

    def _solve(self, A, u, xl, v, mu, frict, stops, pairs, gl, jac, bias):
        """Build and solve the step's problem; (v⁺, r, τ_c, {pair: (state, force)}, stuck, landed)."""
        n, h, scene, plant = self.n, self.inner.h, self.scene, self.plant
        signature = (frict, tuple(stops), tuple(pairs))
        cached = self._structure
        if cached is None or cached[0] != signature or not self.inner.constant_friction:
            cached = self._structure = (signature,) + self._build_structure(mu, frict, stops, pairs)
        _, blocks, keys, b_rows, layout = cached
        parts = list(b_rows[0])
        b_list = [0.0] * len(b_rows[1])
        lower, upper = self._lower, self._upper
        for j, (i, side) in zip(b_rows[2], stops):
            b_list[j] = cs.stop_rhs(xl[i], lower[i], upper[i], side, h)
        for j, k in zip(b_rows[3], pairs):
            s = self._pair_surface[k]
            f = self._pair_frame_list[k]
            parts.append(scene.bases_t[s] @ jac[f, :3])
            if bias is self._no_curvature:
                b_list[j] = gl[k] / h
            else:  # ½h a_c in the plane's axes: y_t the step's mean slip (docs/contact.md)
                b_list[j - 2:j] = (0.5 * h * (scene.bases_t[s][:2] @ bias[f])).tolist()
                b_list[j] = gl[k] / h + 0.5 * h * float(scene.normals[s] @ bias[f])
        #: what the last solve appended to its ``info`` (``SolveStats.count_info``)
        self._info = []
        if not parts:
            return u.copy(), np.zeros(n), np.zeros(n), (np.zeros(self.p, dtype=np.int64),
                                                        np.zeros((self.p, 3))), [], []
        H = np.concatenate(parts) if len(parts) > 1 else parts[0]
        b = np.array(b_list)
        mode_list, dir_list = [], []
        vl = v.tolist()
        warm_f, warm_s, warm_c = (w.tolist() for w in (self._warm_f, self._warm_s, self._warm_c))
        for key, blk in zip(keys, blocks):
            dir_list.append((1.0, 0.0))
            if blk.kind != cs.CONE:
                hit = warm_f[key[1]] if blk.kind == cs.BOX else warm_s[2 * key[1] + (key[2] > 0)]
                mode_list.append(hit if hit != ABSENT else
                                 cs.joint_guess(key, blk.row, vl, b_list))
            else:
                hit = warm_c[key[1]]
                if hit != ABSENT:
                    mode_list.append(hit)
                    dir_list[-1] = tuple(self._warm_d[key[1]].tolist())
                else:
                    mode_list.append(cs.STICK if gl[key[1]] <= 0.0 else cs.SEP)
        modes = np.array(mode_list, dtype=np.int64)
        dirs = np.array(dir_list, dtype=float).reshape(-1, 2)
        z, _, vp, r, tc = cs.solve_step(A, H, u, b, layout, modes, dirs, self.settings,
                                        self._hint, kernel=None, info=self._info)
        self._forget_modes()
        stuck, landed = [], []
        state, force = np.zeros(self.p, dtype=np.int64), np.zeros((self.p, 3))
        for key, blk, mode, d in zip(keys, blocks, modes.tolist(), dirs.tolist()):
            if key[0] == "f":
                self._warm_f[key[1]] = mode
                if mode == 0:
                    stuck.append(key[1])
            elif key[0] == "s":
                self._warm_s[2 * key[1] + (key[2] > 0)] = mode
                if mode == 1:
                    landed.append((key[1], key[2]))
            else:
                self._warm_c[key[1]] = mode
                self._warm_d[key[1]] = d
                if mode != cs.SEP:
                    row = blk.row
                    state[key[1]] = mode
                    force[key[1]] = scene.bases[self._pair_surface[key[1]]] @ z[row:row + 3]
        return vp, r, tc, (state, force), stuck, landed
