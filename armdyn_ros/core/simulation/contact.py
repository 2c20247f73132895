"""Contact with the environment: planes, robot contact points, per-sample contact records.

A **surface** is a plane through ``point`` (base frame, m) whose unit
``normal`` points into free space, with an isotropic Coulomb coefficient
``friction`` (μ ≥ 0).  A robot **contact point** is the origin of a named frame
(add a fixed link for a tool tip).  Every (frame, surface) pair is one possible
point-on-plane contact; its **gap** is the signed distance of the frame origin
to the plane (m, > 0 in free space).  The contact is unilateral and inelastic:

* SEPARATED — zero force;
* STICKING — zero tangential velocity (no creep), force inside the cone
  |f_t| ≤ μ f_n;
* SLIDING — |f_t| = μ f_n, f_t opposing the slip.

Forces are BY the surface ON the robot, in base axes (N).  The per-step
problem that decides these states together with the joint friction and the
joint stops lives in ``contact_solver``; the time stepping in
``contact_kernel``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..dynamics.model import RobotModel

SEPARATED, STICKING, SLIDING = 0, 1, 2
STATE_NAMES = ("SEPARATED", "STICKING", "SLIDING")
#: at most this many (frame, surface) pairs per simulation: each active pair adds a
#: 3×3 block to the per-step problem, solved densely
MAX_CONTACTS = 64
#: floats per pair in a kernel record: state, position (3), force (3), gap
PAIR_FIELDS = 8


def _finite3(value, what: str) -> np.ndarray:
    try:
        vec = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{what}: expected 3 numbers") from None
    if vec.size != 3:
        raise ValueError(f"{what}: expected 3 numbers, got {vec.size}")
    if not np.all(np.isfinite(vec)):
        raise ValueError(f"{what}: NaN or Inf in {vec.tolist()}")
    return vec


@dataclass(frozen=True)
class ContactSurface:
    """A plane: ``point`` (base frame, m), ``normal`` (into free space), Coulomb μ."""

    name: str
    point: tuple = (0.0, 0.0, 0.0)
    normal: tuple = (0.0, 0.0, 1.0)
    friction: float = 0.5

    def checked(self, what: str = "contact_surfaces[0]") -> "ContactSurface":
        """A validated copy with a unit normal; ``ValueError`` naming the field."""
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"{what}.name: expected a non-empty string")
        point = _finite3(self.point, f"{what}.point")
        normal = _finite3(self.normal, f"{what}.normal")
        norm = math.hypot(*normal.tolist())  # no overflow for components near 1e308
        if norm < 1e-9:
            raise ValueError(f"{what}.normal: must be non-zero (it points into free space), "
                             f"got {normal.tolist()}")
        try:
            mu = float(self.friction)
        except (TypeError, ValueError):
            raise ValueError(f"{what}.friction: expected a number (Coulomb μ)") from None
        if not math.isfinite(mu) or mu < 0.0:
            raise ValueError(f"{what}.friction: Coulomb μ must be >= 0 and finite, got "
                             f"{self.friction}")
        return ContactSurface(self.name, tuple(point.tolist()),
                              tuple((normal / norm).tolist()), mu)


@dataclass
class ContactSamples:
    """Contacts per output sample and (frame, surface) pair (frame-major order).

    ``pairs`` (p,) of (frame, surface) names; ``state`` (k, p) of
    SEPARATED/STICKING/SLIDING; ``position`` (k, p, 3) the frame origin, base
    frame (m); ``force`` (k, p, 3) BY the surface ON the robot, base axes (N);
    ``gap`` (k, p) signed distance to the plane (m).  Sample j is the state at
    the sample's time and the force of the step that starts there.
    """

    pairs: list = field(default_factory=list)
    state: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), dtype=np.uint8))
    position: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3)))
    force: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3)))
    gap: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    @classmethod
    def from_records(cls, pairs: list, rows: np.ndarray) -> "ContactSamples":
        """From kernel records (k, p·PAIR_FIELDS)."""
        k, p = rows.shape[0], len(pairs)
        rec = rows.reshape(k, p, PAIR_FIELDS)
        return cls(list(pairs), rec[:, :, 0].astype(np.uint8), rec[:, :, 1:4].copy(),
                   rec[:, :, 4:7].copy(), rec[:, :, 7].copy())


@dataclass(frozen=True)
class Contact:
    """One (frame, surface) pair now (``Stepper.contacts``); units as ``ContactSamples``."""

    frame: str
    surface: str
    state: int
    position: tuple
    force: tuple
    gap: float


class ContactScene:
    """Validated surfaces and frames of one simulation, in Pinocchio's world frame.

    ``frames`` are robot frame names (``ValueError`` naming an unknown one as
    ``contact_frames[i]``); pairs are frame-major: pair = f·S + s.
    """

    def __init__(self, robot: RobotModel, surfaces=(), frames=()):
        surfaces = [s if isinstance(s, ContactSurface) else ContactSurface(*s)
                    for s in surfaces]
        self.surfaces = [s.checked(f"contact_surfaces[{i}]") for i, s in enumerate(surfaces)]
        names = [s.name for s in self.surfaces]
        for i, name in enumerate(names):
            if name in names[:i]:
                raise ValueError(f"contact_surfaces[{i}].name: '{name}' given twice")
        frames = list(frames)
        if self.surfaces and not frames:
            frames = [robot.model.frames[robot.tip_id].name]
        self.frames = frames
        self.frame_ids = [robot.frame_id(name, f"contact_frames[{i}]")
                          for i, name in enumerate(frames)]
        count = len(frames) * len(self.surfaces)
        if count > MAX_CONTACTS:
            raise ValueError(f"contact_frames × contact_surfaces: {len(frames)} × "
                             f"{len(self.surfaces)} = {count} contacts, more than the limit "
                             f"of {MAX_CONTACTS}")
        self.pairs = [(f, s.name) for f in frames for s in self.surfaces]
        base = robot.base_placement
        self.base_rotation = base.rotation.copy()
        self.base_translation = base.translation.copy()
        # plane in the world (URDF root) frame: normal, offset (gap = n·p − d), tangent basis
        self.normals = np.array([base.rotation @ np.array(s.normal) for s in self.surfaces])
        points = np.array([base.act(np.array(s.point)) for s in self.surfaces]).reshape(-1, 3)
        self.offsets = np.einsum("ij,ij->i", self.normals.reshape(-1, 3), points)
        self.mu = np.array([s.friction for s in self.surfaces])
        #: per surface 3×3 [t1 t2 n] (columns) in world axes
        self.bases = np.array([_basis(n) for n in self.normals]).reshape(-1, 3, 3)
        #: their transposes (rows t1, t2, n), C-contiguous
        self.bases_t = np.ascontiguousarray(self.bases.transpose(0, 2, 1))
        inv = np.argsort(robot.v_index)  # model order → Pinocchio velocity order
        #: (frames, nv) lever bounds of ``reach_lengths`` (Pinocchio velocity order)
        self.reach = reach_lengths(robot.model, self.frame_ids,
                                   robot.lower_limits[inv], robot.upper_limits[inv])
        #: a free step's pair records (p, PAIR_FIELDS): state SEPARATED, zero force,
        #: position and gap NaN (``fill_geometry`` fills them from the sampled state);
        #: read-only, shared by the kernels of this scene
        self.free_records = np.zeros((len(self.pairs), PAIR_FIELDS))
        self.free_records[:, 1:4] = math.nan
        self.free_records[:, 7] = math.nan
        self.free_records.flags.writeable = False
        #: the frames' ``frame_chain`` (for ``fill_geometry``)
        self.chains = [frame_chain(robot.model, fid) for fid in self.frame_ids]

    @property
    def empty(self) -> bool:
        return not self.pairs

    def geometry(self, model: pin.Model, data: pin.Data,
                 q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(frame origins (F, 3) world, gaps (p,) m, frame-major) at configuration q."""
        pin.forwardKinematics(model, data, q)
        for f in self.frame_ids:
            pin.updateFramePlacement(model, data, f)
        return self.geometry_now(data)

    def geometry_now(self, data: pin.Data) -> tuple[np.ndarray, np.ndarray]:
        """As ``geometry`` from the frame placements already in ``data``."""
        pos = np.array([data.oMf[f].translation for f in self.frame_ids])
        gaps = (pos @ self.normals.T - self.offsets).reshape(-1)
        return pos, gaps

    def fill_geometry(self, model: pin.Model, data: pin.Data, configurations: np.ndarray,
                      records: np.ndarray) -> None:
        """Position and gap of the records (k, p·PAIR_FIELDS) left NaN by the kernel.

        ``configurations`` (k, nq) are the Pinocchio configurations of the samples;
        the frame origins of all of them at once (``frame_origins``).  ``model``:
        the scene's robot model or a copy of it (same chains).
        """
        p = len(self.pairs)
        rec = records.reshape(records.shape[0], p, PAIR_FIELDS)
        todo = np.flatnonzero(np.isnan(rec[:, 0, 7]))
        if not todo.size:
            return
        if todo.size == rec.shape[0]:  # every sample free: slices, no gather
            todo = slice(None)
        pos = frame_origins(model, data, self.frame_ids, configurations[todo], self.chains)
        gaps = (pos @ self.normals.T - self.offsets).reshape(pos.shape[0], -1)  # frame-major
        base = self.to_base_point(pos)
        surfaces = len(self.surfaces)
        if surfaces > 1:
            base = np.repeat(base, surfaces, axis=1)  # pair f·S + s takes frame f
        rec[todo, :, 1:4] = base
        rec[todo, :, 7] = gaps

    def to_base_point(self, p_world: np.ndarray) -> np.ndarray:
        """(…, 3) world points → base frame."""
        flat = (p_world - self.base_translation).reshape(-1, 3)  # one (m, 3) @ (3, 3)
        return (flat @ self.base_rotation).reshape(p_world.shape)

    def to_base_vector(self, v_world: np.ndarray) -> np.ndarray:
        """(…, 3) world vectors → base axes."""
        return (v_world.reshape(-1, 3) @ self.base_rotation).reshape(v_world.shape)


