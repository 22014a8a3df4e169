"""The KUKA LWR 4+ with the Shadow C5/C6 hand on a table: parameter table and URDF.

Everything here is plain data (frozen dataclasses and tuples, see ``urdf.py``); ``urdf_text()``
prints it as URDF and ``write_urdf()`` writes ``urdf/lwr_shadow.urdf`` (``mtrc urdf``).
Units: [m], [rad], [rad/s]. Sources: /work/shared/reference/robot.md (numbers quoted there).

World frame
    Origin on the floor below the arm base, z up, y falling towards the front of the robot
    (seed 4.3.4). The root link is ``world``; a fixed ``table`` link holds a box whose top face
    is at z = 0.80 m (plus the 14.2 mm KUKA base plate under the arm), reaching from the floor so
    that anything pushed through the table top collides with it.

Arm (TAMS-Group tams_lwr, robot.md 2b)
    ``lwr_arm_base_link`` stands at world (0, 0, 0.8142), rpy 0 (table 0.80 m + base plate).
    Joints ``lwr_arm_0_joint`` .. ``lwr_arm_6_joint`` (A1 A2 E1 A3 A4 A5 A6) all turn about their
    local z, with +-pi/2 rolls between the links; offsets 0.11, 0.20, 0.20, 0.20, 0.20, 0.19,
    0.078 m. Their sum is 1.178 m (TAMS; CentroEPiaggio's 0.2005 gives robot.md's 1.1785), so at
    q = 0 the flange ``lwr_arm_7_link`` is at world z = 0.8142 + 1.178 = 1.9922 m, its z axis up.
    Limits +-170/+-120 deg alternating; velocities 110 110 130 130 130 180 180 deg/s.

Hand (Shadow "classic" frame convention, right hand, robot.md 1a)
    ``forearm`` -> WRJ2 (axis y) -> ``wrist`` at z 0.4096 (C-hand) -> WRJ1 (axis x) -> ``palm``
    0.034 further: the palm origin is 0.4436 m along the forearm axis. Fingers FF MF RF on the
    palm, LF on ``lfmetacarpal`` (LFJ5 about the 35-degree tilted axis), thumb THJ5..THJ1. Joint
    names are unprefixed (``mtrc.names.HAND_JOINTS``); limits are the Shadow docs column of
    robot.md; velocity limits 2 rad/s for wrist and fingers, 4 rad/s for the thumb. For each J4,
    spreading a finger away from the middle finger is negative rotation (FF/MF axis -y, RF/LF
    axis +y). ``lfmount`` and ``thmount`` are frame-only links at the palm origin: urdfdom orders
    a link's child joints by name, and these two names sort after ``RFJ4``, so pinocchio's depth
    first joint order becomes FF, MF, RF, LF, TH, i.e. exactly ``mtrc.names.ALL_JOINTS``.

Palm frame and "palm down"
    Palm +z points along the fingers, palm +x towards the thumb side, and the palm's normal (the
    side the fingers flex towards: positive J3 turns a finger about +x, moving its tip to -y) is
    the palm frame's -y axis, ``PALM_NORMAL_IN_PALM``. "Palm down" means that normal points along
    world -z; the yaw about world z is free. The home orientation ``PALM_DOWN_QUATERNION`` also
    points the fingers along world -y (away from the arm) and the thumb towards world +x: a
    rotation of +90 deg about world x.

Hand mount
    A fixed joint ``hand_mount_joint`` from ``lwr_arm_7_link`` to ``forearm``: the 10 mm TAMS
    adapter plate (63 mm diameter, a shape of ``lwr_arm_7_link``) puts the forearm origin 0.01 m
    along the flange z, the forearm z axis continuing the flange axis, turned by
    ``HAND_MOUNT_YAW`` about it. So the palm origin is 0.4536 m beyond the flange along its axis,
    and 0.5316 m beyond the arm's wrist centre (where the A4, A5 and A6 axes meet). With the
    palm down the forearm is horizontal, so the wrist centre lies on a horizontal circle of
    radius 0.5316 m around the palm. Using the free yaw, every point of the seed's palm safe
    box (x -0.2..0.4, y -1.2..-0.8, z 1.05..1.17) is reached with every arm joint at least
    45 deg inside its limits (measured on a 3 x 3 x 3 grid; tests/kinematics checks 5 deg).
    With the home yaw kept (fingers along -y) the box's near part is out of reach: the wrist
    centre would come within 0.3 m of the shoulder axis, beyond the elbow's 120 deg; reachable
    with 5 deg margin are y <= -0.91 (x -0.2), y <= -0.94 (x 0.1), all y (x 0.4). Nearer
    targets need the palm turned by 30..60 deg about world z. A tilted or offset mount would
    not help: the hand's own 0.44 m from forearm base to palm dominates. The mount's yaw only
    shifts A6 (``lwr_arm_6_joint``); it is chosen so that A6 is near mid-range at home.

Collision model
    Every physical link carries simple primitives (boxes, cylinders, spheres), used as both
    visual and collision geometry; ``world``, ``lfmount`` and ``thmount`` are frames only.
    ``DISABLED_COLLISIONS`` lists link pairs never checked (like an SRDF's disabled pairs): links
    adjacent in the tree and pairs in contact in every configuration. Pairs of links on the same
    pinocchio joint (e.g. ``ffdistal`` and ``fftip``) are never checked anyway.

J1/J2 coupling (``mtrc.names.COUPLED_J1``)
    The Shadow hand drives each finger's J1 and J2 through one tendon (J0), with J1 <= J2. This
    model keeps J1 and J2 as independent joints: targets keep them apart (the seed's synergies
    and axis screen do) and the simulated hand tracks each. The IK treats J1 as following J2
    (J1 = J2): ``RobotModel.couple_j1``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Final

from mtrc import names
from mtrc.kinematics.urdf import (
    Box,
    Cylinder,
    Joint,
    Link,
    Material,
    Shape,
    Sphere,
    Vec3,
    to_urdf,
)

ROBOT_NAME: Final = "lwr_shadow"
PI: Final = math.pi
HALF_PI: Final = math.pi / 2


def deg(value: float) -> float:
    """Degrees to radians."""
    return math.radians(value)


# --- world and table -------------------------------------------------------------------------

TABLE_TOP_Z: Final = 0.80
"""Height of the table top above the floor [m] (robot.md 2b)."""
BASE_PLATE_THICKNESS: Final = 0.0142
"""The KUKA base plate, 275 x 275 x 14.2 mm, between table and arm base [m]."""
ARM_BASE_XYZ: Final[Vec3] = (0.0, 0.0, TABLE_TOP_Z + BASE_PLATE_THICKNESS)
"""Position of ``lwr_arm_base_link`` in world [m]; its rotation is the identity."""
TABLE_X: Final = (-0.6, 0.8)
TABLE_Y: Final = (-1.25, 0.35)
"""The table's extent in world x and y [m]: under the arm base and the whole palm safe box."""

