"""The palm-down yaw: which yaws of a palm-down pose the LWR can reach, and the yaw the arm
asks for (``choose_yaw``); orientation helpers for palm-down poses. Positions are metres in the
world frame (floor below the arm base, z up, y falling towards the front of the robot), angles
radians.

Yaw (``choose_yaw``). Palm down is a requirement, the commanded yaw a preference. With the palm
down the forearm is horizontal, so the arm's wrist centre lies ``hand`` (0.53 m) behind the palm
along the fingers, and the yaw decides where: near the arm (y > about -0.93 at x <= 0.1) the
home yaw puts the wrist centre so close to the shoulder that the elbow (A3) would have to bend
beyond its 120 degree limit. ``ArmGeometry`` computes the elbow angle a palm pose needs from the
model's link lengths (law of cosines, exact for this arm: its shoulder, elbow and wrist axes
meet in points); a yaw is *feasible* when that angle lies within
``[elbow_margin, limit - elbow_margin]`` (``arm.elbow_margin_deg``, 10 deg: not stretched out,
not at the limit). The yaw used is the commanded one when feasible, else the feasible yaw nearest
to it. Where the commanded yaw lies in a gap of infeasible yaws with feasible ones on both sides,
the side of the palm's measured yaw is taken (hysteresis), so that moving the palm across the
front of the arm does not flip the hand from one side of the gap to the other. The answer must
still pass the solver's tolerances; the geometry only picks the yaw to ask for. (An approximate
solve with a weak orientation goal was tried first: the solver trades tilt against yaw and
position alike, and left the palm 3-7 degrees off palm down and 3-6 mm off target at the near
corners of the box.)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt

from mtrc.control.mapping import YAW_RANGE, Range, clip
from mtrc.kinematics.description import PALM_DOWN_QUATERNION, PALM_NORMAL_IN_PALM
from mtrc.kinematics.model import RobotModel
from mtrc.names import PALM_LINK

FloatArray = npt.NDArray[np.float64]

Quaternion = tuple[float, float, float, float]

_TWO_PI: Final = 2.0 * math.pi
_SETTLE_FIRST_RAD: Final = 1e-12
"""The first step inwards from a closed-form boundary the reach model does not admit [rad]."""
_SETTLE_RAD: Final = 1e-5
"""How far inwards ``_settle`` looks for an admitted yaw [rad] (the two forms differ by float
rounding only, about 1e-15 rad)."""


# --------------------------------------------------------------------------------------------
# Orientation helpers


def _multiply(a: Quaternion, b: Quaternion) -> Quaternion:
    """The Hamilton product a b of quaternions [x, y, z, w]."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + bw * ax + ay * bz - az * by,
        aw * by + bw * ay + az * bx - ax * bz,
        aw * bz + bw * az + ax * by - ay * bx,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def palm_down_quaternion(yaw: float) -> Quaternion:
    """The palm-down home orientation turned by ``yaw`` [rad] about world z, ``[x, y, z, w]``."""
    turn = (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))
    return _multiply(turn, PALM_DOWN_QUATERNION)


def palm_yaw(rotation: FloatArray) -> float:
    """The yaw [rad] of a palm rotation (palm to world): the angle about world z from world -y
    to the fingers' direction (palm +z) projected onto the floor."""
    fingers = rotation[:, 2]
    return math.atan2(float(fingers[0]), float(-fingers[1]))


def palm_tilt(rotation: FloatArray) -> float:
    """The angle [rad] between the palm's normal (``PALM_NORMAL_IN_PALM``) and world -z."""
    normal = rotation @ np.asarray(PALM_NORMAL_IN_PALM)
    return math.acos(max(-1.0, min(1.0, float(-normal[2]))))


# --------------------------------------------------------------------------------------------
# Reach of the arm with the palm down


