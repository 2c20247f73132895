"""Forward simulation: joint torques over time in, joint trajectory out.

Solves M(q)q̈ + C(q,q̇)q̇ + G(q) = Q(t) − F(q̇) + Σₖ Jₖᵀwₖ (model joint order,
SI units: rad, m, s, N·m, N) from an initial state, with

* **input** Q(t): ``EffortSchedule``, a zero-order hold: ``efforts[j]`` applies
  from ``times[j]`` (s, from the start) until the next time; zero before the
  first time.  The integrators hold the input over each step at its value at
  the step start tₖ = k·h (a schedule time up to 1e-9·h after tₖ counts as at
  tₖ).  ``gravity_compensation`` adds G(q) to the input at every instant
  (payload included: the arm then "floats").
* **external wrenches** (``ExternalWrench``, by the environment on the robot,
  constant in their frames; every integrator) and the dynamics' **payload**
  and **gravity**.
* **contacts** (``stick_slip`` only): ``contact_surfaces`` (planes,
  ``contact.ContactSurface``) touched by the origins of ``contact_frames``
  (empty = the tip frame), unilateral with Coulomb friction, solved in each
  step together with the joint friction and stops (``contact_kernel``,
  docs/contact.md).  The result's ``contacts`` (``ContactSamples``) hold per
  sample and (frame, surface) pair the state, position, force (by the surface
  on the robot, base axes) and gap; ``contact_efforts`` = Σ J_cᵀ f_c.
* **friction** F of the dynamics' ``FrictionModel`` when ``include_friction``.

Integrators (``INTEGRATORS``; ``DEFAULT_INTEGRATOR`` = ``stick_slip``):

* ``stick_slip`` (default) — Moreau–Jean time stepping (``integrators``,
  ``contact_solver``): viscous friction implicit (stable at any step), dry
  Coulomb/Stribeck friction set-valued: a joint at rest stays exactly at rest
  (velocity 0.0, position unchanged bit for bit) while the torque needed to
  hold it stays within the breakaway friction Fs, breaks away when it exceeds
  it, and a sliding joint that comes to rest stops without chatter.  Sliding
  friction is the Stribeck value at the speed at the start of the step.  First
  order: q⁺ = q + h v⁺ (semi-implicit Euler when frictionless; its energy
  error is O(h) and grows slowly: ≈ 0.2 % of the kinetic-energy scale per
  simulated second for the two-link arm at 1 ms).
* ``rk4`` — classical Runge–Kutta 4 for smooth problems (energy and
  trajectories accurate to O(h⁴)); friction enters as the smooth function F(q̇)
  of ``friction`` (sign(0) = 0), which cannot hold a joint still.
* ``semi_implicit_euler`` — v⁺ = v + h q̈(q, v), q⁺ = q + h v⁺, friction
  explicit as in rk4 (cheapest; viscous friction needs h < 2·inertia/b).

Joint position limits (URDF ``lower``/``upper``, not for continuous joints)
act as inelastic stops.  ``stick_slip``: a unilateral constraint coupled
through M — the joint lands exactly on the limit, its velocity into the limit
is removed by the stop's reaction torque and it rests there while pushed
against it.  ``rk4``/``semi_implicit_euler``: after each step the position is
clamped and that joint's velocity into the limit zeroed (no reaction torque).
Initial positions outside the limits are refused.

Output (``SimulationResult``), sampled at ``output_rate`` (Hz; 0 = every
step): each sample is a step start tₖ = k·h — the first step at or after each
multiple of 1/output_rate — plus always the end time N·h, with
N = ceil(duration/h) steps (the duration is rounded up to whole steps).  At a
sample: positions and velocities at tₖ; acceleration and efforts of the step
that starts there (for the end sample, of a step that is computed but not
taken).  ``efforts`` is the net joint torque actually acting::

    efforts = motor_efforts − friction + stop_efforts

(contact forces are not in it: they act through ``contact_efforts``)
with ``motor_efforts`` the input (+ G(q) with gravity compensation),
``friction`` the friction torque actually realised (sign convention of
``FrictionModel``: what the motors overcome; at a stuck joint the set-valued
static friction that holds it, |·| ≤ Fs) and ``stop_efforts`` the joint-stop
reaction (``stick_slip`` only).  Hence ``Dynamics.inverse_dynamics_batch`` of
the output (positions, velocities, accelerations), with the same wrenches and
``include_friction=False``, returns ``efforts`` + ``contact_efforts`` —
exactly (to rounding), also in stuck phases, at stops and in contact, for
every integrator (rk4: the first-stage
acceleration at tₖ; except at rk4/semi-implicit-Euler limit clamps).
Continuous joints are output unwrapped.

Requests are bounded: ``Simulator.validate`` refuses more than ``max_steps``
steps (or ``max_samples`` output samples) before any work.
"""

