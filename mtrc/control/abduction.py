"""Safe abduction of the Shadow hand's fingers (``GraspSynergy.to_safe_abduction``) and the
hand's joint limits it keeps to.

The rule follows the Java class's ``toSafeAbduction``, which changes the
J4 joints only, "negative values imply finger abduction (spread)"). In the robot model
(``mtrc.kinematics.description``) each finger FF, MF, RF, LF bends (J3, J2, J1) in a plane
through its knuckle, and J4 tilts that plane sideways by the finger's lateral angle
``phi = sign * J4`` towards the thumb side (palm +x), with ``sign = -1`` for FF and MF and
``+1`` for RF and LF (their J4 axes), so spreading a finger away from the middle finger is
negative J4. Every point of a finger lies on its plane at some reach ``u`` along it (u < 0 once
the finger curls back behind its knuckle). For neighbours ``a`` (thumb side) and ``b``, a point
of ``b`` at reach ``u`` is

    d = dx cos(phi_a) + dz sin(phi_a) + u sin(phi_a - phi_b)

from ``a``'s plane, where ``dx`` = 22 mm is their knuckles' spacing across the palm and ``dz``
the height of ``b``'s knuckle over ``a``'s; any point of ``a`` is at least that far from it.
The same holds with the roles swapped. So the two fingers' axes are at least ``D`` apart,
``D`` the larger of the two bounds' minima over the reaches each finger occupies (its knuckle,
J2, J1 and tip: the minimum of a linear function of ``u`` is at an end).

The rule: the middle finger keeps the J4 the synergy gives it. Working outwards (FF from MF,
RF from MF, then LF from the new RF), each finger keeps its J4 if ``D >= CLEARANCE`` (two finger
radii and 1 mm: the fingers cannot touch), and otherwise takes the J4 within its limits nearest
to the synergy's with ``D >= CLEARANCE``. Where some finger has no such J4 (e.g. the middle
finger tilted fully towards the first, a curled ring finger following it, and the little
finger's lower knuckle leaving no room), all four J4s are scaled towards 0 by the largest factor
(to 1e-6) for which every finger has one: parallel fingers (all J4 = 0) always do, as their
planes are the 22 mm knuckle spacing apart. Only J4 values change, and they stay within their
limits. In effect: fingers may not converge, and curled fingers may not splay. The rule assumes
LFJ5 = 0, as ``to_joints`` gives; the thumb is not part of it.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Final

from mtrc import names
from mtrc.kinematics import description

if TYPE_CHECKING:
    from mtrc.kinematics.model import RobotModel

Limits = Mapping[str, tuple[float, float]]
"""Joint limits by name: (lower, upper) [rad]."""


# --- joint limits ----------------------------------------------------------------------------


def default_limits() -> dict[str, tuple[float, float]]:
    """The hand's joint limits [rad] of ``mtrc.kinematics.description`` (the robot model's)."""
    out = {}
    for name in names.HAND_JOINTS:
        key = name if name in description.HAND_LIMITS_DEG else name[2:]
        lower, upper = description.HAND_LIMITS_DEG[key]
        out[name] = (math.radians(lower), math.radians(upper))
    return out


def model_limits(model: RobotModel) -> dict[str, tuple[float, float]]:
    """The hand's joint limits [rad] of a ``RobotModel``."""
    return {
        name: (float(model.lower[model.index(name)]), float(model.upper[model.index(name)]))
        for name in names.HAND_JOINTS
    }


# --- safe abduction --------------------------------------------------------------------------

FINGERS: Final = ("ff", "mf", "rf", "lf")
"""The four fingers, thumb side first: each is the neighbour of the next."""
CLEARANCE: Final = 2.0 * description.FINGER_RADIUS + 0.001
"""Least distance between neighbouring fingers' axes that ``to_safe_abduction`` keeps [m]."""
_SEGMENTS: Final = (
    description.PROXIMAL_LENGTH,
    description.MIDDLE_LENGTH,
    description.DISTAL_LENGTH,
)
_GRID: Final = 81
_BISECTIONS: Final = 40
_SCALINGS: Final = 20


@dataclass(frozen=True, slots=True)
class _Finger:
    sign: float
    x: float
    z: float


def _finger_geometry() -> dict[str, _Finger]:
    """Each finger's J4 sign (phi = sign * J4) and its knuckle's x, z in the palm [m]."""
    out = {}
    for finger in FINGERS:
        (x, _, z), axis = description.FINGER_BASES[finger]
        if finger == "lf":  # on the metacarpal, which LFJ5 = 0 leaves parallel to the palm
            x, z = x + description.LFJ5_ORIGIN[0], z + description.LFJ5_ORIGIN[2]
        out[finger] = _Finger(axis[1], x, z)
    return out


_GEOMETRY: Final = _finger_geometry()
_BENDS: Final = {finger: tuple(f"{finger.upper()}J{j}" for j in (3, 2, 1)) for finger in FINGERS}
"""Each finger's bending joints, knuckle first: J3, J2, J1."""
_J4: Final = {finger: f"{finger.upper()}J4" for finger in FINGERS}
"""Each finger's abduction joint."""


def _reach(joints: Mapping[str, float], finger: str) -> tuple[float, float]:
    """The least and largest reach [m] along the finger's plane of its knuckle, J2, J1, tip."""
    angle = 0.0
    u = 0.0
    low = high = 0.0
    for name, length in zip(_BENDS[finger], _SEGMENTS, strict=True):
        angle += joints[name]
        u += length * math.cos(angle)
        low, high = min(low, u), max(high, u)
    return low, high


def finger_clearance(
    a: str,
    b: str,
    phi_a: float,
    phi_b: float,
    reach_a: tuple[float, float],
    reach_b: tuple[float, float],
) -> float:
    """The lower bound ``D`` [m] on the distance between neighbouring fingers' axes (module
    docstring): ``a`` the finger on the thumb side, ``phi`` lateral angles [rad], ``reach`` as
    (least, largest) [m]. Negative when the fingers cross."""
    ga, gb = _GEOMETRY[a], _GEOMETRY[b]
    dx, dz = ga.x - gb.x, gb.z - ga.z
    tilt = math.sin(phi_a - phi_b)

    def plane(phi: float) -> float:
        return dx * math.cos(phi) + dz * math.sin(phi)

    from_a = plane(phi_a) + min(reach_b[0] * tilt, reach_b[1] * tilt)
    from_b = plane(phi_b) + min(reach_a[0] * tilt, reach_a[1] * tilt)
    return max(from_a, from_b)


def _pair_clearance(
    moving: str, fixed: str, phi_fixed: float, reaches: Mapping[str, tuple[float, float]]
) -> Callable[[float], float]:
    """``finger_clearance`` [m] of ``moving`` at a lateral angle ``phi`` [rad] and its
    neighbour ``fixed`` at ``phi_fixed`` [rad], as a function of ``phi``.

    The same arithmetic as ``finger_clearance``, in the same order (so the same floats), with
    the fixed finger's plane computed once: ``_choose`` calls it some 50 times per finger."""
    thumb_side = FINGERS.index(moving) < FINGERS.index(fixed)
    a, b = (moving, fixed) if thumb_side else (fixed, moving)
    ga, gb = _GEOMETRY[a], _GEOMETRY[b]
    dx, dz = ga.x - gb.x, gb.z - ga.z
    cos, sin = math.cos, math.sin
    fixed_plane = dx * cos(phi_fixed) + dz * sin(phi_fixed)
    near_m, far_m = reaches[moving]
    near_f, far_f = reaches[fixed]

    # min(x, y) and max(x, y) spelled out as conditional expressions (the same results, ties,
    # signed zeros and NaN included: the first argument unless the second is smaller / larger),
    # for speed
    def moving_on_thumb_side(phi: float) -> float:  # a = moving, b = fixed
        tilt = sin(phi - phi_fixed)
        x, y = near_f * tilt, far_f * tilt
        from_a = dx * cos(phi) + dz * sin(phi) + (y if y < x else x)
        x, y = near_m * tilt, far_m * tilt
        from_b = fixed_plane + (y if y < x else x)
        return from_b if from_b > from_a else from_a

    def fixed_on_thumb_side(phi: float) -> float:  # a = fixed, b = moving
        tilt = sin(phi_fixed - phi)
        x, y = near_m * tilt, far_m * tilt
        from_a = fixed_plane + (y if y < x else x)
        x, y = near_f * tilt, far_f * tilt
        from_b = dx * cos(phi) + dz * sin(phi) + (y if y < x else x)
        return from_b if from_b > from_a else from_a

    return moving_on_thumb_side if thumb_side else fixed_on_thumb_side


@functools.lru_cache(maxsize=64)
def _lateral_grid(low: float, high: float) -> tuple[float, ...]:
    """``_GRID`` lateral angles evenly from ``low`` to ``high`` [rad].

    Cached by value: ranges that differ only in the sign of a zero (equal keys) give the same
    floats, as every point is ``low`` plus a product that is +0 where it is zero."""
    return tuple(low + (high - low) * i / (_GRID - 1) for i in range(_GRID))


