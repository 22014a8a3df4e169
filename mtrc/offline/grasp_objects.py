"""Parametrised objects and contacts of the nine grasps of ``mtrc synergies build``.

Each ``GraspModel`` turns one point of its parameter box (object size, placement, aperture)
into one ``Contacts``: positions in the PALM frame [m] that named links of the hand must reach
(found by the IK: ``mtrc.offline.synergy_build``), and joint values [rad] set directly for the
fingers that take no part in the IK (fingers not in contact, in a rest flexion tied to the
object's size, and fingers whose flexion the object itself dictates).

Palm frame (``mtrc.kinematics.description``): +z along the fingers, +x towards the thumb, -y the
palm's normal (the side the fingers flex towards). A fingertip frame (``fftip``, ``thtip``) is
the far end of the tip's sphere, on the distal segment's axis.

Conventions of the targets:

- A fingertip target on a surface lies ``PAD`` out from it along the surface normal, so that
  the fingertip's sphere rests on the surface when the distal segment lies along it (a pad
  contact). Tip-to-tip contacts (tip pinch) put the tip frames on the surface itself.
- A contact on the side of a phalanx is the phalanx axis ``FINGER_RADIUS`` beside the object.
- Every model is smooth in its parameters, and its size parameter (u = 0: smallest object,
  1: largest) opens the hand: larger objects, wider apertures, less flexed rest fingers. So
  the first synergy (the largest variance) is the hand opening with the object size.

The numbers were chosen so that the IK reaches the targets of (nearly) the whole parameter box
on the robot model's hand, without self-collision; they are hand-like, not measured.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt

from mtrc.kinematics import description
from mtrc.kinematics.model import RobotModel

FloatArray = npt.NDArray[np.float64]

PAD: Final = 0.009
"""Distance of a fingertip target from the surface it presses on [m] (about the tip radius)."""
FINGER_RADIUS: Final = description.FINGER_RADIUS
"""Radius of a finger's phalanx [m] (the robot model's)."""
THUMB_RADIUS: Final = 0.0095
"""Radius of the thumb's distal segment [m] (the robot model's)."""


def _deg(value: float) -> float:
    return math.radians(value)


def _unit(vector: npt.ArrayLike) -> FloatArray:
    v = np.asarray(vector, dtype=np.float64)
    result: FloatArray = v / float(np.linalg.norm(v))
    return result


def _xz(angle: float) -> FloatArray:
    """The unit vector in the palm's x-z plane at ``angle`` [rad] from +z towards +x."""
    return np.array([math.sin(angle), 0.0, math.cos(angle)])


def _lerp(low: float, high: float, u: float) -> float:
    return low + (high - low) * u


@dataclass(frozen=True, slots=True)
class Param:
    """One parameter of a grasp's object: its range and what it means.

    Attributes:
        name: a short name (the key of the parameter values).
        low, high: the range sampled (SI units: m, or rad for angles).
        unit: ``"mm"``, ``"deg"`` or ``""`` (a factor): how the README prints the range.
        text: what the parameter is.
    """

    name: str
    low: float
    high: float
    unit: str
    text: str

    def value(self, u: float) -> float:
        """The value at ``u`` in [0, 1]."""
        return _lerp(self.low, self.high, u)

    def shown(self) -> str:
        """The range as the README prints it, e.g. ``20 .. 65 mm`` (a factor: ``0.85 .. 1.15``)."""
        scale = {"mm": 1000.0, "deg": 180.0 / math.pi}.get(self.unit, 1.0)
        return f"{self.low * scale:g} .. {self.high * scale:g} {self.unit}".rstrip()


@dataclass(frozen=True, slots=True)
class Contacts:
    """One object instance of a grasp.

    Attributes:
        targets: link -> position in the palm frame [m] that the IK should bring it to.
        set_joints: joint -> value [rad] for the joints the IK does not move (every hand joint
            of the 21 synergy joints that is not solved must be here).
    """

    targets: dict[str, FloatArray]
    set_joints: dict[str, float]


