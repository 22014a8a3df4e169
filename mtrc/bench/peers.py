"""The in-process IK peers: pin-pink (QP differential IK) and scipy's ``least_squares``.

Both work on a pinocchio model reduced to the problem's movable joints (the others locked at the
problem's fixed values), built from mtrc's own model, so they see the same kinematics as mtrc.
Both iterate until every goal is within the problem's tolerance or the budget is spent (CPU time
of the solving thread, ``time.thread_time``, checked between iterations), restarting from
uniformly random configurations within the joint limits when an attempt stalls; the best
configuration seen is the answer. The J1/J2 finger coupling is not imposed on them: their
answers are checked as returned. Neither gets a secondary goal (no posture task): the problems
carry none (``problems``).

- ``pink``: one frame task per goal (cost 1 per m and per rad), configuration and velocity
  limits, QP backend daqp, integration step ``dt`` = 1. pink has no cone task: problems with a
  direction goal are reported as unsupported.
- ``least_squares``: the stacked residual (position differences [m], rotation vectors [rad],
  cone residuals as mtrc defines them: the axis minus the cone's nearest unit vector, and a
  ``REGULARISATION`` x joint displacement term, which scipy's bounded methods need to be well
  posed with fewer residuals than joints; it is this peer's own damping, as placo and pink
  damp their QPs, not a goal: without it it solved none of the arm or hand problems),
  analytic Jacobians from pinocchio, and the better
  of scipy's two bounded methods for the problem's size (a tuning run, fixed in
  ``least_squares_method``): ``"dogbox"`` for the arm alone (arm_pose 94 % within 5 ms, "trf"
  40 %), ``"trf"`` for all 31 joints (fingertips_3_cold 95 % within 20 ms, "dogbox" 5 %; many
  hand joints start on a bound there).
"""

from __future__ import annotations

import logging
import math
import time
import zlib
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from mtrc.bench.problems import BASE_SEED, DirectionGoal, Goals, Problem, Vector, cone_error
from mtrc.bench.solvers import Answer, SolverUnavailableError, UnsupportedProblemError
from mtrc.names import ALL_JOINTS, ARM_JOINTS

if TYPE_CHECKING:
    from mtrc.kinematics.model import RobotModel

ARM_DOF = len(ARM_JOINTS)
REGULARISATION = 1e-5
"""Weight of least_squares' damping term, joint displacement from the seed [1/rad]."""
MAX_ITERATIONS = 60
"""Iterations of one attempt before a random restart."""
STALL_ITERATIONS = 8
"""An attempt whose best error did not halve over this many iterations is restarted."""


def restart_rng(problem: Problem, index: int) -> np.random.Generator:
    """The random restarts' generator of query ``index`` (the same in every run)."""
    return np.random.default_rng([BASE_SEED, zlib.crc32(problem.name.encode()), index])


class Reduced:
    """mtrc's pinocchio model with the problem's non-movable joints locked."""

    def __init__(self, model: RobotModel, problem: Problem) -> None:
        full: Any = model.pin_model
        locked = [full.getJointId(name) for name in ALL_JOINTS if name not in set(problem.movable)]
        if locked:
            self.model: Any = pin.buildReducedModel(full, locked, np.asarray(problem.fixed))
        else:
            self.model = pin.Model(full)
        self.data: Any = self.model.createData()
        names = [str(n) for n in self.model.names[1:]]
        if names != list(problem.movable) or self.model.nq != len(names):
            raise SolverUnavailableError(
                f"the reduced model's joints {names} are not the problem's {problem.movable}"
            )
        self.index = np.array([ALL_JOINTS.index(n) for n in problem.movable])
        self.fixed = np.asarray(problem.fixed, dtype=float)
        self.lower = np.asarray(self.model.lowerPositionLimit, dtype=float).copy()
        self.upper = np.asarray(self.model.upperPositionLimit, dtype=float).copy()

    def reduce(self, q: Vector) -> Vector:
        """The movable joints' values of a full configuration."""
        x: Vector = np.clip(np.asarray(q, dtype=float)[self.index], self.lower, self.upper)
        return x

    def full(self, x: Vector) -> Vector:
        """A full configuration from the movable joints' values."""
        q = self.fixed.copy()
        q[self.index] = x
        return q

    def random(self, rng: np.random.Generator) -> Vector:
        """A configuration drawn uniformly within the joint limits."""
        return rng.uniform(self.lower, self.upper)


