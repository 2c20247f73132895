"""The standard ``ros2`` command line on real armdyn_node and armdyn_sim processes.

Every command a ROS user would try (node, topic, service, action, param,
interface, pkg, launch), each checked on what it prints: names in the graph,
values against closed forms of the two-link arm (config/two_link_planar.urdf:
G1 = (m1 lc1 + m2 l1) g cos q1 + m2 lc2 g cos(q1 + q2), G2 = m2 lc2 g cos(q1 + q2);
M22 = m2 lc2² + Izz2), refusals naming their reason, and that a params file
written by ``ros2 param dump`` starts the executables again with the same values.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
import yaml

from conftest import CONFIG, wait_for

# config/two_link_planar.urdf
M1, M2, L1, LC1, LC2, IZZ2, G = 2.0, 1.0, 0.5, 0.25, 0.2, 1.0 / 75.0, 9.81
UR5E_MASS = 20.6   # kg, config/ur5e.urdf (UR5e technical specifications)


def two_link_gravity(q1: float, q2: float) -> tuple[float, float]:
    g2 = M2 * LC2 * G * math.cos(q1 + q2)
    return (M1 * LC1 + M2 * L1) * G * math.cos(q1) + g2, g2


def sections(info: str) -> dict[str, list[str]]:
    """``ros2 node info`` output: {"Subscribers": ["/ns/joint_states: sensor_msgs/msg/JointState", ...], ...}."""
    out: dict[str, list[str]] = {}
    current = None
    for line in info.splitlines():
        stripped = line.strip()
        if stripped.endswith(":") and line.startswith("  ") and not line.startswith("    "):
            current = stripped[:-1]
            out[current] = []
        elif current and stripped:
            out[current].append(stripped)
    return out


def lines(text: str) -> set[str]:
    return {line.strip() for line in text.splitlines() if line.strip()}


def response_field(text: str, field: str) -> str:
    """The value of ``field=`` in the repr ``ros2 service call`` prints."""
    match = re.search(rf"\b{field}=([^,)]*(?:\[[^\]]*\])?)", text)
    assert match, f"no {field}= in:\n{text}"
    return match.group(1)


def floats(text: str) -> list[float]:
    return [float(x) for x in re.findall(r"-?\d+\.\d+(?:e[-+]?\d+)?", text)]


def echo_once(tools, topic: str, msg_type: str) -> dict:
    """One message of ``topic`` as ``ros2 topic echo --once`` prints it (YAML)."""
    out = tools.ros2("topic", "echo", "--once", "--no-daemon", topic, msg_type, timeout=120).stdout
    return yaml.safe_load(out.split("---")[0])


# ---------------------------------------------------------------- node
def test_node_list_and_info_show_both_executables_and_all_services(tools):
    tools.start_node("armdyn_node")
    tools.start_node("armdyn_sim")
    out = tools.ros2_until("node", "list", "--no-daemon",
                           contains=(tools.name("armdyn_sim") + "\n", tools.name("armdyn") + "\n"))
    assert {tools.name("armdyn"), tools.name("armdyn_sim")} <= lines(out)
    assert not any("services" in line for line in lines(out)), out   # the helper is hidden
    info = sections(tools.ros2_until("node", "info", "--no-daemon", tools.name("armdyn"),
                                     contains="armdyn_interfaces/action/Simulate"))
    assert f"{tools.namespace}/joint_states: sensor_msgs/msg/JointState" in info["Subscribers"]
    assert (f"{tools.name('armdyn/joint_torques')}: sensor_msgs/msg/JointState"
            in info["Publishers"])
    for service, kind in (("inverse_dynamics", "InverseDynamics"),
                          ("dynamics_terms", "DynamicsTerms"),
                          ("forward_simulate", "ForwardSimulate"),
                          ("identify_payload", "IdentifyPayload")):
        assert (f"{tools.name('armdyn/' + service)}: armdyn_interfaces/srv/{kind}"
                in info["Service Servers"]), info["Service Servers"]
    assert (f"{tools.name('armdyn/simulate')}: armdyn_interfaces/action/Simulate"
            in info["Action Servers"])
    # estimation is off: its outputs do not exist
    assert not any("external_torques" in p for p in info["Publishers"]), info["Publishers"]
    sim = sections(tools.ros2_until("node", "info", "--no-daemon", tools.name("armdyn_sim"),
                                    contains="effort_command"))
    assert f"{tools.namespace}/joint_states: sensor_msgs/msg/JointState" in sim["Publishers"]
    assert (f"{tools.name('armdyn_sim/effort_command')}: std_msgs/msg/Float64MultiArray"
            in sim["Subscribers"])


# --------------------------------------------------------------- topics
def test_topic_list_pub_echo_hz_on_the_two_link_arm(tools):
    tools.start_node("armdyn_node", robot="two_link_planar")
    q = (0.3, 0.5)
    pub = tools.start("ros2", "topic", "pub", "-r", "20", tools.name("joint_states"),
                      "sensor_msgs/msg/JointState",
                      f"{{name: [joint1, joint2], position: [{q[0]}, {q[1]}], velocity: [0.0, 0.0]}}")
    out = tools.ros2_until("topic", "list", "--no-daemon", "-t",
                           contains=tools.name("armdyn/gravity_torques"))
    assert f"{tools.name('armdyn/gravity_torques')} [sensor_msgs/msg/JointState]" in lines(out)
    assert f"{tools.name('armdyn/base_wrench')} [geometry_msgs/msg/WrenchStamped]" in lines(out)
    msg = echo_once(tools, tools.name("armdyn/gravity_torques"), "sensor_msgs/msg/JointState")
    assert msg["name"] == ["joint1", "joint2"]
    np.testing.assert_allclose(msg["effort"], two_link_gravity(*q), rtol=1e-9, atol=1e-9)
    msg = echo_once(tools, tools.name("armdyn/joint_torques"), "sensor_msgs/msg/JointState")
    np.testing.assert_allclose(msg["effort"], two_link_gravity(*q), rtol=1e-6, atol=1e-6)
    hz = tools.start("ros2", "topic", "hz", "--window", "10", tools.name("armdyn/joint_torques"))
    assert hz.wait_output("average rate:", timeout=120), hz.output()
    rates = [float(r) for r in re.findall(r"average rate: ([0-9.]+)", hz.output())]
    assert rates and all(r > 0.0 for r in rates), hz.output()
    for tool in (hz, pub):   # the tools' own exit code on Ctrl-C is theirs, not checked here
        tool.stop()
        tools.processes.remove(tool)


# ------------------------------------------------------------- services
def test_service_list_and_call_inverse_dynamics_and_dynamics_terms(tools):
    tools.start_node("armdyn_node", robot="two_link_planar")
    out = tools.ros2_until("service", "list", "--no-daemon", "-t",
                           contains=tools.name("armdyn/forward_simulate"))
    for name, kind in (("inverse_dynamics", "InverseDynamics"), ("dynamics_terms", "DynamicsTerms"),
                       ("forward_simulate", "ForwardSimulate")):
        assert f"{tools.name('armdyn/' + name)} [armdyn_interfaces/srv/{kind}]" in lines(out)
    points = [(0.3, 0.5), (1.0, -0.2)]
    request = ("{trajectory: {joint_names: [joint1, joint2], points: ["
               + ", ".join(f"{{positions: [{a}, {b}]}}" for a, b in points) + "]}}")
    out = tools.ros2("service", "call", tools.name("armdyn/inverse_dynamics"),
                     "armdyn_interfaces/srv/InverseDynamics", request, timeout=120).stdout
    assert "success=True" in out, out
    efforts = re.findall(r"(?<![a-z_])effort=\[([^\]]+)\]", out.split("response:")[1])
    assert len(efforts) == 2, out
    for text, q in zip(efforts, points):
        np.testing.assert_allclose(floats(text), two_link_gravity(*q), rtol=1e-9, atol=1e-9)
    assert response_field(out, "within_limits") == "True"
    assert response_field(out, "first_violation_index") == "-1"
    # a bad request: success=False naming the field, no violation index
    out = tools.ros2("service", "call", tools.name("armdyn/inverse_dynamics"),
                     "armdyn_interfaces/srv/InverseDynamics",
                     "{trajectory: {joint_names: [nope], points: [{positions: [0.0]}]}}").stdout
    assert "success=False" in out and "joint" in response_field(out, "message"), out
    assert response_field(out, "first_violation_index") == "-1", out
    out = tools.ros2("service", "call", tools.name("armdyn/dynamics_terms"),
                     "armdyn_interfaces/srv/DynamicsTerms",
                     "{state: {name: [joint1, joint2], position: [0.3, 0.5]}}").stdout
    assert "success=True" in out, out
    mass = floats(re.search(r"mass_matrix=\[([^\]]*)\]", out).group(1))
    assert mass[3] == pytest.approx(M2 * LC2 ** 2 + IZZ2, rel=1e-9)
    gravity = floats(re.search(r"(?<![a-z_])gravity=\[([^\]]*)\]", out).group(1))
    np.testing.assert_allclose(gravity, two_link_gravity(0.3, 0.5), rtol=1e-9)


# --------------------------------------------------------------- action
SIM_GOAL = ("{{initial_state: {{name: [joint1, joint2], position: [0.0, 0.0], velocity: [0.0, 0.0]}}, "
            "duration: {{sec: {sec}, nanosec: {nanosec}}}, output_rate: {rate}}}")


def test_action_send_goal_with_feedback_then_cancel(tools):
    tools.start_node("armdyn_node", robot="two_link_planar")
    out = tools.ros2_until("action", "list", "-t", contains=tools.name("armdyn/simulate"))
    assert f"{tools.name('armdyn/simulate')} [armdyn_interfaces/action/Simulate]" in lines(out)
    out = tools.ros2("action", "send_goal", "--feedback", tools.name("armdyn/simulate"),
                     "armdyn_interfaces/action/Simulate",
                     SIM_GOAL.format(sec=0, nanosec=100_000_000, rate=100.0), timeout=180).stdout
    assert "Goal accepted" in out and "Feedback:" in out and "progress:" in out, out
    assert "Goal finished with status: SUCCEEDED" in out, out
    # the horizontal arm starts to fall with q̈(0) = -M(0)⁻¹ G(0) (rest, no friction); after n steps
    # of h = simulation.time_step of the semi-implicit Euler step, q = q̈ h² n (n + 1) / 2
    result = yaml.safe_load(out.split("Result:")[1].split("Goal finished")[0].strip())
    first = result["trajectory"]["points"][1]
    t = first["time_from_start"]["sec"] + first["time_from_start"]["nanosec"] * 1e-9
    m11 = M1 * LC1 ** 2 + 1 / 24 + M2 * (L1 ** 2 + LC2 ** 2 + 2 * L1 * LC2) + IZZ2
    m12 = M2 * (LC2 ** 2 + L1 * LC2) + IZZ2
    m22 = M2 * LC2 ** 2 + IZZ2
    qdd = -np.linalg.solve([[m11, m12], [m12, m22]], two_link_gravity(0.0, 0.0))
    h = 0.001
    n = round(t / h)
    assert n == 10
    np.testing.assert_allclose(first["positions"], qdd * h * h * n * (n + 1) / 2, rtol=0.01)
    # a long one, cancelled through the action's cancel service (send_goal's own Ctrl-C cancel
    # cannot work with Jazzy's rclpy: its SIGINT handler shuts the context down first and the
    # tool prints "Exception while canceling goal: None")
    goal = tools.start("ros2", "action", "send_goal", "--feedback", tools.name("armdyn/simulate"),
                       "armdyn_interfaces/action/Simulate",
                       SIM_GOAL.format(sec=3000, nanosec=0, rate=10.0))
    assert goal.wait_output("Feedback:", timeout=120), goal.output()
    out = tools.ros2("service", "call", tools.name("armdyn/simulate/_action/cancel_goal"),
                     "action_msgs/srv/CancelGoal", "{}").stdout
    assert "return_code=0" in out and "goals_canceling=[action_msgs.msg.GoalInfo(" in out, out
    assert goal.wait_output("Goal finished with status: CANCELED"), goal.output()
    assert goal.proc.wait(timeout=60) == 0
    tools.processes.remove(goal)


# ----------------------------------------------------------- parameters
def test_param_list_get_set_describe(tools):
    tools.start_node("armdyn_node")
    node = tools.name("armdyn")
    out = tools.ros2_until("param", "list", contains=f"{node}:")
    result = tools.ros2("param", "list")
    assert "timed out" not in result.stdout + result.stderr, result.stderr
    listed = lines(out)   # the call that saw the node (a fresh one may see no node yet under load)
    assert {"joints", "payload.mass", "friction.elbow_joint.viscous",
            "estimation.elbow_joint.threshold"} <= listed, out
    assert tools.ros2("param", "get", node, "payload.mass").stdout.strip() == "Double value is: 0.0"
    out = tools.ros2("param", "set", node, "payload.mass", "2.5").stdout
    assert "Set parameter successful" in out, out
    assert tools.ros2("param", "get", node, "payload.mass").stdout.strip() == "Double value is: 2.5"
    out = tools.ros2("param", "set", node, "payload.com", "[1.0, 2.0]", check=False)
    out = out.stdout + out.stderr
    assert "Setting parameter failed" in out and "payload.com" in out, out
    out = tools.ros2("param", "set", node, "acceleration.mode", "sideways", check=False)
    out = out.stdout + out.stderr
    assert "Setting parameter failed" in out and "differentiate" in out, out
    out = tools.ros2("param", "set", node, "joints", "[a]", check=False)
    out = out.stdout + out.stderr
    assert "Setting parameter failed" in out and "read-only" in out, out
    # types as declared: string arrays stay string arrays when empty, also after a set to []
    for name in ("joints", "contact.surfaces", "contact.frames"):
        out = tools.ros2("param", "describe", node, name).stdout
        assert "Type: string array" in out and "Description: " in out, out
    assert "Read only: true" in tools.ros2("param", "describe", node, "joints").stdout
    assert "Set parameter successful" in tools.ros2("param", "set", node, "contact.surfaces",
                                                    "[]").stdout
    assert "Type: string array" in tools.ros2("param", "describe", node, "contact.surfaces").stdout
    assert tools.ros2("param", "get", node, "contact.surfaces").stdout.strip() == \
        "String values are: []"
    out = tools.ros2("param", "describe", node, "payload.mass").stdout
    assert "Type: double" in out and "Min value: 0.0" in out, out
    out = tools.ros2("param", "describe", node, "acceleration.mode").stdout
    assert "Additional constraints: one of: differentiate, zero" in out, out
    out = tools.ros2("param", "describe", node, "friction.elbow_joint.coulomb").stdout
    assert "Description: friction of joint elbow_joint" in out and "Min value: 0.0" in out, out
    # every parameter has a description
    names = sorted(lines(tools.ros2("param", "list", node).stdout) - {f"{node}:"})
    out = tools.ros2("param", "describe", node, *names).stdout
    blocks = out.split("Parameter name: ")[1:]
    assert len(blocks) == len(names)
    missing = [b.split("\n")[0] for b in blocks if "Description: " not in b
               and b.split("\n")[0] not in ("use_sim_time", "start_type_description_service")]
    assert not missing, missing


def test_param_dump_and_load(tools):
    tools.start_node("armdyn_node")
    node = tools.name("armdyn")
    tools.ros2_until("param", "list", node, contains="payload.mass")
    dumped = yaml.safe_load(tools.ros2("param", "dump", node).stdout)
    params = dumped[node]["ros__parameters"]
    assert params["payload"]["mass"] == 0.0 and params["joints"] == []
    assert params["friction"]["elbow_joint"]["viscous"] == 3.0   # config/ur5e.yaml
    assert params["estimation"]["elbow_joint"]["threshold"] == pytest.approx(15.0)  # 10 % of 150
    load = tools.tmp / "load.yaml"
    load.write_text(yaml.safe_dump({node: {"ros__parameters": {
        "payload": {"mass": 1.5}, "friction": {"elbow_joint": {"viscous": 2.0}}}}}))
    out = tools.ros2("param", "load", node, load).stdout
    assert "Set parameter payload.mass successful" in out, out
    assert "Set parameter friction.elbow_joint.viscous successful" in out, out
    assert tools.ros2("param", "get", node, "payload.mass").stdout.strip() == "Double value is: 1.5"
    # loading the whole dump back: every runtime parameter is accepted (read-only ones refused)
    whole = tools.tmp / "whole.yaml"
    whole.write_text(tools.ros2("param", "dump", node).stdout)
    out = tools.ros2("param", "load", node, whole).stdout
    failed = [l for l in out.splitlines() if "failed" in l and "read-only" not in l]
    assert not failed, out


def _dump(tools, node: str) -> dict:
    return yaml.safe_load(tools.ros2("param", "dump", node).stdout)[node]["ros__parameters"]


CONTACT = ["-p", "contact.surfaces:=[table]", "-p", "contact.table.point:=[0.0, 0.0, 0.1]",
           "-p", "contact.table.normal:=[0.0, 0.0, 1.0]", "-p", "contact.table.friction:=0.7",
           "-p", "friction.elbow_joint.viscous:=2.25"]


@pytest.mark.parametrize("executable,extra", [
    ("armdyn_node", ["-p", "estimation.enabled:=true", "-p", "estimation.elbow_joint.threshold:=7.5",
                     "-p", "estimation.wrist_1_joint.effort_scale:=2.0"]),
    ("armdyn_sim", ["-p", "initial_positions:=[0.0, -1.0, 0.5, -1.5708, 0.0, 0.0]",
                    "-p", "lockstep:=true", "-p", "lockstep.timeout:=2.5"]),
])
def test_a_dump_starts_the_executable_again_with_the_same_values(tools, executable, extra):
    name = "armdyn" if executable == "armdyn_node" else "armdyn_sim"
    node = tools.name(name)
    first = tools.start_node(executable, *CONTACT, *extra)
    tools.ros2_until("param", "list", node, contains="contact.table.point")
    before = _dump(tools, node)
    assert before["contact"]["surfaces"] == ["table"]
    assert before["contact"]["table"]["friction"] == 0.7
    assert before["friction"]["elbow_joint"]["viscous"] == 2.25
    if executable == "armdyn_node":
        assert before["estimation"]["enabled"] is True
        assert before["estimation"]["elbow_joint"]["threshold"] == 7.5
    else:   # `lockstep` given at start is held as lockstep.enabled beside lockstep.timeout
        assert before["lockstep"] == {"enabled": True, "timeout": 2.5}
    dump = tools.tmp / "dump.yaml"
    dump.write_text(tools.ros2("param", "dump", node).stdout)
    assert first.stop() == 0
    tools.processes.remove(first)
    second = tools.start_node(executable, "--params-file", dump, robot=None)
    assert "cannot start" not in second.output()
    tools.ros2_until("param", "list", node, contains="contact.table.point")
    assert _dump(tools, node) == before
    # the contact surface is in force: a dump-started sim publishes its contact
    if executable == "armdyn_sim":
        msg = echo_once(tools, tools.name("armdyn_sim/contacts"), "armdyn_interfaces/msg/ContactArray")
        assert [c["surface"] for c in msg["contacts"]] == ["table"]


def test_deprecated_estimation_names_still_work_with_a_warning(tools):
    node = tools.name("armdyn")
    proc = tools.start_node("armdyn_node", "-p", "estimation.threshold.elbow_joint:=7.0")
    assert "use estimation.elbow_joint.threshold" in proc.output(), proc.output()
    tools.ros2_until("param", "list", node, contains="estimation.elbow_joint.threshold")
    assert tools.ros2("param", "get", node, "estimation.elbow_joint.threshold").stdout.strip() == \
        "Double value is: 7.0"
    listed = lines(tools.ros2("param", "list", node).stdout)
    assert "estimation.threshold.elbow_joint" not in listed
    out = tools.ros2("param", "set", node, "estimation.effort_scale.wrist_1_joint", "2.0").stdout
    assert "Set parameter successful" in out, out
    assert tools.ros2("param", "get", node, "estimation.wrist_1_joint.effort_scale").stdout.strip() \
        == "Double value is: 2.0"
    assert proc.wait_output("use estimation.wrist_1_joint.effort_scale"), proc.output()


def test_estimation_topics_exist_only_while_enabled(tools):
    tools.start_node("armdyn_node")
    node = tools.name("armdyn")
    topics = [tools.name(f"armdyn/{t}") for t in ("external_torques", "estimated_wrench", "collision")]
    tools.ros2_until("topic", "list", "--no-daemon", contains=tools.name("armdyn/joint_torques"))
    assert not set(topics) & lines(tools.ros2("topic", "list", "--no-daemon").stdout)
    assert "Set parameter successful" in tools.ros2("param", "set", node, "estimation.enabled",
                                                    "true").stdout
    out = tools.ros2_until("topic", "list", "--no-daemon", contains=topics[2])
    assert set(topics) <= lines(out), out
    assert "Set parameter successful" in tools.ros2("param", "set", node, "estimation.enabled",
                                                    "false").stdout
    gone = wait_for(lambda: not set(topics) & lines(tools.ros2("topic", "list", "--no-daemon").stdout))
    assert gone, tools.ros2("topic", "list", "--no-daemon").stdout


# ------------------------------------------------------------- remapping
def test_services_and_action_remap_like_topics(tools):
    ns = tools.namespace
    tools.start_node("armdyn_node", "-r", f"{ns}/armdyn/inverse_dynamics:={ns}/my_inverse_dynamics",
                     "-r", f"~/simulate:={ns}/my_simulate",
                     "-r", f"~/joint_torques:={ns}/my_torques", robot="two_link_planar")
    out = tools.ros2_until("service", "list", "--no-daemon", contains=f"{ns}/my_inverse_dynamics")
    assert f"{ns}/armdyn/inverse_dynamics" not in lines(out)
    assert f"{ns}/armdyn/dynamics_terms" in lines(out)
    out = tools.ros2_until("action", "list", contains=f"{ns}/my_simulate")
    assert f"{ns}/armdyn/simulate" not in lines(out)
    info = sections(tools.ros2_until("node", "info", "--no-daemon", tools.name("armdyn"),
                                     contains=("my_simulate", "my_inverse_dynamics", "my_torques")))
    assert (f"{ns}/my_inverse_dynamics: armdyn_interfaces/srv/InverseDynamics"
            in info["Service Servers"])
    assert f"{ns}/my_simulate: armdyn_interfaces/action/Simulate" in info["Action Servers"]
    assert f"{ns}/my_torques: sensor_msgs/msg/JointState" in info["Publishers"]
    out = tools.ros2("service", "call", f"{ns}/my_inverse_dynamics",
                     "armdyn_interfaces/srv/InverseDynamics",
                     "{trajectory: {joint_names: [joint1, joint2], points: [{positions: [0.3, 0.5]}]}}",
                     timeout=120).stdout
    assert "success=True" in out, out
    np.testing.assert_allclose(floats(re.search(r"(?<![a-z_])effort=\[([^\]]+)\]",
                                                out.split("response:")[1]).group(1)),
                               two_link_gravity(0.3, 0.5), rtol=1e-9)


# ------------------------------------------------------ interface and pkg
def test_interface_show_and_pkg(tools):
    out = tools.ros2("interface", "show", "armdyn_interfaces/srv/InverseDynamics").stdout
    assert "int32 first_violation_index" in out and "trajectory_msgs/JointTrajectory trajectory" in out
    out = tools.ros2("interface", "show", "armdyn_interfaces/action/Simulate").stdout
    assert "float64 progress" in out, out
    assert "armdyn_interfaces/msg/Manipulability" in lines(tools.ros2("interface", "list").stdout)
    out = tools.ros2("pkg", "executables", "armdyn_ros").stdout
    assert {"armdyn_ros armdyn_node", "armdyn_ros armdyn_sim"} <= lines(out), out


# ---------------------------------------------------------------- launch
def test_ros2_launch_node_and_sim_then_ctrl_c(tools):
    ns = tools.namespace
    launch = tools.start("ros2", "launch", "armdyn_ros", "armdyn.launch.py", "robot:=ur5e",
                         f"namespace:={ns}", "with_sim:=true")
    msg = echo_once(tools, f"{ns}/armdyn/base_wrench", "geometry_msgs/msg/WrenchStamped")
    # the sim holds the arm at rest straight up: the mount carries the weight
    assert msg["wrench"]["force"]["z"] == pytest.approx(-UR5E_MASS * 9.81, rel=2e-3)
    out = tools.ros2_until("node", "list", "--no-daemon",
                           contains=(f"{ns}/armdyn\n", f"{ns}/armdyn_sim\n"))
    assert {f"{ns}/armdyn", f"{ns}/armdyn_sim"} <= lines(out), out
    assert launch.stop() == 0, launch.output()
    tools.processes.remove(launch)
    out = launch.output()
    assert "Traceback" not in out, out
    assert re.search(r"process has finished cleanly \[pid \d+\].*armdyn_node", out) or \
        out.count("process has finished cleanly") == 2, out


def test_ros2_launch_params_file_without_sim(tools):
    ns = tools.namespace
    launch = tools.start("ros2", "launch", "armdyn_ros", "armdyn.launch.py",
                         f"params_file:={CONFIG / 'two_link_planar.yaml'}", f"namespace:={ns}",
                         "with_sim:=false", "node_name:=dyn")
    out = tools.ros2_until("param", "get", f"{ns}/dyn", "tip_frame", contains="String value")
    assert out.strip() == "String value is: tool"
    assert f"{ns}/armdyn_sim" not in lines(tools.ros2("node", "list", "--no-daemon").stdout)
    assert launch.stop() == 0, launch.output()
    tools.processes.remove(launch)
    assert "Traceback" not in launch.output()
