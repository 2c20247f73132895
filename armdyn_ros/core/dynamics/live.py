"""The per-message pipeline behind the node's live outputs.

For each joint state (positions, velocities in model order, stamp in s) it
computes, on buffers prepared once:

* q̈ estimated from consecutive velocities (``AccelerationEstimator``) or 0;
* τ = M q̈ + C q̇ + G + F(q̇) − Σ Jᵀw, with payload (one RNEA);
* G(q) with payload;
* the base wrench (robot on mount, base frame), from the same RNEA's joint forces;
* on request, the manipulability at the last state.

The returned τ, base wrench and q̈ are the pipeline's own buffers,
overwritten by the next call (G is a new array each call): convert or copy
them before calling again.  A ``Manipulability`` result owns new arrays and
may be kept.

Speed: this runs once per joint-state message, where a numpy or Pinocchio
call costs about as much as the arithmetic of a 7-DoF RNEA, so the code
counts calls: buffers and views are made once (``refresh``), friction is
written in place (``FrictionModel.torque_into``), the base wrench is read
from the RNEA's joint forces through references made once, and the
manipulability reuses the kinematics of ``computeMinverse`` (benchmarks/
bench_core.py measures the pipeline).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .rigid_body import LWA, Dynamics
from .manipulability import Manipulability, manipulability
from .model import inverse_mass



#: values of ``acceleration.mode``: differentiate the velocities, or zero (quasi-static)
ACCELERATION_MODES = ("differentiate", "zero")

class AccelerationEstimator:
    """q̈ of each joint from its own stream of velocities and stamps, first-order low-pass filtered.

    raw = (q̇ₖ − q̇ₖ₋₁)/Δt; filtered += α (raw − filtered), α = Δt/(Δt + 1/(2π f_c)),
    with Δt the time since the joint's own previous sample.  ``update`` takes
    the velocities of every joint (model order) and ``index``: the joints this
    sample carries (None = all of them; the others keep their estimate, as
    when joints come from several joint_states publishers).  A joint's first
    sample, a zero stamp, a stamp not after its previous one, or a gap longer
    than ``max_gap`` (s) gives q̈ = 0 for that joint and restarts its filter from
    0, so none of them produces a spike.  ``cutoff_hz`` = 0 disables the filter
    (raw differences).
    """

    def __init__(self, n: int, cutoff_hz: float = 20.0, max_gap: float = 0.1):
        self.n = n
        self.cutoff_hz = float(cutoff_hz)
        self.max_gap = float(max_gap)
        self._prev_v = np.zeros(n)
        self._prev_t: float | None = None   # every joint's previous stamp, while _uniform
        self._uniform = True                # else per joint in _prev_ts (NaN = none)
        self._prev_ts = np.full(n, np.nan)
        self._value = np.zeros(n)
        self._raw = np.zeros(n)

    def reset(self) -> None:
        self._prev_t = None
        self._uniform = True
        self._value[:] = 0.0

    def update(self, velocities: np.ndarray, stamp: float, index=None) -> np.ndarray:
        """Feed one sample (rad/s, s) of the joints ``index`` (None = all); returns the
        estimate of every joint (a buffer reused by the next call)."""
        if index is not None or not self._uniform:
            return self._update_joints(velocities, stamp, index)
        prev_t = self._prev_t
        if stamp <= 0.0:
            self.reset()
            return self._value
        if prev_t is None or stamp <= prev_t or stamp - prev_t > self.max_gap:
            self._value[:] = 0.0
            self._prev_t = stamp
            self._prev_v[:] = velocities
            return self._value
        dt = stamp - prev_t
        raw = self._raw
        np.subtract(velocities, self._prev_v, out=raw)
        if self.cutoff_hz > 0.0:
            # filtered += α (raw − filtered), written as (1 − α)·filtered + (α/Δt)·Δq̇
            gain = 1.0 / (dt + 1.0 / (2.0 * math.pi * self.cutoff_hz))   # α/Δt
            raw *= gain
            self._value *= 1.0 - dt * gain
            self._value += raw
        else:
            np.multiply(raw, 1.0 / dt, out=self._value)
        self._prev_t = stamp
        self._prev_v[:] = velocities
        return self._value

    def _update_joints(self, velocities: np.ndarray, stamp: float, index) -> np.ndarray:
        """``update`` with a previous stamp per joint (the same rules, joint by joint)."""
        if self._uniform:   # from here on each joint keeps its own previous stamp
            self._prev_ts[:] = np.nan if self._prev_t is None else self._prev_t
            self._uniform = False
        sel = slice(None) if index is None else index
        v = velocities[sel]
        dt = stamp - self._prev_ts[sel]
        previous_v = self._prev_v[sel]
        if self.cutoff_hz > 0.0:   # (NaN, no previous stamp, propagates without a warning)
            gain = 1.0 / (dt + 1.0 / (2.0 * math.pi * self.cutoff_hz))
            value = self._value[sel] * (1.0 - dt * gain) + (v - previous_v) * gain
        else:
            with np.errstate(invalid="ignore", divide="ignore"):
                value = (v - previous_v) / dt
        if stamp > 0.0:   # NaN (no previous) compares False: restarts too
            value[~(dt > 0.0) | (dt > self.max_gap)] = 0.0
        else:
            value[:] = 0.0
        self._value[sel] = value
        self._prev_v[sel] = v
        self._prev_ts[sel] = stamp if stamp > 0.0 else np.nan
        if index is None:   # every joint has this stamp again: back to the one-stamp path
            self._uniform = True
            self._prev_t = stamp if stamp > 0.0 else None
        return self._value


class JointMerge:
    """Each joint's last position, velocity, effort and stamp (robot_state_publisher's rule).

    A joint_states message may carry any subset of the joints (several drivers
    publish on one topic); ``put`` keeps the values of the joints it carries,
    and ``fresh`` says whether every joint has a value no older than
    ``max_age`` s at the stamp ``t`` (a joint never seen is infinitely old).
    ``q``, ``v`` may be the caller's buffers (model order, float64[n]); a
    caller that wrote every joint's q and v itself says so with ``put_all``.
    """

    def __init__(self, names, max_age: float, q: np.ndarray | None = None,
                 v: np.ndarray | None = None):
        self.names = list(names)
        n = len(self.names)
        self.max_age = float(max_age)
        self.q = np.zeros(n) if q is None else q
        self.v = np.zeros(n) if v is None else v
        self.effort = np.full(n, np.nan)
        self.stamp = np.full(n, -np.inf)   # per joint; every joint is at least ``_all``
        self._all = -np.inf

    def put(self, t: float, index, q, v) -> None:
        """Joints ``index`` (model positions; None = all) got q, v at stamp ``t`` (s)."""
        if index is None:
            self.q[:] = q
            self.v[:] = v
            self._all = t
            return
        self.q[index] = q
        self.v[index] = v
        self.stamp[index] = t

    def put_all(self, t: float) -> None:
        """Every joint's q and v were written (into ``q``, ``v``) at stamp ``t``."""
        self._all = t

    def restamp(self, index, t: float) -> None:
        """The joints ``index`` (None = all) just put are stamped ``t`` (s) instead: an
        unstamped message's joints carry the clock's time of its arrival."""
        if index is None:
            self._all = t
        else:
            self.stamp[index] = t

    def put_effort(self, index, effort) -> None:
        """The efforts of joints ``index`` (None = all; effort None: not recorded, NaN)."""
        self.effort[slice(None) if index is None else index] = np.nan if effort is None else effort

    def fresh(self, t: float) -> bool:
        """Every joint has a value no older than ``max_age`` at ``t``."""
        return t - max(float(self.stamp.min()), self._all) <= self.max_age

    def stale(self, t: float) -> list[tuple[str, float | None]]:
        """(joint, age in s or None = never seen) of each joint older than ``max_age`` at ``t``."""
        stamps = np.maximum(self.stamp, self._all).tolist()
        return [(name, None if stamp == -np.inf else t - stamp)
                for name, stamp in zip(self.names, stamps) if not t - stamp <= self.max_age]

    def forget(self, index) -> None:
        """Mark joints ``index`` as never seen (their stored values are unusable)."""
        np.maximum(self.stamp, self._all, out=self.stamp)
        self._all = -np.inf
        self.stamp[index] = -np.inf


