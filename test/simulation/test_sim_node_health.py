"""armdyn_sim holds its last finite state and says so on /diagnostics (real nodes, RMW).

An effort command of 1e308 N·m (finite, accepted) drives the two-link arm's
state beyond float range within a step: the sim does not take those steps,
keeps publishing its last finite state, and its ``<node>: simulation`` status
turns ERROR with ``holding: true`` and the reason (what grew); a zero command
lets it go on (``holding: false``).  The status also carries the contact
solver's fallback count.
"""

from __future__ import annotations

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

from test_sim_node import Rig, rig  # noqa: F401  (the fixture)


def health(received, sim) -> tuple[int, dict] | None:
    name = f"{sim.get_fully_qualified_name()}: simulation"
    for msg in reversed(received):
        for status in msg.status:
            if status.name == name:
                return status.level, {kv.key: kv.value for kv in status.values}
    return None


def test_hostile_command_holds_the_last_finite_state_and_says_so(rig):  # noqa: F811
    r = rig(gravity=[0.0, 0.0, -9.81], command_timeout=0.0, diagnostics__rate_hz=20.0)
    received: list[DiagnosticArray] = []
    r.probe.create_subscription(DiagnosticArray, "/diagnostics", received.append, 50)
    assert r.spin_until(lambda: health(received, r.sim) is not None)
    level, values = health(received, r.sim)
    assert level == DiagnosticStatus.OK and values["holding"] == "false"
    assert values["contact_fallbacks"] == "0"
    r.wait_states(3)
    r.send([1e308, -1e308])
    assert r.spin_until(lambda: (health(received, r.sim) or (0, {}))[1].get("holding") == "true")
    level, values = health(received, r.sim)
    assert level == DiagnosticStatus.ERROR
    assert "grew beyond float range" in values["hold_reason"], values
    assert int(values["holds"]) >= 1
    held = r.wait_states(10)
    positions = np.array([m.position for m in held])
    velocities = np.array([m.velocity for m in held])
    assert np.isfinite(positions).all() and np.isfinite(velocities).all()
    assert (positions == positions[-1]).all()  # the last finite state, held
    r.send([0.0, 0.0])
    assert r.spin_until(lambda: (health(received, r.sim) or (0, {}))[1].get("holding") == "false")
    assert np.isfinite([m.position for m in r.wait_states(5)]).all()