class Hand:
    """Forward kinematics of the hand in the palm frame, the arm at home and the wrist at 0.

    Args:
        model: the robot model.
    """

    def __init__(self, model: RobotModel) -> None:
        self.model = model
        self.q_home = model.home()
        self.palm_position, self.palm_rotation = model.frame_pose(self.q_home, "palm")

    def q(self, joints: Mapping[str, float]) -> FloatArray:
        """q of the home pose with ``joints`` [rad] set."""
        return self.model.q_from_dict(joints, self.q_home)

    def frame(self, joints: Mapping[str, float], link: str) -> tuple[FloatArray, FloatArray]:
        """Position [m] and rotation of ``link`` in the palm frame at ``joints`` [rad]."""
        position, rotation = self.model.frame_pose(self.q(joints), link)
        rt = self.palm_rotation.T
        return rt @ (position - self.palm_position), rt @ rotation

    def to_world(self, point: FloatArray) -> FloatArray:
        """A palm-frame point [m] in the world frame [m]."""
        result: FloatArray = self.palm_position + self.palm_rotation @ point
        return result


Builder = Callable[[Hand, Mapping[str, float], float], Contacts]
"""(hand, parameter values, size fraction u in [0, 1]) -> the instance's contacts."""


@dataclass(frozen=True, slots=True)
class GraspModel:
    """One grasp: its object, contacts and rough posture.

    Attributes:
        name, title: ``g1`` .. ``g9`` and the grasp's name (``SYNERGY_TITLES``).
        solved: the finger prefixes (``TH``, ``FF``, ..) whose joints the IK moves.
        seed_deg: the grasp's rough posture, the IK's start [deg] (joints not named: 0).
        params: the parameters; the first is the object's size.
        build: the parameters -> contacts.
        text: the object and contacts in a sentence or two (for the README).
    """

    name: str
    title: str
    solved: tuple[str, ...]
    seed_deg: Mapping[str, float]
    params: tuple[Param, ...]
    build: Builder
    text: str

    def contacts(self, hand: Hand, values: Mapping[str, float]) -> Contacts:
        """The contacts for parameter ``values`` (by ``Param.name``)."""
        size = self.params[0]
        u = (values[size.name] - size.low) / (size.high - size.low)
        return self.build(hand, values, u)


def _finger(prefix: str, j3: float, j2: float, j4: float = 0.0) -> dict[str, float]:
    """A finger's joints [rad] from J3, J2 and J4 [deg]; J1 = J2 (as the IK couples them)."""
    return {
        f"{prefix}J4": _deg(j4),
        f"{prefix}J3": _deg(j3),
        f"{prefix}J2": _deg(j2),
        f"{prefix}J1": _deg(j2),
    }


def _thumb(j5: float, j4: float, j3: float, j2: float, j1: float) -> dict[str, float]:
    """The thumb's joints [rad] from THJ5 .. THJ1 [deg]."""
    return {
        "THJ5": _deg(j5),
        "THJ4": _deg(j4),
        "THJ3": _deg(j3),
        "THJ2": _deg(j2),
        "THJ1": _deg(j1),
    }


def _offset(values: Mapping[str, float]) -> FloatArray:
    return np.array([values["dx"], values["dy"], values["dz"]])


def _placement(span: float) -> tuple[Param, Param, Param]:
    """The object's placement: offsets of its centre along palm x, y, z, each +-``span``."""
    return (
        Param("dx", -span, span, "mm", "object centre offset along palm x (towards the thumb)"),
        Param("dy", -span, span, "mm", "object centre offset along palm y (out of the palm: -)"),
        Param("dz", -span, span, "mm", "object centre offset along palm z (along the fingers)"),
    )


# --- g1 tripod -------------------------------------------------------------------------------


def _tripod(hand: Hand, v: Mapping[str, float], u: float) -> Contacts:
    d = v["d"]
    rho = d / 2 + PAD
    centre = np.array([0.020 + 0.2 * d, -(0.045 + 0.4 * d), 0.112]) + _offset(v)
    beta = v["beta"]
    thumb_dir = np.array([math.sin(beta), 0.0, -math.cos(beta)])
    gamma = math.asin(min(1.0, v["s"] / 2 / rho))
    back = -0.5 * beta  # the fingers face the thumb half way
    rest = 35.0 + 35.0 * (1.0 - u)
    return Contacts(
        {
            "thtip": centre + rho * thumb_dir,
            "fftip": centre + rho * _xz(back + gamma),
            "mftip": centre + rho * _xz(back - gamma),
        },
        {**_finger("RF", rest, rest + 10.0), **_finger("LF", rest + 5.0, rest + 15.0)},
    )


