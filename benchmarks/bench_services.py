"""armdyn_node's services against the core in-process and a bare rclpy echo service (7-DoF Panda).

Run: ``.venv/bin/python benchmarks/bench_services.py [--quick] [--calls N] [--sizes K ...]
[--no-simulate] [--json out.json]``

``~/inverse_dynamics`` round trips (request sent → response received, in
this client process, EventsExecutor) for trajectories of 100, 1,000 and
10,000 points (positions, velocities and accelerations of a smooth Panda
trajectory, config/panda.yaml) to:

* ``node`` — the real ``armdyn_node`` executable (its own process and
  namespace);
* ``arrays`` — the same node's ``~/inverse_dynamics_arrays`` called with
  ``armdyn_ros.client.InverseDynamicsClient`` (numpy arrays in and out, flat
  ``float64[]`` fields that rclpy converts through the buffer protocol);
* ``echo`` — benchmarks/floor_echo.py ``--service``: an InverseDynamics
  service of the same type that answers a same-sized response (the points
  echoed, ``effort`` = positions) without computing: the pure cost of rclpy's
  Python message conversion, transport and executor;

next to, in this process:

* ``core`` — ``Dynamics.inverse_dynamics_batch`` on the same arrays (the
  computation the service does);
* ``handler`` — the node's own service handler
  (``DynamicsServices.inverse_dynamics``: validation, arrays from the
  points, the batch, the effort check, the response built from the request's
  points) on an already deserialised request;
* ``serialize``/``deserialize`` of the request and of the node's response
  (``rclpy.serialization``), the conversions every round trip pays twice.

``~/forward_simulate`` of 1 s and 10 s (stick_slip with the Panda's
friction, gravity compensated, efforts of benchmarks/bench_simulation.py
held at 1 kHz, output every 1 ms step) to the node, next to the core
``Simulator.run`` of the same request in-process; the first call (which
starts the node's simulation worker process) is not counted.

Both target processes run side by side, and for each size the figures are
measured call by call in turn (node, echo, core, the (de)serialisations,
handler; then again), so that all share the machine's state.  Figures:
medians over ``--calls`` rounds (ms) and their ratios.  Every target process
is stopped with SIGINT (killed after 10 s).  Nothing here
asserts: it prints a table (and JSON with ``--json``).
"""

from __future__ import annotations

import argparse
import array
import json
import os
import statistics
import sys
import time
import uuid

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from bench_node import PANDA_YAML, Target, private_domain  # noqa: E402

SIZES = (100, 1_000, 10_000)
SIM_SECONDS = (1.0, 10.0)
CALL_TIMEOUT_S = 120.0


# ------------------------------------------------------------------ requests


def id_request(robot, q, v, a):
    """An InverseDynamics request of the (k, n) arrays, points 1 ms apart."""
    from armdyn_interfaces.srv import InverseDynamics
    from trajectory_msgs.msg import JointTrajectoryPoint
    request = InverseDynamics.Request()
    request.trajectory.joint_names = list(robot.joint_names)
    points = []
    for i in range(q.shape[0]):
        p = JointTrajectoryPoint()
        p.positions = array.array("d", q[i].tobytes())
        p.velocities = array.array("d", v[i].tobytes())
        p.accelerations = array.array("d", a[i].tobytes())
        p.time_from_start.sec, p.time_from_start.nanosec = divmod(i * 1_000_000, 1_000_000_000)
        points.append(p)
    request.trajectory.points = points
    return request


