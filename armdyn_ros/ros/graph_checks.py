"""Start-up check of the ROS graph: is this node's fully qualified name already taken?

Two nodes with one name (e.g. two ``armdyn_node`` started without a
namespace: both ``/armdyn``) share every private topic and service, and a
client is answered by either.  ``warn_if_name_taken`` arms a short-lived timer
(a look every second for the first five, off the start-up path, so that
discovery has time) that logs one warning naming the duplicates.
"""

from __future__ import annotations

DISCOVERY_DELAY = 1.0  # s between two looks
LOOKS = 5              # looks in all: the first DISCOVERY_DELAY * LOOKS s after start


def same_name_count(node) -> int:
    """How many nodes on the graph carry ``node``'s fully qualified name (itself included)."""
    own = node.get_fully_qualified_name()
    return sum(1 for name, namespace in node.get_node_names_and_namespaces()
               if f"{namespace.rstrip('/')}/{name}" == own)


def warn_if_name_taken(node, delay: float = DISCOVERY_DELAY, looks: int = LOOKS):
    """Arm the check on ``node``: a timer that looks ``looks`` times, warns at most once, ends.

    Several looks because discovery of the other participants may take more
    than one ``delay`` on a loaded machine.  Returns the timer.
    """
    left = [looks]
    timer = None

    def check() -> None:
        left[0] -= 1
        count = same_name_count(node)
        if count > 1 or left[0] <= 0:
            node.destroy_timer(timer)
        if count > 1:
            node.get_logger().warning(
                f"{count - 1} other node(s) named {node.get_fully_qualified_name()} on the ROS "
                "graph: they share this node's topics and services, and a client may be answered "
                "by either; start this one in its own namespace (-r __ns:=/robot1) or with its "
                "own name (-r __node:=name)")

    timer = node.create_timer(delay, check)
    return timer
