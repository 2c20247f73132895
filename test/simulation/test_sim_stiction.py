"""Static friction holds exactly, breaks away when exceeded, and holds through coupling.

The two-link arm lies horizontal (q = 0) with gravity in its plane, so the
torques needed to hold it are the closed-form gravity torques
G1 = (m1 lc1 + m2 l1 + m2 lc2) g = 11.772 N·m, G2 = m2 lc2 g = 1.962 N·m.
"""

from __future__ import annotations

import numpy as np
import pytest

from sim_helpers import dynamics
from armdyn_ros.core import FrictionModel
from armdyn_ros.core.simulation.simulator import SimulationRequest, Simulator

G = 9.81
G1 = (2.0 * 0.25 + 1.0 * 0.5 + 1.0 * 0.2) * G
G2 = 1.0 * 0.2 * G


def planar(static, coulomb=None):
    static = np.asarray(static, dtype=float)
    coulomb = 0.8 * static if coulomb is None else np.asarray(coulomb, dtype=float)
    return dynamics("two_link_planar", FrictionModel([0.0, 0.0], coulomb, static, [0.0, 0.0]))


def test_holds_exactly_when_static_friction_exceeds_gravity():
    dyn = planar([G1 + 0.01, G2 + 0.01])
    np.testing.assert_allclose(dyn.gravity_torques([0.0, 0.0]), [G1, G2], rtol=1e-12)
    result = Simulator(dyn).run(SimulationRequest([0.0, 0.0], None, 5.0, 1e-3))
    assert np.abs(result.positions - result.positions[0]).max() < 1e-12
    assert (result.positions == 0.0).all() and (result.velocities == 0.0).all()
    assert (result.accelerations == 0.0).all()
    # the realised static friction is exactly the holding torque, within ±Fs
    np.testing.assert_allclose(result.friction, np.tile(-np.array([G1, G2]), (5001, 1)),
                               rtol=1e-12)
    np.testing.assert_allclose(result.efforts, np.tile([G1, G2], (5001, 1)), rtol=1e-12)


@pytest.mark.parametrize("joint", [0, 1])
def test_breaks_away_just_below(joint):
    static = np.array([G1 + 0.01, G2 + 0.01])
    static[joint] = [G1, G2][joint] - 0.01
    result = Simulator(planar(static)).run(SimulationRequest([0.0, 0.0], None, 0.5, 1e-3))
    moved = result.positions[-1] - result.positions[0]
    assert moved[joint] < -1e-3  # falls under gravity (towards −y: negative angle)
    assert result.velocities[1, joint] < 0.0  # from the first step on
    if joint == 0:  # joint2 is carried along but not before its own holding torque is exceeded
        assert np.abs(result.friction[:, 1]).max() <= G2 + 0.01 + 1e-12


def test_stuck_shoulder_holds_while_elbow_swings():
    """Joint 1 stuck (large Fs) while the frictionless elbow swings under gravity.

    The holding torque varies with the elbow's motion (coupling through M),
    stays within ±Fs, and joint 1 never moves (velocity exactly 0.0).  The
    elbow then moves exactly like the one-joint model with the shoulder locked
    at 0 (same integrator), to rounding.
    """
    fs = 40.0
    dyn = planar([fs, 0.0], coulomb=[30.0, 0.0])
    result = Simulator(dyn).run(SimulationRequest([0.0, -0.6], None, 3.0, 1e-3))
    assert (result.velocities[:, 0] == 0.0).all()
    assert (result.positions[:, 0] == 0.0).all()
    hold = -result.friction[:, 0]
    assert np.abs(hold).max() <= fs
    assert np.ptp(hold) > 5.0  # the coupling torque really changes as the elbow swings
    assert np.ptp(result.positions[:, 1]) > 1.0
    elbow = dynamics("two_link_planar", FrictionModel.zeros(1), joints=["joint2"])
    alone = Simulator(elbow).run(SimulationRequest([-0.6], None, 3.0, 1e-3))
    np.testing.assert_allclose(result.positions[:, 1], alone.positions[:, 0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.velocities[:, 1], alone.velocities[:, 0], rtol=0, atol=1e-9)
    # and the holding torque is the inverse dynamics of joint 1 along the motion
    tau = dyn.inverse_dynamics_batch(result.positions, result.velocities, result.accelerations,
                                     include_friction=False)
    np.testing.assert_allclose(hold, tau[:, 0], rtol=0, atol=1e-9)


def test_stuck_joint_breaks_away_when_coupling_exceeds_static_friction():
    """Same swing, but Fs of the shoulder between its static need and the swing's peak."""
    dyn = planar([G1 + 1.0, 0.0], coulomb=[G1, 0.0])
    result = Simulator(dyn).run(SimulationRequest([0.0, -0.6], None, 3.0, 1e-3))
    stuck = result.velocities[:, 0] == 0.0
    assert stuck[:10].all()  # holds at first ...
    first_slip = int(np.argmin(stuck))
    assert 10 < first_slip  # ... until the coupling torque needs more than Fs
    assert not stuck.all()
    hold = -result.friction[:first_slip, 0]
    assert np.abs(hold).max() <= G1 + 1.0 + 1e-9
