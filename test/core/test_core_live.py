"""The per-message pipeline (``LivePipeline``) and its q̈ estimator.

The pipeline must give exactly what ``Dynamics`` gives for the estimated q̈
(τ with friction, payload and external wrenches; G; base wrench), and its
base wrench at rest is the weight M g and its moment c × M g (closed form).  The
estimator: raw = Δq̇/Δt, low-passed with α = Δt/(Δt + 1/(2π f_c)); the first
message, a zero stamp, a stamp not after the previous one and a gap longer
than ``max_gap`` all give 0 and restart the filter.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from armdyn_ros.core import AccelerationEstimator, ExternalWrench, LivePipeline, Payload


def smooth_states(bundled, rng, count, dt):
    n = bundled.robot.n
    q0, _, _ = bundled.random_state(rng)
    amp, omega, phase = rng.uniform(0.1, 0.4, n), rng.uniform(1, 5, n), rng.uniform(0, 6, n)
    t = np.arange(count)[:, None] * dt
    return q0 + amp * np.sin(omega * t + phase), amp * omega * np.cos(omega * t + phase)


@pytest.mark.parametrize("mode", ["differentiate", "zero"])
def test_pipeline_equals_dynamics(arm, rng, mode):
    payload = Payload(0.9, (0.0, 0.01, 0.04), (0.001, 0, 0, 0.001, 0, 0.0008))
    dyn = arm.dynamics(friction=True, payload=payload)
    pipe = LivePipeline(dyn, acceleration_mode=mode, cutoff_hz=30.0)
    wrenches = [ExternalWrench(arm.robot.tip_frame, (1.0, -0.5, 2.0, 0.05, 0.0, -0.1))]
    pipe.set_external_wrenches(wrenches)
    q, qd = smooth_states(arm, rng, 40, 0.002)
    qd[7, 1] = 0.0  # a joint exactly at rest: friction follows the sign of q̈
    nonzero = 0
    for k in range(len(q)):
        tau, grav, wrench, acc = (x.copy() for x in pipe.compute(q[k], qd[k], 10.0 + 0.002 * k))
        if mode == "zero":
            assert not acc.any()
        nonzero += bool(np.abs(acc).max() > 1e-3)
        np.testing.assert_allclose(tau, dyn.inverse_dynamics(q[k], qd[k], acc, wrenches), atol=1e-10)
        np.testing.assert_allclose(grav, dyn.gravity_torques(q[k]), atol=1e-11)
        np.testing.assert_allclose(wrench, dyn.base_wrench(q[k], qd[k], acc, wrenches), atol=1e-10)
    assert nonzero > 30 if mode == "differentiate" else nonzero == 0
    # clearing the wrenches and changing the payload
    pipe.set_external_wrenches([])
    dyn.configure(payload=Payload(2.0, (0, 0, 0.1)))
    pipe.refresh()
    tau, grav, wrench, acc = pipe.compute(q[0], qd[0], 20.0)
    np.testing.assert_allclose(tau, dyn.inverse_dynamics(q[0], qd[0], acc), atol=1e-10)
    np.testing.assert_allclose(wrench, dyn.base_wrench(q[0], qd[0], acc), atol=1e-10)


def test_pipeline_on_permuted_continuous_free_model(ur5e, rng):
    from armdyn_ros.core import RobotModel

    names = list(reversed(ur5e.robot.joint_names))
    robot = RobotModel(ur5e.urdf, tip_frame="tool0", joints=names)
    dyn = ur5e.dynamics(friction=True, robot=robot)
    pipe = LivePipeline(dyn, cutoff_hz=0.0)
    q, qd = smooth_states(ur5e, rng, 5, 0.001)
    for k in range(5):
        tau, _, wrench, acc = pipe.compute(q[k], qd[k], 1.0 + 0.001 * k)
        np.testing.assert_allclose(tau, dyn.inverse_dynamics(q[k], qd[k], acc), atol=1e-10)
        np.testing.assert_allclose(wrench, dyn.base_wrench(q[k], qd[k], acc), atol=1e-10)
        m_live, m_ref = pipe.manipulability("effort_limits"), dyn.manipulability(
            q[k], torque_weighting="effort_limits")
        np.testing.assert_allclose(m_live.acceleration.eigenvalues, m_ref.acceleration.eigenvalues,
                                   rtol=1e-9)


def mass_and_centre(robot, q):
    """Total mass (kg) and centre of mass (m, base frame) summed body by body from the
    model's inertias at the joint placements of forward kinematics."""
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, robot.configuration(q))
    masses = np.array([model.inertias[i].mass for i in range(model.njoints)])
    centres = np.array([data.oMi[i].act(model.inertias[i].lever) for i in range(model.njoints)])
    centre_root = masses @ centres / masses.sum()
    return masses.sum(), robot.base_placement.actInv(centre_root)