from __future__ import annotations

import math
import threading
import weakref
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import pinocchio as pin

from .contact import Contact, ContactSamples, ContactScene
from .contact_kernel import ContactKernel
from . import bounds
from .contact_solver import SolveStats, SolverSettings
from ..dynamics.rigid_body import Dynamics
from .integrators import EulerKernel, Plant, Rk4Kernel, StickSlipKernel
from ..dynamics.model import as_vector

INTEGRATORS: tuple[str, ...] = ("stick_slip", "rk4", "semi_implicit_euler")
DEFAULT_INTEGRATOR: str = "stick_slip"
_KERNELS = {"stick_slip": StickSlipKernel, "rk4": Rk4Kernel, "semi_implicit_euler": EulerKernel}

#: a schedule time this fraction of a step after a step start counts as at the start
_TIME_TOL = 1e-9
#: validated contact scenes per robot model, the last few (surfaces, frames) used:
#: a scene depends on the model only, and requests repeat their scene
_SCENES: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
_SCENES_PER_ROBOT = 4
_SCENES_LOCK = threading.Lock()
#: positions this far outside a limit (rad or m) are taken as on it
_LIMIT_TOL = 1e-9
#: an initial contact point this far below a surface (m) is refused
_PENETRATION_TOL = 1e-6


def check_integrator(name: str) -> str:
    """``name`` if it is a known integrator; ``ValueError`` listing the valid ones."""
    if name not in INTEGRATORS:
        raise ValueError(f"integrator: unknown '{name}'; valid: {', '.join(INTEGRATORS)}")
    return name


def _positive_time(value, what: str) -> float:
    try:
        val = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{what}: expected a number of seconds") from None
    if not math.isfinite(val) or val <= 0.0:
        raise ValueError(f"{what}: must be a positive finite number of seconds, got {value}")
    return val


@dataclass
class EffortSchedule:
    """Joint efforts (N·m or N, model joint order) as a zero-order hold over time (s).

    ``times`` (m,) strictly increasing; ``efforts`` (m, n).  ``efforts[j]``
    applies from ``times[j]`` until ``times[j+1]`` (the last one until the end);
    before ``times[0]`` the effort is zero.
    """

    times: np.ndarray
    efforts: np.ndarray

    def checked(self, n: int) -> "EffortSchedule":
        """A validated float copy; ``ValueError`` naming the field and index."""
        try:
            times = np.asarray(self.times, dtype=float).reshape(-1)
            efforts = np.asarray(self.efforts, dtype=float)
        except (TypeError, ValueError):
            raise ValueError("efforts: times and efforts must be numbers") from None
        m = times.size
        if efforts.size == 0 and m == 0:
            efforts = np.zeros((0, n))
        if efforts.ndim != 2 or efforts.shape != (m, n):
            raise ValueError(f"efforts.efforts: expected shape ({m}, {n}), got {efforts.shape}")
        bad = np.flatnonzero(~np.isfinite(times))
        if bad.size:
            raise ValueError(f"efforts.times: NaN or Inf at index {int(bad[0])}")
        bad = np.flatnonzero(~np.isfinite(efforts).all(axis=1))
        if bad.size:
            raise ValueError(f"efforts.efforts: NaN or Inf at index {int(bad[0])}")
        bad = np.flatnonzero(np.diff(times) <= 0.0)
        if bad.size:
            i = int(bad[0]) + 1
            raise ValueError(f"efforts.times: not increasing at index {i} "
                             f"({times[i]} s after {times[i - 1]} s)")
        return EffortSchedule(times, efforts)

    def at(self, t: float) -> np.ndarray:
        """The effort (n,) in force at time t (s)."""
        j = int(np.searchsorted(self.times, t, side="right")) - 1
        if j < 0:
            return np.zeros(self.efforts.shape[1])
        return self.efforts[j].copy()

    def first_steps(self, h: float) -> np.ndarray:
        """First step k (start k·h) at which each entry is in force, non-decreasing."""
        return np.maximum(np.ceil(self.times / h - _TIME_TOL), 0).astype(np.int64)

    def step_index(self, h: float, steps: np.ndarray) -> np.ndarray:
        """Index of the entry in force at each step k (−1 = none yet); later entries win."""
        return np.searchsorted(self.first_steps(h), steps, side="right") - 1

    def changes(self, h: float) -> list[tuple[int, int]]:
        """(step, entry index) at which the held input changes, in step order."""
        out: dict[int, int] = {}
        for j, k in enumerate(self.first_steps(h).tolist()):
            out[k] = j
        return sorted(out.items())


