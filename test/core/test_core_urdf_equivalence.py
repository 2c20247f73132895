"""Continuous joints and massive links behind fixed joints vs. the merged equivalent.

URDF A has two continuous joints and three massive links hung on fixed joints
(one on the root, one between two moving joints, one at the tip).  URDF B is
the same robot written by hand with revolute joints (wide limits) and the
fixed links merged into their parents: masses summed, COMs averaged, and
inertias moved to the common COM with the parallel-axis theorem and rotated
into the parent axes.  Both must give the same dynamics everywhere,
including angles of the continuous joints beyond ±π.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from armdyn_ros.core import Dynamics, ExternalWrench, RobotModel


def num(value) -> str:
    return repr(float(value))  # 17 significant digits: exact round trip


def fmt(values) -> str:
    return " ".join(num(v) for v in values)


class Body:
    """An inertial: mass (kg), COM (m) and inertia tensor about the COM, in some link's axes."""

    def __init__(self, mass, com, inertia6, rpy=(0.0, 0.0, 0.0)):
        ixx, ixy, ixz, iyy, iyz, izz = inertia6
        rot = pin.rpy.rpyToMatrix(*rpy)
        self.mass, self.rpy, self.inertia6 = mass, rpy, inertia6
        self.com = np.array(com, dtype=float)
        self.tensor = rot @ np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]) @ rot.T

    def moved(self, placement: pin.SE3) -> "Body":
        """The same body seen from the parent link, ``placement`` = child frame in parent."""
        rot = placement.rotation
        out = Body(self.mass, placement.act(self.com), (0,) * 6)
        out.tensor = rot @ self.tensor @ rot.T
        return out

    def xml(self) -> str:
        """As written in a URDF: the six given values and rpy, or the tensor itself (rpy 0)."""
        t = self.tensor
        six = self.inertia6 if any(self.inertia6) else (t[0, 0], t[0, 1], t[0, 2], t[1, 1], t[1, 2], t[2, 2])
        rpy = self.rpy if any(self.inertia6) else (0.0, 0.0, 0.0)
        attrs = " ".join(f'{k}="{num(v)}"' for k, v in zip(("ixx", "ixy", "ixz", "iyy", "iyz", "izz"), six))
        return (f'<inertial><origin xyz="{fmt(self.com)}" rpy="{fmt(rpy)}"/>'
                f'<mass value="{num(self.mass)}"/><inertia {attrs}/></inertial>')


def merge(*bodies: Body) -> Body:
    """Parallel-axis theorem: one body with the total mass at the common COM."""
    mass = sum(b.mass for b in bodies)
    com = sum(b.mass * b.com for b in bodies) / mass
    tensor = np.zeros((3, 3))
    for b in bodies:
        d = b.com - com
        tensor += b.tensor + b.mass * (d @ d * np.eye(3) - np.outer(d, d))
    out = Body(mass, com, (0,) * 6)
    out.tensor = tensor
    return out


def origin(xyz, rpy) -> pin.SE3:
    return pin.SE3(pin.rpy.rpyToMatrix(*rpy), np.array(xyz, dtype=float))


def origin_xml(placement: pin.SE3) -> str:
    return (f'<origin xyz="{fmt(placement.translation)}" '
            f'rpy="{fmt(pin.rpy.matrixToRpy(placement.rotation))}"/>')


def joint(name, jtype, parent, child, placement, axis, limit=True) -> str:
    lim = '<limit lower="-20" upper="20" effort="100" velocity="10"/>' if limit else \
        '<limit effort="100" velocity="10"/>'
    body = "" if jtype == "fixed" else f'<axis xyz="{fmt(axis)}"/>{lim}'
    return (f'<joint name="{name}" type="{jtype}"><parent link="{parent}"/>'
            f'<child link="{child}"/>{origin_xml(placement)}{body}</joint>')


