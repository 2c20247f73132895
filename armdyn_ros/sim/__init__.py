"""armdyn_sim: a simulated arm publishing joint_states in real time.

May import: ``armdyn_ros.ros``, ``armdyn_ros.wire``, ``armdyn_ros.core``; not ``node``, ``cli`` or ``demo``.
"""


def main(args=None) -> int:
    """Console entry point ``armdyn_sim`` (``sim.sim_node.main``, imported only when run)."""
    from .sim_node import main as run
    return run(args)
