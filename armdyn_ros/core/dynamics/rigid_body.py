"""Joint-space dynamics of a ``RobotModel``: inverse dynamics, terms, base wrench.

Equation of motion (model joint order, SI units)::

    τ = M(q)q̈ + C(q,q̇)q̇ + G(q) + F(q̇) − Σₖ Jₖᵀ wₖ

wₖ is a wrench applied BY the environment ON the robot at the origin of frame
k, expressed in frame k ([fx, fy, fz, τx, τy, τz], N and N·m), and Jₖ that
frame's 6×n Jacobian in its own axes.  The payload, when set, is part of M, C
and G.  Gravity is given in base-frame coordinates (m/s²).

A ``Dynamics`` object owns Pinocchio ``Data`` buffers and is therefore not
thread-safe: use one per thread.  The inverse dynamics is Pinocchio's RNEA,
O(n); nothing here inverts M except where a quantity needs M⁻¹.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .friction import FrictionModel
from .manipulability import Manipulability, manipulability
from .model import (Payload, RobotModel, as_batch, as_vector, energies, forward_dynamics,
                    inverse_mass)
from .opspace import OperationalSpace, operational_space

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class ExternalWrench:
    """A wrench BY the environment ON the robot, at ``frame``'s origin, in ``frame`` axes.

    ``wrench`` = [fx, fy, fz, τx, τy, τz] in N and N·m (what a wrist F/T sensor
    mounted at ``frame`` reports).
    """

    frame: str
    wrench: tuple


@dataclass
class TorqueTerms:
    """The parts of τ (model joint order, N·m or N), each (n,)."""

    inertial: np.ndarray   # M(q) q̈
    coriolis: np.ndarray   # C(q, q̇) q̇ (Coriolis and centrifugal)
    gravity: np.ndarray    # G(q)
    friction: np.ndarray   # F(q̇)
    external: np.ndarray   # −Σ Jᵀ w
    total: np.ndarray


@dataclass
class EffortCheck:
    """Peak |τ| per joint and the first trajectory point over a URDF effort limit."""

    peak: np.ndarray
    within_limits: bool
    first_violation_index: int  # -1 when within limits
    violating_joint: str = ""
    violating_effort: float = 0.0   # signed τ of that joint at that point (N·m or N)
    violating_limit: float = 0.0    # its URDF effort limit (N·m or N)


#: values of ``manipulability.torque_weighting``
TORQUE_WEIGHTINGS = ("none", "effort_limits")


def torque_weighting_limits(robot: RobotModel, torque_weighting: str) -> np.ndarray | None:
    """The joint-torque weights (model order, URDF effort limits) of a weighting; None for none.

    ``ValueError`` for an unknown weighting, or ``effort_limits`` without a
    positive finite URDF effort limit on every joint (naming them).
    """
    if torque_weighting in ("", "none"):
        return None
    if torque_weighting != "effort_limits":
        raise ValueError("manipulability.torque_weighting: expected 'none' or 'effort_limits'")
    limits = robot.effort_limits
    bad = [n for n, lim in zip(robot.joint_names, limits) if not (0 < lim < np.inf)]
    if bad:
        raise ValueError(
            "manipulability.torque_weighting: effort_limits needs a positive URDF effort "
            f"limit on every joint (missing: {', '.join(bad)})")
    return limits


class BaseWrench:
    """The robot-on-mount wrench read from the joint forces of the last RNEA on one context.

    Made once per (model, data) context (``Dynamics.base_wrench_reader``), it
    keeps references into ``data``'s vectors (Pinocchio updates them in place),
    so ``read()`` after each ``pin.rnea`` on that context costs a few small
    products.  The wrench sums the forces the mount applies to the root's child
    bodies (inertial, Coriolis, gravity, external wrenches, payload) at the
    root origin, flips the sign (action on the mount), adds the weight of the
    bodies fixed to the root (and its moment) and is expressed in the base
    frame at its origin: [fx, fy, fz, τx, τy, τz], N and N·m.  The context
    must have gravity on.
    """

    def __init__(self, model: pin.Model, data: pin.Data, root_children: list[int],
                 base_dual_inverse: np.ndarray | None):
        fixed = model.inertias[0]
        weight = fixed.mass * model.gravity.linear
        self._static = np.concatenate([weight, np.cross(fixed.lever, weight)])
        # RNEA updates liMi but not oMi; for a child of the root they are the same
        pairs = [(data.liMi[j], data.f[j]) for j in root_children]
        self._first = pairs[0] if pairs else None
        self._others = pairs[1:]
        self._dual_inverse = base_dual_inverse
        self.wrench = np.zeros(6)

    def read(self) -> np.ndarray:
        """The wrench of the last RNEA on the context, in ``self.wrench`` (overwritten next call)."""
        wrench = self.wrench
        if self._first is None:
            wrench[:] = self._static
        else:
            placement, force = self._first
            np.subtract(self._static, placement.act(force).vector, out=wrench)
        for placement, force in self._others:
            wrench -= placement.act(force).vector
        if self._dual_inverse is not None:
            wrench[:] = self._dual_inverse @ wrench
        return wrench


class Dynamics:
    """Dynamics computations for one robot with gravity, payload and friction settings."""

    def __init__(self, robot: RobotModel, gravity=(0.0, 0.0, -9.81),
                 payload: Payload | None = None, friction: FrictionModel | None = None):
        self.robot = robot
        self.n = robot.n
        self._base_rot = robot.base_placement.rotation.copy()
        #: True when base_frame is the URDF root (Cartesian outputs need no change of axes)
        self.base_is_root = bool(np.allclose(robot.base_placement.homogeneous, np.eye(4)))
        #: Pinocchio joint indices of the root's children (the bodies the mount carries)
        self.root_children = [j for j in range(1, robot.model.njoints)
                              if robot.model.parents[j] == 0]
        #: 6×6 map of a wrench at the root origin, root axes, to the base frame (None: identity)
        self.base_dual_inverse = (None if self.base_is_root else
                                  robot.base_placement.inverse().toDualActionMatrix())
        self._base_wrenches: dict[tuple[bool, bool], BaseWrench] = {}
        self._gravity = np.array([0.0, 0.0, -9.81])
        self._payload = Payload()
        self.friction = friction or FrictionModel(robot.urdf_damping, robot.urdf_friction)
        self._contexts: dict[tuple[bool, bool], tuple[pin.Model, pin.Data]] = {}
        self.configure(gravity=gravity, payload=payload)

    # ---------------------------------------------------------------- settings
    def configure(self, gravity=None, payload: Payload | None = None,
                  friction: FrictionModel | None = None) -> None:
        """Change gravity (base frame, m/s²), payload and/or friction; keeps the robot."""
        if gravity is not None:
            self._gravity = as_vector(gravity, 3, "gravity")
        if payload is not None:
            payload = payload.validated()
            if payload.frame is not None:
                self.robot.frame_id(payload.frame, "payload.frame")
            self._payload = payload
        if friction is not None:
            if friction.n != self.n:
                raise ValueError(f"friction: expected {self.n} joints, got {friction.n}")
            self.friction = friction
        if gravity is not None or payload is not None:
            self._contexts.clear()
            self._base_wrenches.clear()
            self.context(True, True)

    @property
    def gravity(self) -> np.ndarray:
        """Gravity vector in the base frame (m/s²)."""
        return self._gravity.copy()

    @property
    def payload(self) -> Payload:
        return self._payload

    def context(self, payload: bool = True, gravity: bool = True) -> tuple[pin.Model, pin.Data]:
        """The Pinocchio model and data this object computes with (cached per switch pair).

        ``payload``: the payload merged into its link; ``gravity``: the model's
        gravity set to ``self.gravity`` (base frame, rotated into Pinocchio's
        world frame, which is the URDF root); otherwise zero.  The pair stays
        valid until ``set_payload``/``set_gravity``; callers must not change it
        and must not share it across threads.
        """
        key = (payload, gravity)
        ctx = self._contexts.get(key)
        if ctx is None:
            model = self.robot.payload_model(self._payload if payload else None)
            g_world = self._base_rot @ self._gravity if gravity else np.zeros(3)
            model.gravity = pin.Motion(g_world, np.zeros(3))
            ctx = (model, model.createData())
            self._contexts[key] = ctx
        return ctx

    # ------------------------------------------------------- input handling
    def _q(self, positions) -> np.ndarray:
        return self.robot.configuration(as_vector(positions, self.n, "position"))

    def _v(self, values, what: str) -> np.ndarray:
        if values is None:
            return np.zeros(self.n)
        return self.robot.to_pin_v(as_vector(values, self.n, what))

    def compile_wrenches(self, wrenches) -> pin.StdVec_Force | None:
        """Pinocchio per-joint external forces for a list of ``ExternalWrench``.

        A frame is rigidly attached to its parent joint, so the result does not
        depend on q and can be reused for every point of a trajectory.
        """
        if not wrenches:
            return None
        model = self.robot.model
        fext = pin.StdVec_Force()
        for _ in range(model.njoints):
            fext.append(pin.Force.Zero())
        for k, item in enumerate(wrenches):
            fid = self.robot.frame_id(item.frame, f"external_wrenches[{k}].header.frame_id")
            w = as_vector(item.wrench, 6, f"external_wrenches[{k}].wrench")
            frame = model.frames[fid]
            fext[frame.parentJoint] = fext[frame.parentJoint] + frame.placement.act(
                pin.Force(w[:3], w[3:]))
        return fext

    # ------------------------------------------------------ inverse dynamics
    def _rnea(self, q, v, a, fext, payload=True, gravity=True) -> np.ndarray:
        model, data = self.context(payload, gravity)
        if fext is None:
            return pin.rnea(model, data, q, v, a)
        return pin.rnea(model, data, q, v, a, fext)

    def inverse_dynamics(self, positions, velocities=None, accelerations=None, wrenches=(),
                         include_gravity: bool = True, include_friction: bool = True,
                         include_payload: bool = True) -> np.ndarray:
        """τ (n,) for one state; the switches drop G(q), F(q̇) or the payload."""
        q = self._q(positions)
        v = self._v(velocities, "velocity")
        a = self._v(accelerations, "acceleration")
        tau = self._rnea(q, v, a, self.compile_wrenches(wrenches), include_payload, include_gravity)
        tau = self.robot.from_pin_v(tau)
        if include_friction:
            tau = tau + self.friction.torque(self.robot.from_pin_v(v), self.robot.from_pin_v(a))
        return tau

    def torque_terms(self, positions, velocities=None, accelerations=None,
                     wrenches=()) -> TorqueTerms:
        """τ split into inertial, Coriolis, gravity, friction and external parts."""
        q = self._q(positions)
        v = self._v(velocities, "velocity")
        a = self._v(accelerations, "acceleration")
        model, data = self.context()
        zero = np.zeros(model.nv)
        back = self.robot.from_pin_v
        gravity = back(pin.computeGeneralizedGravity(model, data, q).copy())
        coriolis = back(pin.nonLinearEffects(model, data, q, v).copy()) - gravity
        inertial = back(pin.crba(model, data, q) @ a)
        fext = self.compile_wrenches(wrenches)
        external = np.zeros(self.n) if fext is None else back(
            pin.rnea(model, data, q, zero, zero, fext).copy()) - gravity
        friction = self.friction.torque(back(v), back(a))
        total = inertial + coriolis + gravity + friction + external
        return TorqueTerms(inertial, coriolis, gravity, friction, external, total)

    def inverse_dynamics_batch(self, positions, velocities=None, accelerations=None,
                               wrenches=(), include_gravity: bool = True,
                               include_friction: bool = True,
                               include_payload: bool = True) -> np.ndarray:
        """τ (k, n) for k trajectory points; velocities/accelerations None = zero.

        One RNEA per point on preallocated arrays; friction is vectorised.
        """
        angles = as_batch(positions, self.n, "positions")
        k = angles.shape[0]
        qd = np.zeros_like(angles) if velocities is None else as_batch(velocities, self.n, "velocities")
        qdd = np.zeros_like(angles) if accelerations is None else as_batch(
            accelerations, self.n, "accelerations")
        if qd.shape[0] != k or qdd.shape[0] != k:
            raise ValueError("velocities/accelerations: need as many points as positions")
        qs = self.robot.configurations(angles)
        vs = self.robot.to_pin_v(qd)
        accs = self.robot.to_pin_v(qdd)
        fext = self.compile_wrenches(wrenches)
        model, data = self.context(include_payload, include_gravity)
        out = np.empty((k, model.nv))
        rnea = pin.rnea
        if fext is None:
            for i in range(k):
                out[i] = rnea(model, data, qs[i], vs[i], accs[i])
        else:
            for i in range(k):
                out[i] = rnea(model, data, qs[i], vs[i], accs[i], fext)
        out = self.robot.from_pin_v(out)
        if include_friction and not self.friction.is_zero:
            out += self.friction.torque(qd, qdd)
        return out

    def effort_check(self, torques: np.ndarray) -> EffortCheck:
        """Peak |τ| per joint over a (k, n) batch and the first point over a URDF limit."""
        torques = np.atleast_2d(torques)
        magnitude = np.abs(torques)
        peak = magnitude.max(axis=0) if magnitude.size else np.zeros(self.n)
        over = magnitude > self.robot.effort_limits
        rows = np.flatnonzero(over.any(axis=1))
        if rows.size == 0:
            return EffortCheck(peak, True, -1)
        first = int(rows[0])
        column = int(np.argmax(over[first]))
        return EffortCheck(peak, False, first, self.robot.joint_names[column],
                           float(torques[first, column]), float(self.robot.effort_limits[column]))

    # ------------------------------------------------------------------ terms
    def mass_matrix(self, positions) -> np.ndarray:
        """M(q), n×n symmetric positive definite (kg·m² / kg)."""
        model, data = self.context()
        return self.robot.from_pin_matrix(pin.crba(model, data, self._q(positions)).copy())

    def mass_matrix_inverse(self, positions) -> np.ndarray:
        """M(q)⁻¹ by Pinocchio's computeMinverse (``model.inverse_mass``)."""
        model, data = self.context()
        return self.robot.from_pin_matrix(inverse_mass(model, data, self._q(positions)).copy())

    def coriolis_matrix(self, positions, velocities) -> np.ndarray:
        """C(q, q̇) with C q̇ = Coriolis + centrifugal torques and Ṁ − 2C skew-symmetric."""
        model, data = self.context()
        q = self._q(positions)
        return self.robot.from_pin_matrix(
            pin.computeCoriolisMatrix(model, data, q, self._v(velocities, "velocity")).copy())

    def gravity_torques(self, positions) -> np.ndarray:
        """G(q) (n,), including the payload."""
        model, data = self.context()
        return self.robot.from_pin_v(pin.computeGeneralizedGravity(model, data, self._q(positions)).copy())

    def friction_torques(self, velocities, accelerations=None) -> np.ndarray:
        """F(q̇) (n,); see ``friction`` for the value used at q̇ = 0."""
        qd = as_vector(velocities, self.n, "velocity")
        qdd = None if accelerations is None else as_vector(accelerations, self.n, "acceleration")
        return self.friction.torque(qd, qdd)

    def to_base_axes(self, vec6: np.ndarray) -> np.ndarray:
        """A stacked [linear; angular] vector or 6×n matrix from root (Pinocchio world) to base axes.

        Returns the input itself when the base is the root (no copy).
        """
        if self.base_is_root:
            return vec6
        rt = self._base_rot.T
        out = np.empty_like(vec6)
        out[:3] = rt @ vec6[:3]
        out[3:] = rt @ vec6[3:]
        return out

    def jacobian(self, positions, frame: str | None = None) -> np.ndarray:
        """6×n Jacobian of ``frame``'s origin (default tip): linear rows first, base axes."""
        model, data = self.context()
        fid = self.robot.tip_id if frame is None else self.robot.frame_id(frame, "frame")
        jac = pin.computeFrameJacobian(model, data, self._q(positions), fid, LWA)
        return self.robot.from_pin_matrix(self.to_base_axes(jac.copy()), rows=False)

    def jacobian_dot_qd(self, positions, velocities, frame: str | None = None) -> np.ndarray:
        """J̇ q̇ (6,) of ``frame``: classical linear acceleration bias and angular, base axes."""
        model, data = self.context()
        fid = self.robot.tip_id if frame is None else self.robot.frame_id(frame, "frame")
        v = self._v(velocities, "velocity")
        pin.forwardKinematics(model, data, self._q(positions), v, np.zeros(model.nv))
        acc = pin.getFrameClassicalAcceleration(model, data, fid, LWA)
        return self.to_base_axes(np.concatenate([acc.linear, acc.angular]))

    def frame_pose(self, positions, frame: str | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(position (3,) m, rotation 3×3) of ``frame`` (default tip) in the base frame."""
        model, data = self.context()
        fid = self.robot.tip_id if frame is None else self.robot.frame_id(frame, "frame")
        pin.framesForwardKinematics(model, data, self._q(positions))
        pose = self.robot.base_placement.actInv(data.oMf[fid])
        return pose.translation.copy(), pose.rotation.copy()

    # ------------------------------------------------------------ base wrench
    def base_wrench_reader(self, payload: bool = True) -> BaseWrench:
        """The ``BaseWrench`` of ``context(payload, gravity=True)``, made once per context."""
        key = (payload, True)
        reader = self._base_wrenches.get(key)
        if reader is None:
            model, data = self.context(payload, True)
            reader = self._base_wrenches[key] = BaseWrench(
                model, data, self.root_children, self.base_dual_inverse)
        return reader

    def base_wrench(self, positions, velocities=None, accelerations=None, wrenches=()) -> np.ndarray:
        """[fx, fy, fz, τx, τy, τz] the robot exerts on its mount, base frame at its origin.

        At rest it equals total mass × gravity, with torque c × F (c = whole-robot
        centre of mass in the base frame).  Joint friction is internal to the
        robot and does not appear.
        """
        q = self._q(positions)
        v = self._v(velocities, "velocity")
        a = self._v(accelerations, "acceleration")
        self._rnea(q, v, a, self.compile_wrenches(wrenches))
        return self.base_wrench_reader().read().copy()

    # ----------------------------------------------------- forward dynamics
    def forward_dynamics(self, positions, velocities, torques, wrenches=(),
                         include_friction: bool = False) -> np.ndarray:
        """q̈ (n,) from τ by ABA (friction F(q̇) subtracted from τ when asked)."""
        q = self._q(positions)
        qd = as_vector(velocities, self.n, "velocity")
        tau = as_vector(torques, self.n, "effort")
        if include_friction:
            tau = tau - self.friction.torque(qd)
        model, data = self.context()
        fext = self.compile_wrenches(wrenches)
        v = self.robot.to_pin_v(qd)
        t = self.robot.to_pin_v(tau)
        acc = forward_dynamics(model, data, q, v, t, fext)
        return self.robot.from_pin_v(acc.copy())

    def energies(self, positions, velocities) -> tuple[float, float]:
        """(kinetic T, potential U) in J, with the payload; U = −Σ m gᵀc (zero at the base)."""
        model, data = self.context()
        q = self._q(positions)
        v = self._v(velocities, "velocity")
        return energies(model, data, q, v)

    # ------------------------------------------- Cartesian and manipulability
    def effort_weights(self, torque_weighting: str) -> np.ndarray | None:
        """W diagonal in Pinocchio v order for ``manipulability.torque_weighting``."""
        limits = torque_weighting_limits(self.robot, torque_weighting)
        return None if limits is None else self.robot.to_pin_v(limits)

    def manipulability(self, positions, frame: str | None = None,
                       torque_weighting: str = "none") -> Manipulability:
        """Velocity, acceleration and inertia ellipsoids of ``frame`` (default tip)."""
        model, data = self.context()
        fid = self.robot.tip_id if frame is None else self.robot.frame_id(frame, "frame")
        q = self._q(positions)
        jac = self.to_base_axes(pin.computeFrameJacobian(model, data, q, fid, LWA).copy())
        tip = self.robot.base_placement.actInv(data.oMf[fid]).translation
        m_inv = inverse_mass(model, data, q)
        return manipulability(jac[:3], m_inv, tip, self.effort_weights(torque_weighting))

    def operational_space(self, positions, velocities=None,
                          frame: str | None = None) -> OperationalSpace:
        """Λ, μ, p, J̄ᵀF of ``frame`` (default tip); see ``opspace``."""
        model, data = self.context()
        q = self._q(positions)
        v = self._v(velocities, "velocity")
        fid = self.robot.tip_id if frame is None else self.robot.frame_id(frame, "frame")
        jac = self.to_base_axes(pin.computeFrameJacobian(model, data, q, fid, LWA).copy())
        m_inv = inverse_mass(model, data, q)
        gravity = pin.computeGeneralizedGravity(model, data, q).copy()
        coriolis = pin.nonLinearEffects(model, data, q, v).copy() - gravity
        friction = self.robot.to_pin_v(self.friction.torque(self.robot.from_pin_v(v)))
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
        acc = pin.getFrameClassicalAcceleration(model, data, fid, LWA)
        jdot_qd = self.to_base_axes(np.concatenate([acc.linear, acc.angular]))
        return operational_space(jac, m_inv, coriolis, gravity, friction, jdot_qd)
