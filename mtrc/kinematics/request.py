"""IK requests and responses on the wire (docs/protocol.md, "IK requests and responses").

The request mirrors BioIK's IKRequest (seed Table 4.1). Every field but the goals is optional;
unknown fields, non-finite numbers, unknown joint names and zero quaternions are refused at
validation time. Link names are checked against the robot model when the request is solved
(``UnknownJointError``), because the model, not this module, knows its frames.

Units: positions [m] in the world frame, quaternions ``[x, y, z, w]`` (normalised here), joint
values [rad], ``timeout`` [s], position tolerances [m], orientation tolerances [rad] (rotation
angle).
"""

from __future__ import annotations

import hashlib
import json
import math
from enum import IntEnum
from typing import Annotated, Final

from pydantic import AfterValidator, BaseModel, ConfigDict, Field

from mtrc.names import ALL_JOINTS

_KNOWN_JOINTS = frozenset(ALL_JOINTS)


class IKErrorCode(IntEnum):
    """``error_code`` of an IK response (0 is success, as docs/protocol.md fixes).

    - ``SUCCESS`` (0): every primary goal is within its tolerance (and, with
      ``avoid_collisions``, the answer is collision-free).
    - ``NO_SOLUTION`` (1): the work budget set by ``timeout`` x ``attempts`` was spent and some
      primary goal is still outside its tolerance.
    - ``COLLISION`` (2): ``avoid_collisions`` was set and every answer within tolerance that was
      found collides; none collision-free was found within the budget.
    - ``STALLED`` (3): the wall-clock guard (far above the timeout) fired before the budget was
      spent, e.g. on a stalled machine: the answer is best-so-far and not reproducible.
    - ``BAD_REQUEST`` (4): ``mtrc ik`` only: the line is not valid JSON or not a valid request.
    - ``UNKNOWN_NAME`` (5): ``mtrc ik`` only: a goal names a link the robot does not have.
    """

    SUCCESS = 0
    NO_SOLUTION = 1
    COLLISION = 2
    STALLED = 3
    BAD_REQUEST = 4
    UNKNOWN_NAME = 5


def _known_joint(name: str) -> str:
    if name not in _KNOWN_JOINTS:
        raise ValueError(f"unknown joint {name!r}")
    return name


