"""``armdyn retime FILE`` against a real armdyn_node (the Panda with a 3 kg payload)."""

from __future__ import annotations

import numpy as np
import pytest

from armdyn_ros.cli import commands as cli
from armdyn_ros.cli.trajectory_io import Trajectory, read_trajectory, to_yaml, trajectory_to_csv, trajectory_to_dict
from node_helpers import overrides, reference_dynamics

PATH = np.array([[0.0, -0.5, 0.0, -2.0, 0.0, 1.5, 0.8],
                 [0.8, 0.3, 0.2, -1.2, 0.3, 1.8, 0.8],
                 [1.5, 0.0, 0.0, -1.8, 0.0, 2.2, 0.8]])
NAMES = [f"panda_joint{i}" for i in range(1, 8)]


@pytest.fixture
def panda(harness):
    dut = harness.start(params=overrides("panda", payload__mass=3.0, payload__com=[0.0, 0.0, 0.05]))
    return dut.get_fully_qualified_name()


def retime(capsys, *args):
    code = cli.main(["retime", *map(str, args)])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_retime_prints_writes_and_plots(panda, tmp_path, capsys):
    path = tmp_path / "plan.csv"
    # a MoveIt-like plan: timed from velocity limits only (the timing is ignored)
    path.write_text(trajectory_to_csv(Trajectory(NAMES, np.array([0.0, 0.7, 1.41]), PATH)))
    out_file, png = tmp_path / "retimed.yaml", tmp_path / "retimed.png"
    code, out, err = retime(capsys, path, "--node", panda, "--effort-scaling", 0.9,
                            "--plot", png, "-o", out_file, "--sample-rate", 250)
    assert code == 0, err
    assert "duration:" in out and "limiting joint: panda_joint" in out
    for name in NAMES:
        assert name in out
    traj = read_trajectory(str(out_file))
    assert traj.joint_names == NAMES
    assert out.split("duration: ")[1].startswith(f"{traj.times[-1]:.4f}")
    ref = reference_dynamics("panda", payload__mass=3.0, payload__com=[0.0, 0.0, 0.05])
    tau = ref.inverse_dynamics_batch(traj.positions, traj.velocities, traj.accelerations)
    np.testing.assert_allclose(traj.effort, tau, rtol=1e-9, atol=1e-9)
    ratios = np.abs(tau).max(axis=0) / (0.9 * ref.robot.effort_limits)
    assert ratios.max() <= 1.0
    for name, ratio in zip(NAMES, ratios):   # the printed table: 4 decimals
        assert any(line.split()[:2] == [name, f"{ratio:.4f}"] for line in out.splitlines())
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_retime_refusals_and_bad_input(panda, tmp_path, capsys):
    path = tmp_path / "plan.yaml"
    path.write_text(to_yaml(trajectory_to_dict(Trajectory(NAMES, np.arange(3.0), PATH))))
    code, _, err = retime(capsys, path, "--node", panda, "--effort-scaling", 0.0)
    assert code == 1 and "effort_scaling" in err
    code, _, err = retime(capsys, tmp_path / "missing.csv", "--node", panda)
    assert code == 2 and "missing.csv" in err
    code, _, err = retime(capsys, path, "--node", panda, "--acceleration-limits", "panda_joint1=5")
    assert code == 2 and "--acceleration-limits" in err
    code, out, err = retime(capsys, path, "--node", panda, "--acceleration-limits",
                            ",".join(f"{n}=3" for n in NAMES))
    assert code == 0, err
