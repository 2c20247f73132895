"""Contact sensing from measured joint efforts: external torques, tool wrench, collisions.

Model (model joint order, SI units; see ``dynamics``)::

    τ_meas = M(q)q̈ + C(q,q̇)q̇ + G(q) + F(q̇) − τ_ext,   τ_ext = Σₖ Jₖᵀ wₖ

τ_meas is the measured motor effort (``MeasuredEffort``: scale·effort +
offset), F the friction the motors overcome (the ``Dynamics``' ``FrictionModel``)
and τ_ext the joint torques caused by wrenches wₖ BY the environment ON the
robot (``ExternalWrench`` convention: at frame k's origin, in its axes, Jₖ that
frame's LOCAL 6×n Jacobian).  The payload configured in the ``Dynamics`` is
part of the model, not of τ_ext.

**Generalized-momentum observer** (De Luca & Mattone, ICRA 2003).  With the
momentum p = M q̇, and Ṁ = C + Cᵀ::

    ṗ = τ_meas + τ_ext + Cᵀ(q,q̇)q̇ − G(q) − F(q̇)

so y(t) = p(t) − ∫ u dt with u = τ_meas + Cᵀq̇ − G − F has ẏ = τ_ext, and the
residual r, ṙ = K(τ_ext − r), is a first-order low-pass of τ_ext (time
constant 1/K per joint) computed without q̈.  Discrete form used here (Δt from
the stamps): over each interval τ_ext is taken constant at its interval mean
Δy/Δt, with Δy = pₖ − pₖ₋₁ − Δt·(uₖ + uₖ₋₁)/2 (trapezoid), and r follows the
exact solution of the filter for that constant input::

    rₖ = e^{−KΔt} rₖ₋₁ + (1 − e^{−KΔt}) Δy/Δt

The momentum term is exact (a difference of p); the only integration error is
the trapezoid's on u, O(Δt²·ü) per unit time (zero for an arm held still, so a
constant τ_ext gives r = (1 − e^{−Kt}) τ_ext exactly at every sample).

F(q̇) is ``friction.torque(q̇)`` without q̈: 0 at a joint exactly at rest.  A
joint held by static friction, and every model or friction error, therefore
appears in τ_ext: thresholds must sit above them.
"""

from __future__ import annotations

import math

import eigenpy
import numpy as np
import pinocchio as pin

from ..dynamics.rigid_body import Dynamics
from ..dynamics.model import as_batch, as_vector
from .payload_identification import PayloadEstimate, identify_payload

LOCAL = pin.ReferenceFrame.LOCAL

__all__ = ["CollisionDetector", "MeasuredEffort", "MomentumObserver", "PayloadEstimate",
           "estimate_wrench", "identify_payload", "observe_batch"]

#: default largest stamp gap (s) the observer integrates over; longer gaps reset it
MAX_GAP = 0.1


def observer_gain(gain, n: int) -> np.ndarray:
    """K (n,) in 1/s from a scalar or per-joint value; ``ValueError`` unless finite and > 0."""
    try:
        values = np.broadcast_to(np.asarray(gain, dtype=float), (n,)).copy()
    except (TypeError, ValueError):
        raise ValueError(f"estimation.observer_gain: expected one number or {n} numbers "
                         "(1/s)") from None
    if not np.all(np.isfinite(values)) or np.any(values <= 0.0):
        raise ValueError(f"estimation.observer_gain: must be finite and > 0 (1/s), got {gain}")
    return values


class MeasuredEffort:
    """τ_meas = scale·effort + offset per joint (model order), e.g. motor current to torque.

    ``scale`` (N·m per effort unit, e.g. N·m/A; nonzero, may be negative for a
    reversed sign convention) and ``offset`` (N·m or N) are scalars or (n,);
    ``n`` (the number of joints) broadcasts scalars and is needed when both are.
    """

    def __init__(self, scale=1.0, offset=0.0, n: int | None = None):
        scale_arr = np.asarray(scale, dtype=float).reshape(-1)
        offset_arr = np.asarray(offset, dtype=float).reshape(-1)
        size = n if n is not None else max(scale_arr.size, offset_arr.size)
        self.scale = _per_joint(scale_arr, size, "estimation.effort_scale")
        self.offset = _per_joint(offset_arr, size, "estimation.effort_offset")
        if np.any(self.scale == 0.0):
            raise ValueError("estimation.effort_scale: must be nonzero "
                             f"(joint {int(np.argmax(self.scale == 0.0))})")
        self.n = size
        self.is_identity = bool(np.all(self.scale == 1.0) and np.all(self.offset == 0.0))

    def torques(self, effort, what: str = "effort") -> np.ndarray:
        """τ_meas (n,) or (k, n) from effort in model order; ``ValueError`` naming ``what``."""
        values = (as_vector(effort, self.n, what) if np.ndim(effort) <= 1
                  else as_batch(effort, self.n, what))
        if self.is_identity:
            return values.copy()
        return values * self.scale + self.offset

    def efforts(self, torques) -> np.ndarray:
        """The inverse map: effort from τ_meas ((torques − offset)/scale)."""
        return (np.asarray(torques, dtype=float) - self.offset) / self.scale