def sim_request(robot, seconds: float):
    """(ForwardSimulate request, the same core SimulationRequest) for ``seconds`` s."""
    from armdyn_interfaces.srv import ForwardSimulate
    from trajectory_msgs.msg import JointTrajectoryPoint

    import bench_simulation
    core_dyn = bench_simulation.load_panda()
    core = bench_simulation.request(core_dyn, "stick_slip", True, seconds, 0.0, compensate=True)
    msg = ForwardSimulate.Request()
    msg.initial_state.name = list(robot.joint_names)
    msg.initial_state.position = core.positions.tolist()
    msg.effort_input.joint_names = list(robot.joint_names)
    points = []
    for t, row in zip(core.efforts.times, core.efforts.efforts):
        p = JointTrajectoryPoint()
        p.effort = array.array("d", row.tobytes())
        ns = int(round(t * 1e9))
        p.time_from_start.sec, p.time_from_start.nanosec = divmod(ns, 1_000_000_000)
        points.append(p)
    msg.effort_input.points = points
    msg.duration.sec = int(seconds)
    msg.time_step = core.time_step
    msg.integrator = core.integrator
    msg.include_friction = True
    msg.gravity_compensation = True
    msg.output_rate = 0.0
    return msg, core, core_dyn


# ------------------------------------------------------------------ client side


class Client:
    """Service clients of one target process, spun on an EventsExecutor."""

    def __init__(self, target: Target):
        import rclpy
        from rclpy.experimental import EventsExecutor
        self.target = target
        self.node = rclpy.create_node(f"bench_client_{uuid.uuid4().hex[:8]}")
        self.executor = EventsExecutor()
        self.executor.add_node(self.node)
        self.clients = {}

    def client(self, srv_type, suffix: str):
        if suffix not in self.clients:
            client = self.node.create_client(srv_type, f"{self.target.node_name}/{suffix}")
            deadline = time.perf_counter() + 40.0
            while not client.service_is_ready():
                if time.perf_counter() > deadline or not self.target.alive():
                    raise RuntimeError(f"{self.target.name}: no service {suffix}:\n"
                                       f"{self.target.output()[-2000:]}")
                self.executor.spin_once(timeout_sec=0.05)
            self.clients[suffix] = client
        return self.clients[suffix]

    def arrays_client(self, suffix: str):
        """An ``InverseDynamicsClient`` of the target's ``suffix`` service, once ready."""
        from armdyn_ros.client import InverseDynamicsClient
        key = ("arrays", suffix)
        if key not in self.clients:
            client = InverseDynamicsClient(self.node, f"{self.target.node_name}/{suffix}")
            deadline = time.perf_counter() + 40.0
            while not client.client.service_is_ready():
                if time.perf_counter() > deadline or not self.target.alive():
                    raise RuntimeError(f"{self.target.name}: no service {suffix} (numpy client)")
                self.executor.spin_once(timeout_sec=0.05)
            self.clients[key] = client
        return self.clients[key]

    def arrays_call(self, suffix: str, names, q, v, a):
        """torques (k, n) from the numpy client (``RuntimeError`` on timeout or success false)."""
        result = self.arrays_client(suffix).call(names, q, v, a, executor=self.executor,
                                                 timeout_sec=CALL_TIMEOUT_S)
        if not result.success:
            raise RuntimeError(f"{self.target.name}: {suffix} failed: {result.message}")
        return result.torques

    def call(self, srv_type, suffix: str, request):
        """The response (``RuntimeError`` on timeout or success false)."""
        future = self.client(srv_type, suffix).call_async(request)
        self.executor.spin_until_future_complete(future, timeout_sec=CALL_TIMEOUT_S)
        if not future.done():
            raise RuntimeError(f"{self.target.name}: {suffix} timed out")
        response = future.result()
        if not response.success:
            raise RuntimeError(f"{self.target.name}: {suffix} failed: {response.message}")
        return response

    def close(self) -> None:
        self.executor.remove_node(self.node)
        self.executor.shutdown()
        self.node.destroy_node()


# ------------------------------------------------------------------ in-process parts


def handler_host():
    """An in-process ArmDynNode (own context, Panda) whose service handler is timed directly."""
    import rclpy

    from armdyn_ros.node.node import ArmDynNode
    context = rclpy.Context()
    rclpy.init(context=context, args=["--ros-args", "--params-file", PANDA_YAML])
    node = ArmDynNode(context=context, namespace=f"/bench{os.getpid()}_{uuid.uuid4().hex[:8]}")
    return context, node


def timed(run) -> float:
    """Wall time (ms) of one call of ``run()``."""
    start = time.perf_counter()
    run()
    return (time.perf_counter() - start) * 1e3


