"""Property-based fuzzing through the real node over DDS (fewer examples than in-process).

Each generated JointState is published on the node's joint_states topic and
followed by a good one; the good one's ~/joint_torques must arrive and be
exact (q̈ = 0 here).  Afterwards /diagnostics must count every rejection under
its reason, exactly as the oracle predicts.  Each generated service request
goes through a real client; the answer must come (no hang), name the field
when it refuses, carry no path or traceback and no NaN when it succeeds, and
the next good request is answered correctly.
"""

from __future__ import annotations

import math
import os
import uuid
from collections import Counter

import numpy as np
import pytest
import rclpy
from armdyn_interfaces.srv import DynamicsTerms, InverseDynamics
from builtin_interfaces.msg import Duration
from diagnostic_msgs.msg import DiagnosticArray
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from fuzz_strategies import (clean, durations, expected_reading, joint_states,
                             text, trajectories)
from node_helpers import Harness, diagnostic_values, joint_state, overrides, reference_dynamics
from rel_helpers import UR5E, assert_no_leak

FUZZ = settings(deadline=None, derandomize=True, database=None,
                suppress_health_check=list(HealthCheck))
COUNTS: Counter = Counter()
MAX_STEPS = 3000
MAX_POINTS = 200


class Dds:
    """One real node (in-process, own executor) and the test's clients, kept for a module."""

    def __init__(self):
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.harness = Harness(self.ctx, f"/d{os.getpid()}_{uuid.uuid4().hex[:6]}")
        self.dut = self.harness.start(params=overrides(
            "ur5e", acceleration__mode="zero", qos__joint_states="reliable",
            limits__max_trajectory_points=MAX_POINTS, limits__max_simulation_steps=MAX_STEPS))
        self.name = self.dut.get_fully_qualified_name()
        self.out = self.harness.outputs(self.dut, "joint_torques")["joint_torques"]
        self.diagnostics = self.harness.collect(DiagnosticArray, "/diagnostics")
        self.pub = self.harness.joint_states()
        self.expected = Counter()
        self.clients = {}
        self.marker = 0
        self.last_good = (np.zeros(6), np.zeros(6))   # (q, v) of the last good message
        self.ref = reference_dynamics("ur5e")

    def client(self, kind, suffix):
        if suffix not in self.clients:
            client = self.harness.node.create_client(kind, f"{self.name}/{suffix}")
            assert self.harness.spin_until(client.service_is_ready, 10.0)
            self.clients[suffix] = client
        return self.clients[suffix]

    def call(self, kind, suffix, request, timeout=30.0):
        future = self.client(kind, suffix).call_async(request)
        assert self.harness.spin_until(future.done, timeout), f"{suffix}: no answer (hang)"
        return future.result()

    def good_exchange(self):
        """A good message with a unique position echo; its exact torques must come back."""
        self.marker += 1
        q = np.array([0.1, -0.7, 0.9, 0.2, -0.3, 1e-3 * self.marker])
        v = np.array([0.2, 0.1, -0.3, 0.4, 0.0, 0.5])
        self.pub.publish(joint_state(UR5E, q, v, 0.0))
        self.last_good = (q, v)
        found = []

        def arrived():
            for m in reversed(self.out):
                if m.position[5] == q[5]:
                    found.append(m)
                    return True
            return False
        assert self.harness.spin_until(arrived, 10.0), "the good message after a fuzzed one got no answer"
        np.testing.assert_allclose(found[0].effort, self.ref.inverse_dynamics(q, v, np.zeros(6)),
                                   rtol=1e-9, atol=1e-9)

    def close(self):
        self.harness.close()
        rclpy.try_shutdown(context=self.ctx)


@pytest.fixture(scope="module")
def dds():
    d = Dds()
    try:
        yield d
    finally:
        d.close()


# ------------------------------------------------------------- joint_states

def _js(names, q, v=(), sec=0, nanosec=0):
    msg = joint_state(names, q, list(v))
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    return msg


NAN, INF = math.nan, math.inf
EXAMPLES = [   # the named cases, run before the generated ones
    _js(UR5E, [NAN, 0, 0, 0, 0, 0]), _js(UR5E, [0] * 6, [0, INF, 0, 0, 0, 0]),
    _js(UR5E, [0] * 6, [-INF] * 6), _js(UR5E, [-0.0] * 6, [-0.0] * 6),
    _js(UR5E, [1e308] * 6), _js(UR5E, [0.1] * 6, [1e308] * 6),
    _js(UR5E + [UR5E[0]], [0.1] * 7), _js([], []), _js([], [0.1] * 6),
    _js(["", "Ω√ジョイント", "\u200b"] + UR5E[::-1], [NAN, INF, 0.0] + [0.2] * 6),
    _js(UR5E, [0.1] * 5), _js(UR5E, [0.1] * 6, [0.1] * 7),
    _js(UR5E, [0.1] * 6, sec=0, nanosec=0), _js(UR5E, [0.1] * 6, sec=-5, nanosec=4_000_000_000),
    _js(UR5E, [0.1] * 6, sec=2**31 - 1, nanosec=2**32 - 1), _js(UR5E, [0.1] * 6, sec=1, nanosec=0),
    _js(["a" * 10_000] + UR5E, [0.0] * 7),
]


