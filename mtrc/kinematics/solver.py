"""The memetic evolutionary multi-goal IK solver: ``IKRequest`` -> ``IKResponse``.

``IKSolver(RobotModel.build()).solve(request, retry=0)`` answers one request (docs/protocol.md):

1. **Compile** the request (``problem.Problem``): the variables are ``joints`` (all if null)
   minus ``fixed_joints``, each finger's J1 folded into its moving J2 (a J1 is never a
   variable of its own; listed without its J2 it keeps its seed value). Every other joint
   keeps its seed value; missing seed joints are 0 and the seed is clipped into the limits.
   Goals get their frames and tolerances (a goal's own, else the request's).
2. **Start** at the seed (for ``retry > 0``: the seed plus Gaussian noise of ``RETRY_SPREAD x
   retry`` of each joint's span, so a retry can find another answer). If the start already
   meets every goal it is the answer, unchanged: re-solving from an answer is a no-op.
3. **Gradient phase** (``dls.py``): bounded damped least squares from the start until it
   converges or gets stuck. Warm-started requests (tracking) end here, paying nothing for the
   global search; each step is a minimum-norm correction, so the answer stays near the seed.
4. **Global phase** (``memetic.py``), only when the gradient phase is stuck: a small
   population with elitism (the gradient phase's answer is the first elite), half-turn and
   span-scaled log-uniform Gaussian mutations, recombination, wipeouts, every child polished
   by the same damped least squares.

Primary goals (position, orientation, pose, direction) decide success: each within its tolerance.
Secondary goals never block it: minimal displacement is what the local-first search from the
seed does anyway; centering and limit avoidance pull in the primary goals' null space.

**Budget.** ``timeout`` x ``attempts`` of CPU time buys ``evaluation_budget`` evaluations, at
the cost one evaluation of this request's structure has on the robot (``cost``: a committed
calibration per goal kind, moving joint and kinematic chain length; an attempt adds a
timeout's worth of search, as in BioIK and MoveIt; the search simply goes on, since a restart
from the seed would repeat itself). The budget is counted in evaluations, never read from a
clock. The search stops at the first answer within tolerance (with ``avoid_collisions``, also
free of collisions: a colliding answer is set aside, a collision check costs
``cost.COLLISION_CHECK_US`` of the budget, and the search goes on) or when the budget is
spent. In the live server's worker a wall-clock guard of
``GUARD_FACTOR`` x that time + ``GUARD_OFFSET_S`` protects against a stalled machine; offline
solvers (``IKSolver(model, wall_clock_guard=False)``: replay, the synergy build, ``mtrc ik``)
have none, so their answers never depend on the machine's load. There are no threads;
random numbers come from a PCG64 generator seeded with the request's canonical hash and the
retry number (``IKRequest.digest``), created only if the global phase runs. So one request
gives the same answer, bit for bit, in any process, unless the guard fired.

**Answer.** ``ok`` with ``error_code`` 0 when every primary goal is met. Otherwise
(``request.IKErrorCode``) 1 (budget spent), 2 (only colliding answers found) or 3 (guard
fired), and the solution is the lowest-cost point found if ``approximate`` (not colliding,
with ``avoid_collisions``), else the clipped seed: nothing moves. Every answer keeps every
joint within its limits and J1 = J2 (clipped into J1's limits) on every finger whose J2 was
solved.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Final, TypeAlias

import numpy as np
import pinocchio as pin

from mtrc.errors import UnknownJointError
from mtrc.kinematics import cost, dls, separate
from mtrc.kinematics.arm_start import WRIST_JOINTS, ArmStarts
from mtrc.kinematics.goals import (
    Array,
    AvoidJointLimitsGoal,
    CenterJointsGoal,
    DirectionGoal,
    FrameGoal,
    JointGoal,
    MinimalDisplacementGoal,
    OrientationGoal,
    PoseGoal,
    PositionGoal,
)
from mtrc.kinematics.memetic import Population
from mtrc.kinematics.model import RobotModel
from mtrc.kinematics.problem import (
    JOINT_PASS_FRAMES,
    BudgetSpentError,
    Point,
    Problem,
    Variables,
)
from mtrc.kinematics.request import IKErrorCode, IKRequest, IKResponse
from mtrc.names import ALL_JOINTS, ARM_JOINTS, COUPLED_J1

JointLimits: TypeAlias = Mapping[str, tuple[float, float]]
"""Narrower limits for some joints, for one answer: {name: (lower, upper)} [rad]."""

GUARD_FACTOR: Final = 20.0
GUARD_OFFSET_S: Final = 0.05
VARIABLE_CACHE: Final = 64
"""Variable layouts (sets of moving joints) kept between requests."""
RETRY_SPREAD: Final = 0.02
"""Start-point noise per retry, as a fraction of each joint's span."""