@dataclass(frozen=True)
class ArmGeometry:
    """The LWR's reach with the palm down, from the robot model.

    Attributes:
        shoulder: the shoulder centre (A1 and A2 axes) [m, world].
        upper_arm: shoulder centre to elbow centre (A3) [m].
        forearm: elbow centre to wrist centre (A5) [m].
        hand: wrist centre to the palm origin, along the flange axis [m].
        elbow_limit: the elbow joint's (``lwr_arm_3_joint``) limit [rad].
    """

    shoulder: tuple[float, float, float]
    upper_arm: float
    forearm: float
    hand: float
    elbow_limit: float

    @classmethod
    def from_model(cls, model: RobotModel) -> ArmGeometry:
        """Measure the lengths on ``model`` with every joint at 0 (the arm straight up)."""
        q = np.zeros(model.nq)
        shoulder = model.frame_pose(q, "lwr_arm_1_joint")[0]
        elbow = model.frame_pose(q, "lwr_arm_3_joint")[0]
        wrist = model.frame_pose(q, "lwr_arm_5_joint")[0]
        palm = model.frame_pose(q, PALM_LINK)[0]
        i = model.index("lwr_arm_3_joint")
        return cls(
            shoulder=(float(shoulder[0]), float(shoulder[1]), float(shoulder[2])),
            upper_arm=float(np.linalg.norm(elbow - shoulder)),
            forearm=float(np.linalg.norm(wrist - elbow)),
            hand=float(np.linalg.norm(palm - wrist)),
            elbow_limit=float(min(-model.lower[i], model.upper[i])),
        )

    def elbow_angles(self, wrist: FloatArray) -> FloatArray:
        """The elbow bend [rad] (0: straight) putting the wrist centre at ``wrist`` (..., 3)
        [m, world]; NaN where it is out of reach (beyond the straight arm)."""
        # np.add.reduce is np.sum, and minimum(maximum()) np.clip, without their wrappers
        d2 = np.add.reduce((wrist - np.asarray(self.shoulder)) ** 2, axis=-1)
        a, b = self.upper_arm, self.forearm
        cosine = (d2 - a * a - b * b) / (2.0 * a * b)
        with np.errstate(invalid="ignore"):
            angle = np.arccos(np.minimum(np.maximum(cosine, -1.0), 1.0))
        return np.where(cosine > 1.0, np.nan, angle)

    def wrist_centres(self, anchor: FloatArray, offset: FloatArray, yaws: FloatArray) -> FloatArray:
        """Wrist centres (n, 3) [m, world] for ``anchor - Rz(yaw) @ offset`` where ``offset``
        (3,) is the anchor's position relative to the wrist centre at yaw 0 [m]."""
        c, s = np.cos(yaws), np.sin(yaws)
        ox, oy, oz = (float(v) for v in offset)
        z = np.full_like(c, anchor[2] - oz)
        return np.stack([anchor[0] - (c * ox - s * oy), anchor[1] - (s * ox + c * oy), z], axis=-1)

    def palm_offset(self) -> FloatArray:
        """The palm's position relative to the wrist centre at yaw 0, palm down [m]: the
        fingers (and the flange axis) point along world -y."""
        return np.array([0.0, -self.hand, 0.0])


def _admitted(geometry: ArmGeometry, angles: FloatArray, margin: float) -> npt.NDArray[np.bool_]:
    """Whether each elbow bend of ``angles`` [rad] lies within ``[margin, limit - margin]``
    (NaN, out of reach: False)."""
    with np.errstate(invalid="ignore"):
        ok = (angles >= margin) & (angles <= geometry.elbow_limit - margin)
    return np.asarray(ok, dtype=np.bool_)


def feasible_yaws(
    geometry: ArmGeometry,
    anchor: Sequence[float],
    yaws: npt.ArrayLike,
    margin: float,
    offset: FloatArray | None = None,
) -> npt.NDArray[np.bool_]:
    """Whether the arm reaches ``anchor`` (the palm, or a point ``offset`` from the wrist
    centre) palm down at each of ``yaws`` [rad], with the elbow bent at least ``margin`` and at
    most its limit minus ``margin`` [rad]."""
    yaw_array = np.atleast_1d(np.asarray(yaws, dtype=np.float64))
    off = geometry.palm_offset() if offset is None else offset
    wrists = geometry.wrist_centres(np.asarray(anchor, dtype=np.float64), off, yaw_array)
    return _admitted(geometry, geometry.elbow_angles(wrists), margin)


