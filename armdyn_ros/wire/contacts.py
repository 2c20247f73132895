"""Contact messages <-> core: ContactSurface, Contact, ContactArray.

* ``surface_from_message`` — ``armdyn_interfaces/ContactSurface`` → validated
  core ``ContactSurface`` (unit normal); ``ValueError`` names the field, e.g.
  ``contact_surfaces[0].normal: must be non-zero …``.
* ``surface_message`` — the reverse (the CLI's requests).
* ``contact_arrays`` — a simulation's ``ContactSamples`` → one ContactArray
  per output sample: header.stamp = the sample's time from the start (the
  point's ``time_from_start``: a simulation starts at time 0), frame_id =
  base frame; contacts frame-major, every (frame, surface) pair at every
  sample, separated ones included (force 0).
* ``ContactArrayWriter`` — armdyn_sim's ``~/contacts``: ``Stepper.contacts``
  → ContactArray, one message object reused (nothing is built per message
  while there are no surfaces).

Units: m, N; positions in the base frame, forces BY the surface ON the robot
in base axes.
"""

from __future__ import annotations

import numpy as np
from armdyn_interfaces.msg import Contact as ContactMsg
from armdyn_interfaces.msg import ContactArray
from armdyn_interfaces.msg import ContactSurface as ContactSurfaceMsg
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Vector3

from ..core.simulation.contact import Contact, ContactSamples, ContactSurface


def surface_from_message(msg: ContactSurfaceMsg, what: str = "contact_surfaces[0]") -> ContactSurface:
    """A validated core surface (unit normal); ``ValueError`` naming ``what``'s field."""
    p, n = msg.point, msg.normal
    return ContactSurface(msg.name, (p.x, p.y, p.z), (n.x, n.y, n.z),
                          msg.friction).checked(what)


def surface_message(surface: ContactSurface) -> ContactSurfaceMsg:
    """A core surface as a message."""
    (px, py, pz), (nx, ny, nz) = surface.point, surface.normal
    return ContactSurfaceMsg(name=surface.name, point=Point(x=float(px), y=float(py), z=float(pz)),
                             normal=Vector3(x=float(nx), y=float(ny), z=float(nz)),
                             friction=float(surface.friction))


def _contact(frame: str, surface: str, state: int, position, force, gap: float) -> ContactMsg:
    return ContactMsg(frame=frame, surface=surface, state=int(state),
                      position=Point(x=position[0], y=position[1], z=position[2]),
                      force=Vector3(x=force[0], y=force[1], z=force[2]), gap=float(gap))


def contact_arrays(samples: ContactSamples, times: np.ndarray, base_frame: str) -> list[ContactArray]:
    """One ContactArray per sample (stamp = time from the start, s → Time)."""
    stamps = np.round(np.asarray(times, dtype=float) * 1e9).astype(np.int64).tolist()
    state = samples.state.tolist()
    position = samples.position.tolist()
    force = samples.force.tolist()
    gap = samples.gap.tolist()
    pairs = samples.pairs
    out = []
    for j, ns in enumerate(stamps):
        msg = ContactArray()
        msg.header.stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        msg.header.frame_id = base_frame
        msg.contacts = [_contact(f, s, state[j][k], position[j][k], force[j][k], gap[j][k])
                        for k, (f, s) in enumerate(pairs)]
        out.append(msg)
    return out


class ContactArrayWriter:
    """Fills one reused ContactArray from ``Stepper.contacts`` (base frame ``frame_id``)."""

    def __init__(self, frame_id: str):
        self.msg = ContactArray()
        self.msg.header.frame_id = frame_id

    def fill(self, stamp, contacts: list[Contact]) -> ContactArray:
        msg = self.msg
        msg.header.stamp = stamp
        if contacts or msg.contacts:
            msg.contacts = [_contact(c.frame, c.surface, c.state, [float(x) for x in c.position],
                                     [float(x) for x in c.force], c.gap) for c in contacts]
        return msg
