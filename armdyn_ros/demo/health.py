"""Is a demo run representative?  One line naming what left its quiet-machine range, and why.

The demo's figures depend on the machine: its controller, armdyn_sim and
armdyn_node are three Python processes that share the CPUs with everything
else.  On an idle 2-core machine the UR5e run gives a tracking error after
the ramp of about 7 mrad, every topic at the sim's 500 Hz, and joint torques
well inside the URDF effort limits.  When the machine is loaded the
controller is starved (fewer commands per second, older states), its error
and corrections grow, and the node's torques may cross the limits: a
degraded run, whose figures are not the model's but the load's.

``degraded(summary, publish_rate)`` reads the demo's summary and returns the
reasons (empty for a run in range); ``verdict`` turns them into the one line
the demo prints.
"""

from __future__ import annotations

#: tracking error after the ramp above which a run is degraded (rad): 3x the quiet ~7 mrad
TRACKING_LIMIT = 0.02
#: delivered rate below which a topic is starved (fraction of the sim's publish rate)
RATE_FRACTION = 0.8


def degraded(summary: dict, publish_rate: float) -> list[str]:
    """What left the quiet-machine range, each with its likely cause (empty: a run in range)."""
    reasons = []
    rates = summary.get("mean_rates_during_motion_hz", {})
    low = {k: v for k, v in rates.items() if v < RATE_FRACTION * publish_rate}
    if "joint_states" in low:
        reasons.append(f"joint_states at {low['joint_states']:.0f} Hz of {publish_rate:.0f} "
                       "(armdyn_sim is short of CPU)")
    if "effort_command" in low and "joint_states" not in low:
        reasons.append(f"effort commands at {low['effort_command']:.0f} Hz of "
                       f"{publish_rate:.0f} (the demo's controller is short of CPU)")
    outputs = [k for k in ("joint_torques", "base_wrench") if k in low and "joint_states" not in low]
    if outputs:
        reasons.append(f"{', '.join(f'{k} at {low[k]:.0f} Hz' for k in outputs)} of "
                       f"{publish_rate:.0f} (armdyn_node is short of CPU)")
    error = (summary.get("tracking_error_rad") or {}).get("max_abs_after_ramp")
    if error is not None and error > TRACKING_LIMIT:
        reasons.append(f"tracking error {1e3 * error:.1f} mrad, above {1e3 * TRACKING_LIMIT:.0f} "
                       "(about 7 on an idle machine: late commands on a loaded machine)")
    limits = summary.get("effort_limits_nm", {})
    peaks = summary.get("node_joint_torques_peak_abs_nm", {})
    over = [f"{j} {peaks[j]:.0f} > {limits[j]:.0f} N·m" for j in peaks
            if j in limits and peaks[j] > limits[j]]
    if over:
        reasons.append(f"effort limit exceeded ({', '.join(over)}: the controller's corrections "
                       "of a large tracking error)")
    return reasons


def pace(summary: dict) -> str:
    """In lockstep, how fast the run went against the wall clock ('' when not in lockstep or
    at least half real time): the figures do not depend on it, the time taken does."""
    simulated, wall = summary.get("motion_seconds"), summary.get("wall_seconds")
    if not summary.get("lockstep") or not simulated or not wall or simulated >= 0.5 * wall:
        return ""
    return (f" (lockstep: {simulated / wall:.2f}x real time on this loaded machine; "
            "the figures do not depend on it)")


def verdict(reasons: list[str]) -> str:
    """The one line: 'run in the quiet-machine range' or 'DEGRADED RUN: ...; likely cause ...'."""
    if not reasons:
        return "run in the quiet-machine range (tracking, rates, effort limits)"
    return ("DEGRADED RUN, its figures show the machine's load more than the model: "
            + "; ".join(reasons) + ". Rerun on an idle machine for representative figures")
