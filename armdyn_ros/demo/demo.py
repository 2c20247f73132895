"""armdyn_demo: a simulated arm tracks a smooth motion while armdyn_node computes its dynamics live.

What runs (all in one unique namespace ``/demo_<pid>``):

* ``armdyn_sim`` and ``armdyn_node`` — the real executables next to this
  interpreter (``.venv/bin``), as subprocesses, each started as a user would:
  ``--ros-args --params-file config/<robot>.yaml -r __ns:=/demo_<pid>``.
  Subprocesses rather than in-process nodes because each then has its own
  interpreter and GIL: the sim integrates at 1 kHz and publishes at 500 Hz,
  the node runs its per-message pipeline at 500 Hz and the controller here
  answers every joint state; on a 2-core machine one shared GIL would make
  them wait for each other.  It also exercises exactly what users run
  (entry points, --params-file handling, clean SIGINT shutdown).
* the sim runs in lockstep (``lockstep: true``: it advances one publish
  period only after the controller has answered the last state) and
  publishes ``/clock``, remapped into the namespace; armdyn_node runs with
  ``use_sim_time: true``.  So the loop is the same on a loaded machine as on
  a fast one (the sim then runs slower than real time); ``--real-time``
  runs the sim against the wall clock instead, where a controller starved of
  CPU commands torques for states that are long gone.  Durations are the
  sim's stamps.
* in this process a controller node: for every ``joint_states`` message of
  the sim it publishes ``armdyn_sim/effort_command`` (std_msgs/Float64MultiArray,
  joints order, so at the sim's 500 Hz) from a computed-torque law on the
  core ``Dynamics`` with the same YAML parameters:
  τ = M(q)(q̈r + Kp e + Kd ė) + C(q,q̇)q̇ + G(q) + F(q̇r), e = qr − q,
  clipped to the URDF effort limits; friction is fed forward from the
  reference velocity (the measured one would chatter around 0).  The
  reference is a sum of sines within the joint limits, blended in from the
  start pose over a C²-smooth ramp.  The same node records joint_states and
  the node's ``~/joint_torques``, ``~/base_wrench`` and ``~/manipulability``
  and prints a live line about every 0.5 s.

The arm starts at rest in a pose where gravity needs (almost) no torque
(UR5e and two-link arm: straight up, G = 0, and the sim's static friction
holds it until the controller runs); the motion clock starts once the node's
outputs arrive.  Afterwards the figures of ``plots`` and ``summary.json``
are written to ``--output``.  Every exit path (end of run, Ctrl-C, SIGTERM,
an error) stops the children: SIGINT, then SIGKILL after a timeout; each
child also gets SIGTERM from the kernel if this process dies.
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.signals import SignalHandlerOptions

from ..ros.config import config_folder
from . import health, plots

ROBOTS = ("ur5e", "panda", "two_link_planar")
LIVE_PERIOD = 0.5          # s between live lines
STARTUP_TIMEOUT = 60.0     # s for the children's first outputs
STOP_TIMEOUT = 5.0         # s between SIGINT and SIGKILL
FOREVER_WINDOW = 60.0      # s of history kept (and plotted) with --forever
HOLD = 0.5                 # s the controller holds the start pose before the motion starts


@dataclass(frozen=True)
class Motion:
    """Start pose (rad, at rest, G ≈ 0), centre, amplitudes (rad) and frequencies (Hz) of the reference."""

    start: tuple
    center: tuple
    amplitude: tuple
    frequency: tuple


MOTIONS = {
    "ur5e": Motion(start=(0.0, -math.pi / 2, 0.0, -math.pi / 2, 0.0, 0.0),
                   center=(0.0, -1.2, 1.5, -1.9, -1.57, 0.0),
                   amplitude=(0.6, 0.35, 0.4, 0.5, 0.5, 0.8),
                   frequency=(0.25, 0.3, 0.35, 0.4, 0.45, 0.5)),
    # no pose of the Panda within its limits has G = 0: this one needs < 2 N·m, so the
    # arm sags slightly during the fraction of a second before the controller runs
    "panda": Motion(start=(0.0, -0.2163, 0.0, -0.5016, 0.0, 0.3, 0.785),
                    center=(0.0, -0.4, 0.0, -2.0, 0.0, 1.8, 0.785),
                    amplitude=(0.5, 0.3, 0.4, 0.4, 0.5, 0.4, 0.6),
                    frequency=(0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55)),
    "two_link_planar": Motion(start=(math.pi / 2, 0.0), center=(0.6, 0.9),
                              amplitude=(0.5, 0.6), frequency=(0.3, 0.45)),
}


class Reference:
    """qr(t) = q0 + s(t/T)·(c + Σ a sin(2π f t) − q0) with s the C² smoothstep; (q, q̇, q̈) in rad, rad/s, rad/s².

    At t ≤ 0 it rests at q0; both q0 and c ± a lie within the joint limits, and
    so does every qr(t) (a convex combination of the two).
    """

    def __init__(self, start, motion: Motion, lower, upper, ramp: float):
        self.start = np.asarray(start, dtype=float)
        self.center = np.asarray(motion.center, dtype=float)
        amp = np.asarray(motion.amplitude, dtype=float)
        room = np.minimum(self.center - lower, upper - self.center) - 0.05
        self.amplitude = np.clip(amp, 0.0, np.maximum(room, 0.0))
        self.omega = 2 * np.pi * np.asarray(motion.frequency, dtype=float)
        self.ramp = float(ramp)

    def _blend(self, t: float) -> tuple[float, float, float]:
        if t >= self.ramp:
            return 1.0, 0.0, 0.0
        x = t / self.ramp
        s = x ** 3 * (10 - 15 * x + 6 * x * x)
        ds = 30 * x * x * (1 - x) ** 2 / self.ramp
        dds = 60 * x * (1 - x) * (1 - 2 * x) / self.ramp ** 2
        return s, ds, dds

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if t <= 0.0:
            zero = np.zeros_like(self.start)
            return self.start.copy(), zero, zero.copy()
        a, w = self.amplitude, self.omega
        wave = self.center + a * np.sin(w * t)
        dwave = a * w * np.cos(w * t)
        ddwave = -a * w * w * np.sin(w * t)
        s, ds, dds = self._blend(t)
        d = wave - self.start
        return (self.start + s * d, ds * d + s * dwave, dds * d + 2 * ds * dwave + s * ddwave)


class ComputedTorque:
    """τ = M(q)(q̈r + Kp e + Kd ė) + C q̇ + G + F(q̇r), clipped to the effort limits (N·m).

    Kp = ω², Kd = 2ζω (critically damped error dynamics at ``bandwidth_hz``).
    """

    def __init__(self, dynamics, bandwidth_hz: float = 8.0, damping: float = 1.0):
        self.dynamics = dynamics
        omega = 2 * math.pi * bandwidth_hz
        self.kp, self.kd = omega * omega, 2 * damping * omega
        self.limits = dynamics.robot.effort_limits

    def __call__(self, q, qd, qr, qdr, qddr) -> np.ndarray:
        command = qddr + self.kp * (qr - q) + self.kd * (qdr - qd)
        tau = self.dynamics.inverse_dynamics(q, qd, command, include_friction=False)
        tau += self.dynamics.friction_torques(qdr, qddr)
        return np.clip(tau, -self.limits, self.limits)


# ------------------------------------------------------------------ children


class Child:
    """One executable as a subprocess in its own session, output to a log file.

    A tiny launcher sets PR_SET_PDEATHSIG (SIGTERM when this process dies,
    also after SIGKILL) and then execs the executable, so no ``preexec_fn``.
    """

    LAUNCHER = ("import ctypes, os, sys\n"
                "try:\n    ctypes.CDLL(None, use_errno=True).prctl(1, 15, 0, 0, 0)\n"
                "except Exception:\n    pass\n"
                "os.execv(sys.argv[1], sys.argv[1:])\n")

    def __init__(self, name: str, argv: list[str], log_path: Path, cwd: Path):
        self.name = name
        self.log_path = log_path
        self.log = open(log_path, "w", encoding="utf-8")
        launcher = [sys.executable, "-c", self.LAUNCHER] if sys.platform.startswith("linux") else []
        self.proc = subprocess.Popen(launcher + argv, stdout=self.log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, cwd=cwd, start_new_session=True)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def tail(self, lines: int = 15) -> str:
        self.log.flush()
        try:
            text = self.log_path.read_text(encoding="utf-8", errors="replace").splitlines()
        except OSError:
            return ""
        return "\n".join("    " + line for line in text[-lines:])

    def stop(self, timeout: float = STOP_TIMEOUT) -> int | None:
        """SIGINT, wait up to ``timeout`` s, then SIGKILL; returns the exit code."""
        if self.alive():
            try:
                self.proc.send_signal(signal.SIGINT)
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=timeout)
            except ProcessLookupError:
                pass
        self.log.close()
        return self.proc.returncode


def executable(name: str) -> str:
    """A console script of this package: next to this one (a colcon workspace's
    lib/armdyn_ros/), next to this interpreter (the venv's bin/), else on PATH."""
    for folder in (Path(sys.argv[0]).resolve().parent, Path(sys.executable).parent):
        if (folder / name).is_file():
            return str(folder / name)
    from shutil import which
    found = which(name)
    if found is None:
        raise FileNotFoundError(f"{name} not found next to {sys.argv[0]}, next to "
                                f"{sys.executable} or on PATH (run scripts/setup.sh)")
    return found


# ------------------------------------------------------------------ recording


class Recording:
    """What the demo saw: rows appended per message (bounded with --forever)."""

    def __init__(self, maxlen: int | None):
        def dq():
            return collections.deque(maxlen=maxlen)
        self.states, self.torques, self.wrenches, self.manipulability = dq(), dq(), dq(), dq()
        self.commands = dq()
        self.counts = collections.Counter()
        self.compute_times = collections.deque(maxlen=5000)

    def arrays(self, which) -> list[np.ndarray]:
        rows = list(which)
        if not rows:
            return []
        return [np.array(col) for col in zip(*rows)]


def _stamp(msg) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def _stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


class DemoNode:
    """The controller and recorder (one rclpy node; callbacks on the caller's executor)."""

    def __init__(self, context, namespace: str, bundled: plots.Bundled, motion: Motion,
                 ramp: float, recording: Recording):
        from armdyn_interfaces.msg import Manipulability
        from geometry_msgs.msg import WrenchStamped
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        self.node = Node("armdyn_demo", namespace=namespace, context=context,
                         start_parameter_services=False)
        self.robot = bundled.robot
        self.motion, self.ramp = motion, ramp
        self.controller = ComputedTorque(bundled.dynamics)
        self.rec = recording
        self.reference: Reference | None = None
        self.t0: float | None = None          # stamp (s) at which the motion starts
        self.latest: dict = {}
        self._index = None
        self._command = Float64MultiArray()
        self._float_msg = Float64MultiArray
        reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.pub = self.node.create_publisher(Float64MultiArray, "armdyn_sim/effort_command", 10)
        node = self.node
        node.create_subscription(JointState, "joint_states", self._on_state, reliable)
        # depth 1: the newest state (a backlog is skipped); reliable: in lockstep the sim
        # waits for the answer to every state
        node.create_subscription(JointState, "joint_states", self._on_control, QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE))
        node.create_subscription(JointState, "armdyn/joint_torques", self._on_torques, reliable)
        node.create_subscription(WrenchStamped, "armdyn/base_wrench", self._on_wrench, reliable)
        node.create_subscription(Manipulability, "armdyn/manipulability", self._on_manip, reliable)

    @property
    def outputs_flowing(self) -> bool:
        """The node's outputs arrive and the controller has held the start pose for ``HOLD`` s.

        The hold also warms up the q̈ estimate of the recording (the node's
        started earlier) and lets the arm settle if it sagged before control.
        """
        if not self.rec.states or not all(
                self.rec.counts[k] > 0 for k in ("joint_torques", "base_wrench", "manipulability")):
            return False
        return self.latest["stamp"] - self.rec.states[0][1] >= HOLD

    def start_motion(self) -> None:
        self.t0 = self.latest["stamp"]

    def _read(self, msg):
        if self._index is None:
            self._index = self.robot.index_of(msg.name)
        idx = self._index
        q = np.asarray(msg.position)[idx]
        qd = np.asarray(msg.velocity)[idx] if len(msg.velocity) else np.zeros(self.robot.n)
        if self.reference is None:
            lower, upper = self.robot.lower_limits, self.robot.upper_limits
            self.reference = Reference(np.clip(q, lower, upper), self.motion, lower, upper,
                                       self.ramp)
        return q, qd, _stamp(msg)

    def _on_control(self, msg) -> None:
        """The newest joint state (depth-1 queue: a backlog is skipped, not worked off late);
        each stamp answered once (the lockstep sim sends its first state again until then)."""
        start = time.perf_counter()
        q, qd, t = self._read(msg)
        if self.rec.commands and self.rec.commands[-1][0] == t:
            return
        qr, qdr, qddr = self.reference.sample(t - self.t0 if self.t0 is not None else 0.0)
        tau = self.controller(q, qd, qr, qdr, qddr)
        self._command.data = tau.tolist()
        self.pub.publish(self._command)
        self.rec.counts["effort_command"] += 1
        self.rec.commands.append((t, tau))
        self.latest.update(error=qr - q, command=tau)
        self.rec.compute_times.append(time.perf_counter() - start)

    def _on_state(self, msg) -> None:
        """Every joint state, for the record (reference at the same stamp for the tracking error);
        each stamp once."""
        q, qd, t = self._read(msg)
        if self.rec.states and self.rec.states[-1][1] == t:
            return
        qr = self.reference.sample(t - self.t0 if self.t0 is not None else 0.0)[0]
        self.rec.counts["joint_states"] += 1
        self.rec.states.append((_stamp_ns(msg), t, q, qd, qr))
        self.latest["stamp"] = t

    def _on_torques(self, msg) -> None:
        tau = np.asarray(msg.effort)[self.robot.index_of(msg.name)]
        self.rec.counts["joint_torques"] += 1
        self.rec.torques.append((_stamp_ns(msg), _stamp(msg), tau))
        self.latest["tau"] = tau

    def _on_wrench(self, msg) -> None:
        f, m = msg.wrench.force, msg.wrench.torque
        w = np.array([f.x, f.y, f.z, m.x, m.y, m.z])
        self.rec.counts["base_wrench"] += 1
        self.rec.wrenches.append((_stamp(msg), w))
        self.latest["wrench"] = w

    def _on_manip(self, msg) -> None:
        self.rec.counts["manipulability"] += 1
        self.rec.manipulability.append((_stamp(msg), msg.kinematic_index, msg.dynamic_index,
                                        msg.near_singular))
        self.latest["manip"] = (msg.kinematic_index, msg.dynamic_index)

    def destroy(self) -> None:
        self.node.destroy_node()


