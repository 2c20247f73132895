"""Contact through armdyn_node: the contact.* parameters and ~/forward_simulate with surfaces.

Real nodes over the real RMW, in-process (the ``harness`` fixture).  The
pressed-and-dragged UR5e tip: the service's ContactArray forces equal the
core's run in this process, and physical laws hold on the message values
themselves: the cone |f_t| ≤ μ f_n, the applied force carried while
sticking, G(q) − τ_in = J_cᵀ f_c at rest, |f_t| = μ f_n while sliding.
"""

from __future__ import annotations

import numpy as np
import pytest
from armdyn_interfaces.msg import Contact, ContactSurface
from armdyn_interfaces.srv import ForwardSimulate
from geometry_msgs.msg import Point, Vector3, WrenchStamped
from rcl_interfaces.srv import SetParameters, SetParametersAtomically
from rclpy.parameter import Parameter
from trajectory_msgs.msg import JointTrajectoryPoint

from armdyn_ros.core.simulation.contact import ContactSurface as CoreSurface
from armdyn_ros.core.dynamics.rigid_body import ExternalWrench
from armdyn_ros.core.simulation.simulator import EffortSchedule, SimulationRequest, Simulator
from node_helpers import joint_state, overrides, reference_dynamics
from test_node_simulation_service import arrays, duration

PRESS = np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0])  # UR5e, tool0 0.465 m above its base
MU = 0.5
NORMAL = 10.0


def surface_msg(name, point, normal, mu=MU) -> ContactSurface:
    return ContactSurface(name=name, point=Point(x=float(point[0]), y=float(point[1]),
                                                 z=float(point[2])),
                          normal=Vector3(x=float(normal[0]), y=float(normal[1]),
                                         z=float(normal[2])), friction=float(mu))


def press_goal(ref, tangential: float, seconds: float, **fields):
    """UR5e tool0 on a table through its start position, pressed by τ = G − Jᵀf (no friction)."""
    names = ref.robot.joint_names
    tip, _ = ref.frame_pose(PRESS)
    f = np.array([tangential, 0.0, NORMAL])
    tau = ref.gravity_torques(PRESS) - ref.jacobian(PRESS)[:3].T @ f
    goal = ForwardSimulate.Request()
    goal.initial_state = joint_state(names, PRESS)
    goal.effort_input.joint_names = list(names)
    goal.effort_input.points = [JointTrajectoryPoint(effort=tau.tolist(),
                                                     time_from_start=duration(0.0))]
    goal.duration = duration(seconds)
    goal.include_friction = False
    goal.output_rate = 100.0
    for key, value in fields.items():
        setattr(goal, key, value)
    return goal, tip, f, tau


def contact_values(contacts) -> dict[str, np.ndarray]:
    """state (k, p), force (k, p, 3), position (k, p, 3), gap (k, p) of ContactArray[]."""
    return {
        "state": np.array([[c.state for c in a.contacts] for a in contacts]),
        "force": np.array([[[c.force.x, c.force.y, c.force.z] for c in a.contacts]
                           for a in contacts]),
        "position": np.array([[[c.position.x, c.position.y, c.position.z] for c in a.contacts]
                              for a in contacts]),
        "gap": np.array([[c.gap for c in a.contacts] for a in contacts]),
        "stamps": np.array([a.header.stamp.sec + 1e-9 * a.header.stamp.nanosec
                            for a in contacts]),
    }


@pytest.fixture
def ur5e(harness):
    dut = harness.start("ur5e")
    return harness, dut, f"{dut.get_fully_qualified_name()}/forward_simulate", \
        reference_dynamics("ur5e")


def core_run(ref, goal_tau, tip, seconds, **extra):
    table = CoreSurface("table", tuple(tip), (0.0, 0.0, 1.0), MU)
    request = SimulationRequest(PRESS, None, seconds, 1e-3,
                                efforts=EffortSchedule(np.zeros(1), goal_tau[None, :]),
                                include_friction=False, output_rate=100.0,
                                contact_surfaces=(table,), **extra)
    return Simulator(ref).run(request)


