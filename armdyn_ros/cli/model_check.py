"""``armdyn check``: a model doctor for dynamics (ROS-free).

Reads a URDF, or a per-robot YAML (``/**: ros__parameters:`` with
``urdf_path`` relative to the YAML's folder, plus ``base_frame``,
``tip_frame``, ``joints``, ``gravity``, ``payload.*`` and ``friction.*``), and
lists, per link and joint, everything that makes dynamics wrong in practice.
The URDF findings are the node's own: ``core.dynamics.urdf_checks.review_urdf`` and
its rule table ``RULES`` (severity and words), which the model loader uses
too.  The loader stops at the first error; this collects every finding.

Severities: **error** = armdyn_node refuses the model (and here: exit 1);
**warning** = the node loads it and logs the same line; **note** =
information.  Added here, beyond the URDF rules: YAML values (gravity,
payload, friction for unknown joints: warning), a fault the core loader
reports when building the model with the YAML's frames and joints (error,
its words), the arms found and their end frames and the tip_frame chosen when
none is set (the node's rules, ``core.dynamics.urdf_checks.find_arms`` and
``choose_tip``: the model's own ``RobotModel.arms``), an evaluation pose outside the joint limits
(notes), and a ``--positions`` that names unknown joints or not every joint
(error: a partial pose is refused, as in every command).

When the model loads, the report adds the total mass and the gravity torques
G(q) at the evaluation pose (default q = 0), each with the joint's effort
limit and the percentage of it that holding the arm there costs.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np
import yaml

from ..core import Dynamics, FrictionModel, Payload, RobotModel
from ..core.settings import flatten, friction_defaults, friction_name
from ..core.dynamics.urdf_checks import (NOTE, SEVERITIES, LinkInfo, UrdfReview,
                                parse_urdf_root, read_urdf_file, review_urdf, size_bound)
from .trajectory_io import format_table


class UnreadableInput(Exception):
    """The input is not a URDF or armdyn YAML at all (exit code 2)."""


@dataclass
class Finding:
    severity: str   # "error" | "warning" | "note" (core.dynamics.urdf_checks.SEVERITIES)
    subject: str    # "link 'x'", "joint 'y'", "model" or "yaml"
    message: str


@dataclass
class CheckInput:
    """What to check: URDF XML plus the optional YAML settings."""

    urdf_xml: str
    source: str
    urdf_source: str
    params: dict = field(default_factory=dict)  # flattened ros__parameters


@dataclass
class CheckReport:
    source: str
    robot: str = ""
    root: str | None = None
    base_frame: str | None = None
    tip_frame: str | None = None
    gravity: list = field(default_factory=lambda: [0.0, 0.0, -9.81])
    pose: dict = field(default_factory=dict)
    links: list = field(default_factory=list)    # dicts, one per link
    joints: list = field(default_factory=list)   # dicts, one per joint
    findings: list = field(default_factory=list)
    #: the arms the node finds: {"joints": [...], "end": frame, "reason": why}
    arms: list = field(default_factory=list)
    total_mass: float = 0.0
    moving_mass: float | None = None
    dynamics_evaluated: bool = False

    def count(self, severity: str) -> int:
        return sum(1 for f in self.findings if f.severity == severity)

    @property
    def exit_code(self) -> int:
        return 1 if self.count("error") else 0

    def add(self, severity: str, subject: str, message: str) -> None:
        self.findings.append(Finding(severity, subject, message))


# ------------------------------------------------------------------ input
def load_input(path: str) -> CheckInput:
    """Read a URDF or an armdyn YAML; ``UnreadableInput`` when it is neither."""
    if path.lower().endswith((".yaml", ".yml")):
        try:
            with open(path, encoding="utf-8") as handle:
                doc = yaml.safe_load(handle)
        except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
            raise UnreadableInput(f"{path}: cannot read YAML ({type(exc).__name__}: {exc})") from None
        params = None
        if isinstance(doc, dict):
            for value in doc.values():
                if isinstance(value, dict) and isinstance(value.get("ros__parameters"), dict):
                    params = flatten(value["ros__parameters"])
                    break
        if params is None:
            raise UnreadableInput(f"{path}: no '<node>: ros__parameters:' mapping")
        if isinstance(params.get("robot_description"), str) and params["robot_description"].strip():
            return CheckInput(params["robot_description"], path, "robot_description", params)
        urdf_path = params.get("urdf_path")
        if not isinstance(urdf_path, str) or not urdf_path:
            raise UnreadableInput(f"{path}: neither urdf_path nor robot_description is set")
        if not os.path.isabs(urdf_path):
            urdf_path = os.path.join(os.path.dirname(os.path.abspath(path)), urdf_path)
        return CheckInput(_read_xml(urdf_path), path, urdf_path, params)
    return CheckInput(_read_xml(path), path, path)


def _read_xml(path: str) -> str:
    try:
        return read_urdf_file(path)
    except ValueError as exc:
        raise UnreadableInput(f"{path}: {exc}") from None


# --------------------------------------------------------------- structure
def _link_row(review: UrdfReview, info: LinkInfo) -> dict:
    """The links table's row: mass, |COM|, size bound, principal moments, subtree mass."""
    _, bound = size_bound(review.children[info.name])
    row = {"name": info.name, "mass": None, "com_distance": None, "size_bound": bound,
           "principal_moments": None, "subtree_mass": review.subtree_mass[info.name]}
    if info.has_inertial:
        row.update(mass=info.mass, com_distance=float(np.linalg.norm(info.com)),
                   principal_moments=[float(x) for x in np.linalg.eigvalsh(info.inertia)])
    return row