class LiveLine:
    """The compact status line: tracking error, τ, base force, manipulability, delivered rates."""

    TOPICS = (("joint_states", "js"), ("effort_command", "cmd"), ("joint_torques", "τ"),
              ("base_wrench", "wrench"), ("manipulability", "manip"))

    def __init__(self, counts: collections.Counter):
        self.counts = counts
        self._last = time.monotonic()
        self._last_counts = dict(counts)

    def rates(self) -> dict:
        now = time.monotonic()
        dt = max(now - self._last, 1e-9)
        rates = {k: (self.counts[k] - self._last_counts.get(k, 0)) / dt for k, _ in self.TOPICS}
        self._last, self._last_counts = now, dict(self.counts)
        return rates

    def format(self, elapsed: float, latest: dict) -> str:
        rates = self.rates()
        err = latest.get("error")
        tau = latest.get("tau")
        wrench = latest.get("wrench")
        manip = latest.get("manip")
        parts = [f"{elapsed:6.2f} s"]
        parts.append("err --" if err is None else f"err {1e3 * np.max(np.abs(err)):6.2f} mrad")
        parts.append("τ --" if tau is None else "τ[N·m] " + " ".join(f"{v:+6.1f}" for v in tau))
        parts.append("F --" if wrench is None else
                     "F[N] " + " ".join(f"{v:+6.1f}" for v in wrench[:3]))
        parts.append("w --" if manip is None else f"w {manip[0]:.3f} wd {manip[1]:.3g}")
        parts.append("Hz " + " ".join(f"{label} {rates[k]:.0f}" for k, label in self.TOPICS))
        return " | ".join(parts)


