"""Whole robots in the core: mimic joints, trees with several arms, round-off inertias.

References, each independent of the code under test:

* the plain model (Pinocchio without mimic support: every joint independent),
  driven along the mimic constraint (q_f = m q_j + o, q̇_f = m q̇_j, q̈_f = m q̈_j)
  and its torques projected onto the independent joints (τ_j + Σ m τ_f);
* closed forms for a two-finger gripper on a fixed palm;
* MuJoCo, which turns the URDF's ``<mimic>`` into an equality constraint, for
  forward simulation of the Panda-like hand's fingers;
* the arms and end frames read off the descriptions by hand.
"""

from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pytest

from whole_robots import PANDA_ARM, gripper, panda_gripper, two_arm_joints, two_arm_torso
from armdyn_ros.core import RobotModel
from armdyn_ros.core.dynamics.rigid_body import Dynamics
from armdyn_ros.core.dynamics.urdf_checks import NOTE, WARNING, parse_urdf_root, review_urdf
from armdyn_ros.core.simulation.simulator import EffortSchedule, SimulationRequest, Simulator
from armdyn_ros.core.dynamics.friction import FrictionModel

G = np.array([0.0, 0.0, -9.81])


def plain_reference(xml: str, robot: RobotModel):
    """τ(q, q̇, q̈) of the independent joints from the plain model, projected."""
    plain = pin.buildModelFromXML(xml)
    data = plain.createData()
    names = list(plain.names)[1:]
    col = {n: k for k, n in enumerate(names)}
    mimic = {m.name: m for m in robot.mimic}
    assert plain.nq == plain.nv == len(names)   # no continuous joints in these descriptions

    def full(x, with_offset):
        out = np.zeros(plain.nv)
        for name in robot.joint_names:
            out[col[name]] = x[robot.joint_names.index(name)]
        for m in mimic.values():
            out[col[m.name]] = (m.multiplier * out[col[m.joint]]
                                + (m.offset if with_offset else 0.0))
        return out

    def torques(q, v, a):
        tau = pin.rnea(plain, data, full(q, True), full(v, False), full(a, False))
        out = np.array([tau[col[n]] for n in robot.joint_names])
        for m in mimic.values():
            out[robot.joint_names.index(m.joint)] += m.multiplier * tau[col[m.name]]
        return out
    return torques


def random_state(rng, robot):
    lo = np.where(np.isfinite(robot.lower_limits), robot.lower_limits, -3.0)
    hi = np.where(np.isfinite(robot.upper_limits), robot.upper_limits, 3.0)
    return (rng.uniform(lo, hi), rng.uniform(-1, 1, robot.n), rng.uniform(-2, 2, robot.n))


