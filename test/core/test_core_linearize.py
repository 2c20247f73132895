"""Linearized dynamics (core ``dynamics.linearize``) against the pendulum's closed form and
central finite differences of the forward and inverse dynamics on the bundled robots."""

from __future__ import annotations

import numpy as np
import pytest

from armdyn_ros.core import Dynamics, FrictionModel, Payload, RobotModel
import pinocchio as pin

from armdyn_ros.core.dynamics.linearize import friction_slope, linearize
from planning_models import assert_close, central, pendulum_urdf

PAYLOAD = Payload(2.0, (0.01, -0.02, 0.05), (0.004, 0.0, 0.0, 0.005, 0.0, 0.003))


def test_pendulum_closed_form():
    m, l, i0, b = 1.5, 0.4, 0.02, 0.3
    robot = RobotModel(pendulum_urdf(m, l, i0, damping=b))
    dyn = Dynamics(robot, friction=FrictionModel([b], [0.0]))
    inertia = m * l * l + i0
    h = 0.002
    for theta, omega, tau in [(0.3, 1.2, 0.5), (-1.1, -0.4, -2.0), (2.0, 0.7, 0.0)]:
        lin = linearize(dyn, [theta], [omega], [tau], h)
        a21 = -m * 9.81 * l * np.sin(theta) / inertia    # θ̈ = (τ + m g l cos θ − b θ̇)/I
        a22 = -b / inertia
        np.testing.assert_allclose(lin.a_continuous, [[0.0, 1.0], [a21, a22]], rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(lin.b_continuous, [[0.0], [1.0 / inertia]], rtol=1e-10)
        np.testing.assert_allclose(lin.qdd, [(tau + m * 9.81 * l * np.cos(theta) - b * omega) / inertia],
                                   rtol=1e-10)
        # semi-implicit Euler: v+ = v + h a, q+ = q + h v+
        np.testing.assert_allclose(lin.a_discrete, [[1 + h * h * a21, h * (1 + h * a22)],
                                                    [h * a21, 1 + h * a22]], rtol=1e-10)
        np.testing.assert_allclose(lin.b_discrete, [[h * h / inertia], [h / inertia]], rtol=1e-10)
        # τ = I θ̈ − m g l cos θ + b θ̇
        np.testing.assert_allclose(lin.dtau_dq, [[m * 9.81 * l * np.sin(theta)]], rtol=1e-10)
        np.testing.assert_allclose(lin.dtau_dqd, [[b]], rtol=1e-10)
        assert lin.joints_at_zero_velocity == []


@pytest.mark.parametrize("name", ["planar", "ur5e", "panda"])
def test_against_finite_differences(name, rng, request):
    bundled = request.getfixturevalue(name)
    robot = bundled.robot
    n = robot.n
    # viscous and Stribeck friction as well as the YAML's, and a payload
    base = bundled.friction()
    friction = FrictionModel(base.viscous + 0.3, base.coulomb + 0.2, base.breakaway + 0.4,
                             np.full(n, 0.5))
    dyn = Dynamics(robot, gravity=bundled.gravity, payload=PAYLOAD, friction=friction)
    for _ in range(3):
        q, qd, _ = bundled.random_state(rng)
        qd = qd + np.sign(qd) * 0.2   # away from zero velocity
        tau = rng.uniform(-5.0, 5.0, n)
        lin = linearize(dyn, q, qd, tau, 0.001)

        def accel(x):
            return dyn.forward_dynamics(x[:n], x[n:], tau, include_friction=True)

        x0 = np.concatenate([q, qd])
        fd = central(accel, x0, 1e-4)
        assert_close(lin.a_continuous[n:], fd)
        np.testing.assert_array_equal(lin.a_continuous[:n], np.hstack([np.zeros((n, n)), np.eye(n)]))
        assert_close(lin.b_continuous[n:], central(lambda t: dyn.forward_dynamics(q, qd, t, include_friction=True),
                                            tau, 1e-2))
        qdd = accel(x0)
        np.testing.assert_allclose(lin.qdd, qdd, rtol=1e-9, atol=1e-9)
        # ∂q̈/∂τ = M⁻¹, whole (both triangles)
        np.testing.assert_allclose(lin.b_continuous[n:] @ dyn.mass_matrix(q), np.eye(n), atol=1e-9)

        def inverse(x):
            return dyn.inverse_dynamics(x[:n], x[n:], qdd)

        fd_inv = central(inverse, x0, 1e-4)
        assert_close(lin.dtau_dq, fd_inv[:, :n])
        assert_close(lin.dtau_dqd, fd_inv[:, n:])
        # and Pinocchio's own RNEA derivatives (the answer comes from ABA's: −M ∂a/∂x)
        model, data = dyn.context(True, True)
        dq, dv, _ = pin.computeRNEADerivatives(model, data, robot.configuration(q), qd, qdd)
        assert_close(lin.dtau_dq, np.array(dq), rel=1e-9)
        assert_close(lin.dtau_dqd - np.diag(friction_slope(friction, qd)), np.array(dv), rel=1e-9)
        assert lin.joints_at_zero_velocity == []


def test_discrete_matrices_are_the_euler_step(panda, rng):
    """FD of one semi-implicit Euler step x+ = (q + h v+, v+), v+ = v + h a(q, v, τ)."""
    dyn = panda.dynamics(friction=True, payload=PAYLOAD)
    n = panda.robot.n
    q, qd, _ = panda.random_state(rng)
    qd = qd + np.sign(qd) * 0.2
    tau = rng.uniform(-5.0, 5.0, n)
    h = 0.01
    lin = linearize(dyn, q, qd, tau, h)

    def step(x):
        v = x[n:] + h * dyn.forward_dynamics(x[:n], x[n:], tau, include_friction=True)
        return np.concatenate([x[:n] + h * v, v])

    assert_close(lin.a_discrete, central(step, np.concatenate([q, qd]), 1e-4))

    def step_u(u):
        v = qd + h * dyn.forward_dynamics(q, qd, u, include_friction=True)
        return np.concatenate([q + h * v, v])

    assert_close(lin.b_discrete, central(step_u, tau, 1e-2))


def test_zero_velocity_joints_are_listed(panda):
    dyn = panda.dynamics(friction=True)
    n = panda.robot.n
    qd = np.full(n, 0.3)
    qd[[1, 4]] = 0.0
    lin = linearize(dyn, np.zeros(n), qd, np.zeros(n), 0.001)
    assert lin.joints_at_zero_velocity == [panda.robot.joint_names[1], panda.robot.joint_names[4]]
    # away from zero the Coulomb level has no slope: dtau/dqd is RNEA's alone (panda: viscous 0)
    plain = linearize(dyn, np.zeros(n), qd, np.zeros(n), 0.001, include_friction=False)
    np.testing.assert_allclose(lin.dtau_dqd, plain.dtau_dqd, atol=1e-12)


def test_payload_switch_changes_the_inertia(panda):
    heavy = panda.dynamics(payload=Payload(3.0, (0.0, 0.0, 0.1)))
    n = panda.robot.n
    q = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.7])
    with_payload = linearize(heavy, q, np.zeros(n), np.zeros(n), 0.001)
    without = linearize(heavy, q, np.zeros(n), np.zeros(n), 0.001, include_payload=False)
    np.testing.assert_allclose(np.linalg.inv(with_payload.b_continuous[n:]), heavy.mass_matrix(q),
                               rtol=1e-9, atol=1e-9)
    assert not np.allclose(with_payload.b_continuous, without.b_continuous)


