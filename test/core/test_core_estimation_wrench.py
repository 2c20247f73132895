"""The wrench at a frame from τ_ext (``estimate_wrench``) and the collision detector.

The truth for the wrench is ``Dynamics`` with an ``ExternalWrench`` (Pinocchio's
RNEA with external forces): τ_ext = G(q) − τ(q, 0, 0; w).  The damped least
squares must return w up to its damping error λ²/(σ_min² + λ²)·|w| (σ_min
the smallest singular value of the frame Jacobian, rotation-invariant, so
taken from ``Dynamics.jacobian`` in base axes), and feeding the estimate back
as an ``ExternalWrench`` must explain the measured torques.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from armdyn_ros.core import ExternalWrench
from armdyn_ros.core.estimation.observer import CollisionDetector, MomentumObserver, estimate_wrench
from test_core_planar import gravity

FRAMES = {"ur5e": ("tool0", "wrist_3_link"), "panda": ("panda_link8", "panda_link6")}


def external_torques(dyn, q, frame, wrench):
    loaded = dyn.inverse_dynamics(q, wrenches=[ExternalWrench(frame, wrench)])
    return dyn.gravity_torques(q) - loaded


@pytest.mark.parametrize("which", [0, 1])
def test_recovers_a_known_wrench(arm, rng, which):
    dyn = arm.dynamics(friction=True)
    frame = FRAMES[arm.name][which]
    damping = 1e-3
    checked = 0
    for _ in range(200):
        q, _, _ = arm.random_state(rng)
        sigma = np.linalg.svd(dyn.jacobian(q, frame), compute_uv=False)
        if sigma[5] < 0.05:
            continue                     # near a singularity the damping error is large
        wrench = tuple(rng.normal(0, 1, 6) * np.array([20, 20, 20, 2, 2, 2]))
        tau_ext = external_torques(dyn, q, frame, wrench)
        estimate = estimate_wrench(dyn, q, tau_ext, frame, damping)
        bound = damping ** 2 / (sigma[5] ** 2 + damping ** 2) * np.linalg.norm(wrench)
        assert np.linalg.norm(estimate - wrench) <= bound + 1e-9
        # fed back as ~/external_wrench, the model explains the measured effort (up to
        # Jᵀ of the damping error: |Jᵀδw| ≤ σ_max·|δw|); a sign error would leave 2τ_ext
        tau_meas = dyn.gravity_torques(q) - tau_ext
        fed_back = dyn.inverse_dynamics(q, wrenches=[ExternalWrench(frame, tuple(estimate))])
        assert np.linalg.norm(fed_back - tau_meas) <= sigma[0] * bound + 1e-9
        assert np.linalg.norm(tau_ext) > 1.0
        checked += 1
        if checked == 20:
            break
    assert checked == 20


def test_default_frame_is_the_tip_and_damping_limits_the_gain(panda, rng):
    dyn = panda.dynamics()
    q, _, _ = panda.random_state(rng)
    wrench = (5.0, -3.0, 8.0, 0.4, 0.1, -0.2)
    tau_ext = external_torques(dyn, q, panda.robot.tip_frame, wrench)
    np.testing.assert_allclose(estimate_wrench(dyn, q, tau_ext, damping=1e-6), wrench, atol=1e-6)
    # |w| ≤ |τ|/(2λ) for any τ: the damping bounds the amplification of torque errors
    noise = rng.normal(0, 1, 7)
    for lam in (0.01, 0.1):
        assert np.linalg.norm(estimate_wrench(dyn, q, noise, None, lam)) <= \
            np.linalg.norm(noise) / (2 * lam) + 1e-12


def test_fewer_than_six_joints_give_the_smallest_consistent_wrench(planar):
    """The two-link arm: Jᵀw = τ_ext is reproduced, with the least |w| among those wrenches."""
    dyn = planar.dynamics()
    q = np.array([0.4, 1.1])
    tau_ext = np.array([2.0, -0.7])
    w = estimate_wrench(dyn, q, tau_ext, "tool", 1e-8)
    tau_meas = gravity(q) - tau_ext
    fed_back = dyn.inverse_dynamics(q, wrenches=[ExternalWrench("tool", tuple(w))])
    np.testing.assert_allclose(fed_back, tau_meas, atol=1e-9)
    # any other consistent wrench is w + a null-space part of Jᵀ, which only adds norm
    jac_t = (external_torques(dyn, q, "tool", tuple(np.eye(6)[i])) for i in range(6))
    jt = np.array(list(jac_t)).T                   # columns: τ_ext of unit wrenches = Jᵀ
    null = np.linalg.svd(jt)[2][2:]
    assert np.abs(null @ w).max() < 1e-9


def test_wrench_refusals(panda):
    dyn = panda.dynamics()
    q = np.zeros(7)
    with pytest.raises(ValueError, match="estimation.wrench_damping"):
        estimate_wrench(dyn, q, np.zeros(7), None, -1.0)
    with pytest.raises(ValueError, match="estimation.frame: unknown frame 'nope'"):
        estimate_wrench(dyn, q, np.zeros(7), "nope")
    with pytest.raises(ValueError, match="external_torques: expected 7 values, got 6"):
        estimate_wrench(dyn, q, np.zeros(6))


def test_detector_hysteresis_and_off_joints():
    det = CollisionDetector([1.0, 0.0, 2.0], release=0.8, joint_names=["a", "b", "c"])
    steps = [
        ([0.5, 100.0, 1.9], False, []),       # joint b is off, whatever its torque
        ([1.01, 0.0, 0.0], True, [0]),
        ([-0.9, 0.0, 0.0], True, [0]),        # between 0.8·1 and 1: still over
        ([0.81, 0.0, -2.5], True, [0, 2]),
        ([0.79, 0.0, -1.7], True, [2]),       # a released below 0.8
        ([0.0, 0.0, 1.59], False, []),        # c released below 1.6
        ([0.0, 0.0, 1.99], False, []),        # not over again until above 2
    ]
    for tau, detected, over in steps:
        got, indices = det.update(tau)
        assert got is detected and indices.tolist() == over, tau
    det.update([5.0, 0.0, 0.0])
    det.reset()
    assert not det.detected


@pytest.mark.parametrize("bad,field", [([1.0, float("nan")], "estimation.j2.threshold"),
                                       ([-1.0, 1.0], "estimation.j1.threshold")])
def test_detector_refuses_bad_thresholds(bad, field):
    with pytest.raises(ValueError, match=field):
        CollisionDetector(bad, joint_names=["j1", "j2"])


def test_detector_refusals():
    with pytest.raises(ValueError, match="release"):
        CollisionDetector([1.0], release=0.0)
    det = CollisionDetector([1.0, 1.0])
    with pytest.raises(ValueError, match="external_torques: contains NaN"):
        det.update([np.nan, 0.0])


def test_detection_time_of_a_push_is_ln2_over_k(planar):
    """A push of twice the threshold: r crosses the threshold at t = ln 2 / K (≤ 3/K)."""
    dyn = planar.dynamics()
    q = np.array([0.2, 0.9])
    tau_ext = np.array([3.0, 1.0])
    gain, dt = 40.0, 1e-3
    obs = MomentumObserver(dyn, gain)
    det = CollisionDetector(np.abs(tau_ext) / 2)
    first = None
    for i in range(200):
        t = 100.0 + i * dt
        detected, _ = det.update(obs.update(t, q, np.zeros(2), gravity(q) - tau_ext))
        if detected and first is None:
            first = i * dt
    assert first == pytest.approx(math.log(2) / gain, abs=dt)


def test_zero_damping_at_a_singular_pose_gives_the_least_squares_wrench(ur5e):
    """The UR5e at q = 0 (wrist singular): λ = 0 gives the minimum-norm least-squares w."""
    dyn = ur5e.dynamics()
    q = np.zeros(6)
    assert np.linalg.svd(dyn.jacobian(q), compute_uv=False)[-1] < 1e-9
    jt = np.array([external_torques(dyn, q, "tool0", tuple(e)) for e in np.eye(6)]).T  # = Jᵀ
    tau = np.array([1.0, -2.0, 0.5, 0.3, -0.1, 0.2])
    w = estimate_wrench(dyn, q, tau, "tool0", 0.0)
    np.testing.assert_allclose(w, np.linalg.pinv(jt) @ tau, atol=1e-9)
