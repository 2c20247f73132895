"""The node's services' answer to a bug: ``internal error: <Type>``, logged once per type.

``InternalErrors(logger).report(what, exc)`` logs an unexpected exception with
its traceback the first time its type is seen (one line per kind of bug,
never one per request) and returns the answer's message.  Thread-safe (the
simulation services run on a reentrant callback group).
"""

from __future__ import annotations

import threading
import traceback


class InternalErrors:
    """Exception types already logged by one service object (see module doc)."""

    def __init__(self, logger):
        self._logger = logger
        self._seen: set[str] = set()
        self._lock = threading.Lock()

    def report(self, what: str, exc: Exception) -> str:
        """Log ``exc`` (first of its type) as ``<what>: internal error``; the answer's message."""
        kind = type(exc).__name__
        with self._lock:
            first = kind not in self._seen
            self._seen.add(kind)
        if first:
            trace = "".join(traceback.format_exception(exc))
            self._logger.error(f"{what}: internal error {kind}: {exc}\n{trace}")
        return f"internal error: {kind}"
