"""The IK benchmark's problems: targets, seeds and the success check shared by every solver.

Every problem is generated from a fixed seed, so every solver and every run sees the same targets.
Configurations ``q`` are arrays over ``mtrc.names.ALL_JOINTS`` [rad]; positions are in the world
frame [m], rotations world-frame 3x3 matrices.

Problems (budget per query in brackets; "random seed": each movable joint uniform within its
limits, J1 := J2):

- ``arm_pose`` [5 ms]: TRAC-IK's protocol on the arm alone. Random arm configurations uniform
  within the limits, the flange (``lwr_arm_7_link``) pose from FK is the target, seed at zero,
  hand fixed at zero. ``arm_pose_random_seed``: the same targets from random seeds.
- ``arm_near_limits`` [5 ms]: flange poses of arm configurations with every joint within
  ``NEAR_LIMIT_FRACTION`` of its span from one of its limits, random seeds.
- ``arm_singular`` [5 ms]: flange poses of configurations with the elbow straight
  (``lwr_arm_3_joint`` = 0, a singular arm), random seeds.
- ``palm_track`` [5 ms]: a path of small steps (2 mm to 1 cm, <= 1 degree of yaw, yaw within
  +-30 degrees) through the palm safe box with the palm down (``PALM_DOWN_QUATERNION`` turned
  about world z), arm joints only, the hand fixed at ``HOME_POSE``. Each step is seeded with the
  last accepted answer (starting at ``HOME_POSE``). Parts of the box cannot be reached palm down
  at some yaws, so the path is built along a reference joint path (``reach``): every target is
  reachable, from its predecessor's reference configuration, moving no joint more than 0.04 rad.
- ``palm_cone`` [5 ms]: a palm position in the safe box and the palm normal within
  ``CONE_ANGLE_RAD`` of world down (a cone; the yaw is free), arm joints only, seeded at home;
  each target is reachable (a truth tilted within the cone, found by ``reach``).
- ``fingertips_k`` [20 ms] (k = 1, 2, 3, 5): the first k fingertips' positions (thtip, fftip,
  mftip, rftip, lftip) plus the palm orientation, all 31 joints movable; targets are FK of random
  configurations (each joint within 60 % of its half-range around mid-range, then J1 := J2 so
  that the coupled hand reaches them too), seeds near the answer (each joint +-0.1 rad, coupled,
  within the limits). ``fingertips_k_cold``: the same targets, seeded at ``HOME_POSE``.
- ``palm_fingertips_k_home`` / ``palm_fingertips_k_random`` [20 ms] (k = 3, 5): the palm pose
  and the first k fingertips' positions of such configurations, all joints, seeded at
  ``HOME_POSE`` or at random.
- ``unreachable`` [5 ms]: a palm position 1.3 to 2 m from the shoulder (beyond any reach), arm
  only, seeded at home. Nothing can succeed: the figures are the time used against the budget
  and ``excess_error_m``, how much farther each answer is than the best answer any solver
  returned for that target.

No problem carries a secondary goal (minimal displacement, centering): every solver gets the
primary goals alone, with the same meaning, so no peer carries a task that mtrc ignores.

Success (``check``), from mtrc's FK of the answer as returned: every goal within 1e-5 m and
1e-5 rad (TRAC-IK's tolerance, which every peer reaches on every problem), every joint within
its limits (1e-9 rad of slack), joints that may not move at their fixed values. J1 = J2 is not
required: peers that ignore the coupling are judged on the configuration they return.
"""

from __future__ import annotations

import dataclasses
import math
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from mtrc.config import SEED_SAFE_BOX
from mtrc.names import ALL_JOINTS, ARM_JOINTS, FINGERTIP_LINKS, FLANGE_LINK, PALM_LINK

if TYPE_CHECKING:
    from mtrc.kinematics.model import RobotModel

Vector = npt.NDArray[np.float64]
Matrix = npt.NDArray[np.float64]

