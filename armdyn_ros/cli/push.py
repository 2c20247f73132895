"""``armdyn push``: set (or clear) the external wrench of a running node, once, reliably.

Two nodes take ``~/external_wrench`` with opposite roles: armdyn_node
(``--node /armdyn``, the default) includes it in the model as a known wrench
(τ = M q̈ + C q̇ + G + F − Jᵀw; nothing moves), armdyn_sim (``--node
/armdyn_sim``) applies it to the simulated arm as a force (the arm feels it,
its efforts change, armdyn_node's estimation sees it as τ_ext).

``~/external_wrench`` applies until replaced, so a lost message changes every
later output.  The command therefore

1. waits until a subscription of ``<node>/external_wrench`` matches its
   publisher (a message published before the match is lost, whatever the QoS),
2. publishes one ``geometry_msgs/WrenchStamped`` with a reliable publisher,
3. waits until every matched reliable subscription has acknowledged it
   (``Publisher.wait_for_all_acked``; a best-effort subscription, the node
   with ``qos.external_wrench: best_effort``, acknowledges nothing and is not
   waited for).

All three waits share one deadline, ``--timeout`` seconds after the command
started.  Exit 0 when acknowledged; 3 when no subscription matched or the
message was not acknowledged in time; 2 for bad arguments.

The wrench is the one BY the environment ON the robot, acting at the origin
of FRAME and expressed in its axes (N, N·m), as the node reads it;
``--clear`` sends zeros (which the node reads as "no external wrench").
"""

from __future__ import annotations

import argparse
import math
import time


def add_parser(sub) -> argparse.ArgumentParser:
    """The ``push`` subcommand on ``sub`` (argparse subparsers)."""
    push = sub.add_parser(
        "push", help="set the external wrench of armdyn_node (known, in the model) or of "
                     "armdyn_sim (a force on the simulated arm); sent once, reliably",
        description=(
            "Publish one WrenchStamped on <node>/external_wrench after its subscription\n"
            "matched, and wait until it is acknowledged. The wrench acts BY the environment\n"
            "ON the robot at FRAME's origin, in FRAME's axes.\n\n"
            "Two nodes take it, with opposite roles:\n"
            "  armdyn_node (--node /armdyn, the default): a KNOWN wrench, included in the\n"
            "    model (its torques become M qdd + C qd + G + F - J^T w); nothing moves.\n"
            "      armdyn push tool0 0 0 -40\n"
            "  armdyn_sim (--node /armdyn_sim): a force ON the simulated arm; it deflects\n"
            "    against its controller, its joint_states efforts change, and armdyn_node's\n"
            "    estimation sees it as tau_ext.\n"
            "      armdyn push tool0 0 0 -40 --node /armdyn_sim"),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    push.add_argument("frame", nargs="?", help="frame (URDF link) of the wrench; '' = tip_frame")
    push.add_argument("values", nargs="*", metavar="F",
                      help="FX FY FZ [TX TY TZ]: force (N) and optional torque (N m)")
    push.add_argument("--clear", action="store_true", help="send a zero wrench (no external wrench)")
    push.add_argument("--node", default="/armdyn",
                      help="fully qualified name of the node whose ~/external_wrench to set: "
                           "an armdyn_node (default /armdyn: a known wrench in its model) or an "
                           "armdyn_sim (e.g. /armdyn_sim: a force on the simulated arm)")
    push.add_argument("--timeout", type=float, default=10.0,
                      help="seconds to wait for the subscription and the acknowledgement (default 10)")
    return push


def wrench_from_args(args) -> tuple[str, list[float]]:
    """(frame, [fx, fy, fz, tx, ty, tz]) from the arguments; ``ValueError`` naming the problem."""
    if args.clear:
        if args.frame or args.values:
            raise ValueError("--clear takes no FRAME or values")
        return "", [0.0] * 6
    if args.frame is None or len(args.values) not in (3, 6):
        raise ValueError("expected FRAME FX FY FZ [TX TY TZ] (N, N m), or --clear")
    values = []
    for label, text in zip(("FX", "FY", "FZ", "TX", "TY", "TZ"), args.values):
        try:
            value = float(text)
        except ValueError:
            raise ValueError(f"{label}: expected a number, got {text!r}") from None
        if not math.isfinite(value):
            raise ValueError(f"{label}: must be finite, got {text}")
        values.append(value)
    return args.frame, values + [0.0] * (6 - len(values))


def push(session, topic: str, frame: str, wrench: list[float]) -> None:
    """Publish one wrench on ``topic`` after a match and wait for the acknowledgement (``ClientError``).

    ``session`` is a ``client.Session`` (ROS imports stay out of argument parsing).
    """
    from geometry_msgs.msg import WrenchStamped
    msg = WrenchStamped()
    msg.header.frame_id = frame
    msg.header.stamp = session.node.get_clock().now().to_msg()
    f, t = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z, t.x, t.y, t.z = wrench
    publish_acked(session, topic, msg, "is the node running (same ROS_DOMAIN_ID), and is "
                                       "--node its full name?")


def publish_acked(session, topic: str, msg, hint: str) -> None:
    """Publish ``msg`` once on ``topic`` (reliable) after a subscription matched, and wait
    until every matched reliable subscription acknowledged it; ``ClientError`` with
    ``hint`` when none matched in time (also used by ``armdyn play``)."""
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from .client import EXIT_UNAVAILABLE, ClientError
    publisher = session.node.create_publisher(type(msg), topic, QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE))
    try:
        if not session.spin_until(lambda: publisher.get_subscription_count() > 0,
                                  session.remaining()):
            raise ClientError(EXIT_UNAVAILABLE, f"no subscription on {topic} within "
                              f"{session.timeout:g} s; {hint}")
        publisher.publish(msg)
        wait = max(session.remaining(), 0.0)
        if not publisher.wait_for_all_acked(Duration(nanoseconds=int(wait * 1e9))):
            raise ClientError(EXIT_UNAVAILABLE, f"{topic}: the message was not acknowledged "
                              f"within {session.timeout:g} s (the subscriber may have gone)")
    finally:
        session.node.destroy_publisher(publisher)


def run(args, started: float | None = None) -> int:
    """``armdyn push``; ``started`` (time.monotonic) is when the command began (deadline base)."""
    from .client import EXIT_OK, Session, node_path
    frame, wrench = wrench_from_args(args)
    topic = f"{node_path(args.node)}/external_wrench"
    with Session(args.timeout, started=started if started is not None else time.monotonic()) as s:
        push(s, topic, frame, wrench)
    what = "cleared (zero wrench)" if args.clear else (
        f"force [{', '.join(f'{x:g}' for x in wrench[:3])}] N, torque "
        f"[{', '.join(f'{x:g}' for x in wrench[3:])}] N m at {frame or 'the tip frame'}")
    print(f"{topic}: {what}; acknowledged")
    return EXIT_OK
