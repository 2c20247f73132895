"""The node's view of a whole robot: its arms, the manipulability frames, mimic joints.

* ``arms_log``: the start-up log's sentence on the arms found (``RobotModel.arms``,
  ``core.dynamics.urdf_checks.find_arms``), each with its end frame, and the mimic
  joints; ``armdyn check`` prints the same arms.
* ``ManipulabilityFrames``: the frames of ``~/manipulability`` (parameter
  ``manipulability.frames``; [] = every arm's end, or ``tip_frame`` when the
  robot has no arm), with one prepared message and one ``MarkerBuilder`` per
  frame (marker ids 4k .. 4k + 3) and the ``MarkerArray`` holding them all.
* ``MIMIC_TOLERANCE``: how far (rad or m) a mimic joint's position in
  joint_states may be from multiplier·q + offset of its joint before the
  message counts in ``mimic_disagreements`` (/diagnostics); its value is
  ignored either way.
"""

from __future__ import annotations

from visualization_msgs.msg import MarkerArray

MIMIC_TOLERANCE = 1e-3


def arms_log(robot) -> str:
    """'; 2 arms: left_shoulder_pan_joint .. left_wrist_3_joint ending at left_tool0, ...'"""
    arms = robot.arms
    text = f"; {len(arms)} arm{'' if len(arms) == 1 else 's'}"
    if arms:
        text += ": " + ", ".join(f"{a.joints[0]} .. {a.joints[-1]} ending at {a.end}"
                                 for a in arms)
    if robot.mimic:
        text += "; mimic joints (no state, their effort in their joint's): " + ", ".join(
            f"{m.name} = {m.multiplier:g}·{m.joint} + {m.offset:g}" for m in robot.mimic)
    return text


class ManipulabilityFrames:
    """The frames of ~/manipulability for one model, each with its message and markers."""

    def __init__(self, robot, message_type, marker_builder):
        self.robot = robot
        self._message_type = message_type
        self._marker_builder = marker_builder
        self._frames = None
        self.use(())

    def default(self) -> tuple:
        """Every arm's end, or ``tip_frame`` without an arm."""
        return tuple(a.end for a in self.robot.arms) or (self.robot.tip_frame,)

    def use(self, frames) -> None:
        """Take ``manipulability.frames`` (() = the default); rebuilt only when it changes."""
        frames = tuple(frames) or self.default()
        if frames == self._frames:
            return
        robot = self.robot
        self._frames = frames
        self.names = list(frames)
        self.ids = [robot.frame_id(f, "manipulability.frames") for f in frames]
        self.messages = [self._message_type() for _ in frames]
        self.markers = [self._marker_builder(robot.base_frame, 4 * k) for k in range(len(frames))]
        self.marker_array = MarkerArray(markers=[m for b in self.markers for m in b.msg.markers])