BASE_SEED = 20171213
"""Seed of every random draw of the benchmark (combined with the problem's name)."""

TOLERANCE_M = 1e-5
"""Position tolerance of every problem [m] (TRAC-IK's 1e-5, which every peer reaches)."""
TOLERANCE_RAD = 1e-5
"""Orientation tolerance of every problem [rad] (rotation angle)."""
LIMIT_SLACK_RAD = 1e-9
"""An answer may exceed a joint limit by this much [rad] (float rounding), not more."""
FIXED_SLACK_RAD = 1e-9
"""A joint that may not move may differ from its fixed value by this much [rad]."""

ARM_POSE_BUDGET_S = 0.005
"""TRAC-IK's 5 ms per query."""
PALM_TRACK_BUDGET_S = 0.005
"""One tracking step of the arm [s]: the same 5 ms as an arm query."""
FINGERTIPS_BUDGET_S = 0.020
"""A 31-joint multi-goal query [s] (BioIK's PR2 whole-body setting)."""

FINGERTIP_COUNTS = (1, 2, 3, 5)
PALM_FINGERTIP_COUNTS = (3, 5)
NEAR_LIMIT_FRACTION = 0.05
"""Near-limit truths: each arm joint within this fraction of its span from a limit."""
SINGULAR_JOINT = "lwr_arm_3_joint"
"""The elbow: at 0 the arm is stretched (shoulder, elbow and wrist in line), a singularity."""
CONE_ANGLE_RAD = 0.25
"""``palm_cone``: the palm normal within this angle of world down [rad]."""
CONE_TRIES = 50
"""``palm_cone``: targets drawn per kept target at most."""
UNREACHABLE_DISTANCE_M = (1.3, 2.0)
"""``unreachable``: the palm target's distance from the shoulder [m] (reach is about 1.1 m)."""
PALM_STEP_MAX_M = 0.01
PALM_STEP_MIN_M = 0.002
YAW_STEP_MAX_RAD = math.radians(1.0)
YAW_MAX_RAD = math.radians(30.0)
PATH_MARGIN_M = 0.0
"""The palm path keeps this far inside the safe box [m]."""
PATH_JOINT_STEP_RAD = 0.04
"""The palm path's reference configurations move no joint more than this a step [rad]."""
PATH_TRIES = 100
"""Steps drawn before the palm path gives up (it never has to)."""
REACH_ITERATIONS = 50
REACH_TOLERANCE = 1e-10
"""``reach``: the pose error [m, rad] it must get below (far below the benchmark's)."""
REACH_DAMPING = 1e-8
HALF_RANGE_FRACTION = 0.6
"""Fingertip targets: each joint within this fraction of its half-range around mid-range."""
SEED_NOISE_RAD = 0.1
"""Warm seeds of the fingertip problems: each joint within this of the answer [rad]."""


@dataclass(frozen=True)
class PoseGoal:
    """A frame's position [m] and rotation (world)."""

    link: str
    position: Vector
    rotation: Matrix


@dataclass(frozen=True)
class PositionGoal:
    """A frame's origin at a world position [m]."""

    link: str
    position: Vector


@dataclass(frozen=True)
class OrientationGoal:
    """A frame's rotation (world)."""

    link: str
    rotation: Matrix


@dataclass(frozen=True)
class DirectionGoal:
    """A frame's ``axis`` (its own frame) within ``max_angle`` [rad] of a world ``direction``."""

    link: str
    axis: Vector
    direction: Vector
    max_angle: float


