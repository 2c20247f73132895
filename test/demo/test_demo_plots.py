"""The demo's figures and the numbers behind them, from core computations only (no ROS).

Each figure must be a real picture: a PNG over 10 kB, of the expected size
in pixels, not blank (pixel variance from matplotlib.image.imread).  The
data behind each is checked against an identity or a closed form: the parts
of τ sum to inverse dynamics, the estimated q̈ of a known velocity ramp, the
stick-slip breakaway time of a sine torque against a known static friction,
the at-rest base force, the reference's derivatives and limits.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from matplotlib.image import imread

from armdyn_ros.demo import plots
from armdyn_ros.demo.demo import MOTIONS, ComputedTorque, Reference


@pytest.fixture(scope="module")
def ur5e() -> plots.Bundled:
    return plots.load_bundled("ur5e")


@pytest.fixture(scope="module")
def trajectory(ur5e):
    """The demo's reference motion of the UR5e, 3 s at 500 Hz: (t, q, q̇, q̈ estimated as the node does)."""
    robot = ur5e.robot
    motion = MOTIONS["ur5e"]
    ref = Reference(motion.start, motion, robot.lower_limits, robot.upper_limits, ramp=1.0)
    t = np.arange(0.0, 3.0, 0.002)
    q, qd, _ = (np.array(x) for x in zip(*(ref.sample(x) for x in t)))
    qdd = plots.estimate_accelerations(100.0 + t, qd, 20.0)
    return t, q, qd, qdd


def check_png(path, width: int, height: int) -> None:
    """A non-trivial PNG of width × height pixels."""
    assert path.is_file()
    assert path.stat().st_size > 10_000, f"{path.name}: only {path.stat().st_size} bytes"
    image = imread(str(path))
    assert image.shape[:2] == (height, width), f"{path.name}: {image.shape}"
    gray = image[..., :3].mean(axis=2)
    assert gray.var() > 1e-3, f"{path.name}: (nearly) blank image"
    assert np.mean(gray < 0.5) > 0.005, f"{path.name}: almost no dark pixels (no lines or text)"


def pinocchio_terms(robot, gravity, q, qd, qdd):
    """(M q̈, C q̇, G) at one state from Pinocchio's crba, computeCoriolisMatrix and
    computeGeneralizedGravity on a copy of the model (model order, N·m)."""
    model = pin.Model(robot.model)
    model.gravity = pin.Motion(robot.base_placement.rotation @ np.asarray(gravity), np.zeros(3))
    data = model.createData()
    x, v, a = robot.configuration(q), robot.to_pin_v(qd), robot.to_pin_v(qdd)
    mass = pin.crba(model, data, x)
    mass = np.triu(mass) + np.triu(mass, 1).T
    coriolis = pin.computeCoriolisMatrix(model, data, x, v)
    return (robot.from_pin_v(mass @ a), robot.from_pin_v(coriolis @ v),
            robot.from_pin_v(pin.computeGeneralizedGravity(model, data, x)))


def test_torque_parts_are_pinocchios_terms_and_figure(ur5e, trajectory, tmp_path):
    t, q, qd, qdd = trajectory
    dyn = ur5e.dynamics
    parts = plots.torque_parts(dyn, q, qd, qdd)
    for k in range(0, len(t), 50):
        inertial, coriolis, gravity = pinocchio_terms(ur5e.robot, dyn.gravity, q[k], qd[k], qdd[k])
        np.testing.assert_allclose(parts["inertial"][k], inertial, atol=1e-9)
        np.testing.assert_allclose(parts["coriolis"][k], coriolis, atol=1e-9)
        np.testing.assert_allclose(parts["gravity"][k], gravity, atol=1e-9)
        np.testing.assert_allclose(parts["friction"][k], dyn.friction.torque(qd[k], qdd[k]), atol=1e-12)
        np.testing.assert_allclose(parts["total"][k], inertial + coriolis + gravity
                                   + dyn.friction.torque(qd[k], qdd[k]), atol=1e-9)
    assert np.abs(parts["friction"]).max() > 1.0          # the YAML friction is in it
    path = plots.torque_parts_figure(tmp_path / "joint_torques.png", t, parts,
                                     ur5e.robot.joint_names, t[::3], parts["total"][::3],
                                     note="test")
    check_png(path, 1320, int(round((2.3 * 3 + 1.2) * plots.DPI)))


