"""Forward simulations in a worker process, so that they never hold the node's GIL.

A simulation is a long Python loop over Pinocchio calls.  Run on a thread of
armdyn_node it would share the interpreter lock with the live path, whose
callbacks would then wait for the lock at every message.  In a process of
its own it shares nothing; the node's thread only waits on a queue.

``SimulationWorker`` is the node's side: one child process
(``python -m armdyn_ros.core.simulation.worker``, ROS-free; started
at the first run, restarted if it died), one run at a time (the caller
serialises).  Messages are pickles over the child's stdin/stdout; the
model goes as the pickled ``ModelSnapshot`` (Pinocchio models pickle
exactly) once per generation, and the worker builds its own ``Dynamics``
from it.  Request and result are the core's dataclasses, so the numbers are
those of ``Simulator.run`` in the node's process, bit for bit.

Progress comes back at every ``FEEDBACK_FRACTION`` of the steps and at most
every ``FEEDBACK_PERIOD`` s of wall time in between.  A cancel message sets
an event the run checks at every output sample (and 5 % mark), so it stops
at the first of those after the message arrives.  The worker runs in its
own session (a terminal's Ctrl-C goes to the node, which ends it) and exits
when its stdin closes, e.g. because the node died.
"""

from __future__ import annotations

import os
import pickle
import queue
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Callable

from .simulator import SimulationRequest, SimulationResult, Simulator

#: fraction of the steps between two progress reports (at least)
FEEDBACK_FRACTION = 0.05
#: s of wall time after which progress is reported even between two marks
FEEDBACK_PERIOD = 0.1
_EOF = ("eof", 0)


class WorkerError(RuntimeError):
    """The worker process failed (ended, or raised something other than ``ValueError``)."""


def _read_messages(stream, put) -> None:
    """Unpickle messages from ``stream`` into ``put`` until EOF (then ``_EOF``)."""
    try:
        while True:
            put(pickle.load(stream))
    except (EOFError, OSError, pickle.UnpicklingError, ValueError):
        put(_EOF)


def _send(stream, message) -> None:
    pickle.dump(message, stream, protocol=pickle.HIGHEST_PROTOCOL)
    stream.flush()


class SimulationWorker:
    """Runs ``Simulator.run`` in a child process; see the module doc."""

    def __init__(self):
        self._proc: subprocess.Popen | None = None
        self._inbox: queue.Queue = queue.Queue()
        self._generation = None
        self._run_id = 0

    def _ensure(self) -> None:
        if self._proc is not None and self._proc.poll() is None:
            return
        self._discard()
        env = dict(os.environ)
        root = str(Path(__file__).resolve().parents[2])  # the same armdyn_ros in the child
        env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "armdyn_ros.core.simulation.worker"], stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, env=env, start_new_session=True)
        self._inbox = queue.Queue()
        threading.Thread(target=_read_messages, args=(self._proc.stdout, self._inbox.put),
                         name="armdyn_simulation_reader", daemon=True).start()

    def run(self, snapshot, request: SimulationRequest, max_steps: int, max_samples: int | None,
            progress: Callable[[float, float], None], should_stop: Callable[[], bool],
            poll: float = 0.005) -> SimulationResult:
        """``Simulator(dynamics of snapshot, max_steps, max_samples).run(request)`` in the worker.

        ``progress(fraction, sim_time)`` is called here for each report;
        ``should_stop()`` is polled every ``poll`` s and cancels the run (the
        result then has ``cancelled=True``).  The worker's ``ValueError`` is
        raised as such; any other failure as ``WorkerError``.
        """
        self._ensure()
        self._run_id += 1
        run_id, cancelled, answered = self._run_id, False, False
        send = snapshot if snapshot.generation != self._generation else None
        try:
            _send(self._proc.stdin, ("run", run_id, snapshot.generation, send, request,
                                     int(max_steps), max_samples))
            self._generation = snapshot.generation
            while True:
                try:
                    kind, rid, *payload = self._inbox.get(timeout=poll)
                except queue.Empty:
                    kind, rid = "", run_id
                if kind == "eof":
                    answered = True
                    self._discard()
                    raise WorkerError("simulation worker: the process ended")
                if rid != run_id:
                    continue  # left over from an abandoned run
                if kind == "progress":
                    progress(*payload)
                elif kind == "done":
                    return payload[0]
                elif kind == "error":
                    answered = True
                    self._generation = None  # the worker may lack the model now
                    if payload[0] == "ValueError":
                        raise ValueError(payload[1])
                    raise WorkerError(f"simulation worker: {payload[0]}")
                if not cancelled and should_stop():
                    _send(self._proc.stdin, ("cancel", run_id))
                    cancelled = True
        except OSError:
            self._discard()
            raise WorkerError("simulation worker: the process ended") from None
        except BaseException:
            if not (cancelled or answered) and self._proc is not None:  # abandoned: stop it
                try:
                    _send(self._proc.stdin, ("cancel", run_id))
                except OSError:
                    self._discard()
            raise

    def _discard(self, timeout: float = 0.0) -> None:
        proc, self._proc, self._generation = self._proc, None, None
        if proc is None:
            return
        try:
            proc.stdin.close()  # the worker exits at EOF
        except OSError:
            pass
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        proc.stdout.close()

    def close(self, timeout: float = 2.0) -> None:
        """End the worker (a run in progress is cancelled); killed after ``timeout`` s."""
        if self._proc is not None and self._proc.poll() is None:
            try:
                _send(self._proc.stdin, ("cancel", self._run_id))
            except OSError:
                pass
        self._discard(timeout)


