"""armdyn_sim + armdyn_node over DDS (real executables): a push at the UR5e's tool through the
sim's ~/external_wrench, estimated by the node from the sim's efforts.

The sim's joint_states.effort is the effort it applies (the commanded motor effort, what a
real arm's torque sensors measure); the test-side controller holds the arm with the demo's
computed-torque law (gravity compensated by the sim's own model).  Independent references:
the push the test applies (w, at tool0 in its axes) and Jᵀw from the core Jacobian at the
positions the node echoes.

During the push the controller also cancels it (−Jᵀw fed forward, what a stiff position
controller ends up commanding), so that the arm stays still and the efforts step once:
with the arm swinging under the push, the machine's load makes the sim's ticks irregular,
and its zero-order-held efforts then differ from the observer's trapezoid rule by up to
half an effort change per tick (docs/estimation.md), beyond 5 % at moments.

Times are the sim's stamps: the push and its release are timed from the joint_states whose
efforts have stepped (the sim applying the controller's cancelling command, which the node's
observer sees), not from when the test published them.  The sim runs in lockstep with the
controller and the node on its clock (estimation_rig): the machine's load slows the run but
does not change the loop.  ``command_timeout`` 0 (the sim holds the last command however old)
is kept as a second guard: in lockstep a command is never older than one period unless the
sim's ``lockstep.timeout`` (30 s of wall time) passed.
"""

from __future__ import annotations

import numpy as np
import pytest

from estimation_rig import Rig, stamp
from armdyn_ros.demo.demo import MOTIONS, Reference

POSE = [0.3, -1.2, 1.4, -1.8, -1.4, 0.2]
K = 50.0
PUSH_FORCE = np.array([25.0, -15.0, 30.0])     # N, BY the environment ON tool0, tool0 axes
PUSH_TORQUE = np.array([0.0, 0.0, 0.0])
JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
          "wrist_2_joint", "wrist_3_joint")


def no_dry_friction() -> dict:
    """Coulomb and static friction off (a joint stuck by static friction would carry part of
    the push unseen by the efforts; docs/estimation.md, limits)."""
    out = {}
    for joint in JOINTS:
        out[f"friction__{joint}__coulomb"] = 0.0
        out[f"friction__{joint}__static"] = 0.0
    return out


@pytest.fixture
def rig_factory(tmp_path):
    rigs = []

    def make(**kwargs):
        rig = Rig(tmp_path, **kwargs)
        rigs.append(rig)
        return rig
    yield make
    for rig in rigs:
        rig.close()


# the sim holds the last effort command (module doc)
HOLD_COMMAND = {"command_timeout": 0.0}


def effort_step(rig: Rig, start: int, held: np.ndarray, size: float, away: bool) -> float:
    """Stamp of the first of ``rig.states[start:]`` whose efforts are more (``away``) or less
    than ``size``/2 from ``held`` (spins until there is one, 30 s of wall time at most: a
    guard against a hang)."""
    def find():
        for msg in rig.states[start:]:
            off = np.linalg.norm(np.asarray(msg.effort) - held) > 0.5 * size
            if off == away:
                return stamp(msg)
        return None
    assert rig.spin_until(lambda: find() is not None, 30), "the efforts did not step"
    return find()


def jt_w(rig: Rig, q: np.ndarray, wrench_tool: np.ndarray) -> np.ndarray:
    dyn = rig.sim_dynamics
    _, rotation = dyn.frame_pose(q, "tool0")
    wrench_base = np.concatenate([rotation @ wrench_tool[:3], rotation @ wrench_tool[3:]])
    return dyn.jacobian(q, "tool0").T @ wrench_base


