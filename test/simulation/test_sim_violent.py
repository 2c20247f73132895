"""Violent contact scenes: the Panda of config/panda.yaml (its URDF and joint friction)
against a table, 2 s at 1 ms each, through the core ``Simulator``.

Drops from several heights and poses (no input), drags in several directions
that slide the flange, swing the arm into its joint stops and land it again
(τ = G(q₀) − Jᵀf held, f the force the table should supply), presses up to
the effort limits, a fast swing of the wrist into its stop while in contact,
and two contact frames on one surface.  Each must succeed with finite
numbers, and obey the laws of the contact (contract of docs/contact.md):

* no penetration below −1e-6 m (the gap at every step start);
* energy never rises without input: E = T + V (kinetic, gravity) never
  increases in the scenes without input; with an input τ held constant,
  E = T + V − τᵀq (the held input's work as a potential) never increases in
  the steps in contact (contact, friction and stops only dissipate; in free
  flight at 20 rad/s the first-order scheme's own energy error shows);
* a sticking contact does not slip: the step's mean tangential velocity of
  the frame, J_t v⁺ + ½h a_c,t (a_c the origin's acceleration at q̈ = 0 and
  the start velocity: the displacement over the step to second order), is 0
  to 1e-8 m/s — but in an impact step, where the kernel takes a_c at the end
  velocity of a first solve; over any step it moves at most 1e-6 m
  tangentially (what the second order leaves), and while the arm is at rest
  it moves 0 m;
* a sliding contact has |f_t| = μ f_n to 1e-6 (relative to 1 + f_n),
  opposing the step's slip.

The fallback count of the contact solver (``SimulationResult.solver``) is
reported by each scene's assertion message.  A fallback step (projected
Gauss–Seidel's last iterate) obeys the sticking and sliding laws only to its
residual: at most ``fallbacks`` steps may miss them, each by a slip
speed within 10 × the largest residual.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from sim_helpers import params_of, robot, yaml_friction
from armdyn_ros.core import Dynamics
from armdyn_ros.core.simulation.contact import SLIDING, STICKING, ContactSurface
from armdyn_ros.core.simulation.contact_kernel import END_GAP_TOL
from armdyn_ros.core.simulation.simulator import (EffortSchedule, SimulationRequest, Simulator,
                                                  Stepper)

H = 1e-3
DURATION = 2.0
MU = 0.5
READY = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])
BENT = np.array([0.4, 0.3, -0.3, -1.9, 0.2, 2.0, -0.5])
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def panda() -> Dynamics:
    model = robot("panda")
    return Dynamics(model, gravity=params_of("panda")["gravity"],
                    friction=yaml_friction("panda", model))


def kinematics(dyn: Dynamics, q0, frame="panda_link8"):
    """(position (3,), linear Jacobian (3, n) model order, G (n,) model order) at q0."""
    model, data = dyn.context(True, True)
    q = dyn.robot.configuration(q0)
    fid = dyn.robot.frame_id(frame, "frame")
    J = pin.computeFrameJacobian(model, data, q, fid, LWA)[:3]
    p = data.oMf[fid].translation.copy()
    G = pin.computeGeneralizedGravity(model, data, q)
    return p, dyn.robot.from_pin_v(J.T).T, dyn.robot.from_pin_v(G)


def run(dyn, q0, tau, surfaces, frames=()):
    efforts = None if tau is None else EffortSchedule(np.array([0.0]), np.asarray(tau)[None])
    return Simulator(dyn).run(SimulationRequest(q0, None, DURATION, H, efforts=efforts,
                                                contact_surfaces=tuple(surfaces),
                                                contact_frames=tuple(frames)))


def tangential(x, n):
    return x - (x @ n) * n


def pos_world(data, model, q, fid):
    """The frame origin at configuration q (world), by Pinocchio's forward kinematics."""
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[fid].translation.copy()