@dataclass(frozen=True)
class Goals:
    """The primary goals of one query; all must be met within the problem's tolerance."""

    poses: tuple[PoseGoal, ...] = ()
    positions: tuple[PositionGoal, ...] = ()
    orientations: tuple[OrientationGoal, ...] = ()
    directions: tuple[DirectionGoal, ...] = ()

    def position_targets(self) -> list[tuple[str, Vector]]:
        """Every (link, world position) the goals ask for, poses included."""
        return [(g.link, g.position) for g in self.poses] + [
            (g.link, g.position) for g in self.positions
        ]

    def rotation_targets(self) -> list[tuple[str, Matrix]]:
        """Every (link, world rotation) the goals ask for, poses included."""
        return [(g.link, g.rotation) for g in self.poses] + [
            (g.link, g.rotation) for g in self.orientations
        ]

    def to_json(self) -> dict[str, Any]:
        """Plain lists, for the peers' worker processes (rotations row-major)."""
        return {
            "pose": [
                {"link": g.link, "position": g.position.tolist(), "rotation": _flat(g.rotation)}
                for g in self.poses
            ],
            "position": [{"link": g.link, "position": g.position.tolist()} for g in self.positions],
            "orientation": [
                {"link": g.link, "rotation": _flat(g.rotation)} for g in self.orientations
            ],
            "direction": [
                {
                    "link": g.link,
                    "axis": g.axis.tolist(),
                    "direction": g.direction.tolist(),
                    "max_angle": g.max_angle,
                }
                for g in self.directions
            ],
        }


def _flat(rotation: Matrix) -> list[float]:
    return [float(x) for x in rotation.reshape(-1)]


@dataclass(frozen=True)
class Sample:
    """One query: goals, the seed (None: the previous answer, when tracking) and the truth."""

    goals: Goals
    seed: Vector | None
    truth: Vector | None = None
    """The configuration whose FK gave the goals, where there is one."""


@dataclass(frozen=True)
class Problem:
    """A benchmark problem: what may move, the budget, the tolerance, and its samples."""

    name: str
    movable: tuple[str, ...]
    """Joints that may move; the others keep their values in ``fixed``."""
    fixed: Vector
    """Every joint's value where it may not move (and the start of a tracking path) [rad]."""
    budget_s: float
    samples: tuple[Sample, ...]
    tracking: bool = False
    """True: samples are steps of a path, each seeded with the answer to the previous one."""
    tolerance_m: float = TOLERANCE_M
    tolerance_rad: float = TOLERANCE_RAD
    movable_mask: npt.NDArray[np.bool_] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        mask = np.array([name in self.movable for name in ALL_JOINTS], dtype=bool)
        object.__setattr__(self, "movable_mask", mask)

    def start(self) -> Vector:
        """The seed of a tracking path's first step (``fixed``, i.e. ``HOME_POSE``)."""
        return self.fixed.copy()

    def seed_of(self, sample: Sample, previous: Vector) -> Vector:
        """The seed of ``sample``: its own, or ``previous`` when tracking."""
        seed = sample.seed if sample.seed is not None else previous
        return np.where(self.movable_mask, seed, self.fixed)


@dataclass(frozen=True)
class Check:
    """The verdict on one answer, from mtrc's own FK."""

    ok: bool
    position_error: float
    """Largest distance of a goal frame from its target [m]."""
    orientation_error: float
    """Largest rotation angle of a goal frame from its target [rad]."""
    within_limits: bool
    fixed_kept: bool


def rotation_angle(a: Matrix, b: Matrix) -> float:
    """The angle of the rotation taking ``a`` to ``b`` [rad], accurate near zero."""
    d = a.T @ b
    sin_part = np.linalg.norm([d[2, 1] - d[1, 2], d[0, 2] - d[2, 0], d[1, 0] - d[0, 1]]) / 2.0
    cos_part = (np.trace(d) - 1.0) / 2.0
    return float(math.atan2(float(sin_part), float(cos_part)))


def cone_error(goal: DirectionGoal, rotation: Matrix) -> float:
    """How far the frame's axis lies outside the goal's cone [rad] (0 inside)."""
    v = rotation @ goal.axis
    cosine = float(np.clip(v @ goal.direction, -1.0, 1.0))
    sine = float(np.linalg.norm(np.cross(v, goal.direction)))
    return max(0.0, math.atan2(sine, cosine) - goal.max_angle)


