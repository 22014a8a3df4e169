"""What the solver's work costs in CPU time: the calibration that turns ``timeout`` into a budget.

A request's ``timeout`` x ``attempts`` buys a whole number of *evaluations* (``Problem``'s unit
of work: forward kinematics and Jacobians of the goal frames, the residuals, and the damped
least-squares step or population bookkeeping that follows each). What one evaluation costs
depends on the request's structure, not on the machine's load, so the budget is computed from
the structure alone and the answer stays the same bit for bit for the same request:

    cost [us] = base + variable * n + frame_joint * J + sum over goals of goal[kind]

with ``n`` the moving variables, ``J`` the joints the kinematics pass walks (the support chain
of every goal frame, or every joint of the model when one all-joint Jacobian pass serves three
frames or more), and ``kind`` one of ``position``, ``orientation``, ``pose``, ``direction``.
A request also pays ``REQUEST_US`` once (compiling it, the answer's errors), and a collision
check ``COLLISION_CHECK_US``. Then

    budget = max(1, floor((timeout x attempts - SAFETY x REQUEST_US) / (SAFETY x cost)))

evaluations (``SAFETY``: a margin over the fitted costs), so that the CPU time of a solve that
spends its whole budget (a failure) stays near ``timeout`` x ``attempts``. ``mtrc bench
ik-cost`` measures the coefficients on this robot (requests of every shape, run until their
budget is spent, CPU time of the solving thread) and prints this table; the committed values
are what it printed (see the README for the machine). The chain length (``frame_joint``) came
out at 0: pinocchio's kinematics pass is a small part of an evaluation, the Python around the
damped least-squares step the larger.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Final

EVALUATION_US: Final[Mapping[str, float]] = {
    "base": 132.9,
    "variable": 1.2,
    "frame_joint": 0.0,
    "position": 18.1,
    "orientation": 54.9,
    "pose": 72.1,
    "direction": 77.7,
}
"""The cost of one evaluation [us]: ``base``, per ``variable``, per ``frame_joint`` walked, and
per goal of each kind (``mtrc bench ik-cost`` prints this table)."""
REQUEST_US: Final = 441.8
"""The fixed cost of one request [us]: compiling it and the answer's errors."""
COLLISION_CHECK_US: Final = 256.0
CLOSED_FORM_US: Final = 600.0
"""The cost of the arm's closed form (``arm_start``: every branch on its arm-angle grids) [us]."""
"""The cost of one collision check of every arm, hand and table shape pair [us]."""
SAFETY: Final = 1.2
"""Every cost above is charged this many times over: the table is fitted to the 75th percentile
of CPU times measured on a loaded 2-core machine, where the same solve varies by +-30 %; the
margin keeps the 99th percentile of a failure's CPU time near ``timeout``."""
GOAL_KINDS: Final = ("position", "orientation", "pose", "direction")


def evaluation_us(n_variables: int, frame_joints: int, goal_kinds: Sequence[str]) -> float:
    """The cost of one evaluation [us] of a problem of this structure (``EVALUATION_US``).

    Args:
        n_variables: the moving variables.
        frame_joints: the joints the kinematics pass walks per evaluation.
        goal_kinds: each primary goal's kind (``GOAL_KINDS``).
    """
    table = EVALUATION_US
    cost = table["base"] + table["variable"] * n_variables + table["frame_joint"] * frame_joints
    return SAFETY * (cost + sum(table[kind] for kind in goal_kinds))


def evaluation_budget(timeout: float, attempts: int, cost_us: float) -> int:
    """The evaluations a request may spend: ``timeout`` [s] x ``attempts`` of CPU time, less
    ``REQUEST_US``, at ``cost_us`` per evaluation (at least one)."""
    available = timeout * attempts * 1e6 - SAFETY * REQUEST_US
    return max(1, math.floor(available / cost_us + 1e-9))


def collision_check_evaluations(cost_us: float) -> int:
    """A collision check's cost in evaluations of ``cost_us`` each (at least one)."""
    return max(1, math.ceil(SAFETY * COLLISION_CHECK_US / cost_us - 1e-9))


def closed_form_evaluations(cost_us: float) -> int:
    """The arm's closed form's cost in evaluations of ``cost_us`` each (at least one)."""
    return max(1, math.ceil(SAFETY * CLOSED_FORM_US / cost_us - 1e-9))
