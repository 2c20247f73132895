"""Counters of the live path and their /diagnostics report (diagnostic_msgs/DiagnosticArray).

``LiveStats`` is written by the live (joint_states) callback only and read by
the diagnostics timer of the same node, on the same executor thread.
Reported per status (name ``<node fully qualified name>: dynamics``):

* ``input_rate_hz``: joint_states messages received per second over the last period;
* ``accepted``, ``rejected``, ``rejected.<reason>``: totals since start;
* ``latency_median_us``, ``latency_max_us``: CPU time inside the joint_states
  callback (µs, time.perf_counter) over the last period;
* ``effort_limit_exceedances``: accepted messages with some |τ| above the URDF
  effort limit, and ``effort_limit_exceedances.<joint>`` per joint.

* ``ignored``: messages naming no model joint (another driver's joints; not a
  rejection); ``mimic_disagreements``: mimic joints whose joint_states position
  was off multiplier·q + offset of their joint (ignored either way);
* ``withheld``: messages whose outputs were withheld because some joint's
  last value was older than ``joint_states.max_age`` (or never came), and
  ``waiting_for``: those joints and their ages at the last such message.

Times (the input rate's period, ``seconds_since_last_input``, staleness) are
measured in the clock the node runs on, ``LiveStats.now``: ``time.monotonic``,
or the node's ROS clock while ``use_sim_time`` is true (``node_clock``; the
node's timers then run on ``/clock`` as well, so while the simulated clock
stands still no report is due and nothing turns stale).  Only the timers read
it: the joint_states callback is the same in both.

Level WARN while no model is loaded, or when messages were rejected,
outputs withheld (naming the joints) or limits exceeded during the period;
OK otherwise.

A second status, ``<node fully qualified name>: joint_states input``, says
whether input is flowing: level STALE once a model is loaded and no
joint_states message has arrived for ``STALE_AFTER`` s, OK otherwise; values
``seconds_since_last_input`` (since start while none has come) and
``publishers`` (joint_states publishers matched: matched publishers but no
input point to a middleware stall, none to a stopped driver).  It is in
every periodic report, and ``check_stale`` (called by the node every
``WATCHDOG_PERIOD`` s) says when the input has just turned stale or just
resumed, so that the node publishes it at once (``input_report``): STALE
comes at most ``STALE_AFTER + WATCHDOG_PERIOD`` s (0.6 s) after the last
message.  The watchdog reads the ``received`` counter only: nothing is added
to the joint_states callback.

A third status, ``<node fully qualified name>: estimation``, is in the report
while ``estimation.enabled`` is true: ``observer_initialized``,
``restart_reason`` (why the observer last restarted: first message, stamp
order, gap, a new model or settings; "none"), ``restarts``, ``detected``,
``over_threshold``, ``estimation_frame``, ``skipped`` and ``skipped.<reason>``
(messages that gave no estimate: ``no_effort``, ``effort_length``,
``effort_non_finite``, ``malformed``; totals since start).  Level WARN when
messages were skipped during the period, OK otherwise.

Reasons: ``missing_joint``, ``length_mismatch``, ``non_finite``,
``non_finite_result``, ``no_model``, ``external_wrench`` and
``internal_error_<ExceptionType>`` (a bug, never expected).
Rejections are logged once per reason, then at most every
``LOG_INTERVAL`` s with the running count — never once per message.
"""

from __future__ import annotations

import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from ..core.dynamics.live import describe_stale

LOG_INTERVAL = 10.0   # s between two log lines for the same rejection reason
LATENCY_WINDOW = 4096
STALE_AFTER = 0.5      # s without joint_states after which the input is stale
WATCHDOG_PERIOD = 0.1  # s between two stale checks


def node_clock(node):
    """``now()`` in s of the clock ``node`` runs on: its ROS clock while ``use_sim_time`` is
    active (simulated time from /clock), else ``time.monotonic``."""
    clock = node.get_clock()

    def now() -> float:
        if clock.ros_time_is_active:
            return clock.now().nanoseconds * 1e-9
        return time.monotonic()
    return now