# --- g2 palmar pinch -------------------------------------------------------------------------


def _palmar_pinch(hand: Hand, v: Mapping[str, float], u: float) -> Contacts:
    w = v["w"]
    beta = v["tilt"]
    half = w / 2 + PAD
    centre = np.array([0.022 + half * math.sin(beta), -(0.060 + w / 8), 0.122]) + _offset(v)
    normal = np.array([math.sin(beta), 0.0, -math.cos(beta)])  # thumb face's outward normal
    tangent = np.array([math.cos(beta), 0.0, math.sin(beta)])
    rest = 20.0 + 40.0 * (1.0 - u)
    return Contacts(
        {
            "thtip": centre + half * normal,
            "fftip": centre - half * normal + 0.012 * tangent,
            "mftip": centre - half * normal - 0.012 * tangent,
        },
        {**_finger("RF", rest, rest), **_finger("LF", rest + 5.0, rest + 5.0)},
    )


# --- g3 lateral ------------------------------------------------------------------------------


def _lateral(hand: Hand, v: Mapping[str, float], u: float) -> Contacts:
    w = v["w"]
    curl = 1.0 - u
    ff = _finger("FF", 62.0 + 18.0 * curl + v["flex"], 55.0 + 25.0 * curl + v["flex"])
    position, rotation = hand.frame(ff, "ffmiddle")
    side = rotation[:, 0]  # the phalanx's radial side, towards the thumb
    point = position + rotation @ np.array([0.0, 0.0, v["reach"]])
    thumb = point + side * (FINGER_RADIUS + w + THUMB_RADIUS)
    fingers = {}
    for k, prefix in enumerate(("MF", "RF", "LF")):
        fingers.update(_finger(prefix, 55.0 + 5.0 * k + 25.0 * curl, 65.0 + 25.0 * curl))
    return Contacts({"thtip": thumb}, {**ff, **fingers})


# --- g4 writing tripod -----------------------------------------------------------------------


def _writing_tripod(hand: Hand, v: Mapping[str, float], u: float) -> Contacts:
    r = v["d"] / 2
    curl = 1.0 - u
    mf = _finger("MF", 40.0 + 15.0 * curl + v["flex"], 40.0 + 20.0 * curl + v["flex"])
    position, rotation = hand.frame(mf, "mfdistal")
    radial, dorsal = rotation[:, 0], rotation[:, 1]
    centre = position + rotation @ np.array([0.0, 0.0, v["reach"]]) + radial * (FINGER_RADIUS + r)

    def around(angle: float) -> FloatArray:
        result: FloatArray = math.cos(angle) * radial + math.sin(angle) * dorsal
        return result

    roll = v["roll"]
    rest = 55.0 + 25.0 * curl
    return Contacts(
        {
            "fftip": centre + (r + PAD) * around(roll + _deg(40.0)),
            "thtip": centre + (r + PAD) * around(roll - _deg(90.0)),
        },
        {**mf, **_finger("RF", rest, rest + 10.0), **_finger("LF", rest + 5.0, rest + 15.0)},
    )


# --- g5 parallel extension -------------------------------------------------------------------


def _parallel_extension(hand: Hand, v: Mapping[str, float], u: float) -> Contacts:
    a = v["a"]
    flex = 60.0 - 30.0 * u + v["flex"]
    bend = 10.0 * (1.0 - u)
    fingers = {}
    for k, prefix in enumerate(("FF", "MF", "RF", "LF")):
        fingers.update(_finger(prefix, flex + 3.0 * k, bend + 2.0 * k))
    ff, ff_rot = hand.frame(fingers, "ffproximal")
    mf, mf_rot = hand.frame(fingers, "mfproximal")
    along = (ff_rot[:, 2] + mf_rot[:, 2]) / 2
    pad_normal = -(ff_rot[:, 1] + mf_rot[:, 1]) / 2  # the palmar side of the proximal phalanges
    point = (ff + mf) / 2 + v["reach"] * along + np.array([v["dx"], 0.0, 0.0])
    thumb = point + pad_normal * (FINGER_RADIUS + a + THUMB_RADIUS)
    return Contacts({"thtip": thumb}, fingers)


