"""The observer and the wrench estimate against an independent simulator: MuJoCo (test-only).

MuJoCo compiles config/ur5e.urdf (``mujoco_models.ur5e_model``, shared with
test/simulation/test_sim_mujoco.py: visuals discarded, inertias as written, no
body fusion, constraints off) and runs RK4 at 1 ms with gravity.  The
"motors" apply τ_m = MuJoCo's own bias forces (gravity and Coriolis) minus a
joint damping D q̇, and from 0.2 s on a push, a constant wrench at the origin of tool0 given in world axes, enters
as MuJoCo's ``mj_applyFT`` joint torques: that is the truth τ_ext, computed
by MuJoCo's Jacobian, nothing of Pinocchio or of armdyn.  The observer sees
only (t, q, q̇, τ_m) and must return τ_ext passed through ṙ = K(τ_ext − r);
the wrench estimated from MuJoCo's τ_ext must be the push, in tool0 axes.  (MuJoCo holds
τ_m and the push over each step; the observer's trapezoid takes τ_m as linear
between samples, an error of half its change per step, stated below.)
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mujoco_models import ur5e_model
from armdyn_ros.core.estimation.observer import estimate_wrench, observe_batch

mujoco = pytest.importorskip("mujoco")

H = 1e-3
START = np.array([0.3, -1.3, 1.2, -1.4, -1.5, 0.4])
DAMPING = np.array([20.0, 20.0, 10.0, 1.0, 0.5, 0.3])   # explicit: h·D < 2·inertia
FORCE, TORQUE = np.array([12.0, -6.0, 15.0]), np.array([0.4, 0.0, -0.3])   # world axes


def test_push_on_a_moving_arm_in_mujoco(ur5e):
    dyn = ur5e.dynamics()              # frictionless, as MuJoCo's model here
    model = ur5e_model(mujoco, H)
    data = mujoco.MjData(model)
    idx = np.array([model.jnt_dofadr[model.joint(name).id] for name in ur5e.robot.joint_names])
    tool = model.body("tool0").id
    data.qpos[idx] = START
    data.qvel[idx] = [0.2, -0.1, 0.3, 0.2, -0.3, 0.4]
    steps = 1200
    q, qd, motor, truth, times = [], [], [], [], []
    push = np.zeros(model.nv)
    for k in range(steps + 1):
        mujoco.mj_forward(model, data)
        t = k * H
        tau_m = data.qfrc_bias[idx] - DAMPING * data.qvel[idx]
        push[:] = 0.0
        if t >= 0.2 - 1e-12:
            mujoco.mj_applyFT(model, data, FORCE, TORQUE, data.xpos[tool].copy(), tool, push)
        q.append(data.qpos[idx].copy())
        qd.append(data.qvel[idx].copy())
        motor.append(tau_m.copy())
        truth.append(push[idx].copy())
        times.append(t)
        if k == steps:
            rotation = data.xmat[tool].reshape(3, 3).copy()
            break
        data.qfrc_applied[idx] = tau_m
        data.qfrc_applied[:] += push
        mujoco.mj_step(model, data)
    q, qd, motor, truth = map(np.array, (q, qd, motor, truth))
    assert np.abs(q - START).max() > 0.05                  # the arm moves during the push
    assert np.abs(qd).max() < 5.0                          # ... and the simulation is stable
    gain = 40.0
    r = observe_batch(dyn, 10.0 + np.array(times), q, qd, motor, gain)
    # τ_ext held over each step as MuJoCo applies it, through the first-order filter exactly
    a = math.exp(-gain * H)
    filtered = np.zeros_like(truth)
    for k in range(1, len(truth)):
        filtered[k] = a * filtered[k - 1] + (1 - a) * truth[k - 1]
    scale = np.abs(truth).max()
    assert scale > 3.0
    # the motors' τ_m is held over each step too, and the trapezoid takes it as linear: that
    # costs up to half its change per step (the rest of the trapezoid error is O(Δt²))
    bound = 0.5 * np.abs(np.diff(motor, axis=0)).max() + 1e-3 * scale
    assert np.abs(r - filtered).max() < bound
    assert bound < 0.02 * scale
    # MuJoCo's τ_ext (its own Jacobian) to the wrench at tool0 in tool0's axes: the push
    w = estimate_wrench(dyn, q[-1], truth[-1], "tool0", 1e-4)
    np.testing.assert_allclose(w[:3], rotation.T @ FORCE, atol=1e-4 * np.linalg.norm(FORCE))
    np.testing.assert_allclose(w[3:], rotation.T @ TORQUE, atol=1e-4 * np.linalg.norm(FORCE))