@dataclass(frozen=True)
class _YawReach:
    """The feasible yaws at one anchor (``choose_yaw``).

    ``angles`` and ``feasible`` are the reach model itself (``ArmGeometry``, vectorised: a yaw
    gives the same answer alone or among others); ``arcs`` is its closed form, which gives the
    boundaries of the feasible yaws that ``feasible`` then confirms.

    The closed form: with the palm down the wrist centre circles the anchor as the yaw turns,
    so its squared distance from the shoulder is ``d2(yaw) = k - 2 r cos(yaw - phase)`` [m^2],
    and the elbow bend lies within the margins exactly where ``d2`` lies between the squared
    distances of the most and the least bent elbow allowed, i.e. where ``cos(yaw - phase)``
    lies in ``[low_cos, high_cos]``: where ``|yaw - phase|`` (modulo 2 pi) lies between
    ``acos(high_cos)`` (closer to ``phase`` the elbow would bend too far) and ``acos(low_cos)``
    (further away the arm would have to stretch beyond the margin).

    Attributes:
        geometry: the arm's reach.
        point: the anchor [m, world].
        offset: the anchor's position relative to the wrist centre at yaw 0 [m].
        margin: the elbow margin [rad].
        phase: the yaw putting the wrist centre nearest to the shoulder [rad].
        low_cos: the closed form's lower bound on ``cos(yaw - phase)``.
        high_cos: its upper bound.
    """

    geometry: ArmGeometry
    point: FloatArray
    offset: FloatArray
    margin: float
    phase: float
    low_cos: float
    high_cos: float

    @classmethod
    def at(
        cls, geometry: ArmGeometry, anchor: Sequence[float], margin: float, offset: FloatArray
    ) -> _YawReach:
        """The feasible yaws at ``anchor`` [m] for ``offset`` [m] and ``margin`` [rad]."""
        point = np.asarray(anchor, dtype=np.float64)
        sx, sy, sz = geometry.shoulder
        px, py, pz = float(point[0]) - sx, float(point[1]) - sy, float(point[2]) - sz
        ox, oy, oz = (float(v) for v in offset)
        height = pz - oz
        k = px * px + py * py + ox * ox + oy * oy + height * height
        along, across = px * ox + py * oy, py * ox - px * oy
        r = math.hypot(along, across)
        a, b = geometry.upper_arm, geometry.forearm
        most = a * a + b * b + 2.0 * a * b * math.cos(geometry.elbow_limit - margin)
        least = a * a + b * b + 2.0 * a * b * math.cos(margin)
        if r > 0.0:
            low_cos, high_cos = (k - least) / (2.0 * r), (k - most) / (2.0 * r)
        else:  # the anchor above the shoulder: every yaw alike
            low_cos, high_cos = (-1.0, 1.0) if most <= k <= least else (1.0, -1.0)
        phase = math.atan2(across, along)
        return cls(geometry, point, offset, margin, phase, low_cos, high_cos)

    def angles(self, yaws: FloatArray) -> FloatArray:
        """The elbow bends [rad] at ``yaws`` [rad] (NaN: out of reach)."""
        return self.geometry.elbow_angles(
            self.geometry.wrist_centres(self.point, self.offset, yaws)
        )

    def feasible(self, yaws: FloatArray) -> npt.NDArray[np.bool_]:
        """Whether each of ``yaws`` [rad] is feasible (``feasible_yaws``)."""
        return _admitted(self.geometry, self.angles(yaws), self.margin)

    def arcs(self, low: float, high: float) -> list[tuple[float, float]]:
        """The closed form's feasible yaws within ``[low, high]`` [rad]: disjoint closed
        intervals, in increasing order."""
        if self.low_cos > self.high_cos or self.low_cos > 1.0 or self.high_cos < -1.0:
            return []
        inner = math.acos(min(self.high_cos, 1.0))
        outer = math.acos(max(self.low_cos, -1.0))
        turns = range(
            math.floor((low - self.phase) / _TWO_PI) - 1,
            math.ceil((high - self.phase) / _TWO_PI) + 2,
        )
        pieces = sorted(
            (max(start, low), min(end, high))
            for centre in (self.phase + _TWO_PI * turn for turn in turns)
            for start, end in ((centre - outer, centre - inner), (centre + inner, centre + outer))
            if max(start, low) <= min(end, high)
        )
        merged: list[tuple[float, float]] = []
        for start, end in pieces:
            if merged and start <= merged[-1][1]:
                merged[-1] = (merged[-1][0], max(end, merged[-1][1]))
            else:
                merged.append((start, end))
        return merged

    def gap_middle(self, yaw: float) -> float:
        """The yaw bending the elbow most nearest to ``yaw`` [rad]: the middle of the gap of
        yaws that bend it too far."""
        return self.phase + _TWO_PI * round((yaw - self.phase) / _TWO_PI)


