"""The contact scene of ``armdyn call simulate``: surfaces, contact frames, external wrenches.

From options::

    --surface NAME:px,py,pz:nx,ny,nz[:mu]   a plane through p (base frame, m), normal n
                                           into free space, Coulomb μ (default 0.5)
    --contact-frame FRAME                  a robot frame whose origin touches (repeatable)
    --wrench FRAME:fx,fy,fz[,tx,ty,tz]     BY the environment ON the robot at FRAME's
                                           origin, in FRAME's axes (N, N·m; repeatable)

or from a YAML ``--scene`` file (the options add to it)::

    surfaces:
      - {name: table, point: [0.5, 0.0, 0.0], normal: [0, 0, 1], friction: 0.5}
    frames: [panda_link8]
    wrenches:
      - {frame: panda_link8, force: [0, 0, -10], torque: [0, 0, 0]}

Surfaces are checked here as the node checks them (``ValueError`` naming the
option or the file entry); frames and wrench frames by the node.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..core.simulation.contact import ContactSurface
from ..core.settings import CONTACT_FRICTION_DEFAULT
from .trajectory_io import _load_yaml, _number, parse_vector


@dataclass
class Scene:
    surfaces: list = field(default_factory=list)   # core ContactSurface, checked
    frames: list = field(default_factory=list)     # robot frame names
    wrenches: list = field(default_factory=list)   # (frame, [fx, fy, fz, tx, ty, tz])


def parse_surface(text: str, what: str = "--surface") -> ContactSurface:
    """``NAME:px,py,pz:nx,ny,nz[:mu]`` → a checked surface (unit normal)."""
    parts = text.split(":")
    if len(parts) not in (3, 4) or not parts[0]:
        raise ValueError(f"{what}: expected NAME:px,py,pz:nx,ny,nz[:mu], got {text!r}")
    point = parse_vector(parts[1], 3, f"{what} {parts[0]} point")
    normal = parse_vector(parts[2], 3, f"{what} {parts[0]} normal")
    mu = _number(parts[3], f"{what} {parts[0]} friction") if len(parts) == 4 \
        else CONTACT_FRICTION_DEFAULT
    return ContactSurface(parts[0], tuple(point), tuple(normal), mu).checked(f"{what} {parts[0]}")


def parse_wrench(text: str, what: str = "--wrench") -> tuple[str, list[float]]:
    """``FRAME:fx,fy,fz[,tx,ty,tz]`` → (frame, 6 values)."""
    frame, sep, values = text.partition(":")
    if not sep or not frame:
        raise ValueError(f"{what}: expected FRAME:fx,fy,fz[,tx,ty,tz], got {text!r}")
    numbers = [_number(x.strip(), f"{what} {frame}") for x in values.split(",") if x.strip()]
    if len(numbers) not in (3, 6):
        raise ValueError(f"{what} {frame}: expected 3 or 6 comma-separated numbers, got "
                         f"{len(numbers)}")
    return frame, (numbers + [0.0, 0.0, 0.0])[:6]


def read_scene(path: str) -> Scene:
    """A scene from YAML (format in the module doc)."""
    doc = _load_yaml(path)
    unknown = sorted(set(doc) - {"surfaces", "frames", "wrenches"})
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {', '.join(unknown)} (surfaces, frames, "
                         f"wrenches)")
    scene = Scene()
    for i, entry in enumerate(doc.get("surfaces") or []):
        what = f"{path}: surfaces[{i}]"
        if not isinstance(entry, dict) or "name" not in entry:
            raise ValueError(f"{what}: expected a mapping with name, point, normal[, friction]")
        for key in ("point", "normal"):
            if key not in entry:
                raise ValueError(f"{what}.{key}: missing")
        scene.surfaces.append(ContactSurface(
            str(entry["name"]), tuple(entry["point"]), tuple(entry["normal"]),
            entry.get("friction", CONTACT_FRICTION_DEFAULT)).checked(what))
    frames = doc.get("frames") or []
    if not isinstance(frames, list) or not all(isinstance(f, str) for f in frames):
        raise ValueError(f"{path}: frames: expected a list of frame names")
    scene.frames = list(frames)
    for i, entry in enumerate(doc.get("wrenches") or []):
        what = f"{path}: wrenches[{i}]"
        if not isinstance(entry, dict) or "frame" not in entry:
            raise ValueError(f"{what}: expected a mapping with frame, force[, torque]")
        force = [_number(x, f"{what}.force") for x in entry.get("force", [0, 0, 0])]
        torque = [_number(x, f"{what}.torque") for x in entry.get("torque", [0, 0, 0])]
        if len(force) != 3 or len(torque) != 3:
            raise ValueError(f"{what}: force and torque need 3 numbers each")
        scene.wrenches.append((str(entry["frame"]), force + torque))
    return scene


def scene_from_args(scene_path: str | None, surfaces, frames, wrenches) -> Scene:
    """The ``--scene`` file (if any) plus the ``--surface``/``--contact-frame``/``--wrench``."""
    scene = read_scene(scene_path) if scene_path else Scene()
    scene.surfaces += [parse_surface(s) for s in surfaces or []]
    scene.frames += list(frames or [])
    scene.wrenches += [parse_wrench(w) for w in wrenches or []]
    return scene
