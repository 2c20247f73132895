"""The ``armdyn`` command line (check, call, echo, push, param) and trajectory files.

``commands`` (argument parsing), ``model_check`` (``armdyn check``), ``client``
(calls and echo over rclpy), ``push`` (``armdyn push``: ``~/external_wrench``),
``param`` (``armdyn param``: any node's parameters), ``trajectory_io`` (YAML/CSV
files and tables).
May import every lower part: ``recordings``, ``client``, ``node``, ``sim``, ``ros``, ``wire``,
``core``; not ``demo``.
"""


def main(args=None) -> int:
    """Console entry point ``armdyn`` (``cli.commands.main``, imported only when run)."""
    from .commands import main as run
    return run(args)
