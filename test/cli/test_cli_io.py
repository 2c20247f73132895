"""Trajectory and state files (CSV, YAML) and the text tables, without ROS."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from armdyn_ros.cli.trajectory_io import (Trajectory, format_matrix, format_table, parse_assignments,
                                      parse_vector, read_state, read_trajectory,
                                      state_from_assignments, to_yaml, trajectory_from_csv,
                                      trajectory_table, trajectory_to_csv, trajectory_to_dict)


def random_trajectory(rng, k=7, names=("j1", "j2", "j3"), fields=("positions", "velocities",
                                                                   "accelerations", "effort")):
    traj = Trajectory(list(names), np.cumsum(rng.uniform(0.001, 0.1, k)))
    for attr in fields:
        setattr(traj, attr, rng.normal(size=(k, len(names))) * 10 ** rng.uniform(-6, 3))
    return traj


def assert_same(a: Trajectory, b: Trajectory):
    assert a.joint_names == b.joint_names
    np.testing.assert_array_equal(a.times, b.times)
    for attr in ("positions", "velocities", "accelerations", "effort"):
        x, y = getattr(a, attr), getattr(b, attr)
        assert (x is None) == (y is None), attr
        if x is not None:
            np.testing.assert_array_equal(x, y)  # exact: repr() round-trips float64


@pytest.mark.parametrize("fields", [("positions",), ("positions", "velocities"),
                                    ("positions", "velocities", "accelerations", "effort"),
                                    ("effort",)])
def test_csv_and_yaml_round_trip_exactly(tmp_path, fields):
    rng = np.random.default_rng(7)
    traj = random_trajectory(rng, fields=fields)
    (tmp_path / "t.csv").write_text(trajectory_to_csv(traj))
    (tmp_path / "t.yaml").write_text(to_yaml(trajectory_to_dict(traj)))
    assert_same(traj, read_trajectory(str(tmp_path / "t.csv")))
    assert_same(traj, read_trajectory(str(tmp_path / "t.yaml")))


def test_csv_hand_written_format(tmp_path):
    text = ("# two-joint test, rad and s\n"
            "time, shoulder, elbow, elbow.vel, shoulder.vel\n"
            "0.0, 0.0, 0.1, 0.5, 0.25\n"
            "\n"
            "0.5, 0.2, 0.3, 0.0, -1e-3\n")
    traj = trajectory_from_csv(text)
    assert traj.joint_names == ["shoulder", "elbow"]
    np.testing.assert_array_equal(traj.times, [0.0, 0.5])
    np.testing.assert_array_equal(traj.positions, [[0.0, 0.1], [0.2, 0.3]])
    np.testing.assert_array_equal(traj.velocities, [[0.25, 0.5], [-1e-3, 0.0]])  # by name, not column
    assert traj.accelerations is None and traj.effort is None
    effort = trajectory_from_csv("time,a.eff,b.eff\n0,1,2\n1,3,4\n")
    assert effort.positions is None
    np.testing.assert_array_equal(effort.effort, [[1, 2], [3, 4]])
    explicit = trajectory_from_csv("time,a.pos\n0,1\n")
    np.testing.assert_array_equal(explicit.positions, [[1.0]])


@pytest.mark.parametrize("text, words", [
    ("t,a\n0,1\n", "first column must be 'time'"),
    ("time,a\n", "at least one data line"),
    ("time,a,b,a.vel\n0,1,2,3\n", "not for b"),
    ("time,a,b\n0,1\n", "line 2 has 2 values"),
    ("time,a,b\n0,1,x\n", "column 'b'"),
    ("time,a,b\n0,1,nan\n", "not finite"),
    ("time,a,a\n0,1,2\n", "appears twice"),
])
def test_csv_errors_name_the_problem(text, words):
    with pytest.raises(ValueError, match=words):
        trajectory_from_csv(text)


def test_yaml_format_and_errors(tmp_path):
    path = tmp_path / "t.yaml"
    path.write_text("joint_names: [a, b]\npoints:\n"
                    "  - {time: 0.0, positions: [0, 1]}\n"
                    "  - {time_from_start: 0.25, positions: [2, 3]}\n")
    traj = read_trajectory(str(path))
    np.testing.assert_array_equal(traj.times, [0.0, 0.25])
    np.testing.assert_array_equal(traj.positions, [[0, 1], [2, 3]])
    for body, words in [
        ("joint_names: [a, a]\npoints: [{time: 0, positions: [0, 1]}]\n", "duplicate"),
        ("joint_names: [a, b]\npoints: []\n", "non-empty list 'points'"),
        ("joint_names: [a, b]\npoints: [{time: 0, positions: [0]}]\n", r"points\[0\].positions"),
        ("joint_names: [a, b]\npoints: [{positions: [0, 1]}]\n", "time_from_start"),
        ("joint_names: [a, b]\npoints:\n - {time: 0, positions: [0, 1], velocities: [0, 0]}\n"
         " - {time: 1, positions: [0, 1]}\n", "velocities given on 1 of 2 points"),
        ("- 1\n- 2\n", "mapping at the top level"),
        ("joint_names: [a\n", "not valid YAML"),
    ]:
        path.write_text(body)
        with pytest.raises(ValueError, match=words):
            read_trajectory(str(path))
    with pytest.raises(ValueError, match="unknown file type"):
        read_trajectory(str(tmp_path / "t.txt"))
    with pytest.raises(ValueError, match="cannot read"):
        read_trajectory(str(tmp_path / "missing.csv"))


def test_state_files_and_assignments(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("name: [a, b]\nposition: [0.1, -0.2]\n")
    state = read_state(str(path))
    assert state.names == ["a", "b"]
    np.testing.assert_array_equal(state.position, [0.1, -0.2])
    np.testing.assert_array_equal(state.velocity, [0.0, 0.0])
    path.write_text("position: {b: 1.5, a: 2.5}\nvelocity: {a: 3.0}\n")
    state = read_state(str(path))
    assert state.names == ["b", "a"]
    np.testing.assert_array_equal(state.position, [1.5, 2.5])
    np.testing.assert_array_equal(state.velocity, [0.0, 3.0])
    path.write_text("name: [a, b]\nposition: [0.1]\n")
    with pytest.raises(ValueError, match="position: expected 2"):
        read_state(str(path))
    state = state_from_assignments("a=0.5, b=-1e-2", "b=2")
    assert state.names == ["a", "b"]
    np.testing.assert_array_equal(state.velocity, [0.0, 2.0])
    with pytest.raises(ValueError, match="not in --positions"):
        state_from_assignments("a=1", "c=2")


@pytest.mark.parametrize("text, words", [("a", "joint=value"), ("a=1,a=2", "twice"),
                                         ("a=x", "expected a number"), ("", "no joint=value"),
                                         ("=1", "joint=value"), ("a=inf", "not finite")])
def test_assignment_errors(text, words):
    with pytest.raises(ValueError, match=words):
        parse_assignments(text, "--positions")


def test_parse_vector():
    assert parse_vector("0, 0,-9.81", 3, "g") == [0.0, 0.0, -9.81]
    with pytest.raises(ValueError, match="expected 3"):
        parse_vector("1,2", 3, "g")


def test_tables_align_and_show_missing_values():
    text = format_table(["name", "value", "other"], [["a", 1.5, None], ["long_name", -123.25, 2.0]])
    lines = text.splitlines()
    assert len(lines) == 4 and len({len(line) for line in lines[:2]}) == 1
    assert lines[2].split() == ["a", "1.5000", "-"]
    # numbers right-aligned: the decimal points line up
    assert lines[2].index("1.5000") + len("1.5000") == lines[3].index("-123.2500") + len("-123.2500")
    assert "1.235e+05" in format_table(["v"], [[123456.0]]) and "1e-06" in format_table(["v"], [[1e-6]])


def test_trajectory_table_and_matrix():
    traj = Trajectory(["a", "b"], np.array([0.0, 0.1]), positions=np.array([[1.0, 2.0], [3.0, 4.0]]),
                      effort=np.array([[5.0, 6.0], [7.0, 8.0]]))
    table = trajectory_table(traj, ["effort"])
    assert table.splitlines()[0].split() == ["time", "tau[a]", "tau[b]"]
    assert table.splitlines()[3].split() == ["0.1000", "7.0000", "8.0000"]
    assert trajectory_table(traj).splitlines()[0].split() == ["time", "q[a]", "q[b]", "tau[a]", "tau[b]"]
    mat = format_matrix(np.array([[1.0, 2.5e-7], [1234567.0, -3.0]]), ["r1", "r2"], ["c1", "c2"])
    rows = [line.split() for line in mat.splitlines()]
    # one precision rule for tables and matrices: 4 decimals, 4 significant digits outside 1e-3..1e5
    assert rows[0] == ["c1", "c2"] and rows[2] == ["r1", "1.0000", "2.5e-07"]
    assert rows[3] == ["r2", "1.235e+06", "-3.0000"]


def test_yaml_output_is_plain_yaml():
    rng = np.random.default_rng(3)
    doc = yaml.safe_load(to_yaml(trajectory_to_dict(random_trajectory(rng, k=2))))
    assert doc["joint_names"] == ["j1", "j2", "j3"] and len(doc["points"]) == 2
    assert set(doc["points"][0]) == {"time_from_start", "positions", "velocities", "accelerations", "effort"}
