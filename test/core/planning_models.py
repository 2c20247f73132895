"""One-joint robots with closed-form dynamics, and finite differences, for the retiming and
linearization tests.

* ``rotor_urdf``: a rotor about the vertical z axis, its centre of mass on the
  axis (gravity exerts no torque): τ = I θ̈ + b θ̇ (+ Coulomb).
* ``pendulum_urdf``: a point mass m (plus a small rotational inertia ``inertia``
  about its centre) at distance l on the x axis of a link turning about y, gravity
  along −z: the mass is at (l cos θ, 0, −l sin θ), so U = −m g l sin θ and
  τ = I θ̈ − m g l cos θ + b θ̇ with I = m l² + inertia.
"""

from __future__ import annotations

import numpy as np


def one_joint_urdf(name: str, joint: str, axis: str, com: str, mass: float, inertia: tuple,
                   effort: float, velocity: float, damping: float, friction: float) -> str:
    """A revolute joint from ``base`` to one link with the given inertial (diagonal inertia)."""
    ixx, iyy, izz = inertia
    return f"""<robot name="{name}">
  <link name="base"/>
  <link name="body">
    <inertial><origin xyz="{com}"/><mass value="{mass}"/>
      <inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/></inertial>
  </link>
  <joint name="{joint}" type="revolute">
    <parent link="base"/><child link="body"/><axis xyz="{axis}"/>
    <limit lower="-10" upper="10" effort="{effort}" velocity="{velocity}"/>
    <dynamics damping="{damping}" friction="{friction}"/>
  </joint>
</robot>"""


def rotor_urdf(inertia: float = 0.5, effort: float = 2.0, velocity: float = 100.0,
               damping: float = 0.0, friction: float = 0.0) -> str:
    return one_joint_urdf("rotor", "spin", "0 0 1", "0 0 0", 1.0, (0.1, 0.1, inertia),
                          effort, velocity, damping, friction)


def pendulum_urdf(mass: float = 1.0, length: float = 0.5, inertia: float = 0.01,
                  effort: float = 8.0, velocity: float = 100.0, damping: float = 0.0) -> str:
    return one_joint_urdf("pendulum", "swing", "0 1 0", f"{length} 0 0", mass,
                          (inertia, inertia, inertia), effort, velocity, damping, 0.0)


def central(f, x0: np.ndarray, h: float) -> np.ndarray:
    """Jacobian of f at x0 by fourth-order central differences, one column per coordinate."""
    cols = []
    for i in range(x0.size):
        e = np.zeros_like(x0)
        e[i] = h
        cols.append((f(x0 - 2 * e) - 8 * f(x0 - e) + 8 * f(x0 + e) - f(x0 + 2 * e)) / (12 * h))
    return np.column_stack(cols)


def assert_close(got, expected, rel: float = 1e-6) -> None:
    """Agreement to ``rel`` of the matrix's largest entry (entries near zero included)."""
    scale = max(np.abs(expected).max(), 1e-12)
    assert np.abs(got - expected).max() <= rel * scale, np.abs(got - expected).max() / scale