# ---------------------------------------------------------------- dynamics
def _yaml_settings(params: dict, report: CheckReport):
    """Gravity, payload and friction from the YAML; findings for bad values."""
    gravity = params.get("gravity", report.gravity)
    try:
        gravity = [float(x) for x in gravity]
        if len(gravity) != 3 or not np.all(np.isfinite(gravity)):
            raise ValueError
        report.gravity = gravity
    except (TypeError, ValueError):
        report.add("error", "yaml", f"gravity: expected 3 finite numbers (m/s²), got {gravity!r}")
    payload = None
    if params.get("payload.mass"):
        try:
            payload = Payload(float(params["payload.mass"]), tuple(params.get("payload.com", (0, 0, 0))),
                              tuple(params.get("payload.inertia", (0,) * 6)),
                              params.get("payload.frame") or None).validated()
        except (TypeError, ValueError) as exc:
            report.add("error", "yaml", str(exc))
    return payload


def _friction(params: dict, robot: RobotModel, report: CheckReport) -> None:
    values = {name: [] for name in FrictionModel.FIELDS}
    for key in params:
        parts = key.split(".")
        if parts[0] == "friction" and len(parts) == 3:
            if parts[1] not in robot.joint_names:
                report.add("warning", "yaml", f"friction.{parts[1]}: not a joint of the model")
            elif parts[2] not in FrictionModel.FIELDS:
                report.add("warning", "yaml", f"{key}: unknown friction field")
    defaults = friction_defaults(robot)   # the node's defaults: the URDF <dynamics>
    for name in robot.joint_names:
        for fld in FrictionModel.FIELDS:
            key = friction_name(name, fld)
            values[fld].append(params.get(key, defaults[key]))
    try:
        FrictionModel(**values)
    except (TypeError, ValueError) as exc:
        report.add("error", "yaml", str(exc))


