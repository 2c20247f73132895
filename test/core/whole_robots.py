"""Robot descriptions of the whole-robot tests, written here from published parameters.

Nothing is copied from a third-party description; each robot is generated from
numbers published by its maker (cited at each function), with inertias
approximated as solid cylinders or boxes of the link's size:

* ``panda_gripper()``: a Panda-like 7-DoF arm with its hand, whose second finger
  mimics the first (``panda_finger_joint2`` follows ``panda_finger_joint1``),
  as Franka's own description ships it.
* ``two_arm_torso()``: a torso with a lift joint and a two-joint head, and two
  UR5e-like arms, each with a two-finger gripper whose right finger mimics the
  left, tool frames ``<side>_tool0`` and ``<side>_gripper_tcp``.
* ``gripper(multiplier, offset)``: a palm fixed to the world with two fingers
  on prismatic joints, the second mimicking the first: the closed-form case.
"""

from __future__ import annotations

import math

import numpy as np

PI = math.pi


def _inertial(mass, com=(0.0, 0.0, 0.0), moments=None, radius=0.05, length=0.1) -> str:
    if moments is None:   # solid cylinder along z: (m/12)(3r² + l²), (m/12)(3r² + l²), m r²/2
        side = mass * (3.0 * radius ** 2 + length ** 2) / 12.0
        moments = (side, side, 0.5 * mass * radius ** 2)
    ixx, iyy, izz = moments
    return (f'<inertial><origin xyz="{com[0]:.6g} {com[1]:.6g} {com[2]:.6g}" rpy="0 0 0"/>'
            f'<mass value="{mass:.6g}"/><inertia ixx="{ixx:.6g}" ixy="0" ixz="0" '
            f'iyy="{iyy:.6g}" iyz="0" izz="{izz:.6g}"/></inertial>')


def _link(name, inertial="") -> str:
    return f'  <link name="{name}">{inertial}</link>\n'


def _joint(name, kind, parent, child, xyz=(0, 0, 0), rpy=(0, 0, 0), axis=(0, 0, 1),
           limit=None, mimic=None) -> str:
    text = (f'  <joint name="{name}" type="{kind}"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="{xyz[0]:.6g} {xyz[1]:.6g} {xyz[2]:.6g}" '
            f'rpy="{rpy[0]:.6g} {rpy[1]:.6g} {rpy[2]:.6g}"/>')
    if kind != "fixed":
        text += f'<axis xyz="{axis[0]:g} {axis[1]:g} {axis[2]:g}"/>'
    if limit is not None:
        lower, upper, effort, velocity = limit
        text += (f'<limit lower="{lower:.6g}" upper="{upper:.6g}" effort="{effort:g}" '
                 f'velocity="{velocity:g}"/>')
    if mimic is not None:
        joint, multiplier, offset = mimic
        text += f'<mimic joint="{joint}" multiplier="{multiplier:g}" offset="{offset:g}"/>'
    return text + "</joint>\n"