def evaluation_budget(
    model: RobotModel,
    timeout: float,
    attempts: int,
    n_variables: int,
    goals: Sequence[FrameGoal],
    frame_ids: Sequence[int],
) -> tuple[int, float]:
    """(evaluations a request may spend, the cost of one [us]): ``timeout`` [s] x ``attempts``
    of CPU time at the calibrated cost of one evaluation of this structure (``cost``)."""
    walked = walked_joints(model, frame_ids)
    each = cost.evaluation_us(n_variables, walked, [g.kind for g in goals])
    return cost.evaluation_budget(timeout, attempts, each), each


def walked_joints(model: RobotModel, frame_ids: Sequence[int]) -> int:
    """The joints one evaluation's kinematics pass walks: every joint of the model when one
    all-joint pass serves ``JOINT_PASS_FRAMES`` frames or more, else each frame's chain."""
    frames = frozenset(frame_ids)
    if len(frames) >= JOINT_PASS_FRAMES:
        return model.nq
    return _chain_joints(model, frames)


@functools.lru_cache(maxsize=256)
def _chain_joints(model: RobotModel, frames: frozenset[int]) -> int:
    pm = model.pin_model
    return sum(len(pm.supports[pm.frames[f].parentJoint]) - 1 for f in frames)


class IKSolver:
    """Solves ``IKRequest``s on one robot model. Not thread-safe (one pinocchio data).

    Args:
        model: the robot.
        wall_clock_guard: stop a search that runs ``GUARD_FACTOR`` x its timeout (plus
            ``GUARD_OFFSET_S``) of wall time, answering ``STALLED`` (the live server's worker,
            where a stalled machine must not hold the arm). False for offline callers (replay,
            the synergy build, ``mtrc ik``): the budget of work alone ends a search, so the
            answer depends on the request alone, however busy the machine is.
    """

    def __init__(self, model: RobotModel, wall_clock_guard: bool = True) -> None:
        self.model = model
        self.wall_clock_guard = wall_clock_guard
        self._data = model.pin_model.createData()
        self._index = {name: model.index(name) for name in ALL_JOINTS}
        self._frames: dict[str, int] = {}
        self._variables: dict[tuple[tuple[str, ...] | None, tuple[str, ...]], Variables] = {}
        self._lower = np.asarray(model.lower, dtype=np.float64)
        self._upper = np.asarray(model.upper, dtype=np.float64)
        self._max_velocity = np.asarray(model.max_velocity, dtype=np.float64)
        self._arm_starts = ArmStarts(model)
        self._arm_and_wrist = {model.index(name) for name in (*ARM_JOINTS, *WRIST_JOINTS)}

    def solve(
        self, request: IKRequest, retry: int = 0, limits: JointLimits | None = None
    ) -> IKResponse:
        """Answer ``request``; ``retry`` > 0 asks for another answer (seeded anew).

        ``limits`` narrows some joints' limits for this answer alone ({name: (lower, upper)}
        [rad], each intersected with the joint's own): a control's bound on how far a joint may
        move from where the robot stands. The whole search stays inside them (its random starts
        and half-turns too), so an answer that the control would reject for moving too far is
        never the one returned. Not part of the ``IKRequest`` (docs/protocol.md's IK format).

        Raises:
            UnknownFrameError: (an ``UnknownJointError``) a goal names a link the model does
                not have.
        """
        t0 = time.perf_counter()
        problem = self._compile(request, limits)
        problem.retry = retry
        generator = _generator(request, retry)
        start = problem.q_base[problem.variables.index]
        if retry > 0 and problem.n:
            noise = generator().standard_normal(problem.n) * problem.variables.span
            start = problem.clip(start + noise * (RETRY_SPREAD * retry))
        accept = _CollisionFilter(self.model, problem) if request.avoid_collisions else _accept_all
        found = _search(problem, start, accept, generator, self._arm_starts, self._group_problem)
        answer = found if found is not None or not request.approximate else problem.best
        if found is None and answer is not None and request.avoid_collisions:
            problem.charge_collision_check()
            if self.model.in_collision(problem.to_q(answer.x)):
                answer = None
        if answer is not None:
            q = problem.to_q(answer.x)
            pe, oe = problem.errors(answer)
        else:
            q = problem.q_base
            pe, oe = self._errors_at_base(problem)
        code = _outcome(problem, found)
        return IKResponse.model_construct(
            ok=code == IKErrorCode.SUCCESS,
            error_code=int(code),
            solution=dict(zip(ALL_JOINTS, q.tolist(), strict=True)),
            ms=(time.perf_counter() - t0) * 1e3,
            position_error=pe,
            orientation_error=oe,
            evaluations=problem.evaluations,
        )

    def budget(self, request: IKRequest) -> int:
        """The evaluations ``request`` may spend (``evaluation_budget``)."""
        return self._compile(request).budget

    def structure(self, request: IKRequest) -> tuple[int, int, list[str]]:
        """(moving variables, joints walked per evaluation, goal kinds) of ``request``: what
        its cost per evaluation is computed from (``cost.evaluation_us``)."""
        problem = self._compile(request)
        frame_ids = [self._frame(g.link) for g in problem.goals]
        return problem.n, walked_joints(self.model, frame_ids), [g.kind for g in problem.goals]

    # -- compilation -------------------------------------------------------------------------

    def _compile(self, request: IKRequest, limits: JointLimits | None = None) -> Problem:
        joints = tuple(request.joints) if request.joints is not None else None
        variables = self._variables_for(joints, tuple(sorted(set(request.fixed_joints))))
        if limits:
            variables = self._narrowed(variables, limits)
        q_seed = np.zeros(len(ALL_JOINTS))
        index = self._index
        for name, value in request.seed.items():
            q_seed[index[name]] = value
        q_base = np.minimum(np.maximum(q_seed, self._lower), self._upper)
        q_base[variables.index] = np.minimum(
            np.maximum(q_base[variables.index], variables.lower), variables.upper
        )
        goals, frame_ids = self._goals(request)
        x0 = q_base[variables.index]
        secondary: list[JointGoal] = []
        if request.minimal_displacement is not None:
            vmax = self._max_velocity[variables.index]
            secondary.append(MinimalDisplacementGoal(request.minimal_displacement.weight, x0, vmax))
        if request.avoid_joint_limits is not None:
            w = request.avoid_joint_limits.weight
            secondary.append(AvoidJointLimitsGoal(w, variables.lower, variables.upper))
        if request.center_joints is not None:
            w = request.center_joints.weight
            secondary.append(CenterJointsGoal(w, variables.lower, variables.upper))
        seconds = request.timeout * request.attempts
        budget, each_us = evaluation_budget(
            self.model, request.timeout, request.attempts, variables.n, goals, frame_ids
        )
        return Problem(
            self.model,
            self._data,
            variables,
            q_base,
            goals,
            frame_ids,
            [g for g in secondary if g.weight > 0.0],
            budget,
            GUARD_FACTOR * seconds + GUARD_OFFSET_S if self.wall_clock_guard else None,
            cost.collision_check_evaluations(each_us),
            cost.closed_form_evaluations(each_us),
            each_us,
        )

    def _frame(self, link: str) -> int:
        fid = self._frames.get(link)
        if fid is None:
            fid = self._frames[link] = self.model.frame_id(link)  # raises UnknownFrameError
        return fid

    def _goals(self, request: IKRequest) -> tuple[list[FrameGoal], list[int]]:
        tol = request.tolerance
        goals: list[FrameGoal] = []
        for p in request.position_goals:
            t = tol.position if p.tolerance is None else p.tolerance
            goals.append(PositionGoal(p.link, p.position, p.weight, t))
        for o in request.orientation_goals:
            t = tol.orientation if o.tolerance is None else o.tolerance
            goals.append(OrientationGoal(o.link, o.orientation, o.weight, t))
        for g in request.pose_goals:
            gt = g.tolerance
            tp = tol.position if gt is None or gt.position is None else gt.position
            to = tol.orientation if gt is None or gt.orientation is None else gt.orientation
            goals.append(PoseGoal(g.link, g.position, g.orientation, g.weight, tp, to))
        for d in request.direction_goals:
            t = tol.orientation if d.tolerance is None else d.tolerance
            goals.append(DirectionGoal(d.link, d.axis, d.direction, d.max_angle, d.weight, t))
        return goals, [self._frame(g.link) for g in goals]

    def _variables_for(self, joints: tuple[str, ...] | None, fixed: tuple[str, ...]) -> Variables:
        key = (joints, fixed)
        cached = self._variables.get(key)
        if cached is None:
            if len(self._variables) >= VARIABLE_CACHE:
                self._variables.clear()
            cached = self._variables[key] = self._build_variables(joints, fixed)
        return cached

    def _narrowed(self, variables: Variables, limits: JointLimits) -> Variables:
        """``variables`` with the limits of the joints in ``limits`` narrowed to them (each
        intersected with the joint's own limits; a joint that is no variable is ignored)."""
        lower, upper = variables.lower.copy(), variables.upper.copy()
        position = {int(i): k for k, i in enumerate(variables.index)}
        for name, (low, high) in limits.items():
            if name not in self._index:
                raise UnknownJointError(f"no joint {name!r} to narrow the limits of", joint=name)
            k = position.get(self._index[name])
            if k is None:
                continue
            own_lower, own_upper = lower[k], upper[k]
            lower[k] = min(max(float(low), own_lower), own_upper)
            upper[k] = min(max(float(high), lower[k]), own_upper)
        j2 = variables.coupled_j2
        linear = bool(
            (variables.j1_lower <= lower[j2]).all() and (variables.j1_upper >= upper[j2]).all()
        )
        return dataclasses.replace(variables, lower=lower, upper=upper, linear=linear)

    def _build_variables(self, joints: tuple[str, ...] | None, fixed: tuple[str, ...]) -> Variables:
        moving = set(ALL_JOINTS if joints is None else joints) - set(fixed)
        moving -= set(COUPLED_J1)  # a J1 is never a variable of its own: it follows its J2
        names = [n for n in ALL_JOINTS if n in moving]
        index = np.array([self._index[n] for n in names], dtype=np.intp)
        position = {n: i for i, n in enumerate(names)}
        j1 = [j for j, j2 in COUPLED_J1.items() if j2 in position]
        j1_index = np.array([self._index[j] for j in j1], dtype=np.intp)
        position_j2 = np.array([position[COUPLED_J1[j]] for j in j1], dtype=np.intp)
        selection = np.zeros((len(ALL_JOINTS), len(names)))
        selection[index, np.arange(len(names))] = 1.0
        for j in j1:
            selection[self._index[j], position[COUPLED_J1[j]]] = 1.0
        return Variables(
            index=index,
            coupled_j1=j1_index,
            coupled_j2=position_j2,
            j1_lower=self._lower[j1_index],
            j1_upper=self._upper[j1_index],
            lower=self._lower[index],
            upper=self._upper[index],
            selection=selection,
            linear=bool(
                (self._lower[j1_index] <= self._lower[index][position_j2]).all()
                and (self._upper[j1_index] >= self._upper[index][position_j2]).all()
            ),
            still=(selection.sum(axis=1) == 0.0).astype(np.float64),
        )

    def _group_problem(
        self, goals: list[int], whole: Problem, budget: int, q_base: Array
    ) -> Problem | None:
        """The problem of one group of ``whole``'s goals (``separate``): the variables between
        the placed palm and their frames, every other joint at ``q_base``; None if ``budget``
        (in ``whole``'s evaluations) buys none of its own."""
        members = [whole.goal_frames[k] for k in goals]
        frames = [f for _, f in members]
        pm = self.model.pin_model
        chain: set[int] = set()
        for f in frames:
            chain |= {pm.idx_qs[j] for j in pm.supports[pm.frames[f].parentJoint][1:]}
        position = {int(i): k for k, i in enumerate(whole.variables.index)}
        mine = [i for i in sorted(chain) if i in position and i not in self._arm_and_wrist]
        if not mine:
            return None
        names = tuple(ALL_JOINTS[i] for i in mine)
        variables = self._variables_for(names, ())
        variables = self._narrowed(
            variables,
            {
                ALL_JOINTS[i]: (
                    whole.variables.lower[position[i]],
                    whole.variables.upper[position[i]],
                )
                for i in mine
            },
        )
        each = cost.evaluation_us(
            variables.n, walked_joints(self.model, frames), [g.kind for g, _ in members]
        )
        own = math.floor(budget * whole.evaluation_us / each + 1e-9)
        if own < 1:
            return None
        return Problem(
            self.model,
            self._data,
            variables,
            q_base,
            [g for g, _ in members],
            frames,
            [],
            own,
            whole.guard_left(),
            cost.collision_check_evaluations(each),
            cost.closed_form_evaluations(each),
            each,
        )

    # -- collisions and errors ---------------------------------------------------------------

    def _errors_at_base(self, problem: Problem) -> tuple[float, float]:
        """Errors of the seed state itself (evaluated outside the budget, it is not search)."""
        pm, pd = self.model.pin_model, self._data
        pin.framesForwardKinematics(pm, pd, problem.q_base)
        pe = oe = 0.0
        for goal in problem.goals:
            placement = pd.oMf[self._frame(goal.link)]
            e = goal.errors(goal.residual(placement.translation, placement.rotation))
            pe, oe = max(pe, e[0]), max(oe, e[1])
        return pe, oe


