"""The page's scene control on the physics backend, by touch: the operator reads in words
that an object fell off the table, and a finger's tap on Reset scene (another finger holding
the interlock) puts it back; on a backend without a scene the control is not shown."""

from __future__ import annotations

import logging
import math
import tempfile
import threading
import time
from collections.abc import Iterator
from typing import Any

import pytest
import uvicorn
from conftest import SYNERGIES, TOKEN, Served, Tablet, new_tablet
from playwright.sync_api import Browser

from mtrc.config import load_settings
from mtrc.server.app import create_app

TIPPING_MUG: dict[str, Any] = {
    "name": "mug",
    "shape": "mug",
    "size": [0.04, 0.09, 0.006],
    "mass": 0.3,
    "position": [0.55, -1.0],
}
"""A mug standing with its centre on the table's +x edge and its handle beyond it: its weight
is outside the table, so it tips off whenever the scene (re)starts."""
STILL_CUBE: dict[str, Any] = {
    "name": "cube",
    "shape": "box",
    "size": [0.05, 0.05, 0.05],
    "mass": 0.085,
    "position": [-0.12, -1.05],
}
FALLEN = "The mug fell off the table; reset the scene to put it back."


class Falls(logging.Handler):
    """Counts the physics backend's 'fell off the table' log lines, per object."""

    def __init__(self) -> None:
        super().__init__()
        self.count: dict[str, int] = {}

    def emit(self, record: logging.LogRecord) -> None:
        message = record.getMessage()
        if "fell off the table" in message:
            name = message.split("the ", 1)[1].split(" fell", 1)[0]
            self.count[name] = self.count.get(name, 0) + 1


@pytest.fixture(scope="module")
def falls() -> Iterator[Falls]:
    handler = Falls()
    logger = logging.getLogger("mtrc.robot.physics.backend")
    logger.addHandler(handler)
    try:
        yield handler
    finally:
        logger.removeHandler(handler)


@pytest.fixture(scope="module")
def physics_served(falls: Falls) -> Iterator[Served]:
    """``mtrc serve --backend mujoco`` on a free loopback port, with a scene of a cube and a
    mug that tips off the table (no 3D view: it costs CPU and is not tested here)."""
    with tempfile.TemporaryDirectory() as logs:
        overrides: dict[str, Any] = {
            "synergies.directory": SYNERGIES,
            "server.record_dir": logs,
            "server.viewer": False,
            "robot.backend": "mujoco",
            "scene.objects": [STILL_CUBE, TIPPING_MUG],
        }
        app = create_app(load_settings(**overrides), token=TOKEN)
        config = uvicorn.Config(
            app, host="127.0.0.1", port=0, ws_per_message_deflate=False, log_level="warning"
        )
        server = uvicorn.Server(config)
        thread = threading.Thread(target=server.run, daemon=True)
        thread.start()
        for _ in range(600):
            if server.started or not thread.is_alive():
                break
            time.sleep(0.05)
        assert server.started, "the server did not start"
        port = server.servers[0].sockets[0].getsockname()[1]
        try:
            yield Served(port)
        finally:
            server.should_exit = True
            thread.join(timeout=20)


def _physics_tablet(browser: Browser, served: Served) -> Tablet:
    tablet = new_tablet(browser, served.page_url)
    tablet.wait("s.role === 'controller' && s.initialized && s.robot === 'ok'", 60000)
    return tablet


def test_a_fallen_object_is_named_and_reset_by_touch_puts_it_back(
    browser: Browser, physics_served: Served, falls: Falls
) -> None:
    """The mug tips off the table: the page names it in a sentence and the state has it off
    the table; with one finger on the interlock, a tap of another on Reset scene puts it back
    on the table (where it tips off again: the server reports a second fall) while the cube
    stays where it stands; the finger still holds the interlock."""
    tablet = _physics_tablet(browser, physics_served)
    try:
        page = tablet.page
        assert page.get_by_test_id("scene-reset").is_visible()
        tablet.wait("s.scene.objects.some((o) => o.name === 'mug' && !o.on_table)", 30000)
        page.wait_for_function(
            "(f) => document.querySelector('[data-testid=scene-detail]').textContent === f",
            arg=FALLEN,
            timeout=15000,
        )
        assert page.get_by_test_id("scene-detail").is_visible()
        assert falls.count.get("mug") == 1
        cube = next(o for o in tablet.state()["scene"]["objects"] if o["name"] == "cube")
        tablet.hold_interlock()
        tablet.tap("scene-reset")
        deadline = time.monotonic() + 30.0
        while falls.count.get("mug", 0) < 2 and time.monotonic() < deadline:
            page.wait_for_timeout(100)
        assert falls.count.get("mug") == 2, "the reset did not put the mug back on the table"
        page.wait_for_function(
            "(f) => document.querySelector('[data-testid=scene-detail]').textContent === f",
            arg=FALLEN,
            timeout=15000,
        )
        now = next(o for o in tablet.state()["scene"]["objects"] if o["name"] == "cube")
        assert now["on_table"]
        assert math.dist(now["position"], cube["position"]) < 0.002
        assert tablet.finger_holds_interlock()
    finally:
        tablet.up_all()
        tablet.page.context.close()


def test_without_a_scene_there_is_no_reset_control(tablet: Tablet) -> None:
    """On the simulated robot (no physics, ``state.scene`` null) the page shows neither the
    Reset scene button nor a scene sentence."""
    assert tablet.state()["scene"] is None
    assert not tablet.page.get_by_test_id("scene-reset").is_visible()
    assert not tablet.page.get_by_test_id("scene-detail").is_visible()
