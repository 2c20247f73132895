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

import numpy as np
import pinocchio as pin

from .dynamics import Dynamics
from .model import as_batch, as_vector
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
    reversed sign convention) and ``offset`` (N·m or N) are scalars or (n,).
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
        arr = np.asarray(effort, dtype=float) if not isinstance(effort, np.ndarray) else effort
        values = as_vector(arr, self.n, what) if arr.ndim <= 1 else as_batch(arr, self.n, what)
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
    built and by ``refresh()`` (call it after ``Dynamics.configure``).
    """

    def __init__(self, dynamics: Dynamics, gain, max_gap: float = MAX_GAP):
        self.dynamics = dynamics
        self.robot = dynamics.robot
        n = self.n = dynamics.n
        self.gain = observer_gain(gain, n)
        self._scalar_gain = float(self.gain[0]) if np.all(self.gain == self.gain[0]) else None
        max_gap = float(max_gap)
        if not (math.isfinite(max_gap) and max_gap > 0.0):
            raise ValueError(f"max_gap: must be a positive number of seconds, got {max_gap}")
        self.max_gap = max_gap
        self._q = pin.neutral(self.robot.model)
        self._zero = np.zeros(n)
        self._r = np.zeros(n)
        self._p_prev = np.zeros(n)
        self._u_prev = np.zeros(n)
        self._u = np.zeros(n)
        self._dy = np.zeros(n)
        self._fric = np.zeros(n)
        self._scratch = np.zeros(n)
        self._t_prev: float | None = None
        self.refresh()

    def refresh(self) -> None:
        """Pick up the ``Dynamics``' current payload, gravity and friction."""
        dyn = self.dynamics
        self._model, self._data = dyn.context(True, True)
        self._model0, self._data0 = dyn.context(True, False)
        self.friction = dyn.friction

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

    def _check(self, value, what: str) -> np.ndarray:
        arr = value if isinstance(value, np.ndarray) and value.dtype == float else \
            np.asarray(value, dtype=float)
        if arr.shape != (self.n,) or not math.isfinite(arr.sum()):
            arr = as_vector(arr, self.n, what)     # names the size or the NaN
        return arr

    def _terms(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, u: np.ndarray) -> np.ndarray:
        """p (a new array) and u = τ_meas + Cᵀq̇ − G − F written into ``u`` (model order)."""
        robot = self.robot
        qpin = robot.configuration(q, out=self._q)
        identity = robot.identity_order
        v = qd if identity else robot.to_pin_v(qd)
        coriolis = pin.computeCoriolisMatrix(self._model, self._data, qpin, v)
        ctv = coriolis.T @ v
        gravity = pin.computeGeneralizedGravity(self._model, self._data, qpin)
        p = pin.rnea(self._model0, self._data0, qpin, self._zero, v)   # M q̇ (gravity off)
        if not identity:
            ctv, gravity, p = robot.from_pin_v(ctv), robot.from_pin_v(gravity), robot.from_pin_v(p)
        np.add(tau, ctv, out=u)
        u -= gravity
        if not self.friction.is_zero:
            u -= self.friction.torque_into(self._fric, qd, None, self._scratch)
        return p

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
        q = self._check(q, "position")
        qd = self._check(qd, "velocity")
        tau = self._check(tau_meas, "effort")
        u = self._u
        p = self._terms(q, qd, tau, u)
        prev = self._t_prev
        r = self._r
        if t <= 0.0:
            self.reset()
            return r
        if prev is None or t <= prev or t - prev > self.max_gap:
            r[:] = 0.0
        else:
            dt = t - prev
            dy = self._dy
            np.add(u, self._u_prev, out=dy)
            dy *= -0.5 * dt
            dy += p
            dy -= self._p_prev
            if self._scalar_gain is not None:
                decay = math.exp(-self._scalar_gain * dt)
                r *= decay
                dy *= (1.0 - decay) / dt
            else:
                decay = np.exp(-self.gain * dt)
                r *= decay
                dy *= (1.0 - decay) / dt
            r += dy
        self._t_prev = t
        self._p_prev[:] = p
        self._u_prev[:] = u
        return r