@dataclass
class SimulationRequest:
    """One forward simulation (units: rad, rad/s, s, N·m; model joint order)."""

    positions: np.ndarray
    velocities: np.ndarray | None = None
    duration: float = 1.0
    time_step: float = 0.001
    integrator: str = DEFAULT_INTEGRATOR
    efforts: EffortSchedule | None = None
    include_friction: bool = True
    gravity_compensation: bool = False
    wrenches: tuple = ()
    output_rate: float = 0.0
    contact_surfaces: tuple = ()
    contact_frames: tuple = ()


@dataclass
class SimulationResult:
    """Sampled trajectory: times (k,) s; every other array (k, n) in model joint order.

    See the module doc for what ``efforts`` contains and the identity it obeys.
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    efforts: np.ndarray
    cancelled: bool = False
    steps: int = 0
    motor_efforts: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    friction: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    stop_efforts: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    contact_efforts: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    contacts: ContactSamples = field(default_factory=ContactSamples)
    #: contact steps answered by the solver's fallback (``contact_solver.SolveStats``)
    solver: SolveStats = field(default_factory=SolveStats)


@dataclass
class _Plan:
    steps: int
    h: float
    x0: np.ndarray
    v0: np.ndarray
    schedule: EffortSchedule
    samples: np.ndarray  # step indices to output, increasing, last = steps
    scene: ContactScene | None = None
    start_gaps: np.ndarray | None = None  # the scene's gaps at x0 (its start check)


def check_within_limits(dynamics: Dynamics, positions: np.ndarray, what: str) -> np.ndarray:
    """Positions clamped onto limits within 1e-9; ``ValueError`` naming a joint outside."""
    robot = dynamics.robot
    lower, upper = robot.lower_limits, robot.upper_limits
    out = (positions < lower - _LIMIT_TOL) | (positions > upper + _LIMIT_TOL)
    if out.any():
        i = int(np.argmax(out))
        raise ValueError(f"{what}: joint '{robot.joint_names[i]}' at {positions[i]:.6g} is "
                         f"outside its limits [{lower[i]:.6g}, {upper[i]:.6g}]")
    return np.clip(positions, lower, upper)


def gravity_batch(dynamics: Dynamics, positions: np.ndarray) -> np.ndarray:
    """G(q) (k, n) with the payload for k positions (model order)."""
    model, data = dynamics.context(True, True)
    robot = dynamics.robot
    qs = robot.configurations(positions)
    out = np.empty((qs.shape[0], model.nv))
    gravity = pin.computeGeneralizedGravity
    for i, q in enumerate(qs):
        out[i] = gravity(model, data, q)
    return robot.from_pin_v(out)


def contact_scene(dynamics: Dynamics, surfaces, frames, integrator: str,
                  positions: np.ndarray | None = None) -> ContactScene | None:
    """The validated scene (None without surfaces); ``ValueError`` naming the bad field.

    Contacts need the ``stick_slip`` integrator; ``positions`` (model order),
    when given, must not put a contact point more than 1e-6 m below a surface.
    """
    if not surfaces:
        if frames:
            for i, name in enumerate(frames):
                dynamics.robot.frame_id(name, f"contact_frames[{i}]")
        return None
    scene = ContactScene(dynamics.robot, surfaces, frames)
    if integrator != "stick_slip":
        raise ValueError(f"integrator: contact with surfaces needs 'stick_slip' (set-valued "
                         f"contact and friction), got '{integrator}'")
    if positions is not None:
        check_start(dynamics, scene, positions)
    return scene


def check_start(dynamics: Dynamics, scene: ContactScene, positions: np.ndarray) -> np.ndarray:
    """The gaps (p,) at ``positions``; ``ValueError`` if a contact point starts more than
    1e-6 m below a surface."""
    model, data = dynamics.context(True, True)
    _, gaps = scene.geometry(model, data, dynamics.robot.configuration(positions))
    k = int(np.argmin(gaps)) if gaps.size else 0
    if gaps.size and gaps[k] < -_PENETRATION_TOL:
        frame, surface = scene.pairs[k]
        raise ValueError(f"positions: contact frame '{frame}' starts {-gaps[k]:.6g} m below "
                         f"surface '{surface}'")
    return gaps


def make_kernel(plant: Plant, integrator: str, h: float, scene: ContactScene | None,
                settings: SolverSettings | None = None):
    """The integrator's kernel; ``ContactKernel`` when the scene has contacts.  ``settings``
    are the step solver's (contact steps and the joint-only steps of ``stick_slip``)."""
    if scene is not None and not scene.empty:
        return ContactKernel(plant, h, scene, settings)
    if _KERNELS[integrator] is StickSlipKernel:
        return StickSlipKernel(plant, h, settings)
    return _KERNELS[integrator](plant, h)


