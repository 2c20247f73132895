"""armdyn_sim runs the violent scenes of issue 23 live over ROS, in lockstep.

The Panda of config/panda.yaml (its URDF and joint friction) in its ready
pose q₀, a table through its flange (panda_link8), μ = 0.5, 1 ms steps, 2 s:
the drags τ = G(q₀) − Jᵀf held constant for f = (10, 0, 10), (20, 0, 10),
(8, 8, 10), (−25, 5, 2) N, the press f = (0, 0, 40) N, and the limp arm (zero
efforts) falling 3 cm onto a table 3 cm below the flange — the scenes of
test_sim_violent (whose helpers build them), through the real armdyn_sim node
(in-process, real rclpy over the real RMW, a unique namespace): the YAML's
parameters, the contact parameters, ``initial_positions`` q₀, lockstep with a
timeout far longer than any stall, so the sim advances one publish period only
when this test has answered the last state with the effort command: the
result does not depend on the machine's load.  The lockstep sim's first
period needs no command (docs/interfaces.md: a controller answers a state);
over it the sim's own controller (``controller.mode`` hold, the default)
holds q₀ at rest (G(q₀)), then the commands take over: the scene starts one
period late, from rest at q₀, exactly as in the core run.  (With
``controller.mode`` none that period would be limp: the pressed arm then
sets off a null-space motion about its stuck flange, which the first-order
scheme's position update lets drift by up to 2.5e-10 m per step, 2.2e-10 m
in all, in the core ``Simulator`` on those inputs; 6e-9 m in all before the
tangential rows carried ½h·a_c.)

From what arrives over ROS, per scene:

* every joint_states sample finite, one per period, stamps k·period;
* /diagnostics ``<sim>: simulation``: never ``holding``, ``holds`` 0 (its
  ``contact_fallbacks`` and ``largest_residual_m_per_s`` are printed and put in
  the assertion messages); ``<sim>: lockstep``: no period missed;
* no penetration below −1e-6 m: the ``~/contacts`` gaps, and the flange's
  height above the table by forward kinematics of the received positions;
* pressed: the contact sticks and the flange moves 0 m (to 1e-9) while stuck;
* the trajectory is the core ``Simulator``'s for the same scene (the
  ``run`` of test_sim_violent) at every received stamp (one period later), to
  1e-9 rad, through the whole 2 s.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from armdyn_interfaces.msg import Contact, ContactArray

from test_sim_lockstep import RELIABLE, Rig, distinct
from test_sim_node_contact import stamp_ns
from test_sim_violent import DURATION, H, READY, kinematics, panda, run, table_at
from armdyn_ros.demo import plots

PUBLISH_RATE = 250.0            # Hz: 4 steps of 1 ms per lockstep period
PERIOD = 1.0 / PUBLISH_RATE
PERIODS = round(DURATION / PERIOD)
STEPS = round(PERIOD / H)
#: name: f, the force the table should supply (N), or None = the limp arm dropped 3 cm
SCENES = {"drag_10_0_10": (10, 0, 10), "drag_20_0_10": (20, 0, 10),
          "drag_8_8_10": (8, 8, 10), "drag_-25_5_2": (-25, 5, 2),
          "pressed_0_0_40": (0, 0, 40), "limp_drop_3cm": None}
DROP = 0.03


def scene(dyn, force):
    """(table, τ (n,)) of a scene: τ = G(q₀) − Jᵀf, or zeros and the table 3 cm lower."""
    p, J, G = kinematics(dyn, READY)
    if force is None:
        return table_at(p, DROP), np.zeros(dyn.n)
    return table_at(p), G - J.T @ np.asarray(force, float)


class LiveScene(Rig):
    """armdyn_sim with the Panda of config/panda.yaml and one table (the lockstep tests' rig:
    the sim and a probe recording joint_states and /diagnostics on one executor), also
    recording ~/contacts, and answering each new state with the held effort command."""

    def __init__(self, context, namespace, table, tau):
        bundled = plots.load_bundled("panda")
        values = dict(bundled.params)
        values.update({
            "urdf_path": str(bundled.yaml_path.parent / values["urdf_path"]),
            "initial_positions": [float(x) for x in READY], "publish_rate": PUBLISH_RATE,
            "lockstep": True, "lockstep.timeout": 600.0, "command_timeout": 0.0,
            "controller.mode": "hold", "diagnostics.rate_hz": 20.0,
            "contact.surfaces": [table.name],
            f"contact.{table.name}.point": [float(x) for x in table.point],
            f"contact.{table.name}.normal": [float(x) for x in table.normal],
            f"contact.{table.name}.friction": float(table.friction)})
        super().__init__(context, namespace, **values)
        self.name = self.sim.get_fully_qualified_name()
        self.contacts: dict[int, ContactArray] = {}
        self.probe.create_subscription(ContactArray, f"{self.name}/contacts",
                                       lambda m: self.contacts.setdefault(stamp_ns(m), m), RELIABLE)
        self.tau = [float(x) for x in tau]

    def statuses(self, kind: str) -> list[dict]:
        """The key/values of every status ``<sim>: <kind>`` received, oldest first."""
        return [{kv.key: kv.value for kv in status.values} for array in self.diagnostics
                for status in array.status if status.name == f"{self.name}: {kind}"]

    def run(self) -> list:
        """Answer every state up to DURATION after the first one, each once (when the
        command publisher has matched the sim), then stop; the states, each once."""
        last = round((DURATION + PERIOD) * 1e9)
        answered = None   # the stamp last answered
        deadline = time.monotonic() + 600.0   # a stuck sim, not a slow machine
        while not self.states or stamp_ns(self.states[-1]) < last:
            assert time.monotonic() < deadline, f"the sim stopped at {len(self.states)} states"
            if (self.states and stamp_ns(self.states[-1]) != answered
                    and self.command.get_subscription_count() > 0):
                answered = stamp_ns(self.states[-1])
                self.send(self.tau)
            self.executor.spin_once(timeout_sec=0.01)
        return distinct(self.states)

    def reports_after_the_run(self) -> tuple[dict, dict]:
        """The last simulation and lockstep statuses, each from two reports after the end (the
        first may have been in flight; the sim waits for an answer meanwhile)."""
        kinds = ("simulation", "lockstep")
        counts = {k: len(self.statuses(k)) for k in kinds}
        assert self.spin_until(lambda: all(len(self.statuses(k)) >= counts[k] + 2
                                           for k in kinds), 60.0), counts
        return self.statuses("simulation")[-1], self.statuses("lockstep")[-1]


@pytest.mark.parametrize("name", list(SCENES))
def test_armdyn_sim_runs_the_scene_live(context, namespace, name):
    dyn = panda()
    table, tau = scene(dyn, SCENES[name])
    live = LiveScene(context, namespace, table, tau)
    try:
        states = live.run()
        sim_status, lock_status = live.reports_after_the_run()
        held = [r["holding"] for r in live.statuses("simulation")]
        contacts = [live.contacts.get(stamp_ns(m)) for m in states]
    finally:
        live.close()
    ref = run(dyn, READY, None if SCENES[name] is None else tau, [table])
    info = (f"{name}: armdyn_sim contact_fallbacks {sim_status['contact_fallbacks']}, "
            f"largest_residual_m_per_s {sim_status['largest_residual_m_per_s']}; core "
            f"{ref.solver.summary()}")

    # one state per period, stamps k·period in simulated time, all finite
    stamps = np.array([stamp_ns(m) for m in states])
    np.testing.assert_array_equal(stamps, np.arange(1, PERIODS + 2) * round(PERIOD * 1e9))
    q = np.array([m.position for m in states])
    qd = np.array([m.velocity for m in states])
    effort = np.array([m.effort for m in states])
    assert np.isfinite(q).all() and np.isfinite(qd).all() and np.isfinite(effort).all(), info
    # the first period held at rest at q0 by the controller (G(q0)), then τ
    np.testing.assert_array_equal(q[0], READY)
    np.testing.assert_array_equal(qd[0], np.zeros(dyn.n))
    np.testing.assert_allclose(effort[0], dyn.gravity_torques(READY), rtol=0, atol=1e-9)
    np.testing.assert_array_equal(effort[1:], np.tile(tau, (PERIODS, 1)))

    # never held, every period answered
    assert held and all(h == "false" for h in held), info
    assert sim_status["holds"] == "0", (sim_status, info)
    assert lock_status["missed"] == "0", (lock_status, info)
    assert int(lock_status["periods"]) == PERIODS + 1, lock_status
    # the fallbacks are the core run's, step for step (the same steps of the same scene)
    assert int(sim_status["contact_fallbacks"]) == ref.solver.fallbacks, info
    assert float(sim_status["largest_residual_m_per_s"]) == pytest.approx(
        ref.solver.max_residual, rel=1e-5, abs=0.0), info

    # no penetration: ~/contacts' gaps and the flange's height by forward kinematics
    assert all(c is not None and [(x.frame, x.surface) for x in c.contacts]
               == [("panda_link8", table.name)] for c in contacts), info
    gaps = np.array([c.contacts[0].gap for c in contacts])
    flange = np.array([dyn.frame_pose(x)[0] for x in q])
    heights = (flange - np.asarray(table.point)) @ np.asarray(table.normal, float)
    assert gaps.min() >= -1e-6, (gaps.min(), info)
    assert heights.min() >= -1e-6, (heights.min(), info)
    state = np.array([c.contacts[0].state for c in contacts])
    assert (state != Contact.SEPARATED).any(), f"never touched the table; {info}"

    # the core Simulator's trajectory, one period earlier, at every received stamp
    index = np.arange(PERIODS + 1) * STEPS
    np.testing.assert_allclose(ref.times[index] + PERIOD, stamps * 1e-9, rtol=0, atol=1e-12)
    dq = np.abs(q - ref.positions[index]).max()
    dqd = np.abs(qd - ref.velocities[index]).max()
    print(f"\n{info}; |q - core| max {dq:.3g} rad, |qd - core| max {dqd:.3g} rad/s, "
          f"{int((state == Contact.STICKING).sum())} sticking / "
          f"{int((state == Contact.SLIDING).sum())} sliding of {len(states)} states, "
          f"gap min {gaps.min():.3g} m")
    assert dq <= 1e-9, (dq, info)
    assert dqd <= 1e-9 * (1.0 + np.abs(ref.velocities).max()), (dqd, info)

    if SCENES[name] == (0, 0, 40):   # pressed: sticks, and the flange stays put
        assert (state[1:] == Contact.STICKING).all(), (
            np.flatnonzero(state != Contact.STICKING), info)
        points = np.array([[c.contacts[0].position.x, c.contacts[0].position.y,
                            c.contacts[0].position.z] for c in contacts])
        assert np.linalg.norm(points - points[0], axis=1).max() <= 1e-9, info
        assert np.linalg.norm(flange - flange[0], axis=1).max() <= 1e-9, info
