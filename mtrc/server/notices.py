"""Sentences for the operator: IK outcomes (``state.ik.detail``) and the Runtime's notices
(``state.notice``), so that every non-movement of the robot has words on the page.

- ``ik_detail(code, owner, max_jump_deg)``: what an IK error code means for the arm or the
  fingertip mapping, and what to do (docs/protocol.md ``state.ik``); None for success.
- ``clip_detail(wanted, got, box)``: a palm target or fingertip plane that was kept inside the
  safe box, in words naming the side; None when nothing was clipped.
- ``Notices``: the latest notice, ``{"n", "detail", "cause"}`` in ``state.notice``; ``n``
  counts the notices posted so far, so a page shows each one once (a repeat of the same
  sentence in a run, e.g. every frame of a gesture, is not counted again); ``cause``
  (``cause_of``) says why, so a page need not read the sentence.

Positions in metres, world frame (x right seen from in front of the robot, y away, z up).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Final

from mtrc.control.goal_tracker import REJECTED_CHECK, REJECTED_JUMP
from mtrc.kinematics.request import IKErrorCode
from mtrc.touch.server_messages import NoticeCause

CLIP_EPS: Final = 1e-9
"""A coordinate moved by more than this [m] by the clipping counts as clipped."""

NOT_APPLIED: Final = (
    "the interlock is off: the robot does not follow your fingers. Hold the round button with "
    "one finger while the others move"
)
"""The notice of gestures that were followed but not applied (the interlock is off)."""

BRAKING: Final = (
    "the robot is braking to a stop: it does not follow your fingers until it stands still, "
    "then it takes your next move"
)
"""The notice of gestures that were followed but not applied (a braking stop is under way)."""


def not_applied(interlock: bool, braking: bool) -> str:
    """Why the fingers' latest move was followed but not applied: the interlock is off (not
    ``interlock``), else a braking stop is under way (``braking``)."""
    return BRAKING if interlock and braking else NOT_APPLIED


def cause_of(detail: str) -> NoticeCause:
    """Why the notice ``detail`` was posted: the two not-applied sentences name their cause,
    every other notice is a target or the plane kept inside the safe box."""
    if detail == NOT_APPLIED:
        return "interlock_off"
    if detail == BRAKING:
        return "braking"
    return "safe_box"


_SIDES: Final = (("left", "right"), ("near", "far"), ("bottom", "top"))
"""The safe box's sides per axis: (low, high)."""

_AXES: Final = ("x", "y", "z")


def ik_detail(code: int, owner: str, max_jump_deg: float = 15.0) -> str | None:
    """The sentence for an IK answer with ``code`` to the ``owner``'s job (``arm`` for the palm
    target, else the fingertip mapping); None for success."""
    arm = owner == "arm"
    what = "the palm target" if arm else "the fingertip goals"
    who = "the arm" if arm else "the hand"
    if code == IKErrorCode.SUCCESS:
        return None
    if code == IKErrorCode.NO_SOLUTION:
        if arm:
            return "the arm cannot reach that palm target: the arm stays. Move the target back"
        return (
            "the hand cannot reach every fingertip goal: it holds its last fit. Bring the "
            "fingers closer together or move the plane"
        )
    if code == IKErrorCode.COLLISION:
        return (
            f"every way to reach {what} would hit the robot itself or the table: {who} stays. "
            "Move the target away from the table"
        )
    if code == IKErrorCode.STALLED:
        return (
            "the motion planner did not answer in time (the computer is overloaded, or its "
            f"worker hung and is being restarted): {who} holds. Try again"
        )
    if code == REJECTED_JUMP:
        return (
            f"reaching {what} would swing an arm joint more than {max_jump_deg:g} degrees at "
            f"once: refused, {who} stays. Move in smaller steps, or press Home"
        )
    if code == REJECTED_CHECK and arm:
        return (
            "the best answer for that palm target missed the arm's checks: the arm stays. "
            "Move the target back towards the middle of the safe box"
        )
    if code == REJECTED_CHECK:
        return (
            "the best fit for the fingertips was not good enough (too far off, the palm tilted "
            "or outside the safe box): the hand holds. Place the fingers like a hand's"
        )
    return f"the motion planner failed (code {code}): {who} holds"


def clip_detail(
    wanted: Sequence[float],
    got: Sequence[float],
    box: Sequence[Sequence[float]] | None,
    what: str,
) -> str | None:
    """``what`` (e.g. "the palm target") was kept inside ``box`` [m]: the sentence naming the
    sides it stopped at (with the bound's value when ``box`` is given), or None if ``got``
    equals ``wanted``."""
    sides = []
    for axis in range(3):
        if abs(float(wanted[axis]) - float(got[axis])) <= CLIP_EPS:
            continue
        high = float(wanted[axis]) > float(got[axis])
        side = _SIDES[axis][1 if high else 0]
        if box is None:
            sides.append(f"the {side}")
        else:
            bound = float(box[axis][1] if high else box[axis][0])
            sides.append(f"the {side} ({_AXES[axis]} = {100 * bound:.1f} cm)")
    if not sides:
        return None
    return f"{what} stops at the safe box's edge: {' and '.join(sides)}; it goes no further"


def edge_detail(got: Sequence[float], box: Sequence[Sequence[float]], what: str) -> str | None:
    """``what`` lies on a side of ``box`` [m] (a gesture pushed it there): the sentence, or
    None when it is inside."""
    wanted = list(map(float, got))
    for axis in range(3):
        low, high = float(box[axis][0]), float(box[axis][1])
        if abs(wanted[axis] - high) <= CLIP_EPS:
            wanted[axis] += 1.0
        elif abs(wanted[axis] - low) <= CLIP_EPS:
            wanted[axis] -= 1.0
    return clip_detail(wanted, got, box, what)


class Notices:
    """The latest notice for ``state.notice``."""

    def __init__(self) -> None:
        self.n = 0
        self.detail: str | None = None
        self._run: str | None = None

    def post(self, detail: str, *, repeat: bool = True) -> None:
        """A new notice. ``repeat=False`` (continuous sources, such as a gesture's frames):
        the same sentence again in a run counts once."""
        if not repeat and detail == self._run:
            return
        self.n += 1
        self.detail = detail
        self._run = detail

    def end_run(self) -> None:
        """The next ``post`` counts even if it repeats the last sentence."""
        self._run = None

    def record(self) -> dict[str, Any] | None:
        """``{"n", "detail", "cause"}`` or None before the first notice."""
        if self.detail is None:
            return None
        return {"n": self.n, "detail": self.detail, "cause": cause_of(self.detail)}
