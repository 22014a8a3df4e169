"""GoalTracker: goal ids, legs, retries, arrival and cancelling shared by the IK-driven
controls (the Cartesian arm, ``mtrc.control.arm``, and the fingertip mapping,
``mtrc.control.fingertips``); the jobs they post to the IK mailbox (``mtrc.server.ik_worker``).
See docs/architecture.md "Seed semantics kept".

Pure logic, no clock and no I/O: the Runtime passes the robot's state in (``RobotState``: joint
values [rad] in ``mtrc.names.ALL_JOINTS`` order), posts the ``IKJob``s returned here to its IK
mailbox, and hands the answers back to ``judge``, which says which joint targets to apply.

Checks and retries (``judge``): an answer is accepted when the solver reports success (within
tolerance, collision-free: ``avoid_collisions``) and no arm joint moves more than
``arm.max_jump_deg`` (15 deg) from its measured value; the home goal skips the jump check while
the interlock is held. A rejected answer is retried with the next retry number (1 ..
``arm.ik_retries``; the solver starts elsewhere for each), each retry on a leg half as long as the
one before (below), after which the goal is given up until a new one comes.

Legs (an extension of the seed, which asked for the goal itself and so never moved towards a
goal more than 15 degrees away): the arm approaches a goal in legs of at most ``MAX_LEG_M``
(2 cm) and ``MAX_LEG_YAW`` (5 deg) from the palm pose of the current targets, each checked like
any answer. A leg (the first one too) is asked for only once the measured arm is within
``ARRIVED_RAD`` (0.5 deg) of its targets on every arm joint (``poll``), so that the answer stays
within 15 degrees of the measured arm and each leg starts nearly at rest (straight palm paths).
The home goal is one leg, asked for at once.

Goal ids: every new goal gets the next id; an answer to an older goal is still judged and
applied if it passes (with goals replacing each other faster than the solver answers, waiting
for the latest would never move the robot), but never retried. ``cancel`` (stop, interlock
released) discards every answer to the goals before it.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Final, Literal

import numpy as np
import numpy.typing as npt

from mtrc.control.mapping import PalmTarget
from mtrc.kinematics.request import (
    IKRequest,
    IKResponse,
    SecondaryGoalSpec,
)
from mtrc.names import ALL_JOINTS, ARM_JOINTS

FloatArray = npt.NDArray[np.float64]


REJECTED_JUMP: Final = 10
"""``ik.error_code`` of an answer the solver found but that moved an arm joint too far."""
REJECTED_CHECK: Final = 11
"""``ik.error_code`` of an approximate answer that missed a check of the control (fingertips:
position error, palm tilt or palm outside the safe box)."""

MAX_LEG_M: Final = 0.02
"""Longest palm move of one leg [m]."""
MAX_LEG_YAW: Final = math.radians(5.0)
"""Largest yaw change of one leg [rad]."""
ARRIVED_RAD: Final = math.radians(0.5)
"""A leg is asked for once every arm joint is this close to its target [rad]: nearly at rest,
so the motion generator starts each leg from (almost) rest and moves the joints on a straight
line in joint space (phase synchronised): the palm stays within millimetres of its straight
path (a leg taken over while moving fast bends it by centimetres)."""
NO_PROGRESS_RAD: Final = 1e-6
"""A leg whose answer moves no joint further than this from its targets ends the goal [rad]."""
MINIMAL_DISPLACEMENT: Final = SecondaryGoalSpec(weight=0.01)
"""Prefer answers near the seed (seed 6.1: it keeps the arm from jumping between solutions)."""
JUMP_WINDOW: Final = 0.9
"""A leg's IK searches only arm configurations within this fraction of ``arm.max_jump_deg``
of the measured arm (``IKJob.limits``): the global phase would otherwise often return a
branch flip that the jump check then rejects, and the approach would stall."""
_ARM_INDEX: Final = np.arange(len(ARM_JOINTS))


# --------------------------------------------------------------------------------------------
# Jobs for the IK mailbox (``mtrc.server.ik_worker``)

Owner = Literal["arm", "fingertips"]
"""Which control a job belongs to; its answer goes back there."""


@dataclass(frozen=True, eq=False)
class IKJob:
    """One request to solve.

    Attributes:
        owner: the control that posted it.
        goal_id: the owner's goal counter; an answer to an older goal is stale.
        retry: the solver's retry number (0 first, 1..N for retries: a new start each).
        request: the IK request.
        limits: narrower limits for this job's answer ({joint: (lower, upper)} [rad]; the
            solver's ``limits``): the arm joints within ``JUMP_WINDOW`` of the jump limit
            around the measured arm, or None (the home move).
    """

    owner: Owner
    goal_id: int
    retry: int
    request: IKRequest
    limits: Mapping[str, tuple[float, float]] | None = None


@dataclass(frozen=True, eq=False)
class IKAnswer:
    """The solver's answer to ``job``."""

    job: IKJob
    response: IKResponse