SAFE_BOX: Final = ((-0.2, 0.4), (-1.2, -0.8), (1.05, 1.17))
"""The seed's palm safe box in world [m] (seed Table 4.3; docs/protocol.md ``arm.safe_box``)."""
HOME_PALM_POSITION: Final[Vec3] = (0.0, -1.2, 1.17)
"""The seed's home palm position (0, y_min, z_max) in world [m]."""

PALM_DOWN_QUATERNION: Final = (math.sin(PI / 4), 0.0, 0.0, math.cos(PI / 4))
"""The home palm orientation in world, [x, y, z, w]: +90 deg about x (normal down, fingers -y)."""
PALM_NORMAL_IN_PALM: Final[Vec3] = (0.0, -1.0, 0.0)
"""The palm's normal (the side the fingers flex towards) in the palm frame."""

# --- arm -------------------------------------------------------------------------------------

ARM_OFFSETS: Final = (0.11, 0.20, 0.20, 0.20, 0.20, 0.19, 0.078)
"""Distances between consecutive arm frames, base to flange [m] (TAMS tams_lwr)."""
ARM_LIMITS_DEG: Final = (170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 170.0)
ARM_VELOCITY_DEG: Final = (110.0, 110.0, 130.0, 130.0, 130.0, 180.0, 180.0)
ARM_EFFORT: Final = (500.0, 306.0, 204.0, 306.0, 204.0, 306.0, 204.0)
_ARM_ORIGINS: Final[tuple[tuple[Vec3, Vec3], ...]] = (
    ((0.0, 0.0, 0.11), (0.0, 0.0, 0.0)),
    ((0.0, 0.0, 0.20), (-HALF_PI, 0.0, 0.0)),
    ((0.0, -0.20, 0.0), (HALF_PI, 0.0, 0.0)),
    ((0.0, 0.0, 0.20), (HALF_PI, 0.0, 0.0)),
    ((0.0, 0.20, 0.0), (-HALF_PI, 0.0, 0.0)),
    ((0.0, 0.0, 0.19), (-HALF_PI, 0.0, 0.0)),
    ((0.0, -0.078, 0.0), (HALF_PI, 0.0, 0.0)),
)
"""Each arm joint's origin (xyz, rpy) in its parent link, as tams_lwr's kuka_lwr_arm.xacro."""