@pytest.mark.parametrize("relay_scale", [None, 8.0], ids=["torque", "current_relay"])
def test_push_at_the_tool_is_estimated_and_detected(rig_factory, relay_scale):
    """With ``relay_scale`` the node reads efforts divided by it (a current-like signal) and
    has ``estimation.effort_scale.<joint>`` = it: the same estimates."""
    friction = no_dry_friction()
    scale = {} if relay_scale is None else {
        f"estimation__effort_scale__{j}": relay_scale for j in JOINTS}
    rig = rig_factory(sim={"initial_positions": POSE, **friction, **HOLD_COMMAND},
                      node={"estimation__enabled": True, "estimation__observer_gain": K,
                            **friction, **scale}, effort_relay_scale=relay_scale)
    rig.target = np.array(POSE)
    assert rig.spin_until(lambda: len(rig.torques) > 50 and len(rig.states) > 50
                          and len(rig.collisions) > 0, 60)
    # held: at rest (measured) for 1 s of the sim's stamps, however long the load makes that take
    assert rig.spin_until(lambda: rig.at_rest_for(1.0), 60), "the arm did not come to rest"
    assert not rig.collisions[-1].detected
    held = np.array(rig.torques[-1].effort)
    assert np.abs(held).max() < 0.05, held

    wrench = np.concatenate([PUSH_FORCE, PUSH_TORQUE])
    held_effort = np.array(rig.states[-1].effort)
    start = len(rig.states)
    rig.push(PUSH_FORCE, PUSH_TORQUE, "tool0")
    rig.feedforward = -jt_w(rig, np.array(POSE), wrench)
    step = float(np.linalg.norm(rig.feedforward))
    push_time = effort_step(rig, start, held_effort, step, away=True)
    rig.spin_for(0.5)
    onset = [c for c in rig.collisions if c.detected]
    assert onset, "no collision detected"
    assert stamp(onset[0]) - push_time <= 3.0 / K, stamp(onset[0]) - push_time
    late = [m for m in rig.wrenches if stamp(m) >= push_time + 5.0 / K]
    late_torques = [m for m in rig.torques if stamp(m) >= push_time + 5.0 / K]
    assert len(late) > 20 and len(late_torques) > 20
    tolerance = max(0.05 * np.linalg.norm(PUSH_FORCE), 0.5)
    errors = [np.linalg.norm(np.array([m.wrench.force.x, m.wrench.force.y, m.wrench.force.z])
                             - PUSH_FORCE) for m in late]
    print(f"force error after 5/K: max {max(errors):.3f} N (tolerance {tolerance:.3f} N)")
    for msg in late:
        f = msg.wrench.force
        error = np.linalg.norm(np.array([f.x, f.y, f.z]) - PUSH_FORCE)
        assert error <= tolerance, (stamp(msg) - push_time, error)
        assert msg.header.frame_id == "tool0"
    for msg in late_torques:
        want = jt_w(rig, np.array(msg.position), wrench)
        got = np.array(msg.effort)
        assert np.linalg.norm(got - want) <= 0.02 * np.linalg.norm(want), (got, want)
    assert list(rig.torques[-1].name) == list(JOINTS)

    start = len(rig.states)
    rig.push(np.zeros(3))
    rig.feedforward = np.zeros(len(JOINTS))
    release_time = effort_step(rig, start, held_effort, step, away=False)
    assert rig.spin_until(lambda: not rig.collisions[-1].detected
                          and stamp(rig.collisions[-1]) > release_time, 30)
    rig.spin_for(0.3)
    assert all(not c.detected for c in rig.collisions if stamp(c) > release_time + 3.0 / K)


