"""~/inverse_dynamics_arrays (flat row-major arrays) on a real node.

Against the JointTrajectory service ``~/inverse_dynamics`` of the same node
(same torques, peaks, limit check), the 2-link closed form through the numpy
client ``armdyn_ros.client``, core identities (gravity alone, the external
wrench as -Jᵀw, the payload and friction flags), and every kind of bad
request answered ``success: false`` naming the field, with
``first_violation_index`` -1, while the node keeps serving.
"""

from __future__ import annotations

import numpy as np
import pytest
from armdyn_interfaces.srv import InverseDynamics, InverseDynamicsArrays

from armdyn_ros.client import InverseDynamicsClient, request, result_of
from armdyn_ros.core import ExternalWrench
from node_helpers import overrides, reference_dynamics
from test_node_services import trajectory, wrench_msg


def closed_form_two_link(q, qd, qdd):
    """τ = M(q) q̈ + C(q, q̇) q̇ + G(q) of config/two_link_planar (see test_core_planar)."""
    from test_core_planar import christoffel_c, gravity, mass
    return np.array([mass(a) @ c + christoffel_c(a, b) @ b + gravity(a)
                     for a, b, c in zip(q, qd, qdd)])


@pytest.fixture
def panda(harness):
    dut = harness.start("panda", params=overrides("panda", limits__max_trajectory_points=500))
    return harness, dut, reference_dynamics("panda")


def _name(harness, service: str = "inverse_dynamics_arrays") -> str:
    return f"{harness.namespace}/armdyn/{service}"


def _call(harness, client, names, *arrays, **options):
    future = client.call_async(names, *arrays, **options)
    assert harness.spin_until(future.done, 30.0), "no answer"
    return result_of(future.result(), names)


def test_arrays_answer_as_the_trajectory_service(panda, rng):
    """A superset in a shuffled order, wrenches, friction off: the two services agree exactly."""
    harness, dut, ref = panda
    model = ref.robot
    k = 60
    q, qd, qdd = (rng.uniform(-s, s, (k, model.n)) for s in (2.0, 1.0, 3.0))
    names = list(model.joint_names) + ["gripper"]
    order = rng.permutation(len(names))
    msg_names = [names[i] for i in order]

    def spread(x):
        return np.concatenate([x, np.full((k, 1), 0.5)], axis=1)[:, order]

    w = rng.normal(0.0, 5.0, 6)
    typed = InverseDynamics.Request(include_friction=False)
    typed.trajectory = trajectory(msg_names, spread(q), spread(qd), spread(qdd))
    typed.external_wrenches = [wrench_msg("panda_link8", w)]
    expected = harness.call(InverseDynamics, _name(harness, "inverse_dynamics"), typed)
    assert expected.success, expected.message

    req = request(msg_names, spread(q), spread(qd), spread(qdd), include_friction=False,
                  external_wrenches=[wrench_msg("panda_link8", w)])
    got = harness.call(InverseDynamicsArrays, _name(harness), req)
    assert got.success, got.message
    assert got.message == expected.message and "gripper" in got.message
    efforts = np.array(got.efforts).reshape(k, len(msg_names))
    np.testing.assert_array_equal(efforts, [p.effort for p in expected.torques.points])
    np.testing.assert_array_equal(got.peak_effort, expected.peak_effort)
    assert (got.within_limits, got.first_violation_index) == \
        (expected.within_limits, expected.first_violation_index)
    index = [msg_names.index(j) for j in model.joint_names]
    core = ref.inverse_dynamics_batch(q, qd, qdd, [ExternalWrench("panda_link8", tuple(w))],
                                      include_friction=False)
    np.testing.assert_allclose(efforts[:, index], core, rtol=1e-9, atol=1e-9)
    assert np.all(efforts[:, msg_names.index("gripper")] == 0.0)


def test_limit_violation_index_as_the_trajectory_service(panda):
    """Gravity at rest is within the limits; a huge acceleration at point 7 is not."""
    harness, dut, ref = panda
    names = list(ref.robot.joint_names)
    q = np.zeros((12, 7))
    qdd = np.zeros((12, 7))
    qdd[7:, 1] = 1e4
    typed = InverseDynamics.Request(trajectory=trajectory(names, q, None, qdd))
    expected = harness.call(InverseDynamics, _name(harness, "inverse_dynamics"), typed)
    got = harness.call(InverseDynamicsArrays, _name(harness), request(names, q, None, qdd))
    assert got.success and not got.within_limits
    assert got.first_violation_index == expected.first_violation_index == 7
    check = ref.effort_check(np.array(got.efforts).reshape(12, 7))
    assert check.first_violation_index == 7
    assert f"{check.violating_joint} exceeded first at point 7" in got.message
    at_rest = harness.call(InverseDynamicsArrays, _name(harness), request(names, q))
    assert at_rest.success and at_rest.within_limits and at_rest.first_violation_index == -1


