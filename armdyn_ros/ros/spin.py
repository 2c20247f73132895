"""Running one node as a program: the spin loop, and a stop on SIGINT/SIGTERM outside the callbacks.

``run_main`` installs its own SIGINT and SIGTERM handlers (rclpy's are
turned off: ``SignalHandlerOptions.NO``).  A handler only sets an event, so
a signal that arrives while a callback runs never raises inside it; the
spin loop sees the event within one spin period (``SPIN_PERIOD``), then the
node is destroyed (its timers, publishers and services threads stopped)
while the context is still valid, and only then is rclpy shut down.  So a
stop ends with exit code 0 and nothing on stderr, whatever the load.
"""

from __future__ import annotations

import signal
import threading

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

#: longest time (s) the spin loop runs callbacks before it looks at its stop condition
SPIN_PERIOD = 0.1


def spin_live(node: Node, should_stop=lambda: False) -> None:
    """Spin ``node`` on an EventsExecutor until shutdown or ``should_stop()`` (checked every ``SPIN_PERIOD``).

    Each call is ``spin_until_future_complete`` on a future that never
    completes, with a timeout: it runs every event of that period in one
    call, where ``spin_once`` returns after each one (``spin()`` of rclpy
    7.1's EventsExecutor runs no callbacks).
    """
    from rclpy.experimental import EventsExecutor
    executor = EventsExecutor(context=node.context)
    executor.add_node(node)
    try:
        while node.context.ok() and not should_stop():
            executor.spin_until_future_complete(Future(), timeout_sec=SPIN_PERIOD)
    finally:
        executor.remove_node(node)
        executor.shutdown()


def run_main(node_factory, name: str, args=None) -> int:
    """Run one node as a program: SIGINT (Ctrl-C) or SIGTERM stop it with exit code 0, quietly.

    A ``ValueError`` from ``node_factory()`` (a bad configuration) is logged as
    fatal, naming the cause, and gives exit code 1.
    """
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda signum, frame: stop.set())
                for sig in (signal.SIGINT, signal.SIGTERM)}
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    code = 0
    try:
        if not stop.is_set():
            node = node_factory()
            spin_live(node, stop.is_set)
    except ExternalShutdownException:
        pass
    except ValueError as exc:
        rclpy.logging.get_logger(name).fatal(f"cannot start: {exc}")
        code = 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return code
