"""``armdyn retime FILE``: the time-optimal timing of a path by a running armdyn_node's ``~/retime``.

FILE is a trajectory file as ``armdyn call`` reads it (``trajectory_io``: CSV or
YAML); only its positions are used (waypoints), its timing is ignored.  The
command prints the duration, the limiting joint and per joint the peak
|τ| / (effort_scaling × effort limit) (1.0 = at the limit); ``-o FILE`` writes
the retimed trajectory (positions, velocities, accelerations, predicted
efforts; CSV or YAML by the extension), ``--plot PNG`` a figure: the joint
velocities over time (top) and each joint's torque as a fraction of its scaled
limit, with the ±1 bounds (bottom).

Exit codes as ``armdyn call``: 0 success, 1 the node refused (its message is
printed, e.g. the waypoint where gravity alone exceeds a limit), 2 unreadable
input or bad option, 3 the node or service not available.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np


def add_parser(sub) -> argparse.ArgumentParser:
    """The ``retime`` subcommand on ``sub`` (argparse subparsers)."""
    retime = sub.add_parser(
        "retime", help="time-optimal timing of a path under the torque limits (~/retime)",
        description="Retime the waypoints of FILE with <node>/retime: fastest within the URDF "
                    "effort and velocity limits (scaled), with the node's payload and friction.")
    retime.add_argument("path", metavar="FILE", help="trajectory file with positions (.csv or .yaml)")
    retime.add_argument("--node", default="/armdyn",
                        help="fully qualified name of the armdyn_node (default /armdyn)")
    retime.add_argument("--effort-scaling", type=float, default=1.0,
                        help="fraction (0, 1] of the URDF effort limits (default 1)")
    retime.add_argument("--velocity-scaling", type=float, default=1.0,
                        help="fraction (0, 1] of the URDF velocity limits (default 1)")
    retime.add_argument("--acceleration-limits", metavar="J=A,...",
                        help="per-joint acceleration limits, e.g. j1=5,j2=5 (rad/s^2; every "
                             "joint of FILE; default none)")
    retime.add_argument("--sample-rate", type=float, default=100.0,
                        help="Hz of the retimed trajectory (default 100)")
    retime.add_argument("--no-payload", action="store_true", help="leave out the payload")
    retime.add_argument("--no-friction", action="store_true", help="leave out joint friction")
    retime.add_argument("--plot", metavar="PNG", help="write a figure of velocities and torques")
    retime.add_argument("-o", "--output", help="write the retimed trajectory (.csv or .yaml)")
    retime.add_argument("--timeout", type=float, default=30.0,
                        help="seconds to wait for the node and for the answer (default 30)")
    return retime


def request_from_args(args):
    """The ``Retime.Request`` of the arguments (reads FILE; ``ValueError`` naming the problem)."""
    from armdyn_interfaces.srv import Retime

    from .client import trajectory_msg
    from .trajectory_io import parse_assignments, read_trajectory
    traj = read_trajectory(args.path)
    if traj.positions is None:
        raise ValueError(f"{args.path}: no positions (the waypoints of the path)")
    request = Retime.Request(path=trajectory_msg(traj), effort_scaling=args.effort_scaling,
                             velocity_scaling=args.velocity_scaling,
                             sample_rate=args.sample_rate, include_payload=not args.no_payload,
                             include_friction=not args.no_friction)
    if args.acceleration_limits:
        limits = parse_assignments(args.acceleration_limits, "--acceleration-limits")
        missing = [n for n in traj.joint_names if n not in limits]
        if missing:
            raise ValueError(f"--acceleration-limits: missing joint(s) {', '.join(missing)}")
        request.acceleration_limits = [float(limits[n]) for n in traj.joint_names]
    return request


def summary(resp) -> str:
    """Duration, limiting joint and the per-joint peak ratios as text."""
    from .client import duration_seconds
    from .trajectory_io import format_table
    rows = [[name, float(ratio)] for name, ratio in zip(resp.trajectory.joint_names,
                                                       resp.peak_effort_ratio)]
    return (f"duration: {duration_seconds(resp.duration):.4f} s "
            f"({len(resp.trajectory.points)} samples)\n"
            f"limiting joint: {resp.limiting_joint or '-'}\n"
            + format_table(["joint", "peak |tau|/limit"], rows) + "\n")


def plot(resp, path: str) -> None:
    """The figure of ``--plot``: velocities (top), τ / (scaled limit) with ±1 (bottom)."""
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    from .client import trajectory_from_msg
    traj = trajectory_from_msg(resp.trajectory)
    ratio = np.asarray(resp.peak_effort_ratio, dtype=float)
    peak = np.abs(traj.effort).max(axis=0)
    scaled_limit = np.where(ratio > 0, peak / np.where(ratio > 0, ratio, 1.0), np.inf)
    fig = Figure(figsize=(10, 7), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    for j, name in enumerate(traj.joint_names):
        top.plot(traj.times, traj.velocities[:, j], lw=1.4, label=name)
        bottom.plot(traj.times, traj.effort[:, j] / scaled_limit[j], lw=1.4, label=name)
    top.set_ylabel("joint velocity (rad/s, m/s)")
    top.set_title(f"Retimed: {traj.times[-1]:.3f} s, limited by {resp.limiting_joint or '-'}")
    for bound in (-1.0, 1.0):
        bottom.axhline(bound, color="red", ls="--", lw=1.0)
    bottom.set_ylabel("torque / (effort_scaling x limit)")
    bottom.set_xlabel("time (s)")
    bottom.set_ylim(-1.15, 1.15)
    fig.legend(*top.get_legend_handles_labels(), loc="outside lower center",
               ncol=min(len(traj.joint_names), 7), fontsize=9, frameon=False)
    fig.savefig(path, dpi=110)


def run(args, started: float) -> int:
    """``armdyn retime``; ``started`` (time.monotonic) is when the command began."""
    from armdyn_interfaces.srv import Retime

    from . import client as cc
    from .trajectory_io import to_yaml, trajectory_to_csv, trajectory_to_dict
    request = request_from_args(args)
    node = cc.node_path(args.node)
    with cc.Session(args.timeout, started=started) as session:
        resp = session.call(Retime, f"{node}/retime", request)
    if not resp.success:
        print(f"armdyn retime: the node answered: {resp.message}", file=sys.stderr)
        return cc.EXIT_FAILED
    sys.stdout.write(summary(resp))
    if args.output:
        traj = cc.trajectory_from_msg(resp.trajectory)
        text = (trajectory_to_csv(traj) if args.output.endswith(".csv")
                else to_yaml(trajectory_to_dict(traj)))
        with open(args.output, "w", encoding="utf-8") as handle:
            handle.write(text)
    if args.plot:
        plot(resp, args.plot)
    sys.stdout.flush()
    return cc.EXIT_OK
