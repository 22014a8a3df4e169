"""``mtrc bench ik``: mtrc's IK solver and its peers on the same targets (docs/protocol.md, README).

Every problem of ``mtrc.bench.problems`` is solved by every solver on the same samples, the
solvers taking turns per sample: mtrc (``mtrc.kinematics.solver``), pin-pink and
``scipy.optimize.least_squares`` in this process, placo in a worker process of its own
environment. Every solver gets the same goals (no secondary goal for any) and the same deadline,
the problem's budget of CPU time of the solving thread; wall and CPU time are both recorded.
Each answer is checked with mtrc's FK (``problems.check``), not by the solver's claim: success
as returned, and *in time* when the CPU time was within the budget too. Then the success-vs-
budget curve: ``CURVE_PROBLEMS`` solved again at each of ``CURVE_BUDGETS_MS``. A solver that
cannot run (or has no task for a problem's goals) is reported as a result with an ``error`` and
the others go on. One line per problem and solver goes to stderr as it finishes; the tables go
to stdout at the end, the JSON to ``--json OUT``.
"""

from __future__ import annotations

import dataclasses
import gc
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mtrc.bench import report
from mtrc.bench.problems import (
    BASE_SEED,
    PROBLEMS,
    Problem,
    ProblemKind,
    Sample,
    Vector,
    check,
)
from mtrc.bench.solvers import (
    SOLVER_NAMES,
    Solver,
    SolverUnavailableError,
    UnsupportedProblemError,
)
from mtrc.errors import ConfigError

if TYPE_CHECKING:
    from mtrc.kinematics.model import RobotModel

Progress = Callable[[str], None]
PROGRESS_EVERY_S = 20.0
"""A long run reports how far it got at most this often."""
UNREACHABLE = "unreachable"
"""The problem whose answers are compared with the best one any solver returned."""
CURVE_PROBLEMS = ("arm_pose_random_seed", "palm_fingertips_5_home")
"""The problems of the success-vs-budget curve: an arm query and a whole-robot one."""
CURVE_BUDGETS_MS = (0.5, 1.0, 2.0, 5.0, 10.0, 20.0)
"""The budgets of the curve [ms]."""
CURVE_FULL = 100
CURVE_QUICK = 8
"""Samples per budget of the curve (full and ``--quick`` runs)."""


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def parse_names(value: str | None, known: Sequence[str], what: str) -> list[str]:
    """A comma-separated selection (None: all ``known``), in ``known``'s order."""
    if value is None:
        return list(known)
    names = [v.strip() for v in value.split(",") if v.strip()]
    unknown = [n for n in names if n not in known]
    if unknown or not names:
        given = ", ".join(unknown) or "(none given)"
        raise ConfigError(
            f"unknown {what} {given}; choose from {', '.join(known)}", unknown=unknown
        )
    return [k for k in known if k in names]


def make_solver(name: str, model: RobotModel, progress: Progress) -> Solver:
    """The solver called ``name``; raises ``SolverUnavailableError`` if it cannot run here."""
    if name == "mtrc":
        from mtrc.bench.solvers import MtrcSolver

        return MtrcSolver(model)
    if name == "pink":
        from mtrc.bench.peers import PinkSolver

        return PinkSolver(model)
    if name == "least_squares":
        from mtrc.bench.peers import LeastSquaresSolver

        return LeastSquaresSolver(model)
    if name == "placo":
        from mtrc.bench.placo_peer import PlacoSolver

        return PlacoSolver(model, progress)
    raise ConfigError(f"unknown solver {name}")


@dataclass
class _Run:
    """One solver's figures on one problem, and where its tracking path stands."""

    solver: Solver
    previous: Vector
    ms: list[float] = field(default_factory=list)
    cpu_ms: list[float] = field(default_factory=list)
    ok: list[bool] = field(default_factory=list)
    position: list[float] = field(default_factory=list)
    orientation: list[float] = field(default_factory=list)
    max_step: float = 0.0
    drift: float = 0.0
    claims: int = 0
    disagreements: int = 0
    error: str | None = None