def test_estimated_accelerations_of_a_velocity_ramp():
    """q̇ = a·t: after the filter settles (τ = 1/(2π·20 Hz) ≈ 8 ms) q̈ = a; the first sample is 0."""
    t = np.arange(0.0, 0.5, 0.002) + 10.0
    slopes = np.array([2.0, -0.5, 0.0])
    qdd = plots.estimate_accelerations(t, np.outer(t - 10.0, slopes), 20.0)
    np.testing.assert_array_equal(qdd[0], 0.0)
    np.testing.assert_allclose(qdd[-1], slopes, rtol=1e-9, atol=1e-12)


def test_base_wrench_at_rest_and_figure(ur5e, trajectory, tmp_path):
    t, q, qd, qdd = trajectory
    dyn, robot = ur5e.dynamics, ur5e.robot
    rest = dyn.base_wrench(q[0])
    np.testing.assert_allclose(rest[:3], robot.total_mass * dyn.gravity, atol=1e-9)
    wrench = np.array([dyn.base_wrench(a, b, c) for a, b, c in zip(q[::5], qd[::5], qdd[::5])])
    assert np.abs(wrench[:, :3] - rest[:3]).max() > 1.0      # the motion shows in the force
    path = plots.base_wrench_figure(tmp_path / "base_wrench.png", t[::5], wrench,
                                    robot.total_mass, dyn.gravity, robot.base_frame)
    check_png(path, 1320, int(round(7.6 * plots.DPI)))


def test_manipulability_figure(ur5e, trajectory, tmp_path):
    t, q, _, _ = trajectory
    res = [ur5e.dynamics.manipulability(x) for x in q[::50]]
    kin = np.array([r.kinematic_index for r in res])
    dyn = np.array([r.dynamic_index for r in res])
    # the start pose (arm straight up) is singular, the motion is not
    assert kin[0] < 1e-6 and kin[-1] > 0.05
    path = plots.manipulability_figure(tmp_path / "manipulability.png", t[::50], kin, dyn,
                                       np.array([r.near_singular for r in res]))
    check_png(path, 1320, int(round(5.6 * plots.DPI)))


def test_joint_origins_and_ellipsoids_figure(ur5e, trajectory, tmp_path):
    _, q, _, _ = trajectory
    dyn = ur5e.dynamics
    arm = plots.joint_origins(dyn, q[-1])
    assert arm.shape == (ur5e.robot.n + 2, 3)
    np.testing.assert_allclose(arm[0], 0.0)
    np.testing.assert_allclose(arm[-1], dyn.frame_pose(q[-1])[0])
    # the UR5e base to shoulder offset of its URDF (0.1625 m up)
    np.testing.assert_allclose(arm[1], [0.0, 0.0, 0.1625], atol=1e-9)
    path = plots.ellipsoids_figure(tmp_path / "ellipsoids.png", dyn, [q[600], q[1000], q[-1]],
                                   ["a", "b", "c"])
    check_png(path, 1320, int(round(10.2 * plots.DPI)))


