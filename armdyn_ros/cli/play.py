"""``armdyn play FILE``: send a trajectory file to a simulated arm's ``~/joint_trajectory``.

FILE is a trajectory in the format ``armdyn call`` reads (``trajectory_io``:
CSV or YAML, ``time_from_start`` from 0, positions and optionally velocities
and accelerations).  It goes out once as a trajectory_msgs/JointTrajectory
with an empty header stamp (so armdyn_sim starts it when it arrives), after
the subscription matched and with the acknowledgement waited for (as
``armdyn push``).  armdyn_sim's controller (``controller.mode`` hold)
follows it from where the arm is, then holds its last point.

``--wait``: then follow ``joint_states`` of the sim's namespace until the
trajectory's duration has passed plus ``--settle`` s and the arm is within
``--tolerance`` rad (m) of the last point and at rest (|q̇| below the
tolerance per s), or ``--timeout`` s more have passed (a loaded machine
makes the sim skip time and end late), and print the distance of the arm
from the last point; exit 1 when it is more than ``--tolerance`` (the sim
refused it: ``controller.mode`` none, or effort commands in force;
/diagnostics says which).  Exit 0 sent (and reached); 2 bad file;
3 no sim (no subscription within ``--timeout``) or no joint_states.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from .trajectory_io import read_trajectory


def add_parser(sub):
    play = sub.add_parser(
        "play", help="send a trajectory file to a simulated arm (armdyn_sim ~/joint_trajectory)",
        description="Publish the trajectory of FILE (the format armdyn call reads) once on "
                    "<node>/joint_trajectory; armdyn_sim's controller follows it from where the "
                    "arm is and holds its last point.")
    play.add_argument("trajectory", help="trajectory file (.csv or .yaml; see docs/cli.md)")
    play.add_argument("--node", default="/armdyn_sim",
                      help="fully qualified name of the armdyn_sim (default /armdyn_sim)")
    play.add_argument("--wait", action="store_true",
                      help="wait until the trajectory is over and report how close the arm got")
    play.add_argument("--settle", type=float, default=0.5,
                      help="with --wait: seconds after the last point (default 0.5)")
    play.add_argument("--tolerance", type=float, default=0.01,
                      help="with --wait: largest joint distance from the last point, rad or m "
                           "(default 0.01)")
    play.add_argument("--timeout", type=float, default=10.0,
                      help="seconds to wait for the sim's subscription, and with --wait for "
                           "the arm to arrive after the trajectory's end (default 10)")
    return play


def joint_states_topic(node: str) -> str:
    """The joint_states the sim ``node`` publishes: ``/ns/armdyn_sim`` -> ``/ns/joint_states``."""
    parent = node.rsplit("/", 1)[0]
    return f"{parent}/joint_states"


def _state(msg, names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """(positions, velocities) of ``names`` from a JointState (velocities empty when absent)."""
    from .client import EXIT_UNAVAILABLE, ClientError
    index = {name: i for i, name in enumerate(msg.name)}
    missing = [j for j in names if j not in index]
    if missing:
        raise ClientError(EXIT_UNAVAILABLE, f"joint_states has no {', '.join(missing)}")
    q = np.array([msg.position[index[j]] for j in names])
    qd = (np.array([msg.velocity[index[j]] for j in names])
          if len(msg.velocity) == len(msg.name) else np.zeros(0))
    return q, qd


def run(args, started: float | None = None) -> int:
    """``armdyn play``; ``started`` (time.monotonic) is when the command began."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from .client import (EXIT_FAILED, EXIT_OK, EXIT_UNAVAILABLE, ClientError, Session,
                         node_path, trajectory_msg)
    from .push import publish_acked
    traj = read_trajectory(args.trajectory)
    if traj.positions is None:
        raise ValueError(f"{args.trajectory}: no positions (a trajectory to play needs them)")
    node = node_path(args.node)
    topic = f"{node}/joint_trajectory"
    duration = float(traj.times[-1])
    states: list = []
    with Session(args.timeout, started=started if started is not None else time.monotonic()) as s:
        if args.wait:
            s.node.create_subscription(JointState, joint_states_topic(node), states.append,
                                       QoSProfile(depth=10,
                                                  reliability=ReliabilityPolicy.BEST_EFFORT))
        publish_acked(s, topic, trajectory_msg(traj),
                      "is armdyn_sim running (same ROS_DOMAIN_ID), and is --node its full name?")
        sent = time.monotonic()
        print(f"{topic}: {len(traj.times)} points over {duration:g} s of "
              f"[{', '.join(traj.joint_names)}]; acknowledged")
        if not args.wait:
            return EXIT_OK
        end = sent + duration + args.settle
        s.spin_until(lambda: time.monotonic() >= end, None)
        if not s.spin_until(lambda: bool(states), args.timeout):
            raise ClientError(EXIT_UNAVAILABLE, f"no joint_states on {joint_states_topic(node)}")
        goal = traj.positions[-1]

        def arrived() -> bool:
            q, qd = _state(states[-1], traj.joint_names)
            return bool(np.abs(q - goal).max() <= args.tolerance
                        and (qd.size == 0 or np.abs(qd).max() <= args.tolerance))
        s.spin_until(arrived, args.timeout)
        waited = time.monotonic() - sent
    q, _ = _state(states[-1], traj.joint_names)
    distance = np.abs(q - goal)
    worst = int(np.argmax(distance))
    print(f"after {waited:.1f} s: {distance[worst]:.3g} from the last point "
          f"(largest at {traj.joint_names[worst]})")
    if distance[worst] > args.tolerance:
        print(f"armdyn play: the arm is {distance[worst]:.3g} from the last point, more than "
              f"--tolerance {args.tolerance:g}: did the sim refuse it (controller.mode none, "
              f"effort commands in force)? See its /diagnostics status '{node}: controller'",
              file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK
