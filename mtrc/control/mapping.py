"""Gesture properties to synergy amplitudes and palm targets (seed 4.3.2-4.3.4, 5.5.4, 5.5.5).

Two primitives, exactly as the seed defines them:

- ``lm`` (seed Definition 6, eq. 4.6): the line through two points ``x`` and ``y`` (property,
  value), evaluated at ``p`` and clipped to ``[v_min, v_max]``; ``LinearMap`` holds its
  parameters;
- ``rm`` (seed Definition 9, eq. 4.9): ``v_old`` changed by ``dp`` at the rate ``c_v / c_p`` and
  clipped to ``[v_min, v_max]``; ``RelativeMap`` holds its parameters.

On these sit the seed's mapping tables, ``AbsoluteMapping`` and ``RelativeMapping``, built per
screen (``Screen``: width and height of the touch area [CSS px] and its ``px_per_mm``). The
seed's pixel constants were taken on its 264 dpi tablet (2048 x 1536 px, 9.7 in); they are kept
here as millimetres (``px / SEED_PX_PER_MM``) and turned into the session's pixels with its
``px_per_mm``, so that the same physical gesture gives the same result on every screen, and a
session with ``px_per_mm = SEED_PX_PER_MM`` gives the seed's numbers exactly. Fractions of the
screen (the middle half of the width) stay fractions. Angles are radians, palm positions metres
in the world frame (floor below the arm base, z up, y falling towards the front of the robot,
seed 4.3.4).

Constants, with the line numbers of the seed text (/work/shared/seed/000_1dd6f3bf19bd8fe2.txt)
where each is stated (w, h: width and height of the touch area; s, c, o: a gesture's size,
center and orientation):

- amplitude range: -50 <= alpha_n <= 50 (l.383);
- alpha1, absolute: lm((1200 px, 50), (300 px, -50), -50, 50, s) (l.509-511, 1554);
- alpha2, absolute: lm((0.25 w, 50), (0.75 w, -50), -50, 50, c_x) (l.513-515, 1568);
- alpha3, absolute: lm((-pi/2, 50), (pi/2, -50), -50, 50, o) (l.517-519, 1556);
- alpha1, relative: rm(50, 1200 px, -50, 50, alpha1, ds) (l.549, 1642);
- alpha2, relative: rm(50, 1200 px, -50, 50, alpha2, dc_x) (l.554, 1643);
- alpha3, relative: rm(40, pi, -50, 50, alpha3, do) (l.554, 1644);
- palm x, absolute: lm((0.25 w, x_min), (0.75 w, x_max), x_min, x_max, c_x) (l.579-581,
  1570-1575);
- palm z, absolute: lm((0.75 h, z_min), (0.25 h, z_max), z_min, z_max, c_y) (l.579-581,
  1577-1580);
- palm x, relative: x + (x_max - x_min) / 2200 px * dc_x, clipped to the box (l.1647-1648;
  ``movePalm`` clips, l.1616);
- palm z, relative: z + (z_max - z_min) / -1000 px * dc_y, clipped to the box (l.1649-1650,
  1616);
- safe box: x -0.2..0.4, y -1.2..-0.8, z 1.05..1.17 [m] (Table 4.3, l.568-573; l.1408-1413);
- home palm: (0, y_min, z_max) (l.1449).

px above are the seed tablet's pixels: 1200 px = 115.45 mm, 300 px = 28.86 mm,
2200 px = 211.67 mm, 1000 px = 96.21 mm. The box comes from ``mtrc.config.ArmSettings.safe_box``
(default: the seed's).

Listing 5.27 first builds alpha2 over (0, 1000 px), palm x over (300 px, 1200 px) and palm z
over (0, 1000 px) rising downwards (l.1555, 1560-1563); its ``setCanvasSize`` replaces all three
with the fractions of the screen above, which are what the seed's text (4.3.2, 4.3.4) defines,
so the fractions are used.

The seed's absolute and relative amplitude maps turn in opposite directions for alpha2 and
alpha3 (absolute: moving right or turning clockwise lowers the amplitude; relative, with
``invert = false`` in Listing 5.30: raises it). Both are kept as the seed defines them. Its arm
maps agree between the two modes (right: +x, up: +z), and so do the extensions below.

Extensions where the seed left room (4.3.4: "The y-axis will later be mapped to another
property of the three-pointer gesture"; the palm's yaw is not controlled there at all). Each
follows the seed's amplitude on the same gesture property, scaled to the palm axis's range:

- palm y from the size, like alpha1: absolute, the size 300 px (28.9 mm) maps to ``y_max``
  and 1200 px (115.5 mm) to ``y_min``, clipped to the box's y range, so spreading the fingers
  brings the palm forward, towards the operator at the table's front edge (``y_min``, where the
  seed's home is); relative, half the box's y range per 1200 px (115.5 mm) of size change,
  alpha1's rate (50 of its 100) and the absolute map's direction;
- palm yaw from the orientation, like alpha3: absolute, ``o = -pi/2`` maps to ``+pi/2`` and
  ``o = pi/2`` to ``-pi/2`` (``yaw = -o``, clipped to ``YAW_RANGE``), so that turning the hand
  clockwise on a tablet lying flat turns the palm clockwise seen from above; relative,
  0.4 x the yaw range (0.4 pi rad) per pi of orientation change, alpha3's rate (40 of its 100),
  in the absolute map's direction. The yaw is the rotation about world z of the palm-down home
  orientation (``mtrc.kinematics.description.PALM_DOWN_QUATERNION``).

Orientation changes are wrapped into ``(-pi, pi]`` before they are applied: a gesture's
orientation jumps by 2 pi where it crosses straight down, which is no turn of the hand. The
wrapped change equals the seed's plain difference whenever that is smaller than pi, which every
real turn between two consecutive snapshots is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

from mtrc.config import SEED_SAFE_BOX
from mtrc.touch.gesture import Gesture

Range = tuple[float, float]
"""A closed interval (low, high)."""
Box = tuple[Range, Range, Range]
"""A world-frame box ((x0, x1), (y0, y1), (z0, z1)) [m]."""
Amplitudes = tuple[float, float, float]
"""The first three synergy amplitudes (alpha1, alpha2, alpha3), seed units (-50..50)."""

SEED_PX_PER_MM: Final = 264.0 / 25.4
"""Pixels per millimetre of the seed's tablet (264 dpi, 2048 x 1536 px, 9.7 in)."""
SEED_WIDTH_PX: Final = 2048.0
SEED_HEIGHT_PX: Final = 1536.0
"""The seed tablet's screen, landscape, in its pixels."""

