"""The summary of one recording, built block by block, and of many, merged.

The JSON document (CONTRACT "Recordings") has the contract's keys —
``recordings``, ``messages``, ``joint_names``, ``peak_effort`` and
``peak_gravity`` per joint ({value: signed at the largest magnitude, stamp}),
``effort_limit_violations`` — plus:

* ``effort_limit_violations``: one entry per episode (consecutive messages of
  one joint over its URDF effort limit), at the message of the episode's
  largest |τ|, with the episode's ``start``/``end`` stamps, ``messages`` and
  ``recording``; at most ``MAX_EVENTS`` per recording (``violations_total``
  counts them all);
* ``largest_residuals`` per joint (measured effort − model τ) and, when the
  observer ran, ``peak_external_torque``; ``residual_intervals`` /
  ``external_torque_intervals``: episodes above ``threshold`` per joint;
* ``near_singular_intervals``: runs of manipulability samples flagged
  near-singular ([start, end] stamps); ``collision_intervals``: runs of
  messages where the node's collision detector (``estimation.threshold.*``)
  says detected;
* ``peak_base_wrench`` per component (fx … tz) and of |F| and |M|;
* ``per_recording``: messages, rejected messages by reason, stamps covered,
  and ``stopped`` (where a broken file ended, else null); ``incomplete``
  (the recordings whose reading stopped early or was interrupted).

Every peak also names its ``recording``.  Merging is deterministic (input
order breaks ties), so a parallel run gives the same document as one by one.
"""

from __future__ import annotations

import math

import numpy as np

MAX_EVENTS = 1000
WRENCH_NAMES = ("fx", "fy", "fz", "tx", "ty", "tz")