def _with_examples(test):
    for msg in EXAMPLES:
        test = example(msg=msg)(test)
    return test


@settings(FUZZ, max_examples=80)
@_with_examples
@given(msg=joint_states(UR5E))
def test_joint_states_over_dds(dds, msg):
    reason, index, q, v = expected_reading(msg, UR5E)
    if reason == "ok":   # merged per joint: the others keep the last good message's values
        q_merged, v_merged = dds.last_good[0].copy(), dds.last_good[1].copy()
        q_merged[index], v_merged[index] = q, v
        tau = dds.ref.inverse_dynamics(q_merged, v_merged, np.zeros(6))
        wrench = dds.ref.base_wrench(q_merged, v_merged, np.zeros(6))
        if not (np.isfinite(tau).all() and np.isfinite(wrench).all()
                and np.isfinite(dds.ref.gravity_torques(q_merged)).all()):
            reason = "non_finite_result"
    stats = dds.dut.stats
    withheld = stats.withheld
    dds.pub.publish(msg)
    dds.good_exchange()   # the fuzzed message came first (one reliable publisher: in order)
    if reason != "ignored" and len(index if index is not None else ()) < 6 \
            and stats.withheld == withheld + 1:
        reason = "withheld"   # some joints only, and the others are older than max_age
    else:
        assert stats.withheld == withheld, reason
    dds.expected[reason] += 1
    COUNTS[f"joint_states over DDS: {reason}"] += 1
    for m in dds.out:
        assert np.isfinite(m.effort).all() and np.isfinite(m.position).all()


NOT_REJECTED = ("ok", "ignored", "withheld")


def test_diagnostics_count_every_rejection(dds):
    """After the fuzz run, /diagnostics reports each reason with the oracle's count, and the
    messages naming no model joint as ``ignored`` (not a rejection)."""
    expected = {f"rejected.{k}": str(v) for k, v in dds.expected.items() if k not in NOT_REJECTED}
    assert expected, "the fuzz run above produced no rejection"
    assert dds.expected["ignored"], "the fuzz run above produced no ignored message"
    expected["ignored"] = str(dds.expected["ignored"])
    expected["withheld"] = str(dds.expected["withheld"])
    expected["rejected"] = str(sum(v for k, v in dds.expected.items() if k not in NOT_REJECTED))

    def reported():
        values = diagnostic_values(dds.diagnostics, dds.dut) or {}
        return all(values.get(k) == v for k, v in expected.items())
    assert dds.harness.spin_until(reported, 5.0), (expected, diagnostic_values(dds.diagnostics, dds.dut))
    values = diagnostic_values(dds.diagnostics, dds.dut)
    assert not [k for k in values if k.startswith("rejected.internal_error")]
    assert not [k for k in values if k.startswith("rejected.")
                and k.split(".", 1)[1] not in dds.expected], values


# ----------------------------------------------------------------- services

@settings(FUZZ, max_examples=60)
@given(traj=trajectories(UR5E, max_points=8, min_points=1))
def test_inverse_dynamics_over_dds(dds, traj):
    answer = dds.call(InverseDynamics, "inverse_dynamics", InverseDynamics.Request(trajectory=traj))
    assert_no_leak(answer.message, echoed=traj.joint_names)
    assert "internal error" not in answer.message
    COUNTS[f"inverse_dynamics over DDS: {'ok' if answer.success else 'refused'}"] += 1
    if answer.success:
        assert np.isfinite([p.effort for p in answer.torques.points]).all()
        assert len(answer.torques.points) == len(traj.points)
    else:
        assert answer.message.split(":")[0].split("[")[0].split(".")[0] == "trajectory"
    good = dds.call(DynamicsTerms, "dynamics_terms",
                    DynamicsTerms.Request(state=joint_state(UR5E, [0.3] * 6, [0.0] * 6)))
    assert good.success, good.message
    np.testing.assert_allclose(good.gravity, dds.ref.gravity_torques(np.full(6, 0.3)),
                               rtol=1e-9, atol=1e-9)


@settings(FUZZ, max_examples=40)
@given(state=joint_states(UR5E), frame=st.one_of(st.sampled_from(["", "tool0", "nope"]), text))
def test_dynamics_terms_over_dds(dds, state, frame):
    answer = dds.call(DynamicsTerms, "dynamics_terms", DynamicsTerms.Request(state=state, frame=frame))
    assert_no_leak(answer.message, echoed=[*state.name, frame])
    assert "internal error" not in answer.message
    COUNTS[f"dynamics_terms over DDS: {'ok' if answer.success else 'refused'}"] += 1
    if answer.success:
        assert np.isfinite(answer.mass_matrix).all() and np.isfinite(answer.jacobian).all()
    else:
        assert answer.message.split(":")[0].split(".")[0] in ("state", "frame"), answer.message


