"""Structural and physical checks of a URDF before Pinocchio sees it.

Pinocchio's URDF parser accepts several descriptions that make dynamics
silently wrong (mimic tags ignored, negative masses, indefinite inertias,
several roots) or that crash it.  ``inspect_urdf`` parses the XML with the
standard library, checks what a fixed-base arm needs, and raises
``ValueError`` naming the link or joint at fault.  It returns a small summary
used by the model loader and by ``armdyn check``.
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
    mimic: str | None = None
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

    def children_of(self, link: str) -> list[JointInfo]:
        return [j for j in self.joints.values() if j.parent == link]


#: Frames preferred as the default tip when rigidly attached to the end of the chain,
#: in this order: REP 199's tool frame, then its mounting flange.
TOOL_FRAMES = ("tool0", "flange")


class BranchingJoints(ValueError):
    """The movable joints branch, so there is no default tip; the message names the chains' ends."""


@dataclass(frozen=True)
class TipChoice:
    """The default ``tip_frame`` and why it was chosen (one sentence, for logs and reports)."""

    frame: str
    reason: str


def choose_tip(summary: UrdfSummary, joints=None) -> TipChoice:
    """The default tip frame: the end of the single chain of movable joints.

    ``joints`` are the movable joints (default: every non-fixed URDF joint;
    joints left out are locked, i.e. rigid).  When they lie on one path from
    the root, the last of them is the chain's end and its child link ``L``
    carries everything below rigidly (REP 199 leaves such as ``flange`` and
    ``tool0``, fixed gripper fingers).  The tip is then, in this order:

    1. ``tool0``, else ``flange``, when rigidly attached to ``L``;
    2. the end of the unbranched fixed chain from ``L`` (``L``'s only child,
       its only child, ...), stopping at a leaf or at a link with several
       children (several rigid leaves and no known name: their common link).

    Fixed joints elsewhere (``base_link`` -> ``base`` at the root) do not
    matter.  Raises ``BranchingJoints`` (a ``ValueError``) naming the
    candidate tips when the movable joints branch (two arms, a multi-finger
    hand), ``ValueError`` for a name of ``joints`` that is no movable joint.
    """
    movable = ([str(j) for j in joints] if joints is not None and len(joints)
               else [n for n, j in summary.joints.items() if j.type != "fixed"])
    if not movable:
        raise ValueError("tip_frame: the URDF has no movable joints")
    for name in movable:
        if name not in summary.joints or summary.joints[name].type == "fixed":
            raise ValueError(f"joints: '{name}' is not a movable joint of the URDF")
    parent_joint = {j.child: j for j in summary.joints.values()}
    chosen = set(movable)
    above: set[str] = set()   # movable joints with another movable joint below them
    for name in movable:
        link = summary.joints[name].parent
        while link in parent_joint:
            joint = parent_joint[link]
            if joint.name in chosen:
                above.add(joint.name)
            link = joint.parent
    ends = [n for n in movable if n not in above]
    if len(ends) > 1:
        tips = ", ".join(f"'{summary.joints[n].child}' (after joint '{n}')" for n in ends)
        raise BranchingJoints(
            f"tip_frame: the movable joints branch into {len(ends)} chains ending at {tips}; "
            "set tip_frame to the frame of interest")
    last = ends[0]
    end_link = summary.joints[last].child
    rigid, stack = set(), [end_link]
    while stack:
        link = stack.pop()
        rigid.add(link)
        stack.extend(j.child for j in summary.children_of(link))
    for name in TOOL_FRAMES:
        if name in rigid and name != end_link:
            return TipChoice(name, f"'{name}' is rigidly attached to '{end_link}', the child "
                                   f"link of the last movable joint '{last}'")
    link = end_link
    children = summary.children_of(link)
    while len(children) == 1:
        link = children[0].child
        children = summary.children_of(link)
    if link == end_link:
        why = f"the child link of the last movable joint '{last}'"
    else:
        why = f"the end of the fixed chain after the last movable joint '{last}'"
    if children:
        why += (f" (its {len(children)} rigidly attached branches have no "
                f"{' or '.join(TOOL_FRAMES)})")
    return TipChoice(link, why)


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