BASE = Body(1.5, (0.01, 0.0, 0.02), (0.01, 0, 0, 0.012, 0, 0.008))
PEDESTAL = Body(3.0, (0.05, -0.02, 0.1), (0.02, 0.001, 0, 0.02, 0, 0.01), rpy=(0.0, 0.0, 0.4))
LINK1 = Body(2.0, (0.05, 0.0, 0.15), (0.02, 0.001, 0.0, 0.025, 0.002, 0.01), rpy=(0.1, 0.2, 0.3))
LINK1B = Body(1.0, (0.02, 0.01, 0.05), (0.004, 0.0, 0.0, 0.003, 0.0, 0.002), rpy=(0.0, 0.4, 0.0))
LINK2 = Body(1.5, (0.2, 0.0, 0.0), (0.001, 0, 0, 0.02, 0, 0.02))
TOOL = Body(0.5, (0.01, 0.0, 0.03), (0.001, 0, 0, 0.001, 0, 0.0008))
LINK3 = Body(0.3, (0.03, 0.0, 0.01), (0.0004, 0, 0, 0.0005, 0, 0.0006))

P_PED = origin((0.0, 0.0, 0.05), (0.0, 0.0, 0.3))       # base_link -> pedestal (fixed)
P_J1 = origin((0.0, 0.0, 0.1), (0.0, 0.0, 0.0))         # pedestal -> link1 (continuous, z)
P_1B = origin((0.0, 0.05, 0.3), (0.3, -0.2, 0.5))       # link1 -> link1b (fixed)
P_J2 = origin((0.1, 0.0, 0.05), (0.0, 0.3, 0.0))        # link1b -> link2 (revolute, y)
P_TOOL = origin((0.4, 0.0, 0.0), (0.0, 0.0, 0.2))       # link2 -> tool (fixed)
P_J3 = origin((0.05, 0.0, 0.0), (0.1, 0.0, 0.0))        # tool -> link3 (continuous, x)
P_TIP = origin((0.08, 0.0, 0.0), (0.0, 0.0, 0.0))       # link3 -> tip (fixed, massless)


def urdf_a() -> str:
    links = "".join(f'<link name="{n}">{b.xml()}</link>' for n, b in (
        ("base_link", BASE), ("pedestal", PEDESTAL), ("link1", LINK1), ("link1b", LINK1B),
        ("link2", LINK2), ("tool", TOOL), ("link3", LINK3)))
    joints = "".join([
        joint("pedestal_joint", "fixed", "base_link", "pedestal", P_PED, None),
        joint("joint1", "continuous", "pedestal", "link1", P_J1, (0, 0, 1), limit=False),
        joint("link1b_joint", "fixed", "link1", "link1b", P_1B, None),
        joint("joint2", "revolute", "link1b", "link2", P_J2, (0, 1, 0)),
        joint("tool_joint", "fixed", "link2", "tool", P_TOOL, None),
        joint("joint3", "continuous", "tool", "link3", P_J3, (1, 0, 0), limit=False),
        joint("tip_joint", "fixed", "link3", "tip", P_TIP, None)])
    return f'<robot name="a">{links}<link name="tip"/>{joints}</robot>'


def urdf_b() -> str:
    base = merge(BASE, PEDESTAL.moved(P_PED))
    link1 = merge(LINK1, LINK1B.moved(P_1B))
    link2 = merge(LINK2, TOOL.moved(P_TOOL))
    links = "".join(f'<link name="{n}">{b.xml()}</link>' for n, b in (
        ("base_link", base), ("link1", link1), ("link2", link2), ("link3", LINK3)))
    joints = "".join([
        joint("joint1", "revolute", "base_link", "link1", P_PED * P_J1, (0, 0, 1)),
        joint("joint2", "revolute", "link1", "link2", P_1B * P_J2, (0, 1, 0)),
        joint("joint3", "revolute", "link2", "link3", P_TOOL * P_J3, (1, 0, 0)),
        joint("tip_joint", "fixed", "link3", "tip", P_TIP, None)])
    return f'<robot name="b">{links}<link name="tip"/>{joints}</robot>'


@pytest.fixture(scope="module")
def pair():
    a = RobotModel(urdf_a(), tip_frame="tip")
    b = RobotModel(urdf_b(), tip_frame="tip")
    gravity = (0.5, -1.0, -9.81)
    return Dynamics(a, gravity=gravity), Dynamics(b, gravity=gravity)


