"""Round trip: simulate under a torque input, feed the trajectory to inverse dynamics.

The output ``efforts`` is the net joint torque that acted during the step
starting at each sample (input + gravity compensation − realised friction +
joint-stop reaction), so ``Dynamics.inverse_dynamics_batch`` without friction,
with the same wrenches, gives it back, for every integrator; for rk4 without
friction it is the applied input itself.  The input is held over each step at
its value at the step start, so the schedule is sampled on the step grid.
"""

from __future__ import annotations

import numpy as np
import pytest

from sim_helpers import dynamics, smooth_efforts, yaml_friction, robot
from armdyn_ros.core import ExternalWrench, Payload
from armdyn_ros.core.simulation.simulator import EffortSchedule, SimulationRequest, Simulator

PANDA_READY = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]


def inverse(dyn, result, wrenches=()):
    return dyn.inverse_dynamics_batch(result.positions, result.velocities, result.accelerations,
                                      wrenches=wrenches, include_friction=False)


@pytest.mark.parametrize("name,start", [("two_link_planar", [-1.0, 0.5]),
                                        ("ur5e", [0.1, -1.2, 1.0, -1.4, -1.5, 0.3])])
def test_rk4_frictionless_returns_the_input(rng, name, start):
    dyn = dynamics(name)
    n = dyn.n
    times, efforts = smooth_efforts(rng, n, 2.0, 1e-3, 3.0)
    efforts += dyn.gravity_torques(start)  # roughly hold the arm up, so it moves moderately
    result = Simulator(dyn).run(SimulationRequest(
        start, np.zeros(n), 2.0, 1e-3, "rk4", EffortSchedule(times, efforts),
        include_friction=False))
    assert np.ptp(result.positions, axis=0).max() > 0.1  # it moved
    applied = np.vstack([efforts, efforts[-1]])  # the last sample holds the last input
    np.testing.assert_allclose(result.motor_efforts, applied, rtol=0, atol=0)
    np.testing.assert_allclose(result.efforts, applied, rtol=0, atol=0)
    np.testing.assert_allclose(inverse(dyn, result), applied, rtol=0, atol=1e-6)


@pytest.mark.parametrize("integrator", ["stick_slip", "rk4", "semi_implicit_euler"])
def test_panda_with_friction_payload_wrench_gravity_compensation(rng, integrator):
    model = robot("panda")
    payload = Payload(1.5, (0.0, 0.02, 0.05), (0.004, 0.0, 0.0, 0.004, 0.0, 0.003), None)
    dyn = dynamics("panda", yaml_friction("panda", model), payload=payload)
    wrench = [ExternalWrench("panda_link8", (1.0, -2.0, 3.0, 0.1, 0.0, -0.2))]
    times, efforts = smooth_efforts(rng, 7, 1.5, 1e-3, 2.5 * dyn.friction.breakaway + 0.5)
    result = Simulator(dyn).run(SimulationRequest(
        PANDA_READY, None, 1.5, 1e-3, integrator, EffortSchedule(times, efforts),
        include_friction=True, gravity_compensation=True, wrenches=wrench))
    np.testing.assert_allclose(result.efforts, result.motor_efforts - result.friction
                               + result.stop_efforts, rtol=0, atol=1e-12)
    gravity = np.array([dyn.gravity_torques(q) for q in result.positions])
    np.testing.assert_allclose(result.motor_efforts - gravity,
                               np.vstack([efforts, efforts[-1]]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(inverse(dyn, result, wrench), result.efforts, rtol=0, atol=1e-8)
    if integrator == "stick_slip":
        stuck = result.velocities == 0.0
        assert stuck.any(axis=1).mean() > 0.2  # stuck phases are part of the check
        assert (stuck.sum(axis=1) < 7).mean() > 0.5  # ... mixed with moving joints
        assert (np.abs(result.friction) <= dyn.friction.breakaway + 1e-12).all()
        # joints moving at both ends of a step feel exactly the Coulomb friction; in the
        # step where a joint comes to rest the friction is what stops it (< Coulomb)
        sliding = ~stuck[:-1] & ~stuck[1:]
        coulomb = np.broadcast_to(dyn.friction.coulomb, sliding.shape)
        np.testing.assert_allclose(np.abs(result.friction[:-1][sliding]), coulomb[sliding],
                                   rtol=0, atol=1e-12)
        stopping = ~stuck[:-1] & stuck[1:]
        assert stopping.any()
        assert (np.abs(result.friction[:-1][stopping]) <= coulomb[stopping] + 1e-12).all()


def test_output_rate_samples_the_same_trajectory(rng):
    dyn = dynamics("two_link_planar", yaml_friction("two_link_planar", robot("two_link_planar")))
    times, efforts = smooth_efforts(rng, 2, 1.0, 0.01, 4.0)
    base = SimulationRequest([-1.0, 0.5], None, 1.0, 1e-3, "stick_slip",
                             EffortSchedule(times, efforts))
    sim = Simulator(dyn)
    every = sim.run(base)
    base.output_rate = 30.0  # not a divisor of 1 kHz: the first step at or after k/30 s
    sparse = sim.run(base)
    expected = np.unique(np.append(np.ceil(np.arange(31) / 30.0 / 1e-3 - 1e-9), 1000)).astype(int)
    np.testing.assert_array_equal(np.round(sparse.times / 1e-3).astype(int), expected)
    for field in ("positions", "velocities", "accelerations", "efforts", "friction"):
        np.testing.assert_array_equal(getattr(sparse, field), getattr(every, field)[expected])
    assert every.steps == sparse.steps == 1000
