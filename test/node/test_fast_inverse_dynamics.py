"""~/inverse_dynamics through the C message conversions (armdyn_ros.wire.fast_srv_types).

The fast server against a plain rclpy client (answers equal, message for
message, to the typed handler's and to the core), the numpy client against
the fast and the typed server (torques against the core and the 2-link
closed form), bad requests, bad buffers given to the kernel, no memory
growth, the self-check's fallback, and ARMDYN_NATIVE=0 in a subprocess.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from armdyn_interfaces.srv import InverseDynamics
from rclpy.serialization import deserialize_message, serialize_message

from armdyn_ros.wire import fast_srv_check
from armdyn_ros.wire import fast_srv_types
from armdyn_ros.core import native
from armdyn_ros.core import ExternalWrench
from armdyn_ros.client.inverse_dynamics import InverseDynamicsClient, result_of, typed_request
from node_helpers import overrides, reference_dynamics
from test_node_services import trajectory, wrench_msg

ROOT = Path(__file__).resolve().parents[2]
NATIVE_OFF = os.environ.get("ARMDYN_NATIVE") == "0"
needs_kernel = pytest.mark.skipif(NATIVE_OFF, reason="ARMDYN_NATIVE=0")


def closed_form_two_link(q, qd, qdd):
    """τ = M(q) q̈ + C(q, q̇) q̇ + G(q) of config/two_link_planar (see test_core_planar)."""
    from test_core_planar import christoffel_c, gravity, mass
    return np.array([mass(a) @ c + christoffel_c(a, b) @ b + gravity(a)
                     for a, b, c in zip(q, qd, qdd)])


@pytest.fixture
def panda(harness):
    dut = harness.start("panda", params=overrides("panda", limits__max_trajectory_points=500))
    return harness, dut, reference_dynamics("panda")


def _service(harness) -> str:
    return f"{harness.namespace}/armdyn/inverse_dynamics"


def _typed_answer(dut, request) -> InverseDynamics.Response:
    """The node's own typed handler on a fresh copy of ``request`` (in-process)."""
    copy = deserialize_message(serialize_message(request), InverseDynamics.Request)
    return dut.services_host.services.inverse_dynamics_service.callback(
        copy, InverseDynamics.Response())


def _fast_call(harness, client, *args, **kwargs):
    future = client.call_async(client.request(*args, **kwargs))
    assert harness.spin_until(future.done, 30.0), "no answer"
    return result_of(future.result())


@needs_kernel
def test_kernel_built_and_self_checked():
    assert fast_srv_types.KERNEL in native.kernel_modules()
    assert fast_srv_types.KERNEL not in native.missing(), "run scripts/setup.sh"
    assert native.load(fast_srv_types.KERNEL) is not None
    assert fast_srv_check.fast_types() is not None, fast_srv_check.fallback_reason()
    sizes = fast_srv_check.fast_types().kernel.struct_sizes()
    assert sizes == {"request": 112, "response": 144, "point": 104, "wrench": 80}


@needs_kernel
def test_fast_server_answers_a_plain_client_as_the_typed_path(panda, rng):
    harness, dut, ref = panda
    assert dut.services_host.services.fast is not None
    model = ref.robot
    k = 60
    q, qd, qdd = (rng.uniform(-s, s, (k, model.n)) for s in (2.0, 1.0, 3.0))
    names = list(model.joint_names) + ["gripper"]
    order = rng.permutation(len(names))
    msg_names = [names[i] for i in order]

    def spread(x):
        return np.concatenate([x, np.full((k, 1), 0.5)], axis=1)[:, order]

    w = rng.normal(0.0, 5.0, 6)
    request = InverseDynamics.Request(include_friction=False)
    request.trajectory = trajectory(msg_names, spread(q), spread(qd), spread(qdd))
    request.trajectory.header.frame_id = "world ü"
    request.trajectory.header.stamp.sec = 17
    request.external_wrenches = [wrench_msg("panda_link8", w)]
    response = harness.call(InverseDynamics, _service(harness), request)
    assert response.success, response.message
    assert response == _typed_answer(dut, request)   # every field, byte-identical semantics
    got = np.array([p.effort for p in response.torques.points])
    index = [msg_names.index(j) for j in model.joint_names]
    expected = ref.inverse_dynamics_batch(q, qd, qdd, [ExternalWrench("panda_link8", tuple(w))],
                                          include_friction=False)
    np.testing.assert_allclose(got[:, index], expected, rtol=1e-9, atol=1e-9)
    assert np.all(got[:, msg_names.index("gripper")] == 0.0)
    assert response.torques.header == request.trajectory.header
    for src, out in zip(request.trajectory.points, response.torques.points):
        assert (out.positions, out.velocities, out.accelerations, out.time_from_start) == \
            (src.positions, src.velocities, src.accelerations, src.time_from_start)


