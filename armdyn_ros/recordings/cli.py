"""``armdyn bag analyze``: arguments, progress, Ctrl-C, exit codes (docs/recordings.md).

Exit codes: 0 every recording analysed completely; 1 internal error (a bug:
one line naming the exception); 2 unusable input (no
such recording, not a bag, no or several JointState topics, no model,
joint names that do not match the model, bad option; nothing written);
3 some recording stopped early (truncated or corrupted file: analysed up to
where it broke) or failed while others succeeded (the summary says which);
4 ``--scheduler`` given but Dask missing or the cluster unreachable;
130 interrupted by Ctrl-C (the outputs hold what was done; the summary says
``interrupted``).  Errors are one line on stderr, never a traceback.
"""

from __future__ import annotations

import json
import os
import signal
import sys
from pathlib import Path

EXIT_OK, EXIT_INTERNAL, EXIT_INPUT, EXIT_INCOMPLETE, EXIT_SCHEDULER = 0, 1, 2, 3, 4
EXIT_INTERRUPTED = 130


def add_parser(sub) -> None:
    """``bag analyze`` under the ``armdyn`` parser's subcommands."""
    bag = sub.add_parser("bag", help="analyse recorded bags offline (no ROS needed)")
    what = bag.add_subparsers(dest="bag_command", required=True)
    p = what.add_parser(
        "analyze", help="the dynamics of every recorded joint state",
        description="Compute over recorded joint_states what armdyn_node would publish "
                    "(τ, G, base wrench, manipulability, residual and external torques where "
                    "efforts were recorded); see docs/recordings.md.")
    p.add_argument("recordings", nargs="+", metavar="RECORDING",
                   help="rosbag2 folder, .mcap or .db3 file, or a folder of recordings")
    model = p.add_mutually_exclusive_group()
    model.add_argument("--urdf", help="URDF file of the robot (default: robot_description in the bag)")
    model.add_argument("--params-file", help="per-robot YAML (ros__parameters) as for armdyn_node")
    p.add_argument("--topic", help="the sensor_msgs/msg/JointState topic (default: the only one)")
    p.add_argument("--json", help="write the summary as JSON to this file")
    p.add_argument("--output", help="folder for the time-series table and the plots")
    p.add_argument("--format", choices=("csv", "parquet"), default="csv",
                   help="time-series table format in --output (default csv; parquet needs pyarrow)")
    p.add_argument("--no-table", action="store_true", help="no time-series table in --output")
    p.add_argument("--no-plots", action="store_true", help="no PNG plots in --output")
    p.add_argument("--output-bag", help="write the computed topics to a new MCAP bag (PATH.mcap: "
                   "one file; else a rosbag2 folder; several recordings: a folder of .mcap files)")
    p.add_argument("--no-observer", action="store_true",
                   help="skip the momentum observer (external torques)")
    p.add_argument("--observer-gain", type=float,
                   help="observer gain K in 1/s (default estimation.observer_gain, 50)")
    p.add_argument("--residual-threshold", type=float,
                   help="N·m for residual/external-torque intervals (default 5%% of each "
                        "effort limit, 1 N·m where none)")
    p.add_argument("--no-manipulability", action="store_true", help="skip the manipulability")
    p.add_argument("--workers", type=int, help="local processes, one recording each "
                   "(default: the number of cores)")
    p.add_argument("--scheduler", help="Dask scheduler address (tcp://host:8786): run the "
                   "recordings on that cluster (needs dask[distributed])")
    p.add_argument("--progress", action="store_true", help="progress bar even when stderr is not a TTY")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--quiet", action="store_true", help="no printed summary table")


class _Progress:
    """Messages (one recording in this process) or recordings done, on stderr."""

    def __init__(self, enabled: bool, total_recordings: int):
        self.bar = None
        if not enabled:
            return
        try:
            from tqdm import tqdm
        except ImportError:
            return
        if total_recordings == 1:
            self.bar = tqdm(unit=" msg", unit_scale=True, file=sys.stderr, desc="joint states")
        else:
            self.bar = tqdm(total=total_recordings, unit=" recording", file=sys.stderr,
                            desc="recordings")
        self.single = total_recordings == 1

    def messages(self, count: int) -> None:
        if self.bar is not None and self.single:
            self.bar.update(count)

    def recording(self, result) -> None:
        if self.bar is not None and not self.single:
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _write_json(doc: dict, path: str) -> None:
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(f".{target.name}.partial-{os.getpid()}")
    with open(tmp, "w", encoding="utf-8") as handle:
        json.dump(doc, handle, indent=1, allow_nan=False)
        handle.write("\n")
    os.replace(tmp, target)


