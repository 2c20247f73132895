"""The demo's post-processing on a recording made without ROS.

The "node" here is the core ``LivePipeline`` the real node runs per message,
fed the same joint states the recording holds; so the node-vs-core check
must agree to rounding, must survive a state the node did not answer, and
must notice a wrong answer.  ``write_results`` must produce every figure and
a summary whose figures follow from the recording.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from armdyn_ros.demo import plots
from armdyn_ros.core import LivePipeline
from armdyn_ros.demo.demo import MOTIONS, Recording, Reference, node_check, write_results

T0 = 1000.0     # stamp (s) at which the motion starts
HOLD = 0.5      # s of recorded rest before it


@pytest.fixture(scope="module")
def ur5e() -> plots.Bundled:
    return plots.load_bundled("ur5e")


def make_recording(bundled: plots.Bundled, duration: float = 2.0, node_missed=(),
                   answer_lost=(), node_from: float = T0 - HOLD) -> Recording:
    """States of the reference motion at 500 Hz, answered by a LivePipeline as the node would.

    ``node_missed``: indices of states the "node" never receives; ``answer_lost``:
    indices of states it computes but whose answer the recording never gets;
    ``node_from``: stamp of the first state the node receives.
    """
    robot = bundled.robot
    motion = MOTIONS[bundled.name]
    ref = Reference(motion.start, motion, robot.lower_limits, robot.upper_limits, ramp=0.6)
    pipeline = LivePipeline(bundled.dynamics, "differentiate", 20.0)
    rec = Recording(None)
    stamps = T0 - HOLD + np.arange(int((duration + HOLD) / 0.002)) * 0.002
    for i, t in enumerate(stamps):
        q, qd, _ = ref.sample(t - T0)
        ns = int(round(t * 1e9))
        rec.states.append((ns, ns * 1e-9, q, qd, q))
        rec.commands.append((ns * 1e-9, np.zeros(robot.n)))
        rec.counts["joint_states"] += 1
        if i in node_missed or t < node_from:
            continue
        tau, _, wrench, _ = pipeline.compute(q, qd, ns * 1e-9)
        if i in answer_lost:
            continue
        rec.torques.append((ns, ns * 1e-9, tau.copy()))
        rec.wrenches.append((ns * 1e-9, wrench.copy()))
        if i % 50 == 0:
            m = pipeline.manipulability()
            rec.manipulability.append((ns * 1e-9, m.kinematic_index, m.dynamic_index,
                                       m.near_singular))
    return rec


def test_node_check_agrees_to_rounding(ur5e):
    rec = make_recording(ur5e)
    check = node_check(rec, ur5e.dynamics, 20.0, T0)
    assert check["matched"] >= 900
    assert check["states_not_answered_by_node"] == 0
    assert check["max_abs_nm"] < 1e-9


def test_node_check_survives_a_state_the_node_missed(ur5e):
    """The core's estimate runs over the states the node answered: the same sequence."""
    rec = make_recording(ur5e, node_missed={600})
    for settle in (0.25, 0.0):
        check = node_check(rec, ur5e.dynamics, 20.0, T0, settle=settle)
        assert check["states_not_answered_by_node"] == 1
        assert check["max_abs_nm"] < 1e-9


def test_node_check_survives_a_lost_answer(ur5e):
    """The node used a state whose answer never arrived: the settle time after it is left out."""
    rec = make_recording(ur5e, answer_lost={600})
    check = node_check(rec, ur5e.dynamics, 20.0, T0)
    assert check["states_not_answered_by_node"] == 1
    assert check["max_abs_nm"] < 1e-9
    after = sum(1 for row in rec.torques if row[1] >= T0)     # answers from t0 on
    assert after - 130 <= check["matched"] <= after - 120     # 0.25 s at 500 Hz left out
    # without leaving out the settle time the two estimates differ right after it
    full = node_check(rec, ur5e.dynamics, 20.0, T0, settle=0.0)
    assert full["max_abs_nm"] > 1e-6


def test_node_check_sees_a_wrong_answer(ur5e):
    rec = make_recording(ur5e)
    ns, t, tau = rec.torques[700]
    rec.torques[700] = (ns, t, tau + np.array([0.0, 0.5, 0.0, 0.0, 0.0, 0.0]))
    check = node_check(rec, ur5e.dynamics, 20.0, T0)
    assert check["max_abs_nm"] == pytest.approx(0.5, abs=1e-9)


def test_node_check_when_the_node_started_earlier(ur5e):
    """The node saw states before the recording began: the early answers are left out."""
    rec = make_recording(ur5e, node_from=T0 - HOLD)
    for _ in range(100):                      # the recording lost its first 0.2 s
        rec.states.popleft()
    check = node_check(rec, ur5e.dynamics, 20.0, T0)
    assert check["node_answers_to_unrecorded_states"] == 0   # all before t0
    assert check["max_abs_nm"] < 1e-9


def test_write_results(ur5e, tmp_path):
    rec = make_recording(ur5e, duration=2.0)
    summary = write_results(rec, ur5e, T0, 0.6, tmp_path, True, {"robot": "ur5e"})
    names = ["joint_torques.png", "base_wrench.png", "manipulability.png", "ellipsoids.png",
             "stick_slip.png", "summary.json"]
    assert summary["files"] == names
    for name in names:
        assert (tmp_path / name).stat().st_size > 1000
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["robot"] == "ur5e"
    # the recorded states are the reference itself: no tracking error
    assert on_disk["tracking_error_rad"]["max_abs_after_ramp"] == 0.0
    assert on_disk["node_vs_core_torques"]["max_abs_nm"] < 1e-9
    weight = ur5e.robot.total_mass * ur5e.dynamics.gravity
    np.testing.assert_allclose(on_disk["base_wrench"]["at_rest_force_n"], weight)
    assert on_disk["base_wrench"]["max_abs_force_deviation_from_rest_n"] > 1.0
    stick = on_disk["stick_slip_simulation"]
    assert stick["other_joints_stayed_stuck"] and len(stick["stuck_intervals_s"]) >= 3
    assert 0.0 < stick["stuck_fraction"] < 1.0
    rates = on_disk["mean_rates_during_motion_hz"]
    assert rates["joint_states"] == pytest.approx(500.0, rel=0.01)   # stamps 2 ms apart


def test_write_results_without_plots(ur5e, tmp_path):
    rec = make_recording(ur5e, duration=1.0)
    summary = write_results(rec, ur5e, T0, 0.6, tmp_path, False, {})
    assert summary["files"] == ["summary.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]
