"""Where a compiled request can use the arm's closed form: its exact answers or start points.

A request qualifies when all seven arm joints are variables and one of its goals is a pose
goal on the flange or on a frame rigidly carried by it (the palm, a fingertip): given the other
joints' values at the start point (the wrist's WRJ2/WRJ1, the fingers), the frame sits at a
fixed placement in the flange frame, so the goal fixes the flange pose, and
``ArmClosedForm`` gives every arm configuration reaching it within the variables' limits (the
request's narrowed ones too), nearest the start first.

A request whose goals are all on one carried frame, one position goal and exact direction
goals (``max_angle`` 0; the Cartesian arm's level palm: position, palm normal down, fingers
along the yaw), qualifies too, with a pose made of it (``_aligned``): the goal's position and
the start's rotation of that frame turned, goal by goal, by the least rotation that points each
goal's axis along its direction. Where the directions fix the rotation (two axes), the answer is
exact; where not (one axis), the free turn is the start's, so the exact answers are those
nearest it. Cones (``max_angle`` > 0) are left to the local search: trying the cone's centre
first cost ``palm_cone`` about 0.5 ms of CPU at the median and won one target in 300.

- If that pose goal is the only goal and the arm joints the only variables, each candidate is
  an exact answer: ``ArmStarts.candidates`` gives them (at most ``TRIES`` distinct ones, so
  that a colliding one can be passed over; retry ``r`` of a request skips the first ``r``,
  so that it gets another answer).
- Otherwise (mixed goals: palm pose + fingertips; or more variables), the nearest candidate
  replaces the start's arm joints: the palm is then already in place and the local search
  has only the rest to do (the fingers are short chains of their own once the palm is fixed).

The closed form costs ``cost.CLOSED_FORM_US`` of the request's budget; it is skipped when less
is left. It is pure numpy without random numbers, so answers stay the same bit for bit.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
import pinocchio as pin

from mtrc.kinematics.arm_closed_form import ArmClosedForm
from mtrc.kinematics.goals import Array, DirectionGoal, PoseGoal, PositionGoal
from mtrc.kinematics.model import RobotModel
from mtrc.kinematics.problem import IndexArray, Problem
from mtrc.names import ARM_JOINTS, FLANGE_LINK

WRIST_JOINTS: Final = ("WRJ2", "WRJ1")
"""The hand's wrist, between the flange and the palm."""

TRIES: Final = 3
"""Distinct exact candidates offered at most (each costs a collision check where asked)."""
DISTINCT_RAD: Final = 0.05
"""Candidates closer than this on every joint [rad] count as one."""
WRIST_FRACTIONS: Final = ((0.5, 0.5), (0.25, 0.25), (0.75, 0.75), (0.25, 0.75), (0.75, 0.25))
"""Where in their ranges the wrist joints (WRJ2, WRJ1) are tried when the start's wrist puts
the flange out of reach or beyond the limits."""
MORE_WRISTS: Final = 4
"""Wrist values tried after the start's, at most."""
SCAN: Final = 64
"""Candidates looked at for distinct ones at most (nearest first)."""