AMPLITUDE_RANGE: Final[Range] = (-50.0, 50.0)
"""Range of every synergy amplitude (seed 4.3, l.383)."""
SIZE_OPEN_MM: Final = 1200.0 / SEED_PX_PER_MM
"""Size of a two-pointer gesture with normally spread fingers [mm] (seed 1200 px, l.511)."""
SIZE_CLOSED_MM: Final = 300.0 / SEED_PX_PER_MM
"""Size of a two-pointer gesture with the fingers close together [mm] (seed 300 px, l.511)."""
SCREEN_BAND: Final[Range] = (0.25, 0.75)
"""The mapped band of the screen's width and height, as fractions (seed l.515, l.579-581)."""
ORIENTATION_BAND: Final[Range] = (-math.pi / 2, math.pi / 2)
"""The mapped orientations [rad] (seed l.517-519)."""

RELATIVE_AMPLITUDE_CHANGE: Final = 50.0
RELATIVE_SPAN_MM: Final = 1200.0 / SEED_PX_PER_MM
"""alpha1 and alpha2 change by 50 per 1200 seed px (115.5 mm) of size or x change (l.549-553)."""
RELATIVE_ALPHA3_CHANGE: Final = 40.0
RELATIVE_ALPHA3_SPAN: Final = math.pi
"""alpha3 changes by 40 per pi rad of orientation change (seed l.554, Listing 5.30 l.4)."""
RELATIVE_ARM_X_SPAN_MM: Final = 2200.0 / SEED_PX_PER_MM
"""Palm x moves by the box's x range per 2200 seed px (211.7 mm) of x change (Listing 5.30 l.7)."""
RELATIVE_ARM_Z_SPAN_MM: Final = -1000.0 / SEED_PX_PER_MM
"""Palm z moves by the box's z range per -1000 seed px (96.2 mm) of y change (Listing 5.30 l.8);
negative: moving up on the screen raises the palm."""