def step_slip(dyn, model, data, q, v, vp, fid):
    """The step's mean velocity of the frame origin, (p(q + h v⁺) − p(q))/h to second order:
    J v⁺ + ½h a_c, with a_c (the origin's acceleration at q̈ = 0) at v and at v⁺ (the
    kernel takes it at the v⁺ of a first solve after an impact, contact_kernel's
    END_GAP_TOL); and whether the step is such an impact."""
    to_pin = dyn.robot.to_pin_v if hasattr(dyn.robot, "to_pin_v") else (lambda x: x)
    J = pin.computeFrameJacobian(model, data, q, fid, LWA)[:3]
    accs = []
    for w in (v, vp):
        pin.forwardKinematics(model, data, q, to_pin(w), np.zeros(model.nv))
        accs.append(pin.getFrameClassicalAcceleration(model, data, fid, LWA).linear.copy())
    impact = 0.5 * H * H * np.abs(accs[1] - accs[0]).max() > END_GAP_TOL
    return [J @ to_pin(vp) + 0.5 * H * a for a in accs], impact


def check_laws(dyn, result, tau, surfaces, frames):
    """The laws of the module doc on every step of ``result``."""
    info = f"{result.solver.summary()}"
    for arr in (result.positions, result.velocities, result.accelerations, result.efforts,
                result.contacts.force, result.contacts.gap):
        assert np.isfinite(arr).all(), info
    assert result.times[-1] == pytest.approx(DURATION), info
    assert result.contacts.gap.min() >= -1e-6, (result.contacts.gap.min(), info)
    # energy with the held input as a potential
    tau = np.zeros(dyn.n) if tau is None else np.asarray(tau)
    energy = np.array([sum(dyn.energies(q, v)) - tau @ q
                       for q, v in zip(result.positions, result.velocities)])
    rise = np.diff(energy)
    if tau.any():
        rise = rise[(result.contacts.state[:-1] != 0).any(axis=1)]
    assert rise.max(initial=0.0) <= 1e-9 * (1.0 + np.abs(energy).max()), (rise.max(), info)
    # sticking and sliding, per (frame, surface) pair
    model, data = dyn.context(True, True)
    names = list(frames) or ["panda_link8"]
    mus = {s.name: s.friction for s in surfaces}
    normals = {s.name: np.asarray(s.normal, float) / np.linalg.norm(s.normal) for s in surfaces}
    state, force, pos = result.contacts.state, result.contacts.force, result.contacts.position
    touched = 0
    missed = []  # slip speeds of the pair-steps that miss a law (fallback steps only)
    creep = 0.0  # the largest tangential displacement of a sticking frame over a step
    for k in range(result.times.size - 1):
        q, v, vp = result.positions[k], result.velocities[k], result.velocities[k + 1]
        for j, (frame, surface) in enumerate(result.contacts.pairs):
            if state[k, j] not in (STICKING, SLIDING):
                continue
            touched += 1
            n = normals[surface]
            fid = dyn.robot.frame_id(frame, "frame")
            qk = dyn.robot.configuration(q)
            slips, impact = step_slip(dyn, model, data, qk, v, vp, fid)
            slips = [tangential(slip, n) for slip in slips]
            vt = slips[0]
            f = force[k, j]
            fn = f @ n
            ft = f - fn * n
            if state[k, j] == STICKING:
                end = pos_world(data, model, dyn.robot.configuration(result.positions[k + 1]),
                                fid)
                moved = float(np.linalg.norm(tangential(end - pos_world(data, model, qk, fid),
                                                        n)))
                creep = max(creep, moved)
                held = np.linalg.norm(vt) <= 1e-8 or (impact and moved <= 1e-6)
                ok = held and np.linalg.norm(ft) <= mus[surface] * fn * (1 + 1e-9) + 1e-9
                if not vp.any() and not v.any():
                    np.testing.assert_array_equal(pos[k + 1, j], pos[k, j])
            else:
                ok = (abs(np.linalg.norm(ft) - mus[surface] * fn) <= 1e-6 * (1.0 + fn)
                      and any(ft @ s <= 1e-12 * (1.0 + np.linalg.norm(ft)) for s in slips))
            if not ok:
                missed.append((k, frame, float(np.linalg.norm(vt))))
    # the step's law holds the displacement to second order: what is left is
    # ½h² |a_c(v⁺) − a_c(v)| (an impact) and O(h³)
    assert creep <= 1e-6, (creep, info)
    assert touched > 0, "the scene never touched"
    assert len({k for k, _, _ in missed}) <= result.solver.fallbacks, (missed[:5], info)
    for k, frame, speed in missed:
        assert speed <= 10.0 * result.solver.max_residual, (k, frame, speed, info)
    del names
    return result.solver


