"""Joint position limits act as inelastic stops.

stick_slip: a unilateral constraint coupled through M — the joint lands
exactly on the limit, the velocity into it is removed by the stop's reaction
(``stop_efforts``, part of ``efforts``), and it rests there while pushed, so
the inverse-dynamics identity holds through the impact.  rk4 and
semi_implicit_euler clamp the position after the step and zero the velocity
into the limit.
"""

from __future__ import annotations

import numpy as np
import pytest

from sim_helpers import dynamics
from armdyn_ros.core import FrictionModel
from armdyn_ros.core.simulation.simulator import EffortSchedule, SimulationRequest, Simulator

UPPER = 3.14159


def push(tau: float) -> EffortSchedule:
    return EffortSchedule(np.array([0.0]), np.array([[tau]]))


def test_stick_slip_lands_on_the_stop_and_rests_there(one_joint):
    dyn, inertia = one_joint(coulomb=0.1)
    result = Simulator(dyn).run(SimulationRequest([3.0], [0.5], 1.0, 1e-3, efforts=push(1.0)))
    q, v = result.positions[:, 0], result.velocities[:, 0]
    assert q.max() == UPPER and (q <= UPPER).all()
    first = int(np.argmax(q == UPPER))
    assert v[first] > 0.0  # arrives with its speed ...
    assert (v[first + 1:] == 0.0).all() and (q[first:] == UPPER).all()  # ... and stops dead
    # at rest against the stop, the stop holds the push beyond friction: 1.0 − 0.1
    np.testing.assert_allclose(result.stop_efforts[first + 1:-1, 0], -0.9, rtol=1e-12)
    np.testing.assert_allclose(result.efforts[first + 1:, 0], 0.0, atol=1e-12)
    # the impact: the stop's impulse removes the arrival momentum in one step
    np.testing.assert_allclose(result.stop_efforts[first, 0] * 1e-3,
                               -inertia * v[first] - (1.0 - 0.1) * 1e-3, rtol=1e-9)
    tau = dyn.inverse_dynamics_batch(result.positions, result.velocities, result.accelerations,
                                     include_friction=False)
    np.testing.assert_allclose(tau, result.efforts, rtol=0, atol=1e-9)


def test_stick_slip_leaves_the_stop_when_pulled_away(one_joint):
    dyn, _ = one_joint(coulomb=0.1)
    sched = EffortSchedule(np.array([0.0, 0.5]), np.array([[1.0], [-1.0]]))
    result = Simulator(dyn).run(SimulationRequest([3.0], None, 1.0, 1e-3, efforts=sched))
    late = result.times > 0.5 + 2e-3
    assert (result.velocities[late, 0] < 0.0).all()
    assert (result.stop_efforts[late, 0] == 0.0).all()


def test_coupled_stop_with_the_two_link_arm():
    """The shoulder is held by friction (Fs = 40 N·m) while the elbow swings down onto its
    lower stop; the impact is coupled through M: its impulse breaks the shoulder away."""
    fr = FrictionModel([0.0, 0.0], [30.0, 0.0], [40.0, 0.0], [0.0, 0.0])
    dyn = dynamics("two_link_planar", fr)
    result = Simulator(dyn).run(SimulationRequest([0.0, 0.9], None, 1.0, 1e-3))
    q, v = result.positions, result.velocities
    assert (q >= dyn.robot.lower_limits).all() and (q <= dyn.robot.upper_limits).all()
    impact = int(np.argmax(q[:, 1] == -UPPER))
    assert impact > 100
    assert (v[:impact, 0] == 0.0).all()  # the shoulder held until the impact ...
    assert v[impact + 1, 0] != 0.0  # ... whose impulse exceeds what Fs can hold
    assert v[impact + 1, 1] == 0.0  # the elbow stopped dead on its stop
    assert abs(result.stop_efforts[impact, 1]) > 50.0  # an impulse over one step
    tau = dyn.inverse_dynamics_batch(q, v, result.accelerations, include_friction=False)
    np.testing.assert_allclose(tau, result.efforts, rtol=0, atol=1e-8)


@pytest.mark.parametrize("integrator", ["rk4", "semi_implicit_euler"])
def test_explicit_schemes_clamp(one_joint, integrator):
    dyn, _ = one_joint()
    result = Simulator(dyn).run(SimulationRequest([3.0], [0.5], 1.0, 1e-3, integrator,
                                                  efforts=push(1.0)))
    q, v = result.positions[:, 0], result.velocities[:, 0]
    assert (q <= UPPER).all() and q[-1] == UPPER
    first = int(np.argmax(q == UPPER))
    assert (v[first:] == 0.0).all()
    assert (result.stop_efforts == 0.0).all()
