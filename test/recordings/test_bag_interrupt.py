"""Ctrl-C during ``armdyn bag analyze``: exit 130, every output complete with what was done.

A 120,000-message recording is analysed with a table and an output bag; SIGINT
is sent once the progress bar shows the first messages.  The summary says
``interrupted``, the table has exactly the messages the summary counts, the
output bag is a complete MCAP that rosbags reads with that many messages per
topic, and no temporary file is left.
"""

from __future__ import annotations

import json
import signal
import subprocess

import numpy as np
from rosbags.rosbag2 import Reader, StoragePlugin, Writer

from bag_helpers import ARMDYN, CONFIG, JS, ROOT, UR5E, read_table
from armdyn_ros.recordings.joint_states import typestore
from armdyn_ros.recordings.output_bag import _joint_state_template


def _long_recording(path, k: int = 120_000):
    template = _joint_state_template(UR5E, "", velocity=True)
    t = 1.7e9 + 1e-3 * np.arange(k)
    ns = np.round(t * 1e9).astype(np.int64)
    q = 0.3 * np.sin(np.outer(t - t[0], np.linspace(0.2, 0.9, 6)))
    rows = template.rows(ns // 1_000_000_000, ns % 1_000_000_000, [q, np.cos(q), np.zeros_like(q)])
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/joint_states", JS, typestore=typestore())
        for i, stamp in enumerate(ns.tolist()):
            writer.write(conn, stamp, rows[i].tobytes())
    return k


def test_ctrl_c_completes_the_outputs_with_what_was_done(tmp_path):
    total = _long_recording(tmp_path / "long")
    proc = subprocess.Popen(
        [str(ARMDYN), "bag", "analyze", str(tmp_path / "long"), "--params-file",
         str(CONFIG / "ur5e.yaml"), "--json", str(tmp_path / "s.json"), "--output",
         str(tmp_path / "out"), "--no-plots", "--output-bag", str(tmp_path / "dyn.mcap"),
         "--progress"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    seen = b""
    while b"msg" not in seen or b" 0.00 msg" in seen.rsplit(b"\r", 1)[-1]:
        chunk = proc.stderr.read1(256)
        assert chunk, f"no progress before exit: {seen!r}"
        seen += chunk
        if b"k msg" in seen or any(f"{d} msg".encode() in seen for d in range(1, 10)):
            break
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=300)
    err = (seen + err).decode()
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "interrupted" in err
    doc = json.loads((tmp_path / "s.json").read_text())
    assert doc["interrupted"] is True
    done = doc["messages"]
    assert 0 < done < total
    assert doc["per_recording"][0]["interrupted"] is True
    assert read_table(tmp_path / "out" / "long.csv")["stamp"].size == done
    with Reader(tmp_path / "dyn.mcap") as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert sum(1 for _ in reader.messages()) == sum(counts.values())
    assert counts["/armdyn/joint_torques"] == counts["/armdyn/base_wrench"] == done
    assert not [p for p in tmp_path.rglob("*") if ".partial" in p.name]