def _unit_quaternion(q: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
    norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if not norm > 1e-9:
        raise ValueError("quaternion has (near) zero norm and cannot be normalised")
    return (q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm)


def _unit_vector(v: tuple[float, float, float]) -> tuple[float, float, float]:
    norm = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if not norm > 1e-9:
        raise ValueError("direction has (near) zero length and cannot be normalised")
    return (v[0] / norm, v[1] / norm, v[2] / norm)


JointName = Annotated[str, AfterValidator(_known_joint)]
"""A joint name of docs/protocol.md (``mtrc.names.ALL_JOINTS``)."""
MAX_COORDINATE_M: Final = 1000.0
"""Largest magnitude of a goal position's coordinate [m]: far beyond any reach, far below where
squared distances overflow (a goal at 1e308 m would make the solver's numbers non-finite)."""
Coordinate = Annotated[float, Field(ge=-MAX_COORDINATE_M, le=MAX_COORDINATE_M)]
Position = tuple[Coordinate, Coordinate, Coordinate]
"""A point in the world frame [m], each coordinate within ``MAX_COORDINATE_M``."""
Quaternion = Annotated[tuple[float, float, float, float], AfterValidator(_unit_quaternion)]
"""An orientation in the world frame, ``[x, y, z, w]``, normalised on validation."""
Weight = Annotated[float, Field(gt=0.0, le=1e6)]
Tol = Annotated[float, Field(gt=0.0, le=10.0)]


class _Wire(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Tolerance(_Wire):
    """Success thresholds of the primary goals."""

    position: Tol = 1e-5
    """Largest accepted distance of a link from its target position [m]."""
    orientation: Tol = 1e-5
    """Largest accepted rotation angle between a link's and its target orientation [rad]."""


class PoseTolerance(_Wire):
    """A pose goal's own thresholds; a missing one falls back to the request's ``tolerance``."""

    position: Tol | None = None
    """[m]"""
    orientation: Tol | None = None
    """[rad]"""


class PositionGoalSpec(_Wire):
    """Bring the origin of ``link`` to ``position`` (world) [m]."""

    link: str
    position: Position
    weight: Weight = 1.0
    tolerance: Tol | None = None
    """This goal's distance threshold [m]; default: the request's ``tolerance.position``."""


class OrientationGoalSpec(_Wire):
    """Turn ``link`` to ``orientation`` (world, ``[x, y, z, w]``)."""

    link: str
    orientation: Quaternion
    weight: Weight = 1.0
    tolerance: Tol | None = None
    """This goal's rotation-angle threshold [rad]; default: ``tolerance.orientation``."""


class PoseGoalSpec(_Wire):
    """Both: ``link`` at ``position`` [m] with ``orientation`` (world)."""

    link: str
    position: Position
    orientation: Quaternion
    weight: Weight = 1.0
    tolerance: PoseTolerance | None = None
    """``{"position": m, "orientation": rad}``, either optional; default: the request's."""


Direction = Annotated[tuple[float, float, float], AfterValidator(_unit_vector)]
"""A direction (normalised on validation); a (near) zero vector is refused."""


class DirectionGoalSpec(_Wire):
    """Point ``link``'s ``axis`` (in its own frame) along the world ``direction``, within
    ``max_angle`` [rad] (0: exactly; > 0: anywhere inside that cone)."""

    link: str
    axis: Direction
    direction: Direction
    max_angle: Annotated[float, Field(ge=0.0, le=math.pi)] = 0.0
    weight: Weight = 1.0
    tolerance: Tol | None = None
    """The angle the axis may lie outside the cone [rad]; default: ``tolerance.orientation``."""


class SecondaryGoalSpec(_Wire):
    """A secondary goal (never blocks success), with its weight (BioIK's yaml weights)."""

    weight: Annotated[float, Field(ge=0.0, le=1e3)] = 0.01


class IKRequest(_Wire):
    """One IK request (docs/protocol.md). See ``mtrc.kinematics.solver.IKSolver`` for semantics."""

    joints: list[JointName] | None = None
    """Joints that may move; ``None``: all. A finger's J1 follows its J2 (coupling)."""
    fixed_joints: list[JointName] = Field(default_factory=list)
    """Joints that stay at their seed value even if listed in ``joints``."""
    seed: dict[JointName, float] = Field(default_factory=dict)
    """The start state [rad]; joints not given start at 0. Clipped into the joint limits."""
    timeout: Annotated[float, Field(gt=0.0, le=60.0)] = 0.005
    """Sets the work budget [s] (a fixed number of evaluations, not a wall-clock race)."""
    approximate: bool = False
    """Return the best answer found even when it misses the tolerance."""
    attempts: Annotated[int, Field(ge=1, le=100)] = 1
    """Each attempt adds one ``timeout`` of work budget to the search (BioIK/MoveIt meaning)."""
    tolerance: Tolerance = Field(default_factory=Tolerance)
    position_goals: list[PositionGoalSpec] = Field(default_factory=list)
    orientation_goals: list[OrientationGoalSpec] = Field(default_factory=list)
    pose_goals: list[PoseGoalSpec] = Field(default_factory=list)
    direction_goals: list[DirectionGoalSpec] = Field(default_factory=list)
    minimal_displacement: SecondaryGoalSpec | None = None
    """Prefer answers near the seed, joints weighted by 1 / max velocity (BioIK)."""
    avoid_joint_limits: SecondaryGoalSpec | None = None
    """Prefer joints away from the outer quarters of their ranges."""
    center_joints: SecondaryGoalSpec | None = None
    """Prefer joints near the middle of their ranges."""
    avoid_collisions: bool = False
    """Reject answers whose links collide with each other or with the table."""

    def has_goals(self) -> bool:
        """True if the request has at least one goal of any kind (a list ``*_goals`` that is not
        empty); a request without goals cannot be answered."""
        return any(
            getattr(self, name) for name in type(self).model_fields if name.endswith("_goals")
        )

    def digest(self, retry: int = 0) -> bytes:
        """A 16-byte hash of the request's canonical JSON and ``retry`` (seeds the RNG).

        Canonical: the validated request with all defaults, keys sorted, every number to
        ``DIGEST_DIGITS`` significant digits; so two spellings of one request (key order,
        omitted defaults) hash alike, and so do requests that differ only by float rounding
        (the last bits of a goal computed on another machine, or along another code path).
        """
        canonical = _rounded(self.model_dump(mode="json"))
        text = json.dumps(canonical, sort_keys=True, separators=(",", ":"))
        h = hashlib.blake2b(text.encode(), digest_size=16)
        h.update(retry.to_bytes(8, "little", signed=True))
        return h.digest()


DIGEST_DIGITS: Final = 9
"""Significant digits of the numbers in ``IKRequest.digest``: 1e-9 m or rad near 1."""


def _rounded(value: object) -> object:
    """``value`` (a request's JSON form) with every float as a string of ``DIGEST_DIGITS``
    significant digits."""
    if isinstance(value, float):
        return f"{value:.{DIGEST_DIGITS}g}"
    if isinstance(value, dict):
        return {key: _rounded(item) for key, item in value.items()}
    if isinstance(value, list):
        return [_rounded(item) for item in value]
    return value


class IKResponse(_Wire):
    """The answer to one ``IKRequest`` (docs/protocol.md), plus the work it took.

    ``solution`` holds every joint [rad]: the answer when ``ok`` or when ``approximate`` was
    asked; otherwise the seed (clipped into the limits), so applying it moves nothing.
    ``position_error`` [m] and ``orientation_error`` [rad] are the largest over the primary
    goals, for ``solution``. ``evaluations`` (an extra field) counts the forward-kinematics
    evaluations spent; it never exceeds ``solver.evaluation_budget(timeout, attempts)``.
    """

    ok: bool
    error_code: int
    solution: dict[str, float]
    ms: float
    """Solver time [ms] (wall clock; the one field that differs between runs)."""
    position_error: float
    orientation_error: float
    evaluations: int = 0

    def is_finite(self) -> bool:
        """True if every number of the response is finite (the solution and both errors)."""
        numbers = [self.ms, self.position_error, self.orientation_error, *self.solution.values()]
        return all(math.isfinite(value) for value in numbers)

    def to_wire(self) -> dict[str, object]:
        """The JSON object ``mtrc ik`` prints: docs/protocol.md's fields plus ``evaluations``."""
        return {
            "ok": self.ok,
            "error_code": self.error_code,
            "solution": self.solution,
            "ms": self.ms,
            "position_error": self.position_error,
            "orientation_error": self.orientation_error,
            "evaluations": self.evaluations,
        }