class ArmStarts:
    """The closed form of the arm, applied to compiled problems of one robot model."""

    def __init__(self, model: RobotModel) -> None:
        self.closed_form = ArmClosedForm.from_model(model)
        pm = model.pin_model
        self._pm = pm
        self._data = pm.createData()
        self._arm = np.array([model.index(name) for name in ARM_JOINTS], dtype=np.intp)
        self._flange = model.frame_id(FLANGE_LINK)
        self._wrist = {model.index(name) for name in WRIST_JOINTS}
        last = pm.getJointId(ARM_JOINTS[-1])
        self._carried = {
            f for f in range(len(pm.frames)) if last in list(pm.supports[pm.frames[f].parentJoint])
        }

    def candidates(self, problem: Problem, x: Array) -> tuple[list[Array], int | None] | None:
        """Variable vectors from the closed form for ``problem`` at the start ``x``, and the
        frame it placed where the vector is a start for the remaining goals (None: each vector
        is an exact answer); None if the problem does not qualify, the pose is out of reach or
        the budget cannot pay for it. Charges the closed form to the budget."""
        where = self._arm_positions(problem)
        goal = self._pose_goal(problem, x) if where is not None else None
        if where is None or goal is None:
            return None
        (goal_position, goal_rotation), frame, whole = goal
        lower, upper = problem.variables.lower, problem.variables.upper
        found, exact, start = np.zeros((0, 7)), False, x
        for carriage in self._carriages(problem, x):
            if problem.budget - problem.evaluations < problem.closed_form_evaluations:
                break
            problem.charge(problem.closed_form_evaluations)
            target = pin.SE3(goal_rotation, goal_position)
            if frame != self._flange:
                pm, pd = self._pm, self._data
                pin.framesForwardKinematics(pm, pd, problem.to_q(carriage))
                target = target * pd.oMf[frame].actInv(pd.oMf[self._flange])
            rows, exact = self.closed_form.solve(
                target.translation, target.rotation, x[where], lower[where], upper[where]
            )
            if rows.shape[0] and (exact or not found.shape[0]):
                found, start = rows, carriage
            if exact:
                break
        if not found.shape[0]:
            return None
        xs = np.repeat(start[None, :], found.shape[0], axis=0)
        xs[:, where] = found
        if exact and problem.pulls:  # the secondary goals choose the arm angle
            xs = xs[np.argsort(problem.secondary_costs(xs), kind="stable")]
        only = exact and problem.n == len(ARM_JOINTS) and whole
        skip = problem.retry if exact else 0  # a retry asks for another answer: a later one
        distinct = _distinct(xs, (TRIES if only else 1) + skip)
        chosen = distinct[min(skip, len(distinct) - 1) :]
        if only:
            return chosen, None
        return chosen[:1], (frame if exact else None)

    def _carriages(self, problem: Problem, x: Array) -> list[Array]:
        """Start vectors whose wrist (the joints between the flange and the goal's frame,
        where they move) is tried in turn: ``x`` itself, then the wrist at each of
        ``WRIST_FRACTIONS`` of its ranges."""
        index = problem.variables.index
        wrist = [k for k, i in enumerate(index) if int(i) in self._wrist]
        out = [x]
        for fractions in WRIST_FRACTIONS[:MORE_WRISTS] if wrist else ():
            y = x.copy()
            for k, f in zip(wrist, fractions, strict=False):
                y[k] = problem.variables.lower[k] + f * problem.variables.span[k]
            out.append(y)
        return out

    def _arm_positions(self, problem: Problem) -> IndexArray | None:
        """Positions of the seven arm joints in ``x``, or None if one does not move."""
        index = problem.variables.index
        where = np.searchsorted(index, self._arm)
        if (where >= index.size).any():
            return None
        if (index[where] != self._arm).any():
            return None
        out: IndexArray = where
        return out

    def _pose_goal(
        self, problem: Problem, x: Array
    ) -> tuple[tuple[Array, Array], int, bool] | None:
        """The target pose (position [m], rotation, world) of the first pose goal on a frame
        the flange carries, else of a position goal with direction goals on one such frame
        (``_aligned`` at the start ``x``); its frame id; and whether it is every goal."""
        for goal, frame in problem.goal_frames:
            if isinstance(goal, PoseGoal) and frame in self._carried:
                return (goal.position, goal.rotation), frame, len(problem.goals) == 1
        frames = {frame for _, frame in problem.goal_frames}
        positions = [g for g in problem.goals if isinstance(g, PositionGoal)]
        directions = [g for g in problem.goals if isinstance(g, DirectionGoal)]
        if len(frames) != 1 or len(positions) != 1 or not directions:
            return None
        if any(d.max_angle > 0.0 for d in directions):
            return None  # a cone: the local search meets it sooner than a pose at its centre
        frame = next(iter(frames))
        if frame not in self._carried or len(positions) + len(directions) != len(problem.goals):
            return None
        pin.framesForwardKinematics(self._pm, self._data, problem.to_q(x))
        rotation = _aligned(np.array(self._data.oMf[frame].rotation), directions)
        return (positions[0].target, rotation), frame, True


def _aligned(rotation: Array, goals: list[DirectionGoal]) -> Array:
    """``rotation`` (frame to world) turned, for each goal in order, by the least rotation
    that points the goal's axis exactly along its direction (the centre of its cone)."""
    out = rotation
    for goal in goals:
        v = out @ goal.axis
        cross = _cross(v, goal.direction)
        sine, cosine = float(np.linalg.norm(cross)), float(v @ goal.direction)
        if sine < 1e-12:
            if cosine > 0.0:
                continue
            cross, sine = _perpendicular(v), 1.0  # opposite: a half turn about any normal
        out = pin.exp3(cross / sine * math.atan2(sine, cosine)) @ out
    return out


def _cross(a: Array, b: Array) -> Array:
    """``a x b`` of two 3-vectors (``np.cross`` costs about 0.1 ms of Python)."""
    ax, ay, az = a.tolist()
    bx, by, bz = b.tolist()
    return np.array((ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx))


def _perpendicular(v: Array) -> Array:
    """A unit vector perpendicular to the unit vector ``v``."""
    other = np.array([1.0, 0.0, 0.0]) if abs(float(v[0])) < 0.9 else np.array([0.0, 1.0, 0.0])
    w = _cross(v, other)
    out: Array = w / np.linalg.norm(w)
    return out


def _distinct(found: Array, limit: int) -> list[Array]:
    """Up to ``limit`` rows of ``found`` (in order), skipping rows near an earlier one."""
    kept: list[Array] = []
    for row in found[:SCAN]:
        if all(float(np.abs(row - k).max()) >= DISTINCT_RAD for k in kept):
            kept.append(row)
            if len(kept) == limit:
                break
    return kept
