"""The free-step budget of ``contact_kernel``: far from every surface the kernel takes
the plain stick-slip step, and a frame approaching fast from far still lands on the
surface without penetrating (the budget shrinks by each step's reach bound, so the
contact step starts no later than the step that could close the gap).

Point mass (three prismatic joints, lever bound 1) thrown at a table 0.5 m below
and pushed down hard (31 g: ~18 mm per step at impact): the fall before the
impact is the closed form of the semi-implicit step, the impact inelastic.
"""

from __future__ import annotations

import numpy as np
import pytest

from contact_scenes import MASS, point_mass
from armdyn_ros.core import contact_kernel as ck
from armdyn_ros.core.contact import SEPARATED, ContactSurface
from armdyn_ros.core.integrators import Plant
from armdyn_ros.core.simulation import (EffortSchedule, SimulationRequest, Simulator,
                                        contact_scene, make_kernel)

G0 = 9.81
H = 1e-3
PUSH = 30.0 * MASS * G0  # N, downwards, on top of gravity
Z0, V0 = 0.5, np.array([0.3, -0.2, -3.0])
TABLE = ContactSurface("table", (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.5)


@pytest.fixture(params=["native", "python"])
def path(request, monkeypatch):
    if request.param == "python":
        monkeypatch.setattr(ck, "_KERNEL", None)
    elif ck._KERNEL is None:
        pytest.skip("C kernel not built")
    return request.param


def test_far_start_takes_the_plain_step_with_a_budget_of_the_gap(path):
    dyn = point_mass()
    scene = contact_scene(dyn, (TABLE,), (), "stick_slip")
    plant = Plant(dyn, True, False, ())
    kernel = make_kernel(plant, "stick_slip", H, scene)
    assert isinstance(kernel, ck.ContactKernel)
    kernel.reset(np.array([0.0, 0.0, Z0]), V0.copy())
    assert kernel._budget == pytest.approx(Z0, abs=1e-12)  # the gap: free steps follow
    kernel.step(np.array([0.0, 0.0, -PUSH]))
    # one free step: the budget lost exactly h·Σ|v⁺ᵢ| (lever bound 1 per prismatic joint)
    assert 0.0 < kernel._budget == pytest.approx(Z0 - H * np.abs(kernel.v).sum(), abs=1e-12)


def test_fast_approach_from_far_lands_without_penetration(path):
    dyn = point_mass()
    times = np.array([0.0])
    result = Simulator(dyn).run(SimulationRequest(
        [0.0, 0.0, Z0], V0, 0.15, H, efforts=EffortSchedule(times, [[0.0, 0.0, -PUSH]]),
        contact_surfaces=(TABLE,)))
    z, vz = result.positions[:, 2], result.velocities[:, 2]
    gap = result.contacts.gap[:, 0]
    np.testing.assert_array_equal(gap, z)
    assert gap.min() >= -1e-6
    landed = int(np.argmax(z <= 1e-12))
    assert landed > 40  # many free steps before the impact
    # before the impact the semi-implicit step's closed form: v_k = v0 − k·h·a,
    # x_k = x_(k−1) + h·v_k
    a = PUSH / MASS + G0
    k = np.arange(landed)
    v_free = V0[2] - k * H * a
    np.testing.assert_allclose(vz[:landed], v_free, rtol=0, atol=1e-9)
    np.testing.assert_allclose(z[:landed], Z0 + H * np.concatenate(([0.0], np.cumsum(v_free[1:]))),
                               rtol=0, atol=1e-9)
    assert -vz[landed - 1] * H > 0.015  # closing at > 15 mm per step
    assert (result.contacts.state[:landed - 1, 0] == SEPARATED).all()
    after = slice(landed, None)
    assert (result.contacts.state[after, 0] != SEPARATED).all()
    # the landing step ends on the plane (v⁺ = −gap/h), the next one at rest: no bounce
    assert np.abs(vz[landed + 1:]).max() < 1e-12
    assert np.abs(z[after]).max() < 1e-9