YAW_RANGE: Final[Range] = (-math.pi / 2, math.pi / 2)
"""Range of the palm's yaw [rad] (extension: the seed does not control it)."""
RELATIVE_Y_FRACTION: Final = 0.5
"""Extension: palm y changes by this fraction of the box's y range per ``RELATIVE_SPAN_MM`` of
size change (alpha1's 50 of 100)."""
RELATIVE_YAW_FRACTION: Final = 0.4
"""Extension: palm yaw changes by this fraction of ``YAW_RANGE`` per pi of orientation change
(alpha3's 40 of 100)."""


# --- the seed's primitives -------------------------------------------------------------------


def clip(v_min: float, v_max: float, v: float) -> float:
    """``max(v_min, min(v, v_max))`` (seed 4.3.2, l.487); the limits may come in either order
    (the seed's footnote 1)."""
    low, high = (v_min, v_max) if v_min <= v_max else (v_max, v_min)
    return max(low, min(v, high))


def lm(x: Range, y: Range, v_min: float, v_max: float, p: float) -> float:
    """LinearMap (seed Definition 6, eq. 4.6): the line through ``x`` and ``y`` at ``p``, clipped.

    Args:
        x, y: two points (property, value) the line passes through; ``x[0] != y[0]``.
        v_min, v_max: the output range.
        p: the property's value.

    Raises:
        ValueError: ``x[0] == y[0]`` (no line).
    """
    if x[0] == y[0]:
        raise ValueError(f"lm needs two different property values, got {x[0]} twice")
    # eq. 4.6, p m + x2 - m x1 with m = (y2 - x2) / (y1 - x1), written as
    # x2 + (p - x1) (y2 - x2) / (y1 - x1): the same line, and it meets both points exactly in
    # floating point (the literal form gives -49.999999999999986 for the seed's alpha1 at 300).
    return clip(v_min, v_max, x[1] + (p - x[0]) * (y[1] - x[1]) / (y[0] - x[0]))


def rm(c_v: float, c_p: float, v_min: float, v_max: float, v_old: float, dp: float) -> float:
    """RelativeMap (seed Definition 9, eq. 4.9): ``clip(v_min, v_max, v_old + c_v / c_p * dp)``.

    Raises:
        ValueError: ``c_p == 0``.
    """
    if c_p == 0.0:
        raise ValueError("rm needs a non-zero property change c_p")
    return clip(v_min, v_max, v_old + c_v / c_p * dp)


@dataclass(frozen=True, slots=True)
class LinearMap:
    """The parameters of ``lm``; call it with a property value."""

    x: Range
    y: Range
    v_min: float
    v_max: float

    def __post_init__(self) -> None:
        if self.x[0] == self.y[0]:
            raise ValueError(f"a LinearMap needs two different property values, got {self.x[0]}")

    def __call__(self, p: float) -> float:
        """``lm(x, y, v_min, v_max, p)``."""
        return lm(self.x, self.y, self.v_min, self.v_max, p)


@dataclass(frozen=True, slots=True)
class RelativeMap:
    """The parameters of ``rm``; call it with the old value and the property's change."""

    c_v: float
    c_p: float
    v_min: float
    v_max: float

    def __post_init__(self) -> None:
        if self.c_p == 0.0:
            raise ValueError("a RelativeMap needs a non-zero property change c_p")

    @property
    def rate(self) -> float:
        """``c_v / c_p``: value change per unit of property change."""
        return self.c_v / self.c_p

    def __call__(self, v_old: float, dp: float) -> float:
        """``rm(c_v, c_p, v_min, v_max, v_old, dp)``."""
        return rm(self.c_v, self.c_p, self.v_min, self.v_max, v_old, dp)


