"""~/forward_simulate and ~/simulate never answer a non-finite number, and answer every
reasonable contact scene.

Real nodes over the real RMW, in-process (``harness``).  The Panda scenes of
the issue that gave no simulation at all (config/panda.yaml with its joint
friction, the ready pose, a table through the flange, μ = 0.5, 1 ms, 2 s, the
input τ = G(q₀) − Jᵀf held, or no input over a table 3 cm below) succeed, say
their contact solver fallback count in ``message``, and their contact
messages obey the no-penetration law.  Hostile magnitudes in every numeric
field of a UR5e request (positions, velocities, efforts and their times,
duration, time step, output rate, surface point/normal/μ, wrench force and
torque) either are refused naming the field or answer finite numbers only.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from armdyn_interfaces.srv import ForwardSimulate
from geometry_msgs.msg import WrenchStamped
from trajectory_msgs.msg import JointTrajectoryPoint

from node_helpers import joint_state, reference_dynamics
from test_node_contact import contact_values, surface_msg
from test_node_simulation_service import arrays, duration

READY = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])
UR5E = np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0])
HOSTILE = [1e308, -1e308, 1e200, 1e30, 1e12, 5e-324, math.inf, -math.inf, math.nan]
FALLBACKS = re.compile(r"contact solver fallbacks: (\d+) steps \(largest residual ([^ ]+) m/s\)")


def finite_answer(response) -> None:
    """A success carries finite numbers only; a refusal names something."""
    if not response.success:
        assert response.message and "internal error" not in response.message, response.message
        return
    got = arrays(response.trajectory)
    for key in ("times", "positions", "velocities", "accelerations", "effort"):
        assert np.isfinite(got[key]).all(), (key, response.message)
    if response.contacts and response.contacts[0].contacts:
        values = contact_values(response.contacts)
        for key in ("force", "position", "gap"):
            assert np.isfinite(values[key]).all(), (key, response.message)


def panda_goal(ref, force, drop):
    names = ref.robot.joint_names
    tip, _ = ref.frame_pose(READY)
    goal = ForwardSimulate.Request()
    goal.initial_state = joint_state(names, READY)
    if force is not None:
        tau = ref.gravity_torques(READY) - ref.jacobian(READY)[:3].T @ np.asarray(force, float)
        goal.effort_input.joint_names = list(names)
        goal.effort_input.points = [JointTrajectoryPoint(effort=tau.tolist(),
                                                         time_from_start=duration(0.0))]
    goal.duration = duration(2.0)
    goal.time_step = 1e-3
    goal.output_rate = 100.0
    goal.contact_surfaces = [surface_msg("table", tip - [0.0, 0.0, drop], (0, 0, 1), 0.5)]
    return goal


@pytest.mark.parametrize("force,drop", [((10, 0, 10), 0.0), ((20, 0, 10), 0.0),
                                        ((8, 8, 10), 0.0), ((-25, 5, 2), 0.0), (None, 0.03),
                                        ((0, 0, 40), 0.0)])
def test_the_issues_panda_scenes_succeed_and_report_their_fallbacks(harness, force, drop):
    dut = harness.start("panda")
    name = f"{dut.get_fully_qualified_name()}/forward_simulate"
    ref = reference_dynamics("panda")
    response = harness.call(ForwardSimulate, name, panda_goal(ref, force, drop), timeout=120.0)
    assert response.success, response.message
    finite_answer(response)
    match = FALLBACKS.search(response.message)
    assert match, response.message
    assert int(match.group(1)) >= 0 and float(match.group(2)) >= 0.0
    values = contact_values(response.contacts)
    assert values["gap"].min() >= -1e-6
    assert (values["state"] != 0).any()  # the table was touched
    assert arrays(response.trajectory)["times"][-1] == pytest.approx(2.0)


def ur5e_request(ref, **fields):
    names = ref.robot.joint_names
    request = ForwardSimulate.Request()
    request.initial_state = joint_state(names, UR5E)
    request.duration = duration(0.05)
    for key, value in fields.items():
        setattr(request, key, value)
    return request


def hostile_requests(ref):
    """(label, request) with one hostile number in one field."""
    names = ref.robot.joint_names
    n = len(names)
    tip, _ = ref.frame_pose(UR5E)
    for value in HOSTILE:
        for integrator in ("stick_slip", "rk4"):
            pos = UR5E.copy()
            pos[1] = value
            yield f"position {value} {integrator}", ur5e_request(
                ref, integrator=integrator, initial_state=joint_state(names, pos))
            vel = np.zeros(n)
            vel[2] = value
            yield f"velocity {value} {integrator}", ur5e_request(
                ref, integrator=integrator, initial_state=joint_state(names, UR5E, vel))
            effort = np.zeros(n)
            effort[0] = value
            point = JointTrajectoryPoint(effort=effort.tolist(), time_from_start=duration(0.0))
            request = ur5e_request(ref, integrator=integrator)
            request.effort_input.joint_names = list(names)
            request.effort_input.points = [point]
            yield f"effort {value} {integrator}", request
            wrench = WrenchStamped()
            wrench.wrench.force.x = value
            yield f"wrench force {value} {integrator}", ur5e_request(
                ref, integrator=integrator, external_wrenches=[wrench])
            wrench = WrenchStamped()
            wrench.wrench.torque.z = value
            yield f"wrench torque {value} {integrator}", ur5e_request(
                ref, integrator=integrator, external_wrenches=[wrench])
        for field in ("time_step", "output_rate"):
            yield f"{field} {value}", ur5e_request(ref, **{field: float(value)})
        for which, surface in (
                ("point", surface_msg("t", (0.0, 0.0, value), (0, 0, 1))),
                ("normal", surface_msg("t", tip, (0.0, value, 1.0))),
                ("friction", surface_msg("t", tip, (0, 0, 1), value))):
            yield f"surface {which} {value}", ur5e_request(ref, contact_surfaces=[surface])
        # a finite but hostile duration (the message's Duration cannot hold inf/nan)
        if math.isfinite(value) and abs(value) < 9e9:
            seconds = abs(value)
            yield f"duration {seconds}", ur5e_request(
                ref, duration=duration(min(seconds, 1e9)))


def test_hostile_magnitudes_in_every_numeric_field_never_answer_non_finite(harness):
    dut = harness.start("ur5e")
    name = f"{dut.get_fully_qualified_name()}/forward_simulate"
    ref = reference_dynamics("ur5e")
    answered = refused = 0
    for label, request in hostile_requests(ref):
        response = harness.call(ForwardSimulate, name, request, timeout=60.0)
        try:
            finite_answer(response)
        except AssertionError as exc:
            raise AssertionError(f"{label}: {exc}") from None
        answered += response.success
        refused += not response.success
    assert answered > 0 and refused > 0


@pytest.mark.parametrize("field,value,expected", [
    ("wrench", 1e308, "external_wrenches[0].wrench"),
    ("effort", 1e308, "effort_input.points"),
    ("velocity", 1e308, "initial_state.velocity: joint"),
    ("velocity", 1e200, "initial_state.velocity: joint"),
])
def test_the_issues_ur5e_inputs_are_refused_naming_the_field_and_bound(harness, field, value,
                                                                        expected):
    dut = harness.start("ur5e")
    name = f"{dut.get_fully_qualified_name()}/forward_simulate"
    ref = reference_dynamics("ur5e")
    names = ref.robot.joint_names
    for integrator in ("stick_slip", "rk4"):
        request = ur5e_request(ref, integrator=integrator)
        if field == "wrench":
            wrench = WrenchStamped()
            wrench.wrench.force.z = value
            request.external_wrenches = [wrench]
        elif field == "effort":
            request.effort_input.joint_names = list(names)
            request.effort_input.points = [JointTrajectoryPoint(
                effort=[value] + [0.0] * (len(names) - 1), time_from_start=duration(0.0))]
        else:
            request.initial_state = joint_state(names, UR5E, [value] + [0.0] * (len(names) - 1))
        response = harness.call(ForwardSimulate, name, request)
        assert not response.success, (integrator, response.message)
        assert expected in response.message and "beyond" in response.message, response.message


def test_a_simulation_that_grows_beyond_float_range_fails_naming_the_step(harness):
    """Within the input bounds but unstable: an effort of 1000 × the wrist's limit for a
    long time at a coarse step — if the numbers overflow, the answer names the step and
    what grew; if they stay finite, it succeeds with finite numbers."""
    dut = harness.start("ur5e")
    name = f"{dut.get_fully_qualified_name()}/forward_simulate"
    ref = reference_dynamics("ur5e")
    names = ref.robot.joint_names
    limit = ref.robot.effort_limits
    for integrator in ("semi_implicit_euler", "rk4", "stick_slip"):
        request = ur5e_request(ref, integrator=integrator, duration=duration(20.0),
                               time_step=0.05, include_friction=False)
        request.effort_input.joint_names = list(names)
        request.effort_input.points = [JointTrajectoryPoint(
            effort=(999.0 * limit).tolist(), time_from_start=duration(0.0))]
        response = harness.call(ForwardSimulate, name, request, timeout=60.0)
        finite_answer(response)
        if not response.success:
            assert re.search(r"step \d+ \(t = [0-9.e+-]+ s\): the .* grew beyond float range",
                             response.message), response.message
