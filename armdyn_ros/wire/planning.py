"""Wire half of ``~/retime`` and ``~/linearize``: requests to arrays, results to messages.

Errors are ``ValueError`` naming the request field (``path.points[3].positions``,
``state.effort``, ``acceleration_limits``).
"""

from __future__ import annotations

import numpy as np
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from ..core import RobotModel
from .messages import joint_state_arrays
from .trajectory import TrajectoryArrays, trajectory_arrays


def path_arrays(path: JointTrajectory, robot: RobotModel, max_points: int) -> TrajectoryArrays:
    """The waypoints of a ``~/retime`` path (model order); errors name ``path.…``."""
    try:
        return trajectory_arrays(path, robot, max_points)
    except ValueError as exc:
        text = str(exc)
        if text.startswith("trajectory."):
            text = "path." + text[len("trajectory."):]
        raise ValueError(text) from None


def request_joint_values(values, index: np.ndarray, width: int, what: str) -> np.ndarray | None:
    """Per-request-joint values (width,) in model order through ``index``; None when empty."""
    if len(values) == 0:
        return None
    if len(values) != width:
        raise ValueError(f"{what}: expected {width} values (one per path.joint_names joint) "
                         f"or none, got {len(values)}")
    arr = np.asarray(values, dtype=float)
    if np.isnan(arr).any():
        raise ValueError(f"{what}: contains NaN")
    return arr[index]


def state_with_effort(msg: JointState, robot: RobotModel,
                      what: str = "state") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q, q̇, τ) of a JointState in model order; empty velocity or effort = zero."""
    q, v = joint_state_arrays(msg, robot, what)
    count = len(msg.name)
    if len(msg.effort) not in (0, count):
        raise ValueError(f"{what}.effort: expected {count} values (or none), got {len(msg.effort)}")
    if len(msg.effort) == 0:
        return q, v, np.zeros(robot.n)
    tau = np.asarray(msg.effort, dtype=float)[robot.index_of(msg.name)]
    if not np.isfinite(tau).all():
        raise ValueError(f"{what}.effort: contains NaN or Inf")
    return q, v, tau
