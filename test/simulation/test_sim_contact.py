"""Point-on-plane contact with Coulomb friction: closed forms and physical laws.

A 2 kg point on three prismatic joints (``contact_scenes.point_mass``) on a
plane tilted by θ: it sticks exactly for tan θ ≤ μ and slides with
a = g(sin θ − μ cos θ) otherwise.  The UR5e's tip pressed on a table by input
torques τ = G − Jᵀf (so that only the contact can supply f): below the cone
it stays put and the reported force is f; above it slides with |f_t| = μ f_n
opposing the slip.  At rest the reported forces satisfy G − τ = Σ J_cᵀ f_c.
Impacts are inelastic without penetration; contact and friction never add
energy.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from contact_scenes import MASS, arm, downhill, incline_normal, point_mass
from sim_helpers import yaml_friction
from armdyn_ros.core import ExternalWrench
from armdyn_ros.core.simulation.contact import SEPARATED, SLIDING, STICKING, ContactSurface
from armdyn_ros.core.simulation.simulator import EffortSchedule, SimulationRequest, Simulator

G0 = 9.81
H = 1e-3
PRESS = np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0])  # UR5e, tip 0.465 m above its base


def hold(tau) -> EffortSchedule:
    return EffortSchedule(np.zeros(1), np.asarray(tau, dtype=float)[None])


def incline(theta: float, mu: float, duration: float = 2.0):
    dyn = point_mass()
    surface = ContactSurface("ramp", (0.0, 0.0, 0.0), tuple(incline_normal(theta)), mu)
    result = Simulator(dyn).run(SimulationRequest(np.zeros(3), None, duration, H,
                                                  contact_surfaces=(surface,)))
    return result


@pytest.mark.parametrize("theta", [0.0, 0.3, math.atan(0.5)])
def test_block_on_incline_sticks_when_tan_theta_within_mu(theta):
    result = incline(theta, 0.5)
    assert np.abs(result.positions).max() < 1e-12
    assert np.abs(result.velocities).max() < 1e-12
    assert (result.contacts.state == STICKING).all()
    # the plane carries the weight: force = m g upwards, inside the cone
    np.testing.assert_allclose(result.contacts.force[:, 0], np.tile([0, 0, MASS * G0],
                                                                     (result.times.size, 1)),
                               rtol=0, atol=1e-9)


@pytest.mark.parametrize("theta,mu", [(0.5, 0.5), (0.6, 0.5), (1.0, 0.3), (0.4, 0.0)])
def test_block_on_incline_slides_with_closed_form_acceleration(theta, mu):
    result = incline(theta, mu)
    a = G0 * (math.sin(theta) - mu * math.cos(theta))
    along = result.velocities @ downhill(theta)
    t = result.times
    np.testing.assert_allclose(along[1:] / t[1:], a, rtol=1e-6)
    # no motion off the plane, no penetration
    n = incline_normal(theta)
    assert np.abs(result.positions @ n).max() < 1e-9
    assert (result.contacts.state[:-1] == SLIDING).all()
    force = result.contacts.force[:-1, 0]
    fn = force @ n
    ft = np.linalg.norm(force - fn[:, None] * n, axis=1)
    np.testing.assert_allclose(fn, MASS * G0 * math.cos(theta), rtol=1e-9)
    np.testing.assert_allclose(ft, mu * fn, rtol=1e-9, atol=1e-12)


def pressed(tangential: float, duration: float, mu: float = 0.5, normal: float = 10.0):
    """UR5e tip on a table through its start position, pressed by τ = G − Jᵀf."""
    dyn = arm("ur5e")
    tip, _ = dyn.frame_pose(PRESS)
    f = np.array([tangential, 0.0, normal])
    tau = dyn.gravity_torques(PRESS) - dyn.jacobian(PRESS)[:3].T @ f
    table = ContactSurface("table", tuple(tip), (0.0, 0.0, 1.0), mu)
    result = Simulator(dyn).run(SimulationRequest(PRESS, None, duration, H, efforts=hold(tau),
                                                  contact_surfaces=(table,)))
    return dyn, tip, f, tau, result


def test_pressed_tip_below_the_cone_stays_put_and_reports_the_applied_force():
    dyn, tip, f, tau, result = pressed(4.9, 1.0)
    tips = np.array([dyn.frame_pose(q)[0] for q in result.positions])
    assert np.abs(tips - tip).max() < 1e-9
    assert (result.contacts.state[:, 0] == STICKING).all()
    np.testing.assert_allclose(result.contacts.force[:, 0], np.tile(f, (tips.shape[0], 1)),
                               rtol=0, atol=1e-6)
    np.testing.assert_allclose(result.contacts.position[:, 0], tips, rtol=0, atol=1e-12)


def test_equilibrium_identity_at_rest_in_contact():
    dyn, _, _, tau, result = pressed(3.0, 0.2)
    for q, force in zip(result.positions, result.contacts.force[:, 0]):
        lhs = dyn.gravity_torques(q) - tau
        rhs = dyn.jacobian(q)[:3].T @ force
        np.testing.assert_allclose(rhs, lhs, rtol=1e-6, atol=1e-6 * np.abs(lhs).max())
    # the reported efforts are what is applied: with the contact torques they are the
    # inverse dynamics of the motion
    inverse = dyn.inverse_dynamics_batch(result.positions, result.velocities,
                                         result.accelerations, include_friction=False)
    np.testing.assert_allclose(result.efforts + result.contact_efforts, inverse, rtol=0,
                               atol=1e-8)


def test_pressed_tip_above_the_cone_slides_with_friction_mu_fn_opposing_the_slip():
    dyn, tip, _, _, result = pressed(5.5, 0.1)
    state = result.contacts.state[:-1, 0]
    assert (state == SLIDING).all()
    force = result.contacts.force[:-1, 0]
    ratio = np.hypot(force[:, 0], force[:, 1]) / force[:, 2]
    np.testing.assert_allclose(ratio, 0.5, rtol=1e-6)
    # slip velocity of the tip at the end of each step (the Jacobian at the step start)
    slip = np.array([dyn.jacobian(q)[:2] @ v for q, v in
                     zip(result.positions[:-1], result.velocities[1:])])
    cosine = np.einsum("ij,ij->i", slip, force[:, :2]) / (
        np.linalg.norm(slip, axis=1) * np.linalg.norm(force[:, :2], axis=1))
    np.testing.assert_allclose(cosine, -1.0, atol=1e-9)
    # it moves (towards −x, the way it is pushed) and stays on the table
    tips = np.array([dyn.frame_pose(q)[0] for q in result.positions])
    assert tips[-1, 0] < tip[0] - 1e-4
    assert np.abs(result.contacts.gap).max() < 1e-6


def test_impact_is_inelastic_without_penetration_and_pulling_away_separates():
    dyn = point_mass()
    table = ContactSurface("table", (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.5)
    # falling from 1.5 mm at 0.7 m/s (and sideways); at 0.4 s pulled up by 3 m g
    times = np.array([0.0, 0.4])
    efforts = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 3.0 * MASS * G0]])
    result = Simulator(dyn).run(SimulationRequest(
        [0.0, 0.0, 1.5e-3], [0.05, 0.0, -0.7], 0.6, H, efforts=EffortSchedule(times, efforts),
        contact_surfaces=(table,)))
    z, vz = result.positions[:, 2], result.velocities[:, 2]
    gap = result.contacts.gap[:, 0]
    np.testing.assert_array_equal(gap, z)
    assert gap.min() >= -1e-6
    landed = int(np.argmax(z <= 0.0))
    assert 0 < landed < 10
    during = slice(landed + 1, 400)
    assert np.abs(vz[during]).max() < 1e-12          # normal speed 0 after landing, no bounce
    assert np.abs(z[during]).max() < 1e-12
    assert (result.contacts.state[during, 0] != SEPARATED).all()
    after = result.times > 0.41
    assert (z[after] > 0.0).all()
    assert (result.contacts.state[after, 0] == SEPARATED).all()
    assert np.abs(result.contacts.force[after, 0]).max() == 0.0


def energy(dyn, result) -> np.ndarray:
    return np.array([sum(dyn.energies(q, v)) for q, v in
                     zip(result.positions, result.velocities)])


def test_energy_never_increases_on_an_incline():
    dyn = point_mass()
    ramp = ContactSurface("ramp", (0.0, 0.0, -0.01), tuple(incline_normal(0.7)), 0.3)
    result = Simulator(dyn).run(SimulationRequest(np.zeros(3), [0.3, 0.2, 0.0], 1.0, H,
                                                  contact_surfaces=(ramp,)))
    e = energy(dyn, result)
    assert np.diff(e).max() <= 1e-12 * np.abs(e).max()
    assert e[-1] < e[0] - 0.1


def test_energy_never_increases_when_an_arm_falls_onto_a_table():
    """UR5e with its YAML joint friction, no input, gravity: falls, hits, slides, rests."""
    dyn = arm("ur5e")
    dyn.configure(friction=yaml_friction("ur5e", dyn.robot))
    tip, _ = dyn.frame_pose(PRESS)
    table = ContactSurface("table", tuple(tip - [0, 0, 0.01]), (0.0, 0.0, 1.0), 0.4)
    result = Simulator(dyn).run(SimulationRequest(PRESS, None, 1.5, H,
                                                  contact_surfaces=(table,)))
    assert (result.contacts.state[:, 0] != SEPARATED).any()
    assert result.contacts.gap.min() >= -1e-6
    e = energy(dyn, result)
    assert np.diff(e).max() <= 1e-9 * np.abs(e).max()


@pytest.mark.parametrize("integrator", ["stick_slip", "rk4", "semi_implicit_euler"])
def test_external_wrench_applies_in_every_integrator(integrator):
    dyn = point_mass(gravity=(0.0, 0.0, 0.0))
    wrench = ExternalWrench("tip", (1.0, -2.0, 4.0, 0.0, 0.0, 0.0))
    result = Simulator(dyn).run(SimulationRequest(np.zeros(3), None, 0.1, H, integrator,
                                                  wrenches=(wrench,)))
    t = result.times[-1]
    np.testing.assert_allclose(result.velocities[-1], np.array([1.0, -2.0, 4.0]) / MASS * t,
                               rtol=1e-12)


def test_wrench_pressing_on_the_table_is_carried_by_it():
    dyn = point_mass()
    table = ContactSurface("table", (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.5)
    push = ExternalWrench("tip", (3.0, 0.0, -10.0, 0.0, 0.0, 0.0))
    result = Simulator(dyn).run(SimulationRequest(np.zeros(3), None, 0.2, H, wrenches=(push,),
                                                  contact_surfaces=(table,)))
    assert np.abs(result.positions).max() == 0.0
    np.testing.assert_allclose(result.contacts.force[:, 0],
                               np.tile([-3.0, 0.0, 10.0 + MASS * G0], (result.times.size, 1)),
                               atol=1e-9)
