"""The button screens (axes, arm): their controls are buttons with messages of their own
(``axis``, ``stop``, ``all_zero``, ``arm``), so fingers on the touch area move nothing here;
their gestures still show in ``state.gestures``."""

from __future__ import annotations

from mtrc.server.modes.contract import ControlMode

__all__ = ["ButtonsMode"]


class ButtonsMode(ControlMode):
    """A screen whose touch area moves nothing (every hook of ``ControlMode`` as it is)."""
