"""Payload identification (``identify_payload``) on the Panda of config/panda.yaml.

The data come from a ``Dynamics`` WITH a payload (Pinocchio's RNEA on the
model with the payload merged into its link: ``RobotModel.payload_model``),
the identification from one WITHOUT it (frame body regressor and Jacobian):
two different computations.  The payload of the issue: 2.0 kg at
(0.02, 0, 0.05) m in the tool frame (panda_link8).
"""

from __future__ import annotations

import numpy as np
import pytest

from armdyn_ros.core import Payload
from armdyn_ros.core.estimation.observer import MeasuredEffort, identify_payload

FRAME = "panda_link8"
MASS, COM = 2.0, np.array([0.02, 0.0, 0.05])
INERTIA = np.array([0.012, 0.001, -0.002, 0.018, 0.0015, 0.009])   # about the com, kg·m²


def payload(inertia=(0.0,) * 6) -> Payload:
    return Payload(MASS, tuple(COM), tuple(inertia), FRAME)


def static_poses(panda, rng, count):
    return np.array([panda.random_state(rng)[0] for _ in range(count)])


def test_twelve_static_poses_exact(panda, rng):
    loaded, bare = panda.dynamics(friction=True, payload=payload()), panda.dynamics(friction=True)
    q = static_poses(panda, rng, 12)
    est = identify_payload(bare, FRAME, q, None, None, loaded.inverse_dynamics_batch(q))
    assert est.mass == pytest.approx(MASS, rel=1e-9)
    np.testing.assert_allclose(est.com, COM, atol=1e-9)
    assert not est.inertia.any() and not est.inertia_estimated
    assert est.residual_rms < 1e-9 and est.samples_used == 12 and est.frame == FRAME
    assert 1.0 <= est.condition_number < 100.0
    # applied as the payload, the gravity torques match the loaded arm's
    bare.configure(payload=est.as_payload())
    for qi in static_poses(panda, rng, 5):
        np.testing.assert_allclose(bare.gravity_torques(qi), loaded.gravity_torques(qi), atol=1e-8)


def test_twelve_noisy_static_poses_meet_the_accuracy(panda):
    """σ = 0.05 N·m on every effort (fixed seed): mass within 1 %, com within 2 mm."""
    rng = np.random.default_rng(7)
    loaded, bare = panda.dynamics(payload=payload()), panda.dynamics()
    q = static_poses(panda, rng, 12)
    tau = loaded.inverse_dynamics_batch(q) + rng.normal(0.0, 0.05, (12, 7))
    est = identify_payload(bare, FRAME, q, None, None, tau)
    assert abs(est.mass - MASS) <= 0.01 * MASS
    assert np.linalg.norm(est.com - COM) <= 2e-3
    assert est.residual_rms == pytest.approx(0.05, rel=0.35)   # the residual shows the noise


def test_moving_samples_recover_the_inertia(panda, rng):
    loaded = panda.dynamics(friction=True, payload=payload(INERTIA))
    bare = panda.dynamics(friction=True)
    states = [panda.random_state(rng, speed=2.0) for _ in range(40)]
    q, qd, qdd = (np.array(x) for x in zip(*states))
    tau = loaded.inverse_dynamics_batch(q, qd, qdd)
    est = identify_payload(bare, FRAME, q, qd, qdd, tau, estimate_inertia=True)
    assert est.mass == pytest.approx(MASS, rel=1e-9)
    np.testing.assert_allclose(est.com, COM, atol=1e-9)
    np.testing.assert_allclose(est.inertia, INERTIA, atol=1e-8)     # about the com (parallel axis)
    assert est.inertia_estimated and est.residual_rms < 1e-8
    bare.configure(payload=est.as_payload())
    np.testing.assert_allclose(bare.inverse_dynamics_batch(q, qd, qdd), tau, atol=1e-7)


def test_effort_scale_gives_the_same_payload(panda, rng):
    loaded, bare = panda.dynamics(payload=payload()), panda.dynamics()
    q = static_poses(panda, rng, 12)
    tau = loaded.inverse_dynamics_batch(q)
    conversion = MeasuredEffort(np.linspace(2.0, 9.0, 7), np.linspace(-0.1, 0.1, 7))
    current = conversion.efforts(tau)
    direct = identify_payload(bare, FRAME, q, None, None, tau)
    scaled = identify_payload(bare, FRAME, q, None, None, conversion.torques(current))
    assert scaled.mass == pytest.approx(direct.mass, rel=1e-10)
    np.testing.assert_allclose(scaled.com, direct.com, atol=1e-10)


def test_one_pose_repeated_is_refused(panda, rng):
    loaded, bare = panda.dynamics(payload=payload()), panda.dynamics()
    q = np.tile(static_poses(panda, rng, 1), (12, 1))
    with pytest.raises(ValueError, match="all samples at one pose"):
        identify_payload(bare, FRAME, q, None, None, loaded.inverse_dynamics_batch(q))


