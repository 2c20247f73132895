"""Energy balance of the frictionless, unforced two-link arm (gravity in its plane).

Released from rest at q = (-1.0, 0.8) rad the arm swings for 10 s at 1 ms
steps without reaching its joint limits.  The error is measured as
|E(t) − E(0)| / scale with E = T + U (``Dynamics.energies``) and scale =
the largest kinetic energy reached (the energy that is exchanged; E(0) = U(0)
alone depends on where the potential is zero).

* rk4: within 1e-6 (fourth order; measured ≈ 7e-12).
* stick_slip and semi_implicit_euler (the same first-order scheme when there is
  no friction): within 3e-2 over 10 s (measured ≈ 2.0e-2; the scheme is not
  symplectic for M(q), so the error grows slowly, ≈ 0.2 % of the scale per
  second here), and halving the step halves the error (first order; measured
  ratio 0.500).
"""

from __future__ import annotations

import numpy as np
import pytest

from sim_helpers import dynamics
from armdyn_ros.core.simulation.simulator import SimulationRequest, Simulator

START = [-1.0, 0.8]


def energy_error(integrator: str, time_step: float = 1e-3, duration: float = 10.0) -> float:
    dyn = dynamics("two_link_planar")
    result = Simulator(dyn).run(SimulationRequest(
        START, None, duration, time_step, integrator, include_friction=False))
    assert result.positions.shape == (round(duration / time_step) + 1, 2)
    assert (result.positions > dyn.robot.lower_limits).all()
    assert (result.positions < dyn.robot.upper_limits).all()
    parts = np.array([dyn.energies(q, v) for q, v in zip(result.positions, result.velocities)])
    total = parts.sum(axis=1)
    scale = parts[:, 0].max()
    assert scale > 1.0  # the arm really swings (J)
    return float(np.abs(total - total[0]).max() / scale)


def test_rk4_conserves_energy_to_1e_6():
    assert energy_error("rk4") < 1e-6


@pytest.mark.parametrize("integrator", ["stick_slip", "semi_implicit_euler"])
def test_first_order_schemes_energy_bound_and_order(integrator):
    coarse = energy_error(integrator, 1e-3, 4.0)
    fine = energy_error(integrator, 5e-4, 4.0)
    assert coarse < 1.5e-2
    assert 0.45 < fine / coarse < 0.55  # first order in h
    assert energy_error(integrator) < 3e-2


def test_stick_slip_without_friction_is_semi_implicit_euler():
    dyn = dynamics("two_link_planar")
    sim = Simulator(dyn)
    a = sim.run(SimulationRequest(START, [0.3, -0.2], 1.0, 1e-3, "stick_slip",
                                  include_friction=False))
    b = sim.run(SimulationRequest(START, [0.3, -0.2], 1.0, 1e-3, "semi_implicit_euler",
                                  include_friction=False))
    np.testing.assert_allclose(a.positions, b.positions, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.velocities, b.velocities, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.accelerations, b.accelerations, rtol=0, atol=1e-9)