def panda_gripper() -> str:
    """A Panda-like arm with its hand.

    Kinematics and limits: Franka Emika, "Robot and interface specifications"
    (FCI documentation: modified Denavit-Hartenberg parameters a, d, alpha;
    joint position, velocity and torque limits).  Link masses and centres of
    mass: C. Gaz, M. Cognetti, A. Oliva, P. Robuffo Giordano, A. De Luca,
    "Dynamic Identification of the Franka Emika Panda Robot With Retrieval of
    Feasible Parameters Using Penalty-Based Optimization", IEEE RA-L 4(4),
    2019, table of identified parameters (rounded).  Hand: 0.73 kg, fingers
    0.015 kg, 0.04 m stroke per finger, TCP 0.1034 m from the flange (Franka
    Hand data sheet).  Inertias: cylinders of the link's size (approximation).
    """
    # (a_{i-1}, d_i, alpha_{i-1}) of joints 1..7 and the flange
    mdh = [(0.0, 0.333, 0.0), (0.0, 0.0, -PI / 2), (0.0, 0.316, PI / 2), (0.0825, 0.0, PI / 2),
           (-0.0825, 0.384, -PI / 2), (0.0, 0.0, PI / 2), (0.088, 0.0, PI / 2), (0.0, 0.107, 0.0)]
    limits = [(-2.8973, 2.8973), (-1.7628, 1.7628), (-2.8973, 2.8973), (-3.0718, -0.0698),
              (-2.8973, 2.8973), (-0.0175, 3.7525), (-2.8973, 2.8973)]
    efforts = [87, 87, 87, 87, 12, 12, 12]
    velocities = [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]
    masses = [4.970684, 0.646926, 3.228604, 3.587895, 1.225946, 1.666555, 0.735522]
    coms = [(0.0039, 0.0021, -0.1750), (-0.0031, -0.0287, 0.0035), (0.0275, 0.0392, -0.0665),
            (-0.0532, 0.1044, 0.0275), (-0.0120, 0.0410, -0.0383), (0.0601, -0.0141, -0.0105),
            (0.0105, -0.0043, 0.0616)]
    xml = '<?xml version="1.0"?>\n<robot name="panda_gripper">\n'
    xml += _link("panda_link0", _inertial(2.9, (-0.025, 0.0, 0.06), radius=0.1, length=0.15))
    for i in range(7):
        a, d, alpha = mdh[i]
        xyz = (a, -d * math.sin(alpha), d * math.cos(alpha))
        xml += _link(f"panda_link{i + 1}", _inertial(masses[i], coms[i], radius=0.06, length=0.2))
        xml += _joint(f"panda_joint{i + 1}", "revolute", f"panda_link{i}", f"panda_link{i + 1}",
                      xyz, (alpha, 0, 0), limit=(*limits[i], efforts[i], velocities[i]))
    a, d, alpha = mdh[7]
    xml += _link("panda_link8")
    xml += _joint("panda_joint8", "fixed", "panda_link7", "panda_link8", (a, 0.0, d))
    xml += _link("panda_hand", _inertial(0.73, (0.0, 0.0, 0.03), radius=0.03, length=0.2))
    xml += _joint("panda_hand_joint", "fixed", "panda_link8", "panda_hand", rpy=(0, 0, -PI / 4))
    xml += _link("panda_hand_tcp")
    xml += _joint("panda_hand_tcp_joint", "fixed", "panda_hand", "panda_hand_tcp", (0, 0, 0.1034))
    finger = _inertial(0.015, (0.0, 0.01, 0.02), (2.4e-6, 2.4e-6, 8e-7))
    xml += _link("panda_leftfinger", finger)
    xml += _link("panda_rightfinger", finger.replace('xyz="0 0.01 0.02"', 'xyz="0 -0.01 0.02"'))
    xml += _joint("panda_finger_joint1", "prismatic", "panda_hand", "panda_leftfinger",
                  (0, 0, 0.0584), axis=(0, 1, 0), limit=(0.0, 0.04, 100, 0.2))
    xml += _joint("panda_finger_joint2", "prismatic", "panda_hand", "panda_rightfinger",
                  (0, 0, 0.0584), axis=(0, -1, 0), limit=(0.0, 0.04, 100, 0.2),
                  mimic=("panda_finger_joint1", 1.0, 0.0))
    return xml + "</robot>\n"


PANDA_ARM = [f"panda_joint{i}" for i in range(1, 8)]


def _ur5e_arm(side: str, parent: str, xyz, rpy) -> str:
    """One UR5e-like arm with a gripper, prefixed ``<side>_``.

    Kinematics, masses and centres of mass: Universal Robots, "DH parameters
    for calculations of kinematics and dynamics" (UR5e: d1 0.1625, a2 -0.425,
    a3 -0.3922, d4 0.1333, d5 0.0997, d6 0.0996 m; masses 3.761, 8.058, 2.846,
    1.37, 1.3, 0.365 kg); limits from the UR5e technical specifications (150 /
    150 / 150 / 28 / 28 / 28 N·m, 180 °/s).  Gripper: a two-finger gripper of
    Robotiq 2F-85 size (0.925 kg, 85 mm stroke, i.e. 0.0425 m per finger, 235 N
    grip force, 0.15 m/s; Robotiq 2F-85 specifications), TCP 0.15 m from the
    flange.  Inertias: cylinders of the link's size (approximation).
    """
    # standard DH: (d_i, a_i, alpha_i); joint i+1's origin is TransZ(d_i) TransX(a_i) RotX(alpha_i)
    dh = [(0.1625, 0.0, PI / 2), (0.0, -0.425, 0.0), (0.0, -0.3922, 0.0), (0.1333, 0.0, PI / 2),
          (0.0997, 0.0, -PI / 2), (0.0996, 0.0, 0.0)]
    masses = [3.761, 8.058, 2.846, 1.37, 1.3, 0.365]
    coms_dh = [(0.0, -0.02561, 0.00193), (0.2125, 0.0, 0.11336), (0.15, 0.0, 0.0265),
               (0.0, -0.0018, 0.01634), (0.0, 0.0018, 0.01634), (0.0, 0.0, -0.001159)]
    names = ["shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3"]
    links = ["shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link", "wrist_2_link",
             "wrist_3_link"]
    efforts = [150, 150, 150, 28, 28, 28]
    xml = ""
    previous, origin, orient = parent, xyz, rpy
    for i in range(6):
        d, a, alpha = dh[i]
        # the DH centre of mass is in frame i = TransZ(d) TransX(a) RotX(alpha) of the joint frame
        c = np.array(coms_dh[i])
        rot = np.array([[1, 0, 0], [0, math.cos(alpha), -math.sin(alpha)],
                        [0, math.sin(alpha), math.cos(alpha)]])
        com = np.array([a, 0.0, d]) + rot @ c
        link = f"{side}_{links[i]}"
        xml += _link(link, _inertial(masses[i], tuple(com), radius=0.055,
                                     length=max(abs(a), abs(d), 0.1)))
        xml += _joint(f"{side}_{names[i]}_joint", "revolute", previous, link, origin, orient,
                      limit=(-2 * PI, 2 * PI, efforts[i], PI))
        previous, origin, orient = link, (a, 0.0, d), (alpha, 0.0, 0.0)
    xml += _link(f"{side}_flange")
    xml += _joint(f"{side}_flange_joint", "fixed", previous, f"{side}_flange", origin, orient)
    xml += _link(f"{side}_tool0")
    xml += _joint(f"{side}_tool0_joint", "fixed", f"{side}_flange", f"{side}_tool0")
    xml += _link(f"{side}_gripper_base", _inertial(0.925, (0, 0, 0.04), radius=0.04, length=0.08))
    xml += _joint(f"{side}_gripper_joint", "fixed", f"{side}_tool0", f"{side}_gripper_base")
    xml += _link(f"{side}_gripper_tcp")
    xml += _joint(f"{side}_gripper_tcp_joint", "fixed", f"{side}_gripper_base",
                  f"{side}_gripper_tcp", (0, 0, 0.15))
    finger = _inertial(0.08, (0.0, 0.0, 0.02), (1.5e-5, 1.5e-5, 4e-6))
    for k, (hand, sign) in enumerate((("left", 1), ("right", -1))):
        link = f"{side}_{hand}_finger"
        xml += _link(link, finger)
        xml += _joint(f"{side}_{hand}_finger_joint", "prismatic", f"{side}_gripper_base", link,
                      (0, 0, 0.1), axis=(0, sign, 0), limit=(0.0, 0.0425, 235, 0.15),
                      mimic=(f"{side}_left_finger_joint", 1.0, 0.0) if k else None)
    return xml