# ------------------------------------------------------------------ results


def node_check(rec: Recording, dynamics, cutoff_hz: float | None, t0: float,
               settle: float = 0.25) -> dict:
    """max |τ_node − Σ core parts| (N·m) on exactly the joint states the node answered.

    The node's q̈ estimate depends on every joint state it received, so the
    core's estimate is run over the same sequence: the recorded states whose
    stamps the node's ~/joint_torques carry, in that order, from the node's
    first answer on (its best-effort subscription may drop a state under
    load; so may the recording's queue).  After a node answer to a state the
    recording lacks, or a recorded state without an answer (the node may have
    seen it, or the answer was lost), the two estimates may differ until the
    filter forgets, so the ``settle`` s after it are left out; so are states
    where a joint with dry friction is exactly at rest with |q̈| < 1e-6 rad/s²
    (the breakaway friction then takes the sign of q̈, i.e. of rounding
    residue from states before the recording began).  Compared from ``t0`` on.
    """
    states, cols = rec.arrays(rec.states), rec.arrays(rec.torques)
    if not states or not cols:
        return {"matched": 0}
    index = {int(ns): i for i, ns in enumerate(states[0].tolist())}
    rows, answers, unknown = [], [], []
    for k, ns in enumerate(cols[0].tolist()):
        i = index.get(int(ns))
        if i is None:
            unknown.append(cols[1][k])
        else:
            rows.append(i)
            answers.append(k)
    if not rows:
        return {"matched": 0}
    rows, answers = np.array(rows), np.array(answers)
    t, q, qd = states[1][rows], states[2][rows], states[3][rows]
    qdd = (np.zeros_like(qd) if cutoff_hz is None else
           plots.estimate_accelerations(t, qd, cutoff_hz))
    total = plots.torque_parts(dynamics, q, qd, qdd)["total"]
    unanswered = np.ones(len(states[0]), dtype=bool)
    unanswered[rows] = False
    unanswered[:rows.min()] = False             # before the node's first answer
    gaps = np.sort(np.concatenate([np.asarray(unknown, dtype=float), states[1][unanswered]]))
    use = (t >= t0) & ~np.array([np.any((gaps <= x) & (x < gaps + settle)) for x in t])
    # a joint exactly at rest is charged Fs·sign(q̈): with q̈ ≈ 0 that sign is the sign of
    # rounding residue the filter carries from states before the recording began
    ambiguous = np.any((qd == 0.0) & (np.abs(qdd) < 1e-6) & (dynamics.friction.breakaway > 0.0),
                       axis=1) & (t >= t0)
    use &= ~ambiguous
    result = {"matched": int(np.count_nonzero(use)),
              "states_not_answered_by_node": int(np.count_nonzero(unanswered & (states[1] >= t0))),
              "node_answers_to_unrecorded_states": int(np.count_nonzero(gaps >= t0)),
              "left_out_at_rest_with_ambiguous_friction_sign": int(np.count_nonzero(ambiguous))}
    if use.any():
        diff = np.abs(cols[2][answers[use]] - total[use])
        result.update(max_abs_nm=float(diff.max()), median_abs_nm=float(np.median(diff)))
    return result