# ------------------------------------------------------------------ worker


class _Reporter:
    """The worker's progress callback: stops on cancel, sends throttled progress."""

    def __init__(self, out, run_id: int, cancel: threading.Event):
        self.out, self.run_id, self.cancel = out, run_id, cancel
        self.next_fraction = 0.0
        self.next_time = 0.0

    def __call__(self, fraction: float, sim_time: float) -> bool:
        if self.cancel.is_set():
            return False
        if fraction >= self.next_fraction - 1e-12 or time.monotonic() >= self.next_time:
            _send(self.out, ("progress", self.run_id, fraction, sim_time))
            while self.next_fraction <= fraction + 1e-12:
                self.next_fraction += FEEDBACK_FRACTION
            self.next_time = time.monotonic() + FEEDBACK_PERIOD
        return True


def serve(inp, out) -> None:
    """The worker: run the requests read from ``inp`` until it closes; replies on ``out``."""
    runs: queue.Queue = queue.Queue()
    cancelled: set[int] = set()  # run ids, also of runs not started yet
    lock = threading.Lock()
    current = {"id": None, "event": threading.Event()}

    def on_message(message) -> None:
        with lock:
            if message[0] == "run":
                runs.put(message)
            elif message[0] == "cancel":
                cancelled.add(message[1])
                if current["id"] == message[1]:
                    current["event"].set()
            else:  # EOF: the node closed us (or died)
                current["event"].set()
                runs.put(None)

    threading.Thread(target=_read_messages, args=(inp, on_message), daemon=True).start()
    dynamics, generation = None, None
    while (message := runs.get()) is not None:
        _, run_id, gen, snapshot, request, max_steps, max_samples = message
        event = threading.Event()
        with lock:
            current["id"], current["event"] = run_id, event
            if run_id in cancelled:
                event.set()
        try:
            if snapshot is not None:
                dynamics, generation = snapshot.make_dynamics(), gen
            if generation != gen:
                raise RuntimeError("no model for this generation")
            simulator = Simulator(dynamics, max_steps, max_samples)
            reply = ("done", run_id, simulator.run(request, _Reporter(out, run_id, event)))
        except ValueError as exc:
            reply = ("error", run_id, "ValueError", str(exc))
        except Exception as exc:  # reported to the node, which answers "internal error"
            reply = ("error", run_id, type(exc).__name__, str(exc))
        with lock:
            cancelled.discard(run_id)
        try:
            _send(out, reply)
        except OSError:
            return


def main() -> None:
    """Entry point of the child: the protocol on the original stdout, prints go to stderr."""
    out = os.fdopen(os.dup(sys.stdout.fileno()), "wb")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())
    serve(sys.stdin.buffer, out)


if __name__ == "__main__":
    main()
