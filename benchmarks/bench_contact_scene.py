"""The contact scenes of ``bench_simulation``: the Panda's flange on a table, ours and MuJoCo's.

The Panda (config/panda.urdf, YAML joint friction, gravity −9.81 z) in its
ready pose; a table plane through the flange origin (panda_link8), normal +z,
μ = 0.5.  Input held constant: τ = G(q₀) − J(q₀)ᵀf with f = (f_t, 0, 10 N),
so the table must supply f: f_t = 3 N sticks (3 < μ·10), f_t = 10 N slides (the
joint friction holds part of the push: at 6 N it still sticks most of the time).
MuJoCo compiles the same URDF with a 1 mm sphere at panda_link8, the plane
1 mm lower, elliptic cones, condim 3, the YAML Coulomb friction as
``frictionloss``, Euler at 1 ms, the same τ as ``qfrc_applied``.
"""

from __future__ import annotations

import os
import re

import numpy as np

from armdyn_ros.core import Dynamics
from armdyn_ros.core.simulation.contact import ContactSurface

RADIUS = 1e-3
MU = 0.5
NORMAL = 10.0


def table_scene(dyn: Dynamics, q0: np.ndarray, tangential: float):
    """(surface, τ) of the scene (module doc)."""
    tip, _ = dyn.frame_pose(q0)
    f = np.array([tangential, 0.0, NORMAL])
    tau = dyn.gravity_torques(q0) - dyn.jacobian(q0)[:3].T @ f
    return ContactSurface("table", tuple(tip), (0.0, 0.0, 1.0), MU), tau


def mujoco_table(mujoco, urdf_path: str, dyn: Dynamics, q0: np.ndarray):
    """(model, data, dof index in model joint order, flange body id) of the MuJoCo scene."""
    with open(urdf_path, encoding="utf-8") as handle:
        urdf = handle.read()
    compiler = ('<mujoco><compiler discardvisual="true" balanceinertia="false" '
                'fusestatic="false" boundmass="1e-9" boundinertia="1e-12"/></mujoco>')
    spec = mujoco.MjSpec.from_string(re.sub(r"(<robot[^>]*>)", r"\1" + compiler, urdf, count=1))
    for geom in spec.geoms:
        geom.contype = geom.conaffinity = 0
    flange = next(b for b in spec.bodies if b.name == "panda_link8")
    sphere = flange.add_geom()
    sphere.type = mujoco.mjtGeom.mjGEOM_SPHERE
    sphere.size[0] = RADIUS
    tip, _ = dyn.frame_pose(q0)
    plane = spec.worldbody.add_geom()
    plane.type = mujoco.mjtGeom.mjGEOM_PLANE
    plane.size[:] = [5.0, 5.0, 0.1]
    plane.pos[:] = [0.0, 0.0, tip[2] - RADIUS]
    for geom in (sphere, plane):
        geom.contype = geom.conaffinity = 1
        geom.friction[:] = [MU, 0.0, 0.0]
        geom.condim = 3
    model = spec.compile()
    model.opt.timestep = 1e-3
    model.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    model.opt.gravity[:] = dyn.gravity
    idx = np.array([model.jnt_dofadr[model.joint(n).id] for n in dyn.robot.joint_names])
    model.dof_frictionloss[idx] = dyn.friction.coulomb
    data = mujoco.MjData(model)
    return model, data, idx, model.body("panda_link8").id


def urdf_path(root: str) -> str:
    return os.path.join(root, "config", "panda.urdf")
