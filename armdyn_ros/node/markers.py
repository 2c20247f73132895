"""RViz markers for the manipulability ellipsoids at the tip (visualization_msgs/MarkerArray).

Four markers per frame of ``manipulability.frames`` (ids 4k .. 4k + 3 for the
k-th frame: below, k = 0), all in ``base_frame`` with the input message's
stamp, centred at that frame's origin:

* ns ``velocity``      (id 0): SPHERE, the velocity ellipsoid Jv Jvᵀ;
* ns ``acceleration``  (id 1): SPHERE, the acceleration ellipsoid Jv M⁻¹ W Wᵀ M⁻ᵀ Jvᵀ;
* ns ``inertia``       (id 2): SPHERE, the translational inertia Mx;
* ns ``hardest_direction`` (id 3): ARROW of ``ARROW_LENGTH`` m from the tip
  along the acceleration ellipsoid's axes[0] (least acceleration per unit
  effort).

Scaling: the three ellipsoids have different units (m, m/s² per N·m, kg),
so each is normalised on its own so that its largest semi-axis (square root
of its largest eigenvalue) is ``SEMI_AXIS_LENGTH`` = 0.15 m; only the
proportions of each ellipsoid are meaningful.  A semi-axis is drawn at least
``MIN_SEMI_AXIS`` long so that a flat (singular) ellipsoid stays visible.
The same statement is in each marker's ``text``.  A SPHERE's scale is its
diameter, hence 2 × the semi-axes; its orientation is the quaternion of the
eigenvector matrix made a proper rotation (det +1).
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Point
from visualization_msgs.msg import Marker, MarkerArray

from ..core import Manipulability

SEMI_AXIS_LENGTH = 0.15   # m, largest semi-axis of each drawn ellipsoid
MIN_SEMI_AXIS = 0.002     # m, smallest semi-axis drawn
ARROW_LENGTH = 0.25       # m

_ELLIPSOIDS = (
    ("velocity", (0.2, 0.4, 1.0, 0.35), "velocity ellipsoid Jv Jv^T"),
    ("acceleration", (1.0, 0.5, 0.1, 0.35), "acceleration ellipsoid Jv M^-1 M^-T Jv^T"),
    ("inertia", (0.2, 0.8, 0.3, 0.35), "translational inertia ellipsoid Mx"),
)


def rotation_to_quaternion(rot: np.ndarray) -> tuple[float, float, float, float]:
    """(x, y, z, w) unit quaternion of a proper rotation matrix (Shepperd's method)."""
    m = rot
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0.0:
        s = 2.0 * np.sqrt(trace + 1.0)
        q = (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s
    norm = float(np.sqrt(sum(c * c for c in q)))
    return tuple(float(c) / norm for c in q)


def proper_rotation(axes: np.ndarray) -> np.ndarray:
    """The eigenvector matrix (unit columns) with the last column flipped if det < 0."""
    rot = np.array(axes, dtype=float)
    if np.linalg.det(rot) < 0.0:
        rot[:, 2] = -rot[:, 2]
    return rot


def drawn_semi_axes(eigenvalues: np.ndarray) -> np.ndarray:
    """Semi-axes (m) drawn for an ellipsoid: √λ scaled so the largest is SEMI_AXIS_LENGTH."""
    roots = np.sqrt(np.maximum(np.asarray(eigenvalues, dtype=float), 0.0))
    largest = float(roots.max())
    if not np.isfinite(largest) or largest <= 0.0:
        return np.full(3, MIN_SEMI_AXIS)
    return np.maximum(roots * (SEMI_AXIS_LENGTH / largest), MIN_SEMI_AXIS)


class MarkerBuilder:
    """Prepares the MarkerArray once and refreshes it from each manipulability result."""

    def __init__(self, base_frame: str, first_id: int = 0):
        self.msg = MarkerArray()
        markers = []
        for i, (ns, rgba, what) in enumerate(_ELLIPSOIDS):
            marker = self._marker(base_frame, ns, first_id + i, Marker.SPHERE, rgba)
            marker.text = (f"{what}; each ellipsoid normalised: largest semi-axis "
                           f"{SEMI_AXIS_LENGTH} m")
            markers.append(marker)
        arrow = self._marker(base_frame, "hardest_direction", first_id + 3, Marker.ARROW,
                             (0.9, 0.1, 0.1, 1.0))
        arrow.text = f"hardest direction to accelerate (acceleration axes[0]), {ARROW_LENGTH} m"
        arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.01, 0.02, 0.03
        arrow.points = [Point(), Point()]
        markers.append(arrow)
        self.msg.markers = markers

    @staticmethod
    def _marker(frame: str, ns: str, marker_id: int, kind: int, rgba) -> Marker:
        marker = Marker()
        marker.header.frame_id = frame
        marker.ns = ns
        marker.id = marker_id
        marker.type = kind
        marker.action = Marker.ADD
        marker.pose.orientation.w = 1.0
        marker.color.r, marker.color.g, marker.color.b, marker.color.a = rgba
        return marker

    def update(self, result: Manipulability, stamp) -> MarkerArray:
        tip = result.tip_position.tolist()
        ellipsoids = (result.velocity, result.acceleration, result.inertia)
        for marker, ell in zip(self.msg.markers, ellipsoids):
            marker.header.stamp = stamp
            pos = marker.pose.position
            pos.x, pos.y, pos.z = tip
            ori = marker.pose.orientation
            ori.x, ori.y, ori.z, ori.w = rotation_to_quaternion(proper_rotation(ell.axes))
            sx, sy, sz = (2.0 * drawn_semi_axes(ell.eigenvalues)).tolist()
            marker.scale.x, marker.scale.y, marker.scale.z = sx, sy, sz
        arrow = self.msg.markers[3]
        arrow.header.stamp = stamp
        start, end = arrow.points
        start.x, start.y, start.z = tip
        end.x, end.y, end.z = (result.tip_position + ARROW_LENGTH * result.hardest_direction).tolist()
        return self.msg
