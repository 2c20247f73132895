"""``armdyn``: the command-line tool of armdyn_ros (argument parsing and dispatch only).

Subcommands::

    armdyn check URDF_OR_YAML            model doctor, no ROS needed (model_check)
    armdyn call inverse-dynamics FILE    ~/inverse_dynamics of a running armdyn_node
    armdyn call dynamics-terms ...       ~/dynamics_terms
    armdyn call simulate ...             the ~/simulate action, with a progress bar
    armdyn echo TOPIC                    print messages of a topic as YAML
    armdyn push FRAME FX FY FZ [TX TY TZ] set ~/external_wrench once, reliably (push)
    armdyn push --clear                  clear it
    armdyn play FILE                     a trajectory to armdyn_sim's ~/joint_trajectory (play)
    armdyn param list|get|set NODE ...   parameters of any node (param)
    armdyn retime FILE                   ~/retime: time-optimal timing under torque limits (retime)
    armdyn bag analyze RECORDING...      dynamics of recorded joint states (recordings.cli)

Exit codes: 0 success; 1 errors found (check) or the node answered
success=false / rejected the goal / refused a parameter; 2 unreadable input
or bad option; 3 node, service, topic or subscriber not available (or no
answer within --timeout); 130 Ctrl-C.  ``--timeout`` is one deadline counted
from the start of ``main`` (``client.Session``); output into a closed
pipe ends quietly with exit 0.  File formats are described in
``trajectory_io`` and docs/cli.md.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

EXIT_INPUT = 2
EXIT_INTERRUPTED = 130


def _common_call_options() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--node", default="/armdyn",
                        help="fully qualified name of the armdyn_node (default /armdyn)")
    common.add_argument("--timeout", type=float, default=10.0,
                        help="seconds to wait for the node and for each answer (default 10)")
    common.add_argument("--format", choices=("table", "yaml", "csv"), default="table",
                        help="output format (default table)")
    common.add_argument("-o", "--output", help="write the output to this file instead of stdout")
    return common


def _state_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--positions", help="joint positions, e.g. j1=0.1,j2=-0.5 (rad or m)")
    parser.add_argument("--velocities", help="joint velocities, e.g. j1=0.2 (rad/s or m/s; default 0)")
    parser.add_argument("--state", help="YAML state file (name/position/velocity) instead")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="armdyn", description="armdyn_ros command-line tool")
    sub = parser.add_subparsers(dest="command", required=True)

    check = sub.add_parser("check", help="check a URDF or armdyn YAML for dynamics problems")
    check.add_argument("model", help="URDF file, or per-robot YAML (ros__parameters with urdf_path)")
    check.add_argument("--format", choices=("text", "yaml"), default="text")
    check.add_argument("--positions", help="pose for the gravity torques, e.g. j1=0.1 (default 0)")
    check.add_argument("--gravity", help="gravity gx,gy,gz in m/s^2 (default from YAML or 0,0,-9.81)")
    check.add_argument("--base-frame", help="override base_frame")
    check.add_argument("--tip-frame", help="override tip_frame")

    call = sub.add_parser("call", help="call a service or action of a running armdyn_node")
    what = call.add_subparsers(dest="service", required=True)
    common = _common_call_options()
    inv = what.add_parser("inverse-dynamics", parents=[common], help="torques along a trajectory")
    inv.add_argument("trajectory", help="trajectory file (.csv or .yaml; see docs/cli.md)")
    inv.add_argument("--no-gravity", action="store_true", help="leave out G(q)")
    inv.add_argument("--no-friction", action="store_true", help="leave out F(qd)")
    inv.add_argument("--no-payload", action="store_true", help="leave out the payload")
    inv.add_argument("--strict", action="store_true",
                     help="exit 1 when a torque exceeds the URDF effort limits")
    terms = what.add_parser("dynamics-terms", parents=[common], help="M, C, G, F, J, Lambda at a state")
    _state_options(terms)
    terms.add_argument("--frame", default="", help="operational-space frame (default tip_frame)")
    sim = what.add_parser("simulate", parents=[common], help="forward simulation (action ~/simulate)")
    _state_options(sim)
    sim.add_argument("--input", help="effort input file (.csv with <joint>.eff columns, or .yaml)")
    sim.add_argument("--duration", type=float, required=True, help="simulated time span (s)")
    sim.add_argument("--time-step", type=float, default=0.0, help="s; 0 = node parameter")
    sim.add_argument("--integrator", default="", help="'' = node parameter simulation.integrator")
    sim.add_argument("--output-rate", type=float, default=0.0, help="Hz; 0 = every step")
    sim.add_argument("--gravity-compensation", action="store_true", help="add G(q) to the input")
    sim.add_argument("--no-friction", action="store_true", help="simulate without friction")
    sim.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    sim.add_argument("--surface", action="append", metavar="NAME:px,py,pz:nx,ny,nz[:mu]",
                     help="a contact plane through p (base frame, m) with normal n into free "
                          "space and Coulomb mu (default 0.5); repeatable; none = the node's "
                          "contact.* parameters")
    sim.add_argument("--contact-frame", action="append", metavar="FRAME",
                     help="robot frame whose origin touches (repeatable; none = the node's "
                          "contact.frames)")
    sim.add_argument("--wrench", action="append", metavar="FRAME:fx,fy,fz[,tx,ty,tz]",
                     help="external wrench BY the environment ON the robot at FRAME's origin, "
                          "in FRAME's axes (N, N m), applied throughout; repeatable")
    sim.add_argument("--scene", help="YAML scene: surfaces, frames, wrenches (docs/cli.md)")

    echo = sub.add_parser("echo", help="print the messages of a topic")
    echo.add_argument("topic")
    echo.add_argument("--type", default="auto", help="pkg/msg/Type, or auto (from the ROS graph)")
    echo.add_argument("--count", type=int, default=0, help="stop after N messages (0 = Ctrl-C)")
    echo.add_argument("--timeout", type=float, default=10.0,
                      help="seconds to wait for the topic and its first message (default 10)")
    from . import param, play, push, retime
    push.add_parser(sub)
    play.add_parser(sub)
    param.add_parser(sub)
    retime.add_parser(sub)
    from ..recordings.cli import add_parser as add_bag_parser
    add_bag_parser(sub)
    return parser


# ----------------------------------------------------------------- commands
def _check(args) -> int:
    from . import model_check
    from .trajectory_io import parse_assignments, parse_vector, to_yaml
    try:
        source = model_check.load_input(args.model)
        pose = parse_assignments(args.positions, "--positions") if args.positions else {}
        gravity = parse_vector(args.gravity, 3, "--gravity") if args.gravity else None
        report = model_check.check_model(source, pose, {
            "gravity": gravity, "base_frame": args.base_frame, "tip_frame": args.tip_frame})
    except (model_check.UnreadableInput, ValueError) as exc:
        print(f"armdyn check: {exc}", file=sys.stderr)
        return EXIT_INPUT
    text = (to_yaml(model_check.report_as_dict(report)) if args.format == "yaml"
            else model_check.format_report(report) + "\n")
    sys.stdout.write(text)
    return report.exit_code


def _emit(text: str, path: str | None) -> None:
    if path:
        with open(path, "w", encoding="utf-8") as handle:
            handle.write(text)
    else:
        sys.stdout.write(text)
        sys.stdout.flush()


def _read_state(args):
    from .trajectory_io import read_state, state_from_assignments
    if bool(args.state) == bool(args.positions):
        raise ValueError("give either --positions (with optional --velocities) or --state FILE")
    return read_state(args.state) if args.state else state_from_assignments(args.positions, args.velocities)


def _call(args) -> int:
    from . import client as cc
    from .trajectory_io import read_trajectory
    from armdyn_interfaces.action import Simulate
    from armdyn_interfaces.srv import DynamicsTerms, InverseDynamics
    node = cc.node_path(args.node)
    if args.service == "inverse-dynamics":
        request = InverseDynamics.Request(
            trajectory=cc.trajectory_msg(read_trajectory(args.trajectory)),
            include_gravity=not args.no_gravity, include_friction=not args.no_friction,
            include_payload=not args.no_payload)
    elif args.service == "dynamics-terms":
        state = _read_state(args)
        request = DynamicsTerms.Request(state=cc.joint_state_msg(state), frame=args.frame)
    else:
        goal = Simulate.Goal(
            initial_state=cc.joint_state_msg(_read_state(args)),
            duration=cc.duration_msg(args.duration), time_step=args.time_step,
            integrator=args.integrator, include_friction=not args.no_friction,
            gravity_compensation=args.gravity_compensation, output_rate=args.output_rate)
        if args.input:
            goal.effort_input = cc.trajectory_msg(read_trajectory(args.input))
        from .scene import scene_from_args
        from ..wire.contacts import surface_message
        from ..wire.fast_srv_types import wrench_message
        scene = scene_from_args(args.scene, args.surface, args.contact_frame, args.wrench)
        goal.contact_surfaces = [surface_message(s) for s in scene.surfaces]
        goal.contact_frames = scene.frames
        goal.external_wrenches = [wrench_message(frame, 0, 0, *values)
                                  for frame, values in scene.wrenches]
    with cc.Session(args.timeout, started=args.started) as session:
        if args.service == "inverse-dynamics":
            resp = session.call(InverseDynamics, f"{node}/inverse_dynamics", request)
            text = cc.render_inverse_dynamics(resp, args.format) if resp.success else None
        elif args.service == "dynamics-terms":
            resp = session.call(DynamicsTerms, f"{node}/dynamics_terms", request)
            text = cc.render_dynamics_terms(resp, "yaml" if args.format == "yaml" else "table",
                                            state) if resp.success else None
        else:
            progress = None if args.no_progress else cc.ProgressBar(sys.stderr)
            resp = None
            try:
                resp = session.run_action(Simulate, f"{node}/simulate", goal, progress).result
            finally:
                if progress:
                    progress.close(args.duration if resp is not None and resp.success else None)
            if resp.success:
                traj = cc.trajectory_from_msg(resp.trajectory)
                traj.contacts = cc.contacts_from_msgs(resp.contacts)
                text = cc.render_trajectory(traj, args.format, ["positions", "velocities"])
            else:
                text = None
    if not resp.success:
        print(f"armdyn call {args.service}: the node answered: {resp.message}", file=sys.stderr)
        return cc.EXIT_FAILED
    _emit(text, args.output)
    if args.service == "inverse-dynamics" and args.strict and not resp.within_limits:
        return cc.EXIT_FAILED
    return cc.EXIT_OK


def _echo(args) -> int:
    from . import client as cc
    from .trajectory_io import to_yaml

    def write(doc) -> None:
        sys.stdout.write(to_yaml(doc) + "---\n")
        sys.stdout.flush()

    with cc.Session(args.timeout, started=args.started) as session:
        return session.echo(args.topic, args.type, max(args.count, 0), write)


def _ros_command(args) -> int:
    what = f"armdyn {args.command}" + (f" {args.service}" if args.command == "call" else "")
    try:
        from . import client as cc
    except ImportError as exc:
        print(f"{what}: ROS 2 Python packages missing ({exc})", file=sys.stderr)
        return EXIT_INPUT
    try:
        if args.command == "push":
            from . import push
            return push.run(args, args.started)
        if args.command == "play":
            from . import play
            return play.run(args, args.started)
        if args.command == "param":
            from . import param
            return param.run(args, args.started)
        if args.command == "retime":
            from . import retime
            return retime.run(args, args.started)
        return _call(args) if args.command == "call" else _echo(args)
    except BrokenPipeError:
        raise   # the reader went away (armdyn echo ... | head): see main
    except (ValueError, OSError) as exc:
        print(f"{what}: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except cc.ClientError as exc:
        print(f"{what}: {exc}", file=sys.stderr)
        return exc.code


def main(argv=None) -> int:
    """Entry point of the ``armdyn`` console script; returns the exit code."""
    started = time.monotonic()   # --timeout counts from here (ROS imports included)
    args = build_parser().parse_args(argv)
    args.started = started
    try:
        if args.command == "bag":
            from ..recordings.cli import analyze
            return analyze(args)
        code = _check(args) if args.command == "check" else _ros_command(args)
    except KeyboardInterrupt:
        print("", file=sys.stderr)
        code = EXIT_INTERRUPTED
    except BrokenPipeError:
        _quiet_stdout()
        code = 0
    if argv is None and args.command != "check":
        _exit_now(code)
    return code


def _exit_now(code: int) -> None:
    """End the console script without the interpreter's teardown of the DDS middleware.

    That teardown (static destructors, ~0.4 s) would come on top of a
    ``--timeout`` that has already run out; everything of ours is closed and
    flushed by then.  Only for the console script (``main()`` without argv).
    """
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):   # a closed pipe: nothing more to say
            _quiet_stdout()
    os._exit(code)


def _quiet_stdout() -> None:
    """After EPIPE: point stdout at /dev/null so the interpreter's final flush stays silent.

    Output into a closed pipe (``armdyn echo /diagnostics | head``) then ends
    quietly with exit 0, as Unix tools do.
    """
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):   # stdout without a file descriptor (tests' capture)
        pass


if __name__ == "__main__":
    sys.exit(main())