# --- screens and palm targets ----------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Screen:
    """The touch area's geometry (``hello``): width and height [CSS px], and its scale.

    Attributes:
        width, height: size of the touch area [CSS px].
        px_per_mm: CSS pixels per millimetre of the physical screen.
    """

    width: float
    height: float
    px_per_mm: float

    def __post_init__(self) -> None:
        for name in ("width", "height", "px_per_mm"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"a screen's {name} must be a positive finite number: {value}")

    def px(self, mm: float) -> float:
        """A length on this screen [mm] in its CSS pixels."""
        return mm * self.px_per_mm


SEED_SCREEN: Final = Screen(SEED_WIDTH_PX, SEED_HEIGHT_PX, SEED_PX_PER_MM)
"""The seed's tablet: a session with this geometry reproduces the seed's numbers."""


@dataclass(frozen=True, slots=True)
class PalmTarget:
    """A palm target: position in world [m] and yaw about world z [rad] of the palm-down home
    orientation."""

    x: float
    y: float
    z: float
    yaw: float = 0.0

    @property
    def position(self) -> tuple[float, float, float]:
        """(x, y, z) [m], world."""
        return (self.x, self.y, self.z)

    def clipped(self, box: Box, yaw_range: Range = YAW_RANGE) -> PalmTarget:
        """This target moved into ``box`` and ``yaw_range``."""
        return PalmTarget(
            clip(*box[0], self.x),
            clip(*box[1], self.y),
            clip(*box[2], self.z),
            clip(*yaw_range, self.yaw),
        )


def home_palm(box: Box = SEED_SAFE_BOX) -> PalmTarget:
    """The seed's home palm target (0, y_min, z_max) (seed 5.5.2), yaw 0, inside ``box``."""
    return PalmTarget(0.0, box[1][0], box[2][1], 0.0).clipped(box)


