"""CartesianArm: the palm target, its IK goals and the safety checks of their answers (seed
5.5.2, docs/architecture.md "Seed semantics kept").

Pure logic, no clock and no I/O: the Runtime passes the robot's state in (``RobotState``: joint
values [rad] in ``mtrc.names.ALL_JOINTS`` order), posts the ``IKJob``s returned here to its IK
mailbox, and hands the answers back to ``judge``, which says which joint targets to apply.
Positions are metres in the world frame (floor below the arm base, z up, y falling towards the
front of the robot), angles radians.

The palm target (``PalmTarget``: position and yaw) is kept inside the safe box (seed Table 4.3)
and the yaw range. Tele-op steps move it by 1 cm (``arm`` message ``step``); ``home`` sends it
to (0, y_min, z_max) with yaw 0 (seed 5.5.2).

Requests: IK for the arm joints only (``joints`` = the seven arm joints, the hand held at its
targets), seeded with the current joint targets (where the robot is heading), a pose goal for
the ``palm`` (position and palm-down orientation turned by the yaw), a minimal-displacement
goal, ``avoid_collisions``, and the work budget ``arm.ik_timeout_s``.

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

Checks and retries (``judge``): an answer is accepted when the solver reports success (within
tolerance, collision-free: ``avoid_collisions``) and no arm joint moves more than
``arm.max_jump_deg`` (15 deg) from its measured value; the home goal skips the jump check while
the interlock is held. A rejected answer is retried with the next retry number (1 ..
``arm.ik_retries``; the solver starts elsewhere for each), each retry on a leg half as long as the
one before (below), after which the goal is given up until a new one comes.

Legs (an extension of the seed, which asked for the goal itself and so never moved towards a
goal more than 15 degrees away): the arm approaches a goal in legs of at most ``MAX_LEG_M``
(2 cm) and ``MAX_LEG_YAW`` (5 deg) from the palm pose of the current targets, each checked like
any answer. A leg (the first one too) is asked for only once the measured arm is within
``ARRIVED_RAD`` (0.5 deg) of its targets on every arm joint (``poll``), so that the answer stays
within 15 degrees of the measured arm and each leg starts nearly at rest (straight palm paths).
The home goal is one leg, asked for at once.

Goal ids: every new goal gets the next id; an answer to an older goal is still judged and
applied if it passes (with goals replacing each other faster than the solver answers, waiting
for the latest would never move the robot), but never retried. ``cancel`` (stop, interlock
released) discards every answer to the goals before it.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Final, Literal

import numpy as np
import numpy.typing as npt

from mtrc.config import ArmSettings
from mtrc.control.mapping import YAW_RANGE, Box, PalmTarget, Range, clip, home_palm
from mtrc.kinematics.description import HOME_POSE, PALM_DOWN_QUATERNION, PALM_NORMAL_IN_PALM
from mtrc.kinematics.model import RobotModel
from mtrc.kinematics.request import (
    IKErrorCode,
    IKRequest,
    IKResponse,
    PoseGoalSpec,
    SecondaryGoalSpec,
    Tolerance,
)
from mtrc.names import ALL_JOINTS, ARM_JOINTS, PALM_LINK

FloatArray = npt.NDArray[np.float64]
Quaternion = tuple[float, float, float, float]

REJECTED_JUMP: Final = 10
"""``ik.error_code`` of an answer the solver found but that moved an arm joint too far."""
REJECTED_CHECK: Final = 11
"""``ik.error_code`` of an approximate answer that missed a check of the control (fingertips:
position error, palm tilt or palm outside the safe box)."""

MAX_LEG_M: Final = 0.02
"""Longest palm move of one leg [m]."""
MAX_LEG_YAW: Final = math.radians(5.0)
"""Largest yaw change of one leg [rad]."""
ARRIVED_RAD: Final = math.radians(0.5)
"""A leg is asked for once every arm joint is this close to its target [rad]: nearly at rest,
so the motion generator starts each leg from (almost) rest and moves the joints on a straight
line in joint space (phase synchronised): the palm stays within millimetres of its straight
path (a leg taken over while moving fast bends it by centimetres)."""
NO_PROGRESS_RAD: Final = 1e-6
"""A leg whose answer moves no joint further than this from its targets ends the goal [rad]."""
ARM_TOLERANCE: Final = Tolerance(position=1e-4, orientation=1e-3)
"""The palm goal's tolerances: 0.1 mm [m], 0.06 deg [rad]."""
MINIMAL_DISPLACEMENT: Final = SecondaryGoalSpec(weight=0.01)
"""Prefer answers near the seed (seed 6.1: it keeps the arm from jumping between solutions)."""
JUMP_WINDOW: Final = 0.9
"""A leg's IK searches only arm configurations within this fraction of ``arm.max_jump_deg``
of the measured arm (``IKJob.limits``): the global phase would otherwise often return a
branch flip that the jump check then rejects, and the approach would stall."""
_TWO_PI: Final = 2.0 * math.pi
_SETTLE_FIRST_RAD: Final = 1e-12
"""The first step inwards from a closed-form boundary the reach model does not admit [rad]."""
_SETTLE_RAD: Final = 1e-5
"""How far inwards ``_settle`` looks for an admitted yaw [rad] (the two forms differ by float
rounding only, about 1e-15 rad)."""
_ARM_INDEX: Final = np.arange(len(ARM_JOINTS))


