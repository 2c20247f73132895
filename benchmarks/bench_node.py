"""The live path of armdyn_node against the bare rclpy floor, in separate processes (7-DoF Panda).

Run: ``.venv/bin/python benchmarks/bench_node.py [--quick] [--repeats N] [--seconds S]
[--targets T,...] [--phases P,...] [--json out.json]`` (``--targets
floor/events,floor3/events,node/events --phases 1000,closed`` gives the
issue's figures in a few minutes)

Processes: this one is the **driver** (it publishes sensor_msgs/JointState of
the Panda, config/panda.urdf/.yaml, and receives the outputs); the **target**,
started fresh for every run in a unique namespace, is in turn

* ``floor/events`` — the floor: benchmarks/floor_echo.py, a bare rclpy node
  that republishes each joint_states message unchanged (same QoS as the
  node) on an EventsExecutor driven by a ``spin_once(timeout_sec=0.1)`` loop;
* ``floor3/events`` — the same republishing each input as the three
  messages armdyn_node must publish per input (floor_echo.py ``--outputs 3``);
* ``node/events`` — the real ``armdyn_node`` executable with
  ``--params-file config/panda.yaml`` (EventsExecutor, ``spin_live``'s loop
  of ``spin_until_future_complete`` with a 0.1 s timeout), with every live
  output subscribed by the driver: ~/joint_torques, ~/gravity_torques,
  ~/base_wrench, ~/manipulability and ~/manipulability_markers
  (manipulability at its default 10 Hz);
* for the record (1 kHz and closed loop only): ``<floor|node>/<executor>``
  with the SingleThreadedExecutor (``single``) or the MultiThreadedExecutor
  (``multi``, 2 threads), and the EventsExecutor with the other spin loop
  (``+future``: spin_until_future_complete for the floor, ``+once``:
  spin_once for the node) — the node class hosted by this script
  (``--host-node``) where it is not the executable's own setup; and
  ``node/events+nonative``, the executable with ``ARMDYN_NATIVE=0`` (the
  numpy/Python fallbacks instead of the C kernels); ``node/events+estimation``,
  the executable with ``estimation.enabled:=true`` (its ~/external_torques,
  ~/estimated_wrench and ~/collision subscribed too);
* with ``--baseline DIR``: ``node/events@baseline``, the executable with
  ``DIR`` first on PYTHONPATH (its armdyn_ros, e.g. ``git archive HEAD~1 |
  tar -x -C DIR``), for before/after figures taken in the same run.

Phases of a run (after 1.5 s at 500 Hz once the target answers, which
covers its first diagnostics report and lazy imports): open loop at 250,
500, 1000 and 2000 Hz (a 0.3 s warm-up at the rate, then ``--seconds`` s
measured), and a **closed loop** (the next
message is published when the previous output arrives; a message lost for
50 ms is replaced by the next).  Inputs are a smooth 7-joint motion within the
URDF limits (``joint_state_pool``: positions, velocities and efforts (the
motion's rigid-body torques) change every message), serialised once and published as bytes with only the stamp patched, so that the driver's own
cost is small and the same for every target.

Measures per phase:

* ``delivered`` — outputs received / inputs sent, matched by sequence: each
  input's ``header.stamp`` is the wall time (``time.time_ns``) at which it was
  published, unique per message, and every output echoes it
  (~/joint_torques for the node, ~/echo for the floor; the node's gravity and
  wrench outputs are matched too);
* ``latency`` — input stamp → output receipt in the driver's callback
  (µs, p50/p99/max over the matched messages);
* ``cpu_us`` — CPU time of the target process (all threads: utime + stime
  from /proc/<pid>/stat, clock ticks) over the phase / inputs sent (µs per
  message; /proc/<pid>/task/*/schedstat gives the ns-resolution figure
  ``cpu_us_sched`` beside it); includes the target's idle work (timers, DDS);
* closed loop: ``rate_hz`` — round trips completed per second.

CPU placement (unless ``--no-pin``, and on a machine of 2 or more CPUs): the
driver runs on CPU 0 and every target on CPU 1, as a robot driver and the node
would on separate cores.  Unpinned, the closed loop on this 2-vCPU VM is
bimodal (the kernel puts the two processes now on one CPU, now on two; the
rate then differs by 2–5x from one run to the next); pinned, repeats agree.

All processes use a random ROS_DOMAIN_ID unless one is set (``private_domain``).
Each run is bounded in time (a target that is not ready within 40 s fails the
run); every target is stopped with SIGINT and killed after 10 s.  Ratios
node/floor are formed within each repeat (targets alternate, so both see the
same machine state) and their medians over repeats are printed.  Nothing here
asserts: it prints a table (and JSON with ``--json``).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import struct
import subprocess
import sys
import tempfile
import time
import uuid

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)

RATES = (250, 500, 1000, 2000)
CLOSED = "closed"
WARMUP_S = 0.3
STARTUP_WARMUP_S = 1.5   # s at 500 Hz once a target answers, before its first phase
DRAIN_S = 0.5
LOST_AFTER_NS = 50_000_000          # closed loop: re-send after 50 ms without an answer
READY_TIMEOUT_S = 40.0
STOP_TIMEOUT_S = 10.0
CLK_TCK = os.sysconf("SC_CLK_TCK")
PANDA_YAML = os.path.join(ROOT, "config", "panda.yaml")
NODE_EXECUTABLE = os.path.join(os.path.dirname(sys.executable), "armdyn_node")
#: extra outputs the driver subscribes to: suffix -> (type name, stamp echoes the input's)
NODE_EXTRA = {"gravity_torques": ("JointState", True), "base_wrench": ("WrenchStamped", True),
              "manipulability": ("Manipulability", True),
              "manipulability_markers": ("MarkerArray", False)}
FLOOR3_EXTRA = {"echo_gravity": ("JointState", True), "echo_wrench": ("WrenchStamped", True)}
# Targets: name -> (kind, executor, spin loop, phases); "floor3" = floor_echo.py --outputs 3.
ALL_PHASES = (*RATES, CLOSED)
RECORD_PHASES = (1000, CLOSED)
# spin "live" = the armdyn_node executable itself (its spin_live loop)
TARGETS = {
    "floor/events": ("floor", "events", "once", ALL_PHASES),
    "floor3/events": ("floor3", "events", "once", ALL_PHASES),
    "node/events": ("node", "events", "live", ALL_PHASES),
    "floor/events+future": ("floor", "events", "future", RECORD_PHASES),
    "node/events+once": ("node", "events", "once", RECORD_PHASES),
    "floor/single": ("floor", "single", "once", RECORD_PHASES),
    "node/single": ("node", "single", "once", RECORD_PHASES),
    "floor/multi": ("floor", "multi", "once", RECORD_PHASES),
    "node/multi": ("node", "multi", "once", RECORD_PHASES),
    "node/events+nonative": ("node", "events", "live", RECORD_PHASES),
    "node/events+estimation": ("node", "events", "live", RECORD_PHASES),
}
#: environment of a target beyond this process's (``--baseline`` adds node/events@baseline)
TARGET_ENV = {"node/events+nonative": {"ARMDYN_NATIVE": "0"}}
#: parameters of a node target beyond config/panda.yaml, and the extra outputs it subscribes
TARGET_PARAMS = {"node/events+estimation": ["-p", "estimation.enabled:=true"]}
ESTIMATION_EXTRA = {"external_torques": ("JointState", False),
                    "estimated_wrench": ("WrenchStamped", False),
                    "collision": ("CollisionState", False)}
BASELINE = "node/events@baseline"
QUICK_TARGETS = ("floor/events", "floor3/events", "node/events", "floor/single")
#: node target -> the floors it is compared with (the issue's floor first)
FLOOR_OF = {"node/events": ("floor/events", "floor3/events", "floor/events+future"),
            "node/events+nonative": ("floor/events",), BASELINE: ("floor/events",),
            "node/events+estimation": ("floor/events",),
            "node/events+once": ("floor/events",),
            "node/multi": ("floor/multi",), "node/single": ("floor/single",)}


def message_type(name: str):
    """The message class of a type name used in NODE_EXTRA / FLOOR3_EXTRA."""
    if name == "JointState":
        from sensor_msgs.msg import JointState
        return JointState
    if name == "WrenchStamped":
        from geometry_msgs.msg import WrenchStamped
        return WrenchStamped
    if name == "Manipulability":
        from armdyn_interfaces.msg import Manipulability
        return Manipulability
    if name == "CollisionState":
        from armdyn_interfaces.msg import CollisionState
        return CollisionState
    from visualization_msgs.msg import MarkerArray
    return MarkerArray


# ------------------------------------------------------------------ CPU of a process


def cpu_seconds(pid: int) -> tuple[float, float, dict]:
    """(utime + stime from /proc/<pid>/stat, sum of /proc/<pid>/task/*/schedstat) in s,
    and the schedstat seconds per thread kind: "main", "other" (threads named like
    the process: Python threads, e.g. armdyn's services thread) or the thread's
    name without digits (Fast DDS: dds.ev events/timers, dds.shm shared-memory
    receive, dds.udp)."""
    with open(f"/proc/{pid}/stat", encoding="ascii") as handle:
        text = handle.read()
    process = text[text.index("(") + 1:text.rindex(")")]
    fields = text.rsplit(")", 1)[1].split()
    ticks = int(fields[11]) + int(fields[12])   # utime, stime (fields 14 and 15 of stat(5))
    threads: dict[str, float] = {}
    task_dir = f"/proc/{pid}/task"
    for tid in os.listdir(task_dir):
        try:
            with open(f"{task_dir}/{tid}/schedstat", encoding="ascii") as handle:
                ns = int(handle.read().split()[0])
            with open(f"{task_dir}/{tid}/comm", encoding="utf-8") as handle:
                name = handle.read().strip()
            name = ("main" if int(tid) == pid else "other" if name == process
                    else name.rstrip("0123456789."))
        except (FileNotFoundError, ProcessLookupError):
            continue   # a thread that just ended
        threads[name] = threads.get(name, 0.0) + ns * 1e-9
    return ticks / CLK_TCK, sum(threads.values()), threads


# ------------------------------------------------------------------ target processes


def private_domain() -> str:
    """Use a random ROS_DOMAIN_ID (120–230) unless one is set: no other graph's discovery
    traffic reaches the processes measured; started targets inherit it."""
    import random
    return os.environ.setdefault("ROS_DOMAIN_ID", str(random.randint(120, 230)))


def pinned(cpu: int | None):
    """A ``preexec_fn`` that resets SIGINT to its default and, unless None, pins to ``cpu``."""
    def setup():
        signal.signal(signal.SIGINT, signal.SIG_DFL)   # a background shell may have ignored it
        if cpu is not None:
            os.sched_setaffinity(0, {cpu})
    return setup


def pin_cpus(enabled: bool) -> tuple[int | None, int | None]:
    """(driver CPU, target CPU): 0 and 1 when ``enabled`` and there are 2+ CPUs, else None."""
    cpus = sorted(os.sched_getaffinity(0))
    if not enabled or len(cpus) < 2:
        return None, None
    return cpus[0], cpus[1]


class Target:
    """One system under test in its own process and namespace (started in ``__init__``)."""

    def __init__(self, name: str, service: bool = False, cpu: int | None = None):
        kind, executor, spin, self.phases = TARGETS[name]
        self.name, self.kind = name, kind
        self.namespace = f"/bench{os.getpid()}_{uuid.uuid4().hex[:8]}"
        remap = ["-r", f"__ns:={self.namespace}"]
        if kind in ("floor", "floor3"):
            cmd = [sys.executable, os.path.join(HERE, "floor_echo.py"), "--executor", executor,
                   "--spin", spin, "--outputs", "3" if kind == "floor3" else "1",
                   *(["--service"] if service else []), "--ros-args", *remap]
            self.main_topic = f"{self.namespace}/floor/echo"
            extra = FLOOR3_EXTRA if kind == "floor3" else {}
            self.extra = {f"{self.namespace}/floor/{k}": v for k, v in extra.items()}
        else:
            params = ["--params-file", PANDA_YAML, *TARGET_PARAMS.get(name, [])]
            if spin == "live":
                cmd = [NODE_EXECUTABLE, "--ros-args", *params, *remap]   # the real executable
            else:
                cmd = [sys.executable, os.path.abspath(__file__), "--host-node", executor,
                       "--spin", spin, "--ros-args", *params, *remap]
            self.main_topic = f"{self.namespace}/armdyn/joint_torques"
            extra = dict(NODE_EXTRA, **(ESTIMATION_EXTRA if name in TARGET_PARAMS else {}))
            self.extra = {f"{self.namespace}/armdyn/{k}": v for k, v in extra.items()}
        self.extra_topics = tuple(self.extra)
        self.node_name = f"{self.namespace}/{'armdyn' if kind == 'node' else 'floor'}"
        self.input_topic = f"{self.namespace}/joint_states"
        self.log = tempfile.TemporaryFile(mode="w+")
        env = dict(os.environ, **TARGET_ENV.get(name, {}))
        self.proc = subprocess.Popen(
            cmd, cwd=ROOT, env=env, stdout=self.log, stderr=subprocess.STDOUT,
            preexec_fn=pinned(cpu))

    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return self.proc.poll() is None

    def output(self) -> str:
        self.log.seek(0)
        return self.log.read()

    def stop(self) -> int:
        """SIGINT, then kill after STOP_TIMEOUT_S; returns the exit code."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        return self.proc.returncode


def host_node(executor_kind: str, spin: str, argv: list[str]) -> int:
    """Run ArmDynNode (parameters from ``argv``'s --ros-args) on another executor until SIGINT."""
    from armdyn_ros.node.node import ArmDynNode
    from floor_echo import run_node
    return run_node(ArmDynNode, executor_kind, spin, argv)


# ------------------------------------------------------------------ the driver


def joint_state_pool(count: int = 4000) -> list[bytearray]:
    """Serialised Panda JointState messages (stamp 0), one period of a smooth motion.

    Each joint swings about the middle of its range at 0.25 or 0.5 Hz, sampled
    every 1 ms, whole periods in ``count`` samples (so the pool repeats without
    a jump), its speed at most 0.8x the URDF velocity limit and its amplitude
    at most a quarter of its range: a motion the arm can make, with torques
    inside the URDF effort limits.
    """
    import numpy as np
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from bench_core import load_panda
    from armdyn_ros.core import Dynamics
    robot, _ = load_panda()
    lo, hi = robot.lower_limits, robot.upper_limits
    freq = np.where(np.arange(robot.n) % 2, 0.5, 0.25) * (4000 / count)   # Hz
    omega = 2 * np.pi * freq
    amp = np.minimum(0.25 * (hi - lo), 0.8 * robot.velocity_limits / omega)
    t = np.arange(count)[:, None] * 1e-3
    q = 0.5 * (lo + hi) + amp * np.sin(omega * t)
    v = amp * omega * np.cos(omega * t)
    a = -amp * omega * omega * np.sin(omega * t)
    # measured efforts: the motion's torques (rigid body, no friction), as an arm reports them
    effort = Dynamics(robot).inverse_dynamics_batch(q, v, a)
    pool = []
    for i in range(count):
        msg = JointState()
        msg.name = list(robot.joint_names)
        msg.position = q[i].tolist()
        msg.velocity = v[i].tolist()
        msg.effort = effort[i].tolist()
        pool.append(bytearray(serialize_message(msg)))
    return pool


class Record:
    """Send and receive times (ns, wall clock) of one phase, by sequence number."""

    def __init__(self, capacity: int, extra: tuple[str, ...]):
        self.sent = [0] * capacity
        self.received = [0] * capacity
        self.count = 0                       # main outputs matched
        self.next = 0                        # next sequence number to publish
        self.extra = {topic: 0 for topic in extra}
        self.seq_of: dict[int, int] = {}     # stamp (ns) -> sequence

    def complete(self, stamped: tuple[str, ...]) -> bool:
        """Every input published so far has its main output and its ``stamped`` extras."""
        n = self.next
        return self.count >= n and all(self.extra[t] >= n for t in stamped)


class Driver:
    """Publisher of joint_states and receiver of the outputs of one target, on an EventsExecutor."""

    def __init__(self, target: Target, pool: list[bytearray]):
        import rclpy
        from rclpy.experimental import EventsExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        self.target = target
        self.pool = pool
        self.node = rclpy.create_node(f"bench_driver_{uuid.uuid4().hex[:8]}")
        self.executor = EventsExecutor()
        self.executor.add_node(self.node)
        self.pub = self.node.create_publisher(JointState, target.input_topic, QoSProfile(
            depth=100, reliability=ReliabilityPolicy.RELIABLE))
        deep = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(JointState, target.main_topic, self._on_main, deep, raw=True)
        for topic, (kind, stamped) in target.extra.items():
            self.node.create_subscription(message_type(kind), topic, self._counter(topic, stamped),
                                          deep, raw=True)
        self.record = Record(1, target.extra_topics)
        # per-input extras (manipulability is stamped but rate-limited)
        self.stamped = tuple(t for t, (_, s) in target.extra.items()
                             if s and not t.endswith("/manipulability"))
        self.closed = False
        self.last_publish_ns = 0

    def close(self) -> None:
        self.executor.remove_node(self.node)
        self.executor.shutdown()
        self.node.destroy_node()

    # ---------------------------------------------------------------- messages
    def publish(self) -> None:
        rec = self.record
        k = rec.next
        buf = self.pool[k % len(self.pool)]
        stamp = time.time_ns()
        struct.pack_into("<iI", buf, 4, *divmod(stamp, 1_000_000_000))
        self.pub.publish(bytes(buf))
        rec.sent[k] = stamp
        rec.seq_of[stamp] = k
        rec.next = k + 1
        self.last_publish_ns = time.perf_counter_ns()

    def _on_main(self, data: bytes) -> None:
        now = time.time_ns()
        rec = self.record
        sec, nsec = struct.unpack_from("<iI", data, 4)
        k = rec.seq_of.get(sec * 1_000_000_000 + nsec)
        if k is None or rec.received[k]:
            return
        rec.received[k] = now
        rec.count += 1
        if self.closed and k == rec.next - 1 and rec.next < len(rec.sent):
            self.publish()

    def _counter(self, topic: str, stamped: bool):
        def count(data: bytes) -> None:
            rec = self.record
            if stamped:
                sec, nsec = struct.unpack_from("<iI", data, 4)
                if sec * 1_000_000_000 + nsec not in rec.seq_of:
                    return
            rec.extra[topic] += 1
        return count

    # ---------------------------------------------------------------- waiting
    def spin_for(self, seconds: float, until=lambda: False) -> bool:
        end = time.perf_counter() + seconds
        while not until():
            left = end - time.perf_counter()
            if left <= 0.0:
                return until()
            self.executor.spin_once(timeout_sec=min(left, 0.01))
        return True

    def wait_ready(self) -> None:
        """Until the target has matched every topic and answers (``RuntimeError`` if not)."""
        node, target = self.node, self.target
        topics = (target.main_topic, *target.extra_topics)
        deadline = time.perf_counter() + READY_TIMEOUT_S

        def matched():
            return (self.pub.get_subscription_count() >= 1
                    and all(node.count_publishers(t) >= 1 for t in topics))
        while not matched():
            if time.perf_counter() > deadline or not target.alive():
                raise RuntimeError(f"{target.name} not ready:\n{target.output()[-2000:]}")
            self.spin_for(0.05)
        self.record = Record(100_000, target.extra_topics)
        while self.record.count == 0:
            if time.perf_counter() > deadline or not target.alive():
                raise RuntimeError(f"{target.name} does not answer:\n{target.output()[-2000:]}")
            self.publish()
            self.spin_for(0.02, lambda: self.record.count > 0)

    # ---------------------------------------------------------------- phases
    def open_loop(self, rate: float, seconds: float) -> Record:
        n = max(1, int(round(rate * seconds)))
        rec = self.record = Record(n, self.target.extra_topics)
        period = 1e9 / rate
        spin = self.executor.spin_once
        clock = time.perf_counter_ns
        start = clock() + 1_000_000
        for k in range(n):
            due = start + int(k * period)
            now = clock()
            while now < due:
                spin(timeout_sec=(due - now) * 1e-9)
                now = clock()
            self.publish()
        rec.elapsed = (clock() - start) * 1e-9
        self.spin_for(DRAIN_S, lambda: rec.complete(self.stamped))
        return rec

    def closed_loop(self, seconds: float) -> Record:
        rec = self.record = Record(int(seconds * 50_000) + 1, self.target.extra_topics)
        clock = time.perf_counter_ns
        spin = self.executor.spin_once
        self.closed = True
        start = clock()
        end = start + int(seconds * 1e9)
        self.publish()
        while clock() < end and rec.next < len(rec.sent):
            spin(timeout_sec=0.005)
            if clock() - self.last_publish_ns > LOST_AFTER_NS:
                self.publish()
        self.closed = False
        rec.elapsed = (clock() - start) * 1e-9
        self.spin_for(DRAIN_S, lambda: rec.complete(self.stamped))
        return rec

    def phase(self, phase, seconds: float) -> dict:
        """Warm up, measure one phase, return its figures."""
        pid = self.target.pid
        if phase == CLOSED:
            self.closed_loop(WARMUP_S)
            cpu0 = cpu_seconds(pid)
            rec = self.closed_loop(seconds)
        else:
            self.open_loop(phase, WARMUP_S)
            cpu0 = cpu_seconds(pid)
            rec = self.open_loop(phase, seconds)
        cpu1 = cpu_seconds(pid)
        return summarise(rec, cpu0, cpu1)


def percentile(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(q / 100.0 * (len(ordered) - 1))))]


def summarise(rec: Record, cpu0, cpu1) -> dict:
    sent = rec.next
    latency = [(r - s) * 1e-3 for s, r in zip(rec.sent[:sent], rec.received[:sent]) if r]
    out = {
        "sent": sent, "received": rec.count, "delivered": rec.count / sent if sent else 0.0,
        "publish_rate_hz": sent / rec.elapsed if rec.elapsed else 0.0,
        "latency_p50_us": percentile(latency, 50), "latency_p99_us": percentile(latency, 99),
        "latency_max_us": max(latency) if latency else float("nan"),
        "cpu_us": (cpu1[0] - cpu0[0]) / sent * 1e6 if sent else float("nan"),
        "cpu_us_sched": (cpu1[1] - cpu0[1]) / sent * 1e6 if sent else float("nan"),
        "rate_hz": rec.count / rec.elapsed if rec.elapsed else 0.0,
    }
    for topic, count in rec.extra.items():
        out[f"delivered.{topic.rsplit('/', 1)[1]}"] = count / sent if sent else 0.0
    for name, seconds in cpu1[2].items():   # where the CPU time goes, by thread
        out[f"cpu_us.{name}"] = (seconds - cpu0[2].get(name, 0.0)) / sent * 1e6 if sent else 0.0
    return out


# ------------------------------------------------------------------ running and reporting


PY_SPY = os.path.join(os.path.dirname(sys.executable), "py-spy")


#: (part of a py-spy frame, group): the first match names a sample's group (own frame first)
PROFILE_GROUPS = (
    ("Publisher.publish", "rclpy publish (C: rcl/rmw, Fast DDS write, SHM)"),
    ("_publish_outputs", "rclpy publish (C: rcl/rmw, Fast DDS write, SHM)"),
    ("spin_live", "executor: take, deserialise, dispatch (C++)"),
    ("spin_loop", "executor: take, deserialise, dispatch (C++)"),
    ("markers.py", "manipulability + markers (10 Hz)"),
    ("manipulability", "manipulability + markers (10 Hz)"),
    ("armdyn_ros/core/", "armdyn core: pinocchio + numpy glue"),
    ("armdyn_ros/wire/messages.py", "armdyn conversions (read bytes, patch templates)"),
    ("armdyn_ros/wire/live_io.py", "armdyn conversions (read bytes, patch templates)"),
    ("armdyn_ros/node/diagnostics.py", "armdyn diagnostics"),
    ("armdyn_ros/node/node.py", "armdyn node callback"),
    ("numpy/", "numpy Python wrappers"),
    ("rclpy/", "rclpy other (Python)"),
)


def profile_summary(path: str, top: int = 12) -> dict:
    """Own time (%) by group (PROFILE_GROUPS) and of the top frames in a py-spy raw file."""
    own: dict[str, int] = {}
    groups: dict[str, int] = {}
    total = 0
    with open(path, encoding="utf-8") as handle:
        for line in handle:
            stack, _, count = line.rstrip().rpartition(" ")
            frames = stack.split(";")
            n = int(count)
            own[frames[-1]] = own.get(frames[-1], 0) + n
            group = next((g for frame in reversed(frames) for key, g in PROFILE_GROUPS
                          if key in frame), "other")
            groups[group] = groups.get(group, 0) + n
            total += n
    total = max(total, 1)
    return {"samples": total,
            "groups": sorted(((100.0 * n / total, g) for g, n in groups.items()), reverse=True),
            "frames": sorted(((100.0 * n / total, f) for f, n in own.items()), reverse=True)[:top]}


def run_target(name: str, seconds: float, pool, cpu: int | None = None,
               profile: bool = False, phases=None) -> dict:
    """Start ``name`` (on ``cpu``), run its phases, stop it: {phase: figures} (plus 'exit_code').

    ``profile``: py-spy (if installed in the venv) samples, at 250 Hz, the
    target's thread that holds the GIL during the 1 kHz phase (``--gil``: the
    Python work, not the waits); the summary goes to ``results["profile_1000"]``.
    """
    target = Target(name, cpu=cpu)
    driver = None
    results: dict = {}
    try:
        driver = Driver(target, pool)
        driver.wait_ready()
        driver.open_loop(500, STARTUP_WARMUP_S)   # first diagnostics report, lazy imports, caches
        idle0 = cpu_seconds(target.pid)
        driver.spin_for(0.5)
        results["idle_cpu_ms_per_s"] = (cpu_seconds(target.pid)[1] - idle0[1]) / 0.5 * 1e3
        for phase in phases or target.phases:
            spy = None
            if profile and phase == 1000 and os.path.exists(PY_SPY):
                out = tempfile.NamedTemporaryFile(suffix=".txt", delete=False).name
                spy = subprocess.Popen(
                    [PY_SPY, "record", "--pid", str(target.pid), "--rate", "250", "--gil",
                     "--duration", str(max(1, int(seconds))), "--format", "raw", "-o", out],
                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            results[str(phase)] = driver.phase(phase, seconds)
            if spy is not None:
                try:
                    spy.wait(timeout=30)
                    results["profile_1000"] = profile_summary(out)
                except (subprocess.TimeoutExpired, OSError, ValueError):
                    spy.kill()
                finally:
                    os.unlink(out)
    finally:
        if driver is not None:
            driver.close()
        results["exit_code"] = target.stop()
    return results


def run(targets, repeats: int, seconds: float, pin: bool = True, profile: bool = False,
        log=print, phases=None) -> dict:
    """All targets ``repeats`` times, alternating; medians and node/floor ratios.

    ``phases``: only these (of ``ALL_PHASES``) where a target has them; None = all.
    """
    import rclpy
    driver_cpu, target_cpu = pin_cpus(pin)
    before = os.sched_getaffinity(0)
    if driver_cpu is not None:
        os.sched_setaffinity(0, {driver_cpu})   # before rclpy starts its threads
    private_domain()
    profiles: dict = {}
    rclpy.init()
    try:
        pool = joint_state_pool()
        runs = {name: [] for name in targets}
        for r in range(repeats):
            for name in targets:
                log(f"  bench_node: repeat {r + 1}/{repeats}, {name} ...")
                wanted = [p for p in TARGETS[name][3] if phases is None or p in phases]
                runs[name].append(run_target(name, seconds, pool, target_cpu, phases=wanted))
        for name in (t for t in ("floor3/events", "node/events") if profile and t in targets):
            log(f"  bench_node: {name} at 1 kHz under py-spy (not in the figures) ...")
            profiles[name] = run_target(name, max(seconds, 4.0), pool, target_cpu, True, (1000,)).get(
                "profile_1000")
    finally:
        rclpy.try_shutdown()
        os.sched_setaffinity(0, before)
    profiles = {name: prof for name, prof in profiles.items() if prof}
    return {"runs": runs, "median": medians(runs), "ratios": ratios(runs), "profiles": profiles,
            "repeats": repeats, "seconds_per_phase": seconds,
            "cpus": {"driver": driver_cpu, "target": target_cpu}}


def medians(runs: dict) -> dict:
    out = {}
    for name, reps in runs.items():
        out[name] = {}
        for phase in (str(p) for p in TARGETS[name][3] if all(str(p) in rep for rep in reps)):
            keys = set.intersection(*(set(rep[phase]) for rep in reps))
            out[name][phase] = {k: statistics.median(rep[phase][k] for rep in reps)
                                for k in sorted(keys)}
        out[name]["idle_cpu_ms_per_s"] = statistics.median(rep["idle_cpu_ms_per_s"] for rep in reps)
    return out


def ratios(runs: dict) -> dict:
    """Per repeat node/floor (latency, CPU, closed-loop rate), then the median over repeats."""
    pairs = [(node, floor) for node, floors in FLOOR_OF.items() for floor in floors
             if node in runs and floor in runs]
    out = {}
    for node, floor in pairs:
        key = out[f"{node} / {floor}"] = {}
        for phase in (str(p) for p in TARGETS[node][3] if p in TARGETS[floor][3]
                      and all(str(p) in rep for rep in (*runs[node], *runs[floor]))):
            per = {"latency_p50": [], "latency_p99": [], "cpu": [], "cpu_minus_floor_us": [],
                   "rate": [], "delivered_minus_floor": []}
            for a, b in zip(runs[node], runs[floor]):
                x, f = a[phase], b[phase]
                per["latency_p50"].append(x["latency_p50_us"] / f["latency_p50_us"])
                per["latency_p99"].append(x["latency_p99_us"] / f["latency_p99_us"])
                per["cpu"].append(x["cpu_us"] / f["cpu_us"])
                per["cpu_minus_floor_us"].append(x["cpu_us"] - f["cpu_us"])
                per["rate"].append(x["rate_hz"] / f["rate_hz"])
                per["delivered_minus_floor"].append(x["delivered"] - f["delivered"])
            key[phase] = {k: statistics.median(v) for k, v in per.items()}
            key[phase]["range"] = {k: (min(v), max(v)) for k, v in per.items()}
    return out


def table(result: dict) -> str:
    """The figures as a text table (medians over repeats)."""
    lines = [f"{'target':<22}{'phase':>7}{'sent':>7}{'deliv%':>8}{'p50us':>8}{'p99us':>8}"
             f"{'maxus':>8}{'cpu us':>8}{'sched':>8}{'rateHz':>8}"]
    for name, phases in result["median"].items():
        for phase, m in phases.items():
            if not isinstance(m, dict):
                continue
            lines.append(
                f"{name:<22}{phase:>7}{m['sent']:>7.0f}{100 * m['delivered']:>8.2f}"
                f"{m['latency_p50_us']:>8.0f}{m['latency_p99_us']:>8.0f}{m['latency_max_us']:>8.0f}"
                f"{m['cpu_us']:>8.1f}{m['cpu_us_sched']:>8.1f}{m['rate_hz']:>8.0f}")
    lines.append("")
    lines.append("CPU per message at 1 kHz by thread (µs; main = the Python thread that spins "
                 "the executor), idle CPU (ms/s):")
    for name, phases in result["median"].items():
        m = phases.get("1000")
        if m:
            parts = ", ".join(f"{k.split('.', 1)[1]} {v:.0f}" for k, v in m.items()
                              if k.startswith("cpu_us.") and v >= 1.0)
            lines.append(f"  {name:<22}{parts}; idle {phases['idle_cpu_ms_per_s']:.1f}")
    lines.append("")
    lines.append(f"{'ratio node / floor':<36}{'phase':>7}{'p50':>8}{'p99':>8}{'cpu':>8}"
                 f"{'cpu-fl':>8}{'rate':>8}{'dDeliv%':>8}")
    for name, phases in result["ratios"].items():
        for phase, q in phases.items():
            lines.append(f"{name:<36}{phase:>7}{q['latency_p50']:>8.2f}{q['latency_p99']:>8.2f}"
                         f"{q['cpu']:>8.2f}{q['cpu_minus_floor_us']:>8.1f}{q['rate']:>8.2f}"
                         f"{100 * q['delivered_minus_floor']:>8.2f}")
    if result.get("repeats", 1) > 1:
        lines.append("")
        lines.append("ranges over repeats (min..max) of the ratios above:")
        for name, phases in result["ratios"].items():
            for phase, q in phases.items():
                r = q["range"]
                lines.append(f"  {name:<34}{phase:>7}  p50 {r['latency_p50'][0]:.2f}..{r['latency_p50'][1]:.2f}"
                             f"  p99 {r['latency_p99'][0]:.2f}..{r['latency_p99'][1]:.2f}"
                             f"  cpu-fl {r['cpu_minus_floor_us'][0]:.0f}..{r['cpu_minus_floor_us'][1]:.0f}"
                             f"  rate {r['rate'][0]:.2f}..{r['rate'][1]:.2f}")
    return "\n".join(lines)


def main(argv=None) -> int:
    argv = sys.argv if argv is None else argv
    if "--host-node" in argv:   # internal: this script as a target process
        i = argv.index("--host-node")
        spin = argv[argv.index("--spin") + 1] if "--spin" in argv else "once"
        return host_node(argv[i + 1], spin, argv)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="one repeat of 1.5 s phases, main targets only (~1 min)")
    parser.add_argument("--repeats", type=int, help="repeats of every target (default 3)")
    parser.add_argument("--seconds", type=float, help="measured seconds per phase (default 3)")
    parser.add_argument("--targets", help=f"comma-separated subset of {', '.join(TARGETS)}")
    parser.add_argument("--profile", action="store_true",
                        help="then py-spy floor3/events and node/events at 1 kHz (extra runs)")
    parser.add_argument("--no-pin", action="store_true",
                        help="leave CPU placement to the kernel (see the module doc)")
    parser.add_argument("--phases", help="comma-separated subset of 250, 500, 1000, 2000, closed "
                        "(default all; e.g. 1000,closed for the issue's figures)")
    parser.add_argument("--baseline", metavar="DIR",
                        help="also run the node from the source tree DIR (armdyn_ros/ on "
                        "PYTHONPATH, e.g. a `git archive` of an earlier commit) as target "
                        f"{BASELINE}, alternating with the others (A/B in one run)")
    parser.add_argument("--json", metavar="PATH", help="also write the figures as JSON")
    args = parser.parse_args(argv[1:])
    repeats = args.repeats or (1 if args.quick else 3)
    seconds = args.seconds or (1.5 if args.quick else 3.0)
    targets = (args.targets.split(",") if args.targets
               else QUICK_TARGETS if args.quick else tuple(TARGETS))
    if args.baseline:
        if not os.path.isdir(os.path.join(args.baseline, "armdyn_ros")):
            parser.error(f"--baseline {args.baseline}: no armdyn_ros/ in it")
        TARGETS[BASELINE] = TARGETS["node/events"]
        TARGET_ENV[BASELINE] = {"PYTHONPATH": os.path.abspath(args.baseline)}
        targets = (*targets, BASELINE)
    unknown = [t for t in targets if t not in TARGETS]
    if unknown:
        parser.error(f"unknown targets {unknown}; choose from {list(TARGETS)}")
    phases = None
    if args.phases:
        names = {str(p): p for p in ALL_PHASES}
        bad = [p for p in args.phases.split(",") if p not in names]
        if bad:
            parser.error(f"unknown phases {bad}; choose from {list(names)}")
        phases = [names[p] for p in args.phases.split(",")]
    result = run(targets, repeats, seconds, pin=not args.no_pin, profile=args.profile,
                 phases=phases)
    print(f"bench_node: Panda 7-DoF, {repeats} repeat(s), {seconds:g} s per phase; "
          "medians over repeats; cpu = target process CPU per input message (stat ticks; "
          "sched = schedstat ns)")
    print(table(result))
    for name, prof in result["profiles"].items():
        print(f"\npy-spy --gil, {name} at 1 kHz ({prof['samples']} samples of the thread "
              "holding the GIL; native code counts to its Python caller):")
        for share, group in prof["groups"]:
            print(f"  {share:5.1f} %  {group}")
        print("  top frames:")
        for share, frame in prof["frames"]:
            print(f"  {share:5.1f} %  {frame}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump(result, handle, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