@dataclass(frozen=True)
class Targets:
    """The goals as frame ids of a (reduced) pinocchio model."""

    positions: tuple[tuple[int, Vector], ...]
    rotations: tuple[tuple[int, Vector], ...]
    directions: tuple[tuple[int, DirectionGoal], ...] = ()

    @classmethod
    def of(cls, model: Any, goals: Goals) -> Targets:
        return cls(
            tuple((int(model.getFrameId(link)), p) for link, p in goals.position_targets()),
            tuple((int(model.getFrameId(link)), R) for link, R in goals.rotation_targets()),
            tuple((int(model.getFrameId(d.link)), d) for d in goals.directions),
        )

    def errors(self, data: Any) -> tuple[float, float]:
        """Largest position error [m] and rotation angle [rad], from ``data.oMf``."""
        position = 0.0
        for fid, p in self.positions:
            position = max(position, float(np.linalg.norm(data.oMf[fid].translation - p)))
        rotation = 0.0
        for fid, R in self.rotations:
            rotation = max(rotation, float(np.linalg.norm(pin.log3(R.T @ data.oMf[fid].rotation))))
        for fid, d in self.directions:
            rotation = max(rotation, cone_error(d, data.oMf[fid].rotation))
        return position, rotation


def cone_residual(goal: DirectionGoal, rotation: Vector) -> tuple[Vector, Vector]:
    """The cone residual ``v - c`` (3,) and the axis ``v = R axis`` (world): ``c`` is the cone's
    unit vector nearest to ``v`` (``v`` itself inside the cone)."""
    v = rotation @ goal.axis
    d = goal.direction
    along = float(v @ d)
    if along >= math.cos(goal.max_angle):
        return np.zeros(3), v
    side = v - along * d
    norm = float(np.linalg.norm(side))
    if norm < 1e-12:
        side, norm = np.cross(d, [1.0, 0.0, 0.0] if abs(d[0]) < 0.9 else [0.0, 1.0, 0.0]), 1.0
        norm = float(np.linalg.norm(side))
    c = math.cos(goal.max_angle) * d + (math.sin(goal.max_angle) / norm) * side
    return v - c, v


def _score(problem: Problem, errors: tuple[float, float]) -> float:
    """Errors in units of the tolerance: <= 1 means solved."""
    return max(errors[0] / problem.tolerance_m, errors[1] / problem.tolerance_rad)


class PinkSolver:
    """pin-pink, iterated to convergence with random restarts within the budget."""

    name = "pink"
    qp_solver = "daqp"

    def __init__(self, model: RobotModel) -> None:
        try:
            import pink
            import qpsolvers
        except ImportError as error:
            raise SolverUnavailableError(
                f"pin-pink is not installed ({error}): pip install -e '.[bench]'"
            ) from error
        if self.qp_solver not in qpsolvers.available_solvers:
            raise SolverUnavailableError(f"the QP solver {self.qp_solver} is not installed")
        self._model = model
        self._pink: Any = pink
        self.version = str(getattr(pink, "__version__", "?"))
        logging.getLogger("pink").setLevel(logging.ERROR)

    def prepare(self, problem: Problem) -> None:
        from pink.limits import ConfigurationLimit, VelocityLimit
        from pink.tasks import FrameTask

        goals = problem.samples[0].goals
        if goals.directions:
            raise UnsupportedProblemError("pink has no cone (axis within an angle) task")
        self._problem = problem
        self._reduced = Reduced(self._model, problem)
        model = self._reduced.model
        self._frame_tasks: list[tuple[Any, str, str]] = []
        for g in goals.poses:
            self._frame_tasks.append((FrameTask(g.link, 1.0, 1.0), g.link, "pose"))
        for p in goals.positions:
            self._frame_tasks.append((FrameTask(p.link, 1.0, 0.0), p.link, "position"))
        for o in goals.orientations:
            self._frame_tasks.append((FrameTask(o.link, 0.0, 1.0), o.link, "orientation"))
        self._limits = [ConfigurationLimit(model), VelocityLimit(model)]
        self._configuration = self._pink.Configuration(
            model, self._reduced.data, pin.neutral(model), copy_data=False
        )

    def solve(self, goals: Goals, seed: Vector, index: int) -> Answer:
        from pink.exceptions import PinkError

        start, cpu = time.perf_counter(), time.thread_time()
        problem, reduced, configuration = self._problem, self._reduced, self._configuration
        deadline = cpu + problem.budget_s
        x = reduced.reduce(seed)
        configuration.update(x)
        data = configuration.data
        targets = Targets.of(reduced.model, goals)
        positions = {link: p for link, p in goals.position_targets()}
        rotations = {link: R for link, R in goals.rotation_targets()}
        for task, link, kind in self._frame_tasks:
            current = data.oMf[reduced.model.getFrameId(link)]
            rotation = rotations[link] if kind != "position" else current.rotation
            position = positions[link] if kind != "orientation" else current.translation
            task.set_target(pin.SE3(np.asarray(rotation), np.asarray(position)))
        tasks = [t for t, _, _ in self._frame_tasks]
        rng: np.random.Generator | None = None
        best_x, best = x, np.inf
        iterations, attempt_best, since_progress = 0, np.inf, 0
        while True:
            score = _score(problem, targets.errors(data))
            if score < best:
                best_x, best = x, score
            if score <= 1.0 or time.thread_time() >= deadline:
                break
            if score < 0.5 * attempt_best:
                attempt_best, since_progress = score, 0
            else:
                since_progress += 1
            step: Any = None
            if iterations < MAX_ITERATIONS and since_progress < STALL_ITERATIONS:
                try:
                    step = self._pink.solve_ik(
                        configuration, tasks, 1.0, solver=self.qp_solver, limits=self._limits
                    )
                except PinkError:
                    step = None
            if step is None:  # restart
                rng = rng if rng is not None else restart_rng(problem, index)
                x = reduced.random(rng)
                iterations, attempt_best, since_progress = 0, np.inf, 0
            else:
                x = np.clip(pin.integrate(reduced.model, x, step), reduced.lower, reduced.upper)
                iterations += 1
            configuration.update(x)
        ms = (time.perf_counter() - start) * 1e3
        return Answer(reduced.full(best_x), ms, (time.thread_time() - cpu) * 1e3)

    def close(self) -> None:
        pass