def run(calls: int, sim_calls: int, sizes=SIZES, sim_seconds=SIM_SECONDS, log=print) -> dict:
    """Both targets up at once; every figure of a size measured call by call in turn."""
    import numpy as np
    import rclpy
    from armdyn_interfaces.srv import ForwardSimulate, InverseDynamics
    from rclpy.serialization import deserialize_message, serialize_message

    from armdyn_ros.core.simulation.simulator import Simulator
    from bench_core import load_panda, trajectory

    private_domain()
    rclpy.init()
    context = host = None
    targets, clients = [], {}
    try:
        robot, dyn = load_panda()
        for key, name in (("echo", "floor/events"), ("node", "node/events")):
            targets.append(Target(name, service=True))
            clients[key] = Client(targets[-1])
        context, host = handler_host()
        services, snapshot = host.services_host.services, host.snapshot()
        out = {"inverse_dynamics": {}, "forward_simulate": {}}
        for k in sizes:
            log(f"  bench_services: inverse_dynamics, {k:,} points ...")
            q, v = trajectory(robot, k, 1e-3, seed=5)
            a = np.gradient(v, 1e-3, axis=0)
            request = id_request(robot, q, v, a)
            data = serialize_message(request)
            response = clients["node"].call(InverseDynamics, "inverse_dynamics", request)
            clients["echo"].call(InverseDynamics, "inverse_dynamics", request)   # warm-up
            answer = serialize_message(response)
            names = list(robot.joint_names)
            arrays_args = ("inverse_dynamics_arrays", names, q, v, a)
            arrays_tau = clients["node"].arrays_call(*arrays_args)
            typed_tau = np.array([p.effort for p in response.torques.points])
            out["arrays_match_typed"] = bool(out.get("arrays_match_typed", True)
                                             and np.array_equal(arrays_tau, typed_tau))
            work = {
                "node_ms": lambda: clients["node"].call(InverseDynamics, "inverse_dynamics", request),
                "arrays_ms": lambda: clients["node"].arrays_call(*arrays_args),
                "echo_ms": lambda: clients["echo"].call(InverseDynamics, "inverse_dynamics", request),
                "core_ms": lambda: dyn.inverse_dynamics_batch(q, v, a),
                "request_serialize_ms": lambda: serialize_message(request),
                "request_deserialize_ms": lambda: deserialize_message(data, InverseDynamics.Request),
                "response_serialize_ms": lambda: serialize_message(response),
                "response_deserialize_ms": lambda: deserialize_message(
                    answer, InverseDynamics.Response),
            }
            times = {key: [] for key in (*work, "handler_ms")}
            for _ in range(calls):
                for key, call in work.items():
                    times[key].append(timed(call))
                fresh = deserialize_message(data, InverseDynamics.Request)   # the handler reuses it
                times["handler_ms"].append(timed(lambda: services.inverse_dynamics(
                    snapshot, fresh, InverseDynamics.Response())))
            row = out["inverse_dynamics"][k] = {key: statistics.median(t) for key, t in times.items()}
            row["request_bytes"], row["response_bytes"] = len(data), len(answer)
            row["node_over_core"] = row["node_ms"] / row["core_ms"]
            row["arrays_over_core"] = row["arrays_ms"] / row["core_ms"]
            row["node_over_arrays"] = row["node_ms"] / row["arrays_ms"]
            row["node_over_echo"] = row["node_ms"] / row["echo_ms"]
            row["node_minus_echo_ms"] = row["node_ms"] - row["echo_ms"]
            row["messages_ms"] = (row["request_serialize_ms"] + row["request_deserialize_ms"]
                                  + row["response_serialize_ms"] + row["response_deserialize_ms"])
        log("  bench_services: forward_simulate ...")
        node = clients["node"]
        try:
            for s in sim_seconds:
                msg, core_request, core_dyn = sim_request(robot, s)
                simulator = Simulator(core_dyn)
                node.call(ForwardSimulate, "forward_simulate", msg)   # (the first starts the worker)
                times = {"node_ms": [], "core_ms": []}
                for _ in range(sim_calls):
                    times["node_ms"].append(timed(
                        lambda: node.call(ForwardSimulate, "forward_simulate", msg)))
                    times["core_ms"].append(timed(lambda: simulator.run(core_request)))
                row = out["forward_simulate"][s] = {k: statistics.median(t) for k, t in times.items()}
                row["node_over_core"] = row["node_ms"] / row["core_ms"]
        except RuntimeError as exc:   # e.g. armdyn_ros.node.simulation_services missing or failing
            out["forward_simulate_error"] = str(exc).splitlines()[0]
        return out
    finally:
        for client in clients.values():
            client.close()
        for target in targets:
            target.stop()
        if host is not None:
            host.destroy_node()
            rclpy.try_shutdown(context=context)
        rclpy.try_shutdown()