def observe_batch(dynamics: Dynamics, t, q, qd, tau_meas, gain,
                  max_gap: float = MAX_GAP) -> np.ndarray:
    """r (k, n) for k joint states in time order, as ``MomentumObserver.update`` gives them.

    ``t`` (k,) stamps in s; ``q``, ``qd``, ``tau_meas`` (k, n) model order.
    Same numbers as feeding the messages one by one to a fresh observer (reset
    rules included), computed with one Pinocchio pass per sample and the
    rest vectorised.  Returns a new array.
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
    p = np.empty((k, n))
    u = np.empty((k, n))
    for i in range(k):
        p[i] = observer._terms(positions[i], velocities[i], torques[i], u[i])
    dt = np.diff(stamps)
    unset = stamps <= 0.0
    restart = np.ones(k, dtype=bool)
    restart[1:] = (dt <= 0.0) | (dt > observer.max_gap) | unset[:-1]
    restart |= unset
    h = np.where(restart[1:], 1.0, dt)[:, None]            # placeholder Δt at restarts
    dy = np.empty((k, n))
    dy[0] = 0.0
    np.add(u[1:], u[:-1], out=dy[1:])
    dy[1:] *= -0.5 * h
    dy[1:] += p[1:]
    dy[1:] -= p[:-1]
    decay = np.ones((k, n))
    decay[1:] = np.exp(-observer.gain[None, :] * h)
    dy[1:] *= (1.0 - decay[1:]) / h
    r = np.zeros(n)
    for i in range(1, k):
        if restart[i]:
            r = np.zeros(n)
        else:
            r = r * decay[i] + dy[i]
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
        return np.linalg.solve(jac @ jac.T + lam2 * np.eye(6), jac @ tau)
    return jac @ np.linalg.solve(jac.T @ jac + lam2 * np.eye(n), tau)


class CollisionDetector:
    """Per-joint thresholds on |τ_ext| with a release hysteresis.

    ``thresholds`` (n,) in N·m or N, model order; 0 switches detection off on
    that joint.  A joint enters the "over" state when |τ_ext| > threshold and
    leaves it when |τ_ext| < ``release``·threshold (``release`` in (0, 1],
    default 0.8; 1 = no hysteresis), so a residual hovering at the threshold
    does not chatter.  ``detected`` is true while any joint is over.  No hold
    time: the observer's low-pass (1/K) already smooths τ_ext.
    """

    def __init__(self, thresholds, release: float = 0.8, joint_names=None):
        arr = np.asarray(thresholds, dtype=float).reshape(-1)
        names = list(joint_names) if joint_names is not None else [str(i) for i in range(arr.size)]
        if len(names) != arr.size:
            raise ValueError(f"estimation.threshold: expected {len(names)} values, got {arr.size}")
        for name, value in zip(names, arr):
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"estimation.threshold.{name}: must be finite and >= 0 "
                                 f"(N·m or N; 0 = off), got {value}")
        release = float(release)
        if not (math.isfinite(release) and 0.0 < release <= 1.0):
            raise ValueError(f"release: must be in (0, 1], got {release}")
        self.thresholds = arr
        self.release = release
        self.joint_names = names
        self.n = arr.size
        self._active = arr > 0.0
        self._release_level = arr * release
        self._over = np.zeros(arr.size, dtype=bool)

    @property
    def detected(self) -> bool:
        return bool(self._over.any())

    def reset(self) -> None:
        self._over[:] = False

    def update(self, tau_ext) -> tuple[bool, np.ndarray]:
        """(detected, indices (model order) of the joints over their threshold) after τ_ext."""
        tau = as_vector(tau_ext, self.n, "external_torques")
        magnitude = np.abs(tau)
        over = self._over
        over |= self._active & (magnitude > self.thresholds)
        over &= magnitude >= self._release_level
        over &= self._active
        return bool(over.any()), np.flatnonzero(over)
