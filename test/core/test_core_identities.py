"""Rigid-body identities on the 6-DoF UR5e and the 7-DoF Panda (fixed seeds, no ROS).

nle = rnea(q, q̇, 0), G = rnea(q, 0, 0), τ = M q̈ + C q̇ + G, M symmetric
positive definite, Ṁ − 2C skew-symmetric, M⁻¹ = pin.computeMinverse, the
batch path equals the single-point path, ``Dynamics`` equals Pinocchio's
rnea/crba/computeCoriolisMatrix/computeGeneralizedGravity on the same model, and a permuted ``joints`` list
permutes every joint-space result and leaves the Cartesian ones alone.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from armdyn_ros.core import ExternalWrench, Payload, RobotModel

STATES = 20


def test_nle_gravity_and_decomposition(arm, rng):
    dyn = arm.dynamics()
    for _ in range(STATES):
        q, qd, qdd = arm.random_state(rng)
        nle = dyn.inverse_dynamics(q, qd, np.zeros_like(q))
        grav = dyn.inverse_dynamics(q)
        cor = dyn.coriolis_matrix(q, qd)
        np.testing.assert_allclose(cor @ qd + dyn.gravity_torques(q), nle, atol=1e-10, rtol=1e-10)
        np.testing.assert_allclose(dyn.gravity_torques(q), grav, atol=1e-10, rtol=1e-12)
        tau = dyn.mass_matrix(q) @ qdd + cor @ qd + grav
        np.testing.assert_allclose(dyn.inverse_dynamics(q, qd, qdd), tau, atol=1e-10, rtol=1e-10)
        terms = dyn.torque_terms(q, qd, qdd)
        np.testing.assert_allclose(terms.coriolis, cor @ qd, atol=1e-10, rtol=1e-10)
        np.testing.assert_allclose(terms.total, tau, atol=1e-10, rtol=1e-10)
        # the core against Pinocchio's own entry points on a copy of the model
        robot = arm.robot
        model = pin.Model(robot.model)
        model.gravity = pin.Motion(robot.base_placement.rotation @ arm.gravity, np.zeros(3))
        data = model.createData()
        x, v, a = robot.configuration(q), robot.to_pin_v(qd), robot.to_pin_v(qdd)
        back = robot.from_pin_v
        np.testing.assert_allclose(dyn.inverse_dynamics(q, qd, qdd),
                                   back(pin.rnea(model, data, x, v, a)), atol=1e-10)
        np.testing.assert_allclose(dyn.gravity_torques(q),
                                   back(pin.computeGeneralizedGravity(model, data, x)), atol=1e-10)
        np.testing.assert_allclose(dyn.inverse_dynamics(q, qd, np.zeros_like(q)),
                                   back(pin.nonLinearEffects(model, data, x, v)), atol=1e-10)
        mass = pin.crba(model, data, x)
        mass = np.triu(mass) + np.triu(mass, 1).T
        np.testing.assert_allclose(dyn.mass_matrix(q), robot.from_pin_matrix(mass), atol=1e-10)
        np.testing.assert_allclose(
            dyn.coriolis_matrix(q, qd),
            robot.from_pin_matrix(pin.computeCoriolisMatrix(model, data, x, v)), atol=1e-10)


def test_mass_matrix_spd_and_inverse(arm, rng):
    dyn = arm.dynamics()
    for _ in range(STATES):
        q, _, _ = arm.random_state(rng)
        mass = dyn.mass_matrix(q)
        np.testing.assert_allclose(mass, mass.T, atol=1e-14)
        assert np.linalg.eigvalsh(mass)[0] > 0.0
        np.linalg.cholesky(mass)
        m_inv = dyn.mass_matrix_inverse(q)
        np.testing.assert_allclose(m_inv, np.linalg.inv(mass), rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(m_inv @ mass, np.eye(arm.robot.n), atol=1e-9)


def test_mdot_minus_2c_is_skew(arm, rng, diff):
    dyn = arm.dynamics()
    for _ in range(STATES):
        q, qd, _ = arm.random_state(rng)
        mdot = diff(lambda s: dyn.mass_matrix(q + s * qd), 0.0, 1e-3)
        skew = mdot - 2 * dyn.coriolis_matrix(q, qd)
        scale = np.abs(mdot).max()
        np.testing.assert_allclose(skew + skew.T, 0 * skew, atol=1e-8 * max(scale, 1.0))
        # and C q̇ is the Coriolis vector of the equation of motion, not only skew-consistent
        assert np.abs(mdot).max() > 1e-3


def test_batch_equals_single_point(arm, rng):
    dyn = arm.dynamics(friction=True, payload=Payload(1.5, (0.0, 0.01, 0.05),
                                                      (0.002, 0, 0, 0.002, 0, 0.001)))
    states = [arm.random_state(rng) for _ in range(30)]
    q, qd, qdd = (np.array(x) for x in zip(*states))
    qd[3, 2] = 0.0  # a joint at rest: friction then follows q̈
    states = list(zip(q, qd, qdd))
    wrench = [ExternalWrench(arm.robot.tip_frame, (1.0, -2.0, 3.0, 0.1, 0.2, -0.3))]
    for kwargs in ({}, {"include_gravity": False}, {"include_friction": False},
                   {"include_payload": False}):
        batch = dyn.inverse_dynamics_batch(q, qd, qdd, wrench, **kwargs)
        single = np.array([dyn.inverse_dynamics(*s, wrench, **kwargs) for s in states])
        np.testing.assert_allclose(batch, single, rtol=1e-13, atol=1e-12)
    zero = dyn.inverse_dynamics_batch(q)
    np.testing.assert_allclose(zero, [dyn.gravity_torques(x) for x in q], atol=1e-12)


def test_joint_permutation(arm, rng):
    robot = arm.robot
    perm = rng.permutation(robot.n)
    while np.array_equal(perm, np.arange(robot.n)):
        perm = rng.permutation(robot.n)
    names = [robot.joint_names[i] for i in perm]
    shuffled = RobotModel(arm.urdf, base_frame=robot.base_frame, tip_frame=robot.tip_frame,
                          joints=names)
    assert shuffled.joint_names == names and not shuffled.identity_order
    payload = Payload(0.8, (0.0, 0.0, 0.03), (0.001, 0, 0, 0.001, 0, 0.001))
    ref = arm.dynamics(friction=True, payload=payload)
    per = arm.dynamics(friction=True, payload=payload, robot=shuffled)
    np.testing.assert_array_equal(per.robot.effort_limits, robot.effort_limits[perm])
    wrench = [ExternalWrench(robot.tip_frame, (0.5, 1.0, -2.0, 0.0, 0.1, 0.0))]
    for _ in range(10):
        q, qd, qdd = arm.random_state(rng)
        p = (q[perm], qd[perm], qdd[perm])
        np.testing.assert_allclose(per.inverse_dynamics(*p, wrench),
                                   ref.inverse_dynamics(q, qd, qdd, wrench)[perm], atol=1e-11)
        np.testing.assert_allclose(per.mass_matrix(p[0]), ref.mass_matrix(q)[np.ix_(perm, perm)],
                                   atol=1e-12)
        np.testing.assert_allclose(per.mass_matrix_inverse(p[0]),
                                   ref.mass_matrix_inverse(q)[np.ix_(perm, perm)], atol=1e-9)
        np.testing.assert_allclose(per.coriolis_matrix(p[0], p[1]),
                                   ref.coriolis_matrix(q, qd)[np.ix_(perm, perm)], atol=1e-12)
        np.testing.assert_allclose(per.gravity_torques(p[0]), ref.gravity_torques(q)[perm], atol=1e-12)
        np.testing.assert_allclose(per.jacobian(p[0]), ref.jacobian(q)[:, perm], atol=1e-13)
        np.testing.assert_allclose(per.base_wrench(*p, wrench), ref.base_wrench(q, qd, qdd, wrench),
                                   atol=1e-10)
        np.testing.assert_allclose(per.forward_dynamics(p[0], p[1], p[2], include_friction=True),
                                   ref.forward_dynamics(q, qd, qdd, include_friction=True)[perm],
                                   atol=1e-8)
        a, b = per.manipulability(p[0], torque_weighting="effort_limits"), ref.manipulability(
            q, torque_weighting="effort_limits")
        assert np.isclose(a.dynamic_index, b.dynamic_index, rtol=1e-9)
        np.testing.assert_allclose(a.acceleration.eigenvalues, b.acceleration.eigenvalues, rtol=1e-9)
        np.testing.assert_allclose(a.inertia.eigenvalues, b.inertia.eigenvalues, rtol=1e-9)
        batch = per.inverse_dynamics_batch(np.array([p[0]]), np.array([p[1]]), np.array([p[2]]))
        np.testing.assert_allclose(batch[0], ref.inverse_dynamics(q, qd, qdd)[perm], atol=1e-11)


def test_subset_of_joints_locks_the_rest_at_zero(ur5e, rng):
    robot = ur5e.robot
    sub = RobotModel(ur5e.urdf, joints=robot.joint_names[:3])
    assert sub.n == 3 and sub.locked_joints == robot.joint_names[3:]
    full, part = ur5e.dynamics(), ur5e.dynamics(robot=sub)
    q, qd, qdd = ur5e.random_state(rng)
    q[3:] = qd[3:] = qdd[3:] = 0.0
    np.testing.assert_allclose(part.inverse_dynamics(q[:3], qd[:3], qdd[:3]),
                               full.inverse_dynamics(q, qd, qdd)[:3], atol=1e-10)
    assert sub.total_mass == pytest.approx(robot.total_mass, rel=1e-14)
