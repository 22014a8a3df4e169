"""The synergy screen with the repository's own synergies (synergies/, g1..g9): the page lists
the nine from the welcome, and a finger's tap on g9 (the power grasp) selects it and moves the
hand to its posture, another finger holding the interlock."""

from __future__ import annotations

import tempfile
from collections.abc import Iterator
from typing import Any

import pytest
import uvicorn
from conftest import TOKEN, Served, new_tablet
from playwright.sync_api import Browser
from playwright.sync_api import Error as PlaywrightError
from readiness import uvicorn_thread

from mtrc.config import load_settings
from mtrc.control.synergy import SYNERGY_TITLES
from mtrc.offline.synergy_build import default_directory
from mtrc.server.app import create_app


@pytest.fixture(scope="module")
def served_nine() -> Iterator[Served]:
    """``mtrc serve`` on a free loopback port with the committed synergies (no 3D view)."""
    with tempfile.TemporaryDirectory() as logs:
        overrides: dict[str, Any] = {
            "synergies.directory": default_directory(),
            "server.record_dir": logs,
            "server.viewer": False,
        }
        app = create_app(load_settings(**overrides), token=TOKEN)
        config = uvicorn.Config(
            app, host="127.0.0.1", port=0, ws_per_message_deflate=False, log_level="warning"
        )
        with uvicorn_thread(config) as port:
            yield Served(port)


def test_the_page_lists_g9_and_a_tap_selects_the_power_grasp(
    browser: Browser, served_nine: Served
) -> None:
    """The synergy screen's buttons are g1..g9 in order; with one finger on the interlock, a
    tap of another on g9 marks it and changes the hand's targets."""
    tablet = new_tablet(browser, served_nine.page_url)
    try:
        page = tablet.page
        tablet.wait("s.role === 'controller' && s.initialized", 60000)
        tablet.tap("tab-synergy_absolute", finger=7)
        tablet.wait("s.mode === 'synergy_absolute'")
        buttons = page.locator("[data-testid='synergy-select'] button")
        values = [buttons.nth(i).get_attribute("data-value") for i in range(buttons.count())]
        assert values == list(SYNERGY_TITLES) == [f"g{k}" for k in range(1, 10)]
        tablet.hold_interlock()
        before = tablet.state()["joints"]["target"]
        box = page.locator("[data-testid='synergy-select'] button[data-value='g9']").bounding_box()
        assert box is not None
        for _ in range(3):  # again only if a dropped interlock kept the hand from moving
            tablet.ensure_held()
            tablet.down(5, box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
            tablet.up(5)
            page.wait_for_function(
                "document.querySelector(\"[data-value='g9']\").getAttribute('aria-checked')"
                " === 'true'"
            )
            try:
                page.wait_for_function(
                    "(b) => window.mtrc.state.joints.target"
                    ".some((v, i) => Math.abs(v - b[i]) > 1e-6)",
                    arg=before,
                    timeout=10000,
                )
                break
            except PlaywrightError:
                continue
        else:
            raise AssertionError("selecting g9 never moved the hand")
        assert tablet.finger_holds_interlock()
    finally:
        tablet.page.context.close()
