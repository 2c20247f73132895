"""Bad robot models: a clear error and no crash, wherever the model comes from.

* From a parameter (``urdf_path`` or ``robot_description``) at startup, the
  real ``armdyn_node`` executable exits with code 1 and one FATAL log line
  ``cannot start: <cause>`` — no traceback.  Cases: missing file, garbage
  XML, two root links, a negative mass, a non-positive-definite inertia, a
  path to a directory, a 1 GB (sparse) file.  The executables start in
  parallel.
* From the ``robot_description`` topic while waiting: the node logs the
  cause and keeps waiting; while running: it logs the cause and keeps
  computing with the old model.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from node_helpers import joint_state, overrides, reference_dynamics, urdf_text
from rel_helpers import PLANAR, NodeProcess, assert_no_leak

GOOD = urdf_text("two_link_planar")


def bad_models() -> dict[str, tuple[str, str]]:
    """name → (URDF text, regular expression the error must match)."""
    second_root = GOOD.replace("</robot>", '<link name="floating"><inertial><mass value="1"/>'
                               '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>'
                               '</inertial></link></robot>')
    link1 = GOOD.index('<link name="link1">')
    negative = GOOD[:link1] + GOOD[link1:].replace('<mass value="2.0"/>', '<mass value="-2.0"/>', 1)
    indefinite = GOOD[:link1] + GOOD[link1:].replace('ixx="0.001"', 'ixx="-0.5"', 1)
    return {
        "garbage XML": ("<robot name='x'><link name='a'></robot", r"XML|xml"),
        "not URDF": ("just text, no XML at all", r"XML|xml|robot"),
        "two roots": (second_root, r"root"),
        "negative mass": (negative, r"link1.*mass|mass.*link1"),
        "non-PD inertia": (indefinite, r"link1.*inertia|inertia.*link1"),
    }


@pytest.fixture(scope="module")
def startup_failures(tmp_path_factory):
    """Start one executable per bad model (in parallel); their (exit code, stderr) by case."""
    folder = tmp_path_factory.mktemp("urdf")
    cases: dict[str, tuple[list[str], str]] = {}
    for name, (text, pattern) in bad_models().items():
        path = folder / (re.sub(r"\W", "_", name) + ".urdf")
        path.write_text(text)
        cases[f"urdf_path: {name}"] = (["-p", f"urdf_path:={path}"], pattern)
    cases["robot_description: garbage XML"] = (
        ["-p", "robot_description:=<robot name='x'><link"], r"XML|xml")
    cases["urdf_path: missing file"] = (["-p", f"urdf_path:={folder}/nowhere.urdf"], r"not found")
    cases["urdf_path: a directory"] = (["-p", f"urdf_path:={folder}"], r"is a directory")
    big = folder / "huge.urdf"
    with open(big, "wb") as handle:     # 1 GB, sparse: no disk used
        handle.truncate(1 << 30)
    cases["urdf_path: 1 GB file"] = (["-p", f"urdf_path:={big}"], r"larger than|bytes")
    procs = {name: NodeProcess(*args, robot=None) for name, (args, _) in cases.items()}
    results = {name: (*proc.wait_exit(60.0), cases[name][1], str(folder))
               for name, proc in procs.items()}
    return results


CASES = [f"urdf_path: {n}" for n in bad_models()] + [
    "robot_description: garbage XML", "urdf_path: missing file", "urdf_path: a directory",
    "urdf_path: 1 GB file"]


@pytest.mark.parametrize("case", CASES)
def test_bad_startup_model_exits_1_with_a_clear_error(startup_failures, case):
    code, err, pattern, folder = startup_failures[case]
    assert code == 1, f"exit code {code}:\n{err}"
    assert "Traceback" not in err, err
    fatal = [line for line in err.splitlines() if "[FATAL]" in line]
    assert len(fatal) == 1, err
    assert "cannot start:" in fatal[0]
    cause = fatal[0].split("cannot start:", 1)[1]
    assert re.search(pattern, cause), cause
    # the cause names only what the user gave: the temporary folder appears only inside the
    # echoed urdf_path value, never a resolved path or a file the node looked at on its own
    assert cause.count(folder) <= 1, cause
    print(f"\n[urdf] {case}: exit 1, {cause.strip()}")


def test_triangle_inequality_violation_is_logged(harness, capfd):
    """A model with an impossible (but positive-definite) inertia loads with a WARN naming it.

    core/dynamics/urdf_checks.py makes this a warning on purpose (published URDFs have
    such links and still simulate); the node must say so in its log.
    """
    link1 = GOOD.index('<link name="link1">')
    triangle = GOOD[:link1] + GOOD[link1:].replace('ixx="0.001"', 'ixx="5.0"', 1)
    dut = harness.start(params=overrides("two_link_planar", robot_description=triangle))
    assert dut.snapshot().robot.name == "two_link_planar"
    err = capfd.readouterr().err
    warning = [line for line in err.splitlines() if "[WARN]" in line and "triangle" in line]
    assert warning and "link1" in warning[0], err
    print(f"\n[urdf] triangle inequality: loads, {warning[0].split(']: ', 1)[1]}")


def test_bad_model_on_topic_while_waiting_and_while_running(harness, capfd):
    dut = harness.start(params=overrides("two_link_planar", with_description=False, urdf_path=None))
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    description = harness.publisher(String, f"{harness.namespace}/robot_description", qos)
    log: list[str] = []

    def logged(text):
        def check():
            log.append(capfd.readouterr().err)
            return text in "".join(log)
        return check
    for name, (xml, pattern) in bad_models().items():   # while waiting: still waiting
        description.publish(String(data=xml))
        assert harness.spin_until(logged("still waiting for a valid one"), 10.0), name
        line = [s for s in "".join(log).splitlines() if "rejected the robot_description" in s][-1]
        assert re.search(pattern, line), (name, line)
        assert_no_leak(line.split("]: ", 1)[1])
        log.clear()
        assert dut.snapshot() is None
    description.publish(String(data=GOOD))
    assert harness.spin_until(lambda: dut.snapshot() is not None, 10.0)
    torques = harness.outputs(dut, "joint_torques")["joint_torques"]
    pub = harness.joint_states()
    ref = reference_dynamics("two_link_planar")
    for k, (name, (xml, _)) in enumerate(bad_models().items()):   # while running: old model
        description.publish(String(data=xml))
        assert harness.spin_until(logged("keeping the previous model"), 10.0), name
        log.clear()
        q = np.array([0.3, -0.2 + 0.1 * k])
        out = harness.exchange(pub, joint_state(PLANAR, q, [0.0, 0.0], 10.0 + k), torques)
        np.testing.assert_allclose(out.effort, ref.inverse_dynamics(q), rtol=1e-9, atol=1e-9)
    assert dut.snapshot().robot.name == "two_link_planar"