def run_problem(
    model: RobotModel,
    problem: Problem,
    solvers: Sequence[Solver],
    progress: Progress = _stderr,
) -> list[report.Result]:
    """Solve every sample of ``problem`` with every solver, interleaved; one record each.

    The solvers take turns per sample (the first solver changing from sample to sample), so a
    change of the machine's load touches them alike. Each answer's wall and CPU time are
    recorded; success is the check's verdict on the answer as returned, *in time* when its CPU
    time was also within the budget. Tracking problems seed each step with the last accepted
    answer (the previous one when it passed the check, else the one before, as the robot would
    not move) and add two figures: ``max_step_rad``, the largest joint change of an accepted
    step, and ``repeat_drift_rad``, the largest joint change when a step's goal is solved again
    seeded with its own accepted answer (those repeats are not timed). A solver that says
    whether it succeeded (mtrc) gets ``claim_disagreements``: how often its verdict differed
    from the check's. A solver that cannot express the problem's goals gets an error record.
    """
    runs = [_Run(solver, problem.start()) for solver in solvers]
    for run in runs:
        try:
            run.solver.prepare(problem)
            if problem.samples:  # one untimed solve first: first-call allocations are no figure
                first = problem.samples[0]
                seed = problem.seed_of(first, problem.start())
                run.solver.solve(first.goals, seed, 2 * len(problem.samples))
        except UnsupportedProblemError as error:
            run.error = error.detail
        except SolverUnavailableError:
            raise
        except Exception as error:  # a solver under test may fail in any way: report it
            run.error = f"{type(error).__name__}: {error}"
    gc.collect()
    n = len(problem.samples)
    started = last_report = time.perf_counter()
    for i, sample in enumerate(problem.samples):
        for k in range(len(runs)):
            run = runs[(i + k) % len(runs)]
            if run.error is None:
                try:
                    _solve_one(model, problem, run, sample, i)
                except SolverUnavailableError:
                    raise
                except Exception as error:  # this problem fails, the next may work
                    run.error = f"{type(error).__name__}: {error}"
        now = time.perf_counter()
        if now - last_report > PROGRESS_EVERY_S and i + 1 < n:
            progress(f"  {problem.name}: {i + 1}/{n} ...")
            last_report = now
    wall_s = round(time.perf_counter() - started, 3)
    records = [_record(problem, run, wall_s) for run in runs]
    if problem.name == UNREACHABLE:
        report.add_excess_errors(records, [r.position for r in runs if r.error is None])
    return records


def _solve_one(model: RobotModel, problem: Problem, run: _Run, sample: Sample, i: int) -> None:
    seed = problem.seed_of(sample, run.previous)
    answer = run.solver.solve(sample.goals, seed, i)
    verdict = check(model, problem, sample.goals, answer.q)
    run.ms.append(answer.ms)
    run.cpu_ms.append(answer.cpu_ms)
    run.ok.append(verdict.ok)
    run.position.append(verdict.position_error)
    run.orientation.append(verdict.orientation_error)
    if answer.claimed_ok is not None:
        run.claims += 1
        run.disagreements += answer.claimed_ok != verdict.ok
    if problem.tracking and verdict.ok:
        run.max_step = max(run.max_step, float(np.max(np.abs(answer.q - seed))))
        again = run.solver.solve(sample.goals, answer.q, len(problem.samples) + i)
        run.drift = max(run.drift, float(np.max(np.abs(again.q - answer.q))))
        run.previous = answer.q


def _record(problem: Problem, run: _Run, wall_s: float) -> report.Result:
    if run.error is not None:
        return report.error_result(problem.name, run.solver.name, run.error)
    extra: dict[str, Any] = {"wall_s": wall_s}
    if problem.tracking:
        extra |= {"max_step_rad": run.max_step, "repeat_drift_rad": run.drift}
    if run.claims:
        extra["claim_disagreements"] = run.disagreements
    return report.result(
        problem.name,
        run.solver.name,
        run.ms,
        run.ok,
        run.position,
        run.orientation,
        budget_ms=problem.budget_s * 1e3,
        tolerance=(problem.tolerance_m, problem.tolerance_rad),
        cpu_ms=run.cpu_ms,
        **extra,
    )


def _line(r: report.Result) -> str:
    if "error" in r:
        return f"{r['bench']} / {r['solver']}: error: {r['error']}"
    t = r["cpu_ms"]
    budget = f" at {r['budget_ms']:g} ms" if r["bench"].startswith(report.CURVE) else ""
    return (
        f"{r['bench']} / {r['solver']}{budget}: n={r['n']} in time "
        f"{100 * r['in_time_rate']:.1f}% returned {100 * r['success_rate']:.1f}% "
        f"cpu p50 {t['p50']:.3f} ms p99 {t['p99']:.3f} ms"
    )