@pytest.mark.parametrize("mounted", [False, True])
def test_base_wrench_at_rest_is_weight_and_its_moment(ur5e, mounted_ur5e, rng, mounted):
    """At rest the robot presses on its mount with F = M g and τ = c × F (base frame, origin)."""
    robot = mounted_ur5e.robot if mounted else ur5e.robot
    gravity = np.array([0.3, -0.5, -9.7])
    dyn = ur5e.dynamics(friction=True, robot=robot, gravity=gravity)
    pipe = LivePipeline(dyn, acceleration_mode="zero")
    for k in range(5):
        q, _, _ = ur5e.random_state(rng)
        _, _, wrench, _ = pipe.compute(q, np.zeros(robot.n), 1.0 + k)
        mass, centre = mass_and_centre(robot, q)
        force = mass * gravity
        np.testing.assert_allclose(wrench[:3], force, atol=1e-9)
        np.testing.assert_allclose(wrench[3:], np.cross(centre, force), atol=1e-9)
        np.testing.assert_allclose(dyn.base_wrench(q), wrench, atol=1e-12)
    assert abs(mass - robot.total_mass) < 1e-9


def alpha(dt, cutoff):
    return dt / (dt + 1.0 / (2.0 * math.pi * cutoff))


def test_estimator_gives_zero_without_a_valid_previous_sample():
    est = AccelerationEstimator(2, cutoff_hz=20.0, max_gap=0.1)
    v1, v2 = np.array([1.0, -1.0]), np.array([2.0, 0.5])
    assert not est.update(v1, 5.0).any()            # first message
    assert est.update(v2, 5.01).any()
    assert not est.update(v1, 0.0).any()            # zero stamp
    assert not est.update(v2, 5.02).any()           # ... restarts: first again
    assert est.update(v1, 5.03).any()
    assert not est.update(v2, 5.03).any()           # same stamp
    assert not est.update(v1, 5.00).any()           # backwards
    first = est.update(v2, 5.01).copy()             # differentiates from the backwards sample
    np.testing.assert_allclose(first, alpha(0.01, 20.0) * (v2 - v1) / 0.01)
    assert not est.update(v1, 5.2).any()            # gap of 0.19 s > max_gap
    np.testing.assert_allclose(est.update(v2, 5.21), alpha(0.01, 20.0) * (v2 - v1) / 0.01)
    assert not est.update(v1, -1.0).any()           # negative stamp


@pytest.mark.parametrize("cutoff", [0.0, 5.0, 20.0])
def test_estimator_converges_to_a_constant_acceleration(cutoff):
    accel = np.array([2.0, -3.5, 0.25])
    v0 = np.array([0.1, 0.2, -0.3])
    dt = 0.001
    est = AccelerationEstimator(3, cutoff_hz=cutoff)
    t0 = 100.0
    est.update(v0, t0)
    for k in range(1, 2001):
        t = t0 + k * dt
        value = est.update(v0 + accel * (t - t0), t)
        if cutoff == 0.0:
            np.testing.assert_allclose(value, accel, rtol=1e-6)
        elif k in (1, 10, 50):  # first-order lag from 0: a (1 − (1 − α)^k)
            expected = accel * (1 - (1 - alpha(dt, cutoff)) ** k)
            np.testing.assert_allclose(value, expected, rtol=1e-6)
    np.testing.assert_allclose(value, accel, rtol=1e-6)


def test_estimator_with_uneven_stamps_follows_the_recursion(rng):
    est = AccelerationEstimator(2, cutoff_hz=15.0, max_gap=0.05)
    t, v = 1.0, rng.normal(size=2)
    est.update(v, t)
    ref = np.zeros(2)
    for _ in range(200):
        dt = rng.uniform(0.0005, 0.02)
        v_new = v + rng.normal(size=2) * dt
        raw = (v_new - v) / dt
        ref = ref + alpha(dt, 15.0) * (raw - ref)
        t += dt
        np.testing.assert_allclose(est.update(v_new, t), ref, rtol=1e-9, atol=1e-12)
        v = v_new


def test_pipeline_with_a_base_frame_other_than_the_root(ur5e, mounted_ur5e, rng):
    dyn = ur5e.dynamics(friction=True, robot=mounted_ur5e.robot, gravity=(0.3, -0.5, -9.7))
    pipe = LivePipeline(dyn)
    q, qd = smooth_states(ur5e, rng, 6, 0.001)
    for k in range(6):
        tau, grav, wrench, acc = pipe.compute(q[k], qd[k], 3.0 + 0.001 * k)
        np.testing.assert_allclose(tau, dyn.inverse_dynamics(q[k], qd[k], acc), atol=1e-10)
        np.testing.assert_allclose(grav, dyn.gravity_torques(q[k]), atol=1e-11)
        np.testing.assert_allclose(wrench, dyn.base_wrench(q[k], qd[k], acc), atol=1e-10)
        live, ref = pipe.manipulability(), dyn.manipulability(q[k])
        np.testing.assert_allclose(live.tip_position, ref.tip_position, atol=1e-13)
        np.testing.assert_allclose(live.tip_position, dyn.frame_pose(q[k])[0], atol=1e-13)
        for name in ("velocity", "acceleration", "inertia"):
            np.testing.assert_allclose(getattr(live, name).eigenvalues, getattr(ref, name).eigenvalues,
                                       rtol=1e-9)
            np.testing.assert_allclose(getattr(live, name).axes, getattr(ref, name).axes, atol=1e-8)