def _per_joint(values: np.ndarray, n: int, what: str) -> np.ndarray:
    if values.size == 1:
        values = np.full(n, float(values[0]))
    return as_vector(values, n, what)


class MomentumObserver:
    """Generalized-momentum observer of τ_ext for one ``Dynamics`` (one thread).

    ``gain`` K (1/s): scalar or per joint (model order), > 0.  ``max_gap`` (s):
    the longest stamp interval integrated over.  ``update`` takes one joint
    state (positions rad/m, velocities, τ_meas N·m/N, model order; stamp in s)
    and returns r, the estimate of τ_ext (model order, N·m or N).

    Reset rules (those of ``live.AccelerationEstimator``): the first message
    after construction or ``reset()``, a stamp not after the previous one, and
    a gap longer than ``max_gap`` restart the observer at that message: r = 0
    and the integral restarts at the current momentum, so no spike follows.
    A stamp <= 0 (unset) gives r = 0 and resets, and the next message starts
    the observer again.

    The payload and friction of the ``Dynamics`` are read when the observer is
    built and by ``refresh()`` (call it after ``Dynamics.configure``; it
    restarts the observer).  ``restart_reason`` says why the last message
    restarted it ("" when it integrated), ``restarts`` counts the restarts.

    Speed: one message costs three Pinocchio calls (``computeCoriolisMatrix``,
    ``computeGeneralizedGravity``, an RNEA for p) and, with a scalar gain,
    one matrix product for the whole update: p, u and F of the current and
    the previous message and r are rows of one buffer, and r⁺ = c·rows.
    """

    # rows of the state buffer: (p, u, F) of two messages alternately, then r, where
    # u = τ_meas + Cᵀq̇ − G and F the friction; Δy = Δp − Δt·(ū − F̄)
    _R = 6

    def __init__(self, dynamics: Dynamics, gain, max_gap: float = MAX_GAP):
        self.dynamics = dynamics
        self.robot = robot = dynamics.robot
        n = self.n = dynamics.n
        self.set_gain(gain)
        max_gap = float(max_gap)
        if not (math.isfinite(max_gap) and max_gap > 0.0):
            raise ValueError(f"max_gap: must be a positive number of seconds, got {max_gap}")
        self.max_gap = max_gap
        self._shape = (n,)
        self._direct = robot.identity_order and robot.q_is_angles
        self._q = pin.neutral(robot.model)
        self._zero = np.zeros(robot.model.nv)
        self._state = state = np.zeros((7, n))
        self._r = state[self._R]
        #: per message slot: (p row, u row, F row, the three rows); the update's coefficients
        self._slots = [(state[3 * s], state[3 * s + 1], state[3 * s + 2],
                        state[3 * s:3 * s + 3].reshape(-1)) for s in (0, 1)]
        self._ones = np.ones(3 * n)        # ones·rows: a NaN or Inf anywhere shows in the sum
        self._coef = np.zeros(7)
        self._slot = 0
        self._scratch = np.zeros(n)
        self._t_prev: float | None = None
        #: why the last ``update`` restarted the observer ("" when it integrated), and how
        #: many restarts so far (for diagnostics)
        self.restart_reason = ""
        self.restarts = 0
        self.refresh()

    def set_gain(self, gain) -> None:
        """Change K (1/s, scalar or per joint, > 0); the state carries on (no reset)."""
        self.gain = observer_gain(gain, self.n)
        self._scalar_gain = float(self.gain[0]) if np.all(self.gain == self.gain[0]) else None

    def refresh(self) -> None:
        """Pick up the ``Dynamics``' current payload, gravity and friction, and ``reset``.

        The stored momentum belongs to the old model, so the observer restarts
        at the next message (r = 0, no spike).
        """
        self.reset()
        dyn = self.dynamics
        self._model, self._data = dyn.context(True, True)
        self._model0, self._data0 = dyn.context(True, False)
        self.friction = dyn.friction
        self._has_friction = not self.friction.is_zero
        if not self._has_friction:
            for _, _, f_row, _ in self._slots:
                f_row[:] = 0.0

    @property
    def initialized(self) -> bool:
        """True once a message has started the observer (False after ``reset``)."""
        return self._t_prev is not None

    @property
    def residual(self) -> np.ndarray:
        """The last r (the observer's buffer; copy it to keep it)."""
        return self._r

    def reset(self) -> None:
        """Forget the state: the next ``update`` restarts the observer (r = 0)."""
        self._t_prev = None
        self._r[:] = 0.0

    def _restarted(self, reason: str) -> None:
        self.restart_reason = reason
        self.restarts += 1

    def evaluate(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, p_out: np.ndarray,
                 u_out: np.ndarray, f_out: np.ndarray) -> None:
        """p = M q̇, u = τ_meas + Cᵀq̇ − G and F(q̇) (model order) into the given (n,) rows.

        Inputs are float (n,) arrays in model order; NaN propagates (no checks).
        """
        model, data = self._model, self._data
        if self._direct:
            qd.dot(pin.computeCoriolisMatrix(model, data, q, qd), u_out)   # Cᵀq̇ = q̇ᵀC
            u_out += tau
            u_out -= pin.computeGeneralizedGravity(model, data, q)
            p_out[:] = pin.rnea(self._model0, self._data0, q, self._zero, qd)      # M q̇
        else:
            robot = self.robot
            back = robot.from_pin_v
            qpin = robot.configuration(q, out=self._q)
            v = robot.to_pin_v(qd)
            ctv = v.dot(pin.computeCoriolisMatrix(model, data, qpin, v))
            np.add(tau, back(ctv), out=u_out)
            u_out -= back(pin.computeGeneralizedGravity(model, data, qpin))
            p_out[:] = back(pin.rnea(self._model0, self._data0, qpin, self._zero, v))
        if self._has_friction:
            self.friction.torque_into(f_out, qd, None, self._scratch)

    def update(self, t: float, q, qd, tau_meas) -> np.ndarray:
        """Feed one joint state; returns r ≈ τ_ext (n,), model order, N·m or N.

        The returned array is the observer's own buffer, overwritten by the
        next call: copy it to keep it.  ``ValueError`` naming the field for a
        wrong size or a NaN/Inf (stamp, position, velocity, effort); the state
        is unchanged then.
        """
        t = float(t)
        if not math.isfinite(t):
            raise ValueError("stamp: must be finite (s)")
        shape, array = self._shape, np.ndarray
        if q.__class__ is not array or q.shape != shape or q.dtype.char != "d":
            q = as_vector(q, self.n, "position")
        if qd.__class__ is not array or qd.shape != shape or qd.dtype.char != "d":
            qd = as_vector(qd, self.n, "velocity")
        tau = tau_meas
        if tau.__class__ is not array or tau.shape != shape or tau.dtype.char != "d":
            tau = as_vector(tau, self.n, "effort")
        slot = self._slot
        p_row, u_row, f_row, rows = self._slots[slot]
        self.evaluate(q, qd, tau, p_row, u_row, f_row)   # overwrites the slot of two messages ago
        if not math.isfinite(self._ones.dot(rows)):
            for value, what in ((q, "position"), (qd, "velocity"), (tau, "effort")):
                as_vector(value, self.n, what)           # names the NaN or Inf
        r = self._r
        prev = self._t_prev
        if t <= 0.0:
            self.reset()
            self._restarted("unset stamp (<= 0)")
            return r
        if prev is None or t <= prev or t - prev > self.max_gap:
            r[:] = 0.0
            self._restarted("first message" if prev is None else
                            f"stamp not after the previous ({t - prev:+.6f} s)" if t <= prev else
                            f"gap of {t - prev:.3f} s > max_gap {self.max_gap:g} s")
        elif self._scalar_gain is not None:
            self.restart_reason = ""
            dt = t - prev
            decay = math.exp(-self._scalar_gain * dt)
            c = self._coef
            # r⁺ = a·r + (1 − a)·(Δp/Δt − (ū − F̄)), ū = (uₖ + uₖ₋₁)/2, a = e^{−KΔt}
            step, half = (1.0 - decay) / dt, 0.5 * (1.0 - decay)
            if slot:
                c[:] = (-step, -half, half, step, -half, half, decay)
            else:
                c[:] = (step, -half, half, -step, -half, half, decay)
            c.dot(self._state, r)
        else:
            self.restart_reason = ""
            dt = t - prev
            decay = np.exp(-self.gain * dt)
            p_prev, u_prev, f_prev, _ = self._slots[1 - slot]
            dy = np.subtract(p_row, p_prev)
            dy -= (0.5 * dt) * (u_row + u_prev - f_row - f_prev)
            dy *= (1.0 - decay) / dt
            r *= decay
            r += dy
        self._t_prev = t
        self._slot = 1 - slot
        return r


