"""Payload identification from measured joint efforts, by least squares on Pinocchio's regressor.

A rigid payload fixed to frame F adds to the joint torques (model order)::

    Δτ = τ_meas − τ_model(q, q̇, q̈) = J_F(q)ᵀ Y_F(q, q̇, q̈) φ

with τ_model the inverse dynamics of the ``Dynamics`` given (its friction
included, its own payload if any: the estimate is the load beyond it), J_F the
LOCAL 6×n Jacobian of F, Y_F Pinocchio's ``frameBodyRegressor`` (6×10, the
body's spatial force in F per inertial parameter, gravity included) and φ the
payload's inertial parameters in F, in Pinocchio's order::

    φ = [m, m·cx, m·cy, m·cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]   (I about F's origin)

Static samples (q̇ = q̈ = 0) see only gravity: the force m·g and the moment
(m·c) × g in F.  They identify the mass and m·c (four parameters) and
nothing of the inertia; across the poses gravity must take at least two
directions in F (the payload frame tilted between poses), otherwise the centre
of mass along gravity is not observable.  The inertia is estimated only from
moving samples (``estimate_inertia``), which must rotate and accelerate the
payload about all three axes of F.  Without ``estimate_inertia`` the fit
assumes the inertia about F's origin is negligible in the samples given (exact
for static samples).

The stacked system is solved with its columns scaled to unit norm (so that
the parameters' different units do not matter); ``condition_number`` is that
scaled matrix's, and a condition number above ``MAX_CONDITION`` is refused
with a ``ValueError`` saying which parameters the samples do not excite.
The result is converted to the ``Payload`` convention: com in F (m), inertia
[ixx, ixy, ixz, iyy, iyz, izz] about the com in F's axes (parallel-axis theorem).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..dynamics.rigid_body import Dynamics
from ..dynamics.model import Payload, as_batch, frame_body_regressor

LOCAL = pin.ReferenceFrame.LOCAL

#: largest accepted condition number of the column-scaled regressor
MAX_CONDITION = 1e6
#: positions closer than this (rad or m, every joint) are one pose
SAME_POSE = 1e-6
_NAMES = ("mass", "m·cx", "m·cy", "m·cz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")


@dataclass(frozen=True)
class PayloadEstimate:
    """An identified payload: mass (kg), com (3,) m, inertia (6,) kg·m² about the com, in ``frame``.

    ``inertia`` = [ixx, ixy, ixz, iyy, iyz, izz], zero unless estimated.
    ``residual_rms`` (N·m or N): RMS of τ_meas − τ_model − regressor·φ over all
    joints and samples; ``condition_number`` of the column-scaled regressor.
    """

    mass: float
    com: np.ndarray
    inertia: np.ndarray
    residual_rms: float
    condition_number: float
    samples_used: int
    frame: str
    inertia_estimated: bool = False

    def as_payload(self) -> Payload:
        """The estimate as a ``Payload`` (validated: a negative mass or an inertia that is
        not positive semi-definite is refused by ``Payload.validated``)."""
        return Payload(float(self.mass), tuple(float(c) for c in self.com),
                       tuple(float(i) for i in self.inertia), self.frame).validated()


def regressor(dynamics: Dynamics, frame_id: int, q: np.ndarray, qd: np.ndarray,
              qdd: np.ndarray) -> np.ndarray:
    """(k·n, 10) rows J_Fᵀ Y_F for k samples (model order, rows sample by sample)."""
    robot = dynamics.robot
    model, data = dynamics.context(True, True)
    qs = robot.configurations(q)
    vs, accs = robot.to_pin_v(qd), robot.to_pin_v(qdd)
    k, n = q.shape
    out = np.empty((k, n, 10))
    for i in range(k):
        jac = pin.computeFrameJacobian(model, data, qs[i], frame_id, LOCAL)
        pin.rnea(model, data, qs[i], vs[i], accs[i])          # data.v, data.a_gf
        body = frame_body_regressor(model, data, frame_id)   # mimic joints too
        out[i] = robot.from_pin_matrix(jac.T @ body, rows=True, cols=False)
    return out.reshape(k * n, 10)


def gravity_directions(dynamics: Dynamics, frame_id: int, q: np.ndarray) -> np.ndarray:
    """Unit gravity direction in F's axes (k, 3) at each pose."""
    robot = dynamics.robot
    model, data = dynamics.context(True, True)
    g = model.gravity.linear
    out = np.empty((q.shape[0], 3))
    for i, qi in enumerate(robot.configurations(q)):
        pin.framesForwardKinematics(model, data, qi)
        out[i] = data.oMf[frame_id].rotation.T @ g
    norm = np.linalg.norm(g)
    return out / norm if norm > 0 else out


def _direction(vec: np.ndarray) -> str:
    vec = vec / np.linalg.norm(vec)
    vec = vec if vec[np.argmax(np.abs(vec))] > 0 else -vec
    return "(" + ", ".join(f"{c:.3g}" for c in vec + 0.0) + ")"


