"""The robot model: a fixed-base arm loaded from URDF into Pinocchio.

Conventions used by every module of the core:

* **Joint order.** Every joint vector or matrix the core takes or returns is in
  the order of ``RobotModel.joint_names`` (the ``joints`` list given at load
  time, default: all movable joints in URDF tree order).  Joints of the URDF
  that are not listed are locked at 0 (their mass still counts).
* **Joint coordinates.** Plain angles (rad) or displacements (m), one per
  joint, also for ``continuous`` joints, which Pinocchio stores as (cos, sin).
* **Frames.** Cartesian quantities are expressed in ``base_frame`` (default:
  the URDF root link), which must be rigidly attached to the root.  Frame
  names are URDF link names (joint names are accepted as a fallback).
* **Tip and arms.** ``RobotModel.arms`` are the arms of the movable tree
  (``urdf_checks.find_arms``), each with its end frame; ``tip_frame``
  (operational space, payload and wrench defaults) is given, or the first
  arm's end (``urdf_checks.choose_tip``); ``RobotModel.tip_reason`` says which and why.
* **Fixed joints** are merged by Pinocchio: the mass and inertia of links
  behind fixed joints are added to the moving body they hang from.
* **Mimic joints** (``<mimic>`` on a movable joint) follow their joint
  (position = multiplier·q + offset) through Pinocchio's own support
  (``buildModelFromXML(..., mimic=True)``): they are no state variables, so
  ``joint_names`` are the independent joints only, and the torque of a
  mimicked joint includes its followers' (τ_j + Σ multiplier·τ_follower, as
  Pinocchio's RNEA gives it).  ``RobotModel.mimic`` lists them.  Pinocchio 4.1
  has no ABA or ``computeMinverse`` for such models: ``forward_dynamics`` and
  ``inverse_mass`` below give the same results through CRBA for every model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .urdf_checks import (UrdfSummary, choose_tip, find_arms, inspect_urdf, read_urdf_file,
                          without_mimic)


@dataclass(frozen=True)
class Mimic:
    """A mimic joint: position = multiplier·q[joint] + offset (rad or m)."""

    name: str
    joint: str
    multiplier: float
    offset: float


def has_mimic(model: pin.Model) -> bool:
    """True when a Pinocchio model has mimic joints."""
    return len(model.mimicking_joints) > 0


def forward_dynamics(model: pin.Model, data: pin.Data, q, v, tau, fext=None) -> np.ndarray:
    """q̈ = M⁻¹ (τ − b(q, v) + Σ Jᵀf): ``pin.aba``, or through CRBA and RNEA for a model with
    mimic joints (Pinocchio 4.1 has no ABA for them).  A new array."""
    if not has_mimic(model):
        return pin.aba(model, data, q, v, tau) if fext is None else pin.aba(model, data, q, v, tau, fext)
    zero = np.zeros(model.nv)
    bias = pin.rnea(model, data, q, v, zero) if fext is None else pin.rnea(model, data, q, v, zero, fext)
    mass = pin.crba(model, data, q)
    return np.linalg.solve(np.triu(mass) + np.triu(mass, 1).T, tau - bias)


def inverse_mass(model: pin.Model, data: pin.Data, q) -> np.ndarray:
    """M(q)⁻¹: ``pin.computeMinverse`` (which also leaves the joint placements and Jacobians
    in ``data``), or for a model with mimic joints the inverse of CRBA's M after the same
    kinematics (``computeJointJacobians``).  Full and symmetric either way."""
    if not has_mimic(model):
        return pin.computeMinverse(model, data, q)
    pin.computeJointJacobians(model, data, q)
    mass = pin.crba(model, data, q)
    return np.linalg.inv(np.triu(mass) + np.triu(mass, 1).T)


def frame_body_regressor(model: pin.Model, data: pin.Data, frame_id: int) -> np.ndarray:
    """``pin.frameBodyRegressor`` after an RNEA (6×10), or for a model with mimic joints (which
    it does not take in 4.1) the same from the frame's velocity and acceleration with gravity
    (``pin.bodyRegressor`` of ``data.v``, ``data.a_gf`` moved into the frame)."""
    if not has_mimic(model):
        return pin.frameBodyRegressor(model, data, frame_id)
    frame = model.frames[frame_id]
    joint, placement = frame.parentJoint, frame.placement
    return pin.bodyRegressor(placement.actInv(data.v[joint]), placement.actInv(data.a_gf[joint]))


def energies(model: pin.Model, data: pin.Data, q, v) -> tuple[float, float]:
    """(kinetic ½ q̇ᵀM q̇, potential −m gᵀc) in J; Pinocchio's own functions where it has them
    for the model (not for mimic joints in 4.1)."""
    if not has_mimic(model):
        return (float(pin.computeKineticEnergy(model, data, q, v)),
                float(pin.computePotentialEnergy(model, data, q)))
    mass = pin.crba(model, data, q)
    mass = np.triu(mass) + np.triu(mass, 1).T
    com = pin.centerOfMass(model, data, q)
    return float(0.5 * v @ mass @ v), float(-data.mass[0] * model.gravity.linear @ com)


def as_vector(value, size: int, what: str) -> np.ndarray:
    """``value`` as a finite float vector of ``size``; ``ValueError`` naming ``what``."""
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{what}: expected {size} numbers") from None
    if arr.size != size:
        raise ValueError(f"{what}: expected {size} values, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what}: contains NaN or Inf")
    return arr


def as_batch(value, n: int, what: str) -> np.ndarray:
    """``value`` as a finite (k, n) float array; a (n,) vector becomes (1, n)."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{what}: expected a (points, {n}) array of numbers") from None
    if arr.ndim == 1:
        arr = arr.reshape(1, -1)
    if arr.ndim != 2 or arr.shape[1] != n:
        raise ValueError(f"{what}: expected shape (points, {n}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.argwhere(~np.isfinite(arr))[0, 0])
        raise ValueError(f"{what}: NaN or Inf at point {bad}")
    return arr


@dataclass(frozen=True)
class Payload:
    """A rigid payload attached to ``frame`` (None = the tip frame).

    mass in kg; com (m) is the centre of mass in ``frame``; inertia
    [ixx, ixy, ixz, iyy, iyz, izz] (kg·m²) is about the centre of mass, axes of
    ``frame``.  A zero mass means no payload.
    """

    mass: float = 0.0
    com: tuple = (0.0, 0.0, 0.0)
    inertia: tuple = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    frame: str | None = None

    def validated(self) -> "Payload":
        """Return a checked copy; ``ValueError`` naming the field otherwise.

        The inertia is all zeros (a point mass) or positive definite with
        principal moments obeying the triangle inequality.
        """
        mass = float(self.mass)
        if not np.isfinite(mass) or mass < 0.0:
            raise ValueError(f"payload.mass: must be finite and >= 0, got {self.mass}")
        com = as_vector(self.com, 3, "payload.com")
        inertia = as_vector(self.inertia, 6, "payload.inertia")
        if np.any(inertia != 0.0):   # all zeros = a point mass
            moments = np.linalg.eigvalsh(self.inertia_matrix(inertia))
            if moments[0] <= 0.0:
                raise ValueError("payload.inertia: not positive definite ([ixx, ixy, ixz, iyy, "
                                 "iyz, izz] about the centre of mass, kg m^2; all zeros = point mass)")
            if moments[2] > moments[0] + moments[1] + 1e-12 * moments[2]:
                raise ValueError("payload.inertia: principal moments violate the triangle "
                                 "inequality (no rigid body has them)")
        return Payload(mass, tuple(com), tuple(inertia), self.frame or None)

    @staticmethod
    def inertia_matrix(inertia) -> np.ndarray:
        ixx, ixy, ixz, iyy, iyz, izz = inertia
        return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]], dtype=float)

    @property
    def is_empty(self) -> bool:
        return self.mass == 0.0