# ------------------------------------------------------- forward simulation

TIME_STEPS = st.one_of(st.sampled_from([0.0, 1e-3, 5e-3]), st.sampled_from(
    [-0.0, -1e-3, math.nan, math.inf, -math.inf, 1e-300, 1e-12, 2.0]))
INTEGRATORS = st.one_of(st.sampled_from(["", "rk4", "semi_implicit_euler", "stick_slip"]),
                        st.sampled_from(["RK4", " rk4"]), text)
RATES = st.one_of(st.sampled_from([0.0, 100.0]), st.sampled_from([-1.0, math.nan, math.inf, 1e12]))
NO_EFFORT = st.builds(lambda names: __import__("trajectory_msgs.msg").msg.JointTrajectory(
    joint_names=names), st.sampled_from([[], list(UR5E)]))
FIELDS = {"initial_state", "effort_input", "duration", "time_step", "integrator",
          "output_rate", "positions", "busy"}


@st.composite
def simulate_goals(draw, request_type):
    req = request_type()
    req.initial_state = draw(st.one_of(
        st.builds(lambda q: joint_state(UR5E, q, [0.0] * 6),
                  st.lists(clean, min_size=6, max_size=6)),
        joint_states(UR5E)))
    req.effort_input = draw(st.one_of(NO_EFFORT, trajectories(UR5E, max_points=6, field="effort")))
    short = st.builds(Duration, sec=st.just(0), nanosec=st.integers(1, 400_000_000))
    req.duration = draw(st.one_of(short, short, durations()))
    req.time_step = draw(TIME_STEPS)
    req.integrator = draw(INTEGRATORS)
    req.include_friction = draw(st.booleans())
    req.gravity_compensation = draw(st.booleans())
    req.output_rate = draw(RATES)
    return req


def _check_simulation_answer(answer, request, kind):
    assert_no_leak(answer.message)
    assert "internal error" not in answer.message, answer.message
    COUNTS[f"{kind}: {'ok' if answer.success else answer.message.split(':')[0].split('[')[0]}"] += 1
    h = request.time_step if request.time_step != 0.0 else 1e-3
    duration = request.duration.sec + 1e-9 * request.duration.nanosec
    if not (math.isfinite(h) and h > 0.0):
        assert not answer.success
    elif duration > 0.0 and duration / h > MAX_STEPS:   # refused (maybe for another field first)
        assert not answer.success, answer.message
    if answer.success:
        points = answer.trajectory.points
        assert 0 < len(points) <= MAX_POINTS
        for p in points:
            assert np.isfinite(p.positions).all() and np.isfinite(p.velocities).all()
            assert np.isfinite(p.accelerations).all() and np.isfinite(p.effort).all()
        assert list(answer.trajectory.joint_names) == UR5E
    else:
        head = answer.message.split(":")[0].split("[")[0].split(".")[0].split(" ")[0]
        assert head in FIELDS, answer.message


@settings(FUZZ, max_examples=80)
@given(data=st.data())
def test_forward_simulate_over_dds(dds, data):
    pytest.importorskip("armdyn_ros.node.simulation_services")
    from armdyn_interfaces.srv import ForwardSimulate
    request = data.draw(simulate_goals(ForwardSimulate.Request))
    answer = dds.call(ForwardSimulate, "forward_simulate", request, timeout=60.0)
    _check_simulation_answer(answer, request, "forward_simulate over DDS")


@settings(FUZZ, max_examples=30)
@given(data=st.data())
def test_simulate_action_over_dds(dds, data):
    """The same generated requests as goals of the ~/simulate action: a result for each."""
    pytest.importorskip("armdyn_ros.node.simulation_services")
    from armdyn_interfaces.action import Simulate
    from rclpy.action import ActionClient
    if "simulate" not in dds.clients:
        dds.clients["simulate"] = ActionClient(dds.harness.node, Simulate, f"{dds.name}/simulate")
        assert dds.clients["simulate"].wait_for_server(timeout_sec=10.0)
    client = dds.clients["simulate"]
    goal = data.draw(simulate_goals(Simulate.Goal))
    sent = client.send_goal_async(goal)
    assert dds.harness.spin_until(sent.done, 30.0), "simulate: goal not acknowledged (hang)"
    handle = sent.result()
    assert handle.accepted
    result = handle.get_result_async()
    assert dds.harness.spin_until(result.done, 60.0), "simulate: no result (hang)"
    _check_simulation_answer(result.result().result, goal, "simulate action over DDS")


def test_fuzz_summary(dds):
    print()
    for key, count in sorted(COUNTS.items()):
        print(f"[fuzz DDS] {key}: {count}")
    assert sum(COUNTS.values()) >= 150