# --------------------------------------------------------------------------------------------
# Jobs for the IK mailbox (``mtrc.server.ik_worker``)

Owner = Literal["arm", "fingertips"]
"""Which control a job belongs to; its answer goes back there."""


@dataclass(frozen=True, eq=False)
class IKJob:
    """One request to solve.

    Attributes:
        owner: the control that posted it.
        goal_id: the owner's goal counter; an answer to an older goal is stale.
        retry: the solver's retry number (0 first, 1..N for retries: a new start each).
        request: the IK request.
        limits: narrower limits for this job's answer ({joint: (lower, upper)} [rad]; the
            solver's ``limits``): the arm joints within ``JUMP_WINDOW`` of the jump limit
            around the measured arm, or None (the home move).
    """

    owner: Owner
    goal_id: int
    retry: int
    request: IKRequest
    limits: Mapping[str, tuple[float, float]] | None = None


@dataclass(frozen=True, eq=False)
class IKAnswer:
    """The solver's answer to ``job``."""

    job: IKJob
    response: IKResponse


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


def leg_towards(start: PalmTarget, goal: PalmTarget, fraction: float) -> tuple[PalmTarget, bool]:
    """The palm pose one leg from ``start`` towards ``goal`` (at most ``MAX_LEG_M`` and
    ``MAX_LEG_YAW``, times ``fraction``), and whether it is ``goal`` itself."""
    d = np.subtract(goal.position, start.position)
    distance = float(np.linalg.norm(d))
    turn = goal.yaw - start.yaw
    scale = 1.0
    if distance > MAX_LEG_M:
        scale = min(scale, MAX_LEG_M / distance)
    if abs(turn) > MAX_LEG_YAW:
        scale = min(scale, MAX_LEG_YAW / abs(turn))
    scale *= fraction
    if scale >= 1.0:
        return goal, True
    p = np.asarray(start.position) + scale * d
    return PalmTarget(float(p[0]), float(p[1]), float(p[2]), start.yaw + scale * turn), False


# --------------------------------------------------------------------------------------------
# The robot's state as the controls see it


@dataclass(frozen=True)
class RobotState:
    """Joint values [rad] in ``ALL_JOINTS`` order, and whether the interlock is held.

    Attributes:
        measured: the latest measured values (NaN: not measured yet).
        targets: the AxisManager's targets (where the robot is heading).
        interlock: the effective interlock.
    """

    measured: FloatArray
    targets: FloatArray
    interlock: bool

    @property
    def known(self) -> bool:
        """Every joint measured and targeted (the AxisManager is initialised)."""
        return bool(np.isfinite(self.measured).all() and np.isfinite(self.targets).all())

    def seed(self) -> dict[str, float]:
        """The IK seed: every joint's target [rad] by name."""
        return dict(zip(ALL_JOINTS, self.targets.tolist(), strict=True))


