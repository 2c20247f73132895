"""The simulated arm's health on /diagnostics (diagnostic_msgs/DiagnosticArray).

One status, name ``<node fully qualified name>: simulation``, every
1/``diagnostics.rate_hz`` s:

* ``contact_fallbacks``: contact steps answered by the contact solver's
  fallback (projected Gauss–Seidel's last iterate, ``SolveStats``) since the
  model or contact scene was last set, and ``largest_residual_m_per_s`` of those;
* ``holding``: ``true`` while the simulation holds its last finite state (a
  step's numbers stopped being finite: the steps are not taken, joint_states
  repeat that state until a command lets it go on), ``hold_reason`` the error
  (the step and what grew), ``holds``: how many ticks held since start.

Level ERROR while holding, WARN when the fallback count rose during the
period, OK otherwise.
"""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_msgs.msg import Header


class SimHealth:
    """Counters written by the sim's timer and read by its diagnostics timer (one thread)."""

    def __init__(self, name: str):
        self.name = f"{name}: simulation"
        self.holds = 0
        self.holding = False
        self.reason = "none"
        self._reported = 0

    def held(self, reason: str) -> None:
        self.holds += 1
        self.holding = True
        self.reason = reason

    def moved(self) -> None:
        self.holding = False

    def report(self, stamp, stats) -> DiagnosticArray:
        """The report at ``stamp`` with the stepper's ``SolveStats`` (None without contact)."""
        fallbacks = 0 if stats is None else stats.fallbacks
        residual = 0.0 if stats is None else stats.max_residual
        if self.holding:
            level, text = DiagnosticStatus.ERROR, f"holding the last finite state: {self.reason}"
        elif fallbacks > self._reported:
            level, text = DiagnosticStatus.WARN, "contact solver fell back in some steps"
        else:
            level, text = DiagnosticStatus.OK, "running"
        self._reported = fallbacks
        values = [KeyValue(key="contact_fallbacks", value=str(fallbacks)),
                  KeyValue(key="largest_residual_m_per_s", value=f"{residual:.6g}"),
                  KeyValue(key="holding", value="true" if self.holding else "false"),
                  KeyValue(key="hold_reason", value=self.reason),
                  KeyValue(key="holds", value=str(self.holds))]
        status = DiagnosticStatus(level=level, name=self.name, message=text,
                                  hardware_id="armdyn_sim", values=values)
        return DiagnosticArray(header=Header(stamp=stamp), status=[status])
