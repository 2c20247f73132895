"""The C contact-step kernel (armdyn_ros/core/simulation/_native_contact.c) against its Python fallback.

``contact_solver.solve_step`` with the kernel and with ``kernel=None`` (the
numpy/Python implementation) on random well-posed problems (joint friction
boxes, stops, sticking/sliding/separating contacts, random guesses), on
redundant ones (more held rows than joints: the velocities are unique, the
reactions not), and the two benchmark scenes (the Panda's flange stuck and
sliding on a table) run in-process and in a subprocess with ``ARMDYN_NATIVE=0``.
Independent checks: every solution satisfies its block laws (velocities and
reactions), the stuck scene's flange does not move.
"""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from armdyn_ros.core.simulation import contact_solver as cs
from armdyn_ros.core import native

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
KERNEL = importlib.import_module("armdyn_ros.core.simulation._native_contact")
SETTINGS = cs.SolverSettings()


def test_kernel_is_built_and_used():
    assert "armdyn_ros.core.simulation._native_contact" in native.kernel_modules()
    if native.enabled():
        assert cs.KERNEL is KERNEL


def random_problem(rng, n, frict, stops, cones, slide_speed=0.0):
    """(A, H, u, b, layout): SPD A, unit rows for friction/stops, random contact rows."""
    G = rng.normal(size=(n, n))
    A = G @ G.T / n + 0.2 * np.eye(n)
    rows, blocks, b = [], [], []
    joints = rng.permutation(n)
    for i in joints[:frict]:
        mu = float(rng.uniform(0.05, 1.0))
        blocks.append(cs.Block(cs.BOX, len(rows), lo=-mu, hi=mu))
        rows.append(np.eye(n)[i])
        b.append(0.0)
    for i in joints[frict:frict + stops]:
        side = float(rng.choice((-1.0, 1.0)))
        blocks.append(cs.Block(cs.UNI, len(rows)))
        rows.append(-side * np.eye(n)[i])
        b.append(float(rng.uniform(0.0, 0.3)) * float(rng.integers(0, 2)))
    for _ in range(cones):
        blocks.append(cs.Block(cs.CONE, len(rows), mu=float(rng.uniform(0.0, 1.2))))
        rows.extend(rng.normal(size=(3, n)))
        b.extend([0.0, 0.0, float(rng.uniform(-0.05, 0.05))])
    H = np.array(rows).reshape(-1, n)
    u = rng.normal(size=n)
    if slide_speed and cones:
        # tangential velocity at the first contact, pressed into the plane
        r = blocks[frict + stops].row
        u = u + np.linalg.lstsq(H[r:r + 3], np.array([slide_speed, 0.3 * slide_speed, -1.0]),
                                rcond=None)[0]
    return A, H, u, np.array(b), cs.Layout.of(blocks)


def both(A, H, u, b, layout, modes, dirs):
    """Kernel and fallback results (the solve always answers: the fallback at worst)."""
    out = []
    for kernel in (KERNEL, None):
        m, d, hint = np.array(modes, dtype=np.int64), np.array(dirs, dtype=float), [0]
        z, y, vp, r, tc = cs.solve_step(A, H, u, b, layout, m, d, SETTINGS, hint,
                                        kernel=kernel)
        assert np.abs(r + tc - H.T @ z).max() <= 1e-12 * (1.0 + np.abs(H.T @ z).max())
        out.append((z, y, vp, m, d, hint[0], r, tc))
    return out


def check_laws(z, y, layout, tol=1e-7):
    """The block laws of contact_solver's module doc, to ``tol``."""
    for blk in layout.blocks:
        r = blk.row
        if blk.kind == cs.BOX:
            assert blk.lo - tol <= z[r] <= blk.hi + tol
            if y[r] > tol:
                assert abs(z[r] - blk.lo) <= tol
            if y[r] < -tol:
                assert abs(z[r] - blk.hi) <= tol
        elif blk.kind == cs.UNI:
            assert z[r] >= -tol and y[r] >= -tol and abs(z[r] * y[r]) <= tol
        else:
            zt, zn, yt, yn = z[r:r + 2], z[r + 2], y[r:r + 2], y[r + 2]
            assert zn >= -tol and yn >= -tol and abs(zn * yn) <= tol
            assert np.linalg.norm(zt) <= blk.mu * zn + tol
            if np.linalg.norm(yt) > tol:
                assert np.allclose(zt, -blk.mu * zn * yt / np.linalg.norm(yt), atol=tol)


