"""The ``ControlMode`` contract: what a screen's control consumes, what it emits, how it starts
and stops. The Runtime dispatches every screen through it (``mtrc.server.modes.MODE_TABLE``).

A mode consumes the touch area's input in two forms, and may ignore either:

- ``pointers``: the raw pointer events of one ``pointers`` frame [CSS px], before the gesture
  parser sees them; raising an ``MtrcError`` here refuses the frame (nothing is taken);
- ``gestures``: the gesture parser's events (add, change, remove), from ``pointers`` frames,
  from the end of a settle lock (``Runtime.poll``) and from a new touch geometry (``hello``).

It also hears of a moved fingertip plane (``plane_moved``) and reports the plane it shows
(``plane``, for ``state.plane``). Each call gets a ``Robot``: what the robot measures and is
asked to do, and whether it takes targets now; each returns an ``Emitted``: hand joint targets,
an IK job, notices. The Runtime applies it: the targets to the AxisManager, the job to the IK
mailbox, the notices to ``state.notice``. A mode emits targets and jobs only while
``robot.accepting``; the controls it wraps stay pure.

``enter`` runs when the screen becomes the active one, ``leave`` when another one does (every
pointer has been lifted: the parser starts afresh either way).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from mtrc.control.arm import CartesianArm
from mtrc.control.fingertips import FingertipControl
from mtrc.control.goal_tracker import IKJob, RobotState
from mtrc.control.mapping import Box
from mtrc.control.synergy_modes import SynergyControl
from mtrc.touch.parser import GestureEvent
from mtrc.touch.protocol import PointerEvent

__all__ = ["ControlMode", "Controls", "Emitted", "Robot"]


@dataclass(frozen=True)
class Robot:
    """What a mode sees of the robot when it handles input.

    Attributes:
        state: measured joint values and targets [rad] and the interlock.
        accepting: the robot takes targets now (initialised, interlock held, not braking).
        initialized: the AxisManager has its first joint states.
        braking: a braking stop is under way (no targets are taken until it stands still).
    """

    state: RobotState
    accepting: bool
    initialized: bool
    braking: bool = False


@dataclass
class Emitted:
    """What a mode gives back for the Runtime to apply (empty: nothing).

    Attributes:
        hand: hand joint targets [rad] by name.
        job: an IK job for the IK mailbox (the arm's or the fingertips').
        notices: sentences for ``state.notice``, each with its ``repeat`` flag
            (``Notices.post``).
    """

    hand: Mapping[str, float] | None = None
    job: IKJob | None = None
    notices: list[tuple[str, bool]] = field(default_factory=list)


@dataclass(frozen=True)
class Controls:
    """The controls the Runtime owns and the modes share (one of each per Runtime).

    Attributes:
        synergy: the synergy screens' control.
        synergy_problem: why there is no synergy data (a sentence), None when it loaded.
        arm: the Cartesian arm (palm target and its IK jobs).
        fingertips: the direct fingertip mapping.
        safe_box: the palm's safe box [m, world].
    """

    synergy: SynergyControl
    synergy_problem: str | None
    arm: CartesianArm
    fingertips: FingertipControl
    safe_box: Box


class ControlMode:
    """One screen's control; every hook does nothing unless a mode overrides it."""

    def enter(self) -> None:
        """The screen became the active one."""

    def leave(self) -> None:
        """Another screen became the active one."""

    def pointers(self, events: Sequence[PointerEvent], robot: Robot) -> Emitted:
        """A ``pointers`` frame's raw events, before the parser (raise to refuse the frame)."""
        return Emitted()

    def gestures(self, events: Sequence[GestureEvent], robot: Robot) -> Emitted:
        """The gesture parser's events (never empty)."""
        return Emitted()

    def plane_moved(self, robot: Robot) -> Emitted:
        """The fingertip plane moved (``plane`` message)."""
        return Emitted()

    def plane(self) -> list[list[float]] | None:
        """The plane this screen maps the touch area to (corners [m, world]), or None."""
        return None