ARM_LINKS: Final = ("lwr_arm_base_link", *(f"lwr_arm_{i}_link" for i in range(1, 8)))

HAND_MOUNT_OFFSET: Final = 0.01
"""Thickness of the adapter plate between the flange and the hand's forearm [m]."""
HAND_MOUNT_YAW: Final = -HALF_PI
"""Rotation of the forearm frame about the flange z axis [rad]. The hand's turn about the
flange is A6 + this; a quarter turn puts A6 at -12 deg at home, near the middle of its range."""

# --- hand ------------------------------------------------------------------------------------

FOREARM_TO_WRIST: Final = 0.4096
"""WRJ2 above the forearm origin on the C5/C6 (pneumatic) hand [m] (robot.md 1a)."""
WRIST_TO_PALM: Final = 0.034
FINGER_VELOCITY: Final = 2.0
THUMB_VELOCITY: Final = 4.0
WRIST_VELOCITY: Final = 2.0
"""Hand velocity limits [rad/s] (robot.md 1a: fingers 2, thumb 4; wrist as the fingers)."""
FINGER_EFFORT: Final = 2.0
WRIST_EFFORT: Final = 10.0

HAND_LIMITS_DEG: Final[dict[str, tuple[float, float]]] = {
    "WRJ2": (-28.0, 10.0),
    "WRJ1": (-40.0, 28.0),
    "J4": (-20.0, 20.0),
    "J3": (-15.0, 90.0),
    "J2": (0.0, 90.0),
    "J1": (0.0, 90.0),
    "LFJ5": (0.0, 45.0),
    "THJ5": (-60.0, 60.0),
    "THJ4": (0.0, 70.0),
    "THJ3": (-12.0, 12.0),
    "THJ2": (-40.0, 40.0),
    "THJ1": (-15.0, 90.0),
}
"""Hand joint limits [deg], the Shadow docs column of robot.md 1a (J4..J1: every finger)."""

FINGER_BASES: Final[dict[str, tuple[Vec3, Vec3]]] = {
    "ff": ((0.033, 0.0, 0.095), (0.0, -1.0, 0.0)),
    "mf": ((0.011, 0.0, 0.099), (0.0, -1.0, 0.0)),
    "rf": ((-0.011, 0.0, 0.095), (0.0, 1.0, 0.0)),
    "lf": ((0.0, 0.0, 0.06579), (0.0, 1.0, 0.0)),
}
"""Each finger's J4 origin (in the palm; LF's in ``lfmetacarpal``) and its J4 axis."""
LFJ5_ORIGIN: Final[Vec3] = (-0.033, 0.0, 0.02071)
LFJ5_AXIS: Final[Vec3] = (0.573576, 0.0, 0.819152)
"""LFJ5 in the palm: origin [m] and the axis tilted 35 deg from palm z towards palm x."""
PROXIMAL_LENGTH: Final = 0.045
MIDDLE_LENGTH: Final = 0.025
DISTAL_LENGTH: Final = 0.026
"""Finger segment lengths J3-J2, J2-J1, J1-tip [m]."""