class LiveStats:
    """Counters for received, accepted and rejected messages, latencies and effort-limit hits."""

    def __init__(self, logger, now=time.monotonic):
        self._logger = logger
        #: the clock of rates and staleness (s), see the module doc
        self.now = now
        self.received = 0
        self.accepted = 0
        self.rejected: dict[str, int] = {}
        self._last_log: dict[str, float] = {}
        self._latency = np.zeros(LATENCY_WINDOW)
        self._latency_count = 0
        self._period_received = 0
        self._period_start = now()
        self.joint_names: list[str] = []
        self.limit_hits = np.zeros(0, dtype=np.int64)
        self.limit_messages = 0
        self.model_ready = False
        self._period_rejected = 0
        self._period_limit = 0
        self._seen_received = 0
        self._last_input = now()
        self.stale = False
        self.skipped: dict[str, int] = {}
        self._period_skipped = 0
        #: the estimation's ``diagnostics()`` while estimation is enabled, else None
        self.estimation = None
        self.ignored = 0
        self.mimic_disagreements = 0
        self.withheld = 0
        self._period_withheld = 0
        self._waiting: list = []

    def withhold(self, merge, t: float) -> None:
        """Count a message whose outputs wait for joints older than ``merge.max_age`` at ``t``
        (the report names them as of the last such message)."""
        self.withheld += 1
        self._waiting = merge.stale(t)
    def set_model(self, joint_names: list[str]) -> None:
        """Start per-joint counting for a (new) model."""
        self.joint_names = list(joint_names)
        self.limit_hits = np.zeros(len(joint_names), dtype=np.int64)
        self.limit_messages = 0

    def reject(self, reason: str, detail: str) -> None:
        """Count a rejected message; log the reason the first time and then rarely."""
        count = self._count(self.rejected, reason, reason)
        if count:
            self._logger.warning(
                f"rejected a message ({reason}, {count} so far): {detail}; "
                "nothing is published for such messages")

    def skip(self, reason: str, detail: str) -> None:
        """Count a message that gave no estimate; log the reason once and then rarely."""
        count = self._count(self.skipped, reason, f"skip.{reason}")
        if count:
            self._logger.warning(
                f"no estimate from a message ({reason}, {count} so far): {detail}; "
                "the other outputs are published")

    def _count(self, counts: dict, reason: str, log_key: str) -> int:
        """Count ``reason`` in ``counts``; the running count when a line is due (the first
        time, then every ``LOG_INTERVAL`` s per ``log_key``), else 0."""
        count = counts.get(reason, 0) + 1
        counts[reason] = count
        now = time.monotonic()
        last = self._last_log.get(log_key)
        if last is not None and now - last < LOG_INTERVAL:
            return 0
        self._last_log[log_key] = now
        return count

    def estimation_status(self, name: str, hardware_id: str) -> DiagnosticStatus | None:
        """The ``<name>: estimation`` status (None while estimation is disabled)."""
        if self.estimation is None:
            return None
        skipped = sum(self.skipped.values())
        values = self.estimation()
        values += [("skipped", str(skipped))]
        values += [(f"skipped.{k}", str(v)) for k, v in sorted(self.skipped.items())]
        if skipped > self._period_skipped:
            level, text = DiagnosticStatus.WARN, "some joint_states messages gave no estimate"
        else:
            level, text = DiagnosticStatus.OK, "ok"
        self._period_skipped = skipped
        return DiagnosticStatus(level=level, name=f"{name}: estimation", hardware_id=hardware_id,
                                message=text, values=[KeyValue(key=k, value=v) for k, v in values])

    def check_stale(self, now: float) -> bool:
        """Update the input state at ``now`` (``self.now()``); True when it has just changed."""
        if now < self._last_input or now < self._period_start:   # the clock jumped back
            self._last_input = self._period_start = now        # (use_sim_time switched)
        if self.received != self._seen_received:
            self._seen_received = self.received
            self._last_input = now
        # _last_input is the first check that saw the message, up to one period after it; half
        # a period less than STALE_AFTER between two checks (whole periods apart, give or take
        # the timer's jitter) turns STALE after STALE_AFTER ... STALE_AFTER + WATCHDOG_PERIOD s
        # of silence, where >= STALE_AFTER took one period more whenever the timer ran early
        stale = self.model_ready and now - self._last_input >= STALE_AFTER - 0.5 * WATCHDOG_PERIOD
        changed = stale != self.stale
        self.stale = stale
        return changed

    def input_status(self, name: str, hardware_id: str, publishers: int) -> DiagnosticStatus:
        """The ``<name>: joint_states input`` status (OK or STALE) as of now."""
        now = self.now()
        self.check_stale(now)
        since = now - self._last_input
        if self.stale:
            plural = "" if publishers == 1 else "s"
            level, text = DiagnosticStatus.STALE, (
                f"no joint_states for {since:.1f} s ({publishers} publisher{plural} matched)")
        else:
            level, text = DiagnosticStatus.OK, "joint_states arriving" if self.model_ready else \
                "waiting for the robot model"
        return DiagnosticStatus(
            level=level, name=f"{name}: joint_states input", hardware_id=hardware_id,
            message=text, values=[KeyValue(key="seconds_since_last_input", value=f"{since:.3f}"),
                                  KeyValue(key="publishers", value=str(publishers))])

    def input_report(self, name: str, hardware_id: str, stamp, publishers: int) -> DiagnosticArray:
        """A DiagnosticArray with the input status only (does not end the report period)."""
        array = DiagnosticArray(status=[self.input_status(name, hardware_id, publishers)])
        array.header.stamp = stamp
        return array

    def latency(self, seconds: float) -> None:
        self._latency[self._latency_count % LATENCY_WINDOW] = seconds
        self._latency_count += 1

    def over_limit(self, over: np.ndarray) -> None:
        """Record the boolean per-joint |τ| > limit mask of one accepted message."""
        if over.any():
            self.limit_messages += 1
            self.limit_hits += over

    def latencies(self) -> np.ndarray:
        """The latencies (s) recorded since the last report (at most the window)."""
        return self._latency[:min(self._latency_count, LATENCY_WINDOW)]

    def report(self, name: str, hardware_id: str, stamp, publishers: int = 0) -> DiagnosticArray:
        """The DiagnosticArray for the period since the previous call (resets the period).

        Holds the ``<name>: dynamics`` status and the input status; ``publishers`` =
        joint_states publishers matched now.
        """
        now = self.now()
        self.check_stale(now)
        elapsed = max(now - self._period_start, 1e-9)
        rate = (self.received - self._period_received) / elapsed
        lat = self.latencies()
        values = [
            ("input_rate_hz", f"{rate:.1f}"),
            ("accepted", str(self.accepted)),
            ("rejected", str(sum(self.rejected.values()))),
        ]
        values += [(f"rejected.{k}", str(v)) for k, v in sorted(self.rejected.items())]
        values += [
            ("latency_median_us", f"{1e6 * float(np.median(lat)):.1f}" if lat.size else "nan"),
            ("latency_max_us", f"{1e6 * float(lat.max()):.1f}" if lat.size else "nan"),
            ("effort_limit_exceedances", str(self.limit_messages)),
            ("ignored", str(self.ignored)),
            ("mimic_disagreements", str(self.mimic_disagreements)),
            ("withheld", str(self.withheld)),
        ]
        waiting = ""
        if self.withheld > self._period_withheld and self._waiting:
            waiting = describe_stale(self._waiting)
            values.append(("waiting_for", waiting))
        values += [(f"effort_limit_exceedances.{j}", str(int(c)))
                   for j, c in zip(self.joint_names, self.limit_hits) if c]
        rejected = sum(self.rejected.values())
        if not self.model_ready:
            level, text = DiagnosticStatus.WARN, "waiting for the robot model (robot_description)"
        elif rejected > self._period_rejected:
            level, text = DiagnosticStatus.WARN, "some joint_states messages were rejected"
        elif self.withheld > self._period_withheld:
            level, text = DiagnosticStatus.WARN, (
                f"outputs withheld: waiting for {waiting or 'joints'} (joint_states.max_age)")
        elif self.limit_messages > self._period_limit:
            level, text = DiagnosticStatus.WARN, "torques above the URDF effort limits"
        else:
            level, text = DiagnosticStatus.OK, "ok"
        self._period_rejected = rejected
        self._period_limit = self.limit_messages
        self._period_withheld = self.withheld
        status = DiagnosticStatus(
            level=level, name=f"{name}: dynamics", hardware_id=hardware_id, message=text,
            values=[KeyValue(key=k, value=v) for k, v in values])
        self._period_start = now
        self._period_received = self.received
        self._latency_count = 0
        statuses = [status, self.input_status(name, hardware_id, publishers)]
        estimation = self.estimation_status(name, hardware_id)
        if estimation is not None:
            statuses.append(estimation)
        array = DiagnosticArray(status=statuses)
        array.header.stamp = stamp
        return array