def _evaluate(xml: str, params: dict, pose: dict, report: CheckReport) -> None:
    base = params.get("base_frame") or None
    tip = params.get("tip_frame") or None
    try:   # the node's own rules (RobotModel finds the arms and, when tip_frame is '', the tip)
        robot = RobotModel(xml, base_frame=base, tip_frame=tip, joints=params.get("joints") or None)
    except ValueError as exc:
        report.add("error", "model", str(exc))   # the node's own words
        return
    report.arms = [{"joints": list(arm.joints), "end": arm.end, "reason": arm.reason}
                   for arm in robot.arms]
    if tip is None:
        report.add(NOTE, "model", f"tip_frame {robot.tip_frame}: {robot.tip_reason}")
    report.base_frame, report.tip_frame = robot.base_frame, robot.tip_frame
    payload = _yaml_settings(params, report)
    _friction(params, robot, report)
    followers = {m.name for m in robot.mimic}   # inputs may name them: ignored, as in the node
    pose = {name: value for name, value in pose.items() if name not in followers}
    unknown = [name for name in pose if name not in robot.joint_names]
    if unknown:
        report.add("error", "model", f"--positions: unknown joint(s) {', '.join(unknown)}")
        return
    missing = [name for name in robot.joint_names if name not in pose]
    if pose and missing:   # a partial pose is refused, as in every armdyn command
        report.add("error", "model", f"--positions: missing joint(s) {', '.join(missing)} "
                   "(give every model joint, or no --positions for q = 0)")
        return
    q = np.array([float(pose.get(name, 0.0)) for name in robot.joint_names])
    report.pose = dict(zip(robot.joint_names, q.tolist()))
    outside = [n for n, x, lo, hi in zip(robot.joint_names, q, robot.lower_limits, robot.upper_limits)
               if not lo <= x <= hi]
    if outside:
        report.add(NOTE, "model", "evaluation pose outside the joint limits of " + ", ".join(outside))
    try:
        dyn = Dynamics(robot, gravity=report.gravity, payload=payload)
    except ValueError as exc:
        report.add("error", "yaml", str(exc))
        return
    gravity = dyn.gravity_torques(q)
    gravity[np.abs(gravity) < 1e-12 * max(1.0, float(np.max(np.abs(gravity))))] = 0.0  # round-off
    rows = {row["name"]: row for row in report.joints}
    for name, g, limit in zip(robot.joint_names, gravity, robot.effort_limits):
        rows[name]["gravity_torque"] = float(g)
        rows[name]["percent_of_effort"] = float(100 * abs(g) / limit) if np.isfinite(limit) else None
    report.total_mass = robot.total_mass
    report.moving_mass = robot.total_mass - float(robot.model.inertias[0].mass)
    report.dynamics_evaluated = True


def check_model(source: CheckInput, pose: dict | None = None,
                overrides: dict | None = None) -> CheckReport:
    """Check a model; ``UnreadableInput`` when the XML cannot be read as a URDF.

    ``pose`` maps every model joint to its coordinate (rad or m); empty = q = 0.
    ``overrides`` replaces YAML parameters (``base_frame``, ``tip_frame``, ``gravity``).
    """
    params = dict(source.params)
    params.update({k: v for k, v in (overrides or {}).items() if v is not None})
    try:
        root = parse_urdf_root(source.urdf_xml)
    except ValueError as exc:
        reason = str(exc).removeprefix("robot_description: ")
        raise UnreadableInput(f"{source.urdf_source}: {reason}") from None
    report = CheckReport(source=source.source, robot=root.get("name") or "")
    review = review_urdf(root)   # the node's own rules (core.dynamics.urdf_checks.RULES)
    for finding in review.findings:
        report.add(finding.severity, finding.subject, finding.message)
    report.root = review.roots[0] if len(review.roots) == 1 else None
    for info in review.links.values():
        report.links.append(_link_row(review, info))
    for joint in review.joints.values():
        report.joints.append({
            "name": joint.name, "type": joint.type, "parent": joint.parent, "child": joint.child,
            "lower": joint.lower, "upper": joint.upper, "velocity": joint.velocity,
            "effort": joint.effort, "gravity_torque": None, "percent_of_effort": None})
    report.total_mass = float(sum(row["mass"] for row in report.links if (row["mass"] or 0) > 0))
    if report.count("error") == 0:
        _evaluate(source.urdf_xml, params, pose or {}, report)
    return report


