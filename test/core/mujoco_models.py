"""The bundled UR5e as a MuJoCo model, the independent simulator of the MuJoCo checks
(test/core/test_core_estimation_mujoco.py, test/simulation/test_sim_mujoco.py).

MuJoCo is a test-only dependency: callers pass the module they got from
``pytest.importorskip("mujoco")``.
"""

from __future__ import annotations

import os
import re

CONFIG = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(
    __file__)))), "config")
#: the URDF as written: no visual meshes, inertias and static bodies as given
COMPILER = ('<mujoco><compiler discardvisual="true" balanceinertia="false" '
            'fusestatic="false"/></mujoco>')


def ur5e_model(mujoco, time_step: float):
    """config/ur5e.urdf in MuJoCo: RK4 at ``time_step`` s, gravity 9.81 m/s² along −z,
    constraints (joint limits, contacts) disabled."""
    with open(os.path.join(CONFIG, "ur5e.urdf"), encoding="utf-8") as handle:
        urdf = handle.read()
    model = mujoco.MjModel.from_xml_string(re.sub(r"(<robot[^>]*>)", r"\1" + COMPILER, urdf,
                                                  count=1))
    model.opt.timestep = time_step
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    model.opt.gravity[:] = [0.0, 0.0, -9.81]
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    return model