@pytest.mark.parametrize("seed", range(60))
def test_random_well_posed_problems_agree(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 9))
    cones = int(rng.integers(0, max(1, (n - 1) // 3) + 1))
    frict = int(rng.integers(0, n - 3 * cones + 1))
    stops = int(rng.integers(0, n - 3 * cones - frict + 1))
    if frict + stops + cones == 0:
        frict = 1
    A, H, u, b, layout = random_problem(rng, n, frict, stops, cones,
                                        slide_speed=float(rng.choice((0.0, 0.5, 3.0))))
    nb = len(layout.blocks)
    guesses = [np.zeros(nb, dtype=np.int64)]
    guesses.append(np.array([rng.integers(-1, 2) if blk.kind == cs.BOX else
                             rng.integers(0, 2) if blk.kind == cs.UNI else rng.integers(0, 3)
                             for blk in layout.blocks], dtype=np.int64))
    for modes in guesses:
        dirs = np.tile([1.0, 0.0], (nb, 1))
        results = both(A, H, u, b, layout, modes, dirs)
        (zc, yc, vc, mc, dc, hc, rc, tcc), (zp, yp, vpp, mp, dp, hp, rp, tcp) = results
        assert np.abs(rc - rp).max() <= 1e-9 * (1.0 + np.abs(rp).max())
        assert np.abs(tcc - tcp).max() <= 1e-9 * (1.0 + np.abs(tcp).max())
        scale = 1.0 + np.abs(zp).max()
        assert np.abs(zc - zp).max() <= 1e-9 * scale
        assert np.abs(yc - yp).max() <= 1e-9 * (1.0 + np.abs(yp).max())
        assert np.abs(vc - vpp).max() <= 1e-9 * (1.0 + np.abs(vpp).max())
        assert mc.tolist() == mp.tolist()
        sliding = mp == cs.SLIDE  # the directions that mean something
        assert np.abs(dc[sliding] - dp[sliding]).max(initial=0.0) <= 1e-9
        assert hc == hp
        check_laws(zc, yc, layout)
        # the returned y is the problem's: D z + c (up to the compliance 1e-9 max diag D)
        D, c = H @ A @ H.T, H @ u + b
        compliance = 1e-9 * D.diagonal().max() * np.abs(zc).max()
        assert np.abs(D @ zc + c - yc).max() <= 1e-9 * (1.0 + np.abs(yc).max()) + compliance
        assert np.abs(u + A @ H.T @ zc - vc).max() <= 1e-12 * (1.0 + np.abs(vc).max())


@pytest.mark.parametrize("seed", range(10))
def test_redundant_rows_give_the_same_velocities(seed):
    """Every joint stuck plus a contact: the reactions are not unique (the two paths
    may pick different valid splits and modes), the velocities v⁺ are."""
    rng = np.random.default_rng(100 + seed)
    n = int(rng.integers(3, 8))
    A, H, u, b, layout = random_problem(rng, n, n, 0, 1)
    for blk in layout.blocks[:n]:  # friction strong enough to hold everything
        blk.lo, blk.hi = -50.0, 50.0
    layout = cs.Layout.of(layout.blocks)
    b[-1] = 0.0
    modes = [0] * n + [cs.STICK]
    results = both(A, H, u, b, layout, modes, np.tile([1.0, 0.0], (n + 1, 1)))
    scale = 1.0 + np.abs(u).max()
    for z, y, vp, *_ in results:
        assert np.abs(vp).max() <= 1e-7 * scale  # held: every joint at rest
        check_laws(z, y, layout, tol=1e-6 * scale)
    assert np.abs(results[0][2] - results[1][2]).max() <= 1e-7 * scale


def test_bad_arguments_are_refused():
    A, H, u, b, layout = random_problem(np.random.default_rng(0), 4, 1, 0, 1)
    modes, dirs = np.zeros(2, dtype=np.int64), np.zeros((2, 2))
    with pytest.raises(ValueError, match="modes"):
        cs.solve_step(A, H, u, b, layout, modes.astype(float), dirs, SETTINGS, kernel=KERNEL)
    with pytest.raises(ValueError, match="h"):
        cs.solve_step(A, H[:2], u, b, layout, modes, dirs, SETTINGS, kernel=KERNEL)


SCENE = r"""
import json, sys
import numpy as np
sys.path.insert(0, {bench!r})
import bench_simulation as bs, bench_contact_scene as scene
from armdyn_ros.core.simulation.simulator import EffortSchedule, SimulationRequest, Simulator
from armdyn_ros.core.simulation import contact_solver as cs
dyn = bs.load_panda()
out = {{"native": cs.KERNEL is not None}}
for name, ft in (("stuck", 3.0), ("sliding", 10.0)):
    surface, tau = scene.table_scene(dyn, bs.READY, ft)
    res = Simulator(dyn).run(SimulationRequest(
        bs.READY, None, 0.1, 1e-3, "stick_slip", EffortSchedule(np.zeros(1), tau[None]),
        contact_surfaces=(surface,)))
    out[name] = {{"q": res.positions.tolist(), "v": res.velocities.tolist(),
                 "state": res.contacts.state.tolist(), "force": res.contacts.force.tolist()}}
print(json.dumps(out))
"""


def run_scenes(native_on: bool) -> dict:
    env = dict(os.environ, ARMDYN_NATIVE="1" if native_on else "0")
    code = SCENE.format(bench=os.path.join(ROOT, "benchmarks"))
    done = subprocess.run([sys.executable, "-c", code], env=env, cwd=ROOT, capture_output=True,
                          text=True, check=True)
    return json.loads(done.stdout)


def test_bench_scenes_agree_with_the_fallback():
    ours, fallback = run_scenes(True), run_scenes(False)
    assert ours["native"] and not fallback["native"]
    for name in ("stuck", "sliding"):
        a, f = ours[name], fallback[name]
        assert a["state"] == f["state"]
        assert np.abs(np.array(a["q"]) - np.array(f["q"])).max() <= 1e-10
        assert np.abs(np.array(a["v"]) - np.array(f["v"])).max() <= 1e-8
        assert np.abs(np.array(a["force"]) - np.array(f["force"])).max() <= 1e-6
    for run in (ours, fallback):  # exact sticking in both: the arm does not move
        q = np.array(run["stuck"]["q"])
        assert np.abs(q - q[0]).max() <= 1e-15
        assert np.abs(np.array(run["stuck"]["v"])).max() <= 1e-15


def test_a_step_left_to_python_is_the_python_step():
    """The kernel may return a step to the Python path (status -1): that run equals the
    Python path's run exactly."""
    import sys
    sys.path.insert(0, os.path.join(ROOT, "benchmarks"))
    import bench_contact_scene as scene
    import bench_simulation as bs
    from armdyn_ros.core.simulation import contact_kernel as ck
    from armdyn_ros.core.simulation.simulator import EffortSchedule, SimulationRequest, Simulator

    class LeavesEveryStep:
        class Step:  # the compiled step's state (its warm start), every step left to Python
            def __init__(self, *args):
                real = KERNEL.Step(*args)
                self.warm, self.warm_d = real.warm, real.warm_d

            def __call__(self, *args):
                return -1, 0.0

    dyn = bs.load_panda()
    surface, tau = scene.table_scene(dyn, bs.READY, 10.0)
    req = SimulationRequest(bs.READY, None, 0.05, 1e-3, "stick_slip",
                            EffortSchedule(np.zeros(1), tau[None]), contact_surfaces=(surface,))
    results = []
    saved = ck._KERNEL
    try:
        for kernel in (LeavesEveryStep, None):
            ck._KERNEL = kernel
            results.append(Simulator(dyn).run(req))
    finally:
        ck._KERNEL = saved
    a, b = results
    assert np.array_equal(a.positions, b.positions)
    assert np.array_equal(a.contacts.force, b.contacts.force)
    assert (a.contacts.state[:-1] == 2).all()  # sliding


def test_compiled_free_step_is_the_python_step():
    """``FreeStep`` (the compiled free step and its budget) against ContactKernel's Python
    ``step`` with the same C contact step: the Panda (joint friction) under gravity with
    its flange 3 cm above a table, pushed down onto it, dragged, then lifted off and
    driven away: free steps whose budget runs out several times, the landing, sticking,
    sliding, the lift-off and free steps again.  Output every step and at 100 Hz (steps
    without a record); the runs are equal to the last bit, budget included."""
    import sys
    sys.path.insert(0, os.path.join(ROOT, "benchmarks"))
    import bench_simulation as bs
    from armdyn_ros.core.simulation import contact_kernel as ck
    from armdyn_ros.core.simulation.contact import SEPARATED, SLIDING, STICKING, ContactSurface
    from armdyn_ros.core.simulation.simulator import EffortSchedule, SimulationRequest, Simulator

    class WithoutFreeStep:  # the C contact step, the Python free step
        Step = KERNEL.Step

    dyn = bs.load_panda()
    tip, _ = dyn.frame_pose(bs.READY)
    table = ContactSurface("table", (0.0, 0.0, tip[2] - 0.03), (0.0, 0.0, 1.0), 0.5)
    jac = dyn.jacobian(bs.READY)[:3]
    g = dyn.gravity_torques(bs.READY)
    phases = [(0.0, [0.0, 0.0, -15.0]), (0.15, [3.0, 0.0, -15.0]), (0.25, [12.0, 0.0, -15.0]),
              (0.35, [0.0, 0.0, 40.0]), (0.45, [0.0, 5.0, 5.0])]
    times = np.array([t for t, _ in phases])
    efforts = np.array([g + jac.T @ np.array(f) for _, f in phases])
    runs = {}
    saved = ck._KERNEL
    try:
        for label, kernel in (("compiled", KERNEL), ("python", WithoutFreeStep)):
            ck._KERNEL = kernel
            for rate in (0.0, 100.0):
                req = SimulationRequest(bs.READY, None, 0.6, 1e-3, "stick_slip",
                                        EffortSchedule(times, efforts), output_rate=rate,
                                        contact_surfaces=(table,))
                runs[label, rate] = Simulator(dyn).run(req)
    finally:
        ck._KERNEL = saved
    for rate in (0.0, 100.0):
        a, b = runs["compiled", rate], runs["python", rate]
        for field in ("positions", "velocities", "accelerations", "efforts", "contact_efforts"):
            assert np.array_equal(getattr(a, field), getattr(b, field)), field
        for field in ("state", "position", "force", "gap"):
            assert np.array_equal(getattr(a.contacts, field), getattr(b.contacts, field)), field
    state = runs["compiled", 0.0].contacts.state[:, 0]
    assert state[0] == SEPARATED and {STICKING, SLIDING} <= set(state.tolist())
    assert (state[-100:] == SEPARATED).all()  # lifted off and away
    assert runs["compiled", 0.0].contacts.gap.min() >= -1e-6


def test_free_step_refuses_a_bad_row_before_stepping_and_leaves_no_cycle(monkeypatch):
    """A record row too short, of another type or read-only is refused naming ``out`` and
    the state is unchanged; a kernel is freed by reference counting alone (FreeStep
    holds its kernel weakly)."""
    import gc
    import sys
    import weakref
    sys.path.insert(0, os.path.join(ROOT, "benchmarks"))
    import bench_simulation as bs
    from armdyn_ros.core.simulation import contact_kernel as ck
    from armdyn_ros.core.simulation.contact import ContactSurface
    from armdyn_ros.core.simulation.contact_kernel import ContactKernel
    from armdyn_ros.core.simulation.integrators import Plant
    from armdyn_ros.core.simulation.simulator import contact_scene

    monkeypatch.setattr(ck, "_KERNEL", KERNEL)  # also under ARMDYN_NATIVE=0
    dyn = bs.load_panda()
    scene = contact_scene(dyn, (ContactSurface("floor", (0.0, 0.0, -1.0)),), (), "stick_slip",
                          bs.READY)
    kernel = ContactKernel(Plant(dyn, True, False, ()), 1e-3, scene)
    assert isinstance(kernel.step, KERNEL.FreeStep)
    kernel.reset(bs.READY.copy(), np.zeros(7))
    tau = np.full(7, 5.0)
    kernel.step(tau)
    x, v, left = kernel.x.copy(), kernel.v.copy(), kernel._free.left
    assert 0.0 < left < np.inf
    read_only = kernel.new_records(1)[0]
    read_only.flags.writeable = False
    for bad in (np.zeros(5 * 7 - 1), np.zeros(6 * 7 + 8, dtype=np.float32), read_only):
        with pytest.raises((ValueError, BufferError), match="out|read-only|writable"):
            kernel.step(tau, bad)
        assert np.array_equal(kernel.x, x) and np.array_equal(kernel.v, v)
        assert kernel._free.left == left
    with pytest.raises(TypeError, match=r"step\(tau, out=None\)"):
        kernel.step(tau, None, None)
    row = kernel.new_records(1)[0]
    kernel.step(tau, out=row)
    assert np.array_equal(row[:7], x) and np.array_equal(row[14:21], kernel.v)
    ref = weakref.ref(kernel)
    enabled = gc.isenabled()
    gc.disable()
    try:
        del kernel
        assert ref() is None
    finally:
        if enabled:
            gc.enable()


def joint_only_step(lower, upper, h):
    """``Step`` with no frames, pairs or surfaces: the joint-only problem (friction, stops)."""
    scene = np.concatenate((lower, upper, np.eye(3).reshape(-1), np.zeros(3)))
    step = KERNEL.Step(scene, lower.size, 0, 0, 0, True)
    step.h = h
    return step


def test_joint_only_step_in_closed_form():
    """Decoupled joints (hW = h M⁻¹, M diagonal): a joint whose free end velocity satisfies
    |uᵢ| <= (hW)ᵢᵢ μᵢ sticks (v⁺ = 0 exactly, q⁺ = x exactly), one above slides with
    v⁺ = u − sign(u)(hW)ᵢᵢ μᵢ (the reaction at −μ); a frictionless joint whose end angle
    would pass its lower limit lands on it exactly (v⁺ = (lower − x)/h, reaction ≥ 0); a
    free one keeps u.  The warm start keeps the solved modes, -9 elsewhere."""
    h, n = 1e-3, 4
    lower, upper = np.full(n, -1.0), np.full(n, 1.0)
    step = joint_only_step(lower, upper, h)
    assert (step.n, step.frames, step.pairs, step.surfaces) == (n, 0, 0, 0)
    assert step.warm.tolist() == [-9] * 3 * n + [0] and step.warm_d.shape == (0, 2)
    A = h * np.diag(1.0 / np.array([2.0, 1.0, 4.0, 3.0]))
    mu = np.array([5.0, 5.0, 0.0, 0.0])
    u = np.array([0.002, 0.02, -3.0, 0.5])
    x = np.array([0.1, 0.2, -0.999, 0.0])
    v = np.zeros(n)
    vp, xp, res, record = np.empty(n), np.empty(n), np.empty(2 * n + 2), np.empty(6 * n)
    empty = np.zeros(0)
    status, budget = step(A, u, x, v, mu, empty, empty, empty, (vp, xp, res, record), False)
    assert status in (0, 1) and budget == np.inf
    assert vp[0] == 0.0 and xp[0] == x[0]
    assert abs(vp[1] - (u[1] - A[1, 1] * mu[1])) <= 1e-15
    assert abs(vp[2] - (lower[2] - x[2]) / h) <= 1e-12 and xp[2] == lower[2]
    assert vp[3] == u[3] and xp[3] == x[3] + h * u[3]
    r = res[:n]
    assert abs(r[1] + mu[1]) <= 1e-9 and abs(r[0] + u[0] / A[0, 0]) <= 1e-9
    assert r[2] > 0.0 and abs(r[2] - (vp[2] - u[2]) / A[2, 2]) <= 1e-6 and r[3] == 0.0
    assert np.array_equal(res[n:2 * n], np.zeros(n))  # no contact torques
    assert np.array_equal(record, np.concatenate((x, v, vp, r, mu, np.zeros(n))))
    warm = step.warm.tolist()
    assert warm[0] == 0 and warm[1] == 1 and warm[2:n] == [-9, -9]  # friction: stuck, sliding
    assert warm[n + 4] == 1 and warm[n:n + 4] + warm[n + 5:3 * n] == [-9] * 7  # joint 2 held


def test_step_refuses_bad_arguments_naming_them():
    n, h = 3, 1e-3
    lower, upper = np.full(n, -1.0), np.full(n, 1.0)
    scene = np.concatenate((lower, upper, np.eye(3).reshape(-1), np.zeros(3)))
    with pytest.raises(ValueError, match="scene"):
        KERNEL.Step(scene[:-1], n, 0, 0, 0, True)
    with pytest.raises(ValueError, match="counts"):
        KERNEL.Step(scene, n, 0, 1, 0, True)
    # one frame, one surface, its pair naming frame 1 (there is only frame 0)
    contact = np.concatenate((lower, upper, np.ones(n), [1.0, 0.0], np.eye(3).reshape(-1),
                              [0.0, 0.0, 1.0], [0.0], [0.5], np.eye(3).reshape(-1), np.zeros(3)))
    with pytest.raises(ValueError, match="pair_frame"):
        KERNEL.Step(contact, n, 1, 1, 1, True)
    step = KERNEL.Step(scene, n, 0, 0, 0, True)
    A, z, empty = 1e-3 * np.eye(n), np.zeros(n), np.zeros(0)
    out = (np.empty(n), np.empty(n), np.empty(2 * n + 2), None)
    with pytest.raises(ValueError, match="Step.h"):  # h not set yet
        step(A, z, z, z, z, empty, empty, empty, out, False)
    step.h = h
    with pytest.raises(ValueError, match="mu"):
        step(A, z, z, z, np.zeros(n + 1), empty, empty, empty, out, False)
    with pytest.raises(ValueError, match="res_out"):
        step(A, z, z, z, z, empty, empty, empty, out[:2] + (np.empty(2 * n), None), False)
    with pytest.raises(TypeError, match="out"):
        step(A, z, z, z, z, empty, empty, empty, list(out), False)
    with pytest.raises(TypeError, match="10 positional"):
        step(A, z, z, z, z, empty, empty, empty, out)
    assert step(A, z, z, z, z, empty, empty, empty, out, False) == (0, np.inf)


def test_kernel_reset_forgets_the_compiled_steps_warm_start():
    """The contact kernel's warm start is the compiled step's (its public ``warm``,
    ``warm_d``): after contact steps it holds modes, a reset sets every block ABSENT."""
    import sys
    sys.path.insert(0, os.path.join(ROOT, "benchmarks"))
    import bench_contact_scene as scene
    import bench_simulation as bs
    from armdyn_ros.core.simulation.contact_kernel import ABSENT, ContactKernel
    from armdyn_ros.core.simulation.integrators import Plant
    from armdyn_ros.core.simulation.simulator import contact_scene

    if cs.KERNEL is None:
        pytest.skip("C kernel disabled (ARMDYN_NATIVE=0)")
    dyn = bs.load_panda()
    surface, tau = scene.table_scene(dyn, bs.READY, 3.0)
    kernel = ContactKernel(Plant(dyn, True, False, ()), 1e-3,
                           contact_scene(dyn, (surface,), (), "stick_slip", bs.READY))
    kernel.reset(bs.READY.copy(), np.zeros(7))
    for _ in range(5):
        kernel.step(tau)
    warm = kernel._native.warm
    assert warm[3 * 7] == 1  # the pair sticks
    kernel.reset(bs.READY.copy(), np.zeros(7))
    assert (warm[:-1] == ABSENT).all()
