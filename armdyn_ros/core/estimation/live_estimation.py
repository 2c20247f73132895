"""The per-message contact estimation behind the node's ``estimation.*`` outputs (ROS-free).

For each joint state (model order, SI, stamp in s) that carries efforts:

* τ_meas = scale·effort + offset (``MeasuredEffort``);
* r ≈ τ_ext from the ``MomentumObserver``, and the ``CollisionDetector`` on
  every message (a collision is never missed by the rate limit);
* when outputs are due (``max_rate_hz`` on the stamps, as the manipulability's
  rate; 0 = every message): the wrench at ``frame`` (``estimate_wrench``).

A message without efforts (``joint_states.effort`` empty) is skipped with a
reason and resets the observer, so the next message with efforts restarts it
without a spike.  A message whose efforts are short or not finite raises
``ValueError`` naming the field and leaves the observer's state unchanged (the
node counts and logs it once; its other outputs carry on).  The last
``buffer_seconds`` of accepted samples are kept for ``~/identify_payload``
without samples (``SampleBuffer``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..dynamics.rigid_body import Dynamics
from .observer import CollisionDetector, MeasuredEffort, MomentumObserver, estimate_wrench


@dataclass
class EstimationSettings:
    """The ``estimation.*`` parameters in core form (per-joint arrays in model order)."""

    gain: float = 50.0                 # 1/s
    frame: str | None = None           # None = tip
    damping: float = 0.01              # DLS damping of the wrench
    max_rate_hz: float = 100.0         # outputs due at most this often (stamps); 0 = always
    thresholds: np.ndarray | None = None   # N·m or N per joint, 0 = off; None = all off
    effort_scale: np.ndarray | float = 1.0
    effort_offset: np.ndarray | float = 0.0
    release: float = 0.8               # hysteresis: release below release·threshold
    buffer_seconds: float = 10.0       # samples kept for identify_payload
    max_gap: float = 0.1               # s, the observer's reset gap


class SampleBuffer:
    """The last ``seconds`` of (t, q, q̇, τ_meas) samples, oldest first (a ring of arrays)."""

    def __init__(self, n: int, seconds: float, capacity: int = 20_000):
        seconds = float(seconds)
        if not (math.isfinite(seconds) and seconds >= 0.0):
            raise ValueError(f"buffer_seconds: must be finite and >= 0, got {seconds}")
        self.n, self.seconds, self.capacity = n, seconds, int(capacity)
        self._t = np.zeros(self.capacity)
        self._data = np.zeros((self.capacity, 3, n))
        self._next = 0
        self._count = 0

    def __len__(self) -> int:
        return self._count

    def clear(self) -> None:
        self._next = self._count = 0

    def append(self, t: float, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> None:
        i = self._next
        self._t[i] = t
        row = self._data[i]
        row[0], row[1], row[2] = q, qd, tau
        self._next = (i + 1) % self.capacity
        self._count = min(self._count + 1, self.capacity)

    def recent(self, duration: float | None = None) -> tuple[np.ndarray, ...]:
        """(t (k,), q, q̇, τ_meas (k, n)) of the samples within ``duration`` s of the newest
        (None = the buffer's ``seconds``), oldest first; new arrays."""
        span = self.seconds if duration is None else float(duration)
        if not (math.isfinite(span) and span >= 0.0):
            raise ValueError(f"duration: must be finite and >= 0 (s), got {duration}")
        order = (np.arange(self._count) + self._next - self._count) % self.capacity
        t = self._t[order]
        if t.size:
            order = order[t >= t[-1] - span]
        data = self._data[order]
        return self._t[order], data[:, 0].copy(), data[:, 1].copy(), data[:, 2].copy()


@dataclass
class EstimationOutputs:
    """The state after the last message (arrays owned here; copy to keep)."""

    external_torques: np.ndarray       # r (n,), the observer's buffer
    wrench: np.ndarray = field(default_factory=lambda: np.zeros(6))   # at frame, last due
    detected: bool = False
    over_threshold: list = field(default_factory=list)   # joint names
    detection_changed: bool = False    # detected flipped at the last message
    skipped: str = ""                  # why the last message gave no estimate ("" = it did)


class LiveEstimation:
    """Effort conversion, observer, detector and wrench for one ``Dynamics`` (one thread)."""

    def __init__(self, dynamics: Dynamics, settings: EstimationSettings | None = None):
        self.dynamics = dynamics
        self.robot = dynamics.robot
        self.configure(settings or EstimationSettings())

    def configure(self, settings: EstimationSettings) -> None:
        """Take new settings (validated; ``ValueError`` naming the parameter); resets."""
        n, names = self.robot.n, self.robot.joint_names
        measured = MeasuredEffort(settings.effort_scale, settings.effort_offset, n=n)
        thresholds = np.zeros(n) if settings.thresholds is None else settings.thresholds
        detector = CollisionDetector(thresholds, settings.release, names)
        observer = MomentumObserver(self.dynamics, settings.gain, settings.max_gap)
        if settings.frame is not None:
            self.robot.frame_id(settings.frame, "estimation.frame")
        estimate_wrench(self.dynamics, np.zeros(n), np.zeros(n), settings.frame,
                        settings.damping)                  # checks the damping
        rate = float(settings.max_rate_hz)
        if not (math.isfinite(rate) and rate >= 0.0):
            raise ValueError(f"estimation.max_rate_hz: must be finite and >= 0, got {rate}")
        self.buffer = SampleBuffer(n, settings.buffer_seconds)
        self.settings, self.measured, self.detector, self.observer = (
            settings, measured, detector, observer)
        self.period = 1.0 / rate if rate > 0.0 else 0.0
        self._keep = self.buffer.seconds > 0.0
        self._detect = detector.active
        self._last_due: float | None = None
        self.outputs = EstimationOutputs(observer.residual)

    def refresh(self) -> None:
        """After ``Dynamics.configure`` (payload, gravity, friction): the observer restarts."""
        self.observer.refresh()

    def update(self, t: float, q: np.ndarray, qd: np.ndarray, effort) -> bool:
        """One joint state; True when the outputs are due (publish them), False otherwise.

        ``effort`` None or empty: skipped (``outputs.skipped`` says why), the
        observer restarts at the next message with efforts.
        """
        out = self.outputs
        if effort is None or len(effort) == 0:
            self.observer.reset()
            out.skipped = "joint_states has no effort"
            out.detection_changed = False
            return False
        tau = effort if self.measured.is_identity else self.measured.torques(effort)
        r = self.observer.update(t, q, qd, tau)          # checks the efforts (size, NaN)
        if self._keep:
            self.buffer.append(t, q, qd, tau)
        if self._detect:
            detected, over = self.detector.update_finite(r)
            out.detection_changed = detected != out.detected
            out.detected = detected
            if detected or over.size != len(out.over_threshold):
                names = self.robot.joint_names
                out.over_threshold = [names[i] for i in over]
        out.skipped = ""
        last = self._last_due
        if last is None or t < last or t - last >= self.period - 1e-9:
            self._last_due = t
            out.wrench = estimate_wrench(self.dynamics, q, r, self.settings.frame,
                                         self.settings.damping)
            return True
        return False
