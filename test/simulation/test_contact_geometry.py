"""``contact.frame_origins`` (the batched geometry of the free samples) against Pinocchio.

Every bundled robot and the prismatic contact scene, random configurations
within the limits: the batched product along the chain equals
forwardKinematics + updateFramePlacement per sample to 1e-12 m; a model
with a joint kind outside the batched set takes Pinocchio's path.
"""

from __future__ import annotations

import os

import numpy as np
import pinocchio as pin
import pytest

from armdyn_ros.core.simulation.contact import frame_origins

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def reference(model, data, frame_ids, configurations):
    out = np.empty((configurations.shape[0], len(frame_ids), 3))
    for row, q in enumerate(configurations):
        pin.forwardKinematics(model, data, q)
        for col, fid in enumerate(frame_ids):
            pin.updateFramePlacement(model, data, fid)
            out[row, col] = data.oMf[fid].translation
    return out


def random_configurations(model, count, seed):
    """``count`` configurations within the limits (±3 where unbounded), seeded."""
    pin.seed(seed)
    lo = np.where(np.isfinite(model.lowerPositionLimit), model.lowerPositionLimit, -3.0)
    hi = np.where(np.isfinite(model.upperPositionLimit), model.upperPositionLimit, 3.0)
    return np.array([pin.randomConfiguration(model, lo, hi) for _ in range(count)])


@pytest.mark.parametrize("urdf", ["panda.urdf", "ur5e.urdf", "two_link_planar.urdf"])
def test_bundled_robots(urdf):
    model = pin.buildModelFromUrdf(os.path.join(ROOT, "config", urdf))
    data = model.createData()
    frames = [model.nframes - 1, model.nframes // 2, 0]
    qs = random_configurations(model, 50, 1)
    assert np.abs(frame_origins(model, data, frames, qs)
                  - reference(model, data, frames, qs)).max() <= 1e-12


def test_sample_manipulator_unaligned_prismatic_and_continuous():
    model = pin.buildSampleModelManipulator()  # revolute joints about x/y/z
    model.addJoint(model.njoints - 1, pin.JointModelPrismaticUnaligned(np.array([0.6, 0.0, 0.8])),
                   pin.SE3(pin.utils.rotate("x", 0.3), np.array([0.1, 0.2, 0.3])), "slide")
    model.addJoint(model.njoints - 1, pin.JointModelRUBY(),
                   pin.SE3(pin.utils.rotate("z", 0.5), np.array([0.0, 0.1, 0.0])), "wheel")
    model.addFrame(pin.Frame("tip", model.njoints - 1, 0, pin.SE3(np.eye(3), np.array([0.2, 0.0, 0.1])),
                             pin.FrameType.OP_FRAME))
    model.lowerPositionLimit[model.joints[model.njoints - 2].idx_q] = -0.5
    model.upperPositionLimit[model.joints[model.njoints - 2].idx_q] = 0.5
    data = model.createData()
    frames = [model.getFrameId("tip")]
    qs = random_configurations(model, 40, 2)
    assert np.abs(frame_origins(model, data, frames, qs)
                  - reference(model, data, frames, qs)).max() <= 1e-12


def test_other_joint_kinds_take_pinocchio_path():
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    model.addFrame(pin.Frame("tip", j, 0, pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.5])),
                             pin.FrameType.OP_FRAME))
    data = model.createData()
    qs = np.array([pin.randomConfiguration(model) for _ in range(5)])
    fid = [model.getFrameId("tip")]
    assert np.abs(frame_origins(model, data, fid, qs) - reference(model, data, fid, qs)).max() \
        <= 1e-15