_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


def _joint_motion(joint) -> tuple[str, np.ndarray] | None:
    """('R' revolute | 'U' unbounded revolute (cos, sin) | 'P' prismatic, unit axis) of a
    1-DoF Pinocchio joint, or None for another kind."""
    name = joint.shortname()
    for prefix, kind in (("JointModelRUB", "U"), ("JointModelR", "R"), ("JointModelP", "P")):
        if name.startswith(prefix):
            rest = name[len(prefix):]
            if rest in _AXES:
                return kind, np.array(_AXES[rest])
    if name in ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned",
                "JointModelRevoluteUnboundedUnaligned"):
        kind = {"JointModelRevoluteUnaligned": "R", "JointModelPrismaticUnaligned": "P",
                "JointModelRevoluteUnboundedUnaligned": "U"}[name]
        return kind, np.array(joint.extract().axis, dtype=float).reshape(3)
    return None


#: ``frame_origins`` batches from this many samples on (below, one forward kinematics each)
BATCH_FROM = 16


def frame_chain(model: pin.Model, frame_id: int) -> tuple | None:
    """The frame's chain for ``frame_origins``, or None if a joint on it is not batched.

    (origin in the parent joint's frame (3, 1), links from the frame back to the
    root, idx_q of the revolute links in that order); a link = (kind, plane (i1, i2)
    of an elementary rotation or None, axis, idx_q, its row among the revolute links,
    placement rotation (3, 3), placement translation (3, 1)).
    """
    frame = model.frames[frame_id]
    links, revolute = [], []
    j = frame.parentJoint
    while j > 0:
        joint = model.joints[j]
        motion = _joint_motion(joint)
        if motion is None:
            return None
        kind, axis = motion
        plane = None
        if kind != "P" and np.count_nonzero(axis) == 1 and axis.max() == 1.0:
            # R_axis(θ) mixes the two other coordinates only
            plane = {0: (1, 2), 1: (2, 0), 2: (0, 1)}[int(np.argmax(axis))]
        place = model.jointPlacements[j]
        links.append((kind, plane, axis.reshape(3, 1), joint.idx_q, len(revolute),
                      place.rotation.copy(), place.translation.reshape(3, 1).copy()))
        if kind == "R":
            revolute.append(joint.idx_q)
        j = model.parents[j]
    return frame.placement.translation.reshape(3, 1).copy(), links, revolute


