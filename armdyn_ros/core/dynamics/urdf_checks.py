"""Structural and physical checks of a URDF before Pinocchio sees it: one rule table.

Pinocchio's URDF parser accepts several descriptions that make dynamics
silently wrong (mimic tags ignored, negative masses, indefinite inertias,
several roots) or that crash it.  ``review_urdf`` parses the XML with the
standard library and collects every finding of ``RULES``, each with its
severity (error: armdyn refuses the model; warning: it loads and logs it;
note: information).  ``inspect_urdf`` (the model loader's entry) raises
``ValueError`` with the first error and returns the warnings; ``armdyn
check`` prints them all.  Both use the same findings, so they cannot
disagree on severity or wording.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import numpy as np

#: Largest URDF accepted, in bytes (a real arm's URDF is well under 1 MB).
MAX_URDF_BYTES = 10 * 1024 * 1024

SUPPORTED_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")


@dataclass
class LinkInfo:
    """Inertial data of one URDF link (SI units, COM in the link frame)."""

    name: str
    mass: float = 0.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    has_inertial: bool = False


@dataclass
class JointInfo:
    """One URDF joint: type, parent/child link, limits (N·m or N, rad/s or m/s)."""

    name: str
    type: str
    parent: str
    child: str
    effort: float | None = None
    velocity: float | None = None
    lower: float | None = None
    upper: float | None = None
    damping: float = 0.0
    friction: float = 0.0
    #: the joint this one mimics (``<mimic joint=...>``), its multiplier and offset
    mimic: str | None = None
    mimic_multiplier: float = 1.0
    mimic_offset: float = 0.0
    #: joint origin xyz in the parent link frame (m)
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass
class UrdfSummary:
    """What ``inspect_urdf`` found: links, joints, root link, and warnings."""

    name: str
    root: str
    links: dict[str, LinkInfo]
    joints: dict[str, JointInfo]
    warnings: list[str]
    #: the XML Pinocchio reads: round-off inertias set to zero (rule ``inertia_roundoff``)
    model_xml: str = ""

    def children_of(self, link: str) -> list[JointInfo]:
        return [j for j in self.joints.values() if j.parent == link]


#: Names of tool frames, in order of preference, for an arm's end frame when rigidly
#: attached to its last link: REP 199's tool frame, a tool centre point, the mounting
#: flange (each also with a prefix, e.g. ``left_tool0``, ``panda_hand_tcp``).
TOOL_FRAMES = ("tool0", "_tcp", "flange")
#: fewest movable joints in a run that makes it an arm
ARM_MIN_JOINTS = 3


@dataclass(frozen=True)
class TipChoice:
    """The default ``tip_frame`` and why it was chosen (one sentence, for logs and reports)."""

    frame: str
    reason: str


@dataclass(frozen=True)
class Arm:
    """One arm: its movable joints (root to end), its end frame and why that frame."""

    joints: tuple
    end: str
    reason: str


def _tool_rank(name: str) -> int | None:
    for rank, suffix in enumerate(TOOL_FRAMES):
        if name == suffix.lstrip("_") or name.endswith(suffix):
            return rank
    return None


def _end_frame(summary: UrdfSummary, last: str, movable: set[str]) -> TipChoice:
    """The end frame after joint ``last``: a tool frame rigid to its child link, else the end
    of the unbranched rigid chain from it (several rigid leaves: their common link)."""
    end_link = summary.joints[last].child

    def rigid_children(link):
        return [j for j in summary.children_of(link) if j.name not in movable]
    rigid, stack, order = set(), [end_link], []
    while stack:
        link = stack.pop(0)
        if link in rigid:
            continue
        rigid.add(link)
        order.append(link)
        stack.extend(j.child for j in rigid_children(link))
    named = [(_tool_rank(n), k, n) for k, n in enumerate(order) if n != end_link]
    named = sorted(t for t in named if t[0] is not None)
    if named:
        name = named[0][2]
        return TipChoice(name, f"'{name}' is rigidly attached to '{end_link}', the child "
                               f"link of the arm's last joint '{last}'")
    link = end_link
    children = rigid_children(link)
    while len(children) == 1 and not [j for j in summary.children_of(link) if j.name in movable]:
        link = children[0].child
        children = rigid_children(link)
    if link == end_link:
        why = f"the child link of the arm's last joint '{last}'"
    else:
        why = f"the end of the fixed chain after the arm's last joint '{last}'"
    if len(children) > 1:
        why += (f" (its {len(children)} rigidly attached branches name no tool frame)")
    return TipChoice(link, why)


def _movable(summary: UrdfSummary, joints) -> list[str]:
    """The joints that move (URDF order): ``joints`` (others locked) and their mimic joints."""
    every = [n for n, j in summary.joints.items() if j.type in MOVABLE]
    if joints is None or not len(joints):
        return every
    chosen = {str(j) for j in joints}
    for name in chosen:
        if name not in summary.joints or summary.joints[name].type not in MOVABLE:
            raise ValueError(f"joints: '{name}' is not a movable joint of the URDF")
    return [n for n in every if n in chosen or summary.joints[n].mimic in chosen]


def find_arms(summary: UrdfSummary, joints=None) -> list[Arm]:
    """Every arm of the movable tree, in URDF order of their first joints.

    The movable joints (``joints``, others locked, and their mimic joints) form
    a tree; a run is a chain of them in which each has exactly one movable
    joint below it, starting at the root or where the tree splits.  A run of
    at least ``ARM_MIN_JOINTS`` joints is an arm (a torso lift, a head or
    wheels are not), ending where the movable tree ends or splits again (a
    gripper's fingers, a hand); nothing below an arm's end is an arm.
    """
    movable = _movable(summary, joints)
    chosen = set(movable)
    parent_joint = {j.child: j for j in summary.joints.values()}
    up: dict[str, str | None] = {}      # nearest movable joint above each movable joint
    for name in movable:
        link, above = summary.joints[name].parent, None
        while link in parent_joint:
            joint = parent_joint[link]
            if joint.name in chosen:
                above = joint.name
                break
            link = joint.parent
        up[name] = above
    below: dict[str | None, list[str]] = {}
    for name in movable:
        below.setdefault(up[name], []).append(name)
    arms: list[Arm] = []

    def walk(start: str, inside_arm: bool) -> None:
        run = [start]
        while len(below.get(run[-1], [])) == 1:
            run.append(below[run[-1]][0])
        is_arm = not inside_arm and len(run) >= ARM_MIN_JOINTS
        if is_arm:
            end = _end_frame(summary, run[-1], chosen)
            arms.append(Arm(tuple(run), end.frame, end.reason))
        for child in below.get(run[-1], []):
            walk(child, inside_arm or is_arm)
    for top in below.get(None, []):
        walk(top, False)
    order = {n: k for k, n in enumerate(summary.joints)}
    return sorted(arms, key=lambda arm: order[arm.joints[0]])


def choose_tip(summary: UrdfSummary, joints=None) -> TipChoice:
    """The default tip frame: the end of the first arm (``find_arms``, URDF order).

    Without an arm (fewer than ``ARM_MIN_JOINTS`` joints in every run): the end
    after the last movable joint of the first longest run.  Never refuses a
    branching tree; ``ValueError`` only for a name of ``joints`` that is no
    movable joint or a URDF without movable joints.
    """
    arms = find_arms(summary, joints)
    if arms:
        first = arms[0]
        more = f"; {len(arms)} arms found" if len(arms) > 1 else ""
        return TipChoice(first.end, f"end of the first arm ({first.joints[0]} .. "
                                    f"{first.joints[-1]}): {first.reason}{more}")
    movable = _movable(summary, joints)
    if not movable:
        raise ValueError("tip_frame: the URDF has no movable joints")
    chosen = set(movable)
    parent_joint = {j.child: j for j in summary.joints.values()}
    depth = {}
    for name in movable:
        link, count = summary.joints[name].parent, 1
        while link in parent_joint:
            count += parent_joint[link].name in chosen
            link = parent_joint[link].parent
        depth[name] = count
    last = max(movable, key=lambda n: depth[n])   # first deepest joint, URDF order
    return _end_frame(summary, last, chosen)


def read_urdf_file(path: str) -> str:
    """Read a URDF file with a size limit; errors name the problem, not the path."""
    if not isinstance(path, str) or not path:
        raise ValueError("urdf_path: empty path")
    if not os.path.exists(path):
        raise ValueError("urdf_path: file does not exist")
    if os.path.isdir(path):
        raise ValueError("urdf_path: is a directory, expected a URDF file")
    if not os.path.isfile(path):
        raise ValueError("urdf_path: not a regular file")
    size = os.path.getsize(path)
    if size > MAX_URDF_BYTES:
        raise ValueError(
            f"urdf_path: file is {size} bytes, larger than the {MAX_URDF_BYTES}-byte limit"
        )
    try:
        with open(path, "r", encoding="utf-8") as handle:
            return handle.read()
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"urdf_path: cannot read file ({type(exc).__name__})") from None


def _floats(text: str | None, count: int, what: str) -> np.ndarray:
    try:
        values = np.array([float(x) for x in (text or "").split()], dtype=float)
    except ValueError:
        raise ValueError(f"{what}: expected {count} numbers, got {text!r}") from None
    if values.size != count:
        raise ValueError(f"{what}: expected {count} numbers, got {values.size}")
    if not np.all(np.isfinite(values)):
        raise ValueError(f"{what}: non-finite value in {text!r}")
    return values


def _attr_float(elem: ET.Element | None, attr: str, what: str) -> float | None:
    if elem is None or elem.get(attr) is None:
        return None
    return float(_floats(elem.get(attr), 1, what)[0])


def _rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def read_link(elem: ET.Element) -> LinkInfo:
    """A ``<link>`` element's inertial data as written, without physical checks.

    Raises ``ValueError`` only for what cannot be read (missing ``<mass>`` or
    ``<inertia>`` attributes, non-numbers); ``link_problems`` judges the values.
    The inertia is rotated into the link frame (about the COM, kg·m²).
    """
    name = elem.get("name") or ""
    info = LinkInfo(name=name)
    inertial = elem.find("inertial")
    if inertial is None:
        return info
    info.has_inertial = True
    mass_elem = inertial.find("mass")
    if mass_elem is None or mass_elem.get("value") is None:
        raise ValueError(f"link '{name}': <inertial> without <mass value=...>")
    info.mass = float(_floats(mass_elem.get("value"), 1, f"link '{name}' mass")[0])
    origin = inertial.find("origin")
    rot = np.eye(3)
    if origin is not None:
        if origin.get("xyz") is not None:
            info.com = _floats(origin.get("xyz"), 3, f"link '{name}' inertial origin xyz")
        if origin.get("rpy") is not None:
            rot = _rpy_matrix(_floats(origin.get("rpy"), 3, f"link '{name}' inertial origin rpy"))
    inertia = inertial.find("inertia")
    if inertia is None:
        raise ValueError(f"link '{name}': <inertial> without <inertia>")
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    vals = {}
    for key in keys:
        value = inertia.get(key)
        if value is None:
            raise ValueError(f"link '{name}': inertia attribute '{key}' missing")
        vals[key] = float(_floats(value, 1, f"link '{name}' inertia {key}")[0])
    local = np.array([
        [vals["ixx"], vals["ixy"], vals["ixz"]],
        [vals["ixy"], vals["iyy"], vals["iyz"]],
        [vals["ixz"], vals["iyz"], vals["izz"]],
    ])
    info.inertia = rot @ local @ rot.T
    return info


#: a negative principal moment no larger than this share of the link's largest (or than
#: ROUNDOFF_ABS kg·m²) is round-off of a positive semi-definite inertia: treated as zero
ROUNDOFF_REL, ROUNDOFF_ABS = 1e-6, 1e-12


def link_problems(info: LinkInfo) -> list[tuple[str, str]]:
    """What Pinocchio's dynamics cannot use: negative mass, a negative principal moment.

    Accepted as written by ROS descriptions: mass 0 with zero inertia (a frame
    link such as ``tool0``, as if ``<inertial>`` were absent) and a point mass
    (zero inertia about its COM).  A negative principal moment of round-off size
    (``ROUNDOFF_REL``, ``ROUNDOFF_ABS``) is rule ``inertia_roundoff`` (a warning;
    ``clamped_inertia`` gives the matrix the model uses).  A moving subtree
    without mass or inertia is caught later, by the mass-matrix check of ``RobotModel``.
    """
    if not info.has_inertial:
        return []
    problems = []
    principal = np.linalg.eigvalsh(info.inertia)
    if info.mass < 0.0 or (info.mass == 0.0 and np.any(info.inertia != 0.0)):
        problems.append(("mass", f"link '{info.name}': mass must be positive, got {info.mass} kg"))
    if principal[0] < -1e-12 * abs(principal[-1]):     # below rounding of a PSD matrix
        moments = np.array2string(principal, precision=4)
        if -principal[0] <= max(ROUNDOFF_REL * abs(principal[-1]), ROUNDOFF_ABS):
            problems.append(("inertia_roundoff",
                f"link '{info.name}': inertia has a negative principal moment of round-off size "
                f"(principal moments {moments} kg·m²); treated as zero"))
        else:
            problems.append(("inertia",
                f"link '{info.name}': inertia is not positive definite "
                f"(principal moments {moments} kg·m²)"))
    return problems


def clamped_inertia(inertia: np.ndarray) -> np.ndarray:
    """``inertia`` with its negative principal moments set to zero (same axes)."""
    moments, axes = np.linalg.eigh(inertia)
    return (axes * np.maximum(moments, 0.0)) @ axes.T


def triangle_inequality_violation(info: LinkInfo) -> str | None:
    """A message when the principal moments break I3 <= I1 + I2 (physically impossible)."""
    if not info.has_inertial:
        return None
    principal = np.linalg.eigvalsh(info.inertia)
    tol = 1e-9 * max(principal[-1], 1e-12)
    if principal[2] > principal[0] + principal[1] + tol:
        return (
            f"link '{info.name}': inertia violates the triangle inequality "
            f"(principal moments {np.array2string(principal, precision=4)} kg·m²)"
        )
    return None


def read_joint(elem: ET.Element) -> JointInfo:
    """A ``<joint>`` element as written, without checking type or value ranges.

    Raises ``ValueError`` only for what cannot be read (no parent/child link,
    non-numbers); ``joint_problems`` judges the values.
    """
    name = elem.get("name") or ""
    jtype = elem.get("type") or ""
    parent = elem.find("parent")
    child = elem.find("child")
    if parent is None or child is None or not parent.get("link") or not child.get("link"):
        raise ValueError(f"joint '{name}': needs <parent link=...> and <child link=...>")
    info = JointInfo(name=name, type=jtype, parent=parent.get("link"), child=child.get("link"))
    origin = elem.find("origin")
    if origin is not None and origin.get("xyz") is not None:
        info.origin = _floats(origin.get("xyz"), 3, f"joint '{name}' origin xyz")
    limit = elem.find("limit")
    info.effort = _attr_float(limit, "effort", f"joint '{name}' limit effort")
    info.velocity = _attr_float(limit, "velocity", f"joint '{name}' limit velocity")
    info.lower = _attr_float(limit, "lower", f"joint '{name}' limit lower")
    info.upper = _attr_float(limit, "upper", f"joint '{name}' limit upper")
    dynamics = elem.find("dynamics")
    info.damping = _attr_float(dynamics, "damping", f"joint '{name}' dynamics damping") or 0.0
    info.friction = _attr_float(dynamics, "friction", f"joint '{name}' dynamics friction") or 0.0
    mimic = elem.find("mimic")
    if mimic is not None:
        info.mimic = mimic.get("joint") or "?"
        multiplier = _attr_float(mimic, "multiplier", f"joint '{name}' mimic multiplier")
        info.mimic_multiplier = 1.0 if multiplier is None else multiplier
        info.mimic_offset = _attr_float(mimic, "offset", f"joint '{name}' mimic offset") or 0.0
    return info


def joint_problems(info: JointInfo) -> list[tuple[str, str]]:
    """(rule, message) of an unsupported joint type, negative limits, damping or friction."""
    problems = []
    if info.type in ("planar", "floating"):
        problems.append(("joint_type",
            f"joint '{info.name}': type '{info.type}' is not supported: armdyn models a robot on "
            "a fixed base; make this joint fixed (a mobile base: describe the arm on a fixed "
            "base, the base's motion comes from odometry)"))
    elif info.type not in SUPPORTED_JOINT_TYPES:
        problems.append(("joint_type",
            f"joint '{info.name}': type '{info.type}' is not supported for a fixed-base arm "
            f"(supported: {', '.join(SUPPORTED_JOINT_TYPES)})"
        ))
    for label, value in (("effort", info.effort), ("velocity", info.velocity)):
        if value is not None and value < 0.0:
            problems.append(("negative_limit",
                             f"joint '{info.name}': limit {label} must be >= 0, got {value}"))
    if info.damping < 0.0 or info.friction < 0.0:
        problems.append(("negative_dynamics",
                         f"joint '{info.name}': dynamics damping and friction must be >= 0"))
    return problems


# ------------------------------------------------------------------- rules
ERROR, WARNING, NOTE = "error", "warning", "note"
SEVERITIES = (ERROR, WARNING, NOTE)
MOVABLE = ("revolute", "continuous", "prismatic")
#: slack (m) added to twice the child-joint reach in the COM / gyration rule
SIZE_SLACK = 0.5

#: Every finding about a URDF, one rule each: (severity, what it catches).
#: ``error``: armdyn_node refuses the model (at start-up: exit 1; on the topic: the
#: message is rejected); ``warning``: the node loads the model and logs the finding;
#: ``note``: information, printed by ``armdyn check`` only.  The node and
#: ``armdyn check`` both take their findings, with these words, from ``review_urdf``.
RULES: dict[str, tuple[str, str]] = {
    "unnamed": (ERROR, "a `<link>` or `<joint>` without a name"),
    "duplicate": (ERROR, "a link or joint name defined twice"),
    "unreadable": (ERROR, "an element whose values cannot be read (missing attribute, not a number)"),
    "mass": (ERROR, "negative mass, or mass 0 with a non-zero inertia"),
    "inertia": (ERROR, "inertia not positive (semi-)definite on a link that moves with a joint"),
    "inertia_roundoff": (WARNING, "a negative principal moment of round-off size (below 1e-6 of "
                                  "the link's largest or 1e-12 kg·m²): treated as zero"),
    "triangle_inequality": (WARNING, "principal moments breaking I3 <= I1 + I2 (no rigid body has "
                                     "them; published URDFs have such links and still simulate)"),
    "joint_type": (ERROR, "a joint type other than revolute, continuous, prismatic, fixed"),
    "negative_limit": (ERROR, "a negative effort or velocity limit"),
    "negative_dynamics": (ERROR, "negative damping or friction"),
    "unknown_link": (ERROR, "a joint referring to a link that does not exist"),
    "two_parents": (ERROR, "a link with two parent joints"),
    "root_count": (ERROR, "not exactly one root link"),
    "disconnected": (ERROR, "links not connected to the root (a cycle)"),
    "mimic": (NOTE, "a mimic joint: it follows its joint (multiplier·q + offset) and is no state "
                    "variable; its effort counts in its joint's"),
    "mimic_fixed": (NOTE, "a `<mimic>` tag on a fixed joint (ignored)"),
    "mimic_target": (ERROR, "a mimic joint whose joint is missing, fixed, continuous or a mimic "
                            "joint itself"),
    "limit_missing": (ERROR, "a revolute or prismatic joint (or any `<limit>`) without effort and "
                             "velocity: Pinocchio's URDF parser refuses the model"),
    "no_limit": (WARNING, "a continuous joint without `<limit>`: no effort limit to check against"),
    "zero_limit": (WARNING, "an effort or velocity limit of 0, read as no limit"),
    "empty_range": (ERROR, "lower limit above the upper limit"),
    "massless_subtree": (ERROR, "a movable joint that moves only massless links (M(q) singular)"),
    "massless_carrier": (WARNING, "a massless moving link carrying movable joints (usually a "
                                  "forgotten `<inertial>`)"),
    "com_far": (WARNING, "a centre of mass beyond the link's size bound 2 r + 0.5 m (units or "
                         "frame mistake)"),
    "gyration": (WARNING, "a radius of gyration beyond the link's size bound (kg·mm² for kg·m²?)"),
    "continuous": (NOTE, "a continuous joint (unbounded angle)"),
}


@dataclass(frozen=True)
class Finding:
    """One finding: the rule (severity from ``RULES``), its subject and the full message.

    ``message`` starts with the subject (``link 'l1': ...``, ``joint 'j2': ...``,
    ``robot_description: ...``), so it reads the same in a log line and a report.
    """

    rule: str
    subject: str
    message: str

    @property
    def severity(self) -> str:
        return RULES[self.rule][0]


@dataclass
class UrdfReview:
    """Everything ``review_urdf`` read and found, each problem a ``Finding``."""

    name: str
    links: dict[str, LinkInfo]
    joints: dict[str, JointInfo]
    roots: list[str]
    children: dict[str, list[JointInfo]]
    subtree_mass: dict[str, float]
    findings: list[Finding]

    def of(self, severity: str) -> list[Finding]:
        return [f for f in self.findings if f.severity == severity]


def size_bound(children: list[JointInfo]) -> tuple[float, float]:
    """(r, 2 r + SIZE_SLACK): r = distance from the link origin to its farthest child joint (m)."""
    reach = max((float(np.linalg.norm(j.origin)) for j in children), default=0.0)
    return reach, 2.0 * reach + SIZE_SLACK


class _Collector:
    def __init__(self):
        self.findings: list[Finding] = []

    def add(self, rule: str, subject: str, message: str) -> None:
        if not message.startswith(subject):
            message = f"{subject}: {message}"
        self.findings.append(Finding(rule, subject, message))


def _link_findings(info: LinkInfo, add, rigid: bool) -> None:
    """Mass and inertia findings; a link rigid to the root is not judged by its inertia, which
    enters no joint torque (its mass still counts in the base wrench)."""
    subject = f"link '{info.name}'"
    if not info.has_inertial:
        return
    for rule, problem in link_problems(info):
        if not (rigid and rule in ("inertia", "inertia_roundoff")):
            add(rule, subject, problem)
    if rigid:
        return
    problem = triangle_inequality_violation(info)
    if problem:
        add("triangle_inequality", subject, problem)


def _joint_findings(info: JointInfo, has_limit: bool, add) -> None:
    subject = f"joint '{info.name}'"
    for rule, problem in joint_problems(info):
        add(rule, subject, problem)
    if info.mimic is not None and info.type not in MOVABLE:
        add("mimic_fixed", subject, f"<mimic joint=\"{info.mimic}\"> on a {info.type} joint: "
            "ignored")
    if info.type not in MOVABLE:
        return
    if info.type == "continuous":
        add("continuous", subject, "continuous joint: unbounded angle (Pinocchio stores cos/sin; "
            "armdyn takes and returns the angle in rad)")
    missing = [key for key in ("effort", "velocity") if getattr(info, key) is None]
    if missing and (has_limit or info.type != "continuous"):
        add("limit_missing", subject, f"a {info.type} joint needs <limit effort=... velocity=...> "
            f"(URDF spec; Pinocchio's URDF parser refuses the model): {' and '.join(missing)} "
            "missing")
    elif missing:
        add("no_limit", subject, "continuous joint without <limit effort=... velocity=...>: "
            "effort checks skip this joint")
    for key in ("effort", "velocity"):
        if getattr(info, key) == 0.0:
            add("zero_limit", subject, f"<limit {key}=\"0\">: armdyn reads 0 as no limit")
    if (info.type != "continuous" and info.lower is not None and info.upper is not None
            and info.lower > info.upper):
        add("empty_range", subject, f"limit lower {info.lower:.4g} > upper {info.upper:.4g}")


def _read_elements(root: ET.Element, add):
    links: dict[str, LinkInfo] = {}
    for k, elem in enumerate(root.findall("link")):
        name = elem.get("name") or ""
        if not name:
            add("unnamed", f"link #{k}", "a <link> has no name")
            continue
        subject = f"link '{name}'"
        if name in links:
            add("duplicate", subject, "defined twice")
            continue
        try:
            info = read_link(elem)
        except ValueError as exc:
            add("unreadable", subject, str(exc))
            info = LinkInfo(name=name)  # counted as massless from here on
        links[name] = info
    joints: dict[str, JointInfo] = {}
    limited: set[str] = set()
    parent_of: dict[str, str] = {}
    for k, elem in enumerate(root.findall("joint")):
        name = elem.get("name") or ""
        if not name:
            add("unnamed", f"joint #{k}", "a <joint> has no name")
            continue
        subject = f"joint '{name}'"
        if name in joints:
            add("duplicate", subject, "defined twice")
            continue
        try:
            info = read_joint(elem)
        except ValueError as exc:
            add("unreadable", subject, str(exc))
            continue
        unknown = [end for end in (info.parent, info.child) if end not in links]
        for end in unknown:
            add("unknown_link", subject, f"refers to unknown link '{end}'")
        if unknown:
            continue
        if info.child in parent_of:
            add("two_parents", f"link '{info.child}'", f"has two parent joints "
                f"('{parent_of[info.child]}' and '{name}')")
            continue
        if elem.find("limit") is not None:
            limited.add(name)
        parent_of[info.child] = name
        joints[name] = info
    return links, joints, parent_of, limited


def _tree(links, joints, parent_of, add):
    roots = [name for name in links if name not in parent_of]
    if not links:
        add("root_count", "robot_description", "no <link> elements")
    elif len(roots) != 1:
        listed = ", ".join(sorted(roots)[:5]) if roots else "none: the joints form a cycle"
        add("root_count", "robot_description",
            f"expected exactly one root link, found {len(roots)} ({listed})")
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
    if lost and roots:
        add("disconnected", "robot_description",
            "links not connected to the root (cycle): " + ", ".join(lost[:5]))
    return roots, children


def rigid_to_root(roots, children) -> set[str]:
    """Links joined to a root by fixed joints only (they never move)."""
    rigid, stack = set(), list(roots)
    while stack:
        link = stack.pop()
        if link not in rigid:
            rigid.add(link)
            stack.extend(j.child for j in children.get(link, ()) if j.type not in MOVABLE)
    return rigid


def _mimic_findings(joints: dict[str, JointInfo], add) -> None:
    """Each movable mimic joint: a note, or an error when its joint cannot lead it."""
    for info in joints.values():
        if info.mimic is None or info.type not in MOVABLE:
            continue
        subject = f"joint '{info.name}'"
        leader = joints.get(info.mimic)
        why = None
        if leader is None:
            why = "which is no joint of the URDF"
        elif leader.type not in MOVABLE:
            why = f"which is a {leader.type} joint"
        elif leader.mimic is not None and leader.type in MOVABLE:
            why = f"which is a mimic joint itself (of '{leader.mimic}'); mimic its joint directly"
        elif "continuous" in (info.type, leader.type):
            why = "and mimic joints of continuous joints are not supported; make them revolute"
        if why:
            add("mimic_target", subject, f"mimics '{info.mimic}', {why}")
        else:
            add("mimic", subject, f"follows '{info.mimic}' (position = {info.mimic_multiplier:g}·q "
                f"{'+' if info.mimic_offset >= 0 else '-'} {abs(info.mimic_offset):g}); no state "
                f"variable, its effort counts in '{info.mimic}'s")


def _masses(links, joints, children, add) -> dict[str, float]:
    """Subtree masses (kg); massless moving subtrees and massless carriers."""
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
            add("massless_subtree", f"joint '{joint.name}'",
                f"moves no mass: link '{child}' and everything behind it are massless, "
                "so the mass matrix M(q) is singular")
        elif not links[child].has_inertial and moves_below[child]:
            add("massless_carrier", f"link '{child}'",
                f"massless link moved by '{joint.name}' carries movable joints "
                f"({subtree[child]:.4g} kg behind it): usually a missing <inertial>")
    return subtree


def _sizes(info: LinkInfo, children: list[JointInfo], add) -> None:
    if not (info.has_inertial and info.mass > 0):
        return
    reach, bound = size_bound(children)
    subject = f"link '{info.name}'"
    distance = float(np.linalg.norm(info.com))
    if distance > bound:
        add("com_far", subject, f"centre of mass {distance:.4g} m from the link origin, beyond "
            f"2 x {reach:.4g} m + {SIZE_SLACK} m (units or frame mistake?)")
    gyration = float(np.sqrt(max(np.linalg.eigvalsh(info.inertia)[-1], 0.0) / info.mass))
    if gyration > bound:
        add("gyration", subject, f"radius of gyration {gyration:.4g} m exceeds {bound:.4g} m "
            "(inertia in kg·mm² or g·cm² instead of kg·m²?)")


def parse_urdf_root(xml: str) -> ET.Element:
    """The ``<robot>`` element of URDF XML; ``ValueError`` when it cannot be read as a URDF."""
    if not isinstance(xml, str) or not xml.strip():
        raise ValueError("robot_description: empty URDF")
    if len(xml) > MAX_URDF_BYTES:
        raise ValueError(f"robot_description: larger than {MAX_URDF_BYTES} bytes")
    if "<!ENTITY" in xml:
        raise ValueError("robot_description: XML entity declarations are not allowed")
    try:
        root = ET.fromstring(xml)
    except ET.ParseError as exc:
        raise ValueError(f"robot_description: not well-formed XML ({exc})") from None
    if root.tag != "robot":
        raise ValueError(f"robot_description: root element is <{root.tag}>, expected <robot>")
    return root


def review_urdf(root: ET.Element) -> UrdfReview:
    """Every finding of ``RULES`` in a parsed URDF (all of them, not only the first)."""
    collector = _Collector()
    add = collector.add
    links, joints, parent_of, limited = _read_elements(root, add)
    for joint in joints.values():
        _joint_findings(joint, joint.name in limited, add)
    roots, children = _tree(links, joints, parent_of, add)
    rigid = rigid_to_root(roots, children)
    for info in links.values():
        _link_findings(info, add, info.name in rigid)
    _mimic_findings(joints, add)
    subtree = _masses(links, joints, children, add)
    for info in links.values():
        if info.name not in roots:   # the root never moves: its inertia enters no joint torque
            _sizes(info, children[info.name], add)
    return UrdfReview(root.get("name") or "", links, joints, roots, children, subtree,
                      collector.findings)


def inspect_urdf(xml: str) -> UrdfSummary:
    """Parse and check a URDF string; ``ValueError`` with the first error of ``RULES``.

    Warnings (``RULES`` severity ``warning``, e.g. a triangle-inequality
    violation) are returned in ``UrdfSummary.warnings`` for the loader to log;
    notes are left to ``armdyn check``.
    """
    root = parse_urdf_root(xml)
    review = review_urdf(root)
    errors = review.of(ERROR)
    if errors:
        raise ValueError(errors[0].message)
    roundoff = [f.subject for f in review.findings if f.rule == "inertia_roundoff"]
    return UrdfSummary(review.name, review.roots[0], review.links, review.joints,
                       [f.message for f in review.of(WARNING)],
                       _clamp_inertias(root, roundoff) if roundoff else xml)


def without_mimic(xml: str, joints) -> str:
    """The URDF with the ``<mimic>`` tags of ``joints`` removed (they become independent)."""
    root = parse_urdf_root(xml)
    for elem in root.findall("joint"):
        if elem.get("name") in joints:
            for tag in elem.findall("mimic"):
                elem.remove(tag)
    return ET.tostring(root, encoding="unicode")


_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def _clamp_inertias(root: ET.Element, subjects: list[str]) -> str:
    """The URDF with the ``<inertia>`` of the links named by ``subjects`` clamped to PSD."""
    for elem in root.findall("link"):
        if f"link '{elem.get('name') or ''}'" not in subjects:
            continue
        inertia = elem.find("inertial/inertia")
        v = {k: float(inertia.get(k)) for k in _INERTIA_KEYS}
        local = np.array([[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]],
                          [v["ixz"], v["iyz"], v["izz"]]])
        fixed = clamped_inertia(local)
        for key, (i, j) in zip(_INERTIA_KEYS, ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))):
            inertia.set(key, repr(float(fixed[i, j])))
    return ET.tostring(root, encoding="unicode")
