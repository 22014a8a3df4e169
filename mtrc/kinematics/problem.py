"""An IK request compiled against the robot model: variables, goals, evaluations, budget.

The solver's variable vector ``x`` [rad] holds the joints that may move (``Variables``): the
request's ``joints`` minus ``fixed_joints``, with each finger's J1 folded into its J2 (J1 := J2,
clipped into J1's limits) when that J2 moves. All other joints stay at the start state.

``Problem.evaluate(x)`` is one *evaluation*: the forward kinematics and Jacobians of the goal
frames (pinocchio ``computeFrameJacobian`` per frame, or one ``computeJointJacobians`` pass
when there are ``JOINT_PASS_FRAMES`` frames or more) and the goals' residuals. Every phase of the
solver pays for its work in evaluations and stops when the budget is spent: that, not the wall
clock, bounds the work, so the same request gives the same answer in any process. The budget
itself comes from the request's timeout and structure (``cost``); ``frame_joints`` says how many
joints one evaluation's kinematics pass walks.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Final

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mtrc.kinematics.goals import Array, FrameGoal, JointGoal, MinimalDisplacementGoal
from mtrc.kinematics.model import RobotModel

JOINT_PASS_FRAMES: Final = 3
"""From this many goal frames on, one all-joint Jacobian pass beats one pass per frame."""

IndexArray = NDArray[np.intp]
"""Integer indices into a vector."""

_LWA = pin.LOCAL_WORLD_ALIGNED
_NO_R = np.eye(3)
"""Stands in for a rotation that no goal on the frame reads."""


@dataclass(frozen=True)
class Variables:
    """Which joints the solver moves, and how ``x`` (n,) maps onto the model's ``q`` (nq,).

    Attributes:
        index: model indices of the variables (n,), in ``ALL_JOINTS`` order.
        coupled_j1: model indices of J1 joints that follow a variable J2 (k,).
        coupled_j2: positions in ``x`` of those J2 variables (k,).
        j1_lower, j1_upper: the J1 joints' limits (k,) [rad].
        lower, upper: the variables' limits (n,) [rad].
        selection: (nq, n) 0/1 matrix mapping joint columns of a Jacobian to variables.
        linear: each coupled J1's limits contain its J2's, so J1 := J2 never needs clipping
            and ``q = base + selection @ x`` exactly (``base``: q with the moved joints at 0).
        still: (nq,) 1.0 for joints that ``x`` does not set, else 0.0.
    """

    index: IndexArray
    coupled_j1: IndexArray
    coupled_j2: IndexArray
    j1_lower: Array
    j1_upper: Array
    lower: Array
    upper: Array
    selection: Array
    linear: bool
    still: Array

    @property
    def n(self) -> int:
        """The number of variables."""
        return int(self.index.size)

    @property
    def span(self) -> Array:
        """``upper - lower`` (n,) [rad]."""
        span: Array = self.upper - self.lower
        return span

    def to_q(self, x: Array, q_base: Array) -> Array:
        """The full configuration (nq,): ``q_base`` with the variables and coupled J1 set."""
        q = q_base.copy()
        q[self.index] = x
        if self.coupled_j1.size:
            q[self.coupled_j1] = np.minimum(
                np.maximum(x[self.coupled_j2], self.j1_lower), self.j1_upper
            )
        return q

    def reduce(self, J: Array) -> Array:
        """A (rows, nq) Jacobian's columns for ``x``: a coupled J1's column adds to its J2's."""
        columns = self._columns
        if columns is not None:
            return J[:, columns]
        out: Array = J @ self.selection
        return out

    @cached_property
    def _columns(self) -> slice | None:
        """The variables' Jacobian columns as one slice where they are contiguous and no J1
        is coupled (``reduce`` then needs no product), else None."""
        i = self.index
        if self.coupled_j1.size or not i.size or int(i[-1]) - int(i[0]) + 1 != i.size:
            return None
        return slice(int(i[0]), int(i[0]) + int(i.size))


@dataclass(slots=True)
class Point:
    """One evaluated variable vector.

    Attributes:
        x: the variables (n,) [rad].
        r: the primary residual (m,), unweighted (position rows [m], rotation rows [rad]).
        cost: the primary cost ``1/2 |W r|^2`` (``W``: the row weights); ``inf`` once vetoed.
        within: every primary goal is within its tolerance.
        squares: the squared error of each 3-row residual block ([m^2] or [rad^2]).
        stamp: the evaluation number, to tell whether the pinocchio data still holds it.
        frames: per goal frame, (rotation (3, 3), Jacobian (6, nq)) if kept at evaluation.
    """

    x: Array
    r: Array
    cost: float
    within: bool
    squares: list[float]
    stamp: int
    frames: list[tuple[Array, Array]] | None = None


class BudgetSpentError(Exception):
    """Raised by ``Problem.evaluate`` when no evaluation is left (or the guard fired)."""