class _CollisionFilter:
    """Accepts an answer only if it is collision-free (each check is charged to the budget)."""

    def __init__(self, model: RobotModel, problem: Problem) -> None:
        self.model = model
        self.problem = problem

    def __call__(self, point: Point) -> bool:
        problem = self.problem
        problem.charge_collision_check()
        if self.model.in_collision(problem.to_q(point.x)):
            point.cost = math.inf
            problem.collided = True
            return False
        return True


def _accept_all(point: Point) -> bool:
    return True


def _generator(request: IKRequest, retry: int) -> Callable[[], np.random.Generator]:
    """The request's random generator, made on first use (the gradient phase needs none)."""
    made: list[np.random.Generator] = []

    def generator() -> np.random.Generator:
        if not made:
            seed = np.random.SeedSequence(int.from_bytes(request.digest(retry), "little"))
            made.append(np.random.Generator(np.random.PCG64(seed)))
        return made[0]

    return generator


def _outcome(problem: Problem, found: Point | None) -> IKErrorCode:
    if found is not None:
        return IKErrorCode.SUCCESS
    if problem.guard_fired:
        return IKErrorCode.STALLED
    if problem.collided:
        return IKErrorCode.COLLISION
    return IKErrorCode.NO_SOLUTION


def _search(
    problem: Problem,
    start: Array,
    accept: Callable[[Point], bool],
    generator: Callable[[], np.random.Generator],
    arm_starts: ArmStarts,
    make_group: separate.Make,
) -> Point | None:
    """Run the phases from ``start``; return the accepted answer, or None (budget spent)."""
    try:
        point = problem.evaluate(start)
        if point.within:
            if accept(point):
                return point
            elite = point  # vetoed: the population searches on from it
        elif problem.n == 0:
            return None  # nothing may move: the start is the only candidate
        else:
            point, placed = _closed_form(problem, point, accept, arm_starts)
            if point.within:
                if not math.isinf(point.cost):
                    return point  # an exact answer, accepted
                elite = point  # every exact answer was vetoed
            else:
                if placed is not None:
                    point = _separated(
                        problem, point, placed, accept, generator, arm_starts, make_group
                    )
                    if point.within and not math.isinf(point.cost):
                        return point
                descent = dls.run(problem, dls.start(problem, point))
                if descent.converged and accept(descent.point):
                    return descent.point
                elite = descent.point
        if problem.n == 0:
            return None  # the start was vetoed and nothing may move
        return Population(problem, generator(), elite, accept).run()
    except BudgetSpentError:
        return None


