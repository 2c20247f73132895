"""The generalized-momentum observer (``core.estimation.observer``) against closed forms.

Truths that do not come from the observer's code:

* the two-link arm held still (q̇ = 0) under a wrench w at the tool: the
  motors measure τ_meas = G(q) − τ_ext with G and τ_ext = Jᵀw in the
  closed forms of the URDF header (test_core_planar), so r must follow
  ṙ = K(τ_ext − r): r(t) = (1 − e^{−Kt}) τ_ext;
* a free motion simulated by the core ``Simulator`` (rk4, no contact):
  τ_ext = 0, and the discretisation error is bounded by the trapezoid's,
  |r| ≤ Δt²/12·max|p⃛| with p = M(q)q̇ from the closed-form M;
* streaming and batch give the same numbers; reset rules give r = 0, never a spike.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from armdyn_ros.core import FrictionModel
from armdyn_ros.core.estimation.observer import MeasuredEffort, MomentumObserver, observe_batch
from armdyn_ros.core.simulation.simulator import EffortSchedule, SimulationRequest, Simulator
from test_core_planar import gravity, jacobian_2x2, mass

T0 = 100.0      # stamps start here (a stamp <= 0 is "unset")


def planar_external_torque(q, wrench):
    """τ_ext = Jᵀw (closed form) for w = [fx, fy, 0, 0, 0, mz] at the tool, in tool axes."""
    angle = q[0] + q[1]
    rot = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    force_base = rot @ np.asarray(wrench[:2])
    return jacobian_2x2(q).T @ force_base + wrench[5]


def held_still(planar, gain, tau_ext_of_t, times, q):
    dyn = planar.dynamics()
    obs = MomentumObserver(dyn, gain)
    out = []
    for t in times:
        out.append(obs.update(t, q, np.zeros(2), gravity(q) - tau_ext_of_t(t)).copy())
    return np.array(out)


@pytest.mark.parametrize("gain", [50.0, 10.0, [20.0, 80.0]])
def test_constant_external_torque_first_order_response(planar, gain):
    q = np.array([0.4, -0.9])
    tau_ext = planar_external_torque(q, [3.0, -2.0, 0.0, 0.0, 0.0, 0.4])
    dt = 0.5e-3                       # 1/K is a whole number of samples for every K here
    times = T0 + dt * np.arange(6001)
    r = held_still(planar, gain, lambda t: tau_ext, times, q)
    k = np.broadcast_to(np.asarray(gain, dtype=float), (2,))
    elapsed = times - times[0]
    assert not r[0].any()                                   # first message: r = 0
    for j in range(2):
        at = int(round(1.0 / k[j] / dt))                     # the sample at t = 1/K
        assert r[at, j] / tau_ext[j] == pytest.approx(1 - math.exp(-1), rel=0.02)
        np.testing.assert_allclose(r[:, j], (1 - np.exp(-k[j] * elapsed)) * tau_ext[j],
                                   rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(r[-1], tau_ext, rtol=1e-6)   # converged (t = 3 s ≥ 30/K)


def test_jittered_stamps_follow_the_same_exponential(planar, rng):
    """Δt from the stamps: the exact discretisation holds for uneven intervals."""
    q = np.array([1.1, 0.3])
    tau_ext = planar_external_torque(q, [0.0, 5.0, 0.0, 0.0, 0.0, 0.0])
    times = T0 + np.cumsum(rng.uniform(0.2e-3, 3e-3, 800))
    r = held_still(planar, 40.0, lambda t: tau_ext, times, q)
    np.testing.assert_allclose(r, (1 - np.exp(-40.0 * (times - times[0])))[:, None] * tau_ext,
                               rtol=1e-9, atol=1e-12)


def test_step_at_the_tool_converges_to_jt_w(planar):
    """A push appearing between two samples: r is the step response from the interval's middle.

    The trapezoid takes τ_meas as linear between samples, so the push that
    shows first at sample t_on counts from t_on − Δt/2 on average; after t_on
    the response differs from the continuous step response from there by
    O((KΔt)²/8)·|τ_ext| (bounded here by (KΔt)²·|τ_ext|).
    """
    q = np.array([-0.3, 1.2])
    wrench = [1.5, 4.0, 0.0, 0.0, 0.0, -0.3]
    tau_ext = planar_external_torque(q, wrench)
    step, gain, dt = T0 + 0.2, 50.0, 1e-3
    times = T0 + dt * np.arange(1001)
    r = held_still(planar, gain, lambda t: tau_ext if t >= step else np.zeros(2), times, q)
    before = times < step
    assert np.abs(r[before]).max() < 1e-12
    t_on = times[np.argmax(~before)]          # first sample with the push
    after = times >= t_on
    expect = (1 - np.exp(-gain * (times[after] - (t_on - dt / 2))))[:, None] * tau_ext
    np.testing.assert_allclose(r[after], expect, rtol=0,
                               atol=(gain * dt) ** 2 * np.abs(tau_ext).max())
    np.testing.assert_allclose(r[-1], tau_ext, rtol=1e-6)
    assert np.all(np.diff(r[:, 0]) * np.sign(tau_ext[0]) >= -1e-15)   # no overshoot, monotone


def planar_momentum(q, qd):
    return np.array([mass(qi) @ vi for qi, vi in zip(q, qd)])


@pytest.mark.parametrize("viscous", [0.0, 0.4])
def test_free_motion_gives_no_external_torque(planar, viscous):
    """A swinging arm, no contact: r ≈ 0 within the trapezoid bound Δt²/12·max|p⃛|.

    With viscous friction the simulator realises F = b q̇ (rk4: F(q̇) smooth) and
    the observer must subtract the same F: a sign error would show as ≈ b q̇.
    """
    friction = FrictionModel([viscous] * 2, [0.0] * 2)
    dyn = planar.dynamics()
    dyn.configure(friction=friction)
    request = SimulationRequest(positions=np.array([-1.2, 0.8]), velocities=np.array([1.5, 1.0]),
                                duration=2.0, time_step=1e-4, integrator="rk4",
                                efforts=EffortSchedule(np.array([0.0]), np.array([[0.5, -0.2]])),
                                include_friction=True, output_rate=1000.0)
    sim = Simulator(dyn).run(request)
    assert np.abs(sim.positions).max() < 3.14159 - 0.5      # no joint stop (an impulse) hit
    dt = 1e-3
    np.testing.assert_allclose(np.diff(sim.times), dt, rtol=1e-9)
    r = observe_batch(dyn, T0 + sim.times, sim.positions, sim.velocities, sim.motor_efforts, 50.0)
    p = planar_momentum(sim.positions, sim.velocities)
    jerk = np.abs(np.diff(p, n=3, axis=0)).max() / dt ** 3          # max |p⃛| on the samples
    bound = 2.0 * dt ** 2 / 12.0 * jerk + 1e-9                       # factor 2: sampled max
    assert np.abs(r).max() <= bound
    assert bound < 0.02                                              # and it is small
    if viscous:
        assert np.abs(viscous * sim.velocities).max() > 20 * bound   # F would be visible


def test_batch_equals_streaming_with_resets(panda, rng):
    dyn = panda.dynamics(friction=True)
    k, dt = 600, 1e-3
    times = T0 + dt * np.arange(k)
    times[150] = times[149]                 # stamp not after the previous
    times[300:] += 0.25                     # a gap > 0.1 s
    times[400] = times[399] - 0.01          # backwards
    times[450] = 0.0                        # unset stamp
    q0, _, _ = panda.random_state(rng)
    amp, omega = rng.uniform(0.1, 0.4, 7), rng.uniform(1, 5, 7)
    q = q0 + amp * np.sin(omega * times[:, None])
    qd = amp * omega * np.cos(omega * times[:, None])
    qd[200:210, 3] = 0.0                    # a joint exactly at rest
    tau = dyn.gravity_torques(q[0]) + rng.normal(0, 2.0, (k, 7))
    for gain in (25.0, np.linspace(5.0, 60.0, 7)):
        batch = observe_batch(dyn, times, q, qd, tau, gain)
        obs = MomentumObserver(dyn, gain)
        stream = np.array([obs.update(times[i], q[i], qd[i], tau[i]).copy() for i in range(k)])
        assert np.abs(batch - stream).max() <= 1e-12 * max(1.0, np.abs(stream).max())
        for i in (0, 150, 300, 400, 450, 451):
            assert not stream[i].any()
        assert np.abs(stream[[1, 151, 301, 401, 452]]).max() > 0   # ... and start again


def test_resets_give_no_spike_during_motion(planar):
    """Dropped samples, a repeated and an out-of-order message during a fast swing: no spike.

    Without re-initialising at the current momentum, the jump of p over the
    gap (≈ 1 kg·m²/s here) would show as r ≈ K·Δp, tens of N·m.  After the
    out-of-order (older) message the observer restarts there and integrates to
    the next message over the longer interval, which is consistent data.
    """
    dyn = planar.dynamics()
    request = SimulationRequest(positions=np.array([-1.2, 0.8]), velocities=np.array([1.5, 1.0]),
                                duration=1.5, time_step=1e-4, integrator="rk4", output_rate=1000.0)
    sim = Simulator(dyn).run(request)
    assert np.abs(sim.positions).max() < 3.14159 - 0.5      # no joint stop (an impulse) hit
    times = T0 + sim.times
    index = list(range(400)) + list(range(600, 900)) + [899] + list(range(900, 1200)) \
        + [1195] + list(range(1200, times.size))
    index = np.array(index)      # a gap of 0.2 s at 400, 899 repeated, 1195 again after 1199
    q, qd, tau, t = (x[index] for x in (sim.positions, sim.velocities, sim.motor_efforts, times))
    obs = MomentumObserver(dyn, 100.0)
    r = np.array([obs.update(t[i], q[i], qd[i], tau[i]).copy() for i in range(t.size)])
    p = planar_momentum(q, qd)
    assert np.abs(p[400] - p[399]).max() > 0.3                    # the gap moved the arm a lot
    assert np.abs(r).max() < 0.02
    restarts = [0, 400, 700, 1001]
    assert not r[restarts].any()
    assert np.abs(r[[1, 401, 701, 1002]]).min() > 0               # ... and start again


def test_rejected_message_leaves_the_state_unchanged(planar):
    dyn = planar.dynamics()
    q, qd = np.array([0.2, 0.3]), np.zeros(2)
    tau = gravity(q) - np.array([1.0, 0.5])
    a, b = MomentumObserver(dyn, 30.0), MomentumObserver(dyn, 30.0)
    a.update(T0, q, qd, tau)
    b.update(T0, q, qd, tau)
    with pytest.raises(ValueError, match="effort: contains NaN"):
        a.update(T0 + 0.001, q, qd, np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="effort: expected 2 values, got 1"):
        a.update(T0 + 0.001, q, qd, np.array([1.0]))
    with pytest.raises(ValueError, match="velocity: contains NaN"):
        a.update(T0 + 0.001, q, np.array([0.0, np.inf]), tau)
    with pytest.raises(ValueError, match="stamp"):
        a.update(float("nan"), q, qd, tau)
    assert a.initialized
    np.testing.assert_array_equal(a.update(T0 + 0.002, q, qd, tau),
                                  b.update(T0 + 0.002, q, qd, tau))
    a.reset()
    assert not a.initialized and not a.residual.any()


@pytest.mark.parametrize("gain", [-1.0, 0.0, float("nan"), [10.0, -2.0], [1.0, 2.0, 3.0]])
def test_bad_gain_is_refused(planar, gain):
    with pytest.raises(ValueError, match="estimation.observer_gain"):
        MomentumObserver(planar.dynamics(), gain)


def test_effort_scale_gives_the_same_estimate(panda, rng):
    """Efforts as motor currents (τ = scale·i + offset): the same residual as from torques."""
    dyn = panda.dynamics(friction=True)
    k = 300
    times = T0 + 1e-3 * np.arange(k)
    q0, _, _ = panda.random_state(rng)
    q = q0 + 0.2 * np.sin(3.0 * times[:, None] + np.arange(7))
    qd = 0.6 * np.cos(3.0 * times[:, None] + np.arange(7))
    tau = dyn.gravity_torques(q0) + rng.normal(0, 1.0, (k, 7))
    scale = np.array([8.0, 9.5, 7.2, -6.0, 3.3, 2.1, 1.8])        # N·m/A (one reversed)
    offset = np.array([0.1, -0.2, 0.0, 0.05, 0.0, 0.0, -0.01])
    conversion = MeasuredEffort(scale, offset)
    current = (tau - offset) / scale
    np.testing.assert_allclose(conversion.torques(current), tau, rtol=1e-13, atol=1e-13)
    direct = observe_batch(dyn, times, q, qd, tau, 40.0)
    scaled = observe_batch(dyn, times, q, qd, conversion.torques(current), 40.0)
    np.testing.assert_allclose(scaled, direct, rtol=1e-9, atol=1e-10)


def test_measured_effort_refusals():
    with pytest.raises(ValueError, match="estimation.effort_scale: contains NaN"):
        MeasuredEffort([1.0, float("nan")])
    with pytest.raises(ValueError, match="estimation.effort_scale: must be nonzero"):
        MeasuredEffort([1.0, 0.0])
    with pytest.raises(ValueError, match="estimation.effort_offset: expected 3 values"):
        MeasuredEffort([1.0, 2.0, 3.0], [0.0, 1.0])
    conv = MeasuredEffort(2.0, 0.5, n=3)
    np.testing.assert_array_equal(conv.torques([1.0, 2.0, 3.0]), [2.5, 4.5, 6.5])
    with pytest.raises(ValueError, match="effort: expected 3 values, got 2"):
        conv.torques([1.0, 2.0])
    with pytest.raises(ValueError, match="effort: contains NaN"):
        conv.torques([1.0, np.nan, 2.0])


def test_permuted_continuous_model_matches_the_dynamics(ur5e, rng):
    """Joint order ≠ Pinocchio's and continuous joints: held still under a wrench, r → Jᵀw.

    τ_ext here comes from ``Dynamics`` with an ``ExternalWrench`` (RNEA with
    external forces), not from the observer's terms.
    """
    from armdyn_ros.core import ExternalWrench, RobotModel

    names = list(reversed(ur5e.robot.joint_names))
    urdf = ur5e.urdf.replace('type="revolute"', 'type="continuous"', 2)
    robot = RobotModel(urdf, tip_frame="tool0", joints=names)
    assert robot.continuous.any() and not robot.identity_order
    dyn = ur5e.dynamics(friction=True, robot=robot)
    q, _, _ = ur5e.random_state(rng)
    wrench = ExternalWrench("tool0", (10.0, -4.0, 6.0, 0.5, -0.2, 0.3))
    tau_meas = dyn.inverse_dynamics(q, wrenches=[wrench])
    tau_ext = dyn.gravity_torques(q) - tau_meas
    times = T0 + 1e-3 * np.arange(800)
    r = observe_batch(dyn, times, np.tile(q, (800, 1)), np.zeros((800, 6)),
                      np.tile(tau_meas, (800, 1)), 50.0)
    np.testing.assert_allclose(r[-1], (1 - math.exp(-50.0 * 0.799)) * tau_ext, rtol=1e-9)
    assert np.abs(tau_ext).max() > 1.0


def test_push_during_motion_tracks_the_filtered_jt_w(ur5e):
    """The UR5e swinging under gravity compensation with a constant wrench at the tool.

    The simulator applies w (``ExternalWrench``, frame axes) while the arm
    moves, so τ_ext(t) = J(q(t))ᵀw changes along the path; its truth at each
    sample is G(q) − τ(q, 0, 0; w) of ``Dynamics`` (RNEA with external forces).
    r must equal that signal passed through ṙ = K(τ_ext − r), which is
    computed here independently by the filter's exact response to a signal
    linear between samples; the difference left is the observer's trapezoid
    error (bounded as in the free-motion test) plus the simulator's.
    """
    from armdyn_ros.core import ExternalWrench

    dyn = ur5e.dynamics()
    dyn.configure(friction=FrictionModel([8.0, 8.0, 5.0, 2.0, 2.0, 2.0], [0.0] * 6))  # damped
    wrench = ExternalWrench("tool0", (15.0, -10.0, 20.0, 0.5, 0.3, -0.4))
    request = SimulationRequest(positions=np.array([0.2, -1.2, 1.0, -1.0, -1.2, 0.3]),
                                velocities=np.array([0.3, 0.2, -0.3, 0.4, 0.2, -0.5]),
                                duration=1.0, time_step=1e-4, integrator="rk4",
                                gravity_compensation=True, wrenches=(wrench,), output_rate=1000.0)
    sim = Simulator(dyn).run(request)
    assert np.all(np.abs(sim.positions) < 2 * np.pi - 0.5)    # no joint stop hit
    gain, dt = 30.0, 1e-3
    r = observe_batch(dyn, T0 + sim.times, sim.positions, sim.velocities, sim.motor_efforts, gain)
    truth = np.array([dyn.gravity_torques(q) - dyn.inverse_dynamics(q, wrenches=[wrench])
                      for q in sim.positions])
    assert np.ptp(truth, axis=0).max() > 2.0                  # τ_ext changes along the path
    # ṙ = K(x − r) for x linear from x₀ to x₁ over Δt, exactly:
    # r₁ = a r₀ + (1 − a) x₁ − (x₁ − x₀)((1 − a)/(KΔt) − a),  a = e^{−KΔt}
    a = math.exp(-gain * dt)
    ramp = (1 - a) / (gain * dt) - a
    filtered = np.zeros_like(truth)
    for k in range(1, len(truth)):
        filtered[k] = a * filtered[k - 1] + (1 - a) * truth[k] - (truth[k] - truth[k - 1]) * ramp
    assert np.abs(r - filtered).max() < 1e-3 * np.abs(truth).max()
    np.testing.assert_allclose(r[-1], truth[-1], atol=0.05 * np.abs(truth).max())


def test_restart_reasons_and_gain_change(planar):
    """What diagnostics report: why the observer restarted; a new gain carries the state on."""
    dyn = planar.dynamics()
    q, qd = np.array([0.4, -0.9]), np.zeros(2)
    tau_ext = np.array([1.0, -0.5])
    tau = gravity(q) - tau_ext
    obs = MomentumObserver(dyn, 20.0)
    reasons = []
    for t in (T0, T0 + 0.01, T0 + 0.01, T0 + 0.2, 0.0, T0 + 0.3, T0 + 0.31):
        obs.update(t, q, qd, tau)
        reasons.append(obs.restart_reason)
    assert reasons[0] == "first message" and reasons[1] == ""
    assert reasons[2].startswith("stamp not after the previous")
    assert reasons[3].startswith("gap of 0.190 s > max_gap 0.1 s")
    assert reasons[4] == "unset stamp (<= 0)" and reasons[5] == "first message"
    assert reasons[6] == "" and obs.restarts == 5
    # K changed from 20 to 80 between samples: r continues from where it was
    before = obs.residual.copy()
    obs.set_gain(80.0)
    after = obs.update(T0 + 0.32, q, qd, tau)
    np.testing.assert_allclose(after, math.exp(-0.8) * before + (1 - math.exp(-0.8)) * tau_ext,
                               rtol=1e-9)
    with pytest.raises(ValueError, match="estimation.observer_gain"):
        obs.set_gain(-5.0)


def test_refresh_after_a_payload_change_restarts_without_spike(planar):
    """A payload configured while running: the held arm's τ_ext becomes τ_ext − G_payload."""
    from armdyn_ros.core import Payload

    dyn = planar.dynamics()
    q = np.array([0.3, 0.5])
    tau_meas = gravity(q) - np.array([2.0, 1.0])
    obs = MomentumObserver(dyn, 50.0)
    for i in range(300):
        obs.update(T0 + 1e-3 * i, q, np.zeros(2), tau_meas)
    np.testing.assert_allclose(obs.residual, [2.0, 1.0], rtol=1e-6)
    dyn.configure(payload=Payload(0.5, (0.0, 0.0, 0.0), frame="tool"))
    obs.refresh()
    expect = dyn.gravity_torques(q) - tau_meas
    r = np.array([obs.update(T0 + 0.3 + 1e-3 * i, q, np.zeros(2), tau_meas).copy()
                  for i in range(300)])
    assert not r[0].any() and obs.restarts == 2
    np.testing.assert_allclose(r, (1 - np.exp(-50.0 * 1e-3 * np.arange(300)))[:, None] * expect,
                               rtol=1e-9, atol=1e-12)
