"""Once the palm is placed, the fingers are separate problems: one small search per finger.

After the arm's closed form has put a frame exactly on its pose goal (``arm_start``: the palm,
given the wrist joints at their start values), every other goal on a frame the palm carries (a
fingertip) depends only on the variables between the palm and that frame: its finger's
joints. Goals sharing such variables form a *group*; the groups are independent, so each is
solved on its own, a problem of 3-5 variables and one or two goals (``Problem`` with the
group's variables, every other joint held where the start has it), by the same phases as any
request (damped least squares, then the population if it is stuck). Their answers together
meet every goal, the palm's included, and are checked as one point of the whole problem.

Each group gets an equal share of what is left of the request's budget, less one share kept
for the whole problem (in case a group fails: then the whole search goes on from the best
point so far). A group's evaluations are cheaper than the whole problem's: its CPU time is
charged back at the whole problem's rate (``cost``), so the budget stays CPU time.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

from mtrc.kinematics.goals import Array
from mtrc.kinematics.problem import Point, Problem

if TYPE_CHECKING:
    from mtrc.kinematics.model import RobotModel

Search = Callable[[Problem, Array], Point | None]
"""Runs the solver's phases on a problem from a start; the answer or None."""
Make = Callable[[list[int], Problem, int, Array], Problem | None]
"""Builds a group's problem: (its goals' indices, the whole problem, its budget, the start q)."""


def groups(model: RobotModel, problem: Problem, carrier: int) -> list[list[int]] | None:
    """The goals (indices into ``problem.goal_frames``) split into independent groups by the
    variables between the frame ``carrier`` and each goal's frame; None if a goal other than
    ``carrier``'s is not carried by it or moves no variable of its own."""
    pm = model.pin_model
    below = set(pm.supports[pm.frames[carrier].parentJoint])
    variables = {int(i) for i in problem.variables.index}
    joint_of = {pm.idx_qs[j]: j for j in range(1, pm.njoints)}
    owned: list[tuple[int, set[int]]] = []
    for k, (_, frame) in enumerate(problem.goal_frames):
        if frame == carrier:
            continue
        chain = set(pm.supports[pm.frames[frame].parentJoint])
        if not below <= chain:
            return None
        own = {q for q in variables if joint_of.get(q) in chain - below}
        if not own:
            return None
        owned.append((k, own))
    merged: list[tuple[list[int], set[int]]] = []
    for k, own in owned:
        joined = [g for g in merged if g[1] & own]
        goals, joints = [k], set(own)
        for g in joined:
            goals += g[0]
            joints |= g[1]
            merged.remove(g)
        merged.append((sorted(goals), joints))
    return [goals for goals, _ in merged] or None


def solve_groups(
    problem: Problem,
    point: Point,
    split: list[list[int]],
    make: Make,
    search: Search,
) -> Point | None:
    """Solve each group of ``split`` from ``point`` and return the whole problem's point with
    every group's answer in place (evaluated), or None if a group found no answer within
    tolerance or could not be built."""
    x = point.x.copy()
    shares = len(split) + 1
    position = {int(i): k for k, i in enumerate(problem.variables.index)}
    for goals in split:
        left = problem.budget - problem.evaluations
        sub = make(goals, problem, left // shares, problem.to_q(x))
        shares -= 1
        if sub is None:
            return None
        answer = search(sub, sub.q_base[sub.variables.index])
        rate = sub.evaluation_us / max(problem.evaluation_us, 1e-9)
        problem.charge(math.ceil(sub.evaluations * rate - 1e-9))
        if sub.guard_fired:
            problem.guard_fired = True
        if answer is None:
            return None
        for k, i in enumerate(sub.variables.index):
            x[position[int(i)]] = answer.x[k]
    return problem.evaluate(x)
