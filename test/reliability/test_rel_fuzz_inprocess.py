"""Property-based fuzzing of the node's input handling, in-process, with many examples.

The code under test is the real one: ``JointStateReader`` and the callbacks that
the real ``ArmDynNode`` registered with rclpy (the joint_states subscription's
callback and each service's callback), called directly so that hundreds of
examples run in seconds; what they publish travels over the real RMW to a test
subscription.  The DDS path itself is fuzzed with fewer examples in
test_rel_fuzz_dds.py.

Each example is judged by an independent oracle (fuzz_strategies.py) and
followed by a good input that must be answered correctly (against the core
built independently in the test); no output may carry NaN/Inf; every
rejection is counted under its reason; no message names a path or carries a
traceback.  Hypothesis runs derandomized (fixed examples in CI).
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
import rclpy
from armdyn_interfaces.srv import DynamicsTerms, InverseDynamics
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sensor_msgs.msg import JointState

from armdyn_ros.wire.messages import Ignored, JointStateReader, Rejected
from armdyn_ros.core import RobotModel
from fuzz_strategies import (expected_reading, expected_state, joint_states, mostly_finite, names_for, text,
                             trajectories)
from node_helpers import Harness, joint_state, overrides, reference_dynamics, urdf_text
from rel_helpers import UR5E, assert_no_leak

FUZZ = settings(deadline=None, derandomize=True, database=None,
                suppress_health_check=list(HealthCheck))
MESSAGES: list[str] = []   # every error text produced here (counted in the summary test)
OUTCOMES: Counter = Counter()   # generated cases per test and outcome (printed at the end)


@pytest.fixture(scope="module")
def ur5e_node():
    """A real ArmDynNode (q̈ = 0 so each output has a closed reference) and a test harness."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    harness = Harness(ctx, f"/f{__import__('os').getpid()}_{__import__('uuid').uuid4().hex[:6]}")
    dut = harness.start(params=overrides("ur5e", acceleration__mode="zero",
                                         limits__max_trajectory_points=50))
    out = harness.outputs(dut, "joint_torques", "gravity_torques", "base_wrench")
    try:
        yield harness, dut, out, reference_dynamics("ur5e")
    finally:
        harness.close()
        rclpy.try_shutdown(context=ctx)


# ------------------------------------------------------------------ reader

READER = JointStateReader(RobotModel(urdf_text("ur5e")))


@settings(FUZZ, max_examples=800)
@given(msg=joint_states(UR5E))
def test_joint_state_reader_matches_oracle(msg):
    """The reader accepts exactly what docs/interfaces.md allows (any subset of the joints),
    ignores a message naming no model joint and names the reason otherwise."""
    reason, index, q, v = expected_reading(msg, UR5E)
    OUTCOMES[f"reader {reason}"] += 1
    try:
        got_q, got_v = READER.read(msg)
    except Ignored as exc:
        assert reason == "ignored", (reason, str(exc))
        assert_no_leak(str(exc), MESSAGES, echoed=msg.name)   # it names what it ignored
        return
    except Rejected as exc:
        assert exc.reason == reason, (exc.reason, str(exc))
        assert_no_leak(str(exc), MESSAGES)
        return
    assert reason == "ok"
    layout = READER.layout
    np.testing.assert_array_equal(layout.joints if layout.joints is not None else np.arange(6),
                                  index)
    np.testing.assert_array_equal(got_q, q)
    np.testing.assert_array_equal(got_v, v)


# ---------------------------------------------------------------- live path

def _finite_msg(msg) -> bool:
    if isinstance(msg, JointState):
        return bool(np.isfinite(msg.position).all() and np.isfinite(msg.velocity).all()
                    and np.isfinite(msg.effort).all())
    f, t = msg.wrench.force, msg.wrench.torque
    return bool(np.isfinite([f.x, f.y, f.z, t.x, t.y, t.z]).all())


#: (q, v) of the last good message the live callback test sent (model order; none yet: zero)
LAST_GOOD = [np.zeros(6), np.zeros(6)]