THJ5_ORIGIN: Final[Vec3] = (0.034, -0.0085, 0.029)
THJ5_RPY: Final[Vec3] = (0.0, PI / 4, 0.0)
THUMB_PROXIMAL_LENGTH: Final = 0.038
THUMB_MIDDLE_LENGTH: Final = 0.032
THUMB_DISTAL_LENGTH: Final = 0.0275
"""The thumb: THJ5 origin and rotation in the palm; segment lengths THJ3, THJ1, tip [m]."""

# --- shapes and colours ----------------------------------------------------------------------

MATERIALS: Final = (
    Material("lwr_orange", (1.0, 0.49, 0.0, 1.0)),
    Material("lwr_grey", (0.45, 0.45, 0.47, 1.0)),
    Material("hand_dark", (0.18, 0.18, 0.2, 1.0)),
    Material("hand_light", (0.72, 0.74, 0.78, 1.0)),
    Material("table_wood", (0.76, 0.62, 0.44, 1.0)),
)
"""Visual colours: the arm orange and grey, the hand dark with light fingers, the table wood."""


def _rod(radius: float, start: float, end: float, axis: str = "z") -> Shape:
    """A cylinder of ``radius`` from ``start`` to ``end`` along the link's ``axis`` [m]."""
    middle = (start + end) / 2
    length = abs(end - start)
    if axis == "z":
        return Shape(Cylinder(radius, length), (0.0, 0.0, middle))
    if axis == "y":
        return Shape(Cylinder(radius, length), (0.0, middle, 0.0), (HALF_PI, 0.0, 0.0))
    raise ValueError(f"axis {axis!r}")


TABLE_SHAPES: Final = (
    Shape(
        Box((TABLE_X[1] - TABLE_X[0], TABLE_Y[1] - TABLE_Y[0], TABLE_TOP_Z)),
        ((TABLE_X[0] + TABLE_X[1]) / 2, (TABLE_Y[0] + TABLE_Y[1]) / 2, TABLE_TOP_Z / 2),
    ),
    Shape(
        Box((0.275, 0.275, BASE_PLATE_THICKNESS)),
        (0.0, 0.0, TABLE_TOP_Z + BASE_PLATE_THICKNESS / 2),
    ),
)
"""The table as a block from the floor to its top (z = 0.80), and the arm's base plate [m]."""

ARM_SHAPES: Final[dict[str, tuple[Shape, ...]]] = {
    "lwr_arm_base_link": (_rod(0.07, 0.0, 0.11),),
    "lwr_arm_1_link": (_rod(0.07, 0.0, 0.20),),
    "lwr_arm_2_link": (_rod(0.07, 0.0, -0.20, "y"),),
    "lwr_arm_3_link": (_rod(0.065, 0.0, 0.20),),
    "lwr_arm_4_link": (_rod(0.065, 0.0, 0.20, "y"),),
    "lwr_arm_5_link": (_rod(0.06, 0.0, 0.115),),
    "lwr_arm_6_link": (Shape(Sphere(0.062)), _rod(0.045, 0.0, -0.078, "y")),
    "lwr_arm_7_link": (_rod(0.0315, 0.0, HAND_MOUNT_OFFSET),),
}
"""Arm segments: cylinders from joint to joint along each link (link 5 stops short of the A5
axis, whose housing is link 6's sphere); link 7 is the 10 mm adapter plate [m]."""

FINGER_RADIUS: Final = 0.009
"""Radius of the finger segments [m]: 22 mm knuckle spacing leaves 4 mm between neighbours."""
_DISTAL_RADIUS: Final = 0.0085
_THUMB_RADIUS: Final = 0.0095


def _tip_shape(radius: float) -> tuple[Shape, ...]:
    """A fingertip: a sphere whose far side is the tip frame's origin."""
    return (Shape(Sphere(radius), (0.0, 0.0, -radius)),)


