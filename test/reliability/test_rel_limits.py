"""Oversized requests are refused by size before any work, and leave no memory behind.

* ``limits.max_trajectory_points`` = 1000 and a 1001-point request: refused
  naming the limit.  "Before any work" is shown by the answer itself: every
  point of the request is also malformed (ragged, NaN), and the answer names
  the size, not a point — the count is checked before any point is read.
  The same at the default limit (100,000) with a 100,001-point request.
  A 10⁷-point JointTrajectory is not built here (≈ 1.4 GB once serialized
  for 6 joints with positions, velocities and accelerations, and the
  middleware deserializes a request in full before any callback runs); the
  node's part of refusing it is the same ``len(points)`` comparison as above.
* A 10⁹-step simulation (duration 10⁶ s at 1 ms) is refused naming
  ``limits.max_simulation_steps``.
* RSS of the process before and after many refused requests (after a
  warm-up): growth under 5 MB.  The refusal's compute time is printed, not
  asserted.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from armdyn_interfaces.srv import InverseDynamics
from builtin_interfaces.msg import Duration
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from node_helpers import joint_state, overrides
from rel_helpers import UR5E, assert_no_leak, rss_kib


def malformed(count: int) -> JointTrajectory:
    """``count`` points, each with 5 positions (of 6) and a NaN: wrong everywhere but the count."""
    traj = JointTrajectory(joint_names=list(UR5E))
    bad = JointTrajectoryPoint(positions=[float("nan")] * 5)
    traj.points = [bad] * count   # one object repeated: cheap to build, same on the wire
    return traj


def test_oversized_trajectory_refused_by_size_first(harness):
    dut = harness.start(params=overrides("ur5e", limits__max_trajectory_points=1000))
    name = f"{harness.namespace}/armdyn/inverse_dynamics"
    answer = harness.call(InverseDynamics, name, InverseDynamics.Request(trajectory=malformed(1001)))
    assert not answer.success
    assert answer.message == ("trajectory.points: 1001 points, more than "
                              "limits.max_trajectory_points = 1000"), answer.message
    assert_no_leak(answer.message)
    ok = harness.call(InverseDynamics, name, InverseDynamics.Request(trajectory=malformed(1000)))
    assert ok.message.startswith("trajectory.points[0].positions"), ok.message  # within the limit
    # refusal cost and memory over many requests, through the real service callback
    service = dut.services_host.services.inverse_dynamics_service
    request = InverseDynamics.Request(trajectory=malformed(1001))
    for _ in range(20):
        service.callback(request, InverseDynamics.Response())
    before = rss_kib()
    cost = []
    for _ in range(2000):
        start = time.process_time()
        answer = service.callback(request, InverseDynamics.Response())
        cost.append(time.process_time() - start)
        assert not answer.success
    growth = rss_kib() - before
    print(f"\n[limits] 1001-point request at limit 1000: refused in median "
          f"{1e6 * np.median(cost):.0f} us CPU (max {1e6 * max(cost):.0f} us); RSS growth after "
          f"2000 refusals {growth} KiB")
    assert growth < 5 * 1024


def test_default_limit_against_a_larger_request(harness):
    dut = harness.start("ur5e")
    assert dut.snapshot().settings.max_trajectory_points == 100_000
    service = dut.services_host.services.inverse_dynamics_service
    start = time.process_time()
    answer = service.callback(InverseDynamics.Request(trajectory=malformed(100_001)),
                              InverseDynamics.Response())
    spent = time.process_time() - start
    assert answer.message == ("trajectory.points: 100001 points, more than "
                              "limits.max_trajectory_points = 100000"), answer.message
    print(f"\n[limits] 100,001-point request at the default limit: refused in {1e3 * spent:.2f} ms CPU")


def test_billion_step_simulation_refused(harness):
    pytest.importorskip("armdyn_ros.node.simulation_services")
    from armdyn_interfaces.srv import ForwardSimulate
    harness.start("ur5e")
    name = f"{harness.namespace}/armdyn/forward_simulate"
    request = ForwardSimulate.Request(initial_state=joint_state(UR5E, [0.0] * 6),
                                      duration=Duration(sec=1_000_000), time_step=1e-3)
    answers = [harness.call(ForwardSimulate, name, request, timeout=30.0) for _ in range(3)]
    before = rss_kib()
    for _ in range(100):
        answers.append(harness.call(ForwardSimulate, name, request, timeout=30.0))
    growth = rss_kib() - before
    for answer in answers:
        assert not answer.success
        assert "limits.max_simulation_steps" in answer.message, answer.message
        assert_no_leak(answer.message)
    print(f"\n[limits] 1e9-step simulation: '{answers[0].message}'; RSS growth after 100 refusals "
          f"{growth} KiB")
    assert growth < 5 * 1024