def observe_batch(dynamics: Dynamics, t, q, qd, tau_meas, gain,
                  max_gap: float = MAX_GAP) -> np.ndarray:
    """r (k, n) for k joint states in time order, as ``MomentumObserver.update`` gives them.

    ``t`` (k,) stamps in s; ``q``, ``qd``, ``tau_meas`` (k, n) model order.
    Same numbers as feeding the messages one by one to a fresh observer (reset
    rules included, to rounding), with the three Pinocchio calls per sample in
    a loop and the rest vectorised over the samples; only the first-order
    recursion itself runs sample by sample.  Returns a new array.
    """
    n = dynamics.n
    positions = as_batch(q, n, "positions")
    k = positions.shape[0]
    velocities = as_batch(qd, n, "velocities")
    torques = as_batch(tau_meas, n, "effort")
    stamps = np.asarray(t, dtype=float).reshape(-1)
    if velocities.shape[0] != k or torques.shape[0] != k or stamps.size != k:
        raise ValueError(f"observe_batch: need as many stamps, velocities and efforts as "
                         f"positions ({k}); got {stamps.size}, {velocities.shape[0]}, "
                         f"{torques.shape[0]}")
    if not np.all(np.isfinite(stamps)):
        raise ValueError(f"stamp: NaN or Inf at point {int(np.argmax(~np.isfinite(stamps)))}")
    observer = MomentumObserver(dynamics, gain, max_gap)
    out = np.zeros((k, n))
    if k == 0:
        return out
    p, u, f = np.empty((k, n)), np.empty((k, n)), np.zeros((k, n))
    evaluate = observer.evaluate
    for i in range(k):
        evaluate(positions[i], velocities[i], torques[i], p[i], u[i], f[i])
    dt = np.diff(stamps)
    unset = stamps <= 0.0
    restart = np.ones(k, dtype=bool)
    restart[1:] = (dt <= 0.0) | (dt > observer.max_gap) | unset[:-1]
    restart |= unset
    h = np.where(restart[1:], 1.0, dt)[:, None]            # placeholder Δt at restarts
    decay = np.exp(-observer.gain[None, :] * h)
    # the streaming update's terms: (1 − a)/Δt · Δp − (1 − a)/2 · (Σu − ΣF)
    drive = (1.0 - decay) / h * (p[1:] - p[:-1]) \
        - 0.5 * (1.0 - decay) * (u[1:] + u[:-1] - f[1:] - f[:-1])
    r = np.zeros(n)
    for i in range(1, k):
        if restart[i]:
            r = np.zeros(n)
        else:
            r = decay[i - 1] * r + drive[i - 1]
        out[i] = r
    return out