@settings(FUZZ, max_examples=300)
@given(msg=joint_states(UR5E), good=st.lists(st.floats(-2.0, 2.0), min_size=12, max_size=12))
def test_live_callback_fuzz(ur5e_node, msg, good):
    """Any JointState: ignored, counted under its reason, withheld (some joints only, the
    others too old) or answered for the merged state; the next good one is exact."""
    harness, dut, out, ref = ur5e_node
    callback = dut._joint_sub.callback   # what the executor calls for each message
    stats = dut.stats
    before = dict(stats.rejected), stats.accepted, len(out["joint_torques"])
    ignored, withheld = stats.ignored, stats.withheld
    reason, index, q, v = expected_reading(msg, UR5E)
    if reason == "ok":   # merged per joint: the others keep the last good message's values
        q_merged, v_merged = LAST_GOOD[0].copy(), LAST_GOOD[1].copy()
        q_merged[index], v_merged[index] = q, v
        tau = ref.inverse_dynamics(q_merged, v_merged, np.zeros(6))
        if not (np.isfinite(tau).all() and np.isfinite(ref.gravity_torques(q_merged)).all()
                and np.isfinite(ref.base_wrench(q_merged, v_merged, np.zeros(6))).all()):
            reason = "non_finite_result"
    callback(msg)
    if reason != "ignored" and len(index if index is not None else ()) < 6 \
            and stats.withheld == withheld + 1:
        reason = "withheld"   # some joints only, and the others are older than max_age
    OUTCOMES[f"live callback {reason}"] += 1
    assert stats.ignored == ignored + (reason == "ignored")
    assert stats.withheld == withheld + (reason == "withheld")
    if reason == "ok":
        assert stats.accepted == before[1] + 1
        assert harness.spin_until(lambda: len(out["joint_torques"]) > before[2], 5.0)
        np.testing.assert_allclose(out["joint_torques"][before[2]].effort, tau,
                                   rtol=1e-9, atol=1e-9)
        np.testing.assert_array_equal(out["joint_torques"][before[2]].position, q_merged)
    else:
        assert stats.accepted == before[1]
    if reason in ("ok", "ignored", "withheld"):
        assert stats.rejected == before[0], (reason, stats.rejected)
    else:
        assert stats.rejected.get(reason, 0) == before[0].get(reason, 0) + 1, (reason, stats.rejected)
    # the next good message is answered correctly
    q_good, v_good = np.array(good[:6]), np.array(good[6:])
    callback(joint_state(list(reversed(UR5E)), q_good[::-1], v_good[::-1], 0.0))
    LAST_GOOD[:] = [q_good, v_good]
    accepted = 2 if reason == "ok" else 1
    assert stats.accepted == before[1] + accepted
    count = before[2] + accepted
    assert harness.spin_until(lambda: all(len(x) >= count for x in out.values()), 5.0)
    last = out["joint_torques"][-1]
    np.testing.assert_allclose(last.effort, ref.inverse_dynamics(q_good, v_good, np.zeros(6)),
                               rtol=1e-9, atol=1e-9)
    assert list(last.name) == UR5E
    for kind in out.values():
        assert all(_finite_msg(m) for m in kind[before[2]:])
    assert not any(k.startswith("internal_error") for k in stats.rejected)


# ----------------------------------------------------------------- services

def _id_oracle(traj, joints, max_points) -> str | None:
    """The field an InverseDynamics request must be refused for (None = acceptable)."""
    names = list(traj.joint_names)
    if any(names.count(j) != 1 for j in joints):
        return "trajectory.joint_names"
    points = traj.points
    if not points or len(points) > max_points:
        return "trajectory.points:"
    width = len(names)
    for field, optional in (("positions", False), ("velocities", True), ("accelerations", True)):
        lengths = [len(getattr(p, field)) for p in points]
        if optional and not any(lengths):
            continue
        for i, m in enumerate(lengths):
            if m != width and not (optional and m == 0):
                return f"trajectory.points[{i}].{field}"
        for i, m in enumerate(lengths):
            if m == 0:
                return f"trajectory.points[{i}].{field}"
        for i, p in enumerate(points):
            if not np.isfinite(np.asarray(getattr(p, field))).all():
                return f"trajectory.points[{i}].{field}"
    return None


def _good_id_request(rng_values) -> InverseDynamics.Request:
    from test_node_services import trajectory  # the node tests' request builder
    q = np.array(rng_values).reshape(2, 6)
    return InverseDynamics.Request(trajectory=trajectory(UR5E, q, np.zeros_like(q), np.zeros_like(q)))


