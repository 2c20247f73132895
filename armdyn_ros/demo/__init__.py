"""armdyn_demo: the guided demo and its plots.

May import every lower part: ``node``, ``sim``, ``ros``, ``wire``, ``core``; not ``cli``.
"""


def main(args=None) -> int:
    """Console entry point ``armdyn_demo`` (``demo.demo.main``, imported only when run)."""
    from .demo import main as run
    return run(args)
