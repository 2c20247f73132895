"""Many recordings at once: one task per recording, merged into one summary.

``run`` plans one ``analyze.analyze_recording`` task per recording (output
paths made unique per recording), runs them

* in this process (``workers`` = 1, or a single recording),
* in a local process pool (``workers`` > 1; default the number of cores), or
* on a Dask distributed cluster (``scheduler`` = its address, e.g.
  ``tcp://host:8786``, or a ``distributed.Client``/``LocalCluster`` given by
  the caller), the same function and arguments shipped to the workers,

and merges the per-recording summaries in input order (``summary.merge``),
so every way gives the same document.  Each task reads its recording from a
path: on a cluster, every worker must see the recordings (and write the
outputs) at the same paths (a shared file system or object-store mount).

A recording that fails is reported in ``failed`` ([{recording, error}]) and
the others go on.  Ctrl-C sets a stop event that the local workers check
between blocks: they complete their outputs with what was done and return
(``interrupted``); Dask tasks not finished are cancelled and listed as
failed with ``interrupted``.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Callable

from .analyze import AnalysisError, Options, analyze_recording
from .summary import merge

_STOP = None   # the pool's stop event, set in each worker by ``_init_worker``
NOT_RUN = "interrupted before it ran"


class SchedulerError(RuntimeError):
    """--scheduler given but Dask is missing or the cluster cannot be reached."""


def plan(paths: list[str], options: Options, output_dir: Path | None, output_bag: Path | None,
         table_format: str | None, plots: bool) -> list[tuple[str, Options]]:
    """(recording path, its Options) per recording; output names from the recording names."""
    stems: dict[str, int] = {}
    tasks = []
    for path in paths:
        p = Path(path)
        stem = p.stem if p.is_file() else p.name
        count = stems.get(stem, 0)
        stems[stem] = count + 1
        if count:
            stem = f"{stem}_{count}"
        opts = replace(options)
        if output_dir is not None:
            if table_format:
                opts.table = output_dir / f"{stem}.{table_format}"
                opts.table_format = table_format
            if plots:
                opts.plots = output_dir
        if output_bag is not None:
            opts.output_bag = output_bag if len(paths) == 1 else output_bag / f"{stem}_armdyn.mcap"
        tasks.append((path, opts))
    return tasks


def _task(path: str, options: Options) -> dict:
    """A task's result: {"summary": doc} or {"error": one line} (picklable either way)."""
    try:
        return {"summary": analyze_recording(path, options, stop=_STOP)}
    except AnalysisError as exc:
        return {"error": str(exc)}
    except Exception as exc:   # one recording's unexpected failure must not sink the others
        return {"error": f"{path}: {type(exc).__name__}: {exc}"}


def _init_worker(stop) -> None:
    global _STOP
    _STOP = stop
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # the parent handles Ctrl-C


def _results_doc(paths: list[str], results: list[dict | None]) -> dict:
    docs = [r["summary"] for r in results if r and "summary" in r]
    failed = [{"recording": p, "error": r["error"] if r else NOT_RUN}
              for p, r in zip(paths, results) if not r or "error" in r]
    if docs:
        doc = merge(docs)
    else:
        doc = {"recordings": [], "messages": 0, "joint_names": [], "peak_effort": {},
               "peak_gravity": {}, "effort_limit_violations": []}
    doc["failed"] = failed
    return doc


def run(tasks: list[tuple[str, Options]], workers: int | None = None, scheduler=None,
        stop=None, on_done: Callable[[dict], None] | None = None, progress=None) -> dict:
    """The merged summary of the planned tasks (``failed`` lists the ones that failed).

    ``stop``: an event (``multiprocessing`` context ``fork``'s, see ``stop_event``)
    that ends the work at the next block when set (the CLI sets it on Ctrl-C).
    """
    paths = [p for p, _ in tasks]
    results: list[dict | None] = [None] * len(tasks)
    if scheduler is not None:
        return _run_dask(tasks, scheduler, stop, on_done)
    workers = (os.cpu_count() or 1) if workers is None else max(1, workers)
    if workers == 1 or len(tasks) == 1:
        for i, (path, opts) in enumerate(tasks):
            if stop is not None and stop.is_set():
                break
            try:
                results[i] = {"summary": analyze_recording(path, opts, progress=progress, stop=stop)}
            except AnalysisError as exc:
                if len(tasks) == 1:
                    raise
                results[i] = {"error": str(exc)}
            if on_done:
                on_done(results[i])
        return _results_doc(paths, results)
    with ProcessPoolExecutor(min(workers, len(tasks)), mp_context=_CONTEXT,
                             initializer=_init_worker, initargs=(stop,)) as pool:
        futures = [pool.submit(_task, path, opts) for path, opts in tasks]
        for i, future in enumerate(futures):
            results[i] = future.result()
            if on_done:
                on_done(results[i])
    return _results_doc(paths, results)


_CONTEXT = multiprocessing.get_context("fork" if os.name == "posix" else "spawn")


def stop_event():
    """An event that the pool's workers share (set it to stop them between blocks)."""
    return _CONTEXT.Event()


def _run_dask(tasks, scheduler, stop, on_done) -> dict:
    try:
        from distributed import Client
    except ImportError:
        raise SchedulerError("--scheduler needs Dask distributed "
                             "(pip install 'dask[distributed]')") from None
    own = not isinstance(scheduler, Client)
    try:
        client = Client(scheduler, timeout=10) if own else scheduler
    except (OSError, TimeoutError, ValueError) as exc:
        raise SchedulerError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
    from distributed import wait
    paths = [p for p, _ in tasks]
    results: list[dict | None] = [None] * len(tasks)
    try:
        futures = [client.submit(_task, path, opts, key=f"armdyn-bag-{i}-{os.getpid()}-{id(tasks)}",
                                 pure=False) for i, (path, opts) in enumerate(tasks)]
        pending = set(futures)
        while pending:
            if stop is not None and stop.is_set():
                client.cancel(list(pending))
                break
            done, pending = wait(list(pending), timeout=0.5, return_when="FIRST_COMPLETED")
            for future in done:
                i = futures.index(future)
                results[i] = future.result()
                if on_done:
                    on_done(results[i])
    finally:
        if own:
            client.close()
    return _results_doc(paths, results)