def estimate_wrench(dynamics: Dynamics, q, tau_ext, frame: str | None = None,
                    damping: float = 0.01) -> np.ndarray:
    """The wrench w (6,) BY the environment ON the robot with Jᵀw ≈ τ_ext, damped least squares.

    w = [fx, fy, fz, τx, τy, τz] (N, N·m) at the origin of ``frame`` (None =
    the tip), in that frame's axes: the ``ExternalWrench`` / ``~/external_wrench``
    convention, so that ``Dynamics`` with ``ExternalWrench(frame, w)`` models
    the same τ_ext (its torques contain −Jᵀw) and feeding w back cancels it.
    J is the frame's LOCAL 6×n Jacobian at q (model order).

    w minimises |Jᵀw − τ_ext|² + λ²|w|² (λ = ``damping``, ≥ 0), solved as
    w = (JJᵀ + λ²I)⁻¹ J τ_ext when n ≥ 6, or in the equal Jᵀ form
    w = J (JᵀJ + λ²I)⁻¹ τ_ext when n < 6 (then w is the smallest wrench that
    explains τ_ext: an arm with fewer than six joints cannot tell all wrench
    components apart).  Forces and moments are weighted alike in |w|.  For
    τ_ext = Jᵀw exactly the error is λ²(JJᵀ + λ²I)⁻¹w (a fraction
    λ²/(σ² + λ²) along a singular direction of J with singular value σ), and
    the damping bounds the amplification of torque errors by 1/(2λ).
    """
    damping = float(damping)
    if not (math.isfinite(damping) and damping >= 0.0):
        raise ValueError(f"estimation.wrench_damping: must be finite and >= 0, got {damping}")
    n = dynamics.n
    robot = dynamics.robot
    tau = as_vector(tau_ext, n, "external_torques")
    fid = robot.tip_id if frame is None else robot.frame_id(frame, "estimation.frame")
    model, data = dynamics.context()
    qpin = robot.configuration(as_vector(q, n, "position"))
    jac = robot.from_pin_matrix(pin.computeFrameJacobian(model, data, qpin, fid, LOCAL),
                                rows=False)
    lam2 = damping * damping
    if n >= 6:
        return _solve_damped(jac.dot(jac.T) + lam2 * np.eye(6), jac.dot(tau), lam2)
    return jac.dot(_solve_damped(jac.T.dot(jac) + lam2 * np.eye(n), tau, lam2))


