"""What the benchmark asks of a solver, and mtrc's own solver behind that interface.

A solver is prepared once per problem, then asked one query at a time: goals and a seed in, a
configuration over ``mtrc.names.ALL_JOINTS`` [rad] and the time it took out, both the wall time
and the CPU time of the thread that solved (``time.thread_time``) [ms]. Whether the answer is
right is decided by the benchmark (``problems.check``), never by the solver's claim.

Every solver gets the same deadline, the problem's ``budget_s`` of CPU time: the peers check
``time.thread_time`` against it between iterations, mtrc turns it into its budget of work
(calibrated to CPU time, ``mtrc.kinematics.cost``). No solver gets a secondary goal.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from mtrc.bench.problems import Goals, Problem, Vector, matrix_to_quaternion
from mtrc.errors import MtrcError
from mtrc.names import ALL_JOINTS

if TYPE_CHECKING:
    from mtrc.kinematics.model import RobotModel

SOLVER_NAMES = ("mtrc", "pink", "placo", "least_squares")
"""Every solver of the benchmark, in the order of the results."""


class SolverUnavailableError(MtrcError):
    """A solver cannot run here (not installed, failed to start); the others go on."""

    code = "solver_unavailable"


class UnsupportedProblemError(MtrcError):
    """A solver has no task with the meaning a problem's goals ask for (e.g. a cone)."""

    code = "unsupported_problem"


@dataclass(frozen=True)
class Answer:
    """A solver's answer: a configuration [rad] (ALL_JOINTS order) and its time [ms]."""

    q: Vector
    ms: float
    """Wall time [ms]."""
    cpu_ms: float
    """CPU time of the solving thread [ms]."""
    claimed_ok: bool | None = None
    """The solver's own verdict, where it gives one (compared with the check, not trusted)."""


class Solver(Protocol):
    """A solver under test."""

    name: str

    def prepare(self, problem: Problem) -> None:
        """Set up for ``problem`` (reduced models, tasks); not timed.

        Raises:
            UnsupportedProblemError: the solver cannot express the problem's goals.
        """

    def solve(self, goals: Goals, seed: Vector, index: int) -> Answer:
        """Answer one query within the problem's budget; ``index`` seeds any random restarts."""

    def close(self) -> None:
        """Release processes and resources."""


def request_dict(problem: Problem, goals: Goals, seed: Vector) -> dict[str, Any]:
    """The docs/protocol.md IK request for one query."""
    movable = set(problem.movable)
    everything = len(movable) == len(ALL_JOINTS)
    request: dict[str, Any] = {
        "joints": None if everything else list(problem.movable),
        "fixed_joints": [name for name in ALL_JOINTS if name not in movable],
        "seed": {name: float(v) for name, v in zip(ALL_JOINTS, seed, strict=True)},
        "timeout": problem.budget_s,
        "approximate": True,
        "attempts": 1,
        "tolerance": {"position": problem.tolerance_m, "orientation": problem.tolerance_rad},
        "position_goals": [
            {"link": g.link, "position": g.position.tolist(), "weight": 1.0}
            for g in goals.positions
        ],
        "orientation_goals": [
            {"link": g.link, "orientation": matrix_to_quaternion(g.rotation), "weight": 1.0}
            for g in goals.orientations
        ],
        "pose_goals": [
            {
                "link": g.link,
                "position": g.position.tolist(),
                "orientation": matrix_to_quaternion(g.rotation),
                "weight": 1.0,
            }
            for g in goals.poses
        ],
        "direction_goals": [
            {
                "link": g.link,
                "axis": g.axis.tolist(),
                "direction": g.direction.tolist(),
                "max_angle": g.max_angle,
                "weight": 1.0,
            }
            for g in goals.directions
        ],
    }
    return request


class MtrcSolver:
    """mtrc's evolutionary solver (``mtrc.kinematics.solver.IKSolver``) through its request API.

    The request is built and validated outside the timer; the times are those of
    ``IKSolver.solve``. It runs without the wall-clock guard (as replay and ``mtrc ik`` do): its
    budget of work alone ends a search, so a loaded machine does not change its answers.
    """

    name = "mtrc"

    def __init__(self, model: RobotModel) -> None:
        try:
            from mtrc.kinematics.request import IKRequest
            from mtrc.kinematics.solver import IKSolver
        except ImportError as error:
            raise SolverUnavailableError(
                f"mtrc's IK solver is not importable ({error}); "
                "it arrives with mtrc/kinematics/solver.py and request.py"
            ) from error
        self._request_type = IKRequest
        self._solver = IKSolver(model, wall_clock_guard=False)
        self._problem: Problem | None = None

    def prepare(self, problem: Problem) -> None:
        self._problem = problem

    def solve(self, goals: Goals, seed: Vector, index: int) -> Answer:
        assert self._problem is not None
        request = self._request_type.model_validate(request_dict(self._problem, goals, seed))
        cpu, start = time.thread_time(), time.perf_counter()
        response = self._solver.solve(request, retry=0)
        ms = (time.perf_counter() - start) * 1e3
        cpu_ms = (time.thread_time() - cpu) * 1e3
        solution = response.solution
        q = np.array([float(solution.get(name, np.nan)) for name in ALL_JOINTS])
        return Answer(q, ms, cpu_ms, claimed_ok=bool(response.ok))

    def close(self) -> None:
        pass