def test_numpy_client_two_link_closed_form(harness, rng):
    dut = harness.start("two_link_planar")
    client = InverseDynamicsClient(harness.node, _name(harness))
    q, qd, qdd = (rng.uniform(-2.0, 2.0, (25, 2)) for _ in range(3))
    names = list(dut.snapshot().robot.joint_names)
    result = _call(harness, client, names, q, qd, qdd, include_friction=False,
                   include_payload=False)
    assert result.success, result.message
    assert result.torques.shape == (25, 2) and result.first_violation_index == -1
    np.testing.assert_allclose(result.torques, closed_form_two_link(q, qd, qdd), atol=1e-9)
    # reversed column order: the same torques, reversed
    back = _call(harness, client, names[::-1], q[:, ::-1], qd[:, ::-1], qdd[:, ::-1],
                 include_friction=False, include_payload=False)
    np.testing.assert_allclose(back.torques[:, ::-1], result.torques, atol=1e-12)
    np.testing.assert_allclose(back.peak_effort[::-1], np.abs(result.torques).max(axis=0),
                               atol=1e-12)


def test_flags_and_wrenches_against_core_identities(panda, rng):
    """v = a = 0: τ = G(q); without gravity 0; friction adds F(q̇); a wrench w (in the
    frame's axes, at its origin) adds -J(q)ᵀ [R w_f; R w_τ] (J in base axes, R the frame's)."""
    harness, dut, ref = panda
    client = InverseDynamicsClient(harness.node, _name(harness))
    names = list(ref.robot.joint_names)
    q = rng.uniform(-2.0, 2.0, (9, 7))
    still = _call(harness, client, names, q, include_payload=False, include_friction=False)
    bare = reference_dynamics("panda", payload__mass=0.0)     # G(q) of the arm alone
    np.testing.assert_allclose(still.torques, [bare.gravity_torques(x) for x in q],
                               rtol=1e-9, atol=1e-9)
    nothing = _call(harness, client, names, q, include_gravity=False, include_payload=False,
                    include_friction=False)
    np.testing.assert_allclose(nothing.torques, 0.0, atol=1e-12)
    v = rng.uniform(-1.0, 1.0, (9, 7))
    no_friction = _call(harness, client, names, q, v, include_friction=False)
    friction = _call(harness, client, names, q, v)
    np.testing.assert_allclose(friction.torques - no_friction.torques,
                               [ref.friction_torques(x) for x in v], rtol=1e-9, atol=1e-9)
    w = rng.normal(0.0, 10.0, 6)
    pushed = _call(harness, client, names, q, include_payload=False, include_friction=False,
                   external_wrenches=[("panda_link8", *w)])
    for x, free, tau in zip(q, still.torques, pushed.torques):
        rotation = ref.frame_pose(x, "panda_link8")[1]
        in_base = np.concatenate([rotation @ w[:3], rotation @ w[3:]])
        np.testing.assert_allclose(tau - free, -ref.jacobian(x, "panda_link8").T @ in_base,
                                   rtol=1e-9, atol=1e-9)


BAD = [  # (edit of a good 20-point Panda request, start of the expected message)
    (lambda r: setattr(r, "positions", []), "positions: no points"),
    (lambda r: setattr(r, "joint_names", r.joint_names[:6]), "positions: 140 values, not a multiple"),
    (lambda r: setattr(r, "joint_names", r.joint_names[:6] + ["x"]), "joint_names: missing joint"),
    (lambda r: setattr(r, "positions", r.positions[:7 * 19]), "velocities: expected 133 values"),
    (lambda r: setattr(r, "velocities", r.velocities[:-1]),
     "velocities: expected 140 values (20 points x 7 joints, or none), got 139"),
    (lambda r: setattr(r, "accelerations", r.accelerations * 2),
     "accelerations: expected 140 values (20 points x 7 joints, or none), got 280"),
    (lambda r: r.positions.__setitem__(7 * 12 + 3, float("nan")),
     "positions: contains NaN or Inf at point 12"),
    (lambda r: setattr(r, "positions", r.positions * 26),
     "positions: 520 points, more than limits.max_trajectory_points = 500"),
    (lambda r: r.external_wrenches.append(wrench_msg("nowhere", np.ones(6))),
     "external_wrenches[0].header.frame_id: unknown frame 'nowhere'"),
    (lambda r: r.external_wrenches.append(wrench_msg("", [np.inf] + [0.0] * 5)),
     "external_wrenches[0].wrench: contains NaN or Inf"),
    (lambda r: r.velocities.__setitem__(slice(14, 21), type(r.velocities)("d", [1e200] * 7)),
     "point 2: the torques are not finite"),
]


def test_bad_requests_name_the_field(panda):
    harness, dut, ref = panda
    names = list(ref.robot.joint_names)
    zeros = np.zeros((20, 7))
    for edit, expected in BAD:
        req = request(names, zeros, zeros, zeros)
        edit(req)
        response = harness.call(InverseDynamicsArrays, _name(harness), req)
        assert not response.success and response.message.startswith(expected), \
            (expected, response.message)
        assert response.first_violation_index == -1
        assert len(response.efforts) == 0 and len(response.peak_effort) == 0
    good = harness.call(InverseDynamicsArrays, _name(harness), request(names, zeros))
    assert good.success and len(good.efforts) == 140        # still serving


def test_client_refuses_arrays_of_the_wrong_shape():
    with pytest.raises(ValueError, match=r"positions: expected shape \(k, 2\)"):
        request(["a", "b"], np.zeros((4, 3)))
    with pytest.raises(ValueError, match="velocities: expected shape"):
        request(["a", "b"], np.zeros((4, 2)), np.zeros((3, 2)))
