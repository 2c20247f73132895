#!/usr/bin/env python3
"""Save a MoveIt plan (or any JointTrajectory) as a trajectory file for ``armdyn call`` / ``armdyn play``.

From the shell, a plan echoed as YAML::

    ros2 topic echo --once /display_planned_path > plan_echo.yaml     # moveit_msgs/DisplayTrajectory
    python3 docs/examples/plan_to_trajectory.py plan_echo.yaml plan.yaml
    armdyn call inverse-dynamics plan.yaml --strict

The input may be a moveit_msgs/DisplayTrajectory (its first ``trajectory``), a
moveit_msgs/RobotTrajectory (``joint_trajectory``) or a trajectory_msgs/JointTrajectory,
as ``ros2 topic echo`` or ``rosidl_runtime_py.message_to_yaml`` print them
(``time_from_start: {sec, nanosec}``; empty fields such as ``effort: []`` are left out).
The output is YAML or, for a ``.csv`` name, CSV (docs/cli.md).

From Python, with the message itself (e.g. ``plan`` = the RobotTrajectory MoveIt returned)::

    from plan_to_trajectory import save_plan
    save_plan(plan.joint_trajectory, "plan.yaml")
"""

from __future__ import annotations

import sys
from pathlib import Path

import yaml

from armdyn_ros.cli.trajectory_io import (FIELDS, trajectory_from_dict, trajectory_to_csv,
                                          trajectory_to_dict, to_yaml)


def joint_trajectory_of(doc: dict) -> dict:
    """The JointTrajectory mapping inside a DisplayTrajectory, RobotTrajectory or JointTrajectory."""
    if "trajectory" in doc and isinstance(doc["trajectory"], list):     # DisplayTrajectory
        if not doc["trajectory"]:
            raise ValueError("DisplayTrajectory: no trajectory")
        doc = doc["trajectory"][0]
    if "joint_trajectory" in doc:                                        # RobotTrajectory
        doc = doc["joint_trajectory"]
    if "joint_names" not in doc or "points" not in doc:
        raise ValueError("expected a JointTrajectory (joint_names, points), a RobotTrajectory "
                         "or a DisplayTrajectory")
    return doc


def seconds(value) -> float:
    """time_from_start as ROS prints it ({sec, nanosec}) or as a number."""
    if isinstance(value, dict):
        return float(value.get("sec", 0)) + 1e-9 * float(value.get("nanosec", 0))
    return float(value)


def file_dict(msg_doc: dict) -> dict:
    """The armdyn trajectory-file mapping of a JointTrajectory mapping (checked by trajectory_io)."""
    traj = joint_trajectory_of(msg_doc)
    points = []
    for point in traj["points"]:
        out = {"time_from_start": seconds(point.get("time_from_start", 0.0))}
        for _, _, key, _ in FIELDS:
            values = point.get(key)
            if values:                                     # [] in a ROS message = not given
                out[key] = [float(v) for v in values]
        points.append(out)
    return {"joint_names": list(traj["joint_names"]), "points": points}


def write(doc: dict, path: str) -> None:
    traj = trajectory_from_dict(doc, str(path))           # the checks `armdyn call` applies
    text = trajectory_to_csv(traj) if str(path).endswith(".csv") else to_yaml(
        trajectory_to_dict(traj))
    Path(path).write_text(text, encoding="utf-8")


def save_plan(joint_trajectory, path: str) -> None:
    """A trajectory_msgs/JointTrajectory message (e.g. ``plan.joint_trajectory``) to a file."""
    points = [{"time_from_start": {"sec": p.time_from_start.sec,
                                   "nanosec": p.time_from_start.nanosec},
               **{key: list(getattr(p, attr)) for attr, _, key, _ in FIELDS}}
              for p in joint_trajectory.points]
    write(file_dict({"joint_names": list(joint_trajectory.joint_names), "points": points}), path)


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print("usage: plan_to_trajectory.py PLAN.yaml OUT.(yaml|csv)", file=sys.stderr)
        return 2
    try:
        with open(argv[0], encoding="utf-8") as handle:
            docs = [d for d in yaml.safe_load_all(handle) if d]   # `ros2 topic echo` ends with ---
        if not docs:
            raise ValueError(f"{argv[0]}: empty")
        write(file_dict(docs[0]), argv[1])
    except (OSError, ValueError, yaml.YAMLError) as exc:
        print(f"plan_to_trajectory: {exc}", file=sys.stderr)
        return 2
    print(f"{argv[1]}: {len(file_dict(docs[0])['points'])} points")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
