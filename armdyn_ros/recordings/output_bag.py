"""A new MCAP bag with the computed topics, under the node's names, at the input stamps.

Topics (``<ns>`` = the namespace of the analysed ``joint_states`` topic, the
node's default name ``armdyn``): ``<ns>/armdyn/joint_torques`` (JointState:
τ in ``effort``, position and velocity echoed), ``<ns>/armdyn/gravity_torques``
(JointState: G in ``effort``, position echoed, no velocity),
``<ns>/armdyn/base_wrench`` (WrenchStamped, frame_id = base frame) and, when
efforts were recorded, ``<ns>/armdyn/external_torques`` (JointState: τ_ext in
``effort``) and ``<ns>/armdyn/estimated_wrench`` (WrenchStamped at
``estimation.frame``), at the node's ``estimation.max_rate_hz``.  Header stamps are the input messages' stamps and the log times
their log times, so originals and dynamics play side by side (Foxglove,
PlotJuggler).  The messages are the node's, byte for byte apart from CDR
padding.

Messages are built for a whole block at once: one message per topic is
serialised by rosbags with sentinel values, the stamp and value offsets are
found in its bytes, and the block's messages are rows of a numpy array
patched in those columns.  The bag is written with rosbags' writer into a
temporary path next to the target and renamed into place when complete
(``finish``); ``abort`` removes it.
"""

from __future__ import annotations

import os
import shutil
import struct
from pathlib import Path

import numpy as np

from .joint_states import typestore

JOINT_STATE, WRENCH = "sensor_msgs/msg/JointState", "geometry_msgs/msg/WrenchStamped"
_SENTINEL_SEC, _SENTINEL_NSEC = 0x5A5A5A5A, 0x3C3C3C3C


def output_namespace(topic: str) -> str:
    """``/ns/joint_states`` → ``/ns/armdyn`` (the node's private names in that namespace)."""
    parent = topic.rsplit("/", 1)[0].strip("/") if "/" in topic else ""
    return f"/{parent}/armdyn" if parent else "/armdyn"


def _sentinels(count: int, tag: int) -> np.ndarray:
    return np.array([float(f"{tag}{i + 1}.{tag}{i + 7}25") for i in range(count)])


class Template:
    """One message type's bytes with the stamp and float64 value columns located."""

    def __init__(self, raw: bytes, groups: list[np.ndarray]):
        self.raw = np.frombuffer(raw, np.uint8)
        stamp = struct.pack("<iI", _SENTINEL_SEC, _SENTINEL_NSEC)
        self.stamp_at = raw.index(stamp)
        self.offsets = []
        for values in groups:
            if not values.size:
                self.offsets.append(None)
                continue
            at = raw.index(values.astype("<f8").tobytes())
            self.offsets.append(at)

    def rows(self, sec: np.ndarray, nanosec: np.ndarray, values: list) -> np.ndarray:
        k = sec.shape[0]
        if k == 0:
            return np.empty((0, self.raw.size), np.uint8)
        out = np.tile(self.raw, (k, 1))
        out[:, self.stamp_at:self.stamp_at + 4] = sec.astype("<i4").view(np.uint8).reshape(k, 4)
        out[:, self.stamp_at + 4:self.stamp_at + 8] = nanosec.astype("<u4").view(np.uint8).reshape(k, 4)
        for at, block in zip(self.offsets, values):
            if at is None or block is None:
                continue
            data = np.ascontiguousarray(block, dtype="<f8")
            out[:, at:at + data.shape[1] * 8] = data.view(np.uint8).reshape(k, -1)
        return out


def _joint_state_template(names: list[str], frame: str, velocity: bool) -> Template:
    ts = typestore()
    t = ts.types
    n = len(names)
    groups = [_sentinels(n, 1), _sentinels(n if velocity else 0, 2), _sentinels(n, 3)]
    msg = t[JOINT_STATE](
        header=t["std_msgs/msg/Header"](
            stamp=t["builtin_interfaces/msg/Time"](sec=_SENTINEL_SEC, nanosec=_SENTINEL_NSEC),
            frame_id=frame),
        name=list(names), position=groups[0], velocity=groups[1], effort=groups[2])
    return Template(bytes(ts.serialize_cdr(msg, JOINT_STATE)), groups)