def frame_origins(model: pin.Model, data: pin.Data, frame_ids: list,
                  configurations: np.ndarray, chains: list | None = None) -> np.ndarray:
    """(k, F, 3) world positions of the frames' origins at k configurations (k, nq).

    Batched along the chain, from the frame back to the root: the origin as a
    (3, k) array of points in the frame's parent joint, then per joint its
    motion (a rotation about its axis, a shift along it) and its fixed
    placement in the parent joint, for all samples at once — the product
    oMf = Π (placement · motion(q)) · frame placement that Pinocchio's
    forward kinematics forms, applied to one point.  Chains with joints other
    than revolute (also unbounded), prismatic and their unaligned forms take
    one forward kinematics per sample, and so do fewer than ``BATCH_FROM``
    samples (cheaper than the batch's fixed cost).  ``chains``: the frames'
    ``frame_chain`` when already known.
    """
    k = configurations.shape[0]
    out = np.empty((k, len(frame_ids), 3))
    if chains is None:
        chains = [frame_chain(model, fid) for fid in frame_ids]
    for col, (fid, chain) in enumerate(zip(frame_ids, chains)):
        if chain is None or k < BATCH_FROM:
            for row in range(k):
                pin.forwardKinematics(model, data, configurations[row])
                pin.updateFramePlacement(model, data, fid)
                out[row, col] = data.oMf[fid].translation
            continue
        origin, links, revolute = chain
        # cos and sin of every revolute angle on the chain, one call each
        angles = configurations[:, revolute].T
        cosines, sines = np.cos(angles), np.sin(angles)
        # the origin in the parent joint's frame, per sample (rows x, y, z)
        point = np.repeat(origin, k, axis=1)
        for kind, plane, axis, iq, trig, rotation, translation in links:
            if kind == "P":
                point += axis * configurations[:, iq]
            else:
                if kind == "R":
                    cos, sin = cosines[trig], sines[trig]
                else:
                    cos, sin = configurations[:, iq], configurations[:, iq + 1]
                if plane is not None:
                    i1, i2 = plane
                    a, b = point[i1], point[i2]
                    first = cos * a - sin * b
                    point[i2] = sin * a + cos * b
                    point[i1] = first
                else:  # Rodrigues: p cosθ + (a × p) sinθ + a (a·p)(1 − cosθ)
                    along = axis[:, 0] @ point
                    point = (point * cos + np.cross(axis[:, 0], point, axis=0) * sin
                             + axis * (along * (1.0 - cos)))
            point = rotation @ point
            point += translation
        out[:, col] = point.T
    return out