def test_pressed_then_dragged_forces_equal_the_core_and_obey_coulomb(ur5e):
    harness, dut, name, ref = ur5e
    # sticking: f_t = 4.9 N < μ f_n = 5 N
    tip, _ = ref.frame_pose(PRESS)
    goal, tip, f, tau = press_goal(ref, 4.9, 0.3,
                                   contact_surfaces=[surface_msg("table", tip, (0, 0, 2))])
    response = harness.call(ForwardSimulate, name, goal)
    assert response.success, response.message
    got = contact_values(response.contacts)
    traj = arrays(response.trajectory)
    assert len(response.contacts) == len(response.trajectory.points)
    np.testing.assert_allclose(got["stamps"], traj["times"], rtol=0, atol=1e-9)
    assert all(a.header.frame_id == "base_link" for a in response.contacts)
    assert [(c.frame, c.surface) for c in response.contacts[0].contacts] == [("tool0", "table")]
    reference = core_run(ref, tau, tip, 0.3)
    np.testing.assert_allclose(got["force"], reference.contacts.force, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(got["state"], reference.contacts.state)
    # laws on the message values: sticking carries the applied force; equilibrium identity
    assert (got["state"] == Contact.STICKING).all()
    np.testing.assert_allclose(got["force"][:, 0], np.tile(f, (len(got["force"]), 1)),
                               rtol=0, atol=1e-6)
    force = got["force"][:, 0]
    assert (np.hypot(force[:, 0], force[:, 1]) <= MU * force[:, 2] + 1e-9).all()
    for q, fc in zip(traj["positions"], force):
        lhs = ref.gravity_torques(q) - tau
        np.testing.assert_allclose(ref.jacobian(q)[:3].T @ fc, lhs, rtol=1e-6,
                                   atol=1e-6 * np.abs(lhs).max())
    tips = np.array([ref.frame_pose(q)[0] for q in traj["positions"]])
    np.testing.assert_allclose(got["position"][:, 0], tips, rtol=0, atol=1e-12)
    assert np.abs(tips - tip).max() < 1e-9

    # sliding: f_t = 5.5 N > μ f_n
    goal, tip, f, tau = press_goal(ref, 5.5, 0.1,
                                   contact_surfaces=[surface_msg("table", tip, (0, 0, 1))])
    response = harness.call(ForwardSimulate, name, goal)
    assert response.success, response.message
    got = contact_values(response.contacts)
    reference = core_run(ref, tau, tip, 0.1)
    np.testing.assert_allclose(got["force"], reference.contacts.force, rtol=0, atol=1e-12)
    assert (got["state"][:-1, 0] == Contact.SLIDING).all()
    force = got["force"][:-1, 0]
    np.testing.assert_allclose(np.hypot(force[:, 0], force[:, 1]), MU * force[:, 2], rtol=1e-6)
    # the arm pushes the table along −x and slips that way; friction opposes the slip
    x = np.array([ref.frame_pose(q)[0][0] for q in arrays(response.trajectory)["positions"]])
    assert (np.diff(x) < 0).all() and (force[:, 0] > 0).all()
    assert got["gap"].min() >= -1e-6


def test_external_wrench_and_contact_parameters_apply(ur5e):
    """Surfaces from contact.* parameters; a wrench on tool0 presses it into the table."""
    harness, dut, name, ref = ur5e
    tip, rotation = ref.frame_pose(PRESS)
    results = dut.set_parameters_atomically([
        Parameter("contact.table.point", value=[float(x) for x in tip]),
        Parameter("contact.table.normal", value=[0.0, 0.0, 1.0]),
        Parameter("contact.surfaces", value=["table"])])
    assert results.successful, results.reason
    # push down by 20 N in base axes, expressed in tool0's axes
    push_base = np.array([0.0, 0.0, -20.0])
    push_tool = rotation.T @ push_base
    wrench = WrenchStamped()
    wrench.header.frame_id = "tool0"
    wrench.wrench.force.x, wrench.wrench.force.y, wrench.wrench.force.z = push_tool.tolist()
    goal = ForwardSimulate.Request()
    goal.initial_state = joint_state(ref.robot.joint_names, PRESS)
    goal.duration = duration(0.2)
    goal.gravity_compensation = True
    goal.include_friction = False
    goal.output_rate = 50.0
    goal.external_wrenches = [wrench]
    response = harness.call(ForwardSimulate, name, goal)
    assert response.success, response.message
    got = contact_values(response.contacts)
    reference = Simulator(ref).run(SimulationRequest(
        PRESS, None, 0.2, 1e-3, include_friction=False, gravity_compensation=True,
        output_rate=50.0, wrenches=(ExternalWrench("tool0", tuple(push_tool) + (0, 0, 0)),),
        contact_surfaces=(CoreSurface("table", tuple(tip), (0, 0, 1), MU),)))
    np.testing.assert_allclose(got["force"], reference.contacts.force, rtol=0, atol=1e-12)
    # the table carries the push: f = −push (the arm floats; no input)
    assert (got["state"] == Contact.STICKING).all()
    np.testing.assert_allclose(got["force"][:, 0], np.tile(-push_base, (len(got["force"]), 1)),
                               rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("params, field", [
    ([("contact.table.point", [0.0, 0.0, 0.1]), ("contact.table.normal", [0.0, 0.0, 0.0]),
      ("contact.surfaces", ["table"])], "contact.table.normal"),
    ([("contact.table.point", [0.0, float("nan"), 0.1]), ("contact.table.normal", [0.0, 0.0, 1.0]),
      ("contact.surfaces", ["table"])], "contact.table.point"),
    ([("contact.table.point", [0.0, 0.0]), ], "contact.table.point"),
    ([("contact.table.point", "x"), ], "contact.table.point"),
    ([("contact.table.point", ["a", "b", "c"]), ], "contact.table.point"),
    ([("contact.table.point", [0.0, 0.0, 0.1]), ("contact.table.normal", [0.0, 0.0, 1.0]),
      ("contact.table.friction", -0.1), ("contact.surfaces", ["table"])],
     "contact.table.friction"),
    ([("contact.surfaces", ["wall"])], "contact.wall.point"),
    ([("contact.frames", ["no_such_link"])], "contact.frames[0]"),
    ([("contact.surfaces", ["a b"])], "contact.surfaces[0]"),
    ([("contact.frames", ["tool0", "wrist_3_link"]),
      ("contact.surfaces", [f"s{i}" for i in range(33)])]
     + [(f"contact.s{i}.point", [0.0, 0.0, -1.0]) for i in range(33)]
     + [(f"contact.s{i}.normal", [0.0, 0.0, 1.0]) for i in range(33)],
     "contact.frames × contact.surfaces"),
])
def test_bad_contact_parameters_are_refused_naming_the_field(harness, params, field):
    dut = harness.start("ur5e")
    node = harness.node
    client = node.create_client(SetParametersAtomically,
                                f"{dut.get_fully_qualified_name()}/set_parameters_atomically")
    assert harness.spin_until(client.service_is_ready, 10.0)
    request = SetParametersAtomically.Request(parameters=[
        Parameter(n, value=v).to_parameter_msg() for n, v in params])
    future = client.call_async(request)
    assert harness.spin_until(future.done, 10.0)
    result = future.result().result
    assert not result.successful
    assert field in result.reason, result.reason
    assert dut.model.snapshot().settings.contact_surfaces == ()


def test_surface_added_at_runtime_one_parameter_at_a_time_over_the_service(harness):
    """ros2 param set style: point, normal, then the list; the simulation then uses it."""
    dut = harness.start("ur5e")
    client = harness.node.create_client(SetParameters,
                                        f"{dut.get_fully_qualified_name()}/set_parameters")
    assert harness.spin_until(client.service_is_ready, 10.0)

    def set_one(name, value):
        future = client.call_async(SetParameters.Request(
            parameters=[Parameter(name, value=value).to_parameter_msg()]))
        assert harness.spin_until(future.done, 10.0)
        return future.result().results[0]

    refused = set_one("contact.surfaces", ["floor"])
    assert not refused.successful and "contact.floor.point" in refused.reason
    assert set_one("contact.floor.point", [0.0, 0.0, -0.2]).successful
    assert set_one("contact.floor.normal", [0.0, 0.0, 3.0]).successful
    assert set_one("contact.floor.friction", 0.8).successful
    ok = set_one("contact.surfaces", ["floor"])
    assert ok.successful, ok.reason
    surfaces = dut.model.snapshot().settings.contact_surfaces
    assert surfaces == (CoreSurface("floor", (0.0, 0.0, -0.2), (0.0, 0.0, 1.0), 0.8),)
    assert set_one("contact.frames", ["wrist_3_link", "tool0"]).successful
    assert dut.model.snapshot().settings.contact_frames == ("wrist_3_link", "tool0")
    # cleared again: no contact
    future = client.call_async(SetParameters.Request(parameters=[
        Parameter("contact.surfaces", Parameter.Type.STRING_ARRAY, []).to_parameter_msg()]))
    assert harness.spin_until(future.done, 10.0)
    assert future.result().results[0].successful
    assert dut.model.snapshot().settings.contact_surfaces == ()


def test_surfaces_from_a_params_yaml_and_request_errors_name_the_field(harness, tmp_path):
    params = overrides("ur5e", contact__surfaces=["table"],
                       contact__table__point=[0.0, 0.0, -0.5],
                       contact__table__normal=[0, 0, 1],     # integers, as YAML gives them
                       contact__frames=["tool0"])
    dut = harness.start(params=params)
    settings = dut.model.snapshot().settings
    assert settings.contact_surfaces == (CoreSurface("table", (0.0, 0.0, -0.5), (0.0, 0.0, 1.0),
                                                     0.5),)
    assert settings.contact_frames == ("tool0",)
    assert dut.get_parameter("contact.table.friction").value == 0.5
    name = f"{dut.get_fully_qualified_name()}/forward_simulate"
    ref = reference_dynamics("ur5e")
    goal = ForwardSimulate.Request()
    goal.initial_state = joint_state(ref.robot.joint_names, PRESS)
    goal.duration = duration(0.01)
    for field, value, expected in [
        ("contact_surfaces", [surface_msg("t", (0, 0, 0), (0, 0, 0))],
         "contact_surfaces[0].normal"),
        ("contact_surfaces", [surface_msg("t", (0, 0, 0), (0, 0, 1), -1.0)],
         "contact_surfaces[0].friction"),
        ("contact_frames", ["nope"], "contact_frames[0]"),
        ("external_wrenches", [WrenchStamped()], None),
    ]:
        request = ForwardSimulate.Request()
        request.initial_state, request.duration = goal.initial_state, goal.duration
        setattr(request, field, value)
        response = harness.call(ForwardSimulate, name, request)
        if expected is None:
            assert response.success, response.message
            # the parameters' table applies: one pair per point, separated (0.5 m below)
            assert all(len(a.contacts) == 1 for a in response.contacts)
            assert all(a.contacts[0].state == Contact.SEPARATED for a in response.contacts)
        else:
            assert not response.success and expected in response.message, response.message
    bad = WrenchStamped()
    bad.header.frame_id = "nowhere"
    request = ForwardSimulate.Request()
    request.initial_state, request.duration = goal.initial_state, goal.duration
    request.external_wrenches = [WrenchStamped(), bad]
    response = harness.call(ForwardSimulate, name, request)
    assert not response.success and "external_wrenches[1]" in response.message


def test_action_contacts_equal_the_service(ur5e):
    """~/simulate carries the same contact fields and answer as ~/forward_simulate."""
    from action_msgs.msg import GoalStatus
    from armdyn_interfaces.action import Simulate
    from test_node_simulation_action import Goal, action_client
    harness, dut, name, ref = ur5e
    tip, _ = ref.frame_pose(PRESS)
    request, *_ = press_goal(ref, 5.5, 0.1, contact_surfaces=[surface_msg("table", tip, (0, 0, 1))])
    goal = Simulate.Goal()
    for field in ForwardSimulate.Request.get_fields_and_field_types():
        setattr(goal, field, getattr(request, field))
    status, result = Goal(harness, action_client(harness, dut), goal).wait()
    assert status == GoalStatus.STATUS_SUCCEEDED and result.success, result.message
    response = harness.call(ForwardSimulate, name, request)
    got, want = contact_values(result.contacts), contact_values(response.contacts)
    for key in ("state", "force", "position", "gap", "stamps"):
        np.testing.assert_array_equal(got[key], want[key], err_msg=key)
    assert (got["state"][:-1, 0] == Contact.SLIDING).all()