# --- g6 adduction grip -----------------------------------------------------------------------


def _adduction_grip(hand: Hand, v: Mapping[str, float], u: float) -> Contacts:
    d = v["d"]
    centre = np.array([0.022, -0.030 - 0.020 * (1.0 - u), 0.150 - 0.015 * (1.0 - u)]) + _offset(v)
    half = d / 2 + FINGER_RADIUS
    rest = 40.0 + 40.0 * (1.0 - u)
    return Contacts(
        {
            "ffdistal": centre + np.array([half, 0.0, 0.0]),
            "mfdistal": centre - np.array([half, 0.0, 0.0]),
        },
        {
            **_finger("RF", rest, rest + 10.0),
            **_finger("LF", rest + 5.0, rest + 15.0),
            **_thumb(15.0, 45.0 - 25.0 * u, 0.0, 0.0, 35.0 - 20.0 * u),
        },
    )


# --- g7 tip pinch ----------------------------------------------------------------------------


def _tip_pinch(hand: Hand, v: Mapping[str, float], u: float) -> Contacts:
    w = v["w"]
    beta = v["beta"]
    direction = np.array([math.sin(beta), 0.0, -math.cos(beta)])  # from the finger to the thumb
    half = w / 2 + 0.002
    centre = np.array([0.036 + half * math.sin(beta), -(0.062 + w / 4), 0.106]) + _offset(v)
    rest = 40.0 + 35.0 * (1.0 - u)
    return Contacts(
        {"thtip": centre + half * direction, "fftip": centre - half * direction},
        {
            **_finger("MF", rest, rest),
            **_finger("RF", rest + 5.0, rest + 5.0),
            **_finger("LF", rest + 10.0, rest + 10.0),
        },
    )


# --- g8 lateral tripod -----------------------------------------------------------------------


def _lateral_tripod(hand: Hand, v: Mapping[str, float], u: float) -> Contacts:
    r = v["d"] / 2
    curl = 1.0 - u
    ff = _finger("FF", 66.0 + 14.0 * curl + v["flex"], 50.0 + 25.0 * curl + v["flex"])
    position, rotation = hand.frame(ff, "ffmiddle")
    radial = rotation[:, 0]
    point = position + rotation @ np.array([0.0, 0.0, 0.012])
    axis = point + radial * (FINGER_RADIUS + r)  # the pencil's axis at the first finger
    direction = _unit([-0.60, -0.75, 0.30])  # along the pencil, out of the palm
    support = (
        axis + v["along"] * direction - np.array([1.0, 0.0, 0.0]) * (r + FINGER_RADIUS + 0.003)
    )
    rest = 50.0 + 30.0 * curl
    return Contacts(
        {"thtip": axis + radial * (r + PAD), "mftip": support},
        {**ff, **_finger("RF", rest, rest + 10.0), **_finger("LF", rest + 5.0, rest + 15.0)},
    )


# --- g9 power disk --------------------------------------------------------------------------

_CURL: Final = (("FF", 12.0), ("MF", 0.0), ("RF", 0.0), ("LF", 15.0))
"""The four fingers of the power disk: prefix and extra J2 = J1 flexion [deg] (the outer
fingers, beside the disk, curl further round it)."""


def _power_disk(hand: Hand, v: Mapping[str, float], u: float) -> Contacts:
    rho = v["d"] / 2 + PAD
    curl = 1.0 - u
    fingers: dict[str, float] = {}
    for prefix, extra in _CURL:
        fingers.update(_finger(prefix, 12.0 + 12.0 * curl + v["flex"], 35.0 + 25.0 * curl + extra))
    # the disk's far rim touches the middle and ring fingertip pads
    tips = [hand.frame(fingers, f"{prefix}tip")[0] for prefix in ("mf", "rf")]
    rim = (tips[0] + tips[1]) / 2
    centre = rim - np.array([0.0, 0.0, rho]) + np.array([v["dx"], 0.0, 0.0])
    azimuth = v["thumb"]  # from -z towards +x
    thumb = centre + rho * np.array([math.sin(azimuth), 0.0, -math.cos(azimuth)])
    return Contacts({"thtip": thumb}, fingers)