@dataclass(frozen=True)
class Decision:
    """What ``judge`` concluded about one answer.

    Attributes:
        targets: joint targets [rad] to apply, or None.
        job: the next job to post (a retry), or None.
        status: the ``ik`` status to show (``{ok, ms, error_code}``), or None for an answer
            that was discarded unseen (a goal before ``cancel``).
    """

    targets: dict[str, float] | None = None
    job: IKJob | None = None
    status: dict[str, object] | None = None


def arm_jump(solution: Mapping[str, float], measured: FloatArray) -> float:
    """The largest change of an arm joint from ``measured`` to ``solution`` [rad]; inf if an
    arm joint is not measured."""
    values = np.array([solution[name] for name in ARM_JOINTS])
    jump = np.abs(values - measured[_ARM_INDEX])
    return float(jump.max()) if np.all(np.isfinite(jump)) else math.inf


# --------------------------------------------------------------------------------------------
# Goal tracking shared by the arm and the fingertip mapping


class GoalTracker(ABC):
    """Goal ids, legs, retries, arrival and cancelling for one IK-driven control.

    Subclasses say how a goal becomes a request for a leg (``_request``) and what an answer
    must pass beyond the solver's success (``_check``).

    Args:
        owner: the ``IKJob.owner`` of this control's jobs.
        retries: retries of a rejected answer before the goal is given up.
        max_jump: the largest accepted arm joint change from the measured state [rad].
    """

    def __init__(self, owner: Owner, retries: int, max_jump: float) -> None:
        self.owner: Owner = owner
        self.retries = int(retries)
        self.max_jump = float(max_jump)
        self._goal_id = 0
        self._valid_from = 1
        self._active = False
        self._full = False
        self._waiting = False
        self._last_job: IKJob | None = None

    # -- to be provided --------------------------------------------------------------------------

    @abstractmethod
    def _request(self, state: RobotState, fraction: float) -> tuple[IKRequest, bool] | None:
        """The request for the next leg, ``fraction`` (0 < f <= 1) of the longest allowed,
        and whether it reaches the goal; None if there is nothing to ask."""

    @abstractmethod
    def _check(self, response: IKResponse, state: RobotState) -> int:
        """0 if an answer the solver calls usable passes this control's checks, else the
        ``ik.error_code`` to report."""

    def _skips_jump_check(self, state: RobotState) -> bool:
        """Whether the current goal may move joints further than ``max_jump``."""
        return False

    def _usable(self, response: IKResponse) -> bool:
        """Whether the solver's answer is worth checking (default: it succeeded)."""
        return response.ok

    def _joints(self) -> Sequence[str]:
        """The joints whose solution values become targets."""
        return ARM_JOINTS

    def _waits_for_arrival(self) -> bool:
        """Whether a leg is asked for only once the arm is near its targets."""
        return True

    # -- the loop ----------------------------------------------------------------------------

    @property
    def busy(self) -> bool:
        """True while a goal is being worked on (not reached, not given up)."""
        return self._active

    @property
    def due(self) -> bool:
        """True while a leg waits to be asked for (``poll``)."""
        return self._active and self._waiting

    def _new_goal(self, state: RobotState) -> IKJob | None:
        """Start on a new goal: the first leg's job, or None if nothing can be asked now (it
        is asked for by ``poll`` once the arm is near its targets)."""
        self._goal_id += 1
        self._active = True
        self._waiting = True
        self._last_job = None
        return self.poll(state)

    def _leg(self, state: RobotState, retry: int) -> IKJob | None:
        fraction = 0.5**retry
        made = self._request(state, fraction) if state.known else None
        if made is None:
            self._active = False
            return None
        request, full = made
        self._full = full
        job = IKJob(self.owner, self._goal_id, retry, request, self._limits(state))
        self._last_job = job
        return job

    def _limits(self, state: RobotState) -> dict[str, tuple[float, float]] | None:
        """The arm joints' window for a leg's answer: ``JUMP_WINDOW`` x the jump limit around
        the measured arm [rad] (the arm moves a little more before the answer is judged), or
        None where the jump check is skipped (the home move while the interlock is held)."""
        if state.interlock and self._skips_jump_check(state):
            return None
        reach = JUMP_WINDOW * self.max_jump
        measured = state.measured[_ARM_INDEX].tolist()
        return {name: (q - reach, q + reach) for name, q in zip(ARM_JOINTS, measured, strict=True)}

    def poll(self, state: RobotState) -> IKJob | None:
        """The next leg's job when one is due and every arm joint is within ``ARRIVED_RAD``
        of its target (the answer is judged against the measured arm), else None."""
        if not self._active or not self._waiting or not state.known:
            return None
        if self._waits_for_arrival():
            distance = np.abs(state.measured[_ARM_INDEX] - state.targets[_ARM_INDEX])
            if float(distance.max()) > ARRIVED_RAD:
                return None
        self._waiting = False
        return self._leg(state, retry=0)

    def cancel(self) -> None:
        """Drop the goal; answers to it (and to every earlier goal) are discarded."""
        self._active = False
        self._waiting = False
        self._valid_from = self._goal_id + 1

    def _advance(self, solution: Mapping[str, float], state: RobotState) -> None:
        """After an accepted leg: done if it was the goal or made no progress, else the next
        leg is due once the arm has arrived."""
        accepted = np.array([solution[name] for name in ALL_JOINTS], dtype=np.float64)
        moved = [ALL_JOINTS.index(name) for name in self._joints()]
        progress = float(np.max(np.abs(accepted[moved] - state.targets[moved])))
        if self._full or progress < NO_PROGRESS_RAD:
            self._active = False
        else:
            self._waiting = True

    def judge(self, answer: IKAnswer, state: RobotState) -> Decision:
        """Accept, retry or give up on an answer to one of this control's jobs."""
        job, response = answer.job, answer.response
        if job.goal_id < self._valid_from:
            return Decision()
        current = self._active and job is self._last_job
        code = int(response.error_code)
        if self._usable(response):
            code = self._check(response, state)
            checked = not (state.interlock and self._skips_jump_check(state))
            if (
                code == 0
                and checked
                and arm_jump(response.solution, state.measured) > self.max_jump
            ):
                code = REJECTED_JUMP
        status: dict[str, object] = {"ok": code == 0, "ms": response.ms, "error_code": code}
        if code == 0:
            targets = {name: response.solution[name] for name in self._joints()}
            if current:
                self._advance(response.solution, state)
            return Decision(targets=targets, status=status)
        if current and job.retry < self.retries:
            return Decision(job=self._leg(state, job.retry + 1), status=status)
        if current:
            self._active = False
        return Decision(status=status)


