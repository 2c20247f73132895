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
from armdyn_ros.core.simulation import contact_kernel as ck
from armdyn_ros.core.simulation.contact import SEPARATED, ContactSurface
from armdyn_ros.core.simulation.integrators import Plant
from armdyn_ros.core.simulation.simulator import (EffortSchedule, SimulationRequest, Simulator,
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


@pytest.mark.parametrize("rate", [0.0, 100.0])
def test_far_surface_is_the_plain_simulation_to_the_bit(path, rate):
    """The Panda with its joint friction driven by the benchmark's sinusoid (joints stick
    and slip), a table 1 m below its base: every sample equals the simulation without
    surfaces, and the contact records are SEPARATED with zero force, the flange's
    position and gap those of Pinocchio's forward kinematics at the sample."""
    import os
    import sys
    import pinocchio as pin
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(
        os.path.abspath(__file__)))), "benchmarks"))
    import bench_simulation as bs
    dyn = bs.load_panda(gravity=[0.0, 0.0, 0.0])
    plain_req = bs.request(dyn, "stick_slip", True, 0.3, rate)
    far_req = SimulationRequest(**{**plain_req.__dict__, "contact_surfaces": (
        ContactSurface("floor", (0.0, 0.0, -1.0), (0.0, 0.0, 1.0), 0.5),)})
    plain, far = Simulator(dyn).run(plain_req), Simulator(dyn).run(far_req)
    assert (plain.velocities == 0.0).any()  # some joint stuck at some sample
    for field in ("times", "positions", "velocities", "accelerations", "efforts", "friction"):
        np.testing.assert_array_equal(getattr(far, field), getattr(plain, field))
    np.testing.assert_array_equal(far.contact_efforts, 0.0)
    assert (far.contacts.state == SEPARATED).all()
    np.testing.assert_array_equal(far.contacts.force, 0.0)
    model, data = dyn.context(True, True)
    flange = dyn.robot.tip_id
    for j in range(0, far.times.size, max(1, far.times.size // 7)):
        pin.framesForwardKinematics(model, data, dyn.robot.configuration(far.positions[j]))
        p = data.oMf[flange].translation
        assert np.abs(far.contacts.position[j, 0] - p).max() <= 1e-12
        assert abs(far.contacts.gap[j, 0] - (p[2] + 1.0)) <= 1e-12
