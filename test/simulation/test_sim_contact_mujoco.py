"""Contact against an independent simulator: MuJoCo (PyPI ``mujoco``, test-only).

Scene: the 2 kg point on three prismatic joints (``contact_scenes``, the same
URDF compiled by MuJoCo; its two massless carriages get MuJoCo's bound mass
1e-9 kg) with a sphere of radius 1 mm at the tip, on a plane tilted by θ and
lowered by that radius, so both simulators see the same contact point.  Both
at 1 ms, gravity −9.81 z, MuJoCo with elliptic cones (condim 3), default
solref/solimp, Euler.

* Sliding (tan θ > μ): MuJoCo's mean acceleration down the slope over the
  second second (after its contact transient) agrees with ours (= the closed
  form g(sin θ − μ cos θ), to 1e-6) within 0.5 %.  Why not exactly: MuJoCo's
  contacts are soft — its constraint forces solve a regularised problem
  (impedance d = 0.9…0.95, R = (1 − d)/d · diag A, a spring-damper on the
  penetration of ~0.2–0.5 mm here), so the friction it realises while sliding
  is not exactly μ f_n and the first ~50 ms differ more (the speed at 2 s
  differs by up to 1 %); measured over the second second: +0.01 % (θ = 0.6,
  μ = 0.5) and −0.05 % (θ = 1.0, μ = 0.3); 0.5 % is ten times that.
* Sticking (tan θ < μ): MuJoCo creeps down the slope at a steady speed
  (measured 2.6 mm/s at θ = 0.3, μ = 0.5; the test asserts > 0.1 mm/s to
  show it is there); ours does not move (< 1e-12 m).

``-s`` prints the table that docs/contact.md shows.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from contact_scenes import POINT_MASS_URDF, downhill, incline_normal, point_mass
from armdyn_ros.core.simulation.contact import ContactSurface
from armdyn_ros.core.simulation.simulator import SimulationRequest, Simulator

mujoco = pytest.importorskip("mujoco")

H = 1e-3
RADIUS = 1e-3
DURATION = 2.0
COMPILER = ('<mujoco><compiler discardvisual="true" balanceinertia="false" '
            'fusestatic="false" boundmass="1e-9" boundinertia="1e-12"/></mujoco>')


def mujoco_incline(theta: float, mu: float):
    """MuJoCo model of the scene (module doc)."""
    spec = mujoco.MjSpec.from_string(re.sub(r"(<robot[^>]*>)", r"\1" + COMPILER,
                                            POINT_MASS_URDF, count=1))
    body = next(b for b in spec.bodies if b.name == "body")
    sphere = body.add_geom()
    sphere.type = mujoco.mjtGeom.mjGEOM_SPHERE
    sphere.size[0] = RADIUS
    plane = spec.worldbody.add_geom()
    plane.type = mujoco.mjtGeom.mjGEOM_PLANE
    plane.size[:] = [50.0, 50.0, 0.1]
    for geom in (sphere, plane):
        geom.friction[:] = [mu, 0.0, 0.0]
        geom.condim = 3
    plane.pos[:] = -RADIUS * incline_normal(theta)
    plane.quat = np.array([math.cos(theta / 2), -math.sin(theta / 2), 0.0, 0.0])
    model = spec.compile()
    model.opt.timestep = H
    model.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    model.opt.gravity[:] = [0.0, 0.0, -9.81]
    return model


def run_both(theta: float, mu: float):
    """(ours, MuJoCo) positions down the slope at every step, (steps + 1,) each, m."""
    model = mujoco_incline(theta, mu)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    plane = int(np.flatnonzero(model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE)[0])
    normal = data.geom_xmat[plane].reshape(3, 3)[:, 2]
    np.testing.assert_allclose(normal, incline_normal(theta), atol=1e-12)  # same plane
    slope = downhill(theta)
    theirs = [data.qpos @ slope]
    for _ in range(round(DURATION / H)):
        mujoco.mj_step(model, data)
        theirs.append(data.qpos @ slope)
    surface = ContactSurface("ramp", (0.0, 0.0, 0.0), tuple(incline_normal(theta)), mu)
    ours = Simulator(point_mass()).run(SimulationRequest(np.zeros(3), None, DURATION, H,
                                                         contact_surfaces=(surface,)))
    return ours.positions @ slope, np.array(theirs)


def test_sliding_agrees_with_mujoco_within_half_a_percent():
    rows = []
    for theta, mu in ((0.6, 0.5), (1.0, 0.3)):
        ours, theirs = run_both(theta, mu)
        closed = 9.81 * (math.sin(theta) - mu * math.cos(theta))
        # mean acceleration over the last second from positions: 2(x(2) − 2x(1) + x(0))/1²
        k = round(1.0 / H)
        mean_acc = lambda x: x[2 * k] - 2 * x[k] + x[0]  # noqa: E731 (over 1 s: a·1²)
        a_ours, a_mj = mean_acc(ours), mean_acc(theirs)
        rows.append((theta, mu, closed, a_ours, a_mj, a_mj / a_ours - 1.0))
        assert abs(a_ours / closed - 1.0) < 1e-6
        assert abs(a_mj / a_ours - 1.0) < 0.005
    print("\n| θ (rad) | μ | closed form (m/s²) | armdyn (m/s²) | MuJoCo (m/s²) | MuJoCo − armdyn |")
    print("|---|---|---|---|---|---|")
    for theta, mu, closed, a_ours, a_mj, rel in rows:
        print(f"| {theta} | {mu} | {closed:.6f} | {a_ours:.6f} | {a_mj:.6f} | {rel:+.2%} |")


def test_sticking_mujoco_creeps_ours_does_not():
    theta, mu = 0.3, 0.5
    ours, theirs = run_both(theta, mu)
    creep = (theirs[-1] - theirs[len(theirs) // 2]) / (DURATION / 2)  # m/s over the last second
    print(f"\nsticking θ = {theta}, μ = {mu} over {DURATION} s: MuJoCo moved "
          f"{theirs[-1] * 1e3:.3f} mm (creep {creep * 1e3:.2f} mm/s in the last second), "
          f"armdyn {abs(ours).max():.1e} m")
    assert np.abs(ours).max() < 1e-12
    assert creep > 1e-4
