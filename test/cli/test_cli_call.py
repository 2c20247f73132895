"""``armdyn call inverse-dynamics|dynamics-terms`` against a real armdyn_node.

The node (two-link planar arm of config/, friction zero, gravity in the plane)
is started in-process with the node tests' harness; its services run on the
node's own background thread.  Results are checked against the closed forms
of the two-link arm (test/core/test_core_planar.py).
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from armdyn_ros.cli import commands as cli
from armdyn_ros.cli.trajectory_io import (Trajectory, format_number, to_yaml, trajectory_from_csv,
                                          trajectory_to_csv, trajectory_to_dict)
from test_core_planar import christoffel_c, gravity, mass

LIMITS = np.array([50.0, 20.0])  # joint1, joint2 effort limits of two_link_planar.urdf (N m)


def closed_form(q, qd, qdd, with_gravity=True):
    return np.array([mass(a) @ c + christoffel_c(a, b) @ b + (gravity(a) if with_gravity else 0.0)
                     for a, b, c in zip(q, qd, qdd)])


def random_trajectory(rng, k=20, scale=1.0):
    return (rng.uniform(-np.pi, np.pi, (k, 2)), rng.normal(size=(k, 2)) * scale,
            rng.normal(size=(k, 2)) * scale)


@pytest.fixture
def planar(harness):
    """The fully qualified name of a running armdyn_node of the two-link arm."""
    return harness.start("two_link_planar").get_fully_qualified_name()


def call(capsys, *args):
    code = cli.main(["call", *map(str, args)])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_inverse_dynamics_csv_matches_closed_form(planar, tmp_path, capsys, rng):
    q, qd, qdd = random_trajectory(rng)
    # joints in reverse order in the file: the node matches them by name
    traj = Trajectory(["joint2", "joint1"], np.arange(len(q)) * 0.01, q[:, ::-1], qd[:, ::-1], qdd[:, ::-1])
    path = tmp_path / "traj.csv"
    path.write_text(trajectory_to_csv(traj))
    code, out, err = call(capsys, "inverse-dynamics", path, "--node", planar, "--format", "csv")
    assert code == 0, err
    torques = trajectory_from_csv(out)
    assert torques.joint_names == ["joint2", "joint1"]
    np.testing.assert_allclose(torques.times, traj.times, atol=1e-9)
    np.testing.assert_allclose(torques.effort[:, ::-1], closed_form(q, qd, qdd), rtol=1e-9, atol=1e-9)
    code, out, _ = call(capsys, "inverse-dynamics", path, "--node", planar, "--format", "csv",
                        "--no-gravity")
    np.testing.assert_allclose(trajectory_from_csv(out).effort[:, ::-1],
                               closed_form(q, qd, qdd, with_gravity=False), rtol=1e-9, atol=1e-9)


def test_inverse_dynamics_yaml_limits_and_strict(planar, tmp_path, capsys, rng):
    q, qd, qdd = random_trajectory(rng, k=30, scale=8.0)  # large accelerations: some exceed the limits
    expected = closed_form(q, qd, qdd)
    over = np.flatnonzero(np.any(np.abs(expected) > LIMITS, axis=1))
    assert over.size, "the fixed seed must produce a violation"
    path = tmp_path / "traj.yaml"
    path.write_text(to_yaml(trajectory_to_dict(
        Trajectory(["joint1", "joint2"], np.arange(len(q)) * 0.01, q, qd, qdd))))
    code, out, _ = call(capsys, "inverse-dynamics", path, "--node", planar, "--format", "yaml")
    doc = yaml.safe_load(out)
    assert code == 0
    assert doc["within_limits"] is False and doc["first_violation_index"] == over[0]
    peak = np.max(np.abs(expected), axis=0)
    assert doc["peak_effort"]["joint1"] == pytest.approx(peak[0], rel=1e-9)
    assert doc["peak_effort"]["joint2"] == pytest.approx(peak[1], rel=1e-9)
    code, out, _ = call(capsys, "inverse-dynamics", path, "--node", planar, "--strict")
    assert code == 1
    k = int(over[0])
    j = int(np.argmax(np.abs(expected[k]) > LIMITS))   # the first joint over its limit there
    # the verdict names the point, its time, the joint, |tau| and the limit
    assert (f"EXCEEDS the URDF effort limits: first at point {k} (t = {format_number(k * 0.01)} s): "
            f"joint{j + 1} |tau| = {format_number(abs(expected[k, j]))} > "
            f"{format_number(LIMITS[j])} (N m, or N for a prismatic joint)") in out


def test_dynamics_terms_match_closed_forms(planar, tmp_path, capsys, rng):
    for _ in range(3):
        q, qd = rng.uniform(-np.pi, np.pi, 2), rng.normal(size=2)
        code, out, err = call(capsys, "dynamics-terms", "--node", planar, "--format", "yaml",
                              "--positions", f"joint1={float(q[0])!r},joint2={float(q[1])!r}",
                              "--velocities", f"joint1={float(qd[0])!r},joint2={float(qd[1])!r}")
        assert code == 0, err
        doc = yaml.safe_load(out)
        assert doc["joint_names"] == ["joint1", "joint2"]
        np.testing.assert_allclose(doc["mass_matrix"], mass(q), rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(doc["gravity"], gravity(q), rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(np.array(doc["coriolis_matrix"]) @ qd, christoffel_c(q, qd) @ qd,
                                   rtol=1e-9, atol=1e-12)
        assert doc["manipulability"]["tip_frame"] == "tool"
    # the same from a state file, as readable tables
    state = tmp_path / "state.yaml"
    state.write_text("position: {joint2: 0.0, joint1: 0.0}\n")
    code, out, _ = call(capsys, "dynamics-terms", "--node", planar, "--state", state)
    assert code == 0
    assert "Mass matrix M(q)" in out and "Operational-space inertia" in out
    g_line = next(line for line in out.splitlines() if line.split()[:1] == ["joint1"]
                  and "11.772" in line)
    assert g_line  # G1(0) = (m1 lc1 + m2 l1 + m2 lc2) g = 11.772 N m


def test_node_errors_and_missing_node(planar, capsys):
    code, _, err = call(capsys, "dynamics-terms", "--node", planar, "--positions", "joint1=0.1")
    assert code == 1 and "joint2" in err and "the node answered" in err
    code, _, err = call(capsys, "dynamics-terms", "--node", planar + "_absent", "--timeout", "0.5",
                        "--positions", "joint1=0.1")
    assert code == 3 and "not available" in err
    code, _, err = call(capsys, "dynamics-terms", "--node", planar, "--positions", "joint1=x")
    assert code == 2 and "expected a number" in err
    code, _, err = call(capsys, "dynamics-terms", "--node", planar)
    assert code == 2 and "--positions" in err


def test_console_script_end_to_end(planar, tmp_path, run_armdyn):
    """The installed ``armdyn`` in a subprocess: table on stdout, and -o to a file."""
    path = tmp_path / "traj.csv"
    path.write_text("# rest at the zero pose\ntime,joint1,joint2\n0.0,0.0,0.0\n0.5,0.0,0.0\n")
    res = run_armdyn("call", "inverse-dynamics", path, "--node", planar)
    assert res.returncode == 0, res.stderr
    rows = [line.split() for line in res.stdout.splitlines()]
    assert ["0.5000", "11.7720", "1.9620"] in rows and "within the URDF effort limits" in res.stdout
    out = tmp_path / "torques.csv"
    res = run_armdyn("call", "inverse-dynamics", path, "--node", planar, "--format", "csv", "-o", out)
    assert res.returncode == 0 and res.stdout == ""
    np.testing.assert_allclose(trajectory_from_csv(out.read_text()).effort,
                               [[11.772, 1.962], [11.772, 1.962]], rtol=1e-12)