@needs_kernel
def test_fast_client_against_the_fast_server(panda, rng):
    harness, dut, ref = panda
    client = InverseDynamicsClient(harness.node, _service(harness))
    assert client.fast
    names = list(ref.robot.joint_names)
    q, qd, qdd = (rng.uniform(-1.0, 1.0, (40, 7)) for _ in range(3))
    result = _fast_call(harness, client, names, q, qd, qdd, times=np.arange(40) * 0.01)
    assert result.success, result.message
    np.testing.assert_allclose(result.torques, ref.inverse_dynamics_batch(q, qd, qdd),
                               rtol=1e-9, atol=1e-9)
    check = ref.effort_check(result.torques)
    np.testing.assert_allclose(result.peak_effort, check.peak, rtol=1e-12)
    assert (result.within_limits, result.first_violation_index) == \
        (check.within_limits, check.first_violation_index)
    # reversed joint order, no velocities/accelerations (= zero)
    result = _fast_call(harness, client, names[::-1], q[:, ::-1])
    np.testing.assert_allclose(result.torques[:, ::-1], ref.inverse_dynamics_batch(q, None, None),
                               rtol=1e-9, atol=1e-9)
    result = _fast_call(harness, client, names, np.zeros((501, 7)))
    assert not result.success and "more than limits.max_trajectory_points = 500" in result.message


@pytest.mark.parametrize("server_fast", [True, False])
def test_fast_client_two_link_closed_form(harness, rng, monkeypatch, server_fast):
    """Against the fast server and the typed one (any server: the wire format is the srv's)."""
    if server_fast and NATIVE_OFF:
        pytest.skip("ARMDYN_NATIVE=0")
    client = InverseDynamicsClient(harness.node, _service(harness))
    assert client.fast != NATIVE_OFF
    if not server_fast:
        monkeypatch.setitem(fast_srv_check._STATE, "types", None)
        monkeypatch.setitem(fast_srv_check._STATE, "reason", "test: typed server")
    dut = harness.start("two_link_planar")
    assert (dut.services_host.services.fast is not None) == server_fast
    q, qd, qdd = (rng.uniform(-2.0, 2.0, (25, 2)) for _ in range(3))
    names = list(reference_dynamics("two_link_planar").robot.joint_names)
    result = _fast_call(harness, client, names, q, qd, qdd, include_friction=False,
                        include_payload=False)
    assert result.success, result.message
    np.testing.assert_allclose(result.torques, closed_form_two_link(q, qd, qdd), atol=1e-9)


BAD = [  # (edit of a good 20-point Panda request, start of the expected message)
    (lambda r: setattr(r.trajectory, "points", []), "trajectory.points: no points"),
    (lambda r: setattr(r.trajectory, "joint_names", []), "trajectory.joint_names: missing joint"),
    (lambda r: setattr(r.trajectory.points[12], "velocities", [0.0] * 6),
     "trajectory.points[12].velocities: expected 7 values (or none for all points), got 6"),
    (lambda r: setattr(r.trajectory.points[3], "positions", [0.0] * 8),
     "trajectory.points[3].positions: expected 7 values, got 8"),
    (lambda r: setattr(r.trajectory.points[4], "accelerations", []),
     "trajectory.points[4].accelerations: empty while other points have 7 values"),
    (lambda r: setattr(r.trajectory.points[7], "positions", [float("nan")] * 7),
     "trajectory.points[7].positions: contains NaN or Inf"),
    (lambda r: setattr(r.trajectory, "points", r.trajectory.points * 26),
     "trajectory.points: 520 points, more than limits.max_trajectory_points = 500"),
    (lambda r: r.external_wrenches.append(wrench_msg("nowhere", np.ones(6))),
     "external_wrenches[0].header.frame_id: unknown frame 'nowhere'"),
    (lambda r: r.external_wrenches.append(wrench_msg("", [np.inf] + [0.0] * 5)),
     "external_wrenches[0].wrench: contains NaN or Inf"),
    (lambda r: setattr(r.trajectory.points[0], "velocities", [1e200] * 7),
     "trajectory.points[0]: the torques are not finite"),
]


