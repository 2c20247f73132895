"""``armdyn bag analyze`` merges joint_states from several drivers per joint, as the node does.

A bag of a UR5e whose first three joints come from one driver every 10 ms and the wrist
from another every 40 ms (5 ms later), plus a conveyor's messages naming no model joint:
each message's outputs use every joint's last value (kept here by hand, a dictionary),
the messages before the wrist's first are withheld, the conveyor's ignored; no rejection.
Constant velocities per joint: q̈ = 0 on each joint's own stream, so the reference is
τ = RNEA(q, q̇, 0) + F(q̇) and G(q) of the core at the merged states.
"""

from __future__ import annotations

import numpy as np
import pytest

from bag_helpers import CONFIG, JS, UR5E, joint_state_bytes, read_json, run_cli, write_bag
from armdyn_ros.recordings.model import load_dynamics

UR5E_YAML = str(CONFIG / "ur5e.yaml")


def test_two_drivers_in_one_bag_are_merged(tmp_path):
    rng = np.random.default_rng(3)
    arm, wrist = UR5E[:3], UR5E[3:]
    v_arm, v_wrist = rng.uniform(-0.3, 0.3, 3), rng.uniform(-0.3, 0.3, 3)
    messages, merged, last = [], [], {}
    for k in range(200):
        t = 20.0 + 0.01 * k
        if k % 4 == 2:
            qw = rng.uniform(-1.5, 1.5, 3)
            messages.append((t - 0.005, joint_state_bytes(wrist, t - 0.005, qw, v_wrist)))
            last.update(zip(wrist, zip(qw, v_wrist)))
            if len(last) == 6:
                merged.append((t - 0.005, dict(last)))
        qa = rng.uniform(-1.5, 1.5, 3)
        messages.append((t, joint_state_bytes(arm, t, qa, v_arm)))
        last.update(zip(arm, zip(qa, v_arm)))
        if len(last) == 6:
            merged.append((t, dict(last)))
        if k % 50 == 0:
            messages.append((t, joint_state_bytes(["conveyor_joint"], t, [0.1], [0.0])))
    withheld = sum(1 for t, raw in messages if t < 20.015 and b"conveyor" not in raw)
    bag = write_bag(tmp_path / "rec", "mcap", {"/joint_states": (JS, [
        (int(round(t * 1e9)) + 1000, raw) for t, raw in messages])})
    code, out, err = run_cli(bag, "--params-file", UR5E_YAML, "--json", tmp_path / "s.json",
                             "--no-progress")
    assert code == 0, err
    doc = read_json(tmp_path / "s.json")
    rec = doc["per_recording"][0]
    assert rec["rejected"] == {} and rec["withheld"] == withheld == 2 and rec["ignored"] == 4
    assert doc["messages"] == len(merged)
    dyn = load_dynamics(params_file=UR5E_YAML).dynamics
    q = np.array([[state[j][0] for j in UR5E] for _, state in merged])
    v = np.array([[state[j][1] for j in UR5E] for _, state in merged])
    stamps = np.array([t for t, _ in merged])
    tau = np.array([dyn.inverse_dynamics(q[i], v[i], np.zeros(6)) for i in range(len(q))])
    grav = np.array([dyn.gravity_torques(q[i]) for i in range(len(q))])
    for j, name in enumerate(UR5E):
        g = doc["peak_gravity"][name]
        i = int(np.argmax(np.abs(grav[:, j])))
        assert g["stamp"] == pytest.approx(stamps[i], abs=1e-6)
        assert g["value"] == pytest.approx(grav[i, j], rel=1e-9, abs=1e-9)
        p = doc["peak_effort"][name]
        i = int(np.argmax(np.abs(tau[:, j])))
        assert p["value"] == pytest.approx(tau[i, j], rel=1e-9, abs=1e-9)