def check(model: RobotModel, problem: Problem, goals: Goals, q: Vector) -> Check:
    """Whether ``q`` meets every goal within the problem's tolerance and stays within limits.

    The answer is evaluated as returned (the J1/J2 coupling is not imposed on it); joints that
    may not move must keep their fixed values.
    """
    q = np.asarray(q, dtype=float)
    if q.shape != (len(ALL_JOINTS),) or not np.all(np.isfinite(q)):
        return Check(False, math.inf, math.inf, False, False)
    position_error = 0.0
    orientation_error = 0.0
    poses: dict[str, tuple[Vector, Matrix]] = {}

    def pose(link: str) -> tuple[Vector, Matrix]:
        if link not in poses:
            p, R = model.frame_pose(q, link)
            poses[link] = (np.asarray(p, dtype=float), np.asarray(R, dtype=float))
        return poses[link]

    for link, target in goals.position_targets():
        position_error = max(position_error, float(np.linalg.norm(pose(link)[0] - target)))
    for link, rotation in goals.rotation_targets():
        orientation_error = max(orientation_error, rotation_angle(rotation, pose(link)[1]))
    for d in goals.directions:
        orientation_error = max(orientation_error, cone_error(d, pose(d.link)[1]))
    lower = np.asarray(model.lower, dtype=float)
    upper = np.asarray(model.upper, dtype=float)
    within = bool(np.all(q >= lower - LIMIT_SLACK_RAD) and np.all(q <= upper + LIMIT_SLACK_RAD))
    kept = bool(np.all(np.abs(q - problem.fixed)[~problem.movable_mask] <= FIXED_SLACK_RAD))
    ok = (
        position_error <= problem.tolerance_m
        and orientation_error <= problem.tolerance_rad
        and within
        and kept
    )
    return Check(ok, position_error, orientation_error, within, kept)


def _rng(name: str) -> np.random.Generator:
    return np.random.default_rng([BASE_SEED, zlib.crc32(name.encode())])