class Simulator:
    """Runs ``SimulationRequest``s on one ``Dynamics`` (not thread-safe: one per thread)."""

    def __init__(self, dynamics: Dynamics, max_steps: int = 10_000_000,
                 max_samples: int | None = None,
                 contact_settings: SolverSettings | None = None):
        self.dynamics = dynamics
        self.max_steps = int(max_steps)
        self.max_samples = None if max_samples is None else int(max_samples)
        #: iteration limits and tolerances of the per-step contact problem
        self.contact_settings = contact_settings or SolverSettings()

    # --------------------------------------------------------------- checks
    def _plan(self, request: SimulationRequest) -> _Plan:
        n = self.dynamics.n
        check_integrator(request.integrator)
        h = _positive_time(request.time_step, "time_step")
        bounds.check_time_step(h)
        duration = _positive_time(request.duration, "duration")
        ratio = duration / h
        if not math.isfinite(ratio) or ratio > self.max_steps:
            raise ValueError(f"duration: {duration} s at time_step {h} s needs {ratio:.3g} steps, "
                             f"more than the limit of {self.max_steps}")
        steps = max(1, math.ceil(ratio - 1e-9))
        x0 = check_within_limits(self.dynamics, as_vector(request.positions, n, "positions"),
                                 "positions")
        v0 = np.zeros(n) if request.velocities is None else \
            as_vector(request.velocities, n, "velocities")
        schedule = (request.efforts or EffortSchedule(np.zeros(0), np.zeros((0, n)))).checked(n)
        robot = self.dynamics.robot
        bounds.check_velocities(robot, v0)
        bounds.check_efforts(robot, schedule.efforts)
        bounds.check_wrenches(request.wrenches)
        bounds.check_surfaces(request.contact_surfaces)
        try:
            rate = float(request.output_rate)
        except (TypeError, ValueError):
            raise ValueError("output_rate: expected a number (Hz)") from None
        if not math.isfinite(rate) or rate < 0.0:
            raise ValueError(f"output_rate: must be >= 0 Hz and finite, got {request.output_rate}")
        every_step = rate == 0.0 or rate * h >= 1.0
        count = steps + 1 if every_step else int(math.floor(steps * h * rate + 1e-9)) + 2
        if self.max_samples is not None and count > self.max_samples:
            raise ValueError(f"output_rate: {count} output samples, more than the limit of "
                             f"{self.max_samples}")
        if every_step:
            samples = np.arange(steps + 1)
        else:
            # divided in turn: rate·h of a tiny rate underflows to 0 (then 0/0 for sample 0)
            wanted = np.ceil(np.arange(count - 1) / rate / h - 1e-9).astype(np.int64)
            samples = np.unique(np.append(wanted[wanted <= steps], steps))
        self.dynamics.compile_wrenches(request.wrenches)  # names a bad wrench
        scene, gaps = self._scene(request, x0)
        return _Plan(steps, h, x0, v0, schedule, samples, scene, gaps)

    def _scene(self, request: SimulationRequest,
               x0: np.ndarray) -> tuple[ContactScene | None, np.ndarray | None]:
        """``contact_scene`` of the request and its gaps at x0 (None without surfaces); a
        scene validated before for this robot (same surfaces, frames and integrator,
        one of the last few) is reused (the start check runs every time)."""
        try:
            key = (tuple(request.contact_surfaces), tuple(request.contact_frames),
                   request.integrator)
            hash(key)
        except TypeError:
            key = None
        robot = self.dynamics.robot
        scene = None
        if key is not None:
            with _SCENES_LOCK:
                cached = _SCENES.get(robot)
                scene = None if cached is None else cached.get(key)
                if scene is not None:
                    cached.move_to_end(key)
        if scene is None:
            scene = contact_scene(self.dynamics, request.contact_surfaces,
                                  request.contact_frames, request.integrator)
            if scene is None:
                return None, None
            if key is not None:
                with _SCENES_LOCK:
                    cached = _SCENES.setdefault(robot, OrderedDict())
                    cached[key] = scene
                    while len(cached) > _SCENES_PER_ROBOT:
                        cached.popitem(last=False)
        return scene, check_start(self.dynamics, scene, x0)

    def validate(self, request: SimulationRequest) -> int:
        """Number of steps the request takes; ``ValueError`` naming the bad field."""
        return self._plan(request).steps

    # ------------------------------------------------------------------ run
    def run(self, request: SimulationRequest,
            progress: Callable[[float, float], bool] | None = None) -> SimulationResult:
        """Simulate; ``progress(fraction, sim_time)`` returning False cancels.

        ``progress`` is called at every output sample and at least every 5 % of
        the steps (and once at the end); a cancelled result holds the samples
        taken so far and ``cancelled=True``.
        """
        plan = self._plan(request)
        plant = Plant(self.dynamics, request.include_friction, request.gravity_compensation,
                      request.wrenches)
        kernel = make_kernel(plant, request.integrator, plan.h, plan.scene,
                             self.contact_settings)
        if isinstance(kernel, ContactKernel):  # the start gaps are known from the plan
            kernel.reset(plant.to_pin(plan.x0), plant.to_pin(plan.v0), plan.start_gaps)
        else:
            kernel.reset(plant.to_pin(plan.x0), plant.to_pin(plan.v0))
        n, steps, h = plant.n, plan.steps, plan.h
        rows = kernel.new_records(plan.samples.size)
        samples = plan.samples.tolist() + [-1]
        efforts_pin = plant.to_pin(plan.schedule.efforts)  # a private copy: rows used as is
        changes = plan.schedule.changes(h)
        change_steps = [c[0] for c in changes] + [-1]
        change_rows = [efforts_pin[c[1]] for c in changes]
        marks = sorted(set(np.linspace(0, steps, 21).round().astype(int).tolist())) + [-1]
        tau = np.zeros(n)
        next_change, next_sample, next_mark = change_steps[0], samples[0], marks[0]
        change_i = sample_i = mark_i = 0
        cancelled = grew = False
        step = kernel.step
        k = 0
        try:
            for k in range(steps + 1):
                if k == next_change:
                    tau = change_rows[change_i]
                    change_i += 1
                    next_change = change_steps[change_i]
                if k == next_sample:
                    step(tau, rows[sample_i])
                    sample_i += 1
                    next_sample = samples[sample_i]
                    check = progress is not None
                else:
                    step(tau)
                    check = progress is not None and k == next_mark
                if k == next_mark:
                    mark_i += 1
                    next_mark = marks[mark_i]
                    if not (np.isfinite(kernel.x).all() and np.isfinite(kernel.v).all()):
                        grew = True
                        break  # grown beyond float range: ``_check_finite`` names it
                if check and not progress(k / steps, k * h) and k < steps:
                    cancelled = True
                    break
        except ArithmeticError:  # a division by an underflown or overflown number
            raise ValueError(f"step {k} (t = {k * h:.9g} s): the state grew beyond float "
                             f"range; reduce the inputs or the time step") from None
        self._check_finite(plant, request, rows[:sample_i], plan.samples[:sample_i], h, k, grew)
        result = self._result(plan, plant, request, rows[:sample_i], plan.samples[:sample_i],
                              cancelled, min(k + 1, steps))
        stats = getattr(kernel, "stats", None)
        if stats is not None:
            result.solver = stats
            contacts = result.contacts
            for what, arr in (("contact forces", contacts.force), ("contact gaps", contacts.gap)):
                bad = ~np.isfinite(arr.reshape(arr.shape[0], -1)).all(axis=1)
                if bad.any():
                    k = int(result.times.size and round(result.times[int(np.argmax(bad))] / h))
                    raise ValueError(f"step {k} (t = {k * h:.9g} s): the {what} grew beyond "
                                     f"float range (not finite); reduce the inputs or the time "
                                     f"step")
        return result

    def _check_finite(self, plant: Plant, request: SimulationRequest, rows: np.ndarray,
                      samples: np.ndarray, h: float, last: int, grew: bool) -> None:
        """``ValueError`` naming the first sample (step) whose numbers are not finite."""
        n = plant.n
        if request.integrator == "stick_slip":
            fields = (("positions", 0, n), ("velocities", n, 2 * n),
                      ("velocities (end of step)", 2 * n, 3 * n),
                      ("joint friction and stop torques", 3 * n, 5 * n),
                      ("contact torques", 5 * n, 6 * n))
        else:
            fields = (("positions", 0, n), ("velocities", n, 2 * n),
                      ("accelerations", 2 * n, 3 * n))
        bad = bounds.first_non_finite(rows, fields)
        if bad is None:
            if grew:  # stopped at a progress mark, between samples
                bad = (None, "positions or velocities")
            else:
                return
        i, what = bad
        k = last if i is None else int(samples[i])
        since = "" if i is None or i == 0 else f" (last finite sample: step {int(samples[i - 1])})"
        raise ValueError(f"step {k} (t = {k * h:.9g} s): the {what} grew beyond float range "
                         f"(not finite){since}; reduce the inputs or the time step")

    def _result(self, plan: _Plan, plant: Plant, request: SimulationRequest, rows: np.ndarray,
                samples: np.ndarray, cancelled: bool, steps_done: int) -> SimulationResult:
        n, h = plant.n, plan.h
        back = plant.from_pin
        rows = rows.reshape(rows.shape[0], -1)
        positions = back(rows[:, :n])
        velocities = back(rows[:, n:2 * n])
        idx = plan.schedule.step_index(h, samples)
        motor = np.zeros((samples.size, n))
        have = idx >= 0
        motor[have] = plan.schedule.efforts[idx[have]]
        if request.gravity_compensation and samples.size:
            motor += gravity_batch(self.dynamics, positions)
        if request.integrator == "stick_slip":
            vp = back(rows[:, 2 * n:3 * n])
            reaction = back(rows[:, 3 * n:4 * n])
            mu = back(rows[:, 4 * n:5 * n])
            accelerations = (vp - velocities) / h
            dry = np.clip(reaction, -mu, mu)
            viscous = self.dynamics.friction.viscous if request.include_friction else np.zeros(n)
            friction = viscous * vp - dry
            stops = reaction - dry
        else:
            accelerations = back(rows[:, 2 * n:])
            friction = (self.dynamics.friction.torque(velocities) if request.include_friction
                        else np.zeros_like(velocities))
            stops = np.zeros_like(velocities)
        efforts = motor - friction + stops
        scene = plan.scene
        if scene is not None:
            contact_efforts = back(rows[:, 5 * n:6 * n])
            records = rows[:, 6 * n:]
            # the samples' Pinocchio configurations: the recorded x itself when q = x
            configurations = rows[:, :n] if plant.q_is_x else \
                self.dynamics.robot.configurations(positions)
            scene.fill_geometry(plant.model, plant.data, configurations, records)
            contacts = ContactSamples.from_records(scene.pairs, records)
        else:
            contact_efforts = np.zeros_like(velocities)
            contacts = ContactSamples([], np.zeros((samples.size, 0), dtype=np.uint8),
                                      np.zeros((samples.size, 0, 3)),
                                      np.zeros((samples.size, 0, 3)), np.zeros((samples.size, 0)))
        return SimulationResult(samples * h, positions, velocities, accelerations, efforts,
                                cancelled, steps_done, motor, friction, stops, contact_efforts,
                                contacts)


