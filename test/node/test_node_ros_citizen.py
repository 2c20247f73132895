"""armdyn_node as the standard ROS 2 tools see it, through rclpy (no ros2cli needed; test/ros2cli
runs the tools themselves): declared types of empty string arrays, [] as the default, the
deprecated estimation names, estimation topics only while enabled, services on the node itself."""

from __future__ import annotations

import pytest
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter

from armdyn_interfaces.srv import InverseDynamics
from node_helpers import overrides

STRING_ARRAYS = ("joints", "contact.surfaces", "contact.frames", "manipulability.frames")


@pytest.mark.parametrize("given", [None, [], ["shoulder_pan_joint", "shoulder_lift_joint",
                                                "elbow_joint", "wrist_1_joint", "wrist_2_joint",
                                                "wrist_3_joint"]])
def test_string_arrays_are_string_arrays_also_when_empty(harness, given):
    extra = [] if given is None else [Parameter("joints", value=given)]
    dut = harness.start(params=overrides("ur5e") + extra)
    for name in STRING_ARRAYS:
        assert dut.describe_parameter(name).type == ParameterType.PARAMETER_STRING_ARRAY, name
        assert dut.describe_parameter(name).description
    assert dut.get_parameter("joints").value == (given or [])
    assert dut.describe_parameter("joints").read_only
    refused = dut.set_parameters([Parameter("joints", value=["elbow_joint"])])[0]
    assert not refused.successful and "read-only" in refused.reason
    # a set to an empty list of another type (what `ros2 param set ... '[]'` sends) keeps the type
    assert dut.set_parameters([Parameter("contact.surfaces", Parameter.Type.BOOL_ARRAY, [])])[0] \
        .successful
    assert dut.describe_parameter("contact.surfaces").type == ParameterType.PARAMETER_STRING_ARRAY
    assert dut.get_parameter("contact.surfaces").value == []


def test_a_joints_override_that_is_not_names_is_refused_naming_it(harness):
    with pytest.raises(ValueError, match="joints: expected a list of names"):
        harness.start(params=overrides("ur5e") + [Parameter("joints", value=[1, 2])])


def test_deprecated_estimation_names_map_to_the_new_ones(harness):
    dut = harness.start(params=overrides("ur5e") + [
        Parameter("estimation.threshold.elbow_joint", value=7.0),
        Parameter("estimation.effort_offset.wrist_1_joint", value=0.5),
        Parameter("estimation.wrist_1_joint.effort_offset", value=0.25)])   # the new name wins
    assert dut.get_parameter("estimation.elbow_joint.threshold").value == 7.0
    assert dut.get_parameter("estimation.wrist_1_joint.effort_offset").value == 0.25
    assert not dut.has_parameter("estimation.threshold.elbow_joint")
    result = dut.set_parameters([Parameter("estimation.effort_scale.wrist_2_joint", value=2.0)])[0]
    assert result.successful, result.reason
    assert dut.get_parameter("estimation.wrist_2_joint.effort_scale").value == 2.0
    assert dut.snapshot().settings.estimation.effort_scale[4] == 2.0
    # a bad value under the old name is refused as under the new one
    assert not dut.set_parameters([Parameter("estimation.threshold.elbow_joint", value=-1.0)])[0] \
        .successful


def test_estimation_topics_exist_only_while_enabled(harness):
    dut = harness.start("ur5e")
    topics = [f"{dut.get_fully_qualified_name()}/{t}"
              for t in ("external_torques", "estimated_wrench", "collision")]
    names = lambda: {n for n, _ in dut.get_publisher_names_and_types_by_node(  # noqa: E731
        dut.get_name(), dut.get_namespace())}
    assert not set(topics) & names()
    assert dut.set_parameters([Parameter("estimation.enabled", value=True)])[0].successful
    assert set(topics) <= names()
    assert dut.set_parameters([Parameter("estimation.enabled", value=False)])[0].successful
    assert not set(topics) & names()


def test_services_belong_to_the_node_and_a_failure_has_no_violation_index(harness):
    dut = harness.start("two_link_planar")
    services = dict(dut.get_service_names_and_types_by_node(dut.get_name(), dut.get_namespace()))
    for name in ("inverse_dynamics", "dynamics_terms", "forward_simulate", "identify_payload"):
        assert f"{dut.get_fully_qualified_name()}/{name}" in services
    request = InverseDynamics.Request()
    request.trajectory.joint_names = ["nope"]
    answer = harness.call(InverseDynamics, f"{dut.get_fully_qualified_name()}/inverse_dynamics",
                          request)
    assert not answer.success and "trajectory.joint_names" in answer.message
    assert answer.first_violation_index == -1