def _wrench_template(frame: str) -> Template:
    ts = typestore()
    t = ts.types
    values = _sentinels(6, 4)
    vec = t["geometry_msgs/msg/Vector3"]
    msg = t[WRENCH](
        header=t["std_msgs/msg/Header"](
            stamp=t["builtin_interfaces/msg/Time"](sec=_SENTINEL_SEC, nanosec=_SENTINEL_NSEC),
            frame_id=frame),
        wrench=t["geometry_msgs/msg/Wrench"](force=vec(*values[:3]), torque=vec(*values[3:])))
    return Template(bytes(ts.serialize_cdr(msg, WRENCH)), [values])


class OutputBag:
    """Writes the computed topics of one recording block by block (module doc)."""

    def __init__(self, target: Path, input_topic: str, joint_names: list[str], base_frame: str,
                 estimation_frame: str | None = None):
        from rosbags.rosbag2 import StoragePlugin, Writer
        self.target = Path(target)
        self.single_file = self.target.suffix.lower() == ".mcap"
        self.tmp = self.target.with_name(f".{self.target.name}.partial-{os.getpid()}")
        if self.tmp.exists():
            shutil.rmtree(self.tmp)
        self.target.parent.mkdir(parents=True, exist_ok=True)
        self.writer = Writer(self.tmp, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        ns = output_namespace(input_topic)
        ts = typestore()
        self.torques = self.writer.add_connection(f"{ns}/joint_torques", JOINT_STATE, typestore=ts)
        self.gravity = self.writer.add_connection(f"{ns}/gravity_torques", JOINT_STATE, typestore=ts)
        self.wrench = self.writer.add_connection(f"{ns}/base_wrench", WRENCH, typestore=ts)
        self.external = None
        self._ns = ns
        self._t_state = _joint_state_template(joint_names, base_frame, velocity=True)
        self._t_gravity = _joint_state_template(joint_names, base_frame, velocity=False)
        self._t_wrench = _wrench_template(base_frame)
        self._t_external = _joint_state_template(joint_names, base_frame, velocity=False)
        self._t_estimated = _wrench_template(estimation_frame or base_frame)
        self.messages = 0

    def write(self, sec, nanosec, log_ns, out) -> None:
        """One block of ``compute.Outputs`` (with the input stamps and log times, ns)."""
        if not len(sec):
            return
        streams = [(self.torques, self._t_state.rows(sec, nanosec, [out.q, out.v, out.torque])),
                   (self.gravity, self._t_gravity.rows(sec, nanosec, [out.q, None, out.gravity])),
                   (self.wrench, self._t_wrench.rows(sec, nanosec, [out.base_wrench]))]
        due = None
        if out.external is not None and out.estimation_due.any():
            if self.external is None:
                ts = typestore()
                self.external = self.writer.add_connection(
                    f"{self._ns}/external_torques", JOINT_STATE, typestore=ts)
                self.estimated = self.writer.add_connection(
                    f"{self._ns}/estimated_wrench", WRENCH, typestore=ts)
            due = out.estimation_due
            ext = self._t_external.rows(sec[due], nanosec[due], [out.q[due], None, out.external[due]])
            est = self._t_estimated.rows(sec[due], nanosec[due], [out.estimated_wrench[due]])
        write = self.writer.write
        times = log_ns.tolist()
        flags = due.tolist() if due is not None else None
        j = 0
        for i, ts in enumerate(times):
            for conn, rows in streams:
                write(conn, ts, rows[i].tobytes())
            if flags is not None and flags[i]:   # at the node's estimation.max_rate_hz
                write(self.external, ts, ext[j].tobytes())
                write(self.estimated, ts, est[j].tobytes())
                j += 1
        self.messages += len(times)

    def finish(self) -> Path:
        """Close and move into place (replacing an older output); returns the path."""
        self.writer.close()
        source = self.tmp
        if self.single_file:
            source = next(self.tmp.glob("*.mcap"))
        old = None
        if self.target.exists():
            old = self.target.with_name(f".{self.target.name}.old-{os.getpid()}")
            os.replace(self.target, old)
        os.replace(source, self.target)
        for leftover in (self.tmp, old):
            if leftover is not None and leftover.exists():
                shutil.rmtree(leftover) if leftover.is_dir() else leftover.unlink()
        return self.target

    def abort(self) -> None:
        """Remove everything written (nothing appears at the target)."""
        try:
            self.writer.close()
        except Exception:   # a writer that failed half-way: its files go anyway
            pass
        shutil.rmtree(self.tmp, ignore_errors=True)
