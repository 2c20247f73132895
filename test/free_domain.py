"""A ROS_DOMAIN_ID on which no node is seen, for tests that walk the whole ROS graph.

The docs examples and the ``ros2`` command line tests (``ros2 param list`` with no node
asks every node of the domain) must not see nodes of the rest of the suite, so they
take a domain of their own from a range the suite's random ``ROS_DOMAIN_ID`` (1..100)
never uses.
"""

from __future__ import annotations

import os
import time

import rclpy

PROBE_SECONDS = 1.5


def free_domain_id(ids: tuple[int, ...], index: int = 0) -> int:
    """The first id of ``ids`` (from a start derived from the pid and ``index``) on which no
    node is seen for PROBE_SECONDS; RuntimeError when every one has nodes on it."""
    for k in range(len(ids)):
        domain = ids[(os.getpid() + index + k) % len(ids)]
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=domain)
        try:
            node = rclpy.create_node("domain_probe", context=context)
            deadline = time.monotonic() + PROBE_SECONDS
            busy = False
            while time.monotonic() < deadline and not busy:
                time.sleep(0.1)
                busy = any(name != "domain_probe" for name, _ in node.get_node_names_and_namespaces())
            node.destroy_node()
        finally:
            rclpy.try_shutdown(context=context)
        if not busy:
            return domain
    raise RuntimeError(f"every ROS_DOMAIN_ID in {ids[0]}..{ids[-1]} has nodes on it")
