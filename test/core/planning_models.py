"""One-joint robots with closed-form dynamics for the retiming and linearization tests.

* ``rotor_urdf``: a rotor about the vertical z axis, its centre of mass on the
  axis (gravity exerts no torque): τ = I θ̈ + b θ̇ (+ Coulomb).
* ``pendulum_urdf``: a point mass m (plus a small rotational inertia ``inertia``
  about its centre) at distance l on the x axis of a link turning about y, gravity
  along −z: the mass is at (l cos θ, 0, −l sin θ), so U = −m g l sin θ and
  τ = I θ̈ − m g l cos θ + b θ̇ with I = m l² + inertia.
"""

from __future__ import annotations


def rotor_urdf(inertia: float = 0.5, effort: float = 2.0, velocity: float = 100.0,
               damping: float = 0.0, friction: float = 0.0) -> str:
    return f"""<robot name="rotor">
  <link name="base"/>
  <link name="disc">
    <inertial><origin xyz="0 0 0"/><mass value="1.0"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="{inertia}"/></inertial>
  </link>
  <joint name="spin" type="revolute">
    <parent link="base"/><child link="disc"/><axis xyz="0 0 1"/>
    <limit lower="-10" upper="10" effort="{effort}" velocity="{velocity}"/>
    <dynamics damping="{damping}" friction="{friction}"/>
  </joint>
</robot>"""


def pendulum_urdf(mass: float = 1.0, length: float = 0.5, inertia: float = 0.01,
                  effort: float = 8.0, velocity: float = 100.0, damping: float = 0.0) -> str:
    return f"""<robot name="pendulum">
  <link name="base"/>
  <link name="bob">
    <inertial><origin xyz="{length} 0 0"/><mass value="{mass}"/>
      <inertia ixx="{inertia}" ixy="0" ixz="0" iyy="{inertia}" iyz="0" izz="{inertia}"/></inertial>
  </link>
  <joint name="swing" type="revolute">
    <parent link="base"/><child link="bob"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="{effort}" velocity="{velocity}"/>
    <dynamics damping="{damping}" friction="0"/>
  </joint>
</robot>"""