def least_squares_method(problem: Problem) -> str:
    """scipy's bounded method that does best on ``problem`` (see the module's docstring)."""
    return "dogbox" if len(problem.movable) <= ARM_DOF else "trf"


class _DoneError(Exception):
    """Raised inside the residual function to end ``least_squares`` (converged or timed out)."""


class LeastSquaresSolver:
    """``scipy.optimize.least_squares`` (bounds, analytic Jacobian) with random restarts."""

    name = "least_squares"

    def __init__(self, model: RobotModel) -> None:
        import scipy

        self._model = model
        self.version = str(scipy.__version__)

    def prepare(self, problem: Problem) -> None:
        self._problem = problem
        self._reduced = Reduced(self._model, problem)
        self._method = least_squares_method(problem)

    def solve(self, goals: Goals, seed: Vector, index: int) -> Answer:
        from scipy.optimize import least_squares

        start, cpu = time.perf_counter(), time.thread_time()
        problem, reduced = self._problem, self._reduced
        model, data = reduced.model, reduced.data
        deadline = cpu + problem.budget_s
        targets = Targets.of(model, goals)
        x_seed = reduced.reduce(seed)
        state: dict[str, Any] = {"best": np.inf, "x": x_seed, "at": None}
        world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

        def update(x: Vector) -> None:
            if state["at"] is None or not np.array_equal(state["at"], x):
                pin.computeJointJacobians(model, data, x)
                pin.updateFramePlacements(model, data)
                state["at"] = x.copy()

        def residual(x: Vector) -> Vector:
            update(x)
            score = _score(problem, targets.errors(data))
            if score < state["best"]:
                state["best"], state["x"] = score, x.copy()
            if score <= 1.0 or time.thread_time() >= deadline:
                raise _DoneError
            parts = [data.oMf[fid].translation - p for fid, p in targets.positions]
            parts += [pin.log3(R.T @ data.oMf[fid].rotation) for fid, R in targets.rotations]
            parts += [cone_residual(d, data.oMf[fid].rotation)[0] for fid, d in targets.directions]
            parts.append(REGULARISATION * (x - x_seed))
            return np.concatenate(parts)

        def jacobian(x: Vector) -> Vector:
            update(x)
            rows = [
                pin.getFrameJacobian(model, data, fid, world)[:3] for fid, _ in targets.positions
            ]
            for fid, R in targets.rotations:
                rotation = data.oMf[fid].rotation
                angular = pin.getFrameJacobian(model, data, fid, world)[3:]
                rows.append(pin.Jlog3(R.T @ rotation) @ rotation.T @ angular)
            for fid, d in targets.directions:
                r, v = cone_residual(d, data.oMf[fid].rotation)
                angular = pin.getFrameJacobian(model, data, fid, world)[3:]
                rows.append(np.cross(angular.T, v).T if r.any() else np.zeros_like(angular))
            rows.append(REGULARISATION * np.eye(model.nv))
            return np.vstack(rows)

        lower, upper = reduced.lower, reduced.upper
        inside = 1e-9 * (upper - lower)
        x0 = np.clip(x_seed, lower + inside, upper - inside)
        rng: np.random.Generator | None = None
        while True:
            try:
                least_squares(
                    residual,
                    x0,
                    jac=jacobian,
                    bounds=(lower, upper),
                    method=self._method,
                    ftol=1e-15,
                    xtol=1e-15,
                    gtol=1e-15,
                    max_nfev=MAX_ITERATIONS,
                )
            except _DoneError:
                break
            if time.thread_time() >= deadline:
                break
            rng = rng if rng is not None else restart_rng(problem, index)
            x0 = np.clip(reduced.random(rng), lower + inside, upper - inside)
        ms = (time.perf_counter() - start) * 1e3
        x_best = np.clip(state["x"], lower, upper)
        return Answer(reduced.full(x_best), ms, (time.thread_time() - cpu) * 1e3)

    def close(self) -> None:
        pass
