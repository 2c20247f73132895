"""The JSON-over-stdio side of a helper program run on one host of the rig.

``test/multihost/mh_client.py`` and ``benchmarks/robot_counter.py`` both run
in a network namespace, take one JSON command per line on stdin and answer
one JSON object per line on stdout; both keep raw messages by header stamp.
"""

from __future__ import annotations

import json
import queue
import struct
import sys
import threading

_STAMP = struct.Struct("<iI").unpack_from


def emit(doc: dict) -> None:
    """One JSON object as a line on stdout, flushed."""
    sys.stdout.write(json.dumps(doc) + "\n")
    sys.stdout.flush()


def stamp_of(raw: bytes) -> int:
    """Header stamp (ns) of a serialised message that starts with a std_msgs/Header (CDR)."""
    sec, nanosec = _STAMP(raw, 4)
    return sec * 1_000_000_000 + nanosec


def stdin_commands() -> queue.Queue:
    """The commands read from stdin (one JSON object per non-empty line) by a daemon
    thread; ``{"cmd": "quit"}`` follows the end of stdin."""
    commands: queue.Queue = queue.Queue()

    def read_stdin() -> None:
        for line in sys.stdin:
            if line.strip():
                commands.put(json.loads(line))
        commands.put({"cmd": "quit"})

    threading.Thread(target=read_stdin, daemon=True).start()
    return commands
