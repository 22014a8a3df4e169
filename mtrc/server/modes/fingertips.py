"""The fingertip screen (seed 4.4, 5.6): up to five fingers are the robot's fingertips on a
plane above the table; every change of them is an IK job of the fingertip mapping. Entering and
leaving the screen drops the fingertip goals and the palm target."""

from __future__ import annotations

from collections.abc import Sequence

from mtrc.server.modes.contract import ControlMode, Controls, Emitted, Robot
from mtrc.server.notices import not_applied
from mtrc.touch.protocol import PointerEvent

__all__ = ["FingertipMode"]


class FingertipMode(ControlMode):
    """Raw pointer events to fingertip goals."""

    def __init__(self, controls: Controls) -> None:
        self._c = controls

    def enter(self) -> None:
        self._drop()

    def leave(self) -> None:
        self._drop()

    def pointers(self, events: Sequence[PointerEvent], robot: Robot) -> Emitted:
        """A new fingertip goal when the fingers moved (a notice instead while the robot takes
        no targets)."""
        moved = self._c.fingertips.feed(events)
        if moved and robot.accepting:
            return Emitted(job=self._c.fingertips.new_goal(robot.state))
        if moved and robot.initialized:
            return Emitted(notices=[(not_applied(robot.state.interlock, robot.braking), False)])
        return Emitted()

    def plane_moved(self, robot: Robot) -> Emitted:
        """The fingertips in use follow the moved plane."""
        return Emitted(job=self._c.fingertips.new_goal(robot.state))

    def plane(self) -> list[list[float]] | None:
        """Where the touch area's corners map [m, world], clockwise from top-left."""
        fingertips = self._c.fingertips
        screen = fingertips.screen
        corners = (
            (0.0, 0.0),
            (screen.width, 0.0),
            (screen.width, screen.height),
            (0.0, screen.height),
        )
        return [list(fingertips.world(x, y)) for x, y in corners]

    def _drop(self) -> None:
        self._c.fingertips.cancel()
        self._c.fingertips.clear()
        self._c.arm.cancel()