def test_the_models_differ_as_intended(pair):
    a, b = pair
    assert list(a.robot.continuous) == [True, False, True] and not b.robot.continuous.any()
    assert a.robot.model.nq == 5 and b.robot.model.nq == 3
    assert a.robot.joint_names == b.robot.joint_names == ["joint1", "joint2", "joint3"]
    assert a.robot.total_mass == pytest.approx(b.robot.total_mass, rel=1e-14)
    assert a.robot.total_mass == pytest.approx(9.8, rel=1e-14)


def test_same_dynamics(pair, rng):
    a, b = pair
    wrench = [ExternalWrench("tip", (1.0, 2.0, -3.0, 0.1, 0.0, -0.2))]
    states = []
    for _ in range(30):
        q = rng.uniform(-7.0, 7.0, 3)   # continuous joints well beyond ±π
        q[1] = rng.uniform(-3, 3)
        states.append((q, rng.uniform(-3, 3, 3), rng.uniform(-10, 10, 3)))
    for q, qd, qdd in states:
        np.testing.assert_allclose(a.inverse_dynamics(q, qd, qdd, wrench),
                                   b.inverse_dynamics(q, qd, qdd, wrench), atol=1e-10)
        np.testing.assert_allclose(a.mass_matrix(q), b.mass_matrix(q), atol=1e-12)
        np.testing.assert_allclose(a.coriolis_matrix(q, qd), b.coriolis_matrix(q, qd), atol=1e-11)
        np.testing.assert_allclose(a.gravity_torques(q), b.gravity_torques(q), atol=1e-11)
        np.testing.assert_allclose(a.base_wrench(q, qd, qdd, wrench), b.base_wrench(q, qd, qdd, wrench),
                                   atol=1e-10)
        np.testing.assert_allclose(a.jacobian(q), b.jacobian(q), atol=1e-13)
        np.testing.assert_allclose(a.frame_pose(q)[0], b.frame_pose(q)[0], atol=1e-13)
        np.testing.assert_allclose(a.forward_dynamics(q, qd, qdd), b.forward_dynamics(q, qd, qdd),
                                   rtol=1e-9, atol=1e-9)
        # a continuous joint is periodic: q and q + 2π are the same pose
        shifted = q + np.array([2 * np.pi, 0.0, -2 * np.pi])
        np.testing.assert_allclose(a.inverse_dynamics(shifted, qd, qdd), a.inverse_dynamics(q, qd, qdd),
                                   atol=1e-10)
    q, qd, qdd = (np.array(x) for x in zip(*states))
    np.testing.assert_allclose(a.inverse_dynamics_batch(q, qd, qdd, wrench),
                               b.inverse_dynamics_batch(q, qd, qdd, wrench), atol=1e-10)


def test_continuous_angles_round_trip(pair, rng):
    a, _ = pair
    for _ in range(10):
        q = rng.uniform(-3.1, 3.1, 3)
        np.testing.assert_allclose(a.robot.angles(a.robot.configuration(q)), q, atol=1e-14)



@pytest.mark.parametrize("integrator", ["rk4", "semi_implicit_euler", "stick_slip"])
def test_same_simulation(pair, integrator):
    """The forward simulation (its Pinocchio configuration from the continuous angles) follows
    the same path on both models, starting from continuous angles beyond ±π."""
    from armdyn_ros.core.simulation.simulator import SimulationRequest, Simulator
    a, b = pair
    request = SimulationRequest(positions=np.array([3.6, 0.4, -4.1]),
                                velocities=np.array([0.5, -0.3, 1.0]), duration=0.4,
                                time_step=1e-3, integrator=integrator, include_friction=False)
    ra, rb = Simulator(a).run(request), Simulator(b).run(request)
    assert np.ptp(ra.positions[:, 0]) > 0.05 and np.ptp(ra.positions[:, 2]) > 0.05   # it moved
    np.testing.assert_allclose(ra.positions, rb.positions, atol=1e-9)
    np.testing.assert_allclose(ra.velocities, rb.velocities, atol=1e-8)
