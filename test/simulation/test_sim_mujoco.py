"""Agreement with an independent simulator: MuJoCo (PyPI ``mujoco``, test-only).

MuJoCo compiles the same config/ur5e.urdf (``mujoco_models.ur5e_model``:
visuals discarded, inertias taken as written, no body fusion).  First the two
models are checked to be the same: total mass (20.6 kg) and the joint-space
inertia M(q) at a pose.  Then a
frictionless 2 s run under a smooth torque input, both with RK4 at 1 ms,
gravity on, the input held over each step (MuJoCo's ``qfrc_applied``), no
joint damping, armature, friction loss or limit constraints in MuJoCo: joint
positions agree within 1e-4 rad (measured ≈ 1e-13 rad: the same
equations integrated the same way).
"""

from __future__ import annotations

import numpy as np
import pytest

from mujoco_models import ur5e_model
from sim_helpers import dynamics, smooth_efforts
from armdyn_ros.core.simulation.simulator import EffortSchedule, SimulationRequest, Simulator

mujoco = pytest.importorskip("mujoco")

# near the hanging pose [0, π/2, 0, −π/2, 0, 0] (G = 0, a potential minimum): swings stay moderate
START = np.array([0.3, np.pi / 2 + 0.3, -0.4, -np.pi / 2 + 0.3, 0.3, 0.4])
H = 1e-3


@pytest.fixture(scope="module")
def mj():
    return ur5e_model(mujoco, H)


def dof_index(model, names):
    return np.array([model.jnt_dofadr[model.joint(name).id] for name in names])


def test_same_model(mj):
    dyn = dynamics("ur5e")
    assert mj.nv == 6
    assert not mj.dof_damping.any() and not mj.dof_armature.any()
    assert not mj.dof_frictionloss.any()
    assert abs(mj.body_mass.sum() - dyn.robot.total_mass) < 1e-9
    assert abs(dyn.robot.total_mass - 20.6) < 1e-9
    data = mujoco.MjData(mj)
    idx = dof_index(mj, dyn.robot.joint_names)
    data.qpos[idx] = START
    mujoco.mj_forward(mj, data)
    full = np.zeros((6, 6))
    mujoco.mj_fullM(mj, data, full)
    np.testing.assert_allclose(full[np.ix_(idx, idx)], dyn.mass_matrix(START), rtol=0, atol=1e-10)
    np.testing.assert_allclose(data.qfrc_bias[idx], dyn.gravity_torques(START), rtol=0,
                               atol=1e-9)


def test_trajectories_agree(mj, rng):
    dyn = dynamics("ur5e")
    duration = 2.0
    times, efforts = smooth_efforts(rng, 6, duration, H, [0.6, 4.0, 1.5, 0.02, 0.005, 0.0005])
    ours = Simulator(dyn).run(SimulationRequest(START, None, duration, H, "rk4",
                                                EffortSchedule(times, efforts),
                                                include_friction=False))
    data = mujoco.MjData(mj)
    idx = dof_index(mj, dyn.robot.joint_names)
    data.qpos[idx] = START
    theirs = [data.qpos[idx].copy()]
    for tau in efforts:
        data.qfrc_applied[idx] = tau
        mujoco.mj_step(mj, data)
        theirs.append(data.qpos[idx].copy())
    theirs = np.array(theirs)
    assert np.ptp(ours.positions, axis=0).max() > 0.3  # it really moved
    assert (np.abs(ours.positions) < dyn.robot.upper_limits - 0.1).all()  # away from limits
    error = np.abs(ours.positions - theirs).max()
    print(f"max |q_armdyn - q_mujoco| over 2 s: {error:.2e} rad")
    assert error < 1e-4