def _ellipsoid_poses(t: np.ndarray, q: np.ndarray, dynamics, ramp: float):
    """Three recorded poses after the ramp: highest and lowest kinematic index, and the last."""
    after = np.flatnonzero(t >= ramp)
    if after.size < 3:
        after = np.arange(len(t))
    picks = after[np.linspace(0, after.size - 1, min(40, after.size)).astype(int)]
    kin = np.array([dynamics.manipulability(q[i]).kinematic_index for i in picks])
    chosen = [(picks[int(np.argmax(kin))], "highest kinematic index"),
              (picks[int(np.argmin(kin))], "lowest kinematic index"), (after[-1], "last pose")]
    return [q[i] for i, _ in chosen], [f"t = {t[i]:.2f} s ({label})" for i, label in chosen]


def write_results(rec: Recording, bundled: plots.Bundled, t0: float, ramp: float, out: Path,
                  make_plots: bool, info: dict) -> dict:
    """Figures (PNG) and summary.json from the recording; returns the summary."""
    out.mkdir(parents=True, exist_ok=True)
    robot, dyn, params = bundled.robot, bundled.dynamics, bundled.params
    names = robot.joint_names
    summary = dict(info)
    files = []
    states = rec.arrays(rec.states)
    if not states:
        raise RuntimeError("no joint_states were recorded")
    ns, t, q, qd, qr = states
    cmd_t, cmd = rec.arrays(rec.commands)
    accel = params.get("acceleration", {})
    cutoff = (None if accel.get("mode", "differentiate") == "zero"
              else float(accel.get("filter_cutoff_hz", 20.0)))
    qdd = (np.zeros_like(qd) if cutoff is None else
           plots.estimate_accelerations(t, qd, cutoff))
    parts = plots.torque_parts(dyn, q, qd, qdd)
    keep = t >= t0
    span = max(float(t[-1] - t0), 1e-9)
    rates = {"joint_states": np.count_nonzero(keep) / span}
    for key, rows in (("joint_torques", rec.torques), ("base_wrench", rec.wrenches),
                      ("manipulability", rec.manipulability)):
        stamps = np.array([row[1] if key == "joint_torques" else row[0] for row in rows])
        rates[key] = float(np.count_nonzero(stamps >= t0)) / span if stamps.size else 0.0
    summary["mean_rates_during_motion_hz"] = {k: round(v, 1) for k, v in rates.items()}
    summary["mean_rates_during_motion_hz"]["effort_command"] = round(
        float(np.count_nonzero(np.array([row[0] for row in rec.commands]) >= t0)) / span, 1)
    rel = t - t0
    err = (qr - q)[keep]
    after = keep & (rel >= ramp)
    summary["tracking_error_rad"] = {
        "max_abs": dict(zip(names, np.abs(err).max(axis=0).tolist())) if err.size else {},
        "rms": dict(zip(names, np.sqrt((err ** 2).mean(axis=0)).tolist())) if err.size else {},
        "max_abs_after_ramp": float(np.abs((qr - q)[after]).max()) if after.any() else None,
    }
    summary["core_torque_parts_peak_abs_nm"] = {
        name: dict(zip(names, np.abs(parts[name][keep]).max(axis=0).tolist()))
        for name in ("inertial", "coriolis", "gravity", "friction")} if keep.any() else {}
    summary["effort_command_peak_abs_nm"] = dict(zip(names, np.abs(cmd[cmd_t >= t0]).max(
        axis=0).tolist())) if np.any(cmd_t >= t0) else {}
    summary["effort_limits_nm"] = dict(zip(names, robot.effort_limits.tolist()))
    check = summary["node_vs_core_torques"] = node_check(rec, dyn, cutoff, t0)
    note = (f"armdyn_node's τ vs the sum of the core's parts on the same joint states: max |Δτ| = "
            f"{check['max_abs_nm']:.2g} N·m over {check['matched']} messages"
            if check.get("matched") else "")
    tau_cols = rec.arrays(rec.torques)
    node_t = node_tau = None
    if tau_cols:
        node_t, node_tau = tau_cols[1] - t0, tau_cols[2]
        summary["node_joint_torques_peak_abs_nm"] = dict(zip(names, np.abs(
            node_tau[node_t >= 0]).max(axis=0).tolist())) if np.any(node_t >= 0) else {}
    weight = robot.total_mass * dyn.gravity
    w_cols = rec.arrays(rec.wrenches)
    if w_cols:
        wt, w = w_cols[0] - t0, w_cols[1]
        w_sel = wt >= 0
        summary["base_wrench"] = {
            "at_rest_force_n": weight.tolist(), "total_mass_kg": robot.total_mass,
            "mean_force_n": w[w_sel, :3].mean(axis=0).tolist() if w_sel.any() else None,
            "max_abs_force_deviation_from_rest_n": float(np.abs(w[w_sel, :3] - weight).max())
            if w_sel.any() else None,
            "max_abs_moment_nm": np.abs(w[w_sel, 3:]).max(axis=0).tolist() if w_sel.any() else None}
    m_cols = rec.arrays(rec.manipulability)
    if m_cols:
        mt, kin, dynidx, near = m_cols[0] - t0, m_cols[1], m_cols[2], m_cols[3]
        m_sel = mt >= 0
        if m_sel.any():
            summary["manipulability"] = {
                "kinematic_min": float(kin[m_sel].min()), "kinematic_max": float(kin[m_sel].max()),
                "dynamic_min": float(dynidx[m_sel].min()), "dynamic_max": float(dynidx[m_sel].max()),
                "near_singular_messages": int(np.count_nonzero(near[m_sel]))}
    stick_robot = (bundled if bundled.name == "ur5e"
                   else plots.load_bundled("ur5e", bundled.yaml_path.parent))
    stick_joint = "shoulder_pan_joint"
    sim = plots.stick_slip_simulation(stick_robot, stick_joint,
                                      positions=np.array(MOTIONS["ur5e"].center))
    j = stick_robot.robot.joint_names.index(stick_joint)
    intervals = plots.stuck_intervals(sim.times, sim.velocities[:, j])
    summary["stick_slip_simulation"] = {
        "robot": "ur5e", "joint": stick_joint, "integrator": "stick_slip",
        "stuck_intervals_s": [[round(a, 4), round(b, 4)] for a, b in intervals],
        "stuck_fraction": float(np.mean(sim.velocities[:, j] == 0.0)),
        "breakaway_nm": float(stick_robot.dynamics.friction.breakaway[j]),
        "other_joints_stayed_stuck": bool(np.all(np.delete(sim.velocities, j, axis=1) == 0.0))}
    if make_plots:
        title = f"{robot.name}"
        files.append(plots.torque_parts_figure(
            out / "joint_torques.png", rel[keep], {k: v[keep] for k, v in parts.items()}, names,
            node_t[node_t >= 0] if node_t is not None else None,
            node_tau[node_t >= 0] if node_tau is not None else None,
            title=f"Joint torques of the {title} along the demo trajectory", note=note))
        if w_cols:
            files.append(plots.base_wrench_figure(
                out / "base_wrench.png", wt[w_sel], w[w_sel], robot.total_mass, dyn.gravity,
                robot.base_frame, title=f"Base wrench of the {title} (the robot on its mount), "
                                        "from armdyn_node ~/base_wrench"))
        if m_cols:
            files.append(plots.manipulability_figure(
                out / "manipulability.png", mt[m_sel], kin[m_sel], dynidx[m_sel], near[m_sel],
                title=f"Manipulability of the {title} tip ({robot.tip_frame}) from "
                      "armdyn_node ~/manipulability"))
        poses, labels = _ellipsoid_poses(rel[keep], q[keep], dyn, ramp)
        files.append(plots.ellipsoids_figure(
            out / "ellipsoids.png", dyn, poses, labels,
            title=f"Manipulability ellipsoids of the {title} at {robot.tip_frame}"))
        files.append(plots.stick_slip_figure(out / "stick_slip.png", sim,
                                             stick_robot.robot.joint_names, stick_joint,
                                             stick_robot.dynamics.friction, "UR5e"))
    summary["files"] = [p.name for p in files] + ["summary.json"]
    # the sim's default publish rate unless the YAML sets one
    summary["degraded"] = health.degraded(summary, float(params.get("publish_rate", 500.0)))
    with open(out / "summary.json", "w", encoding="utf-8") as handle:
        json.dump(summary, handle, indent=2)
    return summary