class RobotModel:
    """A URDF arm in Pinocchio with the name, frame and limit bookkeeping.

    Immutable after construction and safe to share between threads; the
    computations live in ``Dynamics`` objects, one per thread.
    """

    def __init__(self, urdf_xml: str, base_frame: str | None = None,
                 tip_frame: str | None = None, joints=None):
        self.summary: UrdfSummary = inspect_urdf(urdf_xml)
        try:
            full = pin.buildModelFromXML(self.summary.model_xml, mimic=True)
        except Exception as exc:  # pinocchio raises RuntimeError/ValueError variants
            raise ValueError(f"robot_description: Pinocchio could not build the model ({exc})") from None
        infos = self.summary.joints
        movable = [n for n, j in zip(list(full.names)[1:], list(full.joints)[1:]) if j.nv > 0]
        followers = [n for n in list(full.names)[1:] if n not in movable]
        if not movable:
            raise ValueError("robot_description: the URDF has no movable joints")
        if joints is None or len(joints) == 0:
            joints = movable
        joints = [str(j) for j in joints]
        if len(set(joints)) != len(joints):
            raise ValueError("joints: duplicate joint names")
        for name in joints:
            if name in followers:
                raise ValueError(f"joints: '{name}' is a mimic joint (it follows "
                                 f"'{infos[name].mimic}'); list '{infos[name].mimic}' instead")
            if name not in movable:
                raise ValueError(f"joints: '{name}' is not a movable joint of the URDF")
        reference = None
        held = [n for n in followers if infos[n].mimic not in joints]
        if held:   # a locked joint's mimic joints are locked with it, at their offset
            full = pin.buildModelFromXML(without_mimic(self.summary.model_xml, held), mimic=True)
            reference = pin.neutral(full)
            for name in held:
                reference[full.joints[full.getJointId(name)].idx_q] = infos[name].mimic_offset
            movable += held
            followers = [n for n in followers if n not in held]
        #: the mimic joints (URDF order), each following a joint of ``joint_names``
        self.mimic: list[Mimic] = [Mimic(n, infos[n].mimic, infos[n].mimic_multiplier,
                                         infos[n].mimic_offset) for n in followers]
        locked = [full.getJointId(n) for n in movable if n not in joints]
        if reference is None:
            reference = pin.neutral(full)
        model = pin.buildReducedModel(full, locked, reference) if locked else full
        self.model: pin.Model = model
        self.name = self.summary.name
        self.joint_names: list[str] = joints
        self.n = len(joints)
        self.locked_joints = [n for n in movable if n not in joints]
        jids = [model.getJointId(n) for n in joints]
        #: index into pinocchio's velocity vector of each external joint
        self.v_index = np.array([model.joints[j].idx_v for j in jids], dtype=np.intp)
        self.identity_order = bool(np.array_equal(self.v_index, np.arange(self.n)))
        continuous = [model.joints[j].nq == 2 for j in jids]
        self.continuous = np.array(continuous, dtype=bool)
        q_idx = np.array([model.joints[j].idx_q for j in jids], dtype=np.intp)
        self._plain_ext = np.flatnonzero(~self.continuous)
        self._plain_q = q_idx[~self.continuous]
        self._cont_ext = np.flatnonzero(self.continuous)
        self._cos_q = q_idx[self.continuous]
        self._sin_q = self._cos_q + 1
        self._neutral = pin.neutral(model)
        #: q equals the joint coordinates themselves (no continuous joints, same order)
        self.q_is_angles = bool(model.nq == self.n and np.array_equal(q_idx, np.arange(self.n)))
        self._index_cache: dict[tuple, np.ndarray] = {}
        self._frames: dict[str, int] = {}  # link (BODY) frames win over joint frames
        for fid, frame in enumerate(model.frames):
            known = self._frames.get(frame.name)
            if known is None or (frame.type == pin.FrameType.BODY
                                 and model.frames[known].type != pin.FrameType.BODY):
                self._frames[frame.name] = fid
        # limits from the URDF (inf where absent or a continuous joint's range)
        infos = [self.summary.joints[n] for n in joints]
        self.effort_limits = np.array([j.effort if j.effort else np.inf for j in infos])
        self.velocity_limits = np.array([j.velocity if j.velocity else np.inf for j in infos])
        self.lower_limits = np.array([
            j.lower if (j.lower is not None and j.type != "continuous") else -np.inf for j in infos])
        self.upper_limits = np.array([
            j.upper if (j.upper is not None and j.type != "continuous") else np.inf for j in infos])
        self.urdf_damping = np.array([j.damping for j in infos])
        self.urdf_friction = np.array([j.friction for j in infos])
        self.root_frame = self.summary.root
        self.base_frame = base_frame or self.root_frame
        base_id = self.frame_id(self.base_frame, "base_frame")
        if model.frames[base_id].parentJoint != 0:
            raise ValueError(
                f"base_frame: '{self.base_frame}' moves with a joint; it must be rigidly "
                "attached to the URDF root")
        #: pose of the base frame in the root (world) frame
        self.base_placement: pin.SE3 = model.frames[base_id].placement.copy()
        #: the arms of the movable tree (``urdf_checks.Arm``: joints, end frame, reason)
        self.arms = find_arms(self.summary, self.joint_names)
        if tip_frame:
            self.tip_frame, self.tip_reason = tip_frame, "set by tip_frame"
        else:
            choice = choose_tip(self.summary, self.joint_names)
            self.tip_frame, self.tip_reason = choice.frame, choice.reason
        self.tip_id = self.frame_id(self.tip_frame, "tip_frame")
        self._check_mass_matrix()

    # ------------------------------------------------------------------ loading
    @classmethod
    def from_urdf_file(cls, path: str, **kwargs) -> "RobotModel":
        """Load from a file (size-limited; errors do not echo the path)."""
        return cls(read_urdf_file(path), **kwargs)

    def _check_mass_matrix(self) -> None:
        data = self.model.createData()
        mass = pin.crba(self.model, data, self._neutral)
        diag = np.diag(mass)[self.v_index]
        for name, value in zip(self.joint_names, diag):
            if not value > 1e-12:
                raise ValueError(
                    f"robot_description: joint '{name}' moves no mass or inertia "
                    "(mass matrix singular at the zero pose)")
        try:
            np.linalg.cholesky(mass)
        except np.linalg.LinAlgError:
            raise ValueError(
                "robot_description: mass matrix not positive definite at the zero pose") from None

    # ------------------------------------------------------------ bookkeeping
    def frame_id(self, name: str, what: str = "frame") -> int:
        """Pinocchio frame index of a link (or joint) name; ``ValueError`` if unknown.

        Never relies on ``Model.getFrameId``, which returns an out-of-range
        index for an unknown name instead of failing.
        """
        fid = self._frames.get(name)
        if fid is None:
            raise ValueError(f"{what}: unknown frame '{name}'")
        return fid

    def has_frame(self, name: str) -> bool:
        return name in self._frames

    @property
    def frame_names(self) -> list[str]:
        return list(self._frames)

    def index_of(self, names) -> np.ndarray:
        """Indices into ``names`` of each model joint, in model order.

        ``names`` may list the joints in any order and contain extra names;
        a missing or duplicated model joint raises ``ValueError``.  Cached per
        distinct name list.
        """
        key = tuple(names)
        hit = self._index_cache.get(key)
        if hit is not None:
            return hit
        position = {}
        for i, name in enumerate(key):
            if name in position and name in self.joint_names:
                raise ValueError(f"name: joint '{name}' appears twice")
            position[name] = i
        missing = [n for n in self.joint_names if n not in position]
        if missing:
            raise ValueError(f"name: missing joint(s) {', '.join(missing)}")
        index = np.array([position[n] for n in self.joint_names], dtype=np.intp)
        if len(self._index_cache) > 64:
            self._index_cache.clear()
        self._index_cache[key] = index
        return index

    def configuration(self, angles, out: np.ndarray | None = None) -> np.ndarray:
        """Pinocchio configuration q (nq,) from joint coordinates (n,) in model order."""
        q = self._neutral.copy() if out is None else out
        if self.q_is_angles:
            q[:] = angles
            return q
        q[self._plain_q] = angles[self._plain_ext]
        if self._cont_ext.size:
            theta = angles[self._cont_ext]
            q[self._cos_q] = np.cos(theta)
            q[self._sin_q] = np.sin(theta)
        return q

    def configurations(self, angles: np.ndarray) -> np.ndarray:
        """Batch form of ``configuration``: (k, n) -> (k, nq)."""
        q = np.tile(self._neutral, (angles.shape[0], 1))
        q[:, self._plain_q] = angles[:, self._plain_ext]
        if self._cont_ext.size:
            theta = angles[:, self._cont_ext]
            q[:, self._cos_q] = np.cos(theta)
            q[:, self._sin_q] = np.sin(theta)
        return q

    def angles(self, q: np.ndarray) -> np.ndarray:
        """Joint coordinates (n,) from a Pinocchio configuration (inverse of ``configuration``)."""
        out = np.empty(self.n)
        out[self._plain_ext] = q[self._plain_q]
        if self._cont_ext.size:
            out[self._cont_ext] = np.arctan2(q[self._sin_q], q[self._cos_q])
        return out

    def to_pin_v(self, x: np.ndarray) -> np.ndarray:
        """A joint-space vector (n,) or batch (k, n) from model order to Pinocchio's v order."""
        if self.identity_order:
            return x
        out = np.empty_like(x)
        out[..., self.v_index] = x
        return out

    def from_pin_v(self, x: np.ndarray) -> np.ndarray:
        """A vector (…, nv) from Pinocchio's v order to model order."""
        if self.identity_order:
            return x
        return x[..., self.v_index]

    def from_pin_matrix(self, mat: np.ndarray, rows: bool = True, cols: bool = True) -> np.ndarray:
        """Reorder a matrix from Pinocchio's v order (rows and/or columns) to model order."""
        if self.identity_order:
            return mat
        if rows:
            mat = mat[self.v_index]
        if cols:
            mat = mat[:, self.v_index]
        return mat

    @property
    def total_mass(self) -> float:
        """Mass of the whole robot (kg), including the root link and locked joints."""
        return float(sum(inertia.mass for inertia in self.model.inertias))

    def payload_model(self, payload: Payload) -> pin.Model:
        """A copy of the Pinocchio model with ``payload`` added to its frame's body."""
        model = pin.Model(self.model)
        if payload is None or payload.is_empty:
            return model
        fid = self.frame_id(payload.frame or self.tip_frame, "payload.frame")
        frame = model.frames[fid]
        body = pin.Inertia(float(payload.mass), np.asarray(payload.com, dtype=float),
                           Payload.inertia_matrix(payload.inertia))
        joint = frame.parentJoint
        model.inertias[joint] = model.inertias[joint] + frame.placement.act(body)
        return model
