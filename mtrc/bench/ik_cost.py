"""``mtrc bench ik-cost``: measure what one solver evaluation costs, and print ``cost``'s table.

Requests of every shape the controls and the benchmark send (arm alone, hand alone, the whole
robot; position, orientation, pose and direction goals on one to six frames) are aimed at
targets out of reach, so each spends its whole budget, at two timeouts. For each shape and
timeout the ``QUANTILE`` of the solving thread's CPU time over ``REPEATS`` retries is taken,
and a non-negative least-squares fit of

    cpu = REQUEST_US + evaluations x (base + variable n + frame_joint J + sum goal[kind])

gives the coefficients (``mtrc.kinematics.cost``). A collision check is timed on its own. The
output is the table to commit in ``mtrc/kinematics/cost.py``, then each shape's CPU time at the
committed table against its timeout (the figure the table is for: at most about 1.2).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import numpy as np
from scipy.optimize import nnls

from mtrc.kinematics import cost
from mtrc.kinematics.description import HOME_POSE, PALM_DOWN_QUATERNION
from mtrc.kinematics.model import RobotModel
from mtrc.kinematics.request import IKRequest
from mtrc.kinematics.solver import IKSolver
from mtrc.names import ALL_JOINTS, ARM_JOINTS, FINGERTIP_LINKS, FLANGE_LINK, PALM_LINK

TIMEOUTS_S = (0.002, 0.010)
REPEATS = 7
QUICK_REPEATS = 3
QUANTILE = 75.0
"""Percentile of the repeats' CPU times that is fitted: above the median, so the table leans
towards keeping the timeout."""
FAR = (2.5, 0.3, 1.0)
"""A point out of every link's reach [m]."""
DOWN = list(PALM_DOWN_QUATERNION)
CONE = {"link": PALM_LINK, "axis": [0, -1, 0], "direction": [0, 0, -1], "max_angle": 0.25}


def shapes() -> Iterator[tuple[str, dict[str, Any]]]:
    """(name, request fields) of every measured shape."""
    arm = list(ARM_JOINTS)
    hand = [j for j in ALL_JOINTS if j not in ARM_JOINTS]
    palm_far = {"link": PALM_LINK, "position": list(FAR)}
    yield (
        "arm flange pose",
        {
            "joints": arm,
            "pose_goals": [
                {"link": FLANGE_LINK, "position": list(FAR), "orientation": [0, 0, 0, 1]}
            ],
        },
    )
    yield "arm palm position", {"joints": arm, "position_goals": [palm_far]}
    yield "arm palm pose", {"joints": arm, "pose_goals": [dict(palm_far, orientation=DOWN)]}
    yield (
        "arm palm position + orientation",
        {
            "joints": arm,
            "position_goals": [palm_far],
            "orientation_goals": [{"link": PALM_LINK, "orientation": DOWN}],
        },
    )
    yield (
        "arm palm position + cone",
        {
            "joints": arm,
            "position_goals": [palm_far],
            "direction_goals": [CONE],
        },
    )
    for k in (1, 3, 5):
        tips = [
            {"link": link, "position": [FAR[0] + 0.01 * i, FAR[1], FAR[2]]}
            for i, link in enumerate(FINGERTIP_LINKS[:k])
        ]
        yield f"hand {k} tips", {"joints": hand, "position_goals": tips}
        yield (
            f"all {k} tips + palm orientation",
            {
                "position_goals": tips,
                "orientation_goals": [{"link": PALM_LINK, "orientation": DOWN}],
            },
        )
        yield (
            f"all {k} tips + palm pose",
            {
                "position_goals": tips,
                "pose_goals": [dict(palm_far, orientation=DOWN)],
            },
        )


def _features(solver: IKSolver, request: IKRequest) -> tuple[float, ...]:
    """(n, J, goals of each kind) of ``request``: the terms of one evaluation's cost."""
    n, walked, kinds = solver.structure(request)
    return (1.0, float(n), float(walked), *(float(kinds.count(k)) for k in cost.GOAL_KINDS))