def _closed_form(
    problem: Problem, point: Point, accept: Callable[[Point], bool], arm_starts: ArmStarts
) -> tuple[Point, int | None]:
    """The arm's closed form from ``point`` (``arm_start``).

    Returns an accepted answer within tolerance; else, if every exact candidate was vetoed,
    the first of them (within tolerance, its cost infinite); else the start to search on
    from: the candidate if it is better than ``point``, else ``point``. Second: the frame the
    closed form placed, when the candidate is that start (the rest of the goals to solve).
    """
    made = arm_starts.candidates(problem, point.x)
    if made is None:
        return point, None
    rows, frame = made
    vetoed: Point | None = None
    best = point
    for x in rows:
        trial = problem.evaluate(x)
        if trial.within:
            if accept(trial):
                return trial, None
            vetoed = vetoed or trial
        elif trial.cost < best.cost:
            best = trial
    if vetoed is not None and best is point:
        return vetoed, None
    return best, (frame if best is not point else None)


def _separated(
    problem: Problem,
    point: Point,
    carrier: int,
    accept: Callable[[Point], bool],
    generator: Callable[[], np.random.Generator],
    arm_starts: ArmStarts,
    make_group: separate.Make,
) -> Point:
    """The goals left once ``carrier`` is placed, solved group by group (``separate``): an
    accepted answer within tolerance, else the better of ``point`` and the groups' point."""
    split = separate.groups(problem.model, problem, carrier)
    if split is None:
        return point

    def search(sub: Problem, x: Array) -> Point | None:
        return _search(sub, x, _accept_all, generator, arm_starts, make_group)

    joined = separate.solve_groups(problem, point, split, make_group, search)
    if joined is None:
        return point
    if joined.within:
        if accept(joined):
            return joined
        return point
    return joined if joined.cost < point.cost else point