def test_too_few_poses_are_refused(panda, rng):
    loaded, bare = panda.dynamics(payload=payload()), panda.dynamics()
    q = static_poses(panda, rng, 1)
    with pytest.raises(ValueError, match="at least 2 poses, got 1"):
        identify_payload(bare, FRAME, q, None, None, loaded.inverse_dynamics_batch(q))


def test_poses_that_do_not_tilt_the_payload_are_refused(panda, rng):
    """Poses differing only in joint 1 (vertical axis): gravity keeps its direction in the
    payload frame, the centre of mass along it is not observable."""
    loaded, bare = panda.dynamics(payload=payload()), panda.dynamics()
    q = np.tile(static_poses(panda, rng, 1), (8, 1))
    q[:, 0] = np.linspace(-2.0, 2.0, 8)
    with pytest.raises(ValueError, match="centre of mass along .* is not observable: gravity "
                                         "keeps the direction"):
        identify_payload(bare, FRAME, q, None, None, loaded.inverse_dynamics_batch(q))


def test_inertia_from_static_samples_is_refused(panda, rng):
    loaded, bare = panda.dynamics(payload=payload()), panda.dynamics()
    q = static_poses(panda, rng, 12)
    with pytest.raises(ValueError, match=r"estimate_inertia needs moving samples \(velocities/"
                                         "accelerations\\)"):
        identify_payload(bare, FRAME, q, np.zeros_like(q), None, loaded.inverse_dynamics_batch(q),
                         estimate_inertia=True)


def test_motion_of_one_joint_does_not_give_the_inertia(panda, rng):
    """Only joint 7 moving: the payload turns about one axis; most inertia terms are not seen."""
    loaded = panda.dynamics(payload=payload(INERTIA))
    bare = panda.dynamics()
    base = static_poses(panda, rng, 1)[0]
    q = np.tile(base, (30, 1))
    q[:, 6] = np.linspace(-2.0, 2.0, 30)
    qd, qdd = np.zeros_like(q), np.zeros_like(q)
    qd[:, 6], qdd[:, 6] = rng.uniform(-2, 2, 30), rng.uniform(-5, 5, 30)
    with pytest.raises(ValueError, match="inertia combination .* is not observable"):
        identify_payload(bare, FRAME, q, qd, qdd, loaded.inverse_dynamics_batch(q, qd, qdd),
                         estimate_inertia=True)


def test_bad_samples_are_refused(panda, rng):
    bare = panda.dynamics()
    q = static_poses(panda, rng, 4)
    tau = np.zeros((4, 7))
    with pytest.raises(ValueError, match=r"samples.effort: expected shape \(points, 7\)"):
        identify_payload(bare, FRAME, q, None, None, tau[:, :6])
    bad = tau.copy()
    bad[2, 3] = np.nan
    with pytest.raises(ValueError, match="samples.effort: NaN or Inf at point 2"):
        identify_payload(bare, FRAME, q, None, None, bad)
    with pytest.raises(ValueError, match="samples.effort: expected 4 points"):
        identify_payload(bare, FRAME, q, None, None, tau[:3])
    with pytest.raises(ValueError, match="samples.effort: required"):
        identify_payload(bare, FRAME, q)
    with pytest.raises(ValueError, match="payload.frame: unknown frame 'gripper'"):
        identify_payload(bare, "gripper", q, None, None, tau)


def test_default_frame_is_the_tip_and_planar_com_z_is_unobservable(planar):
    """The two-link arm rotates about z only: the joints never feel the com along z."""
    loaded = planar.dynamics(payload=Payload(0.5, (0.05, 0.02, 0.03)))
    bare = planar.dynamics()
    q = np.array([[0.1, 0.2], [0.8, -0.4], [1.5, 0.9], [-0.6, 2.0]])
    with pytest.raises(ValueError, match=r"centre of mass along \(0, 0, 1\) in 'tool'"):
        identify_payload(bare, None, q, None, None, loaded.inverse_dynamics_batch(q))


def test_permuted_joint_order_gives_the_same_payload(ur5e, rng):
    """Joints listed in reverse (model order ≠ Pinocchio's), moving samples with inertia."""
    from armdyn_ros.core import RobotModel

    robot = RobotModel(ur5e.urdf, tip_frame="tool0", joints=list(reversed(ur5e.robot.joint_names)))
    assert not robot.identity_order
    truth = Payload(1.2, (0.01, -0.02, 0.06), (0.004, 0.0, 0.0005, 0.005, 0.0, 0.003), "tool0")
    loaded = ur5e.dynamics(friction=True, payload=truth, robot=robot)
    bare = ur5e.dynamics(friction=True, robot=robot)
    q, qd, qdd = (np.array(x) for x in zip(*[ur5e.random_state(rng, speed=2.0) for _ in range(30)]))
    est = identify_payload(bare, "tool0", q, qd, qdd, loaded.inverse_dynamics_batch(q, qd, qdd),
                           estimate_inertia=True)
    assert est.mass == pytest.approx(1.2, rel=1e-9)
    np.testing.assert_allclose(est.com, truth.com, atol=1e-9)
    np.testing.assert_allclose(est.inertia, truth.inertia, atol=1e-8)