def _choose(
    wanted: float, low: float, high: float, clearance: Callable[[float], float]
) -> tuple[float, bool]:
    """The lateral angle in [low, high] nearest ``wanted`` with ``clearance >= CLEARANCE`` and
    True; where there is none, the one with the largest clearance (nearest ``wanted`` on a tie)
    and False.

    Searched on a ``_GRID``-point grid, nearest points first (the first feasible one is the
    nearest; on a tie the lower), then refined by ``_BISECTIONS`` bisections towards
    ``wanted``."""
    wanted = min(max(wanted, low), high)
    if clearance(wanted) >= CLEARANCE:
        return wanted, True
    grid = _lateral_grid(low, high)
    distances = [abs(phi - wanted) for phi in grid]
    values = [0.0] * _GRID
    for i in sorted(range(_GRID), key=distances.__getitem__):  # stable: ties by grid order
        values[i] = clearance(grid[i])
        if values[i] >= CLEARANCE:
            return _boundary(grid[i], wanted, clearance), True
    best = max(values)
    nearest = min(
        (phi for phi, d in zip(grid, values, strict=True) if d == best),
        key=lambda phi: abs(phi - wanted),
    )
    return nearest, False


def _boundary(good: float, bad: float, clearance: Callable[[float], float]) -> float:
    """The feasible end of the boundary between ``good`` (with the clearance) and ``bad``
    [rad], after ``_BISECTIONS`` bisections (to about 1e-12 rad)."""
    for _ in range(_BISECTIONS):
        middle = (good + bad) / 2
        if clearance(middle) >= CLEARANCE:
            good = middle
        else:
            bad = middle
    return good


def _sweep(
    phi: Mapping[str, float],
    ranges: Mapping[str, tuple[float, float]],
    reaches: Mapping[str, tuple[float, float]],
    *,
    complete: bool = True,
) -> tuple[dict[str, float], bool]:
    """MF as given, then FF from MF, RF from MF, LF from RF (``_choose``); True if every finger
    found its clearance. With ``complete`` False the sweep ends at the first finger without
    one (the angles returned then are of no use)."""
    out = dict(phi)
    out["mf"] = min(max(out["mf"], ranges["mf"][0]), ranges["mf"][1])
    ok = True
    for moving, fixed in (("ff", "mf"), ("rf", "mf"), ("lf", "rf")):
        clearance = _pair_clearance(moving, fixed, out[fixed], reaches)
        out[moving], found = _choose(out[moving], *ranges[moving], clearance)
        ok = ok and found
        if not (ok or complete):
            break
    return out, ok


@functools.cache
def _default_limits() -> dict[str, tuple[float, float]]:
    """``default_limits()``, computed once (not to be changed)."""
    return default_limits()


def _lateral_ranges(limits: Limits | None) -> dict[str, tuple[float, float]]:
    """Each finger's lateral angle range (low, high) [rad] from its J4 limits (``limits``,
    else the robot model's)."""
    ranges = {}
    for finger in FINGERS:
        name = _J4[finger]
        lower, upper = limits[name] if limits and name in limits else _default_limits()[name]
        sign = _GEOMETRY[finger].sign
        low, high = sorted((sign * lower, sign * upper))
        ranges[finger] = (low, high)
    return ranges


def safe_abduction(joints: Mapping[str, float], limits: Limits | None = None) -> dict[str, float]:
    """``joints`` [rad] with the J4s of FF, MF, RF and LF moved so that neighbouring fingers
    keep ``CLEARANCE`` (the rule of the module docstring); everything else unchanged.

    Args:
        joints: at least J1..J4 of FF, MF, RF and LF [rad].
        limits: J4 limits [rad] by name; the robot model's when None or where missing.
    """
    reaches = {finger: _reach(joints, finger) for finger in FINGERS}
    phi = {finger: _GEOMETRY[finger].sign * joints[_J4[finger]] for finger in FINGERS}
    ranges = _lateral_ranges(limits)
    result, ok = _sweep(phi, ranges, reaches, complete=False)
    if not ok:  # scale every J4 towards 0 (parallel fingers always have the clearance)
        good, bad = 0.0, 1.0
        result, _ = _sweep({f: 0.0 for f in FINGERS}, ranges, reaches)
        for _ in range(_SCALINGS):
            middle = (good + bad) / 2
            candidate, found = _sweep(
                {f: middle * v for f, v in phi.items()}, ranges, reaches, complete=False
            )
            if found:
                good, result = middle, candidate
            else:
                bad = middle
    out = dict(joints)
    for finger in FINGERS:
        name = _J4[finger]
        value = _GEOMETRY[finger].sign * result[finger]
        out[name] = joints[name] if value == joints[name] else value
    return out
