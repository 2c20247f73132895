"""The real-time ``Stepper`` (used by armdyn_sim) integrates exactly like ``Simulator``."""

from __future__ import annotations

import numpy as np
import pytest

from sim_helpers import dynamics, robot, yaml_friction
from armdyn_ros.core.simulation.simulator import (INTEGRATORS, EffortSchedule, SimulationRequest,
                                        Simulator, Stepper)


@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize("substeps", [1, 3])
def test_stepper_matches_simulator(integrator, substeps):
    """dt = 3 ms in ``substeps`` equal sub-steps = a batch run at dt/substeps."""
    dyn = dynamics("two_link_planar", yaml_friction("two_link_planar", robot("two_link_planar")))
    efforts = np.array([[4.0, -1.0], [-3.0, 0.5], [0.0, 0.0]])
    dt = 3e-3
    stepper = Stepper(dyn, integrator, time_step=dt / substeps * 1.01)
    stepper.reset([-1.0, 0.5], [0.2, 0.0])
    got = [stepper.step(tau, dt) for tau in np.repeat(efforts, 40, axis=0)]
    times = np.arange(3) * 40 * dt
    batch = Simulator(dyn).run(SimulationRequest(
        [-1.0, 0.5], [0.2, 0.0], 120 * dt, dt / substeps, integrator,
        EffortSchedule(times, efforts)))
    rows = np.arange(1, 121) * substeps
    np.testing.assert_allclose([g[0] for g in got], batch.positions[rows], rtol=0, atol=1e-12)
    np.testing.assert_allclose([g[1] for g in got], batch.velocities[rows], rtol=0, atol=1e-12)
    np.testing.assert_allclose([g[2] for g in got], batch.accelerations[rows - 1], rtol=0,
                               atol=1e-9)
    assert stepper.time == pytest.approx(120 * dt)


def test_stepper_holds_with_static_friction_and_checks_inputs():
    from armdyn_ros.core import FrictionModel
    fr = FrictionModel([0.0, 0.0], [15.0, 3.0], [15.0, 3.0], [0.0, 0.0])
    stepper = Stepper(dynamics("two_link_planar", fr))
    stepper.reset([0.0, 0.0])
    for _ in range(100):
        q, qd, qdd = stepper.step([0.0, 0.0], 2e-3)
    assert (q == 0.0).all() and (qd == 0.0).all() and (qdd == 0.0).all()
    with pytest.raises(ValueError, match="^efforts: expected 2 values"):
        stepper.step([0.0], 1e-3)
    with pytest.raises(ValueError, match="^dt:"):
        stepper.step([0.0, 0.0], 0.0)
    with pytest.raises(ValueError, match="^positions: joint 'joint1'"):
        stepper.reset([4.0, 0.0])
    with pytest.raises(ValueError, match="^integrator: unknown 'x'"):
        Stepper(dynamics("two_link_planar"), "x")


def test_default_start_is_inside_the_limits():
    """The Panda's joint 4 range excludes 0: the default start is 0 clipped into the limits."""
    dyn = dynamics("panda")
    stepper = Stepper(dyn)
    q = stepper.positions
    assert (q >= dyn.robot.lower_limits).all() and (q <= dyn.robot.upper_limits).all()
    assert q[3] == dyn.robot.upper_limits[3]