@pytest.mark.parametrize("make", [panda_gripper, two_arm_torso, gripper])
def test_mimic_torques_are_the_plain_model_projected(make, rng):
    xml = make()
    robot = RobotModel(xml)
    assert robot.mimic and all(m.name not in robot.joint_names for m in robot.mimic)
    assert robot.model.nv == robot.n == len(pin.buildModelFromXML(xml).names) - 1 - len(robot.mimic)
    dyn = Dynamics(robot, gravity=G, friction=FrictionModel.zeros(robot.n))
    reference = plain_reference(xml, robot)
    for _ in range(5):
        q, v, a = random_state(rng, robot)
        np.testing.assert_allclose(dyn.inverse_dynamics(q, v, a), reference(q, v, a),
                                   rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(dyn.gravity_torques(q), reference(q, 0 * v, 0 * a),
                                   rtol=1e-10, atol=1e-10)
        # forward dynamics (CRBA path: Pinocchio 4.1 has no ABA for mimic joints) inverts it
        tau = reference(q, v, a)
        np.testing.assert_allclose(dyn.forward_dynamics(q, v, tau), a, rtol=1e-7, atol=1e-7)


@pytest.mark.parametrize("multiplier,offset", [(2.0, 0.01), (-0.5, 0.0)])
def test_gripper_closed_form(multiplier, offset, rng):
    m1, m2 = 0.3, 0.2
    robot = RobotModel(gripper(multiplier, offset, m1, m2))
    assert robot.joint_names == ["finger_joint1"]
    # gravity along finger 1's axis (x) and finger 2's (y): each finger's joint force is
    # m_i (q̈_i − g·u_i); finger 2 moves m q̈ and its force counts m times in joint 1's
    g = np.array([-3.0, 4.0, -9.81])
    dyn = Dynamics(robot, gravity=g, friction=FrictionModel.zeros(1))
    for _ in range(3):
        q, v, a = rng.uniform(-0.05, 0.05), rng.uniform(-1, 1), rng.uniform(-2, 2)
        want = m1 * (a - g[0]) + multiplier * m2 * (multiplier * a - g[1])
        got = dyn.inverse_dynamics([q], [v], [a])
        assert got[0] == pytest.approx(want, rel=1e-9, abs=1e-12)
        tau = rng.uniform(-5, 5)
        acc = (tau + m1 * g[0] + multiplier * m2 * g[1]) / (m1 + multiplier ** 2 * m2)
        assert dyn.forward_dynamics([q], [v], [tau])[0] == pytest.approx(acc, rel=1e-9)
    # the mass matrix: m1 + multiplier² m2 (the fingers' tiny rotational inertia does not turn)
    assert dyn.mass_matrix([0.0])[0, 0] == pytest.approx(m1 + multiplier ** 2 * m2, rel=1e-12)


def test_panda_like_tree_default_frames():
    robot = RobotModel(panda_gripper())
    assert robot.joint_names == PANDA_ARM + ["panda_finger_joint1"]
    assert [a.joints for a in robot.arms] == [tuple(PANDA_ARM)]
    assert robot.arms[0].end == "panda_hand_tcp"
    assert robot.tip_frame == "panda_hand_tcp"
    assert "panda_joint7" in robot.tip_reason


def test_two_arm_torso_has_two_arms_and_no_more():
    robot = RobotModel(two_arm_torso())
    assert [a.joints for a in robot.arms] == [tuple(two_arm_joints("left")),
                                             tuple(two_arm_joints("right"))]
    assert [a.end for a in robot.arms] == ["left_tool0", "right_tool0"]
    assert robot.tip_frame == "left_tool0"   # the first arm's end in URDF order
    # torso lift and head are in the model (independent joints), not arms
    assert {"torso_lift_joint", "head_pan_joint", "head_tilt_joint"} <= set(robot.joint_names)


def test_arms_follow_the_joints_parameter():
    # the left arm locked: only the right arm moves
    robot = RobotModel(two_arm_torso(), joints=two_arm_joints("right") + ["right_left_finger_joint"])
    assert [a.end for a in robot.arms] == ["right_tool0"]
    assert [m.name for m in robot.mimic] == ["right_right_finger_joint"]
    assert robot.tip_frame == "right_tool0"


def test_joints_parameter_naming_a_mimic_joint_is_refused():
    with pytest.raises(ValueError, match="'panda_finger_joint2' is a mimic joint .*'panda_finger_joint1'"):
        RobotModel(panda_gripper(), joints=PANDA_ARM + ["panda_finger_joint2"])
    # the fingers locked: the mimic joint is locked with its joint, at its offset
    arm = RobotModel(panda_gripper(), joints=PANDA_ARM)
    assert arm.n == 7 and not arm.mimic
    assert set(arm.locked_joints) == {"panda_finger_joint1", "panda_finger_joint2"}


def test_mimic_tags_on_fixed_joints_are_noted_and_ignored():
    xml = panda_gripper().replace(
        '<joint name="panda_hand_tcp_joint" type="fixed"><parent link="panda_hand"/>',
        '<joint name="panda_hand_tcp_joint" type="fixed"><mimic joint="panda_joint7"/>'
        '<parent link="panda_hand"/>')
    review = review_urdf(parse_urdf_root(xml))
    notes = [f for f in review.findings if f.rule == "mimic_fixed"]
    assert len(notes) == 1 and notes[0].severity == NOTE and "panda_hand_tcp_joint" in notes[0].message
    robot = RobotModel(xml)
    assert robot.n == 8 and [m.name for m in robot.mimic] == ["panda_finger_joint2"]


@pytest.mark.parametrize("target,why", [("nowhere", "no joint"), ("panda_joint8", "fixed"),
                                        ("panda_finger_joint2", "mimic joint itself")])
def test_mimic_of_an_unusable_joint_is_an_error(target, why):
    xml = panda_gripper().replace('<mimic joint="panda_finger_joint1"', f'<mimic joint="{target}"')
    if target == "panda_finger_joint2":   # finger 2 follows finger 1, finger 1 follows finger 2
        xml = xml.replace('axis xyz="0 1 0"/><limit lower="0" upper="0.04" effort="100" '
                          'velocity="0.2"/>', 'axis xyz="0 1 0"/><limit lower="0" upper="0.04" '
                          'effort="100" velocity="0.2"/><mimic joint="panda_finger_joint2"/>', 1)
    with pytest.raises(ValueError, match=why):
        RobotModel(xml)


def _set_inertia(xml: str, link: str, moments) -> str:
    pattern = rf'(<link name="{link}">.*?)<inertia [^>]*/>'
    ixx, iyy, izz = moments
    return re.sub(pattern, rf'\1<inertia ixx="{ixx!r}" ixy="0" ixz="0" iyy="{iyy!r}" iyz="0" '
                  rf'izz="{izz!r}"/>', xml, count=1, flags=re.S)


def test_round_off_inertia_is_a_warning_and_zero():
    xml = _set_inertia(panda_gripper(), "panda_link3", (-2.4e-35, 0.0, 2.4e-35))
    review = review_urdf(parse_urdf_root(xml))
    found = [f for f in review.findings if f.subject == "link 'panda_link3'"]
    assert [f.rule for f in found] == ["inertia_roundoff"] and found[0].severity == WARNING
    robot = RobotModel(xml)
    assert any("panda_link3" in w for w in robot.summary.warnings)
    # the model has the inertia set to zero: the same torques as the description with zeros
    zero = RobotModel(_set_inertia(panda_gripper(), "panda_link3", (0.0, 0.0, 0.0)))
    q = np.linspace(-0.5, 0.5, robot.n)
    a, b = Dynamics(robot, gravity=G), Dynamics(zero, gravity=G)
    np.testing.assert_array_equal(a.inverse_dynamics(q, q, q), b.inverse_dynamics(q, q, q))


def test_links_rigid_to_the_root_are_not_judged_by_inertia():
    # a 1 mg antenna fixed to the root with an indefinite inertia: it enters no joint torque
    xml = panda_gripper().replace(
        "</robot>", '  <link name="antenna"><inertial><mass value="1e-6"/><inertia '
        'ixx="-3.5349e-08" ixy="0" ixz="0" iyy="3.5008e-08" iyz="0" izz="9.0870e-08"/>'
        '</inertial></link>\n  <joint name="antenna_joint" type="fixed"><parent '
        'link="panda_link0"/><child link="antenna"/></joint>\n</robot>')
    robot = RobotModel(xml)
    assert robot.n == 8


def test_clearly_negative_inertia_on_a_moving_link_stays_an_error():
    xml = _set_inertia(panda_gripper(), "panda_link5", (-0.01, 0.02, 0.02))
    with pytest.raises(ValueError, match="panda_link5.*not positive definite"):
        RobotModel(xml)


def test_finger_forward_simulation_matches_mujoco(rng):
    mujoco = pytest.importorskip("mujoco")
    xml = panda_gripper()
    robot = RobotModel(xml)
    h, duration = 1e-3, 0.5
    compiler = ('<mujoco><compiler discardvisual="true" balanceinertia="false" '
                'fusestatic="false"/></mujoco>')
    mj = mujoco.MjModel.from_xml_string(re.sub(r"(<robot[^>]*>)", r"\1" + compiler, xml, count=1))
    assert mj.neq == 1 and mj.eq_type[0] == mujoco.mjtEq.mjEQ_JOINT   # <mimic> as a constraint
    mj.opt.timestep = h / 10
    mj.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    mj.opt.gravity[:] = G
    mj.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    mj.jnt_limited[:] = 0
    mj.eq_solref[0] = [2 * mj.opt.timestep, 1.0]   # as stiff as the step allows
    dyn = Dynamics(robot, gravity=G, friction=FrictionModel.zeros(robot.n))
    start = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.7, 0.02])
    times = np.arange(0.0, duration, h)
    efforts = np.tile(dyn.gravity_torques(start), (times.size, 1))
    efforts[:, -1] += 0.02 * np.cos(2 * np.pi * 2.0 * times)    # squeeze and open the fingers
    efforts[:, :4] += 0.3 * np.cos(2 * np.pi * 1.0 * times)[:, None]   # and swing the arm
    ours = Simulator(dyn).run(SimulationRequest(start, None, duration, h, "rk4",
                                                EffortSchedule(times, efforts),
                                                include_friction=False))
    data = mujoco.MjData(mj)
    idx = np.array([mj.jnt_qposadr[mj.joint(n).id] for n in robot.joint_names])
    follower = mj.jnt_qposadr[mj.joint("panda_finger_joint2").id]
    didx = np.array([mj.jnt_dofadr[mj.joint(n).id] for n in robot.joint_names])
    data.qpos[idx] = start
    data.qpos[follower] = start[-1]
    theirs = [data.qpos[idx].copy()]
    for tau in efforts:
        data.qfrc_applied[didx] = tau
        for _ in range(10):
            mujoco.mj_step(mj, data)
        theirs.append(data.qpos[idx].copy())
        assert abs(data.qpos[follower] - data.qpos[idx[-1]]) < 1e-4   # MuJoCo keeps the mimic
    theirs = np.array(theirs)
    assert np.ptp(ours.positions[:, -1]) > 0.005   # the fingers really moved, within their
    assert ours.positions[:, -1].min() > 0.0 and ours.positions[:, -1].max() < 0.04   # range
    error = np.abs(ours.positions - theirs).max()
    print(f"max |q_armdyn - q_mujoco| over {duration} s: {error:.2e}")
    assert error < 1e-6   # measured ≈ 4e-9 (MuJoCo: RK4 at h/10, stiff equality)