def leg_towards(start: PalmTarget, goal: PalmTarget, fraction: float) -> tuple[PalmTarget, bool]:
    """The palm pose one leg from ``start`` towards ``goal`` (at most ``MAX_LEG_M`` and
    ``MAX_LEG_YAW``, times ``fraction``), and whether it is ``goal`` itself."""
    d = np.subtract(goal.position, start.position)
    distance = float(np.linalg.norm(d))
    turn = goal.yaw - start.yaw
    scale = 1.0
    if distance > MAX_LEG_M:
        scale = min(scale, MAX_LEG_M / distance)
    if abs(turn) > MAX_LEG_YAW:
        scale = min(scale, MAX_LEG_YAW / abs(turn))
    scale *= fraction
    if scale >= 1.0:
        return goal, True
    p = np.asarray(start.position) + scale * d
    return PalmTarget(float(p[0]), float(p[1]), float(p[2]), start.yaw + scale * turn), False


# --------------------------------------------------------------------------------------------
# The robot's state as the controls see it


@dataclass(frozen=True)
class RobotState:
    """Joint values [rad] in ``ALL_JOINTS`` order, and whether the interlock is held.

    Attributes:
        measured: the latest measured values (NaN: not measured yet).
        targets: the AxisManager's targets (where the robot is heading).
        interlock: the effective interlock.
    """

    measured: FloatArray
    targets: FloatArray
    interlock: bool

    @property
    def known(self) -> bool:
        """Every joint measured and targeted (the AxisManager is initialised)."""
        return bool(np.isfinite(self.measured).all() and np.isfinite(self.targets).all())

    def seed(self) -> dict[str, float]:
        """The IK seed: every joint's target [rad] by name."""
        return dict(zip(ALL_JOINTS, self.targets.tolist(), strict=True))


@dataclass(frozen=True)
class Decision:
    """What ``judge`` concluded about one answer.

    Attributes:
        targets: joint targets [rad] to apply, or None.
        job: the next job to post (a retry), or None.
        status: the ``ik`` status to show (``{ok, ms, error_code}``), or None for an answer
            that was discarded unseen (a goal before ``cancel``).
    """

    targets: dict[str, float] | None = None
    job: IKJob | None = None
    status: dict[str, object] | None = None


def arm_jump(solution: Mapping[str, float], measured: FloatArray) -> float:
    """The largest change of an arm joint from ``measured`` to ``solution`` [rad]; inf if an
    arm joint is not measured."""
    values = np.array([solution[name] for name in ARM_JOINTS])
    jump = np.abs(values - measured[_ARM_INDEX])
    return float(jump.max()) if np.all(np.isfinite(jump)) else math.inf


# --------------------------------------------------------------------------------------------
# Goal tracking shared by the arm and the fingertip mapping