HAND_SHAPES: Final[dict[str, tuple[Shape, ...]]] = {
    "forearm": (_rod(0.05, 0.0, 0.38),),
    "wrist": (Shape(Box((0.07, 0.028, 0.04)), (0.0, 0.0, 0.012)),),
    "palm": (
        Shape(Box((0.044, 0.024, 0.082)), (0.0, 0.0, 0.041)),
        Shape(Box((0.023, 0.012, 0.082)), (0.0335, 0.006, 0.041)),
        Shape(Box((0.023, 0.012, 0.016)), (0.0335, -0.006, 0.074)),
    ),
    "lfmetacarpal": (Shape(Box((0.02, 0.022, 0.045)), (0.001, 0.0, 0.0275)),),
    **{
        f"{f}{segment}": shapes
        for f in ("ff", "mf", "rf", "lf")
        for segment, shapes in (
            ("knuckle", (Shape(Sphere(0.008)),)),
            ("proximal", (_rod(FINGER_RADIUS, 0.0, PROXIMAL_LENGTH),)),
            ("middle", (_rod(FINGER_RADIUS, 0.0, MIDDLE_LENGTH),)),
            ("distal", (_rod(_DISTAL_RADIUS, 0.0, DISTAL_LENGTH - _DISTAL_RADIUS),)),
            ("tip", _tip_shape(_DISTAL_RADIUS)),
        )
    },
    "thbase": (Shape(Sphere(0.011)),),
    "thproximal": (_rod(0.0105, 0.006, 0.032),),
    "thhub": (Shape(Sphere(0.011)),),
    "thmiddle": (_rod(_THUMB_RADIUS, 0.004, THUMB_MIDDLE_LENGTH - 0.002),),
    "thdistal": (_rod(_THUMB_RADIUS, 0.0, THUMB_DISTAL_LENGTH - _THUMB_RADIUS),),
    "thtip": _tip_shape(_THUMB_RADIUS),
}
"""Hand segments: a cylindrical forearm, boxes for wrist, palm and LF metacarpal, cylinders
along the finger segments, spheres at knuckles, thumb hub and fingertips [m]. The palm is a
main box plus, on the thumb side, a back plate and the first finger's knuckle support, leaving
the front open where the thumb's base sits (as the real palm's thenar recess)."""

# --- the tree --------------------------------------------------------------------------------


def _arm_joints() -> tuple[Joint, ...]:
    joints = [Joint("lwr_arm_base_joint", "world", "lwr_arm_base_link", "fixed", ARM_BASE_XYZ)]
    for i, (xyz, rpy) in enumerate(_ARM_ORIGINS):
        limit = deg(ARM_LIMITS_DEG[i])
        joints.append(
            Joint(
                names.ARM_JOINTS[i],
                ARM_LINKS[i],
                ARM_LINKS[i + 1],
                "revolute",
                xyz,
                rpy,
                lower=-limit,
                upper=limit,
                velocity=deg(ARM_VELOCITY_DEG[i]),
                effort=ARM_EFFORT[i],
            )
        )
    joints.append(
        Joint(
            "hand_mount_joint",
            names.FLANGE_LINK,
            "forearm",
            "fixed",
            (0.0, 0.0, HAND_MOUNT_OFFSET),
            (0.0, 0.0, HAND_MOUNT_YAW),
        )
    )
    return tuple(joints)


def _hand_joint(
    name: str,
    parent: str,
    child: str,
    xyz: Vec3 = (0.0, 0.0, 0.0),
    axis: Vec3 = (1.0, 0.0, 0.0),
    rpy: Vec3 = (0.0, 0.0, 0.0),
) -> Joint:
    """A hand joint with the robot.md limits of ``name`` (per finger: by its J number)."""
    key = name if name in HAND_LIMITS_DEG else name[2:]
    lower, upper = HAND_LIMITS_DEG[key]
    if name.startswith("WR"):
        velocity, effort = WRIST_VELOCITY, WRIST_EFFORT
    elif name.startswith("TH"):
        velocity, effort = THUMB_VELOCITY, FINGER_EFFORT
    else:
        velocity, effort = FINGER_VELOCITY, FINGER_EFFORT
    return Joint(
        name, parent, child, "revolute", xyz, rpy, axis, deg(lower), deg(upper), velocity, effort
    )


