"""The page's screens as control modes (``contract.py``) and the one table of them.

``MODE_TABLE`` maps each screen's name (``mtrc.touch.protocol.MODES``, the page's tabs, in tab
order) to a factory of its ``ControlMode`` from the Runtime's shared ``Controls``. A new mode is
one module with a ``ControlMode`` subclass and one row here (and its name in the wire's ``Mode``,
so that pages may select it).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Final

from mtrc.server.modes.buttons import ButtonsMode
from mtrc.server.modes.contract import ControlMode, Controls, Emitted, Robot
from mtrc.server.modes.fingertips import FingertipMode
from mtrc.server.modes.synergy import SynergyMode

__all__ = ["MODE_TABLE", "ControlMode", "Controls", "Emitted", "ModeFactory", "Robot"]

ModeFactory = Callable[[Controls], ControlMode]

MODE_TABLE: Final[Mapping[str, ModeFactory]] = {
    "synergy_absolute": lambda c: SynergyMode(c, "synergy_absolute", "absolute"),
    "synergy_relative": lambda c: SynergyMode(c, "synergy_relative", "relative"),
    "fingertips": FingertipMode,
    "axes": lambda c: ButtonsMode(),
    "arm": lambda c: ButtonsMode(),
}
"""Every screen of the page, in tab order: its name and how its control is made."""
