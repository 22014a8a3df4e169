"""The synergy screens (seed 4.3.2-4.3.4): two fingers set the grasp synergy's amplitudes (hand
targets), three fingers move the palm target (an IK job of the Cartesian arm), absolutely or
relatively. Without synergy data the first ``pointers`` frame of a visit is refused with the
reason; later ones are followed but move nothing."""

from __future__ import annotations

from collections.abc import Sequence

from mtrc.control.synergy_modes import Mode as SynergyKind
from mtrc.errors import RefusedError
from mtrc.server.modes.contract import ControlMode, Controls, Emitted, Robot
from mtrc.server.notices import edge_detail, not_applied
from mtrc.touch.parser import GestureEvent
from mtrc.touch.protocol import PointerEvent

__all__ = ["SynergyMode"]


class SynergyMode(ControlMode):
    """The synergy screen ``name`` in the ``SynergyControl`` mode ``kind``."""

    def __init__(self, controls: Controls, name: str, kind: SynergyKind) -> None:
        self._c = controls
        self._name = name
        self._kind: SynergyKind = kind
        self._warned = False

    def enter(self) -> None:
        self._c.synergy.set_mode(self._kind)
        self._warned = False

    def leave(self) -> None:
        self._c.synergy.reset()

    def pointers(self, events: Sequence[PointerEvent], robot: Robot) -> Emitted:
        """Refuse the visit's first frame when there is no synergy data."""
        if self._c.synergy_problem and not self._warned:
            self._warned = True
            raise RefusedError(self._c.synergy_problem, mode=self._name)
        return Emitted()

    def gestures(self, events: Sequence[GestureEvent], robot: Robot) -> Emitted:
        """Hand targets from two fingers, a palm job from three; a notice when the interlock
        keeps them from the robot, or when the palm target was kept in the safe box."""
        c = self._c
        if c.synergy_problem:
            return Emitted()
        reference = c.arm.reference(robot.state)
        if reference is not None:
            c.synergy.set_palm(reference)
        update = c.synergy.handle_all(list(events))
        out = Emitted(hand=update.hand if robot.accepting else None)
        if update.palm is not None and robot.accepting:
            out.job = c.arm.move_to(update.palm, robot.state)
            edge = edge_detail(update.palm.position, c.safe_box, "the palm target")
            if edge is not None:
                out.notices.append((edge, False))
        elif (update.palm is not None or update.hand is not None) and robot.initialized:
            out.notices.append((not_applied(robot.state.interlock, robot.braking), False))
        return out