@settings(FUZZ, max_examples=500)
@given(traj=trajectories(UR5E), flags=st.tuples(st.booleans(), st.booleans(), st.booleans()),
       good=st.lists(st.floats(-2.0, 2.0), min_size=12, max_size=12))
def test_inverse_dynamics_fuzz(ur5e_node, traj, flags, good):
    """Ragged, NaN, unknown-joint, empty, oversized and non-monotonic requests."""
    harness, dut, _, ref = ur5e_node
    service = dut.services_host.services.inverse_dynamics_service
    expected = _id_oracle(traj, UR5E, 50)
    request = InverseDynamics.Request(trajectory=traj, include_gravity=flags[0],
                                      include_friction=flags[1], include_payload=flags[2])
    answer = service.callback(request, InverseDynamics.Response())
    OUTCOMES[f"inverse_dynamics {'ok' if answer.success else (expected or 'too large')}"
             .split("[")[0]] += 1
    assert_no_leak(answer.message, MESSAGES, echoed=traj.joint_names)
    assert "internal error" not in answer.message
    if expected is not None:
        assert not answer.success and answer.message.startswith(expected), (expected, answer.message)
    elif answer.success:
        effort = np.array([p.effort for p in answer.torques.points])
        assert np.isfinite(effort).all()
        assert [p.time_from_start for p in answer.torques.points] == \
            [p.time_from_start for p in traj.points]   # echoed, whatever their order
    else:   # only non-finite torques from finite but huge inputs may still be refused
        assert "not finite" in answer.message, answer.message
    good_answer = service.callback(_good_id_request(good), InverseDynamics.Response())
    assert good_answer.success, good_answer.message
    q = np.array(good).reshape(2, 6)
    np.testing.assert_allclose([p.effort for p in good_answer.torques.points],
                               [ref.inverse_dynamics(x, np.zeros(6), np.zeros(6)) for x in q],
                               rtol=1e-9, atol=1e-9)


FRAMES = st.one_of(st.sampled_from(["", "tool0", "base_link", "wrist_3_link", "world", "tool0 "]),
                   text)


@settings(FUZZ, max_examples=300)
@given(state=joint_states(UR5E), frame=FRAMES)
def test_dynamics_terms_fuzz(ur5e_node, state, frame):
    """Any state and frame: refused naming the field, or every returned term is finite."""
    harness, dut, _, ref = ur5e_node
    service = dut.services_host.services.dynamics_terms_service
    answer = service.callback(DynamicsTerms.Request(state=state, frame=frame),
                              DynamicsTerms.Response())
    OUTCOMES[f"dynamics_terms {'ok' if answer.success else answer.message.split(':')[0]}"
             .split("[")[0]] += 1
    assert_no_leak(answer.message, MESSAGES, echoed=[*state.name, frame])
    assert "internal error" not in answer.message
    reason, q, v = expected_state(state, UR5E)
    if reason != "ok":
        assert not answer.success and answer.message.startswith("state."), answer.message
        return
    if not ref.robot.has_frame(frame or ref.robot.tip_frame):
        assert not answer.success and answer.message.startswith("frame"), answer.message
        return
    if answer.success:
        for name in ("mass_matrix", "coriolis_matrix", "gravity", "friction", "jacobian",
                     "cartesian_inertia", "cartesian_coriolis"):
            assert np.isfinite(getattr(answer, name)).all(), name
        np.testing.assert_allclose(np.reshape(answer.mass_matrix, (6, 6)), ref.mass_matrix(q),
                                   rtol=1e-9, atol=1e-9)
    else:
        assert "not finite" in answer.message, answer.message


def test_messages_scanned():
    """The fuzz runs above produced error messages, and all were scanned (see assert_no_leak)."""
    assert len(MESSAGES) > 100
    print(f"\n[fuzz in-process] {len(MESSAGES)} error messages scanned: no path, no traceback; "
          f"{len(set(MESSAGES))} distinct")
    for key, count in sorted(OUTCOMES.items()):
        print(f"[fuzz in-process] {key}: {count}")


def test_names_strategy_reaches_duplicates():
    """The name strategy does produce duplicated model joints (a guard on the fuzzing itself)."""
    from hypothesis import find
    dup = find(names_for(UR5E), lambda n: n.count(UR5E[0]) > 1, settings=FUZZ)
    assert dup.count(UR5E[0]) > 1
    assert find(mostly_finite, lambda x: x != x, settings=FUZZ) != 0.0   # NaN reached