class GoalTracker(ABC):
    """Goal ids, legs, retries, arrival and cancelling for one IK-driven control.

    Subclasses say how a goal becomes a request for a leg (``_request``) and what an answer
    must pass beyond the solver's success (``_check``).

    Args:
        owner: the ``IKJob.owner`` of this control's jobs.
        retries: retries of a rejected answer before the goal is given up.
        max_jump: the largest accepted arm joint change from the measured state [rad].
    """

    def __init__(self, owner: Owner, retries: int, max_jump: float) -> None:
        self.owner: Owner = owner
        self.retries = int(retries)
        self.max_jump = float(max_jump)
        self._goal_id = 0
        self._valid_from = 1
        self._active = False
        self._full = False
        self._waiting = False
        self._last_job: IKJob | None = None

    # -- to be provided --------------------------------------------------------------------------

    @abstractmethod
    def _request(self, state: RobotState, fraction: float) -> tuple[IKRequest, bool] | None:
        """The request for the next leg, ``fraction`` (0 < f <= 1) of the longest allowed,
        and whether it reaches the goal; None if there is nothing to ask."""

    @abstractmethod
    def _check(self, response: IKResponse, state: RobotState) -> int:
        """0 if an answer the solver calls usable passes this control's checks, else the
        ``ik.error_code`` to report."""

    def _skips_jump_check(self, state: RobotState) -> bool:
        """Whether the current goal may move joints further than ``max_jump``."""
        return False

    def _usable(self, response: IKResponse) -> bool:
        """Whether the solver's answer is worth checking (default: it succeeded)."""
        return response.ok

    def _joints(self) -> Sequence[str]:
        """The joints whose solution values become targets."""
        return ARM_JOINTS

    def _waits_for_arrival(self) -> bool:
        """Whether a leg is asked for only once the arm is near its targets."""
        return True

    # -- the loop ----------------------------------------------------------------------------

    @property
    def busy(self) -> bool:
        """True while a goal is being worked on (not reached, not given up)."""
        return self._active

    @property
    def due(self) -> bool:
        """True while a leg waits to be asked for (``poll``)."""
        return self._active and self._waiting

    def _new_goal(self, state: RobotState) -> IKJob | None:
        """Start on a new goal: the first leg's job, or None if nothing can be asked now (it
        is asked for by ``poll`` once the arm is near its targets)."""
        self._goal_id += 1
        self._active = True
        self._waiting = True
        self._last_job = None
        return self.poll(state)

    def _leg(self, state: RobotState, retry: int) -> IKJob | None:
        fraction = 0.5**retry
        made = self._request(state, fraction) if state.known else None
        if made is None:
            self._active = False
            return None
        request, full = made
        self._full = full
        job = IKJob(self.owner, self._goal_id, retry, request, self._limits(state))
        self._last_job = job
        return job

    def _limits(self, state: RobotState) -> dict[str, tuple[float, float]] | None:
        """The arm joints' window for a leg's answer: ``JUMP_WINDOW`` x the jump limit around
        the measured arm [rad] (the arm moves a little more before the answer is judged), or
        None where the jump check is skipped (the home move while the interlock is held)."""
        if state.interlock and self._skips_jump_check(state):
            return None
        reach = JUMP_WINDOW * self.max_jump
        measured = state.measured[_ARM_INDEX].tolist()
        return {name: (q - reach, q + reach) for name, q in zip(ARM_JOINTS, measured, strict=True)}

    def poll(self, state: RobotState) -> IKJob | None:
        """The next leg's job when one is due and every arm joint is within ``ARRIVED_RAD``
        of its target (the answer is judged against the measured arm), else None."""
        if not self._active or not self._waiting or not state.known:
            return None
        if self._waits_for_arrival():
            distance = np.abs(state.measured[_ARM_INDEX] - state.targets[_ARM_INDEX])
            if float(distance.max()) > ARRIVED_RAD:
                return None
        self._waiting = False
        return self._leg(state, retry=0)

    def cancel(self) -> None:
        """Drop the goal; answers to it (and to every earlier goal) are discarded."""
        self._active = False
        self._waiting = False
        self._valid_from = self._goal_id + 1

    def _advance(self, solution: Mapping[str, float], state: RobotState) -> None:
        """After an accepted leg: done if it was the goal or made no progress, else the next
        leg is due once the arm has arrived."""
        accepted = np.array([solution[name] for name in ALL_JOINTS], dtype=np.float64)
        moved = [ALL_JOINTS.index(name) for name in self._joints()]
        progress = float(np.max(np.abs(accepted[moved] - state.targets[moved])))
        if self._full or progress < NO_PROGRESS_RAD:
            self._active = False
        else:
            self._waiting = True

    def judge(self, answer: IKAnswer, state: RobotState) -> Decision:
        """Accept, retry or give up on an answer to one of this control's jobs."""
        job, response = answer.job, answer.response
        if job.goal_id < self._valid_from:
            return Decision()
        current = self._active and job is self._last_job
        code = int(response.error_code)
        if self._usable(response):
            code = self._check(response, state)
            checked = not (state.interlock and self._skips_jump_check(state))
            if (
                code == 0
                and checked
                and arm_jump(response.solution, state.measured) > self.max_jump
            ):
                code = REJECTED_JUMP
        status: dict[str, object] = {"ok": code == 0, "ms": response.ms, "error_code": code}
        if code == 0:
            targets = {name: response.solution[name] for name in self._joints()}
            if current:
                self._advance(response.solution, state)
            return Decision(targets=targets, status=status)
        if current and job.retry < self.retries:
            return Decision(job=self._leg(state, job.retry + 1), status=status)
        if current:
            self._active = False
        return Decision(status=status)