def table(result: dict) -> str:
    lines = [f"{'~/inverse_dynamics':<22}{'node':>9}{'arrays':>9}{'echo':>9}{'core':>9}"
             f"{'handler':>9}{'ser+des':>9}{'node/core':>10}{'arr/core':>10}{'node/echo':>10}"
             f"{'node-echo':>10}  (ms)"]
    for k, r in result["inverse_dynamics"].items():
        lines.append(f"{f'{int(k):,} points':<22}{r['node_ms']:>9.1f}{r['arrays_ms']:>9.1f}"
                     f"{r['echo_ms']:>9.1f}{r['core_ms']:>9.2f}{r['handler_ms']:>9.2f}"
                     f"{r['messages_ms']:>9.1f}{r['node_over_core']:>10.1f}"
                     f"{r['arrays_over_core']:>10.2f}{r['node_over_echo']:>10.2f}"
                     f"{r['node_minus_echo_ms']:>10.1f}")
    lines.append(f"  node = ~/inverse_dynamics, plain rclpy client; arrays = "
                 f"~/inverse_dynamics_arrays, armdyn_ros.client; same torques: "
                 f"{result.get('arrays_match_typed', '?')}")
    big = result["inverse_dynamics"].get(10_000) or result["inverse_dynamics"].get("10000")
    if big:
        lines.append(f"  10,000 points: request {big['request_bytes'] / 1e6:.2f} MB serialise "
                     f"{big['request_serialize_ms']:.0f} ms / deserialise "
                     f"{big['request_deserialize_ms']:.0f} ms; response "
                     f"{big['response_bytes'] / 1e6:.2f} MB serialise "
                     f"{big['response_serialize_ms']:.0f} ms / deserialise "
                     f"{big['response_deserialize_ms']:.0f} ms")
    lines.append(f"{'~/forward_simulate':<22}{'node':>9}{'core':>9}{'node/core':>10}  (ms)")
    for s, r in result["forward_simulate"].items():
        node = f"{r['node_ms']:>9.1f}" if "node_ms" in r else f"{'n/a':>9}"
        ratio = f"{r['node_over_core']:>10.2f}" if "node_ms" in r else f"{'':>10}"
        lines.append(f"{f'{float(s):g} s, 1 ms steps':<22}{node}{r['core_ms']:>9.1f}{ratio}")
    if "forward_simulate_error" in result:
        lines.append(f"  forward_simulate: {result['forward_simulate_error']}")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3 calls per figure")
    parser.add_argument("--calls", type=int, help="calls per figure (default 7)")
    parser.add_argument("--sizes", type=int, nargs="+", default=list(SIZES),
                        help="trajectory points of the inverse_dynamics rows")
    parser.add_argument("--no-simulate", action="store_true", help="skip ~/forward_simulate")
    parser.add_argument("--json", metavar="PATH", help="also write the figures as JSON")
    args = parser.parse_args(argv)
    calls = args.calls or (3 if args.quick else 7)
    result = run(calls, max(3, calls // 2), sizes=args.sizes,
                 sim_seconds=() if args.no_simulate else SIM_SECONDS)
    print(f"bench_services: Panda 7-DoF, medians of {calls} calls (forward_simulate "
          f"{max(3, calls // 2)})")
    print(table(result))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump(result, handle, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