def test_payload_identified_on_a_robot_with_mimic_joints(rng):
    """Payload identification's regressor (Pinocchio's frameBodyRegressor has no mimic joints
    in 4.1) recovers a payload from the efforts it causes, held at 40 random poses."""
    from armdyn_ros.core import Payload
    from armdyn_ros.core.estimation.payload_identification import identify_payload
    robot = RobotModel(panda_gripper())
    lo, hi = robot.lower_limits, robot.upper_limits
    q = rng.uniform(lo, hi, (40, robot.n))
    truth = Payload(1.2, (0.01, -0.02, 0.05), (0.0,) * 6, "panda_hand_tcp")
    loaded = Dynamics(robot, gravity=G, payload=truth, friction=FrictionModel.zeros(robot.n))
    tau = np.array([loaded.gravity_torques(x) for x in q])
    found = identify_payload(Dynamics(robot, gravity=G, friction=FrictionModel.zeros(robot.n)),
                             "panda_hand_tcp", q, None, None, tau)
    assert found.mass == pytest.approx(1.2, rel=1e-9)
    np.testing.assert_allclose(found.com, truth.com, atol=1e-9)


def test_acceleration_of_each_joint_from_its_own_stream(rng):
    """Two drivers interleaved (joints 0-3 every 10 ms, 4-6 every 30 ms, with a gap and a
    repeated stamp): each joint's q̈ is what an estimator fed its own stream alone gives."""
    from armdyn_ros.core import AccelerationEstimator
    merged = AccelerationEstimator(7, 20.0)
    alone = {0: AccelerationEstimator(4, 20.0), 1: AccelerationEstimator(3, 20.0)}
    groups = {0: np.arange(4), 1: np.arange(4, 7)}
    v = np.zeros(7)
    t = {0: 1.0, 1: 1.005}
    for k in range(300):
        g = 0 if k % 4 else 1
        t[g] += 0.01 if g == 0 else 0.03
        if k == 150:
            t[g] += 0.5          # a gap: that joint restarts
        if k == 200:
            t[g] -= 0.01 if g == 0 else 0.03   # a repeated stamp
        v[groups[g]] = rng.uniform(-1, 1, groups[g].size)
        got = merged.update(v, t[g], groups[g])
        want = alone[g].update(v[groups[g]], t[g])
        np.testing.assert_allclose(got[groups[g]], want, rtol=1e-12, atol=1e-12)
