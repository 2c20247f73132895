"""The per-message estimation (``LiveEstimation``) the node wires, and its sample buffer.

The two-link arm held still (τ_meas = G(q) − τ_ext with closed-form G and
τ_ext = Jᵀw at the tool, as in test_core_estimation_observer), a push from
0.2 s to 0.6 s: outputs due at the rate, detection and release with their
changes flagged once, the wrench that explains τ_ext, skipped messages.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from armdyn_ros.core.estimation.live_estimation import EstimationSettings, LiveEstimation, SampleBuffer
from test_core_estimation_observer import planar_external_torque
from test_core_planar import gravity

T0, DT = 100.0, 1e-3
Q = np.array([0.4, 0.8])
WRENCH = np.array([4.0, -3.0, 0.0, 0.0, 0.0, 0.0])


def push_at(t):
    return planar_external_torque(Q, WRENCH) if T0 + 0.2 <= t < T0 + 0.6 else np.zeros(2)


def test_push_detect_release_and_rate(planar):
    tau_ext = planar_external_torque(Q, WRENCH)
    thresholds = np.abs(tau_ext) / 2
    live = LiveEstimation(planar.dynamics(), EstimationSettings(
        gain=50.0, frame="tool", damping=1e-6, max_rate_hz=100.0, thresholds=thresholds))
    due, changes, detected_at, released_at = [], [], None, None
    for i in range(1000):
        t = T0 + i * DT
        due.append(live.update(t, Q, np.zeros(2), gravity(Q) - push_at(t)))
        out = live.outputs
        if out.detection_changed:
            changes.append((i, out.detected))
        if out.detected and detected_at is None:
            detected_at = i * DT - 0.2
            assert out.over_threshold == ["joint1", "joint2"]
        if detected_at is not None and not out.detected and released_at is None:
            released_at = i * DT - 0.6
        if i == 599:   # end of the push: r = (1 − e^{−K·0.4}) τ_ext, the wrench explains it
            np.testing.assert_allclose(out.external_torques, tau_ext, rtol=1e-8)
            jt_w = planar_external_torque(Q, out.wrench)
            np.testing.assert_allclose(jt_w, out.external_torques, atol=1e-9)
    assert sum(due) == 100 and due[0] and due[10] and not due[5]     # 100 Hz on 1 kHz stamps
    assert [c[1] for c in changes] == [True, False]
    assert detected_at == pytest.approx(math.log(2) / 50.0, abs=DT)   # r crosses τ_ext/2
    # release below 0.8·threshold = 0.4 τ_ext: e^{−Kt} < 0.4
    assert released_at == pytest.approx(-math.log(0.4) / 50.0, abs=DT)


def test_messages_without_efforts_are_skipped_and_restart(planar):
    live = LiveEstimation(planar.dynamics(), EstimationSettings(gain=50.0))
    tau = gravity(Q) - np.array([1.0, 0.5])
    for i in range(100):
        live.update(T0 + i * DT, Q, np.zeros(2), tau)
    assert np.abs(live.outputs.external_torques).max() > 0.9
    assert not live.update(T0 + 0.1, Q, np.zeros(2), [])
    assert live.outputs.skipped == "joint_states has no effort"
    live.update(T0 + 0.101, Q, np.zeros(2), tau)
    assert not live.outputs.external_torques.any() and live.outputs.skipped == ""
    assert live.observer.restart_reason == "first message"


def test_bad_efforts_raise_and_leave_the_state(planar):
    live = LiveEstimation(planar.dynamics(), EstimationSettings(gain=50.0))
    tau = gravity(Q) - np.array([1.0, 0.5])
    for i in range(50):
        live.update(T0 + i * DT, Q, np.zeros(2), tau)
    before = live.outputs.external_torques.copy()
    with pytest.raises(ValueError, match="effort: contains NaN"):
        live.update(T0 + 0.05, Q, np.zeros(2), np.array([np.nan, 1.0]))
    with pytest.raises(ValueError, match="effort: expected 2 values, got 1"):
        live.update(T0 + 0.05, Q, np.zeros(2), np.array([1.0]))
    np.testing.assert_array_equal(live.outputs.external_torques, before)
    assert len(live.buffer) == 50
    live.update(T0 + 0.05, Q, np.zeros(2), tau)           # carries on
    assert np.abs(live.outputs.external_torques).min() > before.min()


def test_effort_scale_gives_the_same_torques(planar):
    scale, offset = np.array([5.0, -2.0]), np.array([0.3, 0.1])
    a = LiveEstimation(planar.dynamics(), EstimationSettings(gain=30.0))
    b = LiveEstimation(planar.dynamics(), EstimationSettings(gain=30.0, effort_scale=scale,
                                                             effort_offset=offset))
    tau = gravity(Q) - np.array([1.0, 0.5])
    for i in range(200):
        a.update(T0 + i * DT, Q, np.zeros(2), tau)
        b.update(T0 + i * DT, Q, np.zeros(2), (tau - offset) / scale)
    np.testing.assert_allclose(b.outputs.external_torques, a.outputs.external_torques,
                               rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("change,field", [
    ({"gain": -1.0}, "estimation.observer_gain"),
    ({"thresholds": np.array([1.0, np.nan])}, "estimation.joint2.threshold"),
    ({"frame": "nope"}, "estimation.frame"),
    ({"max_rate_hz": -5.0}, "estimation.max_rate_hz"),
    ({"damping": float("nan")}, "estimation.wrench_damping"),
    ({"effort_scale": [1.0, 0.0]}, "estimation.effort_scale"),
])
def test_bad_settings_are_refused(planar, change, field):
    with pytest.raises(ValueError, match=field):
        LiveEstimation(planar.dynamics(), EstimationSettings(**change))


def test_sample_buffer_window_and_wraparound():
    buf = SampleBuffer(2, seconds=0.045, capacity=30)
    for i in range(100):
        buf.append(i * 0.01, np.full(2, i), np.full(2, -i), np.full(2, 2 * i))
    t, q, qd, tau = buf.recent()
    np.testing.assert_allclose(t, np.arange(95, 100) * 0.01)            # the last 0.045 s
    np.testing.assert_array_equal(q[:, 0], np.arange(95, 100))
    np.testing.assert_array_equal(tau[:, 1], 2 * np.arange(95, 100))
    t, *_ = buf.recent(1.0)
    np.testing.assert_allclose(t, np.arange(70, 100) * 0.01)            # capacity-bound
    buf.clear()
    assert len(buf) == 0 and buf.recent()[0].size == 0
    with pytest.raises(ValueError, match="duration"):
        buf.recent(-1.0)