def analyze(args) -> int:
    """Run ``armdyn bag analyze``; returns the exit code (module doc)."""
    from . import fleet
    from .analyze import AnalysisError, Options
    from .outputs import TableError
    from .storage import RecordingError, find_recordings
    what = "armdyn bag analyze"
    if args.workers is not None and args.workers < 1:
        print(f"{what}: --workers must be >= 1", file=sys.stderr)
        return EXIT_INPUT
    try:
        recordings = find_recordings(args.recordings)
    except RecordingError as exc:
        print(f"{what}: {exc}", file=sys.stderr)
        return EXIT_INPUT
    output = Path(args.output) if args.output else None
    options = Options(urdf=args.urdf, params_file=args.params_file, topic=args.topic,
                      observer=not args.no_observer, observer_gain=args.observer_gain,
                      residual_threshold=args.residual_threshold,
                      manipulability=not args.no_manipulability)
    paths = [r.name for r in recordings]
    tasks = fleet.plan(paths, options, output, Path(args.output_bag) if args.output_bag else None,
                       None if args.no_table else args.format, not args.no_plots)
    if args.format == "parquet" and output is not None and not args.no_table:
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            print(f"{what}: --format parquet needs pyarrow (pip install pyarrow)", file=sys.stderr)
            return EXIT_INPUT
    show = not args.no_progress and (args.progress or sys.stderr.isatty())
    progress = _Progress(show, len(tasks))
    stop = fleet.stop_event()
    previous = signal.getsignal(signal.SIGINT)

    def on_sigint(signum, frame):
        if stop.is_set():   # a second Ctrl-C: stop at once
            raise KeyboardInterrupt
        stop.set()
        print(f"\n{what}: stopping after the current block (Ctrl-C again to abort)",
              file=sys.stderr)
    signal.signal(signal.SIGINT, on_sigint)
    try:
        doc = fleet.run(tasks, args.workers, args.scheduler, stop=stop,
                        on_done=progress.recording, progress=progress.messages)
    except (AnalysisError, ValueError) as exc:   # ValueError: recordings of different joints
        print(f"{what}: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except TableError as exc:
        print(f"{what}: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except fleet.SchedulerError as exc:
        print(f"{what}: {exc}", file=sys.stderr)
        return EXIT_SCHEDULER
    except KeyboardInterrupt:   # a second Ctrl-C: nothing more is written
        print(f"{what}: aborted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:   # a bug or an environment failure: one line, never a traceback
        print(f"{what}: internal error ({type(exc).__name__}: {exc})", file=sys.stderr)
        return EXIT_INTERNAL
    finally:
        signal.signal(signal.SIGINT, previous)
        progress.close()
    # a Ctrl-C during the last block leaves nothing cut: then the run is complete
    interrupted = stop.is_set() and (
        any(r["interrupted"] for r in doc.get("per_recording", []))
        or any(f["error"] == fleet.NOT_RUN for f in doc["failed"]))
    doc["interrupted"] = interrupted
    if not doc["recordings"] and doc["failed"] and not interrupted:
        for failure in doc["failed"]:
            print(f"{what}: {failure['error']}", file=sys.stderr)
        return EXIT_INPUT
    if args.json:
        _write_json(doc, args.json)
    if not args.quiet:
        from .summary import format_table
        if doc["recordings"]:
            sys.stdout.write(format_table(doc))
    for failure in doc["failed"]:
        print(f"{what}: FAILED {failure['error']}", file=sys.stderr)
    for rec in doc.get("per_recording", []):
        if rec["stopped"]:
            print(f"{what}: {rec['stopped']}", file=sys.stderr)
    if interrupted:
        print(f"{what}: interrupted; the outputs hold the {doc['messages']} joint states "
              "analysed so far", file=sys.stderr)
        return EXIT_INTERRUPTED
    if doc["failed"] or doc.get("incomplete"):
        return EXIT_INCOMPLETE
    return EXIT_OK