def _rot_z(angle: float) -> Matrix:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def quaternion_to_matrix(quaternion: Sequence[float] | Vector) -> Matrix:
    """Rotation matrix of a unit quaternion ``[x, y, z, w]`` (normalised here)."""
    x, y, z, w = (float(c) for c in quaternion)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quaternion(rotation: Matrix) -> list[float]:
    """Unit quaternion ``[x, y, z, w]`` of a rotation matrix, with w >= 0."""
    m = np.asarray(rotation, dtype=float)
    trace = float(np.trace(m))
    if trace > 0.0:
        s = math.sqrt(trace + 1.0) * 2.0
        w, x = 0.25 * s, (m[2, 1] - m[1, 2]) / s
        y, z = (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2.0
        w, x = (m[2, 1] - m[1, 2]) / s, 0.25 * s
        y, z = (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2.0
        w, x = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s
        y, z = 0.25 * s, (m[1, 2] + m[2, 1]) / s
    else:
        s = math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2.0
        w, x = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s
        y, z = (m[1, 2] + m[2, 1]) / s, 0.25 * s
    q = [float(x), float(y), float(z), float(w)]
    if q[3] < 0.0:
        q = [-c for c in q]
    return q


def _frame(model: RobotModel, q: Vector, link: str) -> tuple[Vector, Matrix]:
    p, R = model.frame_pose(q, link)
    return np.array(p, dtype=float), np.array(R, dtype=float)


def _home(model: RobotModel) -> Vector:
    from mtrc.kinematics.description import HOME_POSE

    return np.asarray(model.q_from_dict(dict(HOME_POSE)), dtype=float)


def _arm_mask() -> npt.NDArray[np.bool_]:
    return np.array([name in ARM_JOINTS for name in ALL_JOINTS])


def random_seed(
    model: RobotModel, movable: npt.NDArray[np.bool_], fixed: Vector, rng: np.random.Generator
) -> Vector:
    """``fixed`` with the ``movable`` joints uniform within their limits, J1 := J2."""
    lower = np.asarray(model.lower, dtype=float)
    upper = np.asarray(model.upper, dtype=float)
    q = fixed.copy()
    q[movable] = rng.uniform(lower[movable], upper[movable])
    return np.asarray(model.couple_j1(q), dtype=float)


def _arm_problem(
    model: RobotModel,
    name: str,
    n: int,
    truth: Callable[[np.random.Generator], Vector],
    random_seeds: bool,
) -> Problem:
    """Flange poses of ``truth``'s arm configurations, seeded at zero or at random."""
    rng = _rng(name)
    arm = _arm_mask()
    fixed = np.zeros(len(ALL_JOINTS))
    samples = []
    for _ in range(n):
        q = truth(rng)
        p, R = _frame(model, q, FLANGE_LINK)
        goals = Goals(poses=(PoseGoal(FLANGE_LINK, p, R),))
        seed = random_seed(model, arm, fixed, rng) if random_seeds else fixed.copy()
        samples.append(Sample(goals=goals, seed=seed, truth=q))
    return Problem(name, ARM_JOINTS, fixed, ARM_POSE_BUDGET_S, tuple(samples))


def _uniform_arm(model: RobotModel) -> Callable[[np.random.Generator], Vector]:
    arm = _arm_mask()
    lower = np.asarray(model.lower, dtype=float)
    upper = np.asarray(model.upper, dtype=float)

    def draw(rng: np.random.Generator) -> Vector:
        q = np.zeros(len(ALL_JOINTS))
        q[arm] = rng.uniform(lower[arm], upper[arm])
        return q

    return draw


def arm_pose(model: RobotModel, n: int, random_seeds: bool = False) -> Problem:
    """TRAC-IK's protocol on the arm: random arm configurations, flange pose, seed at zero
    (``random_seeds``: the same targets, seeded at random)."""
    name = "arm_pose_random_seed" if random_seeds else "arm_pose"
    problem = _arm_problem(model, "arm_pose", n, _uniform_arm(model), random_seeds)
    return dataclasses.replace(problem, name=name)


def arm_near_limits(model: RobotModel, n: int) -> Problem:
    """Flange poses with every arm joint within 5 % of its span from a limit, random seeds."""
    arm = _arm_mask()
    lower = np.asarray(model.lower, dtype=float)[arm]
    upper = np.asarray(model.upper, dtype=float)[arm]
    band = NEAR_LIMIT_FRACTION * (upper - lower)

    def draw(rng: np.random.Generator) -> Vector:
        inside = rng.uniform(0.0, band)
        q = np.zeros(len(ALL_JOINTS))
        q[arm] = np.where(rng.random(arm.sum()) < 0.5, lower + inside, upper - inside)
        return q

    return _arm_problem(model, "arm_near_limits", n, draw, random_seeds=True)


def arm_singular(model: RobotModel, n: int) -> Problem:
    """Flange poses with the elbow straight (a singular arm), random seeds."""
    uniform = _uniform_arm(model)
    elbow = ALL_JOINTS.index(SINGULAR_JOINT)

    def draw(rng: np.random.Generator) -> Vector:
        q = uniform(rng)
        q[elbow] = 0.0
        return q

    return _arm_problem(model, "arm_singular", n, draw, random_seeds=True)


def reach(
    model: RobotModel, start: Vector, link: str, position: Vector, rotation: Matrix
) -> Vector | None:
    """Arm joints from ``start`` putting ``link`` at the pose, or None (deterministic).

    Damped Gauss-Newton on the arm joints, clipped to the limits, from ``start`` alone (no
    restarts): used to build a palm path along which a continuous joint path exists.
    """
    arm = np.array([name in ARM_JOINTS for name in ALL_JOINTS])
    lower = np.asarray(model.lower, dtype=float)[arm]
    upper = np.asarray(model.upper, dtype=float)[arm]
    q = np.array(start, dtype=float)
    for _ in range(REACH_ITERATIONS):
        p, R = _frame(model, q, link)
        error = np.concatenate([position - p, pin.log3(rotation @ R.T)])
        if np.linalg.norm(error) < REACH_TOLERANCE:
            return q
        jacobian = np.asarray(model.frame_jacobian(q, link), dtype=float)[:, arm]
        gram = jacobian @ jacobian.T + REACH_DAMPING * np.eye(6)
        q[arm] = np.clip(q[arm] + jacobian.T @ np.linalg.solve(gram, error), lower, upper)
    return None


def palm_path(
    model: RobotModel, start: Vector, n: int, rng: np.random.Generator
) -> list[tuple[Vector, float, Vector]]:
    """``n`` palm positions [m], yaws [rad] and arm configurations reaching them.

    A smooth random walk inside the safe box, from the palm's position at ``start``: steps of 2
    mm to 1 cm, the yaw changing by at most 1 degree a step (within +-30 deg). A step is kept
    only if ``reach`` finds it from the previous step's configuration, moving no joint more than
    ``PATH_JOINT_STEP_RAD``; else another step is drawn. So every target is reachable palm down
    (parts of the box are not, at some yaws) along a continuous joint path.
    """
    from mtrc.kinematics.description import PALM_DOWN_QUATERNION

    down = quaternion_to_matrix(PALM_DOWN_QUATERNION)
    lo = np.array([r[0] for r in SEED_SAFE_BOX]) + PATH_MARGIN_M
    hi = np.array([r[1] for r in SEED_SAFE_BOX]) - PATH_MARGIN_M
    q = np.array(start, dtype=float)
    p = np.clip(_frame(model, q, PALM_LINK)[0], lo, hi)
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    yaw = 0.0
    path = []
    for _ in range(n):
        for attempt in range(PATH_TRIES):
            turn = 0.3 if attempt == 0 else 1.0 + attempt / 10.0
            trial = direction + turn * rng.normal(size=3)
            trial /= np.linalg.norm(trial)
            step = rng.uniform(PALM_STEP_MIN_M, PALM_STEP_MAX_M) * trial
            for axis in range(3):  # reflect off the box's walls
                if not lo[axis] <= p[axis] + step[axis] <= hi[axis]:
                    trial[axis], step[axis] = -trial[axis], -step[axis]
            target = np.clip(p + step, lo, hi)
            turned = yaw + rng.uniform(-YAW_STEP_MAX_RAD, YAW_STEP_MAX_RAD)
            turned = float(np.clip(turned, -YAW_MAX_RAD, YAW_MAX_RAD))
            reached = reach(model, q, PALM_LINK, target, _rot_z(turned) @ down)
            if reached is not None and np.max(np.abs(reached - q)) <= PATH_JOINT_STEP_RAD:
                break
        else:
            raise RuntimeError(f"the palm path is stuck at {p} (yaw {yaw} rad)")
        p, yaw, q, direction = target, turned, reached, trial
        path.append((p.copy(), yaw, q.copy()))
    return path


def palm_track(model: RobotModel, n: int) -> Problem:
    """Palm-down tracking of a path through the safe box, arm joints only, warm-started."""
    from mtrc.kinematics.description import PALM_DOWN_QUATERNION

    rng = _rng("palm_track")
    home = _home(model)
    down = quaternion_to_matrix(PALM_DOWN_QUATERNION)
    samples = []
    for p, yaw, q in palm_path(model, home, n, rng):
        goals = Goals(poses=(PoseGoal(PALM_LINK, p, _rot_z(yaw) @ down),))
        samples.append(Sample(goals=goals, seed=None, truth=q))
    return Problem(
        "palm_track",
        ARM_JOINTS,
        home,
        PALM_TRACK_BUDGET_S,
        tuple(samples),
        tracking=True,
    )


def fingertip_configurations(model: RobotModel, n: int, rng: np.random.Generator) -> Vector:
    """``n`` configurations (rows): each joint within 60 % of its half-range of mid-range."""
    lower = np.asarray(model.lower, dtype=float)
    upper = np.asarray(model.upper, dtype=float)
    mid, half = (lower + upper) / 2.0, (upper - lower) / 2.0
    rows = mid + HALF_RANGE_FRACTION * half * rng.uniform(-1.0, 1.0, size=(n, len(ALL_JOINTS)))
    return np.array(
        [np.asarray(model.couple_j1(np.asarray(model.clip(r))), dtype=float) for r in rows]
    )


def fingertips(model: RobotModel, k: int, n: int, cold: bool) -> Problem:
    """The first ``k`` fingertips' positions + palm orientation, all joints, warm or cold seed."""
    base = f"fingertips_{k}"
    rng = _rng(base)  # the same targets for the warm and the cold problem
    truths = fingertip_configurations(model, n, rng)
    noise = rng.uniform(-SEED_NOISE_RAD, SEED_NOISE_RAD, size=truths.shape)
    home = _home(model)
    links = FINGERTIP_LINKS[:k]
    samples = []
    for truth, dq in zip(truths, noise, strict=True):
        tips = tuple(PositionGoal(link, _frame(model, truth, link)[0]) for link in links)
        palm = OrientationGoal(PALM_LINK, _frame(model, truth, PALM_LINK)[1])
        if cold:
            seed = home.copy()
        else:
            seed = np.asarray(model.couple_j1(np.asarray(model.clip(truth + dq))), dtype=float)
        samples.append(Sample(Goals(positions=tips, orientations=(palm,)), seed=seed, truth=truth))
    return Problem(
        base + ("_cold" if cold else ""),
        ALL_JOINTS,
        home,
        FINGERTIPS_BUDGET_S,
        tuple(samples),
    )


def _tilt(axis_angle: float, tilt: float) -> Matrix:
    """The rotation by ``tilt`` [rad] about the horizontal axis at ``axis_angle`` [rad]."""
    axis = np.array([math.cos(axis_angle), math.sin(axis_angle), 0.0])
    return np.asarray(pin.exp3(axis * tilt), dtype=float)


def palm_cone(model: RobotModel, n: int) -> Problem:
    """Palm positions in the safe box with the palm normal in a cone about down, arm only."""
    from mtrc.kinematics.description import PALM_DOWN_QUATERNION, PALM_NORMAL_IN_PALM

    rng = _rng("palm_cone")
    home = _home(model)
    down = quaternion_to_matrix(PALM_DOWN_QUATERNION)
    lo = np.array([r[0] for r in SEED_SAFE_BOX])
    hi = np.array([r[1] for r in SEED_SAFE_BOX])
    normal = np.array(PALM_NORMAL_IN_PALM, dtype=float)
    world_down = np.array([0.0, 0.0, -1.0])
    samples = []
    for _ in range(n):
        for _attempt in range(CONE_TRIES):
            p = rng.uniform(lo, hi)
            yaw = rng.uniform(-math.pi / 2, math.pi / 2)
            tilt = CONE_ANGLE_RAD * math.sqrt(rng.uniform())  # uniform over the cone's disc
            R = _tilt(rng.uniform(-math.pi, math.pi), tilt) @ _rot_z(yaw) @ down
            truth = reach(model, home, PALM_LINK, p, R)
            if truth is not None:
                break
        else:
            raise RuntimeError("palm_cone: no reachable target found")
        cone = DirectionGoal(PALM_LINK, normal, world_down, CONE_ANGLE_RAD)
        goals = Goals(positions=(PositionGoal(PALM_LINK, p),), directions=(cone,))
        samples.append(Sample(goals=goals, seed=home.copy(), truth=truth))
    return Problem("palm_cone", ARM_JOINTS, home, ARM_POSE_BUDGET_S, tuple(samples))


def palm_fingertips(model: RobotModel, k: int, n: int, random_seeds: bool) -> Problem:
    """The palm pose and the first ``k`` fingertips' positions, all joints, home or random
    seeds."""
    rng = _rng(f"palm_fingertips_{k}")  # the same targets for both seeds
    truths = fingertip_configurations(model, n, rng)
    home = _home(model)
    everything = np.ones(len(ALL_JOINTS), dtype=bool)
    samples = []
    for truth in truths:
        tips = tuple(
            PositionGoal(link, _frame(model, truth, link)[0]) for link in FINGERTIP_LINKS[:k]
        )
        p, R = _frame(model, truth, PALM_LINK)
        seed = random_seed(model, everything, home, rng) if random_seeds else home.copy()
        goals = Goals(poses=(PoseGoal(PALM_LINK, p, R),), positions=tips)
        samples.append(Sample(goals, seed=seed, truth=truth))
    name = f"palm_fingertips_{k}_" + ("random" if random_seeds else "home")
    return Problem(name, ALL_JOINTS, home, FINGERTIPS_BUDGET_S, tuple(samples))


def unreachable(model: RobotModel, n: int) -> Problem:
    """Palm positions beyond the arm's reach, arm only, seeded at home."""
    rng = _rng("unreachable")
    home = _home(model)
    shoulder = _frame(model, home, "lwr_arm_2_link")[0]
    samples = []
    for _ in range(n):
        direction = rng.normal(size=3)
        direction[2] = abs(direction[2])  # above the shoulder's horizon, clear of the table
        direction /= np.linalg.norm(direction)
        p = shoulder + rng.uniform(*UNREACHABLE_DISTANCE_M) * direction
        goals = Goals(positions=(PositionGoal(PALM_LINK, p),))
        samples.append(Sample(goals, seed=home.copy()))
    return Problem("unreachable", ARM_JOINTS, home, ARM_POSE_BUDGET_S, tuple(samples))


@dataclass(frozen=True)
class ProblemKind:
    """A problem's name, its default and ``--quick`` sample counts, and its generator."""

    name: str
    full: int
    quick: int
    build: Callable[[RobotModel, int], Problem]


def _fingertips_kind(k: int, cold: bool) -> ProblemKind:
    name = f"fingertips_{k}" + ("_cold" if cold else "")
    return ProblemKind(name, 200, 10, lambda model, n: fingertips(model, k, n, cold))


def _palm_fingertips_kind(k: int, random_seeds: bool) -> ProblemKind:
    name = f"palm_fingertips_{k}_" + ("random" if random_seeds else "home")
    return ProblemKind(name, 1_000, 15, lambda model, n: palm_fingertips(model, k, n, random_seeds))


PROBLEMS: tuple[ProblemKind, ...] = (
    ProblemKind("arm_pose", 500, 40, arm_pose),
    ProblemKind("arm_pose_random_seed", 500, 40, lambda m, n: arm_pose(m, n, True)),
    ProblemKind("arm_near_limits", 500, 40, arm_near_limits),
    ProblemKind("arm_singular", 500, 40, arm_singular),
    ProblemKind("palm_track", 500, 100, palm_track),
    ProblemKind("palm_cone", 300, 30, palm_cone),
    *(_fingertips_kind(k, cold) for k in FINGERTIP_COUNTS for cold in (False, True)),
    *(_palm_fingertips_kind(k, r) for k in PALM_FINGERTIP_COUNTS for r in (False, True)),
    ProblemKind("unreachable", 200, 10, unreachable),
)
"""Every problem, in the order the benchmark runs them."""