def link_problems(info: LinkInfo) -> list[str]:
    """What Pinocchio's dynamics cannot use: negative mass, a negative principal moment.

    Accepted as written by ROS descriptions: mass 0 with zero inertia (a frame
    link such as ``tool0``, as if ``<inertial>`` were absent) and a point mass
    (zero inertia about its COM).  A moving subtree without mass or inertia is
    caught later, by the mass-matrix check of ``RobotModel``.
    """
    if not info.has_inertial:
        return []
    problems = []
    principal = np.linalg.eigvalsh(info.inertia)
    if info.mass < 0.0 or (info.mass == 0.0 and np.any(info.inertia != 0.0)):
        problems.append(f"link '{info.name}': mass must be positive, got {info.mass} kg")
    if principal[0] < -1e-12 * abs(principal[-1]):     # below rounding of a PSD matrix
        problems.append(
            f"link '{info.name}': inertia is not positive definite "
            f"(principal moments {np.array2string(principal, precision=4)} kg·m²)"
        )
    return problems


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
    return info


def joint_problems(info: JointInfo) -> list[str]:
    """Unsupported joint type, negative limits, negative damping or friction."""
    problems = []
    if info.type not in SUPPORTED_JOINT_TYPES:
        problems.append(
            f"joint '{info.name}': type '{info.type}' is not supported for a fixed-base arm "
            f"(supported: {', '.join(SUPPORTED_JOINT_TYPES)})"
        )
    for label, value in (("effort", info.effort), ("velocity", info.velocity)):
        if value is not None and value < 0.0:
            problems.append(f"joint '{info.name}': limit {label} must be >= 0, got {value}")
    if info.damping < 0.0 or info.friction < 0.0:
        problems.append(f"joint '{info.name}': dynamics damping and friction must be >= 0")
    return problems


def _read_checked(elem: ET.Element, read, problems):
    """``read(elem)``, raising ``ValueError`` with the first of ``problems(info)``."""
    info = read(elem)
    found = problems(info)
    if found:
        raise ValueError(found[0])
    return info


def inspect_urdf(xml: str) -> UrdfSummary:
    """Parse and check a URDF string; raise ``ValueError`` naming the fault.

    Checks: well-formed XML with a ``<robot>`` root, no entity declarations,
    unique names, joints referring to existing links, a single root link and
    a tree (no link with two parents), supported joint types, no mimic joints
    (they are rejected, not silently treated as independent), positive masses,
    positive-definite inertias (a triangle-inequality violation is only a
    warning: some published URDFs have one and still simulate).
    """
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
    links: dict[str, LinkInfo] = {}
    for elem in root.findall("link"):
        info = _read_checked(elem, read_link, link_problems)
        if not info.name:
            raise ValueError("robot_description: a <link> has no name")
        if info.name in links:
            raise ValueError(f"link '{info.name}': defined twice")
        links[info.name] = info
    if not links:
        raise ValueError("robot_description: no <link> elements")
    joints: dict[str, JointInfo] = {}
    parent_of: dict[str, str] = {}
    for elem in root.findall("joint"):
        info = _read_checked(elem, read_joint, joint_problems)
        if not info.name:
            raise ValueError("robot_description: a <joint> has no name")
        if info.name in joints:
            raise ValueError(f"joint '{info.name}': defined twice")
        for end in (info.parent, info.child):
            if end not in links:
                raise ValueError(f"joint '{info.name}': refers to unknown link '{end}'")
        if info.child in parent_of:
            raise ValueError(f"link '{info.child}': has two parent joints")
        parent_of[info.child] = info.name
        joints[info.name] = info
    roots = [name for name in links if name not in parent_of]
    if len(roots) != 1:
        raise ValueError(
            f"robot_description: expected exactly one root link, found {len(roots)}"
            + (f" ({', '.join(sorted(roots)[:5])})" if roots else " (the joints form a cycle)")
        )
    summary = UrdfSummary(root.get("name") or "", roots[0], links, joints, [])
    # every link must be reachable from the root (rules out cycles)
    seen, stack = set(), [roots[0]]
    while stack:
        link = stack.pop()
        seen.add(link)
        stack.extend(j.child for j in summary.children_of(link))
    if len(seen) != len(links):
        raise ValueError("robot_description: some links are not connected to the root (cycle)")
    for joint in joints.values():
        if joint.mimic is not None:
            raise ValueError(
                f"joint '{joint.name}': mimic joints are not supported (it mimics "
                f"'{joint.mimic}'); remove the <mimic> tag or make the joint fixed"
            )
        if joint.type in ("revolute", "prismatic") and (joint.effort is None
                                                        or joint.velocity is None):
            # the URDF spec requires them, and Pinocchio's parser refuses the model
            raise ValueError(
                f"joint '{joint.name}': a {joint.type} joint needs <limit effort=... "
                "velocity=...> (URDF spec)")
    for link in links.values():
        problem = triangle_inequality_violation(link)
        if problem:
            summary.warnings.append(problem)
    return summary