def test_free_motion_at_the_demo_speed_detects_nothing(rig_factory):
    motion = MOTIONS["ur5e"]
    # command_timeout 0: see the module doc
    rig = rig_factory(sim={"initial_positions": list(motion.start), "command_timeout": 0.0},
                      node={"estimation__enabled": True})
    model = rig.model
    reference = Reference(np.array(motion.start), motion, model.lower_limits, model.upper_limits,
                          1.5)
    rig.target = np.array(motion.start)
    assert rig.spin_until(lambda: len(rig.torques) > 50 and len(rig.states) > 50, 60)
    rig.reference = reference.sample
    rig.spin_for(11.5)
    moving = [m for m in rig.torques if rig.t0 is not None and stamp(m) >= rig.t0]
    assert len(moving) > 500
    thresholds = np.array(rig.collisions[-1].thresholds)
    tau = np.abs(np.array([m.effort for m in moving]))
    times = np.array([stamp(m) for m in moving]) - rig.t0
    for lo, hi in ((0, 0.5), (0.5, 1.0), (1.0, 1.5), (1.5, 4), (4, 8), (8, 12)):
        sel = (times >= lo) & (times < hi)
        if sel.any():
            print(f"{lo}-{hi} s: peak |tau_ext| / threshold", np.round(tau[sel].max(axis=0) / thresholds, 3))
    qd = np.array([s.velocity for s in rig.states if stamp(s) >= rig.t0 + 1.5])
    assert np.abs(qd).max(axis=0).min() > 0.1   # every joint moves
    tracking = max(np.abs(np.array(s.position) - reference.sample(stamp(s) - rig.t0)[0]).max()
                   for s in rig.states if stamp(s) >= rig.t0)
    print(f"largest tracking error {tracking:.4f} rad")
    assert tracking < 0.2, f"the controller lost the arm ({tracking:.2f} rad; machine load?)"
    assert not any(c.detected for c in rig.collisions), [
        (stamp(c) - rig.t0, list(c.over_threshold)) for c in rig.collisions if c.detected][:5]


def test_payload_identified_from_static_poses_and_applied(rig_factory):
    """2.0 kg at (0.02, 0, 0.05) m in tool0 in the sim only; 12 static poses held by the
    controller (the sim's model, payload included) give the load; ``apply`` makes the node's
    ~/gravity_torques those of the sim's model."""
    from armdyn_interfaces.srv import IdentifyPayload
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    friction = no_dry_friction()
    payload = {"payload__mass": 2.0, "payload__com": [0.02, 0.0, 0.05]}
    rig = rig_factory(sim={"initial_positions": POSE, **friction, **payload, **HOLD_COMMAND},
                      node={"estimation__enabled": True, **friction})
    rig.target = np.array(POSE)
    assert rig.spin_until(lambda: len(rig.states) > 50 and len(rig.torques) > 50, 60)
    rng = np.random.default_rng(12)
    poses = [np.array(POSE) + np.r_[0.0, rng.uniform(-0.8, 0.8, 5)] for _ in range(12)]
    samples = JointTrajectory(joint_names=list(JOINTS))
    for pose in poses:
        rig.move_to(pose)
        last = rig.states[-1]
        samples.points.append(JointTrajectoryPoint(positions=list(last.position),
                                                   effort=list(last.effort)))
    request = IdentifyPayload.Request(samples=samples)
    answer = rig.service(IdentifyPayload, "identify_payload", request)
    assert answer.success, answer.message
    assert abs(answer.mass - 2.0) <= 0.01 * 2.0, answer
    com = np.array([answer.com.x, answer.com.y, answer.com.z])
    assert np.linalg.norm(com - [0.02, 0.0, 0.05]) <= 0.002, com
    assert answer.samples_used == 12
    print(f"identified {answer.mass:.5f} kg at {com} m, residual {answer.residual_rms:.2e} N m, "
          f"condition {answer.condition_number:.2f}")

    # from the node's own buffer of the last seconds (samples at rest only)
    live = rig.service(IdentifyPayload, "identify_payload",
                       IdentifyPayload.Request(duration=8.0))
    print("from the live buffer:", live.success, live.message)
    assert live.success, live.message
    assert abs(live.mass - 2.0) <= 0.02 * 2.0

    applied = rig.service(IdentifyPayload, "identify_payload",
                          IdentifyPayload.Request(samples=samples, apply=True))
    assert applied.success, applied.message
    count = len(rig.gravity)
    rig.spin_until(lambda: len(rig.gravity) > count + 50, 10)
    msg = rig.gravity[-1]
    want = rig.sim_dynamics.gravity_torques(np.array(msg.position))
    assert np.abs(np.array(msg.effort) - want).max() <= 0.01 * np.abs(want).max(), (msg.effort, want)
    # refusals say what is missing
    one_pose = JointTrajectory(joint_names=list(JOINTS), points=[samples.points[0]] * 3)
    refused = rig.service(IdentifyPayload, "identify_payload",
                          IdentifyPayload.Request(samples=one_pose))
    assert not refused.success and "one pose" in refused.message, refused.message
