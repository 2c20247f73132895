"""Scenes of the contact tests: URDFs written here, no ROS.

``point_mass()`` is one 2 kg body on three prismatic joints x, y, z (base
axes) with a fixed ``tip`` frame at its centre: a point that the tests rest
on tilted planes (the block on an incline).  ``arm(name)`` is a bundled arm
(config/) without joint friction unless given; its tip frame touches.
"""

from __future__ import annotations

import numpy as np

from sim_helpers import dynamics as bundled_dynamics
from armdyn_ros.core import Dynamics, FrictionModel, RobotModel

MASS = 2.0

POINT_MASS_URDF = f"""<?xml version="1.0"?>
<robot name="point_mass">
  <link name="base"/>
  <link name="lx"/>
  <link name="ly"/>
  <link name="body">
    <inertial><origin xyz="0 0 0"/><mass value="{MASS}"/>
      <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="tip"/>
  <joint name="x" type="prismatic"><parent link="base"/><child link="lx"/>
    <axis xyz="1 0 0"/><limit lower="-100" upper="100" effort="1000" velocity="100"/></joint>
  <joint name="y" type="prismatic"><parent link="lx"/><child link="ly"/>
    <axis xyz="0 1 0"/><limit lower="-100" upper="100" effort="1000" velocity="100"/></joint>
  <joint name="z" type="prismatic"><parent link="ly"/><child link="body"/>
    <axis xyz="0 0 1"/><limit lower="-100" upper="100" effort="1000" velocity="100"/></joint>
  <joint name="tip_joint" type="fixed"><parent link="body"/><child link="tip"/>
    <origin xyz="0 0 0"/></joint>
</robot>
"""


def point_mass(gravity=(0.0, 0.0, -9.81)) -> Dynamics:
    robot = RobotModel(POINT_MASS_URDF, base_frame="base", tip_frame="tip")
    return Dynamics(robot, gravity=gravity, friction=FrictionModel.zeros(3))


def incline_normal(theta: float) -> np.ndarray:
    """Unit normal of a plane tilted by θ about the x axis (downhill towards +y)."""
    return np.array([0.0, np.sin(theta), np.cos(theta)])


def downhill(theta: float) -> np.ndarray:
    """Unit vector down the slope of ``incline_normal(θ)``."""
    return np.array([0.0, np.cos(theta), -np.sin(theta)])


def arm(name: str = "ur5e", friction: FrictionModel | None = None) -> Dynamics:
    return bundled_dynamics(name, friction)
