"""Request half of the wire: JointTrajectory and flat arrays <-> (k, n) model-order arrays.

Checks a service request's trajectory (joint names, sizes, NaN/Inf, point
count; ``trajectory_arrays`` of a JointTrajectory, ``flat_arrays`` of an
InverseDynamicsArrays request's row-major fields) before any work and
spreads model-order results back onto the request's joint columns.  Errors are ``ValueError`` naming the field and the
point index (e.g. ``trajectory.points[12].velocities: expected 6 values,
got 5``).
"""

from __future__ import annotations

import array
from operator import attrgetter

import numpy as np
from trajectory_msgs.msg import JointTrajectory

from ..core import RobotModel
from .messages import float_array


# ------------------------------------------------------------- trajectories


def _without_field(exc: ValueError) -> str:
    """The text of a ``RobotModel.index_of`` error without its leading ``name:``."""
    text = str(exc)
    return text[len("name: "):] if text.startswith("name: ") else text


class TrajectoryArrays:
    """A validated JointTrajectory as (k, n) model-order arrays (velocities/accelerations None = zero)."""

    def __init__(self, index: np.ndarray, positions: np.ndarray,
                 velocities: np.ndarray | None, accelerations: np.ndarray | None,
                 ignored: list[str]):
        self.index = index              # index into trajectory.joint_names of each model joint
        self.positions = positions
        self.velocities = velocities
        self.accelerations = accelerations
        self.ignored = ignored          # trajectory joints the model does not have


def _stack(points, field: str, width: int, optional: bool) -> np.ndarray | None:
    """Stack one float64[] field of every point into (k, width); ``ValueError`` naming point and field.

    One attribute read per point, and the ``array.array`` fields joined through
    the buffer protocol (no per-point ``tobytes`` copy).
    """
    arrays = list(map(attrgetter(field), points))
    lengths = np.fromiter(map(len, arrays), dtype=np.intp, count=len(arrays))
    return stacked_field(
        lengths, lambda: np.frombuffer(b"".join(arrays), dtype=np.float64).reshape(len(points), width),
        field, width, optional)


def stacked_field(lengths: np.ndarray, stack, field: str, width: int,
                  optional: bool) -> np.ndarray | None:
    """``stack()`` (k, width) once the points' ``lengths`` of ``field`` are checked, NaN checked.

    None for an optional field empty at every point; ``ValueError`` naming the
    first point of a wrong length or with NaN/Inf (messages of ``_stack``).
    """
    if optional and not lengths.any():
        return None
    allowed_empty = optional
    bad = np.flatnonzero((lengths != width) & ~((lengths == 0) & allowed_empty))
    if bad.size:
        i = int(bad[0])
        extra = " (or none for all points)" if optional else ""
        raise ValueError(
            f"trajectory.points[{i}].{field}: expected {width} values{extra}, got {int(lengths[i])}")
    if optional and (lengths == 0).any():
        i = int(np.flatnonzero(lengths == 0)[0])
        raise ValueError(
            f"trajectory.points[{i}].{field}: empty while other points have {width} values "
            "(give all points or none)")
    data = stack()
    finite = np.isfinite(data).all(axis=1)
    if not finite.all():
        raise ValueError(f"trajectory.points[{int(np.argmin(finite))}].{field}: contains NaN or Inf")
    return data


def trajectory_arrays(traj: JointTrajectory, robot: RobotModel, max_points: int) -> TrajectoryArrays:
    """Check a JointTrajectory (names, sizes, NaN, point count) before any work; arrays out.

    The joint names may be the model joints in any order or a superset (extra
    joints are ignored); a subset is an error naming the missing joints.
    """
    points = traj.points
    return checked_trajectory(list(traj.joint_names), len(points),
                              lambda field, width, optional: _stack(points, field, width, optional),
                              robot, max_points)


def checked_trajectory(names: list[str], count: int, stack, robot: RobotModel,
                       max_points: int, names_field: str = "trajectory.joint_names",
                       points_field: str = "trajectory.points") -> TrajectoryArrays:
    """``trajectory_arrays`` of a trajectory given as its joint names, point count and
    ``stack(field, width, optional)`` (``_stack``'s contract), which is called only once
    the names and the count are accepted; errors name ``names_field`` and ``points_field``."""
    try:
        index = robot.index_of(names)
    except ValueError as exc:
        raise ValueError(f"{names_field}: {_without_field(exc)}") from None
    if count == 0:
        raise ValueError(f"{points_field}: no points")
    if count > max_points:
        raise ValueError(
            f"{points_field}: {count} points, more than limits.max_trajectory_points "
            f"= {max_points}")
    width = len(names)
    positions = stack("positions", width, False)[:, index]
    velocities = stack("velocities", width, True)
    accelerations = stack("accelerations", width, True)
    known = set(robot.joint_names)
    return TrajectoryArrays(
        index, positions,
        None if velocities is None else velocities[:, index],
        None if accelerations is None else accelerations[:, index],
        [name for name in names if name not in known])


def flat_arrays(request, robot: RobotModel, max_points: int) -> TrajectoryArrays:
    """Check an InverseDynamicsArrays request (``joint_names``, row-major float64[]
    ``positions``, ``velocities``, ``accelerations``) as ``trajectory_arrays`` does; arrays out.

    k = len(positions) / len(joint_names) points; velocities and accelerations
    hold k*n values or none.  Errors name the field (and the point of a NaN).
    """
    names = list(request.joint_names)
    width = len(names)
    size = len(request.positions)
    if width and size % width:
        raise ValueError(f"positions: {size} values, not a multiple of len(joint_names) = {width}")
    count = size // width if width else 0

    def stack(field: str, width: int, optional: bool) -> np.ndarray | None:
        values = getattr(request, field)
        if optional and not len(values):
            return None
        if len(values) != count * width:
            raise ValueError(f"{field}: expected {count * width} values ({count} points x "
                             f"{width} joints{', or none' if optional else ''}), got {len(values)}")
        data = np.asarray(values, dtype=np.float64).reshape(count, width)
        finite = np.isfinite(data).all(axis=1)
        if not finite.all():
            raise ValueError(f"{field}: contains NaN or Inf at point {int(np.argmin(finite))}")
        return data

    return checked_trajectory(names, count, stack, robot, max_points, "joint_names", "positions")


def torque_trajectory(request: JointTrajectory, index: np.ndarray, torques: np.ndarray) -> JointTrajectory:
    """The response trajectory: the request's joint_names and time_from_start, ``effort`` filled.

    ``torques`` is (k, n) in model order; joints of the request that the model
    does not have get effort 0.  Positions, velocities and accelerations are
    echoed as given.  The request's own point objects are reused (their
    ``effort`` overwritten): building 10,000 new points would cost more than
    the dynamics.
    """
    out = JointTrajectory()
    out.header = request.header
    out.joint_names = list(request.joint_names)
    width = len(out.joint_names)
    flat = float_array(request_columns(torques, index, width))
    for i, point in enumerate(request.points):
        point.effort = flat[i * width:(i + 1) * width]
    out.points = request.points
    return out


def per_request_joint(values: np.ndarray, index: np.ndarray, width: int) -> array.array:
    """A model-order vector (n,) spread onto a request's joint_names (width), 0 for unknown joints."""
    return float_array(request_columns(values, index, width))


def request_columns(values: np.ndarray, index: np.ndarray, width: int) -> np.ndarray:
    """Model-order values (..., n) spread onto a request's joint columns (..., width), 0 elsewhere."""
    full = np.zeros(values.shape[:-1] + (width,))
    full[..., index] = values
    return full