def _finger_joints(finger: str, parent: str) -> tuple[Joint, ...]:
    """J4..J1 and the fixed tip joint of FF, MF, RF or LF (``finger`` lower case)."""
    prefix = finger.upper()
    xyz, axis = FINGER_BASES[finger]
    return (
        _hand_joint(f"{prefix}J4", parent, f"{finger}knuckle", xyz, axis),
        _hand_joint(f"{prefix}J3", f"{finger}knuckle", f"{finger}proximal"),
        _hand_joint(f"{prefix}J2", f"{finger}proximal", f"{finger}middle", (0, 0, PROXIMAL_LENGTH)),
        _hand_joint(f"{prefix}J1", f"{finger}middle", f"{finger}distal", (0, 0, MIDDLE_LENGTH)),
        Joint(
            f"{finger}tip_joint", f"{finger}distal", f"{finger}tip", "fixed", (0, 0, DISTAL_LENGTH)
        ),
    )


def _hand_joints() -> tuple[Joint, ...]:
    return (
        _hand_joint("WRJ2", "forearm", "wrist", (0.0, 0.0, FOREARM_TO_WRIST), (0.0, 1.0, 0.0)),
        _hand_joint("WRJ1", "wrist", "palm", (0.0, 0.0, WRIST_TO_PALM), (1.0, 0.0, 0.0)),
        *_finger_joints("ff", "palm"),
        *_finger_joints("mf", "palm"),
        *_finger_joints("rf", "palm"),
        Joint("lfmount_joint", "palm", "lfmount", "fixed"),
        _hand_joint("LFJ5", "lfmount", "lfmetacarpal", LFJ5_ORIGIN, LFJ5_AXIS),
        *_finger_joints("lf", "lfmetacarpal"),
        Joint("thmount_joint", "palm", "thmount", "fixed"),
        _hand_joint("THJ5", "thmount", "thbase", THJ5_ORIGIN, (0.0, 0.0, -1.0), THJ5_RPY),
        _hand_joint("THJ4", "thbase", "thproximal"),
        _hand_joint("THJ3", "thproximal", "thhub", (0.0, 0.0, THUMB_PROXIMAL_LENGTH)),
        _hand_joint("THJ2", "thhub", "thmiddle", axis=(0.0, -1.0, 0.0)),
        _hand_joint(
            "THJ1", "thmiddle", "thdistal", (0, 0, THUMB_MIDDLE_LENGTH), rpy=(0, 0, -HALF_PI)
        ),
        Joint("thtip_joint", "thdistal", "thtip", "fixed", (0.0, 0.0, THUMB_DISTAL_LENGTH)),
    )


JOINTS: Final[tuple[Joint, ...]] = (
    Joint("table_joint", "world", "table", "fixed"),
    *_arm_joints(),
    *_hand_joints(),
)
"""Every joint, root to leaves; the revolute ones in ``mtrc.names.ALL_JOINTS`` order."""


def _material(link: str) -> str:
    if link == "table":
        return "table_wood"
    if link.startswith("lwr_arm"):
        return "lwr_grey" if link in ("lwr_arm_base_link", names.FLANGE_LINK) else "lwr_orange"
    if link in ("forearm", "wrist", "palm", "lfmetacarpal", "thbase"):
        return "hand_dark"
    return "hand_light"


_SHAPES: Final = {"table": TABLE_SHAPES, **ARM_SHAPES, **HAND_SHAPES}
LINKS: Final[tuple[Link, ...]] = (
    Link("world"),
    *(
        Link(j.child, _SHAPES.get(j.child, ()), _material(j.child) if j.child in _SHAPES else None)
        for j in JOINTS
    ),
)
"""Every link, root first; ``world``, ``lfmount`` and ``thmount`` are frames without shapes."""

