"""``armdyn check``: a model doctor for dynamics (ROS-free).

Reads a URDF, or a per-robot YAML (``/**: ros__parameters:`` with
``urdf_path`` relative to the YAML's folder, plus ``base_frame``,
``tip_frame``, ``joints``, ``gravity``, ``payload.*`` and ``friction.*``), and
lists, per link and joint, everything that makes dynamics wrong in practice.
Unlike the loader in ``armdyn_ros.core`` (which stops at the first fault),
it collects all problems it can find, using the lenient element readers of
``core.urdf_checks``.

Severities and rules (SI units; link quantities in the link frame):

* **error** (armdyn refuses the model, or its dynamics would be meaningless):
  unreadable ``<inertial>``, mass <= 0, inertia not positive definite,
  principal moments breaking the triangle inequality I3 <= I1 + I2,
  unsupported joint type, mimic joint, negative limits/damping/friction,
  lower > upper, a revolute/prismatic joint or a ``<limit>`` element without
  ``effort`` or ``velocity`` (Pinocchio's URDF parser, urdfdom, refuses
  those), unknown or duplicate names, a link with two parents, not
  exactly one root link, links not connected to the root, a movable joint
  whose whole moving subtree is massless (M(q) singular), and any fault the
  core loader reports (e.g. mass matrix singular at the zero pose).
* **warning**: a continuous joint without ``<limit>`` (no effort limit to
  check against), an effort or velocity limit of 0 (armdyn reads 0 as "no
  limit"); a massless link that moves and carries movable joints (usually a
  forgotten ``<inertial>``; some tools drop such links); a centre of mass or radius of
  gyration larger than the link's size bound ``2 r + 0.5 m``, with r the
  distance from the link origin to its farthest child joint origin (a leaf
  has r = 0): a COM beyond that is almost always a unit or frame mistake
  (mm for m, COM given in the parent frame), and a uniform body's radius of
  gyration sqrt(I_max / m) never exceeds its extent (catches kg·mm² for
  kg·m²); YAML friction for unknown joints.
* **info**: continuous joints, the tip_frame chosen when none is set (the
  node's rule, ``core.urdf_checks.choose_tip``) or that the movable joints
  branch and armdyn_node needs tip_frame, evaluation pose outside the joint limits.

When the model loads, the report adds the total mass and the gravity torques
G(q) at the evaluation pose (default q = 0), each with the joint's effort
limit and the percentage of it that holding the arm there costs.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import numpy as np
import yaml

from ..core import Dynamics, FrictionModel, Payload, RobotModel
from ..core.settings import flatten, friction_defaults, friction_name
from ..core.urdf_checks import (BranchingJoints, JointInfo, LinkInfo, choose_tip, inspect_urdf,
                               joint_problems, link_problems, read_joint, read_link,
                               read_urdf_file, triangle_inequality_violation)
from .trajectory_io import format_table

MOVABLE = ("revolute", "continuous", "prismatic")
#: slack (m) added to twice the child-joint reach in the COM / gyration rule
SIZE_SLACK = 0.5
SEVERITIES = ("error", "warning", "info")


class UnreadableInput(Exception):
    """The input is not a URDF or armdyn YAML at all (exit code 2)."""


@dataclass
class Finding:
    severity: str   # "error" | "warning" | "info"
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
def _read_elements(root: ET.Element, report: CheckReport):
    links: dict[str, LinkInfo] = {}
    for k, elem in enumerate(root.findall("link")):
        name = elem.get("name") or ""
        subject = f"link '{name}'" if name else f"link #{k}"
        if not name:
            report.add("error", subject, "a <link> has no name")
            continue
        if name in links:
            report.add("error", subject, f"link '{name}': defined twice")
            continue
        try:
            info = read_link(elem)
        except ValueError as exc:
            report.add("error", subject, str(exc))
            info = LinkInfo(name=name)  # counted as massless from here on
        else:
            problems = link_problems(info) or [triangle_inequality_violation(info)]
            for problem in filter(None, problems):
                report.add("error", subject, problem)
        links[name] = info
    if not links:
        report.add("error", "model", "no <link> elements")
    joints: dict[str, JointInfo] = {}
    parent_of: dict[str, str] = {}
    for k, elem in enumerate(root.findall("joint")):
        name = elem.get("name") or ""
        subject = f"joint '{name}'" if name else f"joint #{k}"
        if not name or name in joints:
            report.add("error", subject, "a <joint> has no name" if not name else
                       f"joint '{name}': defined twice")
            continue
        try:
            info = read_joint(elem)
        except ValueError as exc:
            report.add("error", subject, str(exc))
            continue
        for problem in joint_problems(info):
            report.add("error", subject, problem)
        unknown = [end for end in (info.parent, info.child) if end not in links]
        for end in unknown:
            report.add("error", subject, f"joint '{name}': refers to unknown link '{end}'")
        if unknown:
            continue
        if info.child in parent_of:
            report.add("error", subject, f"link '{info.child}': has two parent joints "
                       f"('{parent_of[info.child]}' and '{name}')")
            continue
        parent_of[info.child] = name
        joints[name] = info
    return links, joints, parent_of


def _joint_findings(joint: JointInfo, has_limit: bool, report: CheckReport) -> None:
    subject = f"joint '{joint.name}'"
    if joint.mimic is not None:
        report.add("error", subject, f"mimic joint (mimics '{joint.mimic}'): armdyn rejects it; "
                   "Pinocchio would treat it as independent. Remove <mimic> or make it fixed")
    if joint.type not in MOVABLE:
        return
    if joint.type == "continuous":
        report.add("info", subject, "continuous joint: unbounded angle (Pinocchio stores cos/sin; "
                   "armdyn takes and returns the angle in rad)")
    missing = [key for key in ("effort", "velocity") if getattr(joint, key) is None]
    if missing and (has_limit or joint.type != "continuous"):
        report.add("error", subject, f"<limit> without {' and '.join(missing)}: the URDF parser of "
                   "Pinocchio (urdfdom) refuses the model (revolute and prismatic joints need "
                   "<limit effort=... velocity=...>)")
    elif missing:
        report.add("warning", subject, "no <limit effort=... velocity=...>: effort checks skip "
                   "this joint")
    for key in ("effort", "velocity"):
        if getattr(joint, key) == 0.0:
            report.add("warning", subject, f"<limit {key}=\"0\">: armdyn reads 0 as no limit")
    if (joint.type != "continuous" and joint.lower is not None and joint.upper is not None
            and joint.lower > joint.upper):
        report.add("error", subject, f"limit lower {joint.lower} > upper {joint.upper}")


def _tree_findings(links, joints, parent_of, report: CheckReport):
    """Roots and the child joints of every link; errors for several roots or cycles."""
    roots = [name for name in links if name not in parent_of]
    if len(roots) != 1:
        listed = ", ".join(sorted(roots)[:5]) if roots else "none: the joints form a cycle"
        report.add("error", "model", f"expected exactly one root link, found {len(roots)} ({listed})")
    children: dict[str, list[JointInfo]] = {name: [] for name in links}
    for joint in joints.values():
        children[joint.parent].append(joint)
    seen, stack = set(), list(roots)
    while stack:
        link = stack.pop()
        if link not in seen:
            seen.add(link)
            stack.extend(j.child for j in children[link])
    lost = [name for name in links if name not in seen]
    if lost:
        report.add("error", "model", "links not connected to a root (cycle): " + ", ".join(lost[:5]))
    return roots, children


def _mass_findings(links, joints, children, report: CheckReport) -> dict[str, float]:
    """Subtree masses; errors for massless moving subtrees, warnings for massless carriers."""
    own = {n: (i.mass if i.has_inertial and i.mass > 0 else 0.0) for n, i in links.items()}
    subtree: dict[str, float] = {}
    moves_below: dict[str, bool] = {}

    order, seen = [], set()  # iterative post-order: children before parents
    for start in links:
        stack = [(start, False)]
        while stack:
            link, done = stack.pop()
            if done:
                order.append(link)
            elif link not in seen:
                seen.add(link)
                stack.append((link, True))
                stack.extend((j.child, False) for j in children[link])
    for link in order:
        below = children[link]
        subtree[link] = own[link] + sum(subtree.get(j.child, 0.0) for j in below)
        moves_below[link] = any(j.type in MOVABLE or moves_below.get(j.child, False) for j in below)
    for joint in joints.values():
        if joint.type not in MOVABLE:
            continue
        child = joint.child
        if subtree[child] == 0.0:
            report.add("error", f"joint '{joint.name}'",
                       f"moves no mass: link '{child}' and everything behind it are massless, "
                       "so the mass matrix M(q) is singular")
        elif not links[child].has_inertial and moves_below[child]:
            report.add("warning", f"link '{child}'",
                       f"massless link moved by '{joint.name}' carries movable joints "
                       f"({subtree[child]:.3g} kg behind it): usually a missing <inertial>")
    return subtree


def _size_findings(info: LinkInfo, children: list[JointInfo], report: CheckReport) -> dict:
    reach = max((float(np.linalg.norm(j.origin)) for j in children), default=0.0)
    bound = 2.0 * reach + SIZE_SLACK
    row = {"name": info.name, "mass": None, "com_distance": None, "size_bound": bound,
           "principal_moments": None}
    if info.has_inertial:
        row.update(mass=info.mass, com_distance=float(np.linalg.norm(info.com)),
                   principal_moments=[float(x) for x in np.linalg.eigvalsh(info.inertia)])
    if info.has_inertial and info.mass > 0:
        if row["com_distance"] > bound:
            report.add("warning", f"link '{info.name}'",
                       f"centre of mass {row['com_distance']:.3g} m from the link origin, beyond "
                       f"2 x {reach:.3g} m + {SIZE_SLACK} m (units or frame mistake?)")
        gyration = float(np.sqrt(max(row["principal_moments"][-1], 0.0) / info.mass))
        if gyration > bound:
            report.add("warning", f"link '{info.name}'",
                       f"radius of gyration {gyration:.3g} m exceeds {bound:.3g} m "
                       "(inertia in kg·mm² or g·cm² instead of kg·m²?)")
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
    if tip is None:
        try:   # the node's own rule (RobotModel applies it when tip_frame is '')
            choice = choose_tip(inspect_urdf(xml), params.get("joints") or None)
        except BranchingJoints as exc:
            report.add("info", "model", f"armdyn_node needs tip_frame: {exc}; gravity torques "
                       "below do not depend on it")
            tip = report.root
        except ValueError:
            pass   # any other fault: RobotModel below reports it as an error
        else:
            report.add("info", "model", f"tip_frame {choice.frame}: {choice.reason}")
    try:
        robot = RobotModel(xml, base_frame=base, tip_frame=tip, joints=params.get("joints") or None)
    except ValueError as exc:
        report.add("error", "model", f"armdyn cannot load the model: {exc}")
        return
    report.base_frame, report.tip_frame = robot.base_frame, robot.tip_frame
    payload = _yaml_settings(params, report)
    _friction(params, robot, report)
    unknown = [name for name in pose if name not in robot.joint_names]
    if unknown:
        report.add("error", "model", f"pose: unknown joint(s) {', '.join(unknown)}")
        return
    q = np.array([float(pose.get(name, 0.0)) for name in robot.joint_names])
    report.pose = dict(zip(robot.joint_names, q.tolist()))
    outside = [n for n, x, lo, hi in zip(robot.joint_names, q, robot.lower_limits, robot.upper_limits)
               if not lo <= x <= hi]
    if outside:
        report.add("info", "model", "evaluation pose outside the joint limits of " + ", ".join(outside))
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

    ``pose`` maps joint names to coordinates (rad or m; missing = 0).
    ``overrides`` replaces YAML parameters (``base_frame``, ``tip_frame``, ``gravity``).
    """
    params = dict(source.params)
    params.update({k: v for k, v in (overrides or {}).items() if v is not None})
    if "<!ENTITY" in source.urdf_xml:
        raise UnreadableInput(f"{source.urdf_source}: XML entity declarations are not allowed")
    try:
        root = ET.fromstring(source.urdf_xml)
    except ET.ParseError as exc:
        raise UnreadableInput(f"{source.urdf_source}: not well-formed XML ({exc})") from None
    if root.tag != "robot":
        raise UnreadableInput(f"{source.urdf_source}: root element is <{root.tag}>, expected <robot>")
    report = CheckReport(source=source.source, robot=root.get("name") or "")
    links, joints, parent_of = _read_elements(root, report)
    limited = {e.get("name") for e in root.findall("joint") if e.find("limit") is not None}
    roots, children = _tree_findings(links, joints, parent_of, report)
    report.root = roots[0] if len(roots) == 1 else None
    subtree = _mass_findings(links, joints, children, report)
    for info in links.values():
        row = _size_findings(info, children[info.name], report)
        row["subtree_mass"] = subtree[info.name]
        report.links.append(row)
    for joint in joints.values():
        _joint_findings(joint, joint.name in limited, report)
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
        "links": report.links, "joints": report.joints,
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
               f"{report.count('info')} note(s) -> exit {report.exit_code}")
    return "\n".join(out)