# ------------------------------------------------------------------ main


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="armdyn_demo", description="A simulated arm (armdyn_sim) tracks a smooth motion "
        "under a computed-torque controller while armdyn_node computes its joint torques, base "
        "wrench and manipulability live; writes plots and summary.json.")
    parser.add_argument("--duration", type=float, default=6.0,
                        help="seconds of motion by the sim's stamps (default 6; ignored with --forever)")
    parser.add_argument("--forever", action="store_true",
                        help=f"run until Ctrl-C (plots show the last {FOREVER_WINDOW:g} s)")
    parser.add_argument("--robot", choices=ROBOTS, default="ur5e", help="bundled robot (default ur5e)")
    parser.add_argument("--output", default="demo_output",
                        help="folder for the PNG plots, summary.json and the children's logs "
                             "(default demo_output/)")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    parser.add_argument("--real-time", action="store_true",
                        help="run the sim against the wall clock instead of in lockstep with "
                             "the controller (a loaded machine then starves the loop)")
    parser.add_argument("--scenario", choices=("track", "contact"), default="track",
                        help="track: the live tracking demo (default); contact: the Panda's "
                             "flange pressed on a table and dragged across it, simulated by "
                             "armdyn_node's ~/simulate (writes contact.png)")
    return parser


class _Stop:
    """SIGINT/SIGTERM set ``requested``; a second SIGINT raises KeyboardInterrupt."""

    def __init__(self):
        self.requested = False
        self._old = {s: signal.signal(s, self._handle) for s in (signal.SIGINT, signal.SIGTERM)}

    def _handle(self, signum, frame) -> None:
        if self.requested and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.requested = True
        print("\n[demo] stopping ...", flush=True)

    def restore(self) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)


