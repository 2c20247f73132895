"""Retiming (core ``dynamics.retime``) against closed forms and an independent phase-plane solution.

Every test also re-checks the returned samples with a fresh ``Dynamics``: the
guarantee is that every sample is within the scaled limits.
"""

from __future__ import annotations

import numpy as np
import pytest

from armdyn_ros.core import Dynamics, FrictionModel, Payload, RobotModel
from armdyn_ros.core.dynamics.retime import retime
from planning_models import pendulum_urdf, rotor_urdf


def within(robot: RobotModel, result, effort_scaling=1.0, velocity_scaling=1.0, payload=None,
           friction=None, gravity=(0.0, 0.0, -9.81)):
    """Each sample's torque by an independent Dynamics, within the scaled limits."""
    ref = Dynamics(robot, gravity=gravity, payload=payload,
                   friction=friction or FrictionModel.zeros(robot.n))
    tau = ref.inverse_dynamics_batch(result.positions, result.velocities, result.accelerations)
    np.testing.assert_allclose(tau, result.efforts, rtol=1e-9, atol=1e-9)
    assert (np.abs(tau) <= effort_scaling * robot.effort_limits + 1e-12).all()
    assert (np.abs(result.velocities) <= velocity_scaling * robot.velocity_limits + 1e-12).all()
    return tau


@pytest.mark.parametrize("theta,inertia,limit", [(1.0, 0.5, 2.0), (2.5, 0.2, 5.0)])
def test_rest_to_rest_under_a_torque_limit(theta, inertia, limit):
    """Bang-bang at the torque limit, no gravity torque: T = 2 sqrt(theta I / tau)."""
    robot = RobotModel(rotor_urdf(inertia=inertia, effort=limit))
    dyn = Dynamics(robot, friction=FrictionModel.zeros(1))
    result = retime(dyn, [[0.0], [theta]], sample_rate=500.0)
    expected = 2.0 * np.sqrt(theta * inertia / limit)
    assert result.duration == pytest.approx(expected, rel=2e-3)
    assert result.limiting_joint == "spin"
    assert result.peak_effort_ratio[0] == pytest.approx(1.0, abs=0.02)
    within(robot, result)
    assert result.positions[0, 0] == 0.0 and result.positions[-1, 0] == pytest.approx(theta)
    assert result.velocities[0, 0] == 0.0 and result.velocities[-1, 0] == pytest.approx(0.0, abs=1e-9)
    assert result.times[0] == 0.0 and result.times[-1] == pytest.approx(result.duration)
    np.testing.assert_allclose(np.diff(result.times)[:-1], 1.0 / 500.0, rtol=1e-9)


def test_effort_scaling_and_velocity_limit():
    """Half the torque: sqrt(2) x longer; a velocity limit v: T = theta/v + v I / tau."""
    theta, inertia, limit = 1.0, 0.5, 2.0
    robot = RobotModel(rotor_urdf(inertia=inertia, effort=limit))
    dyn = Dynamics(robot, friction=FrictionModel.zeros(1))
    half = retime(dyn, [[0.0], [theta]], effort_scaling=0.5, sample_rate=500.0)
    assert half.duration == pytest.approx(2.0 * np.sqrt(theta * inertia / (0.5 * limit)), rel=2e-3)
    within(robot, half, effort_scaling=0.5)
    slow = RobotModel(rotor_urdf(inertia=inertia, effort=limit, velocity=1.0))
    result = retime(Dynamics(slow, friction=FrictionModel.zeros(1)), [[0.0], [theta]],
                    velocity_scaling=0.8, sample_rate=500.0)
    v = 0.8
    assert result.duration == pytest.approx(theta / v + v * inertia / limit, rel=3e-3)
    within(slow, result, velocity_scaling=0.8)
    accel = retime(dyn, [[0.0], [theta]], acceleration_limits=[1.0], sample_rate=500.0)
    assert accel.duration == pytest.approx(2.0 * np.sqrt(theta / 1.0), rel=2e-3)
    assert (np.abs(accel.accelerations) <= 1.0 + 1e-12).all()


def phase_plane_time(theta0, theta1, inertia, gravity_torque, limit, points=200_001):
    """Time-optimal rest-to-rest time of one joint by integrating the two extremal curves.

    x = θ̇²: accelerating dx/dθ = 2(τmax − G)/I from θ0, decelerating back from θ1
    with 2(τmax + G)/I; the optimum is their minimum (one switch), and the time of
    each small step with x linear in θ is 2Δθ/(√x₀ + √x₁).
    """
    th = np.linspace(theta0, theta1, points)
    g = gravity_torque(th)
    acc, dec = (limit - g) / inertia, (limit + g) / inertia
    assert (acc > 0).all() and (dec > 0).all()
    step = np.diff(th)
    forward = np.concatenate([[0.0], np.cumsum(step * (acc[1:] + acc[:-1]))])
    backward = np.concatenate([np.cumsum((step * (dec[1:] + dec[:-1]))[::-1])[::-1], [0.0]])
    root = np.sqrt(np.minimum(forward, backward))
    return float(np.sum(2.0 * step / (root[1:] + root[:-1])))


