"""Coulomb sliding on one joint about a vertical axis (no gravity torque), closed forms.

Joint inertia I = Izz1 + m1 lc1² + Izz2 + m2 (l1 + lc2)² (the elbow locked
straight).  stick_slip is semi-implicit Euler with the friction of the
current direction, so with constant net torque the discrete solution is
v_k = a k h, q_k = a h² k (k + 1) / 2 exactly, a = (τ − Fc)/I; it differs
from ½ a t² by a h t / 2.
"""

from __future__ import annotations

import numpy as np

from armdyn_ros.core.simulation.simulator import EffortSchedule, SimulationRequest, Simulator

H = 1e-3
INERTIA = 1 / 24 + 2.0 * 0.25 ** 2 + 1 / 75 + 1.0 * 0.7 ** 2


def constant(tau: float) -> EffortSchedule:
    return EffortSchedule(np.array([0.0]), np.array([[tau]]))


def sign_changes(values: np.ndarray) -> int:
    signs = np.sign(values)
    signs = signs[signs != 0]
    return int(np.count_nonzero(np.diff(signs)))


def test_inertia_closed_form(one_joint):
    _, inertia = one_joint()
    assert abs(inertia - INERTIA) < 1e-12


def test_constant_torque_above_coulomb_accelerates_at_closed_form(one_joint):
    dyn, inertia = one_joint(coulomb=0.5)
    tau = 1.0  # 1.5 rad in 2 s: inside the joint limits
    result = Simulator(dyn).run(SimulationRequest([0.0], None, 2.0, H, efforts=constant(tau)))
    a = (tau - 0.5) / inertia
    k = np.arange(result.times.size)
    np.testing.assert_allclose(result.accelerations[:, 0], a, rtol=1e-12)
    np.testing.assert_allclose(result.velocities[:, 0], a * k * H, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(result.positions[:, 0], a * H * H * k * (k + 1) / 2, rtol=1e-9,
                               atol=1e-15)
    t = result.times
    assert np.abs(result.positions[:, 0] - 0.5 * a * t ** 2).max() <= a * H * t[-1] / 2 + 1e-12
    np.testing.assert_allclose(result.friction[:, 0], 0.5, rtol=1e-12)  # +Fc opposing +v


def test_torque_below_coulomb_does_not_move(one_joint):
    dyn, _ = one_joint(coulomb=0.5)
    result = Simulator(dyn).run(SimulationRequest([0.3], None, 2.0, H, efforts=constant(-0.49)))
    assert (result.positions == 0.3).all() and (result.velocities == 0.0).all()
    np.testing.assert_allclose(result.friction[:, 0], -0.49, rtol=1e-12)


def test_sliding_joint_stops_and_stays_stopped_without_chatter(one_joint):
    dyn, inertia = one_joint(coulomb=0.5)
    v0 = 2.0
    result = Simulator(dyn).run(SimulationRequest([0.0], [v0], 5.0, H))
    v = result.velocities[:, 0]
    t_stop = v0 * inertia / 0.5  # 2.748 s
    moving = result.times < t_stop - H
    np.testing.assert_allclose(v[moving], v0 - 0.5 / inertia * result.times[moving], rtol=0,
                               atol=1e-12)
    stopped = result.times > t_stop + H
    assert stopped.sum() > 2000
    assert (v[stopped] == 0.0).all()
    assert np.ptp(result.positions[stopped, 0]) == 0.0
    assert sign_changes(v) == 0
    first_rest = int(np.argmax(v == 0.0))
    assert (v[first_rest:] == 0.0).all()
    assert t_stop <= result.times[first_rest] <= t_stop + H * (1 + 1e-9)
    np.testing.assert_allclose(result.positions[-1, 0], v0 ** 2 * inertia / (2 * 0.5), rtol=1e-3)


def test_alternating_torque_sticks_at_each_reversal(one_joint):
    """Torque +1.0 / −0.6 N·m every 0.3 s, Fc = 0.5, Fs = 0.8: the push drives the joint
    forwards; the pull (|τ| < Fs) stops it and then holds it exactly at rest.  It
    never moves backwards, so the velocity never changes sign, and it breaks away
    again with the next push."""
    dyn, _ = one_joint(coulomb=0.5, static=0.8)
    times = np.arange(0.0, 3.0, 0.3)
    efforts = np.where(np.arange(times.size) % 2 == 0, 1.0, -0.6)[:, None]
    result = Simulator(dyn).run(SimulationRequest(
        [0.0], None, 3.0, H, efforts=EffortSchedule(times, efforts)))
    v = result.velocities[:, 0]
    assert (v >= 0.0).all() and sign_changes(v) == 0
    for start in times:
        phase = (result.times >= start) & (result.times < start + 0.3 - H / 2)
        if efforts[int(round(start / 0.3)), 0] > 0:
            assert (v[phase][1:] > 0.0).all()  # breaks away at once and keeps moving
        else:
            rest = phase & (v == 0.0)
            assert rest.sum() > 50  # stops, then stays exactly at rest
            assert np.ptp(result.positions[rest, 0]) == 0.0
            np.testing.assert_allclose(result.friction[rest, 0], -0.6, rtol=1e-12)


def test_rk4_with_smooth_friction_cannot_hold(one_joint):
    """Why stick_slip is the default: with τ below Fc, rk4 (F = Fc sign(q̇), sign(0) = 0)
    lets the joint creep, stick_slip holds it exactly."""
    dyn, _ = one_joint(coulomb=0.5)
    request = SimulationRequest([0.0], None, 2.0, H, "rk4", efforts=constant(0.3))
    creep = Simulator(dyn).run(request)
    assert np.abs(creep.positions[:, 0]).max() > 1e-7
    request.integrator = "stick_slip"
    held = Simulator(dyn).run(request)
    assert (held.positions == 0.0).all() and (held.velocities == 0.0).all()