# --------------------------------------------------------------------------------------------
# The Cartesian arm


def _box_of(settings: ArmSettings) -> Box:
    (x0, x1), (y0, y1), (z0, z1) = settings.safe_box
    return ((x0, x1), (y0, y1), (z0, z1))


class CartesianArm(GoalTracker):
    """The palm target and its IK goals (module docstring).

    Args:
        model: the robot model (its lengths and frames).
        settings: ``arm.*``: safe box, jump limit, retries, IK budget, elbow margin.
        yaw_range: the palm yaw's range [rad].
    """

    def __init__(
        self, model: RobotModel, settings: ArmSettings, yaw_range: Range = YAW_RANGE
    ) -> None:
        super().__init__("arm", settings.ik_retries, math.radians(settings.max_jump_deg))
        self.model = model
        self.box: Box = _box_of(settings)
        self.yaw_range = yaw_range
        self.geometry = ArmGeometry.from_model(model)
        self.margin = math.radians(settings.elbow_margin_deg)
        self.timeout = float(settings.ik_timeout_s)
        self._target: PalmTarget | None = None
        self._home = False

    @property
    def target(self) -> PalmTarget | None:
        """The palm target (in the box and the yaw range), or None when there is none."""
        return self._target

    @property
    def home_target(self) -> PalmTarget:
        """The home palm target (0, y_min, z_max), yaw 0."""
        return home_palm(self.box)

    def palm_of(self, q: FloatArray) -> PalmTarget:
        """The palm pose of the joint values ``q`` [rad] (position [m], yaw [rad])."""
        position, rotation = self.model.frame_pose(q, PALM_LINK)
        return PalmTarget(
            float(position[0]), float(position[1]), float(position[2]), palm_yaw(rotation)
        )

    def reference(self, state: RobotState) -> PalmTarget | None:
        """Where a relative move starts: the target, else the measured palm clipped into the
        box and the yaw range (None before the robot is measured)."""
        if self._target is not None:
            return self._target
        if not state.known:
            return None
        return self.palm_of(state.measured).clipped(self.box, self.yaw_range)

    def move_to(self, target: PalmTarget, state: RobotState) -> IKJob | None:
        """A new palm target (clipped into the box and the yaw range); returns the first job."""
        self._target = target.clipped(self.box, self.yaw_range)
        self._home = False
        return self._new_goal(state)

    def step(self, delta: Sequence[float], state: RobotState) -> IKJob | None:
        """Move the palm target by ``delta`` [m, world] from ``reference``."""
        start = self.reference(state)
        if start is None:
            return None
        dx, dy, dz = (float(v) for v in delta)
        return self.move_to(PalmTarget(start.x + dx, start.y + dy, start.z + dz, start.yaw), state)

    def go_home(self, state: RobotState) -> IKJob | None:
        """Send the palm home (seed 5.5.2): one leg, the jump check skipped while the interlock
        is held; the IK starts from the home pose's arm joints."""
        self._target = self.home_target
        self._home = True
        return self._new_goal(state)

    def cancel(self) -> None:
        """Drop the goal and the target (the next move starts from the measured palm)."""
        super().cancel()
        self._target = None
        self._home = False

    # -- GoalTracker -----------------------------------------------------------------------------

    def _skips_jump_check(self, state: RobotState) -> bool:
        return self._home

    def _waits_for_arrival(self) -> bool:
        return not self._home

    def _request(self, state: RobotState, fraction: float) -> tuple[IKRequest, bool] | None:
        target = self._target
        if target is None:
            return None
        seed = state.seed()
        measured_yaw = self.palm_of(state.measured).yaw
        if self._home:
            seed.update({name: HOME_POSE[name] for name in ARM_JOINTS})
            leg, full = target, True
        else:
            goal = PalmTarget(target.x, target.y, target.z, self.yaw_for(target, measured_yaw))
            leg, full = leg_towards(self.palm_of(state.targets), goal, fraction)
        yaw = self.yaw_for(leg, measured_yaw)
        return self.request(leg.position, yaw, seed), full

    def yaw_for(self, palm: PalmTarget, measured_yaw: float | None) -> float:
        """The yaw [rad] to ask for at ``palm``'s position, ``palm.yaw`` preferred
        (``choose_yaw``)."""
        return choose_yaw(
            self.geometry,
            palm.position,
            palm.yaw,
            measured_yaw,
            margin=self.margin,
            yaw_range=self.yaw_range,
        )

    def request(
        self, position: Sequence[float], yaw: float, seed: Mapping[str, float]
    ) -> IKRequest:
        """The IK request putting the palm at ``position`` [m] palm down with ``yaw`` [rad],
        moving the arm joints only, from ``seed`` [rad]."""
        return IKRequest(
            joints=list(ARM_JOINTS),
            seed=dict(seed),
            timeout=self.timeout,
            tolerance=ARM_TOLERANCE,
            pose_goals=[
                PoseGoalSpec(
                    link=PALM_LINK,
                    position=(float(position[0]), float(position[1]), float(position[2])),
                    orientation=palm_down_quaternion(yaw),
                )
            ],
            minimal_displacement=MINIMAL_DISPLACEMENT,
            avoid_collisions=True,
        )

    def _check(self, response: IKResponse, state: RobotState) -> int:
        return 0 if response.error_code == IKErrorCode.SUCCESS else int(response.error_code)