def _num(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


class Peaks:
    """Signed value at the largest |x| per column, with its stamp (NaN rows ignored)."""

    def __init__(self, names: list[str], recording: str):
        self.names = list(names)
        self.recording = recording
        m = len(names)
        self.magnitude = np.full(m, -1.0)
        self.value = np.zeros(m)
        self.stamp = np.zeros(m)

    def update(self, t: np.ndarray, x: np.ndarray) -> None:
        if not len(t):
            return
        mag = np.abs(x)
        mag = np.where(np.isnan(mag), -1.0, mag)
        rows = np.argmax(mag, axis=0)
        cols = np.arange(x.shape[1])
        best = mag[rows, cols]
        better = best > self.magnitude
        self.magnitude[better] = best[better]
        self.value[better] = x[rows, cols][better]
        self.stamp[better] = t[rows][better]

    def as_dict(self) -> dict:
        return {name: {"value": _num(self.value[j]), "stamp": _num(self.stamp[j]),
                       "recording": self.recording}
                for j, name in enumerate(self.names) if self.magnitude[j] >= 0.0}


class Episodes:
    """Runs of consecutive messages where |x| > limit, per column, across blocks."""

    def __init__(self, names: list[str], limits: np.ndarray, recording: str, value_key: str):
        self.names = list(names)
        self.limits = np.asarray(limits, dtype=float)
        self.recording = recording
        self.key = value_key
        self.open: dict[int, dict] = {}
        self.events: list[dict] = []
        self.total = 0

    def update(self, t: np.ndarray, x: np.ndarray) -> None:
        if not len(t):
            return
        over = np.abs(x) > self.limits   # NaN compares False
        for j in range(x.shape[1]):
            col = over[:, j]
            event = self.open.pop(j, None)   # an episode still open at the end of the last block
            if not col.any():
                if event is not None:
                    self._close(event)
                continue
            edges = np.flatnonzero(np.diff(np.concatenate([[0], col.view(np.int8), [0]])))
            for start, stop in zip(edges[::2].tolist(), edges[1::2].tolist()):
                seg = x[start:stop, j]
                i = int(np.argmax(np.abs(seg)))
                if event is not None and start == 0:
                    self._extend(event, t, seg, start, stop, i)
                else:
                    if event is not None:
                        self._close(event)
                    event = {"joint": self.names[j], "stamp": float(t[start + i]),
                             self.key: float(seg[i]), "limit": float(self.limits[j]),
                             "start": float(t[start]), "end": float(t[stop - 1]),
                             "messages": int(stop - start), "recording": self.recording}
                if stop == len(t):
                    self.open[j] = event
                else:
                    self._close(event)
                event = None

    def _extend(self, event: dict, t, seg, start, stop, i) -> None:
        if abs(seg[i]) > abs(event[self.key]):
            event["stamp"], event[self.key] = float(t[start + i]), float(seg[i])
        event["end"] = float(t[stop - 1])
        event["messages"] += int(stop - start)

    def _close(self, event: dict) -> None:
        self.total += 1
        if len(self.events) < MAX_EVENTS:
            self.events.append(event)

    def finish(self) -> list[dict]:
        for j in sorted(self.open):
            self._close(self.open.pop(j))
        return self.events


class Intervals:
    """Runs of True in a flag sampled at some messages ([start, end] stamps)."""

    def __init__(self, recording: str):
        self.recording = recording
        self.current: list | None = None
        self.events: list[dict] = []

    def update(self, t: np.ndarray, flag: np.ndarray) -> None:
        for ti, f in zip(t.tolist(), flag.tolist()):
            if f:
                if self.current is None:
                    self.current = [ti, ti, 0]
                self.current[1] = ti
                self.current[2] += 1
            elif self.current is not None:
                self._close()

    def _close(self) -> None:
        start, end, count = self.current
        self.current = None
        if len(self.events) < MAX_EVENTS:
            self.events.append({"start": start, "end": end, "samples": count,
                                "recording": self.recording})

    def finish(self) -> list[dict]:
        if self.current is not None:
            self._close()
        return self.events


class RecordingSummary:
    """Accumulates one recording's summary from ``compute.Outputs`` blocks."""

    def __init__(self, recording: str, joint_names: list[str], effort_limits: np.ndarray,
                 residual_threshold: np.ndarray):
        self.recording = recording
        self.joint_names = list(joint_names)
        self.messages = 0
        self.rejected: dict[str, int] = {}
        #: messages merged from several drivers whose outputs the node withholds (a joint too
        #: old or never seen), and messages naming no model joint: not rejections
        self.withheld = 0
        self.ignored = 0
        self.first_stamp: float | None = None
        self.last_stamp: float | None = None
        self.peak_effort = Peaks(joint_names, recording)
        self.peak_gravity = Peaks(joint_names, recording)
        self.residual = Peaks(joint_names, recording)
        self.external = Peaks(joint_names, recording)
        self.has_effort = False
        self.has_external = False
        self.wrench = Peaks(list(WRENCH_NAMES) + ["force_norm", "moment_norm"], recording)
        self.violations = Episodes(joint_names, effort_limits, recording, "effort")
        self.residual_events = Episodes(joint_names, residual_threshold, recording, "residual")
        self.external_events = Episodes(joint_names, residual_threshold, recording, "external_torque")
        self.singular = Intervals(recording)
        self.collisions = Intervals(recording)
        self.threshold = np.asarray(residual_threshold, dtype=float)
        self.stopped: str | None = None
        self.interrupted = False

    def reject(self, reason: str, count: int) -> None:
        self.rejected[reason] = self.rejected.get(reason, 0) + int(count)

    def update(self, out) -> None:
        t = out.t
        if not len(t):
            return
        self.messages += len(t)
        if self.first_stamp is None:
            self.first_stamp = float(t[0])
        self.last_stamp = float(t[-1])
        self.peak_effort.update(t, out.torque)
        self.peak_gravity.update(t, out.gravity)
        w = out.base_wrench
        norms = np.column_stack([np.linalg.norm(w[:, :3], axis=1), np.linalg.norm(w[:, 3:], axis=1)])
        self.wrench.update(t, np.hstack([w, norms]))
        self.violations.update(t, out.torque)
        if np.isfinite(out.residual).any():
            self.has_effort = True
            self.residual.update(t, out.residual)
            self.residual_events.update(t, out.residual)
        if out.external is not None and np.isfinite(out.external).any():
            self.has_external = True
            self.external.update(t, out.external)
            self.external_events.update(t, out.external)
        if out.collision is not None:
            self.collisions.update(t, out.collision)
        due = ~np.isnan(out.kinematic_index)
        self.singular.update(t[due], out.near_singular[due])

    def as_dict(self) -> dict:
        """This recording alone, in the merged document's layout (``merge`` of one)."""
        violations = self.violations.finish()
        doc = {
            "recordings": [self.recording], "messages": self.messages,
            "joint_names": self.joint_names,
            "peak_effort": self.peak_effort.as_dict(), "peak_gravity": self.peak_gravity.as_dict(),
            "effort_limit_violations": violations,
            "violations_total": self.violations.total,
            "largest_residuals": self.residual.as_dict() if self.has_effort else {},
            "residual_threshold": {n: _num(x) for n, x in zip(self.joint_names, self.threshold)},
            "residual_intervals": self.residual_events.finish() if self.has_effort else [],
            "peak_external_torque": self.external.as_dict() if self.has_external else {},
            "external_torque_intervals": self.external_events.finish() if self.has_external else [],
            "near_singular_intervals": self.singular.finish(),
            "collision_intervals": self.collisions.finish(),
            "peak_base_wrench": self.wrench.as_dict(),
            "per_recording": [{
                "recording": self.recording, "messages": self.messages,
                "rejected": dict(sorted(self.rejected.items())),
                "withheld": self.withheld, "ignored": self.ignored,
                "first_stamp": self.first_stamp, "last_stamp": self.last_stamp,
                "efforts_recorded": self.has_effort, "stopped": self.stopped,
                "interrupted": self.interrupted}],
        }
        doc["incomplete"] = [self.recording] if (self.stopped or self.interrupted) else []
        return doc


def _merge_peaks(parts: list[dict]) -> dict:
    merged: dict = {}
    for part in parts:
        for name, entry in part.items():
            best = merged.get(name)
            if entry["value"] is None:
                continue
            if best is None or abs(entry["value"]) > abs(best["value"]):
                merged[name] = entry
    return merged


def merge(docs: list[dict]) -> dict:
    """One summary from per-recording ones (same joints), in the given order."""
    if not docs:
        raise ValueError("no recordings to summarise")
    names = docs[0]["joint_names"]
    for doc in docs[1:]:
        if doc["joint_names"] != names:
            raise ValueError(f"{doc['recordings'][0]}: joints {doc['joint_names']} differ from "
                             f"{names} of {docs[0]['recordings'][0]}")
    out = {"recordings": [r for d in docs for r in d["recordings"]],
           "messages": sum(d["messages"] for d in docs), "joint_names": names}
    for key in ("peak_effort", "peak_gravity", "largest_residuals", "peak_external_torque",
                "peak_base_wrench"):
        out[key] = _merge_peaks([d[key] for d in docs])
    for key in ("effort_limit_violations", "residual_intervals", "external_torque_intervals",
                "near_singular_intervals", "collision_intervals", "per_recording", "incomplete"):
        out[key] = [e for d in docs for e in d[key]]
    out["violations_total"] = sum(d["violations_total"] for d in docs)
    out["residual_threshold"] = docs[0]["residual_threshold"]
    # keep the contract's keys first
    order = ["recordings", "messages", "joint_names", "peak_effort", "peak_gravity",
             "effort_limit_violations"]
    return {k: out[k] for k in order} | {k: v for k, v in out.items() if k not in order}


def utc_text(stamp: float) -> str:
    """A header stamp (s since the epoch) as UTC date and time to the ms; "stamp" when it is no
    wall-clock time (sim time, zero)."""
    import datetime
    if not 1e8 < stamp < 1e11:      # not a wall clock of this era
        return "stamp"
    try:
        when = datetime.datetime.fromtimestamp(stamp, tz=datetime.timezone.utc)
    except (OverflowError, OSError, ValueError):
        return "stamp"
    return when.strftime("%Y-%m-%d %H:%M:%S.%f")[:-3] + " UTC"


def format_table(doc: dict) -> str:
    """The printed summary: one line per joint, then violations and incomplete recordings."""
    firsts = [r["first_stamp"] for r in doc["per_recording"] if r.get("first_stamp") is not None]
    t0 = min(firsts) if firsts else 0.0
    lines = [f"{len(doc['recordings'])} recording(s), {doc['messages']} joint states; times "
             f"[s] since the first message, {utc_text(t0)} (header stamp {t0:.3f} s; the JSON "
             "keeps header stamps)"]
    head = f"{'joint':<22}{'peak τ':>12}{'at [s]':>10}{'peak G':>12}{'at [s]':>10}"
    has_res = bool(doc["largest_residuals"])
    if has_res:
        head += f"{'max resid.':>12}{'at [s]':>10}"
    lines += [head, "-" * len(head)]

    def cell(entry):
        if not entry or entry["value"] is None:
            return f"{'-':>12}{'-':>10}"
        return f"{entry['value']:>12.3f}{entry['stamp'] - t0:>10.3f}"
    for name in doc["joint_names"]:
        row = f"{name:<22}" + cell(doc["peak_effort"].get(name)) + cell(doc["peak_gravity"].get(name))
        if has_res:
            row += cell(doc["largest_residuals"].get(name))
        lines.append(row)
    w = doc["peak_base_wrench"]
    if w:
        lines.append("base wrench peaks: " + ", ".join(
            f"{k} {w[k]['value']:.2f} at {w[k]['stamp'] - t0:.3f}" for k in WRENCH_NAMES if k in w))
    viol = doc["effort_limit_violations"]
    lines.append(f"effort-limit violations: {doc['violations_total']}")
    for v in viol[:20]:
        lines.append(f"  {v['joint']}: {v['effort']:.3f} > {v['limit']:g} at {v['stamp'] - t0:.3f} s "
                     f"({v['messages']} msgs, {v['recording']})")
    if len(viol) > 20:
        lines.append(f"  … {len(viol) - 20} more in the JSON summary")
    for key, what in (("residual_intervals", "residual above threshold"),
                      ("external_torque_intervals", "external torque above threshold"),
                      ("near_singular_intervals", "near-singular")):
        episodes = doc[key]
        if episodes:
            spans = ", ".join(f"{e.get('joint', '') + ' ' if e.get('joint') else ''}"
                              f"{e['start'] - t0:.3f}–{e['end'] - t0:.3f}" for e in episodes[:5])
            more = f", … {len(episodes) - 5} more in the JSON summary" if len(episodes) > 5 else ""
            lines.append(f"{what}: {len(episodes)} interval(s) [s]: {spans}{more}")
    for rec in doc["per_recording"]:
        if rec["rejected"]:
            lines.append(f"{rec['recording']}: rejected " + ", ".join(
                f"{k} {v}" for k, v in rec["rejected"].items()))
        if rec["stopped"]:
            lines.append(f"INCOMPLETE {rec['stopped']}")
        if rec["interrupted"]:
            lines.append(f"INCOMPLETE {rec['recording']}: interrupted (Ctrl-C) after "
                         f"{rec['messages']} messages")
    return "\n".join(lines) + "\n"