def _basis(normal: np.ndarray) -> np.ndarray:
    """Right-handed orthonormal [t1 t2 n] (columns) with the given unit normal."""
    nx, ny, nz = (float(c) for c in normal)
    # t1 = helper × n with helper = x (or y when n is near x), normalised; t2 = n × t1
    t1 = (0.0, -nz, ny) if abs(nx) < 0.9 else (nz, 0.0, -nx)
    norm = math.hypot(*t1)
    t1 = (t1[0] / norm, t1[1] / norm, t1[2] / norm)
    t2 = (ny * t1[2] - nz * t1[1], nz * t1[0] - nx * t1[2], nx * t1[1] - ny * t1[0])
    return np.array([t1, t2, (nx, ny, nz)]).T


def reach_lengths(model: pin.Model, frame_ids: list, lower: np.ndarray,
                  upper: np.ndarray) -> np.ndarray:
    """(frames, nv) bounds Lᵢ with |ṗ_frame| ≤ Σᵢ Lᵢ |vᵢ| at every configuration.

    Revolute joint i: the longest lever from its axis to the frame origin,
    bounded by the sum of the translations along the chain below it plus the
    travel of the prismatic joints on the way; prismatic: 1.  Joints not above
    the frame: 0.  Infinite when a prismatic joint below is unbounded.
    """
    out = np.zeros((len(frame_ids), model.nv))
    for row, fid in enumerate(frame_ids):
        frame = model.frames[fid]
        length = math.hypot(*frame.placement.translation.tolist())
        j = frame.parentJoint
        while j > 0:
            joint = model.joints[j]
            idx = joint.idx_v
            prismatic = joint.shortname().startswith(("JointModelP", "JointModelPrismatic"))
            out[row, idx] = 1.0 if prismatic else length
            travel = 0.0
            if prismatic:
                travel = max(abs(lower[idx]), abs(upper[idx]))
            length += math.hypot(*model.jointPlacements[j].translation.tolist()) + travel
            j = model.parents[j]
    return out