# --- the nine --------------------------------------------------------------------------------


GRASPS: Final[tuple[GraspModel, ...]] = (
    GraspModel(
        "g1",
        "Tripod",
        ("TH", "FF", "MF"),
        {"THJ5": 30, "THJ4": 60, "THJ1": 30, "FFJ3": 35, "FFJ2": 35, "MFJ3": 35, "MFJ2": 35},
        (
            Param("d", 0.025, 0.060, "mm", "sphere diameter"),
            *_placement(0.008),
            Param(
                "beta", _deg(5.0), _deg(25.0), "deg", "tilt of the thumb's approach from -z to +x"
            ),
            Param("s", 0.022, 0.030, "mm", "chord between the first and middle fingertips"),
        ),
        _tripod,
        "a sphere of diameter d in front of the palm (its centre 45 mm + 0.4 d out of the palm, "
        "112 mm along it); the thumb pad on it from the wrist side (tilted by beta towards the "
        "thumb), the first and middle fingertip pads on the opposite side, s apart; ring and "
        "little finger curled (J3 35..70 deg, more for small spheres)",
    ),
    GraspModel(
        "g2",
        "Palmar pinch",
        ("TH", "FF", "MF"),
        {"THJ5": 30, "THJ4": 55, "THJ1": 20, "FFJ3": 30, "FFJ2": 25, "MFJ3": 30, "MFJ2": 25},
        (
            Param("w", 0.015, 0.060, "mm", "box width between the pinched faces"),
            *_placement(0.008),
            Param(
                "tilt",
                _deg(0.0),
                _deg(25.0),
                "deg",
                "tilt of the faces (their normal from -z towards +x)",
            ),
        ),
        _palmar_pinch,
        "a box of width w in front of the palm (its centre 60 mm + w/8 out of the palm, 122 mm "
        "along it); the thumb pad on one face, the pads of the first and middle fingers (24 mm "
        "apart) on the opposite face, the faces tilted by tilt; ring and little finger flexed "
        "(20..65 deg per joint, less for wide boxes)",
    ),
    GraspModel(
        "g3",
        "Lateral",
        ("TH",),
        {"THJ5": 0, "THJ4": 35, "THJ1": 40},
        (
            Param("w", 0.002, 0.020, "mm", "thickness of the flat object (key, card)"),
            Param("reach", 0.004, 0.022, "mm", "contact along the first finger's middle phalanx"),
            Param("flex", _deg(-8.0), _deg(8.0), "deg", "extra flexion of the first finger"),
        ),
        _lateral,
        "a flat object (key, card) of thickness w between the thumb tip and the radial side of "
        "the first finger's middle phalanx, reach along it; the first finger curled (J3 62..80, "
        "J2 = J1 55..80 deg, less for thick objects, plus flex), the other fingers curled "
        "behind it",
    ),
    GraspModel(
        "g4",
        "Writing tripod",
        ("TH", "FF"),
        {"THJ5": 20, "THJ4": 50, "THJ1": 30, "FFJ3": 40, "FFJ2": 35},
        (
            Param("d", 0.007, 0.020, "mm", "pen diameter"),
            Param("flex", _deg(-8.0), _deg(8.0), "deg", "extra flexion of the middle finger"),
            Param("roll", _deg(-15.0), _deg(15.0), "deg", "roll of the contacts about the pen"),
            Param("reach", 0.006, 0.018, "mm", "the pen's contact along the middle distal phalanx"),
        ),
        _writing_tripod,
        "a pen (cylinder of diameter d) resting on the radial side of the middle finger's "
        "distal phalanx (reach along it; the middle finger flexed J3 40..55, J2 = J1 40..60 deg, "
        "more for thin pens, plus flex), the first fingertip pad on it from the radial-dorsal "
        "side (40 deg + roll around the pen from the radial direction) and the thumb pad from "
        "the palmar side (-90 deg + roll); ring and little finger curled",
    ),
    GraspModel(
        "g5",
        "Parallel extension",
        ("TH",),
        {"THJ5": 10, "THJ4": 65, "THJ1": 10},
        (
            Param("a", 0.010, 0.045, "mm", "plate thickness (the aperture)"),
            Param("reach", 0.020, 0.045, "mm", "thumb contact along the proximal phalanges"),
            Param("flex", _deg(-6.0), _deg(6.0), "deg", "extra J3 flexion of the fingers"),
            Param("dx", -0.008, 0.008, "mm", "thumb contact offset along palm x"),
        ),
        _parallel_extension,
        "a plate of thickness a held between the extended fingers (J3 30..60 deg, less for "
        "thick plates, plus flex; J2 = J1 0..16 deg) and the thumb tip on its far face, opposite "
        "the first and middle proximal phalanges (reach along them, dx across)",
    ),
    GraspModel(
        "g6",
        "Adduction grip",
        ("FF", "MF"),
        {"FFJ3": 30, "FFJ2": 30, "MFJ3": 30, "MFJ2": 30},
        (
            Param("d", 0.006, 0.018, "mm", "diameter of the object between the fingers"),
            *_placement(0.003),
        ),
        _adduction_grip,
        "a thin cylinder of diameter d (a cigarette) between the sides of the first and middle "
        "fingers' middle phalanges: the IK brings their J1 joints (the phalanges' distal ends) "
        "to either side of it, d + 2 finger radii apart, the J4s spreading the fingers; the "
        "object sits 30..50 mm out of the palm and 135..150 mm along it (nearer the palm for "
        "thick ones); thumb, ring and little finger at rest (more flexed for thin objects)",
    ),
    GraspModel(
        "g7",
        "Tip pinch",
        ("TH", "FF"),
        {"THJ5": 35, "THJ4": 60, "THJ1": 30, "FFJ3": 40, "FFJ2": 40},
        (
            Param("w", 0.002, 0.030, "mm", "size of the pinched object"),
            *_placement(0.004),
            Param("beta", _deg(10.0), _deg(30.0), "deg", "tilt of the pinch from -z to +x"),
        ),
        _tip_pinch,
        "a small object of size w pinched between the very tips of thumb and first finger "
        "(the tip frames w + 4 mm apart along a line tilted by beta; the centre 62 mm + w/4 out "
        "of the palm, 106 mm along it); middle, ring and little finger curled (40..85 deg per "
        "joint, less for larger objects)",
    ),
    GraspModel(
        "g8",
        "Lateral tripod",
        ("TH", "MF"),
        {"THJ5": 0, "THJ4": 35, "THJ1": 40, "MFJ3": 45, "MFJ2": 45},
        (
            Param("d", 0.008, 0.024, "mm", "diameter of the pencil"),
            Param("along", 0.025, 0.040, "mm", "the middle fingertip's support along the pencil"),
            Param("flex", _deg(-8.0), _deg(8.0), "deg", "extra flexion of the first finger"),
        ),
        _lateral_tripod,
        "a pencil of diameter d pressed by the thumb pad against the radial side of the first "
        "finger's middle phalanx (the first finger curled, J3 66..80, J2 = J1 50..75 deg, more "
        "for thin pencils, plus flex), resting further along on the middle fingertip (along "
        "the pencil, which runs out of the palm towards the little finger's side); ring and "
        "little finger curled",
    ),
    GraspModel(
        "g9",
        "Power disk",
        ("TH",),
        {"THJ5": 30, "THJ4": 70, "THJ2": 10, "THJ1": 30},
        (
            Param("d", 0.040, 0.070, "mm", "disk (cylinder) diameter"),
            Param("flex", _deg(-6.0), _deg(6.0), "deg", "extra J3 flexion of the fingers"),
            Param("dx", -0.006, 0.006, "mm", "disk axis offset along palm x (towards the thumb)"),
            Param("thumb", _deg(20.0), _deg(45.0), "deg", "the thumb's azimuth from -z towards +x"),
        ),
        _power_disk,
        "a power grasp (Feix et al.'s power disk: a jar lid, a bottle from above): a cylinder "
        "of diameter d standing out of the palm (its axis along palm -y); the four fingers "
        "curled round its far rim (J3 12..24 deg plus flex, J2 = J1 35..60 deg, more for small "
        "disks, the first and little finger 12 and 15 deg more: beside it), their middle and "
        "ring fingertip pads on it; the abducted thumb's pad opposite on the near rim, at "
        "thumb from -z towards +x, dx across",
    ),
)
"""The nine grasps, in ``SYNERGY_TITLES`` order."""