@needs_kernel
def test_bad_requests_answered_like_the_typed_path(panda):
    harness, dut, ref = panda
    names = list(ref.robot.joint_names)
    zeros = np.zeros((20, 7))
    for edit, expected in BAD:
        request = InverseDynamics.Request(trajectory=trajectory(names, zeros, zeros, zeros))
        edit(request)
        response = harness.call(InverseDynamics, _service(harness), request)
        assert not response.success and response.message.startswith(expected), response.message
        assert response == _typed_answer(dut, request) == InverseDynamics.Response(
            success=False, message=response.message)
    good = InverseDynamics.Request(trajectory=trajectory(names, zeros))
    assert harness.call(InverseDynamics, _service(harness), good).success   # still serving


@needs_kernel
def test_kernel_refuses_bad_buffers_without_crashing():
    types = fast_srv_check.fast_types()
    wire = fast_srv_types.wire(["a", "b"], np.zeros((3, 2)), np.zeros((3, 2)))
    cases = [
        (wire[:2] + (np.zeros((3, 2), np.float32),) + wire[3:], TypeError),     # float32
        (wire[:2] + (np.zeros((3, 3)),) + wire[3:], ValueError),                # 9 values, not 6
        (wire[:2] + (np.zeros((2, 3)).T,) + wire[3:], ValueError),              # not contiguous
        (wire[:2] + (None,) + wire[3:], ValueError),                            # no positions
        (wire[:5] + (np.full((3, 2), -1, np.int64),) + wire[6:], ValueError),  # negative nanosec
        (wire[:9] + ([("tool", 1.0)],), TypeError),                             # short wrench
        (wire[:1] + ((0, 0, b"frame"),) + wire[2:], TypeError),                  # bytes frame_id
        (wire[:9], TypeError),                                                  # 9 items
    ]
    for bad, error in cases:
        with pytest.raises(error):
            serialize_message(types.Request(bad))
    response = types.Response(success=True)
    response._echo, response._effort = None, None
    response.peak_effort = np.zeros(3, np.int64)
    with pytest.raises(TypeError):
        serialize_message(response)
    view = types.view(deserialize_message(
        serialize_message(typed_request(["a"], np.zeros((4, 1)))), types.Request))
    with pytest.raises(ValueError):
        types.Response().echo(view, np.zeros((4, 2)))
    response = types.Response(success=True)
    response._echo, response._effort = view.capsule, np.zeros(3)                # 3 values, not 4
    with pytest.raises(ValueError):
        serialize_message(response)
    with pytest.raises(ValueError, match="points\\[0\\].velocities: expected 1 values, got 0"):
        view.stack("velocities", 1)