def test_pendulum_under_gravity():
    m, l, i0, limit = 1.0, 0.5, 0.01, 8.0
    robot = RobotModel(pendulum_urdf(m, l, i0, effort=limit))
    dyn = Dynamics(robot, friction=FrictionModel.zeros(1))
    q = np.linspace(-0.5, 1.2, 7)
    # the closed form of the gravity torque is the model's
    np.testing.assert_allclose([dyn.gravity_torques([x])[0] for x in q],
                               -m * 9.81 * l * np.cos(q), rtol=1e-12)
    expected = phase_plane_time(-0.5, 1.2, m * l * l + i0,
                                lambda th: -m * 9.81 * l * np.cos(th), limit)
    result = retime(dyn, [[-0.5], [1.2]], sample_rate=1000.0, grid_points=801)
    assert result.duration == pytest.approx(expected, rel=3e-3)
    within(robot, result)
    assert result.peak_effort_ratio[0] > 0.98


def test_pendulum_that_gravity_alone_overloads_is_refused():
    robot = RobotModel(pendulum_urdf(1.0, 0.5, 0.01, effort=4.0))   # m g l = 4.905 N m > 4
    dyn = Dynamics(robot, friction=FrictionModel.zeros(1))
    with pytest.raises(ValueError, match=r"path\.points\[1\].*joint swing"):
        retime(dyn, [[1.5], [0.0], [-1.5]])
    # held near vertical it is fine, and effort_scaling makes the same pose too heavy
    retime(dyn, [[1.3], [1.5]])
    with pytest.raises(ValueError, match=r"path\.points\[0\].*effort_scaling"):
        retime(dyn, [[1.0], [1.5]], effort_scaling=0.5)


def test_friction_is_part_of_the_guarantee():
    """Viscous and Coulomb friction on the rotor: every sample within the limit."""
    robot = RobotModel(rotor_urdf(inertia=0.5, effort=2.0, damping=0.8, friction=0.2))
    friction = FrictionModel([0.8], [0.2])
    dyn = Dynamics(robot, friction=friction)
    result = retime(dyn, [[0.0], [1.0], [3.0]], sample_rate=200.0)
    within(robot, result, friction=friction)
    no_friction = retime(dyn, [[0.0], [1.0], [3.0]], include_friction=False, sample_rate=200.0)
    assert result.duration > no_friction.duration


def test_panda_with_payload_multi_waypoint(panda):
    payload = Payload(3.0, (0.0, 0.0, 0.05))
    dyn = panda.dynamics(friction=True, payload=payload)
    path = np.array([[0.0, -0.5, 0.0, -2.0, 0.0, 1.5, 0.8],
                     [0.8, 0.3, 0.2, -1.2, 0.3, 1.8, 0.8],
                     [1.5, 0.0, 0.0, -1.8, 0.0, 2.2, 0.8],
                     [0.5, 0.6, -0.4, -1.0, 0.5, 1.2, 0.0]])
    result = retime(dyn, path, effort_scaling=0.9)
    within(panda.robot, result, effort_scaling=0.9, payload=payload,
           friction=panda.friction(), gravity=panda.gravity)
    assert result.peak_effort_ratio.max() <= 1.0
    assert result.peak_effort_ratio.max() > 0.95   # time-optimal: some joint at its limit
    assert result.limiting_joint == panda.robot.joint_names[int(np.argmax(result.peak_effort_ratio))]
    # the samples pass through every waypoint, in order
    for waypoint in path:
        assert np.min(np.linalg.norm(result.positions - waypoint, axis=1)) < 0.05


@pytest.mark.parametrize("kwargs,field", [
    ({"effort_scaling": 0.0}, "effort_scaling"), ({"velocity_scaling": 1.5}, "velocity_scaling"),
    ({"sample_rate": -1.0}, "sample_rate"), ({"acceleration_limits": [1.0, 2.0]}, "acceleration_limits"),
    ({"acceleration_limits": [-1.0]}, "acceleration_limits"), ({"max_points": 3}, "sample_rate")])
def test_bad_arguments_name_the_field(kwargs, field):
    robot = RobotModel(rotor_urdf())
    dyn = Dynamics(robot, friction=FrictionModel.zeros(1))
    with pytest.raises(ValueError, match=field):
        retime(dyn, [[0.0], [1.0]], **kwargs)


def test_bad_paths_are_refused():
    robot = RobotModel(rotor_urdf())
    dyn = Dynamics(robot, friction=FrictionModel.zeros(1))
    with pytest.raises(ValueError, match="do not move"):
        retime(dyn, [[1.0], [1.0]])
    with pytest.raises(ValueError, match=r"path\.points\[1\].*outside its limits"):
        retime(dyn, [[0.0], [11.0]])
    with pytest.raises(ValueError, match=r"path\.points"):
        retime(dyn, [[0.0], [np.nan]])
    # the spline through 9.9, 9.99, 0 (limits ±10) turns back: it overshoots to 11.2
    with pytest.raises(ValueError, match=r"joint spin between path\.points\[[01]\] and \[[12]\]"):
        retime(dyn, [[9.9], [9.99], [0.0]])
    retime(dyn, [[9.0], [5.0], [0.0]])     # monotonic: no overshoot
