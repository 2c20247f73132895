"""The demo's one-line verdict on a run (demo/health.py): quiet-machine figures pass, each kind of
degradation the issue saw (a 390 mrad tracking error, starved rates, 162 N·m against a 150 N·m
limit) is named with its likely cause."""

from __future__ import annotations

from armdyn_ros.demo import health

LIMITS = {"shoulder_lift_joint": 150.0, "elbow_joint": 150.0}


def summary(error=0.00669, js=499.0, cmd=497.0, tau=498.0, peak=120.0) -> dict:
    return {"mean_rates_during_motion_hz": {"joint_states": js, "joint_torques": tau,
                                            "base_wrench": tau, "manipulability": 10.0,
                                            "effort_command": cmd},
            "tracking_error_rad": {"max_abs_after_ramp": error},
            "effort_limits_nm": LIMITS,
            "node_joint_torques_peak_abs_nm": {"shoulder_lift_joint": peak, "elbow_joint": 40.0}}


def test_a_quiet_run_is_in_range():
    assert health.degraded(summary(), 500.0) == []
    assert health.verdict([]).startswith("run in the quiet-machine range")


def test_the_degraded_run_of_the_issue_is_flagged_with_its_causes():
    reasons = health.degraded(summary(error=0.39058, cmd=210.0, peak=162.0), 500.0)
    assert len(reasons) == 3
    assert "390.6 mrad" in reasons[1] and "loaded machine" in reasons[1]
    assert "effort commands at 210 Hz of 500" in reasons[0] and "controller" in reasons[0]
    assert "shoulder_lift_joint 162 > 150 N·m" in reasons[2]
    line = health.verdict(reasons)
    assert line.startswith("DEGRADED RUN") and "\n" not in line


def test_a_starved_sim_is_named_rather_than_everything_downstream():
    reasons = health.degraded(summary(js=300.0, cmd=290.0, tau=290.0), 500.0)
    assert reasons == ["joint_states at 300 Hz of 500 (armdyn_sim is short of CPU)"]


def test_a_slow_lockstep_run_says_how_slow_and_that_the_figures_hold():
    assert health.pace({"lockstep": True, "motion_seconds": 3.0, "wall_seconds": 4.0}) == ""
    text = health.pace({"lockstep": True, "motion_seconds": 3.0, "wall_seconds": 12.0})
    assert "0.25x real time" in text and "do not depend" in text
    assert health.pace({"lockstep": False, "motion_seconds": 3.0, "wall_seconds": 12.0}) == ""