def _say(text: str) -> None:
    print(f"[demo] {text}", flush=True)


def _contact(out: Path, make_plots: bool) -> int:
    """``--scenario contact`` (``contact_scenario``), with this module's child handling."""
    from . import contact_scenario
    stop = _Stop()
    children: list[Child] = []

    def start_child(name: str, ros: list[str], log: Path) -> Child:
        children.append(Child(name, [executable(name), *ros], log, out))
        _say(f"started {name} (pid {children[-1].proc.pid}); log {log}")
        return children[-1]

    try:
        return contact_scenario.run(out, make_plots, start_child, _say,
                                    lambda: stop.requested)
    except KeyboardInterrupt:
        return 130
    except (RuntimeError, FileNotFoundError) as exc:
        print(f"[demo] ERROR: {exc}", file=sys.stderr, flush=True)
        return 1
    finally:
        stop.restore()
        for child in children:
            child.stop()


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if not args.forever and not (args.duration > 0 and math.isfinite(args.duration)):
        print("armdyn_demo: --duration must be a positive number of seconds", file=sys.stderr)
        return 2
    out = Path(args.output).resolve()
    out.mkdir(parents=True, exist_ok=True)
    if args.scenario == "contact":
        return _contact(out, not args.no_plots)
    bundled = plots.load_bundled(args.robot, config_folder())
    motion = MOTIONS[args.robot]
    ramp = 1.5 if args.forever else min(1.5, 0.3 * args.duration)
    namespace = f"/demo_{os.getpid()}"
    params = str(bundled.yaml_path)
    start = ",".join(repr(float(v)) for v in motion.start)
    stop = _Stop()
    children: list[Child] = []
    context = demo = executor = None
    code = 0
    rec = Recording(int(600 * FOREVER_WINDOW) if args.forever else None)
    t_motion = t_end = None
    try:
        ros = ["--ros-args", "--params-file", params, "-r", f"__ns:={namespace}"]
        sync = ([] if args.real_time else   # the sim's clock, kept in the namespace
                ["-r", f"/clock:={namespace}/clock"])
        _say(f"robot {args.robot}, namespace {namespace}, params {params}, "
             f"{'real time' if args.real_time else 'lockstep'}")
        children.append(Child("armdyn_sim", [executable("armdyn_sim"), *ros, *sync, "-p",
                                             f"initial_positions:=[{start}]", "-p",
                                             f"lockstep:={str(not args.real_time).lower()}"],
                              out / "armdyn_sim.log", out))
        children.append(Child("armdyn_node", [executable("armdyn_node"), *ros, *sync, "-p",
                                              f"use_sim_time:={str(not args.real_time).lower()}"],
                              out / "armdyn_node.log", out))
        _say("started " + ", ".join(f"{c.name} (pid {c.proc.pid})" for c in children)
             + f"; logs in {out}")
        context = rclpy.Context()
        rclpy.init(args=["armdyn_demo"], context=context,
                   signal_handler_options=SignalHandlerOptions.NO)
        demo = DemoNode(context, namespace, bundled, motion, ramp, rec)
        executor = EventsExecutor(context=context)
        executor.add_node(demo.node)
        live = LiveLine(rec.counts)
        deadline = time.monotonic() + STARTUP_TIMEOUT
        next_line = time.monotonic() + LIVE_PERIOD
        while not stop.requested:
            executor.spin_once(timeout_sec=0.05)
            now = time.monotonic()
            for child in children:
                if not child.alive():
                    raise RuntimeError(f"{child.name} exited with code {child.proc.returncode}:\n"
                                       f"{child.tail()}")
            if t_motion is None:
                if demo.outputs_flowing:
                    demo.start_motion()
                    t_motion = now
                    _say(f"controller running at the sim's rate, armdyn_node outputs arriving; "
                         f"motion starts ({'until Ctrl-C' if args.forever else f'{args.duration:g} s'})")
                    live.rates()
                    next_line = now + LIVE_PERIOD
                elif now > deadline:
                    missing = [k for k in ("joint_states", "joint_torques", "base_wrench",
                                           "manipulability") if rec.counts[k] == 0]
                    raise RuntimeError(f"no {', '.join(missing)} after {STARTUP_TIMEOUT:g} s;\n"
                                       + "\n".join(f"  {c.name} log:\n{c.tail()}" for c in children))
                continue
            if now >= next_line:
                print(live.format(demo.latest["stamp"] - demo.t0, demo.latest), flush=True)
                next_line += LIVE_PERIOD
            if not args.forever and demo.latest["stamp"] - demo.t0 >= args.duration:
                break
        t_end = time.monotonic()
    except KeyboardInterrupt:
        pass
    except (RuntimeError, FileNotFoundError) as exc:
        print(f"[demo] ERROR: {exc}", file=sys.stderr, flush=True)
        code = 1
    finally:
        stop.restore()
        signal.signal(signal.SIGINT, signal.SIG_IGN)   # a Ctrl-C now must not skip the cleanup
        for child in children:
            rc = child.stop()
            if rc not in (0, None):
                _say(f"{child.name} exited with code {rc} (log: {child.log_path})")
        if executor is not None:
            executor.shutdown()
        if demo is not None:
            demo.destroy()
        if context is not None:
            rclpy.try_shutdown(context=context)
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if code != 0 or demo is None or demo.t0 is None:
        if code == 0:
            _say("stopped before the motion started; nothing to plot")
        return code
    elapsed = (t_end or time.monotonic()) - t_motion
    info = {"robot": args.robot, "namespace": namespace,
            "motion_seconds": round(demo.latest["stamp"] - demo.t0, 3),   # the sim's stamps
            "wall_seconds": round(elapsed, 3), "lockstep": not args.real_time,
            "controller": {"law": "computed torque + friction feed-forward (reference velocity)",
                           "kp_per_s2": demo.controller.kp, "kd_per_s": demo.controller.kd},
            "messages_total": dict(rec.counts),
            "controller_compute_median_us": round(1e6 * float(np.median(rec.compute_times)), 1)}
    _say(f"recorded {rec.counts['joint_states']} joint states, {rec.counts['joint_torques']} "
         f"joint torques; writing results ...")
    summary = write_results(rec, bundled, demo.t0, ramp, out, not args.no_plots, info)
    check = summary["node_vs_core_torques"]
    if check.get("matched"):
        _say(f"armdyn_node ~/joint_torques vs the core's M q̈ + C q̇ + G + F on the same states: "
             f"max |Δτ| = {check['max_abs_nm']:.3g} N·m over {check['matched']} messages")
    _say(f"tracking error after the ramp: max {1e3 * (summary['tracking_error_rad']['max_abs_after_ramp'] or 0):.2f} mrad")
    _say(health.verdict(summary["degraded"]) + health.pace(summary))
    for name in summary["files"]:
        _say(f"wrote {out / name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