def wrap_angle(angle: float) -> float:
    """``angle`` [rad] wrapped into (-pi, pi]."""
    wrapped = math.remainder(angle, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


# --- the seed's tables -----------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class AbsoluteMapping:
    """The absolute approach's maps for one screen (seed 4.3.2, 4.3.4, Listing 5.27).

    Build with ``AbsoluteMapping.for_screen``. Properties are those of ``mtrc.touch.gesture``:
    size and center [CSS px], orientation [rad].
    """

    alpha1: LinearMap
    alpha2: LinearMap
    alpha3: LinearMap
    palm_x: LinearMap
    palm_y: LinearMap
    palm_z: LinearMap
    palm_yaw: LinearMap

    @classmethod
    def for_screen(
        cls, screen: Screen, box: Box = SEED_SAFE_BOX, yaw_range: Range = YAW_RANGE
    ) -> AbsoluteMapping:
        """The seed's absolute maps on ``screen``, palm maps clipped to ``box`` and
        ``yaw_range``."""
        a_min, a_max = AMPLITUDE_RANGE
        (x_min, x_max), (y_min, y_max), (z_min, z_max) = box
        open_px, closed_px = screen.px(SIZE_OPEN_MM), screen.px(SIZE_CLOSED_MM)
        left, right = (screen.width * f for f in SCREEN_BAND)
        top, bottom = (screen.height * f for f in SCREEN_BAND)
        o_low, o_high = ORIENTATION_BAND
        return cls(
            alpha1=LinearMap((open_px, a_max), (closed_px, a_min), a_min, a_max),
            alpha2=LinearMap((left, a_max), (right, a_min), a_min, a_max),
            alpha3=LinearMap((o_low, a_max), (o_high, a_min), a_min, a_max),
            palm_x=LinearMap((left, x_min), (right, x_max), x_min, x_max),
            palm_y=LinearMap((closed_px, y_max), (open_px, y_min), y_min, y_max),
            palm_z=LinearMap((bottom, z_min), (top, z_max), z_min, z_max),
            palm_yaw=LinearMap((o_low, yaw_range[1]), (o_high, yaw_range[0]), *yaw_range),
        )

    def amplitudes(self, gesture: Gesture) -> Amplitudes:
        """(alpha1, alpha2, alpha3) of a two-pointer gesture: from its size, its center's x and
        its orientation, each in [-50, 50]."""
        return (
            self.alpha1(gesture.size),
            self.alpha2(gesture.center[0]),
            self.alpha3(gesture.orientation),
        )

    def palm(self, gesture: Gesture) -> PalmTarget:
        """The palm target of a three-pointer gesture: x from its center's x, z from its
        center's y (seed), y from its size and yaw from its orientation (extensions); in the
        box."""
        cx, cy = gesture.center
        return PalmTarget(
            self.palm_x(cx),
            self.palm_y(gesture.size),
            self.palm_z(cy),
            self.palm_yaw(gesture.orientation),
        )


@dataclass(frozen=True, slots=True)
class RelativeMapping:
    """The relative approach's maps for one screen (seed 4.3.3, 5.5.5, Listing 5.30).

    Build with ``RelativeMapping.for_screen``. Each map takes the old value and the change of a
    gesture property between two snapshots: size and center [CSS px], orientation [rad].
    """

    alpha1: RelativeMap
    alpha2: RelativeMap
    alpha3: RelativeMap
    palm_x: RelativeMap
    palm_y: RelativeMap
    palm_z: RelativeMap
    palm_yaw: RelativeMap

    @classmethod
    def for_screen(
        cls, screen: Screen, box: Box = SEED_SAFE_BOX, yaw_range: Range = YAW_RANGE
    ) -> RelativeMapping:
        """The seed's relative maps on ``screen``, palm maps clipped to ``box`` and
        ``yaw_range``."""
        a_min, a_max = AMPLITUDE_RANGE
        (x_min, x_max), (y_min, y_max), (z_min, z_max) = box
        yaw_min, yaw_max = yaw_range
        span_px = screen.px(RELATIVE_SPAN_MM)
        return cls(
            alpha1=RelativeMap(RELATIVE_AMPLITUDE_CHANGE, span_px, a_min, a_max),
            alpha2=RelativeMap(RELATIVE_AMPLITUDE_CHANGE, span_px, a_min, a_max),
            alpha3=RelativeMap(RELATIVE_ALPHA3_CHANGE, RELATIVE_ALPHA3_SPAN, a_min, a_max),
            palm_x=RelativeMap(x_max - x_min, screen.px(RELATIVE_ARM_X_SPAN_MM), x_min, x_max),
            palm_y=RelativeMap(-RELATIVE_Y_FRACTION * (y_max - y_min), span_px, y_min, y_max),
            palm_z=RelativeMap(z_max - z_min, screen.px(RELATIVE_ARM_Z_SPAN_MM), z_min, z_max),
            palm_yaw=RelativeMap(
                -RELATIVE_YAW_FRACTION * (yaw_max - yaw_min), math.pi, yaw_min, yaw_max
            ),
        )

    def amplitudes(self, old: Gesture, new: Gesture, current: Amplitudes) -> Amplitudes:
        """``current`` changed by a two-pointer gesture's change from ``old`` to ``new``: size
        to alpha1, center x to alpha2, orientation to alpha3; each in [-50, 50]."""
        return (
            self.alpha1(current[0], new.size - old.size),
            self.alpha2(current[1], new.center[0] - old.center[0]),
            self.alpha3(current[2], wrap_angle(new.orientation - old.orientation)),
        )

    def palm(self, old: Gesture, new: Gesture, current: PalmTarget) -> PalmTarget:
        """``current`` moved by a three-pointer gesture's change from ``old`` to ``new``: center
        x to palm x, center y to palm z (seed), size to y and orientation to yaw (extensions);
        in the box."""
        return PalmTarget(
            self.palm_x(current.x, new.center[0] - old.center[0]),
            self.palm_y(current.y, new.size - old.size),
            self.palm_z(current.z, new.center[1] - old.center[1]),
            self.palm_yaw(current.yaw, wrap_angle(new.orientation - old.orientation)),
        )