def _run_set(
    model: RobotModel,
    problem: Problem,
    solver_names: Sequence[str],
    solvers: dict[str, Solver],
    broken: dict[str, str],
    progress: Progress,
) -> list[report.Result]:
    """One problem with every solver that runs; error records for the others, in order."""
    running = [solvers[name] for name in solver_names if name not in broken]
    try:
        records = {r["solver"]: r for r in run_problem(model, problem, running, progress)}
    except SolverUnavailableError as error:  # a worker died: every record of this set says so
        records = {s.name: report.error_result(problem.name, s.name, error.detail) for s in running}
        for s in running:
            broken[s.name] = error.detail
    out = []
    for name in solver_names:
        record = records.get(name) or report.error_result(problem.name, name, broken[name])
        out.append(record)
        progress(_line(record))
    return out


def benchmark(
    problem_names: Sequence[str],
    solver_names: Sequence[str],
    quick: bool = False,
    samples: int | None = None,
    progress: Progress = _stderr,
    model: RobotModel | None = None,
    curve: bool = True,
) -> tuple[dict[str, Any], list[report.Result]]:
    """Run the selected problems with the selected solvers, then the success-vs-budget curve
    (``CURVE_PROBLEMS`` at every ``CURVE_BUDGETS_MS``); return (machine, results)."""
    if model is None:
        from mtrc.kinematics.model import RobotModel

        model = RobotModel.build()
    started = time.perf_counter()
    kinds: dict[str, ProblemKind] = {k.name: k for k in PROBLEMS}
    solvers: dict[str, Solver] = {}
    broken: dict[str, str] = {}
    results: list[report.Result] = []
    versions: dict[str, Any] = {}
    try:
        for name in solver_names:
            try:
                solvers[name] = make_solver(name, model, progress)
                extra_versions = getattr(solvers[name], "versions", None)
                if isinstance(extra_versions, dict):
                    versions[name] = extra_versions
            except SolverUnavailableError as error:
                broken[name] = error.detail
                progress(f"{name}: not available: {error.detail}")
            except Exception as error:  # a solver under test may fail in any way: report it
                broken[name] = f"{type(error).__name__}: {error}"
                progress(f"{name}: failed to start: {broken[name]}")
        for problem_name in problem_names:
            kind = kinds[problem_name]
            count = samples if samples is not None else (kind.quick if quick else kind.full)
            results += _run_set(
                model, kind.build(model, count), solver_names, solvers, broken, progress
            )
        if curve:
            for problem_name in CURVE_PROBLEMS:
                kind = kinds[problem_name]
                count = samples if samples is not None else (CURVE_QUICK if quick else CURVE_FULL)
                problem = kind.build(model, count)
                for budget_ms in CURVE_BUDGETS_MS:
                    timed = dataclasses.replace(
                        problem, name=f"{report.CURVE}{problem.name}", budget_s=budget_ms * 1e-3
                    )
                    results += _run_set(model, timed, solver_names, solvers, broken, progress)
    finally:
        for solver in solvers.values():
            solver.close()
    machine = report.machine(
        {
            "peers": versions,
            "quick": quick,
            "seed": BASE_SEED,
            "duration_s": round(time.perf_counter() - started, 1),
        }
    )
    return machine, results


def main(
    quick: bool = False,
    json_out: Path | None = None,
    samples: int | None = None,
    problems: str | None = None,
    solvers: str | None = None,
) -> int:
    """The ``mtrc bench ik`` verb: run, print the table, write the JSON; return the exit code."""
    problem_names = parse_names(problems, [k.name for k in PROBLEMS], "problem")
    solver_names = parse_names(solvers, SOLVER_NAMES, "solver")
    if samples is not None and samples < 1:
        raise ConfigError("--samples must be at least 1", samples=samples)
    machine, results = benchmark(problem_names, solver_names, quick=quick, samples=samples)
    print(report.ik_table([r for r in results if not r["bench"].startswith(report.CURVE)]))
    curve = report.curve_table(results)
    if curve:
        print("\nin-time success against the CPU budget:\n" + curve)
    print(f"\n{machine['cpu']}, {machine['cores']} cores; {machine['duration_s']} s")
    if json_out is not None:
        report.write_json(json_out, machine, results)
        _stderr(f"wrote {json_out}")
    return 0
