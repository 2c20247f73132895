"""``armdyn play``: a trajectory file to a simulated arm, which follows it (the README's flow).

A real armdyn_sim in-process (the UR5e of config/ur5e.yaml, its friction, controller.mode hold,
private namespace) and the installed ``armdyn`` console script in a subprocess.  The reference
is the motion the bundled file samples, computed here in closed form (minimum-jerk legs
between the start pose and the far pose its header names), not read back from the file.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
import yaml
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter, parameter_dict_from_yaml_file
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from armdyn_ros.sim.sim_node import SimNode

ROOT = Path(__file__).resolve().parents[2]
ARMDYN = os.path.join(os.path.dirname(sys.executable), "armdyn")
WAVE = ROOT / "docs" / "examples" / "ur5e_wave.yaml"
FAR = np.array([0.8, -0.7, 0.4, -1.9, -1.2, 0.6])    # the far pose of the file's header
LEG, HOLD = 2.0, 6.0


def start_pose() -> np.ndarray:
    with open(ROOT / "config" / "ur5e.yaml", encoding="utf-8") as handle:
        return np.array(yaml.safe_load(handle)["/**"]["ros__parameters"]["initial_positions"])


def min_jerk(tau: np.ndarray) -> np.ndarray:
    tau = np.clip(tau, 0.0, 1.0)
    return 10 * tau ** 3 - 15 * tau ** 4 + 6 * tau ** 5


def wave_path(samples: int = 20001) -> np.ndarray:
    """Every pose of the motion (out and back), densely: the path the arm must stay on."""
    s = min_jerk(np.linspace(0.0, 1.0, samples))[:, None]
    q0 = start_pose()
    return np.vstack([q0 + (FAR - q0) * s, FAR + (q0 - FAR) * s])


class Sim:
    def __init__(self, context, namespace, **params):
        path = ROOT / "config" / "ur5e.yaml"
        values = [Parameter.from_parameter_msg(m) for m in
                  parameter_dict_from_yaml_file(str(path), use_wildcard=True).values()]
        values = [p for p in values if p.name != "urdf_path"] + [
            Parameter("urdf_path", value=str(ROOT / "config" / "ur5e.urdf")),
            Parameter("publish_rate", value=100.0)] + [
            Parameter(k.replace("__", "."), value=v) for k, v in params.items()]
        self.node = SimNode(context=context, namespace=namespace, parameter_overrides=values)
        self.name = self.node.get_fully_qualified_name()
        self.probe = rclpy.create_node("probe", namespace=namespace, context=context)
        self.states: list[JointState] = []
        self.probe.create_subscription(JointState, "joint_states", self.states.append,
                                       QoSProfile(depth=1000,
                                                  reliability=ReliabilityPolicy.RELIABLE))
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.probe)

    def run(self, *args, timeout: float = 90.0) -> subprocess.CompletedProcess:
        """``armdyn ARGS`` in a subprocess while this process spins the sim."""
        proc = subprocess.Popen([ARMDYN, *map(str, args)], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + timeout
        while proc.poll() is None and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)
        if proc.poll() is None:
            proc.kill()
        out, err = proc.communicate()
        return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.probe.destroy_node()


@pytest.fixture
def sim(context, namespace):
    made = []

    def make(**params):
        made.append(Sim(context, namespace, **params))
        return made[-1]
    yield make
    for s in made:
        s.close()


def test_play_moves_the_sim_along_the_file_and_back(sim):
    s = sim()
    q0 = start_pose()
    proc = s.run("play", WAVE, "--node", s.name, "--wait")
    assert proc.returncode == 0, proc.stderr
    assert "acknowledged" in proc.stdout and "from the last point" in proc.stdout
    q = np.array([m.position for m in s.states])
    # it went out: the far pose reached and held (6 s of it), then back to the start
    at_far = np.abs(q - FAR).max(axis=1) < 1e-3
    stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in s.states])
    assert stamps[at_far].max() - stamps[at_far].min() > 3.0     # held there (6 s in the file)
    np.testing.assert_allclose(q[-1], q0, atol=1e-4)
    # on the path all along, within 3 mrad of it (measured 1.4 mrad: the UR5e's dry friction
    # in the sim, stick-slip where a joint starts or stops; the frictionless two-link arm
    # stays within 0.07 mrad, test_sim_controller)
    path = wave_path()
    moving = ~at_far & (np.abs(q - q0).max(axis=1) > 1e-3)
    assert moving.sum() > 20
    error = max(np.abs(path - row).max(axis=1).min() for row in q[moving])
    print(f"UR5e path error {error * 1e3:.3f} mrad over {moving.sum()} states")
    assert error < 3e-3, error


def test_play_without_a_controller_says_so(sim):
    s = sim(controller__mode="none", command_timeout=0.0)
    proc = s.run("play", WAVE, "--node", s.name, "--wait", "--timeout", "20")
    assert proc.returncode == 1
    assert "did the sim refuse it (controller.mode none" in proc.stderr
    assert s.node.controller.rejected.get("mode") == 1


def test_play_errors(run_armdyn, tmp_path, namespace):
    bad = tmp_path / "bad.yaml"
    bad.write_text("joint_names: [a]\npoints: [{time_from_start: 0.0, effort: [1.0]}]\n")
    proc = run_armdyn("play", bad)
    assert proc.returncode == 2 and "no positions" in proc.stderr
    proc = run_armdyn("play", WAVE, "--node", f"{namespace}/nobody", "--timeout", "2")
    assert proc.returncode == 3
    assert f"no subscription on {namespace}/nobody/joint_trajectory within 2 s" in proc.stderr