def table_at(p, drop=0.0, mu=MU, name="table"):
    return ContactSurface(name, tuple(np.asarray(p) - [0.0, 0.0, drop]), (0.0, 0.0, 1.0), mu)


@pytest.mark.parametrize("pose,drop", [(READY, 0.01), (READY, 0.05), (READY, 0.2),
                                       (BENT, 0.03), (BENT, 0.15)])
def test_drop_onto_a_table(pose, drop):
    dyn = panda()
    p, _, _ = kinematics(dyn, pose)
    table = table_at(p, drop)
    result = run(dyn, pose, None, [table])
    check_laws(dyn, result, None, [table], ())


@pytest.mark.parametrize("force", [(10, 0, 10), (20, 0, 10), (8, 8, 10), (-25, 5, 2),
                                   (0, -15, 5)])
def test_drag_slides_swings_into_the_stops_and_lands_again(force):
    dyn = panda()
    p, J, G = kinematics(dyn, READY)
    tau = G - J.T @ np.asarray(force, float)
    table = table_at(p)
    result = run(dyn, READY, tau, [table])
    check_laws(dyn, result, tau, [table], ())


@pytest.mark.parametrize("pose", [READY, BENT])
def test_press_up_to_the_effort_limits(pose):
    dyn = panda()
    p, J, G = kinematics(dyn, pose)
    down = J.T @ np.array([0.0, 0.0, 1.0])  # torque per newton pressed
    limits = dyn.robot.effort_limits
    room = np.where(np.abs(down) > 1e-9,
                    (limits - np.sign(-down) * G) / np.maximum(np.abs(down), 1e-9), np.inf)
    press = float(room.min())  # the first joint reaches its effort limit
    tau = G - down * press
    assert np.abs(tau).max() <= limits.max() + 1e-9
    assert np.isclose(np.abs(tau) / limits, 1.0).any()
    table = table_at(p)
    result = run(dyn, pose, tau, [table])
    check_laws(dyn, result, tau, [table], ())
    assert (result.contacts.state[-100:, 0] == STICKING).all()


def test_fast_wrist_swing_into_its_stop_while_in_contact():
    dyn = panda()
    p, J, G = kinematics(dyn, READY)
    tau = G - J.T @ np.array([0.0, 0.0, 15.0])
    tau[6] += 0.9 * dyn.robot.effort_limits[6]  # joint 7 spins into its upper stop
    table = table_at(p)
    result = run(dyn, READY, tau, [table])
    check_laws(dyn, result, tau, [table], ())
    upper = dyn.robot.upper_limits[6]
    assert result.positions[:, 6].max() == upper  # reached the stop, exactly on it


def test_two_frames_on_one_surface():
    dyn = panda()
    p8, _, _ = kinematics(dyn, BENT, "panda_link8")
    p6, _, _ = kinematics(dyn, BENT, "panda_link6")
    along = p8 - p6
    n = np.array([0.0, 0.0, 1.0]) - (along[2] / (along @ along)) * along  # ⟂ to p8 − p6
    n /= np.linalg.norm(n)
    plane = ContactSurface("slab", tuple(p8 - 0.02 * n), tuple(n), MU)
    frames = ("panda_link8", "panda_link6")
    result = run(dyn, BENT, None, [plane], frames)
    check_laws(dyn, result, None, [plane], frames)
    assert (result.contacts.state[:, 0] != 0).any() and (result.contacts.state[:, 1] != 0).any()


@pytest.mark.parametrize("force", [(10, 0, 10), (-25, 5, 2)])
def test_the_sims_stepper_runs_the_drag_live_as_the_simulation(force):
    """armdyn_sim's ``Stepper`` (ticks of 4 steps, as its timer advances) runs the drag
    for 2 s without holding, to the same state as the forward simulation, bit for bit."""
    dyn = panda()
    p, J, G = kinematics(dyn, READY)
    tau = G - J.T @ np.asarray(force, float)
    table = table_at(p)
    result = run(dyn, READY, tau, [table])
    stepper = Stepper(dyn, time_step=H, contact_surfaces=(table,))
    stepper.reset(READY)
    for _ in range(round(DURATION / H) // 4):
        stepper.advance(tau, 4)
    np.testing.assert_array_equal(stepper.positions, result.positions[-1])
    np.testing.assert_array_equal(stepper.velocities, result.velocities[-1])
    assert stepper.solver.fallbacks == result.solver.fallbacks