DISABLED_COLLISIONS: Final[tuple[tuple[str, str, str], ...]] = (
    ("table", "lwr_arm_base_link", "touching: the arm stands on the table"),
    ("lwr_arm_base_link", "lwr_arm_1_link", "adjacent"),
    ("lwr_arm_1_link", "lwr_arm_2_link", "adjacent"),
    ("lwr_arm_2_link", "lwr_arm_3_link", "adjacent"),
    ("lwr_arm_3_link", "lwr_arm_4_link", "adjacent"),
    ("lwr_arm_4_link", "lwr_arm_5_link", "adjacent"),
    ("lwr_arm_5_link", "lwr_arm_6_link", "adjacent"),
    ("lwr_arm_6_link", "lwr_arm_7_link", "adjacent"),
    ("lwr_arm_7_link", "forearm", "adjacent (hand mount)"),
    ("lwr_arm_6_link", "forearm", "touching through the 10 mm adapter plate"),
    ("forearm", "wrist", "adjacent"),
    ("wrist", "palm", "adjacent"),
    ("palm", "ffknuckle", "adjacent"),
    ("palm", "mfknuckle", "adjacent"),
    ("palm", "rfknuckle", "adjacent"),
    ("palm", "lfmetacarpal", "adjacent (through lfmount)"),
    ("palm", "lfknuckle", "touching: LF's knuckle sits at the palm's edge"),
    ("palm", "lfproximal", "touching: LFJ5 swings LF's base across the palm's edge"),
    ("lfmetacarpal", "lfknuckle", "adjacent"),
    *(
        pair
        for f in ("ff", "mf", "rf", "lf")
        for pair in (
            (f"{f}knuckle", f"{f}proximal", "adjacent"),
            (f"{f}proximal", f"{f}middle", "adjacent"),
            (f"{f}middle", f"{f}distal", "adjacent"),
            (f"{f}distal", f"{f}tip", "adjacent"),
            (f"{f}middle", f"{f}tip", "touching at full J1 flexion (the pad folds on J2)"),
        )
    ),
    ("palm", "thbase", "adjacent (through thmount)"),
    ("palm", "thproximal", "touching: the thumb's base sits in the palm"),
    ("thbase", "thproximal", "adjacent"),
    ("thproximal", "thhub", "adjacent"),
    ("thhub", "thmiddle", "adjacent"),
    ("thproximal", "thmiddle", "touching across the zero-length hub"),
    ("thmiddle", "thdistal", "adjacent"),
    ("thdistal", "thtip", "adjacent"),
    ("thmiddle", "thtip", "touching at full THJ1 flexion"),
)
"""Link pairs whose collisions are not checked: (link, link, reason)."""

# --- home ------------------------------------------------------------------------------------

HOME_ARM: Final = (
    1.4511582801,
    -0.9630516656,
    0.2295909718,
    1.1170663428,
    0.0267357073,
    0.4993852319,
    -0.2114202786,
)
"""Arm joints of the home pose [rad] (83.2 -55.2 13.2 64.0 1.5 28.6 -12.1 deg): the palm at
``HOME_PALM_POSITION`` with ``PALM_DOWN_QUATERNION``, elbow up (A3, ``lwr_arm_4_link``, at
z 1.35 m), no joint nearer than 56 deg to a limit, A2 A3 A5 well away from their straight
(singular) zero. Found once with scipy SLSQP: the pose as an equality constraint, minimising
sum (q_i / limit_i)^2 + 0.5 (q_E1 / limit_E1)^2 over the arm joints."""

HOME_POSE: Final[dict[str, float]] = {
    **dict(zip(names.ARM_JOINTS, HOME_ARM, strict=True)),
    **dict.fromkeys(names.HAND_JOINTS, 0.0),
}
"""Every joint of ``mtrc.names.ALL_JOINTS`` at home [rad]: the arm as ``HOME_ARM``, hand open."""

# --- URDF ------------------------------------------------------------------------------------


def urdf_text() -> str:
    """The robot's URDF as text; the same bytes on every call and every machine."""
    return to_urdf(
        ROBOT_NAME,
        LINKS,
        JOINTS,
        MATERIALS,
        comment="generated by `mtrc urdf` from mtrc/kinematics/description.py; do not edit",
    )


def write_urdf(path: Path) -> Path:
    """Write ``urdf_text()`` to ``path`` (creating its directories); return ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(urdf_text(), encoding="utf-8", newline="\n")
    return path