# ------------------------------------------------------------------ output
def report_as_dict(report: CheckReport) -> dict:
    """Plain data for ``--format yaml`` (None where not evaluated)."""
    return {
        "source": report.source, "robot": report.robot, "root": report.root,
        "base_frame": report.base_frame, "tip_frame": report.tip_frame,
        "gravity": list(report.gravity), "pose": report.pose,
        "total_mass": report.total_mass, "moving_mass": report.moving_mass,
        "dynamics_evaluated": report.dynamics_evaluated,
        "links": report.links, "joints": report.joints, "arms": report.arms,
        "findings": [{"severity": f.severity, "subject": f.subject, "message": f.message}
                     for f in report.findings],
        "errors": report.count("error"), "warnings": report.count("warning"),
        "exit_code": report.exit_code,
    }


def _status(report: CheckReport, subject: str) -> str:
    counts = [(sev, sum(1 for f in report.findings if f.subject == subject and f.severity == sev))
              for sev in SEVERITIES]
    parts = [f"{n} {sev}{'s' if n > 1 else ''}" for sev, n in counts if n]
    return ", ".join(parts) if parts else "ok"


def format_report(report: CheckReport) -> str:
    """The human-readable report: links, joints with G(q), findings, verdict."""
    out = [f"armdyn check {report.source}",
           f"  robot '{report.robot}', root {report.root or '?'}, base_frame "
           f"{report.base_frame or '-'}, tip_frame {report.tip_frame or '-'}",
           f"  gravity {report.gravity} m/s^2 in the base frame", "", "Links"]
    link_rows = [[r["name"], r["mass"], r["com_distance"], r["size_bound"],
                  " ".join(f"{x:.4g}" for x in r["principal_moments"] or []) or None, r["subtree_mass"],
                  _status(report, f"link '{r['name']}'")] for r in report.links]
    out.append(format_table(["link", "mass [kg]", "|COM| [m]", "size bound [m]",
                             "principal moments [kg m^2]", "subtree [kg]", "status"],
                            link_rows, "  "))
    pose = "q = 0" if not any(report.pose.values()) else "the given pose"
    out += ["", f"Joints (G = gravity torque at {pose}; N m, or N for prismatic joints)"]
    joint_rows = [[r["name"], r["type"], r["parent"], r["child"], r["lower"], r["upper"],
                   r["velocity"], r["effort"], r["gravity_torque"], r["percent_of_effort"],
                   _status(report, f"joint '{r['name']}'")] for r in report.joints]
    out.append(format_table(["joint", "type", "parent", "child", "lower", "upper", "velocity",
                             "effort", "G", "% of effort", "status"], joint_rows, "  "))
    if report.arms:
        out += ["", "Arms (manipulability.frames [] = every arm's end)"]
        out.append(format_table(["arm", "joints", "end frame"], [
            [k + 1, f"{a['joints'][0]} .. {a['joints'][-1]} ({len(a['joints'])})", a["end"]]
            for k, a in enumerate(report.arms)], "  "))
    out += ["", "Findings"]
    order = sorted(report.findings, key=lambda f: SEVERITIES.index(f.severity))
    out += [f"  {f.severity.upper():8s} {f.message}" if f.message.startswith(f.subject)
            else f"  {f.severity.upper():8s} {f.subject}: {f.message}" for f in order] or ["  none"]
    out.append("")
    if report.dynamics_evaluated:
        out.append(f"Total mass {report.total_mass:.4f} kg (moving {report.moving_mass:.4f} kg, "
                   "the rest is the root link)")
    else:
        out.append(f"Total mass {report.total_mass:.4f} kg (sum of the positive link masses); "
                   "gravity torques not evaluated: fix the errors first")
    out.append(f"Result: {report.count('error')} error(s), {report.count('warning')} warning(s), "
               f"{report.count(NOTE)} note(s) -> exit {report.exit_code}")
    return "\n".join(out)