def _settle(reach: _YawReach, edge: float, inward: float) -> float | None:
    """``edge`` [rad], a boundary of the closed form's feasible yaws, or the nearest yaw
    ``inward`` (+1 or -1) of it that the reach model admits, at most ``_SETTLE_RAD`` [rad]
    in (float rounding of the two forms); None if there is none."""
    step = _SETTLE_FIRST_RAD
    yaw = edge
    while abs(yaw - edge) <= _SETTLE_RAD:
        if bool(reach.feasible(np.array([yaw]))[0]):
            return yaw
        yaw = edge + inward * step
        step *= 4.0
    return None


def _nearest(reach: _YawReach, edges: Sequence[float], inward: float) -> float | None:
    """The first of ``edges`` [rad] (nearest first) that settles (``_settle``), settled."""
    for edge in edges:
        if (yaw := _settle(reach, edge, inward)) is not None:
            return yaw
    return None


def choose_yaw(
    geometry: ArmGeometry,
    anchor: Sequence[float],
    commanded: float,
    measured: float | None,
    *,
    margin: float,
    yaw_range: Range = YAW_RANGE,
    offset: FloatArray | None = None,
) -> float:
    """The yaw [rad] to ask the IK for (module docstring): ``commanded`` if feasible at
    ``anchor``, else the feasible yaw nearest to it (within ``yaw_range``). Where ``commanded``
    lies in the gap of yaws that would bend the elbow too far, with feasible yaws on both
    sides, the side of ``measured`` relative to the gap's middle (the yaw bending the elbow
    most). ``commanded`` if no yaw is feasible.

    The nearest feasible yaw on each side is the boundary of the feasible yaws there, from the
    reach's closed form (``_YawReach.arcs``), confirmed by the reach model (``_settle``)."""
    low, high = yaw_range
    commanded = clip(low, high, commanded)
    reach = _YawReach.at(
        geometry, anchor, margin, geometry.palm_offset() if offset is None else offset
    )
    arcs = reach.arcs(low, high)
    likely = any(start <= commanded <= end for start, end in arcs)
    if likely and bool(reach.feasible(np.array([commanded]))[0]):
        return commanded
    below = [min(end, commanded) for start, end in reversed(arcs) if start <= commanded]
    above = [max(start, commanded) for start, end in arcs if end >= commanded]
    probes = [commanded, *below[:1], *above[:1]]  # one evaluation of the reach model
    bends = reach.angles(np.array(probes))
    admitted = dict(zip(probes, _admitted(geometry, bends, margin).tolist(), strict=False))
    if admitted[commanded]:
        return commanded
    sides: dict[str, float] = {}
    for side, edges, inward in (("below", below, -1.0), ("above", above, 1.0)):
        yaw = edges[0] if edges and admitted[edges[0]] else _nearest(reach, edges, inward)
        if yaw is not None:
            sides[side] = yaw
    if not sides:
        return commanded
    if len(sides) == 1:
        return next(iter(sides.values()))
    if bool(bends[0] > geometry.elbow_limit - margin):  # in the gap (NaN compares False)
        middle = reach.gap_middle(commanded)
        reference = commanded if measured is None else measured
        return sides["above"] if reference >= middle else sides["below"]
    return min(sides.values(), key=lambda yaw: (abs(yaw - commanded), yaw))