class Problem:
    """A compiled request: evaluate variables, give Jacobians, count the work.

    Not thread-safe: it uses the pinocchio ``data`` it is given as scratch space.
    """

    def __init__(
        self,
        model: RobotModel,
        data: pin.Data,
        variables: Variables,
        q_base: Array,
        goals: Sequence[FrameGoal],
        frame_ids: Sequence[int],
        secondary: Sequence[JointGoal],
        budget: int,
        guard_s: float | None,
        collision_evaluations: int = 1,
        closed_form_evaluations: int = 1,
        evaluation_us: float = 0.0,
    ) -> None:
        """Args:
        model, data: the robot and a pinocchio data of it for this problem's use.
        variables: the moving joints.
        q_base: the start state (nq,) [rad]; joints that do not move keep these values.
        goals: the primary goals; ``frame_ids[i]`` is the model frame of ``goals[i].link``.
        secondary: the secondary goals, on ``x``.
        budget: the number of evaluations allowed.
        collision_evaluations: what a collision check costs, in evaluations.
        closed_form_evaluations: what the arm's closed form costs, in evaluations
            (``arm_start``).
        evaluation_us: what one evaluation costs [us] (``cost.evaluation_us``).
        guard_s: the wall-clock guard [s]: past it, evaluations stop and ``guard_fired`` is set;
            None: no guard, the budget alone ends the search (offline callers: the answer then
            never depends on how busy the machine is).
        """
        self.model = model
        self._pm = model.pin_model
        self._pd = data
        self._oMf = data.oMf
        self.variables = variables
        self.q_base = q_base
        self.secondary = list(secondary)
        self.budget = int(budget)
        self.collision_evaluations = int(collision_evaluations)
        self.closed_form_evaluations = int(closed_form_evaluations)
        self.evaluation_us = float(evaluation_us)
        self.retry = 0
        """The request's retry number (``IKSolver.solve``)."""
        self.evaluations = 0
        self.guard_fired = False
        self.collided = False
        """An answer within tolerance was found and vetoed because it collides."""
        self.best: Point | None = None
        """The lowest-cost evaluated point that misses some goal (the approximate answer)."""
        self._deadline = math.inf if guard_s is None else time.perf_counter() + guard_s
        self._lower = variables.lower
        self._upper = variables.upper
        self._selection = variables.selection
        self._base0: Array | None = None
        if variables.linear:
            self._base0 = q_base * variables.still
        self.goal_frames = list(zip(goals, frame_ids, strict=True))
        """Each primary goal with the model frame it acts on, in the request's order."""
        groups: dict[int, list[FrameGoal]] = {}
        for goal, f in zip(goals, frame_ids, strict=True):
            groups.setdefault(f, []).append(goal)
        self.goals = [g for members in groups.values() for g in members]
        """The primary goals, grouped by frame: the order of the residual's rows."""
        self._by_frame = [
            (f, any("orientation" in g.blocks for g in members), members)
            for f, members in groups.items()
        ]
        self._joint_pass = len(groups) >= JOINT_PASS_FRAMES
        weights: list[float] = []
        tolerances: list[float] = []
        position: list[bool] = []
        for g in self.goals:
            for block, w in zip(g.blocks, g.block_weights, strict=True):
                is_position = block == "position"
                t = g.position_tolerance if is_position else g.orientation_tolerance
                position.append(is_position)
                tolerances.append(t * t)
                weights += (w, w, w)
        self._row_weights = np.array(weights)
        self._weighted = any(w != 1.0 for w in weights)
        self._block_tolerance2 = tolerances
        self._block_w2 = [w * w for w in weights[::3]]
        self._blocks = range(0, len(weights), 3)
        self._position_blocks = position
        self._secondary_w2 = [g.weight * g.weight for g in self.secondary]
        self._pulls = any(not isinstance(g, MinimalDisplacementGoal) for g in self.secondary)

    @property
    def n(self) -> int:
        """The number of variables."""
        return self.variables.n

    def charge_collision_check(self) -> None:
        """Spend a collision check's cost on the budget."""
        self.charge(self.collision_evaluations)

    def clip(self, x: Array) -> Array:
        """``x`` clipped into the variables' limits."""
        out: Array = np.minimum(np.maximum(x, self._lower), self._upper)
        return out

    def to_q(self, x: Array) -> Array:
        """The full configuration (nq,) [rad] for the variables ``x``."""
        if self._base0 is not None:
            q: Array = self._base0 + self._selection @ x
            return q
        return self.variables.to_q(x, self.q_base)

    def charge(self, evaluations: int) -> None:
        """Spend ``evaluations`` of the budget on other work (a collision check).

        The count never passes the budget: work begun with budget left is finished.
        """
        self.evaluations = min(self.budget, self.evaluations + evaluations)

    def evaluate(self, x: Array) -> Point:
        """Evaluate ``x`` (n,) [rad], which must lie within the limits: one evaluation.

        Raises:
            BudgetSpentError: the budget is spent or the wall-clock guard fired.
        """
        if self.evaluations >= self.budget or self.guard_fired:
            raise BudgetSpentError
        if time.perf_counter() > self._deadline:
            self.guard_fired = True
            raise BudgetSpentError
        self.evaluations += 1
        pm, pd, oMf = self._pm, self._pd, self._oMf
        q = self.to_q(x)
        parts: list[Array] = []
        kept: list[tuple[Array, Array]] | None = None
        if self._joint_pass:
            pin.computeJointJacobians(pm, pd, q)
            for f, rotated, members in self._by_frame:
                placement = pin.updateFramePlacement(pm, pd, f)
                p = placement.translation
                R = placement.rotation if rotated else _NO_R
                for goal in members:
                    parts.append(goal.residual(p, R))
        else:
            kept = []
            for f, rotated, members in self._by_frame:
                J6 = pin.computeFrameJacobian(pm, pd, q, f, _LWA)
                H = oMf[f].homogeneous  # a copy: stays valid after later evaluations
                p = H[:3, 3]
                R = H[:3, :3] if rotated else _NO_R
                kept.append((R, J6))
                for goal in members:
                    parts.append(goal.residual(p, R))
        if not parts:
            return Point(x, self._row_weights, 0.0, True, [], self.evaluations)
        r = np.concatenate(parts) if len(parts) > 1 else parts[0]
        # Per-block sums in plain floats: cheaper than numpy calls on a few short vectors.
        v = r.tolist()
        squares = [v[i] * v[i] + v[i + 1] * v[i + 1] + v[i + 2] * v[i + 2] for i in self._blocks]
        within = True
        cost = 0.0
        for sq, tol2, w2 in zip(squares, self._block_tolerance2, self._block_w2, strict=True):
            cost += w2 * sq
            if sq > tol2:
                within = False
        point = Point(x, r, 0.5 * cost, within, squares, self.evaluations, kept)
        best = self.best
        if not within and (best is None or point.cost < best.cost):
            self.best = point
        return point

    def errors(self, point: Point) -> tuple[float, float]:
        """(largest position error [m], largest orientation error [rad]) of ``point``."""
        pe = oe = 0.0
        for sq, is_position in zip(point.squares, self._position_blocks, strict=True):
            if is_position:
                pe = max(pe, sq)
            else:
                oe = max(oe, sq)
        return math.sqrt(pe), math.sqrt(oe)

    def jacobian(self, point: Point) -> tuple[Array, Array]:
        """The weighted primary Jacobian (m, n) at ``point`` and the weighted residual (m,).

        ``J = W d r / d x`` and ``W r`` (``W``: the row weights), the least-squares system of
        the primary cost ``1/2 |W r|^2``.

        If ``point`` kept no frame data and the pinocchio data no longer holds it, it is
        evaluated again (one more evaluation).
        """
        if point.frames is None and point.stamp != self.evaluations:
            point = self.evaluate(point.x)
        rows: list[Array] = []
        kept = point.frames
        if kept is None:
            pm, pd, oMf = self._pm, self._pd, self._oMf
            for f, rotated, members in self._by_frame:
                J6 = pin.getFrameJacobian(pm, pd, f, _LWA)
                R = oMf[f].rotation if rotated else _NO_R
                for goal in members:
                    rows.append(goal.jacobian(R, J6))
        else:
            for (R, J6), (_, _, members) in zip(kept, self._by_frame, strict=True):
                for goal in members:
                    rows.append(goal.jacobian(R, J6))
        J = np.concatenate(rows) if len(rows) > 1 else rows[0]
        if self._weighted:
            w = self._row_weights
            return self.variables.reduce(J * w[:, None]), point.r * w
        return self.variables.reduce(J), point.r

    def guard_left(self) -> float | None:
        """The wall time left before the guard fires [s] (None: no guard)."""
        if math.isinf(self._deadline):
            return None
        return max(0.0, self._deadline - time.perf_counter())

    @property
    def pulls(self) -> bool:
        """Whether a secondary goal other than minimal displacement shapes the answer."""
        return self._pulls

    def secondary_costs(self, xs: Array) -> Array:
        """The weighted secondary cost ``1/2 sum_s w_s^2 |r_s|^2`` of each row of ``xs``
        (k, n) [rad] (0 without secondary goals)."""
        total = np.zeros(xs.shape[0])
        for w2, goal in zip(self._secondary_w2, self.secondary, strict=True):
            r = goal.residual(xs)
            total += 0.5 * w2 * (r * r).sum(axis=1)
        return total

    def secondary_step(self, x: Array) -> Array | None:
        """The Newton step (n,) [rad] of the weighted secondary cost at ``x``, or None.

        The secondary goals are diagonal, so the step is ``-sum_s w_s^2 d_s r_s / sum_s w_s^2
        d_s^2`` per variable (0 where no secondary goal acts). None when minimal displacement
        is the only secondary goal: the damped least-squares steps from the seed already are
        minimal-norm steps, and pulling towards the seed as well only slows convergence.
        """
        if not self._pulls:
            return None
        num = np.zeros(x.size)
        den = np.zeros(x.size)
        for w2, goal in zip(self._secondary_w2, self.secondary, strict=True):
            d = goal.jacobian_diagonal(x)
            num += w2 * d * goal.residual(x)
            den += w2 * d * d
        step: Array = -num / np.maximum(den, 1e-300)
        return step
