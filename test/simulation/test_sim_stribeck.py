"""Stribeck breakaway and implicit viscous friction on one joint (vertical axis, closed forms).

Dry friction magnitude F(v) = Fc + (Fs − Fc) exp(−(v/vs)²): a joint at rest
needs more than Fs to move; sliding, the scheme applies F at the speed of the
start of each step, which falls towards Fc as the joint speeds up.

Viscous friction b is implicit: v⁺ = v / (1 + h b / I) per step, the exact
discrete solution, which matches v0 exp(−b t / I) within
v0 · (b t / I) · (h b / I) / 2 · exp(−b t / I) · (1 + h b / I) (first order in h; see
``viscous_bound``), and stays monotone and stable for any h b / I.
"""

from __future__ import annotations

import numpy as np
import pytest

from armdyn_ros.core.simulation.simulator import EffortSchedule, SimulationRequest, Simulator

H = 1e-3
FC, FS, VS = 1.0, 2.0, 0.1


def constant(tau: float) -> EffortSchedule:
    return EffortSchedule(np.array([0.0]), np.array([[tau]]))


def stribeck(v):
    return FC + (FS - FC) * np.exp(-(np.asarray(v) / VS) ** 2)


def test_needs_static_friction_to_break_away(one_joint):
    dyn, _ = one_joint(coulomb=FC, static=FS, stribeck_velocity=VS)
    held = Simulator(dyn).run(SimulationRequest([0.0], None, 2.0, H, efforts=constant(1.95)))
    assert (held.positions == 0.0).all() and (held.velocities == 0.0).all()
    np.testing.assert_allclose(held.friction[:, 0], 1.95, rtol=1e-12)
    moved = Simulator(dyn).run(SimulationRequest([0.0], None, 2.0, H, efforts=constant(2.05)))
    assert (moved.velocities[1:, 0] > 0.0).all()


def test_friction_falls_to_coulomb_as_speed_grows(one_joint):
    dyn, inertia = one_joint(coulomb=FC, static=FS, stribeck_velocity=VS)
    result = Simulator(dyn).run(SimulationRequest([0.0], None, 1.5, H, efforts=constant(2.05)))
    v, friction = result.velocities[:, 0], result.friction[:, 0]
    # sliding: exactly the Stribeck value at the speed at the start of the step
    np.testing.assert_allclose(friction[1:], stribeck(v[1:]), rtol=1e-12)
    assert np.all(np.diff(friction[1:]) <= 1e-15)  # speeds up, friction falls
    assert friction[1] > 1.9 and abs(friction[-1] - FC) < 1e-6  # from ≈ Fs down to Fc
    assert v[-1] > 10 * VS
    # the acceleration follows: (τ − F(v)) / I
    np.testing.assert_allclose(result.accelerations[1:, 0], (2.05 - friction[1:]) / inertia,
                               rtol=1e-9)


def viscous_bound(v0, b_over_i, t, h):
    """|v0 (1 + h b/I)^(−t/h) − v0 e^(−b t/I)| ≤ this (log(1+x) ≥ x − x²/2)."""
    return v0 * b_over_i * t * (h * b_over_i) / 2 * np.exp(-b_over_i * t) * np.exp(
        b_over_i * t * h * b_over_i / 2)


@pytest.mark.parametrize("b", [0.2, 2.0])
def test_viscous_decay_matches_exponential(one_joint, b):
    dyn, inertia = one_joint(viscous=b)
    v0 = 1.0
    result = Simulator(dyn).run(SimulationRequest([0.0], [v0], 3.0, H))
    v, t = result.velocities[:, 0], result.times
    k = np.arange(t.size)
    np.testing.assert_allclose(v, v0 / (1 + H * b / inertia) ** k, rtol=1e-10)
    err = np.abs(v - v0 * np.exp(-b * t / inertia))
    assert (err <= viscous_bound(v0, b / inertia, t, H) + 1e-15).all()
    assert err.max() > 0.1 * viscous_bound(v0, b / inertia, t, H).max()  # the bound is tight
    np.testing.assert_allclose(result.friction[:-1, 0], b * v[1:], rtol=1e-12)  # implicit: b v⁺


def test_stiff_viscous_friction_is_stable_at_1ms(one_joint):
    """h b / I = 30: explicit Euler would blow up (|1 − 30| > 1); implicit decays monotonically."""
    _, inertia = one_joint()
    dyn, _ = one_joint(viscous=30.0 * inertia / H)
    result = Simulator(dyn).run(SimulationRequest([0.0], [1.0], 0.1, H))
    v = result.velocities[:, 0]
    assert (v >= 0.0).all() and (np.diff(v) <= 0.0).all()
    np.testing.assert_allclose(v[1], 1.0 / 31.0, rtol=1e-12)
    explicit = Simulator(dyn).run(SimulationRequest([0.0], [1.0], 0.01, H,
                                                    "semi_implicit_euler"))
    np.testing.assert_allclose(np.abs(explicit.velocities[:3, 0]), [1.0, 29.0, 841.0], rtol=1e-12)
