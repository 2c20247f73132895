"""One recording end to end: topic, model, blocks through decode → compute → summary and files.

``analyze_recording`` is the task the fleet runs once per recording (in this
process, a pool worker or a Dask worker): it takes only picklable arguments
and returns the recording's summary document (``summary.RecordingSummary``).
Errors that make the recording unusable raise ``AnalysisError`` with a
one-line reason; a file that breaks part-way is analysed up to there
(``stopped`` in the summary).  When ``stop`` is set (Ctrl-C), the block loop
ends, the outputs are completed with the messages done so far and the
summary says ``interrupted``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from .compute import Stream, finite_rows, select
from .joint_states import IGNORED, MISSING_JOINT, OK, REASONS, WITHHELD, Decoder, Merge, typestore
from .model import ModelError, ModelSettings, load_dynamics, names_a_model, read_params_file
from .output_bag import OutputBag
from .outputs import PlotSeries, Table, write_plots
from .storage import BLOCK, Recording, RecordingError, find_recordings
from .summary import RecordingSummary

JOINT_STATE = "sensor_msgs/msg/JointState"
STRING = "std_msgs/msg/String"
NODE_OUTPUTS = ("/armdyn/joint_torques", "/armdyn/gravity_torques", "/armdyn/external_torques")


class AnalysisError(ValueError):
    """A recording that cannot be analysed (one-line reason naming the recording)."""


@dataclass
class Options:
    """What to compute and write (paths are per recording, see ``fleet.plan``)."""

    urdf: str | None = None
    params_file: str | None = None
    topic: str | None = None
    table: Path | None = None          # the time-series file, or None
    table_format: str = "csv"
    plots: Path | None = None          # folder for the PNG files, or None
    output_bag: Path | None = None
    observer: bool = True
    observer_gain: float | None = None     # None = the YAML's estimation.observer_gain
    residual_threshold: float | None = None   # N·m; None = 5 % of each effort limit (1 N·m without)
    manipulability: bool = True
    block: int = BLOCK


def choose_topic(recording: Recording, topic: str | None) -> str:
    topics = recording.topics()
    if topic:
        if topic not in topics:
            raise AnalysisError(f"{recording.name}: no topic {topic} (topics: "
                                f"{', '.join(sorted(topics)) or 'none'})")
        if topics[topic] != JOINT_STATE:
            raise AnalysisError(f"{recording.name}: {topic} is {topics[topic]}, not {JOINT_STATE}")
        return topic
    # the node's own JointState outputs (recorded beside the inputs) are never the input
    found = sorted(t for t, kind in topics.items() if kind == JOINT_STATE
                   and not t.endswith(NODE_OUTPUTS))
    if not found:
        raise AnalysisError(f"{recording.name}: no {JOINT_STATE} topic (topics: "
                            f"{', '.join(sorted(topics)) or 'none'})")
    if len(found) > 1:
        raise AnalysisError(f"{recording.name}: several {JOINT_STATE} topics ({', '.join(found)}); "
                            "choose one with --topic")
    return found[0]


def recorded_description(recording: Recording) -> str | None:
    """The URDF of a ``robot_description`` (std_msgs/msg/String) message in the recording."""
    topics = recording.topics()
    names = sorted((t for t, kind in topics.items() if kind == STRING and
                    t.rstrip("/").endswith("robot_description")), key=len)
    for name in names:
        raw = recording.first_message(name)
        if raw is not None:
            try:
                return typestore().deserialize_cdr(raw, STRING).data
            except Exception:   # an unreadable String: try the next topic, else no model
                continue
    return None


def model_for(recording: Recording, options: Options) -> ModelSettings:
    description = None
    try:
        if not options.urdf and not _params_has_model(options.params_file):
            description = recorded_description(recording)
        return load_dynamics(options.urdf, options.params_file, description)
    except ModelError as exc:
        raise AnalysisError(f"{recording.name}: {exc}") from None


def _params_has_model(path: str | None) -> bool:
    if not path:
        return False
    return names_a_model(read_params_file(path))


def thresholds(settings: ModelSettings, value: float | None) -> np.ndarray:
    if value is not None:
        return np.full(len(settings.joint_names), float(value))
    limits = settings.effort_limits
    return np.where(np.isfinite(limits), 0.05 * limits, 1.0)


def _unmatched(recording: Recording, topic: str, decoder: Decoder, names: list[str],
               never: list[str] | None = None) -> AnalysisError:
    seen = (decoder.unmatched_names or [[]])[0]
    missing = never or [j for j in names if j not in seen]
    if never:
        seen = [j for j in names if j not in never]
    return AnalysisError(f"{recording.name}: {topic} joint names do not match the model: "
                         f"missing {', '.join(missing)} (the messages name "
                         f"{', '.join(seen) or 'no joints'})")


def analyze_recording(path: str, options: Options, progress: Callable[[int], None] | None = None,
                      stop=None) -> dict:
    """The summary document of one recording (module doc); writes the requested files."""
    try:
        found = find_recordings([path])
    except RecordingError as exc:
        raise AnalysisError(str(exc)) from None
    if len(found) != 1:
        raise AnalysisError(f"{path}: expected one recording, found {len(found)}")
    recording = found[0]
    try:
        topic = choose_topic(recording, options.topic)
        settings = model_for(recording, options)
    except RecordingError as exc:
        raise AnalysisError(str(exc)) from None
    dyn, robot = settings.dynamics, settings.dynamics.robot
    names = settings.joint_names
    gain = options.observer_gain if options.observer_gain is not None else settings.observer_gain
    stream = Stream(dyn, settings.acceleration_mode, settings.filter_cutoff_hz,
                    settings.manipulability_rate_hz, settings.torque_weighting,
                    observer_gain=gain if options.observer else None, effort=settings.measured,
                    estimation=settings.estimation)
    decoder = Decoder(robot)
    merge = Merge(robot, settings.settings.joint_states_max_age)
    summary = RecordingSummary(recording.name, names, settings.effort_limits,
                               thresholds(settings, options.residual_threshold))
    writers: list = []
    try:
        table = bag = None
        if options.table is not None:
            table = Table(options.table, names, options.observer, options.table_format)
            writers.append(table)
        if options.output_bag is not None:
            frame = settings.estimation.frame if settings.estimation else None
            bag = OutputBag(options.output_bag, topic, names, robot.base_frame,
                            frame or robot.tip_frame)
            writers.append(bag)
        series = PlotSeries(_expected(recording, topic)) if options.plots is not None else None
        first = True
        for block in recording.blocks(topic, options.block):
            if stop is not None and stop.is_set():
                summary.interrupted = True
                break
            js = decoder.decode(block.rows, block.items)
            merge.apply(js)   # several drivers: each joint's last value, as the node merges them
            summary.withheld += int(np.count_nonzero(js.status == WITHHELD))
            summary.ignored += int(np.count_nonzero(js.status == IGNORED))
            js.status[(js.status == WITHHELD) | (js.status == IGNORED)] = -1   # not rejections
            ok = js.status == OK
            for code in np.unique(js.status[~ok & (js.status > 0)]):
                summary.reject(REASONS[int(code)], int(np.count_nonzero(js.status == code)))
            if first and not ok.any() and (js.status == MISSING_JOINT).any():
                raise _unmatched(recording, topic, decoder, names)
            first = False
            sel = np.flatnonzero(ok)
            log_ns = block.log_ns[sel]
            with np.errstate(all="ignore"):
                out = stream.compute(js.stamps[sel], js.q[sel], js.v[sel], js.effort[sel],
                                     log_t=log_ns * 1e-9, manipulability=options.manipulability,
                                     present=js.present[sel] if merge.used else None)
            finite = finite_rows(out)
            if not finite.all():   # the node rejects these (values too large) and publishes nothing
                summary.reject("non_finite_result", int(np.count_nonzero(~finite)))
                out, sel, log_ns = select(out, finite), sel[finite], log_ns[finite]
            summary.update(out)
            if table is not None:
                table.write(out, log_ns)
            if bag is not None:
                bag.write(js.sec[sel], js.nanosec[sel], log_ns, out)
            if series is not None:
                series.add(out)
            if progress is not None:
                progress(len(block))
        summary.stopped = recording.stopped
        if summary.messages == 0 and not summary.interrupted:
            if summary.rejected.get("missing_joint") or (summary.withheld and merge.never_seen()):
                raise _unmatched(recording, topic, decoder, names, merge.never_seen())
            if not summary.stopped:
                raise AnalysisError(f"{recording.name}: no usable {topic} messages "
                                    f"(rejected: {summary.rejected or 'none recorded'})")
        if series is not None:
            write_plots(options.plots, _stem(recording), series, names, settings.effort_limits,
                        robot.total_mass, dyn.gravity, robot.base_frame, summary.threshold)
        for writer in writers:
            writer.finish()
        writers.clear()
    finally:
        for writer in writers:   # an error: nothing half-written stays
            writer.abort()
    return summary.as_dict()


def _stem(recording: Recording) -> str:
    path = recording.path
    return path.stem if path.is_file() else path.name


def _expected(recording: Recording, topic: str) -> int:
    """Message count from rosbag2 metadata when there is one (for the plot stride), else a guess."""
    meta = recording.path / "metadata.yaml"
    if meta.is_file():
        import yaml
        try:
            info = yaml.safe_load(meta.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
            for entry in info.get("topics_with_message_count", []):
                if entry["topic_metadata"]["name"] == topic:
                    return int(entry["message_count"])
        except (KeyError, TypeError, ValueError, yaml.YAMLError):
            pass
    size = sum(f.stat().st_size for f in recording.files)
    return max(1, size // 200)