class Stepper:
    """Real-time stepping of the same model (for ``armdyn_sim``); also known as ArmState.

    ``step(efforts, dt)`` advances by dt seconds in sub-steps of at most
    ``time_step`` (equal length), holding ``efforts`` (model order, N·m or N);
    returns copies of (positions, velocities, accelerations) at the end, the
    acceleration being that of the last sub-step.  External wrenches
    (``set_wrenches``) and the contact scene (``set_contacts``: surfaces and
    frames, as in ``SimulationRequest``) apply from the next step until
    replaced; ``contacts``: state and force of the last sub-step, position and
    gap at the current state.
    """

    def __init__(self, dynamics: Dynamics, integrator: str = DEFAULT_INTEGRATOR,
                 time_step: float = 0.001, include_friction: bool = True,
                 gravity_compensation: bool = False, wrenches=(), contact_surfaces=(),
                 contact_frames=(), contact_settings: SolverSettings | None = None):
        self.dynamics = dynamics
        self.integrator = check_integrator(integrator)
        self.time_step = _positive_time(time_step, "time_step")
        bounds.check_time_step(self.time_step)
        self.gravity_compensation = bool(gravity_compensation)
        self.include_friction = bool(include_friction)
        self.contact_settings = contact_settings or SolverSettings()
        self._wrenches = tuple(wrenches)
        self.scene = contact_scene(dynamics, contact_surfaces, contact_frames, integrator)
        self._build()
        self.time = 0.0
        self._acc = np.zeros(dynamics.n)
        self.reset(np.clip(np.zeros(dynamics.n), dynamics.robot.lower_limits,
                           dynamics.robot.upper_limits))

    def _build(self) -> None:
        self.plant = Plant(self.dynamics, self.include_friction, self.gravity_compensation,
                           self._wrenches)
        self.kernel = make_kernel(self.plant, self.integrator, self.time_step, self.scene,
                                  self.contact_settings)
        self._row = self.kernel.new_records(1)[0]

    def _rebuild(self) -> None:
        """New plant and kernel for changed wrenches or contacts, keeping the state."""
        x, v, h = self.kernel.x.copy(), self.kernel.v.copy(), self.kernel.h
        self._build()
        if h != self.kernel.h:
            self.kernel.set_step(h)
        self.kernel.reset(x, v)

    def set_wrenches(self, wrenches) -> None:
        """Replace the external wrenches (``ExternalWrench`` list; empty clears them)."""
        wrenches = tuple(wrenches)
        fext = self.dynamics.compile_wrenches(wrenches)  # names a bad one before anything changes
        self._wrenches = wrenches
        held = self.plant.fext
        if fext is not None and held is not None:
            # the plant's per-joint forces in place: its kernel's ABA and RNEA read that
            # vector, so the state, the step's warm starts and the contact budget carry on
            for joint, force in enumerate(fext):
                held[joint] = force
            return
        self._rebuild()

    def set_contacts(self, surfaces=(), frames=()) -> None:
        """Replace the contact scene; ``ValueError`` naming a bad field (nothing changes then)."""
        scene = contact_scene(self.dynamics, surfaces, frames, self.integrator,
                              self.positions)
        self.scene = scene
        self._rebuild()

    @property
    def contacts(self) -> list[Contact]:
        """Per (frame, surface) pair, the last sub-step's contact (empty without surfaces)."""
        if self.scene is None:
            return []
        scene, rec = self.scene, self.kernel.last_pairs
        pos, gaps = scene.geometry(self.plant.model, self.plant.data,
                                   self.plant.configuration(self.kernel.x))
        pos = scene.to_base_point(pos)
        count = len(scene.surfaces)
        return [Contact(frame, surface, int(round(row[0])), tuple(pos[k // count].tolist()),
                        tuple(row[4:7].tolist()), float(gaps[k]))
                for k, ((frame, surface), row) in enumerate(zip(scene.pairs, rec))]

    def reset(self, positions, velocities=None) -> None:
        """Set the state (model order); ``ValueError`` naming a bad field or joint."""
        n = self.dynamics.n
        x = check_within_limits(self.dynamics, as_vector(positions, n, "positions"), "positions")
        v = np.zeros(n) if velocities is None else as_vector(velocities, n, "velocities")
        self.kernel.reset(self.plant.to_pin(x), self.plant.to_pin(v))
        self._acc = np.zeros(n)
        self.time = 0.0

    @property
    def positions(self) -> np.ndarray:
        return self.plant.from_pin(self.kernel.x)

    @property
    def solver(self) -> SolveStats | None:
        """The contact solver's fallbacks since the kernel was made (None without contact)."""
        return getattr(self.kernel, "stats", None)

    @property
    def velocities(self) -> np.ndarray:
        return self.plant.from_pin(self.kernel.v)

    def step(self, efforts, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance by ``dt`` s under ``efforts`` held constant; returns (q, q̇, q̈)."""
        dt = _positive_time(dt, "dt")
        count = max(1, math.ceil(dt / self.time_step - 1e-9))
        return self._run(efforts, count, dt / count)

    def advance(self, efforts, steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance by ``steps`` whole steps of exactly ``time_step``; returns (q, q̇, q̈)."""
        if int(steps) < 1:
            raise ValueError(f"steps: must be >= 1, got {steps}")
        return self._run(efforts, int(steps), self.time_step)

    def _run(self, efforts, count: int, h: float):
        tau = self.plant.to_pin(as_vector(efforts, self.dynamics.n, "efforts"))
        if h != self.kernel.h:
            self.kernel.set_step(h)
        row, n = self._row, self.dynamics.n
        step = self.kernel.step
        held = (self.kernel.x.copy(), self.kernel.v.copy())
        try:
            for _ in range(count - 1):
                step(tau)
            step(tau, row)
        except ArithmeticError:  # as ``Simulator.run``: the last finite state is held
            self.kernel.reset(*held)
            raise ValueError(f"steps from t = {self.time:.9g} s: the state grew beyond float "
                             f"range; holding the last finite state") from None
        row = row.reshape(-1)
        if not np.isfinite(row[:3 * n]).all():  # x, v, v⁺ (or q̈); a free pair's tail is NaN
            # the last finite state is held (the steps are not taken): the caller says so
            self.kernel.reset(*held)
            what = "positions" if not np.isfinite(row[:n]).all() else "velocities or torques"
            raise ValueError(f"steps from t = {self.time:.9g} s: the {what} grew beyond float "
                             f"range (not finite); holding the last finite state")
        if self.integrator == "stick_slip":
            acc = (row[2 * n:3 * n] - row[n:2 * n]) / h
        else:
            acc = row[2 * n:3 * n].copy()
        self._acc = self.plant.from_pin(acc)
        self.time += count * h
        return self.positions, self.velocities, self._acc.copy()
