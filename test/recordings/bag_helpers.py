"""Helpers of the recordings tests: messages serialised by rosbags, bags written by rosbags.

``joint_state_bytes`` builds a sensor_msgs/msg/JointState (CDR, as rosbag2 stores
it), ``write_bag`` writes topics {name: (type, [(log time ns, bytes)])} as a
rosbag2 folder in either storage format, ``run_cli`` runs ``armdyn bag
analyze`` as the user does (the console script, in a subprocess).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer

from armdyn_ros.recordings.joint_states import typestore

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "config"
ARMDYN = Path(sys.executable).parent / "armdyn"
UR5E = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
        "wrist_2_joint", "wrist_3_joint"]
JS, STRING = "sensor_msgs/msg/JointState", "std_msgs/msg/String"
STORAGE = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}


def split_stamp(t: float) -> tuple[int, int]:
    ns = int(round(t * 1e9))
    return ns // 1_000_000_000, ns % 1_000_000_000


def joint_state_bytes(names, t: float, position, velocity=(), effort=(), frame: str = "") -> bytes:
    ts = typestore()
    T = ts.types
    sec, nanosec = split_stamp(t)
    msg = T[JS](header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
        sec=sec, nanosec=nanosec), frame_id=frame), name=list(names),
        position=np.asarray(position, dtype=float), velocity=np.asarray(velocity, dtype=float),
        effort=np.asarray(effort, dtype=float))
    return bytes(ts.serialize_cdr(msg, JS))


def string_bytes(text: str) -> bytes:
    ts = typestore()
    return bytes(ts.serialize_cdr(ts.types[STRING](data=text), STRING))


def write_bag(path: Path, storage: str, topics: dict, compress: bool = False) -> Path:
    """A rosbag2 folder at ``path`` with ``topics`` = {name: (type, [(log_ns, bytes)])}
    (``compress``: zstd per MCAP chunk / per SQLite3 message, as rosbag2 does)."""
    from rosbags.rosbag2 import CompressionFormat, CompressionMode
    ts = typestore()
    writer = Writer(path, version=9, storage_plugin=STORAGE[storage])
    if compress:
        writer.set_compression(CompressionMode.STORAGE if storage == "mcap" else
                               CompressionMode.MESSAGE, CompressionFormat.ZSTD)
    with writer:
        conns = {name: writer.add_connection(name, kind, typestore=ts)
                 for name, (kind, _) in topics.items()}
        merged = sorted((log_ns, i, name, raw) for name, (_, msgs) in topics.items()
                        for i, (log_ns, raw) in enumerate(msgs))
        for log_ns, _, name, raw in merged:
            writer.write(conns[name], log_ns, raw)
    return path


def storage_file(bag: Path) -> Path:
    return next(p for p in bag.iterdir() if p.suffix in (".mcap", ".db3"))


def synthetic_states(names, t, q, v, e=None) -> list[tuple[int, bytes]]:
    """[(log ns, JointState bytes)] for stamps t (k,) and arrays (k, n)."""
    out = []
    for i, ti in enumerate(t):
        out.append((int(round(ti * 1e9)) + 1000, joint_state_bytes(
            names, ti, q[i], v[i], () if e is None else e[i])))
    return out


def run_cli(*args, cwd=None) -> tuple[int, str, str]:
    proc = subprocess.run([str(ARMDYN), "bag", "analyze", *map(str, args)], cwd=cwd or ROOT,
                          capture_output=True, text=True, timeout=600)
    return proc.returncode, proc.stdout, proc.stderr


def read_json(path) -> dict:
    return json.loads(Path(path).read_text())


def read_topic(bag: Path, topic: str, kind: str = JS) -> list:
    """[(log ns, deserialised message)] of ``topic`` by rosbags' own reader."""
    from rosbags.rosbag2 import Reader
    ts = typestore()
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [(t, ts.deserialize_cdr(raw, kind)) for _, t, raw in reader.messages(conns)]


def read_table(path) -> dict:
    """The CSV table as {column: float array} (empty cells NaN)."""
    import csv
    with open(path, newline="", encoding="utf-8") as handle:
        rows = list(csv.reader(handle))
    head, body = rows[0], rows[1:]
    return {name: np.array([float(r[i]) if r[i] else np.nan for r in body])
            for i, name in enumerate(head)}