def _unobservable(null: np.ndarray, params: int, frame: str, gdirs: np.ndarray) -> str:
    """Words for the least-excited parameter combination ``null`` (unscaled)."""
    null = null / np.linalg.norm(null)
    weight = np.abs(null)
    parts = []
    if weight[0] > 0.3:
        parts.append("the mass is not observable (the poses do not load the joints with the "
                     "payload's weight)")
    com = null[1:4]
    if np.linalg.norm(com) > 0.3:
        what = f"the centre of mass along {_direction(com)} in '{frame}' is not observable"
        _, s, vt = np.linalg.svd(gdirs, full_matrices=False)
        if s.size < 2 or s[1] < 1e-3 * max(s[0], 1e-300):
            what += (f": gravity keeps the direction {_direction(vt[0])} in '{frame}' in every "
                     "pose (tilt the payload frame between poses, about two axes)")
        else:
            what += " (the joints do not feel the moment of the weight about that axis)"
        parts.append(what)
    if params > 4 and np.linalg.norm(null[4:]) > 0.3:
        combo = " + ".join(f"{c:.2g}·{_NAMES[4 + j]}" for j, c in enumerate(null[4:])
                           if abs(c) > 0.2)
        parts.append(f"the inertia combination {combo} is not observable (the motion must "
                     "rotate and accelerate the payload about all three axes of "
                     f"'{frame}')")
    return "; ".join(parts) or "the samples do not excite the payload parameters"


def identify_payload(dynamics_without_payload: Dynamics, frame: str | None, q, qd=None,
                     qdd=None, tau_meas=None, estimate_inertia: bool = False) -> PayloadEstimate:
    """Least-squares payload at ``frame`` (None = tip) from k samples (see the module doc).

    ``q``, ``qd``, ``qdd``, ``tau_meas``: (k, n) in model order (rad, rad/s,
    rad/s², N·m; m and N for prismatic joints); ``qd``/``qdd`` None = zero
    (static poses).  Static poses give the mass and the centre of mass only;
    ``estimate_inertia`` needs moving samples.  ``ValueError`` naming the
    field for bad input, and saying what is missing when the samples do not
    excite the parameters ("all samples at one pose", the centre of mass along
    gravity, an inertia combination).
    """
    dyn = dynamics_without_payload
    robot, n = dyn.robot, dyn.n
    frame = frame or robot.tip_frame
    fid = robot.frame_id(frame, "payload.frame")
    positions = as_batch(q, n, "samples.positions")
    k = positions.shape[0]
    if tau_meas is None:
        raise ValueError("samples.effort: required (measured joint efforts)")
    torques = as_batch(tau_meas, n, "samples.effort")
    velocities = np.zeros_like(positions) if qd is None else as_batch(qd, n, "samples.velocities")
    accelerations = np.zeros_like(positions) if qdd is None else as_batch(
        qdd, n, "samples.accelerations")
    for name, arr in (("samples.effort", torques), ("samples.velocities", velocities),
                      ("samples.accelerations", accelerations)):
        if arr.shape[0] != k:
            raise ValueError(f"{name}: expected {k} points (one per position), got {arr.shape[0]}")
    moving = bool(np.any(velocities) or np.any(accelerations))
    if estimate_inertia and not moving:
        raise ValueError("estimate_inertia needs moving samples (velocities/accelerations): "
                         "static poses identify only the mass and the centre of mass")
    params = 10 if estimate_inertia else 4
    if k < 2:
        raise ValueError(f"samples: need at least 2 poses, got {k}")
    if np.max(np.abs(positions - positions[0])) <= SAME_POSE:
        raise ValueError("samples: all samples at one pose (the centre of mass along gravity "
                         "is not observable; tilt the payload frame between poses)")
    if k * n < params:
        raise ValueError(f"samples: {k} samples of {n} joints give {k * n} equations for "
                         f"{params} parameters")
    residual = torques - dyn.inverse_dynamics_batch(positions, velocities, accelerations)
    full = regressor(dyn, fid, positions, velocities, accelerations)
    a = full[:, :params]
    b = residual.reshape(-1)
    scale = np.linalg.norm(a, axis=0)
    gdirs = gravity_directions(dyn, fid, positions)
    if np.any(scale == 0.0):
        null = np.zeros(params)
        null[int(np.argmin(scale))] = 1.0
        raise ValueError(f"samples: {_unobservable(null, params, frame, gdirs)}")
    scaled = a / scale
    _, sing, vt = np.linalg.svd(scaled, full_matrices=False)
    condition = float(sing[0] / sing[-1]) if sing[-1] > 0 else np.inf
    if not condition <= MAX_CONDITION:
        null = vt[-1] / scale
        raise ValueError(f"samples: {_unobservable(null, params, frame, gdirs)} "
                         f"(condition number {condition:.3g})")
    solution, *_ = np.linalg.lstsq(scaled, b, rcond=None)
    phi = solution / scale
    fit = a @ phi - b
    rms = float(np.sqrt(np.mean(fit * fit)))
    mass = float(phi[0])
    com = phi[1:4] / mass if mass > 0.0 else np.zeros(3)
    inertia = np.zeros(6)
    if estimate_inertia:
        ixx, ixy, iyy, ixz, iyz, izz = phi[4:]
        about_origin = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        # parallel axis: I_origin = I_com + m (|c|² 1 − c cᵀ)
        about_com = about_origin - mass * (com @ com * np.eye(3) - np.outer(com, com))
        inertia = about_com[[0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]]
    return PayloadEstimate(mass, com, inertia, rms, condition, k, frame, estimate_inertia)
