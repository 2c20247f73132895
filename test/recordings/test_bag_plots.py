"""What ``armdyn bag analyze`` shows a reader: times since the recording's start, limits drawn.

A synthetic UR5e recording with a known event (a shoulder-pan velocity step at message 300 that
drives τ over the 150 N·m limit, efforts recorded with a known 20 N·m push on the shoulder
lift in a known window): the printed table gives times since the first message (the UTC start
in its first line, the JSON keeps header stamps), the intervals above the threshold with their
times, and the plots are written (looked at in the issue's report: the limits and the
threshold dashed, the time over them shaded, residual and τ_ext in one sign).
"""

from __future__ import annotations

import datetime

import numpy as np

from bag_helpers import CONFIG, JS, UR5E, read_json, run_cli, synthetic_states, write_bag
from armdyn_ros.recordings import outputs

T0 = 1700000000.0
DT = 0.002
PUSH = 20.0


def recording(k: int = 600):
    rng = np.random.default_rng(7)
    t = T0 + DT * np.arange(k)
    q = np.tile([0.0, -1.2, 1.0, -1.4, -1.5708, 0.0], (k, 1)) + 1e-4 * rng.standard_normal((k, 6))
    v = np.zeros((k, 6))
    v[300:, 0] += 20.0                                # shoulder-pan velocity step: τ over 150
    return t, q, v


def test_table_times_count_from_the_first_message_and_plots_are_written(tmp_path):
    t, q, v = recording()
    from armdyn_ros.recordings.model import load_dynamics
    dyn = load_dynamics(params_file=str(CONFIG / "ur5e.yaml")).dynamics
    effort = dyn.inverse_dynamics_batch(q, v, None)   # the model's own efforts (q̈ ≈ 0) ...
    effort[400:500, 1] += PUSH                         # ... plus a push the model does not know
    bag = write_bag(tmp_path / "rec", "mcap",
                    {"/joint_states": (JS, synthetic_states(UR5E, t, q, v, effort))})
    code, out, err = run_cli(bag, "--params-file", CONFIG / "ur5e.yaml", "--json",
                             tmp_path / "s.json", "--output", tmp_path / "out",
                             "--residual-threshold", "10", "--no-progress")
    assert code == 0, err
    start = datetime.datetime.fromtimestamp(T0, tz=datetime.timezone.utc)
    assert start.strftime("%Y-%m-%d %H:%M:%S") in out.splitlines()[0]
    assert f"header stamp {T0:.3f} s" in out.splitlines()[0]
    doc = read_json(tmp_path / "s.json")
    pan = [e for e in doc["effort_limit_violations"] if e["joint"] == "shoulder_pan_joint"][0]
    assert abs(pan["start"] - t[300]) < 1e-6                     # the JSON: header stamps
    assert f"at {pan['stamp'] - T0:.3f} s" in out                # the table: since the start
    lift = [e for e in doc["residual_intervals"] if e["joint"] == "shoulder_lift_joint"
            and abs(e["start"] - t[400]) < 0.02]                 # the push (the step is another)
    assert len(lift) == 1 and abs(lift[0]["residual"] - PUSH) < 1e-3
    assert f"shoulder_lift_joint {lift[0]['start'] - T0:.3f}–{lift[0]['end'] - T0:.3f}" in out
    names = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert {"rec_torques.png", "rec_residual.png", "rec_base_wrench.png"} <= set(names)


def test_start_label_names_the_utc_start_or_says_stamp_for_sim_time():
    assert "2023-11-14 22:13:20.000 UTC" in outputs.start_label(T0)
    assert "header stamp 12.500 s" in outputs.start_label(12.5)
    assert "UTC" not in outputs.start_label(12.5)
