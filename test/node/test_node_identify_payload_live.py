"""``~/identify_payload`` with ``samples`` empty (the live buffer): each refusal says what is
missing, from the node's start on (the buffer starts with the first joint_states message)."""

from __future__ import annotations

import uuid

import pytest
import rclpy
from armdyn_interfaces.srv import IdentifyPayload

from node_helpers import Harness, joint_state, overrides

UR5E = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
        "wrist_2_joint", "wrist_3_joint"]


@pytest.fixture
def harness():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    h = Harness(ctx, f"/ip_{uuid.uuid4().hex[:8]}")
    try:
        yield h
    finally:
        h.close()
        rclpy.try_shutdown(context=ctx)


def _live(harness, dut) -> IdentifyPayload.Response:
    return harness.call(IdentifyPayload, f"{dut.get_fully_qualified_name()}/identify_payload",
                        IdentifyPayload.Request(duration=5.0))


def test_refusals_before_and_after_the_first_joint_states(harness):
    dut = harness.start(params=overrides("ur5e", estimation__enabled=True))
    before = _live(harness, dut)
    # estimation is enabled: the refusal must not say it is not, but that no input came yet
    assert not before.success
    assert "no live joint_states" in before.message, before.message
    assert "enabled is false" not in before.message, before.message
    pub = harness.joint_states()
    for i in range(6):   # one pose, at rest, with efforts
        msg = joint_state(UR5E, [0.1, -1.2, 1.0, 0.3, 0.2, 0.0], [0.0] * 6, 1.0 + 0.01 * i)
        msg.effort = [0.0, -40.0, -10.0, -1.0, 0.0, 0.0]
        pub.publish(msg)
    assert harness.spin_until(lambda: dut.stats.received >= 6, 10.0)
    after = _live(harness, dut)
    assert not after.success and "all samples at one pose" in after.message, after.message


def test_refusal_with_estimation_disabled(harness):
    dut = harness.start(params=overrides("ur5e"))
    answer = _live(harness, dut)
    assert not answer.success and "estimation.enabled is false" in answer.message, answer.message
