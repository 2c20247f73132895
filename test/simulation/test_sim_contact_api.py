"""Contact inputs refused with a message naming the field; the streaming ``Stepper``.

Bad surfaces (zero normal, μ < 0, NaN), unknown frames, more pairs than
``MAX_CONTACTS``, a start below a surface, a smooth integrator with contacts,
and a solver out of iterations (the message names the step and time) — never
NaN output.  The ``Stepper`` takes surfaces and frames and an external wrench
that can change between steps, and reports the current contacts.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from contact_scenes import MASS, arm, point_mass
from armdyn_ros.core import ExternalWrench
from armdyn_ros.core.simulation.contact import (MAX_CONTACTS, SEPARATED, SLIDING, STICKING,
                                     ContactSurface)
from armdyn_ros.core.simulation.contact_solver import SolverSettings
from armdyn_ros.core.simulation.simulator import SimulationRequest, Simulator, Stepper

G0 = 9.81
TABLE = ContactSurface("table", (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.5)


def run(surfaces, frames=(), positions=(0.0, 0.0, 0.0), **kw):
    request = SimulationRequest(np.array(positions, dtype=float), None, 0.01, 1e-3,
                                contact_surfaces=tuple(surfaces), contact_frames=tuple(frames),
                                **kw)
    return Simulator(point_mass()).run(request)


@pytest.mark.parametrize("surface,message", [
    (ContactSurface("t", (0, 0, 0), (0, 0, 0), 0.5), r"contact_surfaces\[0\]\.normal: must be non-zero"),
    (ContactSurface("t", (0, 0, 0), (0, 0, 1), -0.1), r"contact_surfaces\[0\]\.friction: .*>= 0"),
    (ContactSurface("t", (0, math.nan, 0), (0, 0, 1), 0.5), r"contact_surfaces\[0\]\.point: NaN"),
    (ContactSurface("t", (0, 0, 0), (0, math.inf, 1), 0.5), r"contact_surfaces\[0\]\.normal: NaN"),
    (ContactSurface("t", (0, 0, 0), (0, 0, 1), math.nan), r"contact_surfaces\[0\]\.friction"),
    (ContactSurface("", (0, 0, 0), (0, 0, 1), 0.5), r"contact_surfaces\[0\]\.name"),
    (ContactSurface("t", (0, 0), (0, 0, 1), 0.5), r"contact_surfaces\[0\]\.point: expected 3"),
])
def test_bad_surface_is_refused_naming_the_field(surface, message):
    with pytest.raises(ValueError, match=message):
        run([surface])


def test_unknown_frame_and_duplicate_surface_are_refused():
    with pytest.raises(ValueError, match=r"contact_frames\[1\].*'no_such_frame'"):
        run([TABLE], ["tip", "no_such_frame"])
    with pytest.raises(ValueError, match=r"contact_frames\[0\]"):
        run([], ["no_such_frame"])
    with pytest.raises(ValueError, match=r"contact_surfaces\[1\]\.name: 'table' given twice"):
        run([TABLE, TABLE])


def test_more_pairs_than_the_limit_are_refused():
    frames = ["tip", "body", "ly", "lx"]
    count = MAX_CONTACTS // len(frames) + 1
    surfaces = [ContactSurface(f"s{i}", (0, 0, -1.0 - i), (0, 0, 1), 0.5) for i in range(count)]
    with pytest.raises(ValueError, match=rf"{len(frames) * count} contacts, more than the "
                                         rf"limit of {MAX_CONTACTS}"):
        run(surfaces, frames)


def test_start_below_a_surface_and_smooth_integrator_are_refused():
    with pytest.raises(ValueError, match=r"positions: contact frame 'tip' starts 0\.01 m below "
                                         r"surface 'table'"):
        run([TABLE], positions=(0.0, 0.0, -0.01))
    with pytest.raises(ValueError, match=r"integrator: contact .* needs 'stick_slip'"):
        run([TABLE], integrator="rk4")


def test_solver_out_of_iterations_answers_with_its_fallback_and_counts_it():
    """No active-set iteration and 5 Gauss–Seidel sweeps: every contact step is solved
    by Gauss–Seidel's modes (recovered) or is its last iterate (a fallback, counted
    with its residual); nothing fails."""
    dyn = point_mass()
    settings = SolverSettings(max_iterations=0, max_sweeps=5)
    request = SimulationRequest(np.array([0.0, 0.0, 2e-3]), [0.0, 0.0, -1.0], 0.01, 1e-3,
                                contact_surfaces=(TABLE,))
    result = Simulator(dyn, contact_settings=settings).run(request)
    assert np.isfinite(result.positions).all() and np.isfinite(result.contacts.force).all()
    touching = int((result.contacts.state[:-1, 0] != 0).sum())
    assert touching > 0 and result.solver.fallbacks + result.solver.recovered >= touching
    assert 0.0 <= result.solver.max_residual < np.inf
    assert f"fallbacks: {result.solver.fallbacks} steps" in result.solver.summary()
    exact = Simulator(dyn).run(request)
    assert exact.solver.fallbacks == exact.solver.recovered == 0
    np.testing.assert_allclose(result.positions, exact.positions, atol=1e-6)


def test_no_surfaces_gives_empty_contacts_and_the_old_result():
    dyn = point_mass()
    request = SimulationRequest(np.zeros(3), None, 0.05, 1e-3)
    plain = Simulator(dyn).run(request)
    assert plain.contacts.state.shape == (plain.times.size, 0)
    far = Simulator(dyn).run(SimulationRequest(
        np.zeros(3), None, 0.05, 1e-3,
        contact_surfaces=(ContactSurface("floor", (0, 0, -5.0), (0, 0, 1), 0.5),)))
    np.testing.assert_array_equal(far.positions, plain.positions)
    np.testing.assert_array_equal(far.velocities, plain.velocities)
    assert (far.contacts.state == SEPARATED).all()
    np.testing.assert_allclose(far.contacts.gap[:, 0], plain.positions[:, 2] + 5.0, atol=1e-15)
    assert np.isfinite(far.contacts.position).all()


def test_stepper_contacts_and_a_wrench_that_changes_between_steps():
    dyn = point_mass()
    stepper = Stepper(dyn, time_step=1e-3, contact_surfaces=(TABLE,))
    stepper.reset([0.0, 0.0, 0.0])
    assert [c.surface for c in stepper.contacts] == ["table"]
    stepper.step(np.zeros(3), 0.02)
    (now,) = stepper.contacts
    assert now.state == STICKING and now.frame == "tip"
    np.testing.assert_allclose(now.force, [0.0, 0.0, MASS * G0], atol=1e-9)
    # a sideways push below the cone: still stuck, the table carries it
    stepper.set_wrenches([ExternalWrench("tip", (4.0, 0.0, 0.0, 0.0, 0.0, 0.0))])
    stepper.step(np.zeros(3), 0.02)
    assert np.abs(stepper.positions).max() == 0.0
    np.testing.assert_allclose(stepper.contacts[0].force, [-4.0, 0.0, MASS * G0], atol=1e-9)
    # above the cone (μ m g = 9.81 N): slides with friction μ m g against the push
    stepper.set_wrenches([ExternalWrench("tip", (12.0, 0.0, 0.0, 0.0, 0.0, 0.0))])
    stepper.step(np.zeros(3), 0.1)
    assert stepper.contacts[0].state == SLIDING
    np.testing.assert_allclose(stepper.contacts[0].force, [-0.5 * MASS * G0, 0.0, MASS * G0],
                               atol=1e-9)
    np.testing.assert_allclose(stepper.velocities[0], (12.0 - 0.5 * MASS * G0) / MASS * 0.1,
                               rtol=1e-9)
    # lifted off: separated, no force; zeros clear the wrench
    stepper.set_wrenches([ExternalWrench("tip", (0.0, 0.0, 3 * MASS * G0, 0.0, 0.0, 0.0))])
    stepper.step(np.zeros(3), 0.05)
    assert stepper.contacts[0].state == SEPARATED
    assert stepper.contacts[0].force == (0.0, 0.0, 0.0)
    assert stepper.contacts[0].gap > 0.0
    with pytest.raises(ValueError, match=r"contact_surfaces\[0\]\.normal"):
        stepper.set_contacts([ContactSurface("bad", (0, 0, 0), (0, 0, 0), 0.5)])
    assert [c.surface for c in stepper.contacts] == ["table"]  # unchanged
    stepper.set_contacts([])
    assert stepper.contacts == []


def test_stepper_with_an_arm_keeps_a_pressed_tip_still():
    dyn = arm("ur5e")
    q0 = np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0])
    tip, _ = dyn.frame_pose(q0)
    f = np.array([2.0, -1.0, 8.0])
    tau = dyn.gravity_torques(q0) - dyn.jacobian(q0)[:3].T @ f
    stepper = Stepper(dyn, time_step=1e-3,
                      contact_surfaces=(ContactSurface("table", tuple(tip), (0, 0, 1), 0.5),))
    stepper.reset(q0)
    for _ in range(50):
        stepper.step(tau, 0.002)
    assert np.abs(dyn.frame_pose(stepper.positions)[0] - tip).max() < 1e-9
    np.testing.assert_allclose(stepper.contacts[0].force, f, atol=1e-6)


@pytest.mark.parametrize("integrator", ["stick_slip", "rk4", "semi_implicit_euler"])
def test_a_changed_wrench_acts_from_the_next_step_in_every_integrator(integrator):
    """The point mass pushed along x by 2 N, then by 6 N, then 0 (cleared), then 6 N
    again: the speed along x is the impulse over the mass, exactly as a closed form."""
    dyn = point_mass(gravity=(0.0, 0.0, 0.0))
    stepper = Stepper(dyn, integrator=integrator, time_step=1e-3)
    stepper.reset([0.0, 0.0, 0.0])
    impulse = 0.0
    for fx, seconds in ((2.0, 0.05), (6.0, 0.03), (0.0, 0.02), (6.0, 0.01)):
        stepper.set_wrenches([ExternalWrench("tip", (fx, 0.0, 0.0, 0.0, 0.0, 0.0))]
                             if fx else [])
        stepper.advance(np.zeros(3), round(seconds / 1e-3))
        impulse += fx * seconds
        assert stepper.velocities[0] == pytest.approx(impulse / MASS, rel=1e-12, abs=1e-15)
        assert stepper.velocities[1:].tolist() == [0.0, 0.0]


def test_scenes_are_reused_per_robot_and_the_start_is_checked_every_time():
    """A Simulator per request (as the worker makes them) reuses the validated scene of
    the same robot and surfaces; another robot, other surfaces or frames get their own;
    a start below the surface is refused with a cached scene too, and the gaps follow
    each request's start."""
    from armdyn_ros.core.simulation import simulator as simulation
    dyn, other = point_mass(), point_mass()
    table = ContactSurface("table", (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.5)

    def scene(d, surfaces, start=(0.0, 0.0, 0.3)):
        return Simulator(d)._plan(SimulationRequest(list(start), None, 0.01, 1e-3,
                                                    contact_surfaces=surfaces))

    first = scene(dyn, (table,))
    again = scene(dyn, (table,), (0.1, 0.0, 0.2))
    assert again.scene is first.scene
    assert first.start_gaps.tolist() == [0.3] and again.start_gaps.tolist() == [0.2]
    assert scene(other, (table,)).scene is not first.scene  # another robot model
    lower = ContactSurface("table", (0.0, 0.0, -0.1), (0.0, 0.0, 1.0), 0.5)
    assert scene(dyn, (lower,)).scene.offsets.tolist() == [-0.1]
    with pytest.raises(ValueError, match="positions: contact frame 'tip' starts 0.2 m below"):
        scene(dyn, (table,), (0.0, 0.0, -0.2))
    assert scene(dyn, (table,)).scene is first.scene
    assert len(simulation._SCENES[dyn.robot]) <= simulation._SCENES_PER_ROBOT