def describe_stale(stale: list[tuple[str, float | None]]) -> str:
    """'a (never seen), b (1.3 s old)' for log and diagnostics lines."""
    return ", ".join(f"{name} ({'never seen' if age is None else f'{age:.2f} s old'})"
                     for name, age in stale)


class LivePipeline:
    """Per-message τ, G and base wrench for one ``Dynamics`` (one thread)."""

    def __init__(self, dynamics: Dynamics, acceleration_mode: str = "differentiate",
                 cutoff_hz: float = 20.0, max_gap: float = 0.1):
        if acceleration_mode not in ACCELERATION_MODES:
            raise ValueError("acceleration.mode: expected 'differentiate' or 'zero'")
        self.dynamics = dynamics
        self.robot = dynamics.robot
        n = self.robot.n
        self.differentiate = acceleration_mode == "differentiate"
        self.estimator = AccelerationEstimator(n, cutoff_hz, max_gap)
        self._zero_acc = np.zeros(n)
        self._q = pin.neutral(self.robot.model)
        self._fext = None
        self.torques = np.zeros(n)
        self.gravity = np.zeros(n)
        self.accelerations = self._zero_acc
        self._scratch, self._scratch2 = np.zeros(n), np.zeros(n)
        self.refresh()

    def refresh(self) -> None:
        """Pick up new gravity/payload settings of the ``Dynamics`` (call after configure)."""
        dyn = self.dynamics
        self._model, self._data = model, data = dyn.context(True, True)
        self._base_wrench = dyn.base_wrench_reader()   # reads this context's RNEA forces
        self.base_wrench = self._base_wrench.wrench
        self._tip = True if dyn.base_is_root else None
        self._weights: dict[str, np.ndarray | None] = {}

    def set_external_wrenches(self, wrenches) -> None:
        """Wrenches (``ExternalWrench`` list) applied from now on; empty clears them."""
        self._fext = self.dynamics.compile_wrenches(wrenches)

    def compute(self, positions: np.ndarray, velocities: np.ndarray, stamp: float, index=None):
        """(τ, G, base wrench, q̈) for one state; buffers are reused on the next call.

        ``positions``/``velocities`` are finite float arrays (n,) in model order;
        ``index``: the joints whose values are new at ``stamp`` (None = all), for q̈.
        """
        robot, model, data = self.robot, self._model, self._data
        q = self._q
        if robot.q_is_angles:
            q[:] = positions
        else:
            robot.configuration(positions, out=q)
        acc = (self.estimator.update(velocities, stamp, index) if self.differentiate
               else self._zero_acc)
        self.accelerations = acc
        identity = robot.identity_order
        v, a = (velocities, acc) if identity else (robot.to_pin_v(velocities), robot.to_pin_v(acc))
        if self._fext is None:
            tau = pin.rnea(model, data, q, v, a)
        else:
            tau = pin.rnea(model, data, q, v, a, self._fext)
        if not identity:
            tau = robot.from_pin_v(tau)
        friction = self.dynamics.friction
        if friction.is_zero:
            self.torques[:] = tau
        else:
            np.add(tau, friction.torque_into(self._scratch, velocities, acc, self._scratch2),
                   out=self.torques)
        wrench = self._base_wrench.read()   # robot on mount, from this RNEA's joint forces
        gravity = pin.computeGeneralizedGravity(model, data, q)   # a new array every call
        self.gravity = gravity if identity else robot.from_pin_v(gravity)
        return self.torques, self.gravity, wrench, acc

    def manipulability(self, torque_weighting: str = "none", frames=None) -> Manipulability | list:
        """Manipulability of the tip (``frames`` None) at the last computed state, or a list of
        one per frame id of ``frames`` (new results each call; one M⁻¹ for all of them)."""
        dyn, model, data, robot = self.dynamics, self._model, self._data, self.robot
        weights = self._weights.get(torque_weighting, False)
        if weights is False:
            weights = self._weights[torque_weighting] = dyn.effort_weights(torque_weighting)
        # computeMinverse also computes the joint placements and Jacobians (data.oMi, data.J)
        # that getFrameJacobian reads (and it updates data.oMf[frame]): one kinematic pass
        m_inv = inverse_mass(model, data, self._q)
        results = []
        for fid in (robot.tip_id,) if frames is None else frames:
            jac = pin.getFrameJacobian(model, data, fid, LWA)
            placement = data.oMf[fid]
            if self._tip is not None:   # base is the root: the translation view, copied below
                tip = placement.translation
            else:
                jac = dyn.to_base_axes(jac)
                tip = robot.base_placement.actInv(placement).translation
            results.append(manipulability(jac[:3], m_inv, tip, weights))   # copies tip; new arrays
        return results[0] if frames is None else results