def two_arm_torso() -> str:
    """A two-arm robot on a torso (lift joint, two-joint head) with grippers.

    Torso, lift travel and head: sized like published mobile manipulators'
    (0.4 m lift, 500 N; head pan/tilt of 2 kg); arms and grippers: ``_ur5e_arm``.
    """
    xml = '<?xml version="1.0"?>\n<robot name="two_arm_torso_grippers">\n'
    xml += _link("base_link", _inertial(50.0, (0, 0, 0.15), radius=0.3, length=0.3))
    xml += _link("torso_link", _inertial(15.0, (0, 0, 0.3), radius=0.15, length=0.6))
    xml += _joint("torso_lift_joint", "prismatic", "base_link", "torso_link", (0, 0, 0.3),
                  axis=(0, 0, 1), limit=(0.0, 0.4, 500, 0.1))
    xml += _link("head_pan_link", _inertial(0.5, (0, 0, 0.03), radius=0.04, length=0.06))
    xml += _joint("head_pan_joint", "revolute", "torso_link", "head_pan_link", (0, 0, 0.7),
                  limit=(-1.5, 1.5, 10, 2))
    xml += _link("head_tilt_link", _inertial(1.5, (0.03, 0, 0.05), radius=0.08, length=0.12))
    xml += _joint("head_tilt_joint", "revolute", "head_pan_link", "head_tilt_link",
                  (0, 0, 0.06), axis=(0, 1, 0), limit=(-0.8, 0.8, 10, 2))
    xml += _ur5e_arm("left", "torso_link", (0, 0.2, 0.55), (-PI / 2, 0, 0))
    xml += _ur5e_arm("right", "torso_link", (0, -0.2, 0.55), (PI / 2, 0, 0))
    return xml + "</robot>\n"


def two_arm_joints(side: str) -> list[str]:
    return [f"{side}_{n}_joint" for n in ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1",
                                           "wrist_2", "wrist_3")]


def gripper(multiplier: float = 2.0, offset: float = 0.01, m1: float = 0.3,
            m2: float = 0.2) -> str:
    """A palm fixed to the world, two fingers on prismatic joints along +x and +y; finger 2
    mimics finger 1 (position = multiplier·q1 + offset).  Point-like fingers (tiny inertia):
    each finger's joint force is mᵢ (q̈ᵢ uᵢ − g)·uᵢ in closed form."""
    xml = '<?xml version="1.0"?>\n<robot name="mimic_gripper">\n'
    xml += _link("palm", _inertial(1.0, moments=(1e-3, 1e-3, 1e-3)))
    xml += _link("finger1", _inertial(m1, moments=(1e-6, 1e-6, 1e-6)))
    xml += _link("finger2", _inertial(m2, moments=(1e-6, 1e-6, 1e-6)))
    xml += _joint("finger_joint1", "prismatic", "palm", "finger1", (0.05, 0, 0), axis=(1, 0, 0),
                  limit=(-0.1, 0.1, 50, 0.5))
    xml += _joint("finger_joint2", "prismatic", "palm", "finger2", (0, 0.05, 0), axis=(0, 1, 0),
                  limit=(-0.3, 0.3, 50, 1.0), mimic=("finger_joint1", multiplier, offset))
    xml += _link("gripper_tcp")
    xml += _joint("gripper_tcp_joint", "fixed", "palm", "gripper_tcp", (0, 0, 0.1))
    return xml + "</robot>\n"