def test_stick_slip_breakaway_and_figure(ur5e, tmp_path):
    """Sine torque A sin(2π f t) on the pan joint (vertical axis, gravity compensated).

    While every joint is stuck the pan joint breaks away when |τ| first
    exceeds its breakaway friction Fs: t = asin(Fs/A)/(2π f); before that its
    velocity is exactly 0.0 and the friction torque equals the input.
    """
    amplitude, frequency = 6.5, 0.3
    center = np.array(MOTIONS["ur5e"].center)
    sim = plots.stick_slip_simulation(ur5e, "shoulder_pan_joint", amplitude, frequency, 5.0,
                                      center)
    j = 0
    fs = float(ur5e.dynamics.friction.breakaway[j])
    intervals = plots.stuck_intervals(sim.times, sim.velocities[:, j])
    assert len(intervals) >= 3                               # stick, slip, stick, slip, stick
    expected = math.asin(fs / amplitude) / (2 * math.pi * frequency)
    assert intervals[0][0] == 0.0
    assert abs(intervals[0][1] - expected) < 0.004           # input held over 2 ms, 1 ms steps
    stuck = sim.velocities[:, j] == 0.0
    held = np.flatnonzero(stuck[:-1] & stuck[1:])            # the step from this sample stays stuck
    assert np.all(np.abs(sim.friction[held, j]) <= fs + 1e-9)
    first = sim.times < intervals[0][1]
    np.testing.assert_allclose(sim.friction[first, j], sim.motor_efforts[first, j], atol=1e-9)
    np.testing.assert_array_equal(sim.velocities[:, 1:], 0.0)   # the others stay stuck
    path = plots.stick_slip_figure(tmp_path / "stick_slip.png", sim, ur5e.robot.joint_names,
                                   "shoulder_pan_joint", ur5e.dynamics.friction, "UR5e")
    check_png(path, 1320, int(round(7.4 * plots.DPI)))


def test_friction_curves_figure(tmp_path):
    path = plots.friction_curves_figure(tmp_path / "friction.png")
    check_png(path, int(round(8.5 * plots.DPI)), int(round(5.2 * plots.DPI)))


@pytest.mark.parametrize("name", sorted(MOTIONS))
def test_reference_stays_in_limits_and_is_consistent(name):
    """qr within the limits, at rest at the start, q̇r and q̈r the derivatives of qr."""
    bundled = plots.load_bundled(name)
    robot = bundled.robot
    motion = MOTIONS[name]
    ref = Reference(motion.start, motion, robot.lower_limits, robot.upper_limits, ramp=1.5)
    t = np.linspace(-0.5, 20.0, 4001)
    q = np.array([ref.sample(x)[0] for x in t])
    assert np.all(q >= robot.lower_limits) and np.all(q <= robot.upper_limits)
    q0, qd0, qdd0 = ref.sample(0.0)
    np.testing.assert_array_equal(q0, motion.start)
    np.testing.assert_array_equal(qd0, 0.0)
    h = 1e-6
    for x in (0.3, 1.2, 1.5, 4.7):
        qm, qdm, _ = ref.sample(x - h)
        qp, qdp, _ = ref.sample(x + h)
        _, qd, qdd = ref.sample(x)
        np.testing.assert_allclose((qp - qm) / (2 * h), qd, atol=1e-6)
        np.testing.assert_allclose((qdp - qdm) / (2 * h), qdd, atol=1e-5)
    # the start pose needs little torque: the arm rests there before the controller runs
    g = bundled.dynamics.gravity_torques(np.array(motion.start))
    assert np.abs(g).max() < 2.0


def test_computed_torque_on_the_reference_is_inverse_dynamics(ur5e):
    """With q = qr and q̇ = q̇r the law gives M q̈r + C q̇r + G + F(q̇r): the exact feed-forward."""
    dyn = ur5e.dynamics
    law = ComputedTorque(dyn)
    motion = MOTIONS["ur5e"]
    ref = Reference(motion.start, motion, ur5e.robot.lower_limits, ur5e.robot.upper_limits, 1.0)
    for x in (0.4, 2.0, 3.3):
        qr, qdr, qddr = ref.sample(x)
        np.testing.assert_allclose(law(qr, qdr, qr, qdr, qddr),
                                   dyn.inverse_dynamics(qr, qdr, qddr), atol=1e-9)
        # an error of 1 mrad on the elbow adds M(q)[:, elbow]·Kp·0.001
        q = qr.copy()
        q[2] -= 1e-3
        delta = law(q, qdr, qr, qdr, qddr) - law(qr, qdr, qr, qdr, qddr)
        expected = dyn.mass_matrix(q) @ (law.kp * (qr - q)) + (
            dyn.inverse_dynamics(q, qdr, qddr, include_friction=False)
            - dyn.inverse_dynamics(qr, qdr, qddr, include_friction=False))
        np.testing.assert_allclose(delta, expected, atol=1e-7)
