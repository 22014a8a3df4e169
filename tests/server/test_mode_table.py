"""The control modes: every screen of the page is a row of ``MODE_TABLE``, and a new mode is one
``ControlMode`` class plus one row, with nothing else of the Runtime changed."""

from __future__ import annotations

import json
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import pytest

from mtrc.clock import VirtualClock
from mtrc.config import load_settings
from mtrc.kinematics.description import HOME_PALM_POSITION
from mtrc.kinematics.model import RobotModel
from mtrc.server.modes import MODE_TABLE, ControlMode, Controls, Emitted, Robot
from mtrc.server.runtime import Runtime
from mtrc.touch.parser import GestureEvent
from mtrc.touch.protocol import MODES, ModeMessage, parse_client_message

SYNERGIES = Path(__file__).resolve().parents[1] / "logs" / "synergies"
HELLO = {"width": 2048, "height": 1536, "px_per_mm": 264 / 25.4, "dpr": 1}


class TapHome(ControlMode):
    """The example: a one-finger tap on the touch area sends the palm home."""

    def __init__(self, controls: Controls) -> None:
        self.arm = controls.arm

    def gestures(self, events: Sequence[GestureEvent], robot: Robot) -> Emitted:
        lifted = [e for e in events if e.kind == "remove" and len(e.gesture.pointers) == 1]
        if lifted and robot.accepting:
            return Emitted(job=self.arm.go_home(robot.state))
        return Emitted()


class Page:
    """A controller on a Runtime with ``modes`` on a virtual clock, heartbeats included."""

    def __init__(self, model: RobotModel, modes: Any = None) -> None:
        settings = load_settings(**{"synergies.directory": SYNERGIES})
        self.clock = VirtualClock(0.0)
        self.runtime = Runtime(settings, self.clock, ik_inline=True, model=model, modes=modes)
        self.runtime.start()
        self.send("hello", **HELLO)
        self.wait(0.3)  # the simulated robot's first samples: initialised

    def send(self, kind: str, **fields: Any) -> None:
        now = self.clock.now()
        message = parse_client_message(json.dumps({"type": kind, "t": now * 1000, **fields}))
        self.handle(message)

    def handle(self, message: Any) -> None:
        self.runtime.poll(self.clock.now())
        self.runtime.handle(message, self.clock.now())

    def wait(self, seconds: float) -> None:
        end = self.clock.now() + seconds
        while self.clock.now() < end:
            self.clock.set(min(end, self.clock.now() + 0.05, self.runtime.next_due()))
            self.runtime.poll(self.clock.now())
            if self.runtime.interlock:
                self.send("heartbeat")

    def tap(self) -> None:
        self.send("pointers", events=[{"id": 1, "phase": "down", "x": 900, "y": 700}])
        self.wait(0.1)
        self.send("pointers", events=[{"id": 1, "phase": "up", "x": 900, "y": 700}])

    def palm(self) -> list[float] | None:
        palm: list[float] | None = self.runtime.state()["palm"]
        return palm


@pytest.fixture
def tap_home(model: RobotModel) -> Iterator[Page]:
    page = Page(model, modes={**MODE_TABLE, "tap_home": TapHome})
    yield page
    page.runtime.close()


def test_every_screen_of_the_page_is_a_row_of_the_table(model: RobotModel) -> None:
    """The table holds the wire's five screens in tab order, and ``welcome`` lists them."""
    assert tuple(MODE_TABLE) == MODES
    page = Page(model)
    try:
        assert page.runtime.welcome()["modes"] == list(MODES)
    finally:
        page.runtime.close()


def test_a_new_mode_is_one_class_and_one_table_row(tap_home: Page) -> None:
    """With the example's row added, its screen is selectable, its tap sends a palm that the
    arm tele-op moved away back home, and the arm screen's touch area still moves nothing."""
    page = tap_home
    page.send("mode", mode="arm")
    page.send("interlock", engaged=True)
    page.send("arm", step=[0.02, 0.0, -0.02])
    page.wait(2.0)
    moved = page.palm()
    assert moved is not None and moved != list(HOME_PALM_POSITION)
    page.tap()  # on the arm screen: nothing
    assert page.palm() == moved
    page.handle(ModeMessage.model_construct(type="mode", t=0.0, mode="tap_home"))
    assert page.runtime.state()["mode"] == "tap_home"
    assert page.runtime.welcome()["modes"] == [*MODES, "tap_home"]
    page.tap()
    assert page.palm() == list(HOME_PALM_POSITION)
    page.wait(6.0)
    reached = page.runtime.model.frame_pose(
        page.runtime.model.q_from_dict(dict(zip(*_measured(page), strict=True))), "palm"
    )[0]
    assert max(abs(a - b) for a, b in zip(reached, HOME_PALM_POSITION, strict=True)) < 0.001


def _measured(page: Page) -> tuple[list[str], list[float]]:
    joints = page.runtime.state()["joints"]
    return joints["names"], joints["measured"]