@needs_kernel
def test_no_memory_growth_over_many_large_conversions():
    """Every kernel path on 10,000 points, 100 times: the RSS stays put (no leak)."""
    types = fast_srv_check.fast_types()
    k, names = 10_000, [f"j{i}" for i in range(7)]
    q = np.linspace(-1.0, 1.0, k * 7).reshape(k, 7)
    request = types.Request(fast_srv_types.wire(names, q, q, q, np.arange(k) * 1e-3))
    data = serialize_message(request)

    def once():
        view = types.view(deserialize_message(data, types.Request))
        arrays = [view.stack(field, 7) for field in ("positions", "velocities", "accelerations")]
        response = types.Response(success=True, message="x")
        response.peak_effort = arrays[0][0]
        response.echo(view, arrays[1])
        answer = deserialize_message(serialize_message(response), types.Response)
        assert fast_srv_types.decode_response(answer).effort.shape == (k, 7)
        serialize_message(request)

    def rss_mb() -> float:
        with open("/proc/self/statm") as handle:
            return int(handle.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6

    for _ in range(10):
        once()
    before = rss_mb()
    for _ in range(100):
        once()
    assert rss_mb() - before < 8.0   # one iteration allocates ≈ 6 MB: a leak shows at once


def test_self_check_failure_falls_back_to_rclpy_types(harness, monkeypatch):
    monkeypatch.setattr(fast_srv_check, "self_check", lambda types: "test: differs")
    monkeypatch.setattr(fast_srv_check, "_STATE", {})
    expected = "disabled by ARMDYN_NATIVE=0" if NATIVE_OFF else "test: differs"
    assert fast_srv_check.fast_types() is None
    assert fast_srv_check.fallback_reason() == expected
    dut = harness.start("two_link_planar")
    assert dut.services_host.services.fast is None
    request = InverseDynamics.Request(trajectory=trajectory(["joint1", "joint2"], np.zeros((3, 2))))
    response = harness.call(InverseDynamics, _service(harness), request)
    assert response.success, response.message
    np.testing.assert_allclose([p.effort for p in response.torques.points],
                               closed_form_two_link(*[np.zeros((3, 2))] * 3), atol=1e-9)


@needs_kernel
def test_self_check_sees_a_wrong_conversion(monkeypatch):
    types = fast_srv_check.fast_types()
    monkeypatch.setattr(fast_srv_types.RequestView, "stack",
                        lambda self, field, width: np.zeros((self.count, width)))
    assert fast_srv_check.self_check(types) == "request view: positions differ"


def test_fallback_with_native_disabled_in_a_subprocess(namespace):
    script = textwrap.dedent(f"""
        import numpy as np, rclpy, sys
        sys.path[:0] = [{str(ROOT / 'test' / 'node')!r}, {str(ROOT / 'test' / 'core')!r}]
        from armdyn_ros.wire import fast_srv_check
        from armdyn_ros.client.inverse_dynamics import InverseDynamicsClient
        from node_helpers import Harness
        from test_fast_inverse_dynamics import closed_form_two_link
        assert fast_srv_check.fast_types() is None
        print(fast_srv_check.fallback_reason())
        ctx = rclpy.Context(); rclpy.init(context=ctx)
        h = Harness(ctx, {namespace!r})
        dut = h.start("two_link_planar")
        assert dut.services_host.services.fast is None
        client = InverseDynamicsClient(h.node, {namespace!r} + "/armdyn/inverse_dynamics")
        assert not client.fast
        q = np.array([[0.3, -0.7], [1.1, 0.4]]); v = q * 2; a = -q
        future = client.call_async(client.request(["joint1", "joint2"], q, v, a))
        assert h.spin_until(future.done, 30.0)
        from armdyn_ros.client.inverse_dynamics import result_of
        r = result_of(future.result())
        assert r.success, r.message
        np.testing.assert_allclose(r.torques, closed_form_two_link(q, v, a), atol=1e-9)
        print("ok")
        h.close(); rclpy.try_shutdown(context=ctx)
    """)
    env = dict(os.environ, ARMDYN_NATIVE="0")
    out = subprocess.run([sys.executable, "-c", script], env=env, cwd=ROOT, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.split()[-1] == "ok" and "disabled by ARMDYN_NATIVE=0" in out.stdout


@needs_kernel
def test_fuzzed_requests_answered_like_the_typed_path(harness):
    """Generated names (any unicode), ragged/NaN/empty arrays, wrenches, any time_from_start:
    the fast server's answer over DDS equals the typed handler's, field for field."""
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    from fuzz_strategies import text, trajectories
    from rel_helpers import UR5E
    dut = harness.start(params=overrides("ur5e", limits__max_trajectory_points=10))
    client = harness.node.create_client(InverseDynamics, _service(harness))
    assert harness.spin_until(client.service_is_ready, 10.0)
    wrench = st.tuples(st.one_of(st.sampled_from(["", "tool0", "base_link"]), text),
                       st.lists(st.floats(-1e3, 1e3), min_size=6, max_size=6))

    @settings(deadline=None, derandomize=True, database=None, max_examples=80,
              suppress_health_check=list(HealthCheck))
    @given(traj=trajectories(UR5E, max_points=12), wrenches=st.lists(wrench, max_size=2),
           flags=st.tuples(st.booleans(), st.booleans(), st.booleans()))
    def check(traj, wrenches, flags):
        request = InverseDynamics.Request(
            trajectory=traj, include_gravity=flags[0], include_friction=flags[1],
            include_payload=flags[2], external_wrenches=[wrench_msg(f, w) for f, w in wrenches])
        future = client.call_async(request)
        assert harness.spin_until(future.done, 30.0), "no answer"
        assert future.result() == _typed_answer(dut, request)

    check()
