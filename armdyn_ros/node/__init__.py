"""armdyn_node: the live path, its services (including the simulation services), diagnostics, markers.

May import: ``armdyn_ros.ros``, ``armdyn_ros.wire``, ``armdyn_ros.core``; not ``sim``, ``cli`` or ``demo``.
"""


def main(args=None) -> int:
    """Console entry point ``armdyn_node`` (``node.node.main``, imported only when run)."""
    from .node import main as run
    return run(args)