def _solve_damped(a: np.ndarray, b: np.ndarray, lam2: float) -> np.ndarray:
    """x with a x = b, a symmetric: positive definite when λ² > 0, solved by Eigen's LDLT
    (a sixth of the time of ``numpy.linalg.solve`` at 6×6); for λ = 0 least squares
    (the minimum-norm x where a is singular)."""
    if lam2 > 0.0:
        return eigenpy.LDLT(a).solve(b)
    return np.linalg.lstsq(a, b, rcond=None)[0]


class CollisionDetector:
    """Per-joint thresholds on |τ_ext| with a release hysteresis.

    ``thresholds`` (n,) in N·m or N, model order; 0 switches detection off on
    that joint.  A joint enters the "over" state when |τ_ext| > threshold and
    stays there while |τ_ext| > ``release``·threshold (``release`` in (0, 1],
    default 0.8; 1 = no hysteresis), so a residual hovering at the threshold
    does not chatter.  ``detected`` is true while any joint is over.  No hold
    time: the observer's low-pass (1/K) already smooths τ_ext.

    Each joint is compared with one level, its threshold or, while over, the
    release level (∞ when off): one comparison per message.
    """

    def __init__(self, thresholds, release: float = 0.8, joint_names=None):
        try:
            arr = np.asarray(thresholds, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise ValueError("estimation.threshold: expected numbers (N·m or N)") from None
        names = list(joint_names) if joint_names is not None else [str(i) for i in range(arr.size)]
        if len(names) != arr.size:
            raise ValueError(f"estimation.threshold: expected {len(names)} values, got {arr.size}")
        for name, value in zip(names, arr):
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"estimation.{name}.threshold: must be finite and >= 0 "
                                 f"(N·m or N; 0 = off), got {value}")
        release = float(release)
        if not (math.isfinite(release) and 0.0 < release <= 1.0):
            raise ValueError(f"release: must be in (0, 1], got {release}")
        self.thresholds = arr
        self.release = release
        self.joint_names = names
        self.n = arr.size
        self._active = arr > 0.0
        self._enter = np.where(self._active, arr, np.inf)
        self._leave = np.where(self._active, arr * release, np.inf)
        self._over = np.zeros(arr.size, dtype=bool)
        self._level = self._enter.copy()
        self._magnitude = np.zeros(arr.size)
        self._compare = np.zeros(arr.size, dtype=bool)
        self._none = np.zeros(0, dtype=np.intp)
        self._detected = False

    @property
    def detected(self) -> bool:
        return self._detected

    @property
    def active(self) -> bool:
        """True when some joint has a threshold (detection on)."""
        return bool(self._active.any())

    def reset(self) -> None:
        self._over[:] = False
        self._level[:] = self._enter
        self._detected = False

    def update(self, tau_ext) -> tuple[bool, np.ndarray]:
        """(detected, indices (model order) of the joints over their threshold) after τ_ext."""
        tau = tau_ext
        if tau.__class__ is not np.ndarray or tau.shape != (self.n,) or tau.dtype.char != "d":
            tau = as_vector(tau_ext, self.n, "external_torques")
        if not math.isfinite(tau.sum()):
            as_vector(tau, self.n, "external_torques")     # names the NaN or Inf
        return self.update_finite(tau)

    def update_finite(self, tau_ext: np.ndarray) -> tuple[bool, np.ndarray]:
        """``update`` without the checks, for a finite float (n,) τ_ext (the observer's r)."""
        over = np.greater(np.abs(tau_ext, out=self._magnitude), self._level, out=self._compare)
        if not over.any():
            if self._detected:
                self.reset()
            return False, self._none
        self._over[:] = over
        np.copyto(self._level, np.where(over, self._leave, self._enter))
        self._detected = True
        return True, np.flatnonzero(over)