@pytest.mark.parametrize("args,field", [
    (dict(positions=[0.0]), "position"), (dict(time_step=0.0), "time_step"),
    (dict(torques=[np.nan] * 7), "effort"), (dict(velocities=[1.0, 2.0]), "velocity")])
def test_bad_input_names_the_field(panda, args, field):
    n = panda.robot.n
    kwargs = dict(positions=np.zeros(n), velocities=np.zeros(n), torques=np.zeros(n), time_step=0.001)
    kwargs.update(args)
    with pytest.raises(ValueError, match=field):
        linearize(panda.dynamics(), **kwargs)


@pytest.mark.parametrize("name", ["ur5e", "panda"])
def test_rnea_differences_equal_the_aba_derivatives(name, rng, request):
    """The fallback for models ABA's derivatives refuse (mimic joints) gives the same."""
    from armdyn_ros.core.dynamics.linearize import rnea_differences
    bundled = request.getfixturevalue(name)
    robot = bundled.robot
    dyn = bundled.dynamics(payload=PAYLOAD)
    model, data = dyn.context(True, True)
    q, qd, _ = bundled.random_state(rng)
    tau = rng.uniform(-5.0, 5.0, robot.n)
    da_dq, da_dv, m_inv, qdd = rnea_differences(robot, model, data, q, qd, tau)
    ref = [np.array(x) for x in pin.computeABADerivatives(model, data, robot.configuration(q), qd, tau)]
    assert_close(da_dq, ref[0], rel=1e-7)
    assert_close(da_dv, ref[1], rel=1e-7)
    assert_close(m_inv, ref[2], rel=1e-10)
    np.testing.assert_allclose(qdd, data.ddq, rtol=1e-9, atol=1e-9)