def measure(quick: bool = False) -> list[dict[str, Any]]:
    """Every shape at every timeout: features, evaluations and the CPU-time quantile [s]."""
    model = RobotModel.build()
    solver = IKSolver(model, wall_clock_guard=False)
    rows = []
    repeats = QUICK_REPEATS if quick else REPEATS
    for name, fields in shapes():
        for timeout in TIMEOUTS_S:
            request = IKRequest.model_validate(
                dict(fields, seed=HOME_POSE, timeout=timeout, approximate=True)
            )
            solver.solve(request, retry=repeats)  # untimed: first-call allocations
            cpu, evaluations = [], []
            for retry in range(repeats):
                start = time.thread_time()
                response = solver.solve(request, retry=retry)
                cpu.append(time.thread_time() - start)
                evaluations.append(response.evaluations)
            rows.append(
                {
                    "shape": name,
                    "timeout_s": timeout,
                    "features": _features(solver, request),
                    "evaluations": float(np.median(evaluations)),
                    "cpu_s": float(np.percentile(cpu, QUANTILE)),
                }
            )
    return rows


def collision_check_us(repeats: int = 200) -> float:
    """The median CPU time of one collision check [us], at home and at random arm poses."""
    model = RobotModel.build()
    rng = np.random.default_rng(1)
    lower, upper = np.asarray(model.lower), np.asarray(model.upper)
    times = []
    for _ in range(repeats):
        q = rng.uniform(lower, upper)
        start = time.thread_time()
        model.in_collision(q)
        times.append(time.thread_time() - start)
    return float(np.median(times)) * 1e6


def request_us(repeats: int = 50) -> float:
    """The fixed cost of a request [us]: the median CPU time of a whole-robot request met at
    its seed (compiling it, one evaluation, the answer) plus hashing it for the random
    generator, which every request that reaches the global phase pays."""
    model = RobotModel.build()
    solver = IKSolver(model, wall_clock_guard=False)
    q = model.q_from_dict(dict(HOME_POSE))
    goals = [
        {"link": link, "position": model.frame_pose(q, link)[0].tolist()}
        for link in FINGERTIP_LINKS
    ]
    request = IKRequest.model_validate({"seed": HOME_POSE, "position_goals": goals})
    solver.solve(request)
    times = []
    for retry in range(repeats):
        start = time.thread_time()
        solver.solve(request)
        request.digest(retry)
        times.append(time.thread_time() - start)
    return float(np.median(times)) * 1e6


def fit(rows: list[dict[str, Any]], fixed_us: float) -> dict[str, float]:
    """The per-evaluation coefficients [us] fitted to ``rows``, the request's own cost
    ``fixed_us`` taken off each solve (non-negative least squares on relative errors)."""
    A = np.array([[r["evaluations"] * f for f in r["features"]] for r in rows])
    b = np.array([max(r["cpu_s"] * 1e6 - fixed_us, 0.0) for r in rows])
    weights = 1.0 / np.maximum(b, 1.0)  # a 2 ms shape counts as much as a 10 ms one
    x, _ = nnls(A * weights[:, None], b * weights)
    names = ("base", "variable", "frame_joint", *cost.GOAL_KINDS)
    return {n: round(float(v), 1) for n, v in zip(names, x, strict=True)}


def main(quick: bool = False) -> int:
    """Measure, fit, print the table and the committed table's CPU time / timeout per shape."""
    fixed = round(request_us(), 1)
    rows = measure(quick)
    table = fit(rows, fixed)
    collision = round(collision_check_us(), 1)
    print("# mtrc/kinematics/cost.py, as measured by `mtrc bench ik-cost`:")
    print("EVALUATION_US = {")
    for name, value in table.items():
        print(f'    "{name}": {value},')
    print("}")
    print(f"REQUEST_US = {fixed}")
    print(f"COLLISION_CHECK_US = {collision}")
    print("\nCPU time / timeout at the committed table (p75 of the repeats; goal <= 1.2):")
    for r in rows:
        ratio = r["cpu_s"] / r["timeout_s"]
        print(f"  {r['shape']:34s} {r['timeout_s'] * 1e3:4.0f} ms  {ratio:5.2f}")
    return 0
