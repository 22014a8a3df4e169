"""The page's layout at tablet and phone sizes (status chips whole, touch targets >= 44 CSS px,
portrait phones stacked), and a stale pairing token after a server restart."""

from __future__ import annotations

import socket
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
import uvicorn
from conftest import SYNERGIES, Tablet, new_tablet
from playwright.sync_api import Browser, ViewportSize
from readiness import uvicorn_thread

from mtrc.config import load_settings
from mtrc.server.app import create_app

VIEWPORTS: list[ViewportSize] = [
    {"width": 1024, "height": 768},
    {"width": 1280, "height": 800},
    {"width": 390, "height": 844},
    {"width": 844, "height": 390},
]
CHIPS = ("status-connection", "status-role", "status-robot", "status-interlock", "status-latency")
MODES = ("synergy_absolute", "fingertips", "axes", "arm")

_CUT_CHIPS = """(ids) => {
    const vw = innerWidth, vh = innerHeight, bad = [];
    for (const id of ids) {
        const el = document.querySelector(`[data-testid="${id}"]`);
        const r = el.getBoundingClientRect();
        const whole = r.width > 0 && r.left >= 0 && r.top >= 0 && r.right <= vw
            && r.bottom <= vh && el.scrollWidth <= el.clientWidth + 1;
        if (!whole) bad.push(`${id} ${JSON.stringify(r)} ${el.scrollWidth}/${el.clientWidth}`);
    }
    return bad;
}"""

_BAD_BUTTONS = """() => {
    const small = [], cut = [];
    for (const b of document.querySelectorAll('button')) {
        const style = getComputedStyle(b);
        if (b.closest('[hidden], dialog') || style.visibility === 'hidden') continue;
        const r = b.getBoundingClientRect();
        if (r.width === 0 && r.height === 0) continue;
        const label = b.dataset.testid || b.id || b.textContent.trim();
        if (r.width < 44 || r.height < 44) small.push(`${label} ${r.width}x${r.height}`);
        if (r.left < -0.5 || r.right > innerWidth + 0.5 || b.scrollWidth > b.clientWidth + 1) {
            const widths = `${b.scrollWidth}/${b.clientWidth}`;
            cut.push(`${label} ${r.left}..${r.right} of ${innerWidth}, ${widths}`);
        }
    }
    return {small, cut};
}"""
"""Visible buttons smaller than 44 x 44 CSS px (``small``), and those reaching past the
window's width or with a cut label (``cut``)."""


@pytest.mark.parametrize("viewport", VIEWPORTS, ids=lambda v: f"{v['width']}x{v['height']}")
def test_chips_whole_and_targets_big_enough(tablet: Tablet, viewport: ViewportSize) -> None:
    """At each size, on every screen, the five status chips are wholly visible (inside the
    window, text not cut) and every visible button is at least 44 x 44 CSS px, the interlock
    among them, and lies within the window's width with its label whole (a side panel may
    scroll up and down, never sideways)."""
    page = tablet.page
    page.set_viewport_size(viewport)
    name = f"{viewport['width']}x{viewport['height']}"
    for mode in MODES:
        tablet.tap(f"tab-{mode}", finger=7)
        tablet.wait(f"s.mode === '{mode}'")
        page.wait_for_timeout(200)  # layout settles
        assert page.evaluate(_CUT_CHIPS, list(CHIPS)) == [], mode
        assert page.evaluate(_BAD_BUTTONS) == {"small": [], "cut": []}, mode
        assert page.get_by_test_id("interlock").is_visible()
        if mode in ("synergy_absolute", "axes"):
            tablet.screenshot(f"layout_{name}_{mode}")
    assert "connected" in page.get_by_test_id("status-connection").inner_text()
    assert "in control" in page.get_by_test_id("status-role").inner_text()


def test_portrait_phone_stacks_the_controls(tablet: Tablet) -> None:
    """On a phone in portrait the side controls sit above the touch area, full width, and
    the touch area keeps a usable size below them."""
    page = tablet.page
    page.set_viewport_size({"width": 390, "height": 844})
    tablet.tap("tab-synergy_absolute", finger=7)
    tablet.wait("s.mode === 'synergy_absolute'")
    page.wait_for_timeout(200)
    side = page.locator("#side").bounding_box()
    pad = page.get_by_test_id("touchpad").bounding_box()
    assert side is not None and pad is not None
    assert side["y"] + side["height"] <= pad["y"] + 1
    assert pad["width"] >= 380 and pad["height"] >= 250
    assert page.get_by_test_id("amp-max").is_visible()


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port: int = probe.getsockname()[1]
        return port


@contextmanager
def _server(port: int, token: str) -> Iterator[None]:
    """``mtrc serve`` without the 3D view on ``port`` with ``token``."""
    with tempfile.TemporaryDirectory() as logs:
        overrides: dict[str, Any] = {
            "synergies.directory": SYNERGIES,
            "server.record_dir": Path(logs),
            "server.viewer": False,
        }
        app = create_app(load_settings(**overrides), token=token)
        config = uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning")
        with uvicorn_thread(config):
            yield


def test_a_stale_token_is_named_after_a_restart(browser: Browser) -> None:
    """A page paired with a server that restarts with a new token says, in its status, that
    its pairing token is no longer valid and the QR code must be scanned again, and stops
    reconnecting; while the server is down it says it is reconnecting."""
    port = _free_port()
    url = f"http://127.0.0.1:{port}/?token=first-token"
    with _server(port, "first-token"):
        tablet = new_tablet(browser, url)
        tablet.page.wait_for_function("window.mtrc.role === 'controller'", timeout=30000)
    try:
        tablet.page.wait_for_function("window.mtrc.connection === 'closed'", timeout=30000)
        assert "reconnecting" in tablet.page.get_by_test_id("status-connection").inner_text()
        with _server(port, "second-token"):
            tablet.page.wait_for_function("window.mtrc.connection === 'refused'", timeout=30000)
            status = tablet.page.get_by_test_id("status").inner_text()
            assert "pairing token no longer valid" in status
            assert "QR code" in status
            assert "scan the QR code again" in tablet.message()
            tablet.screenshot("stale_token")
            tablet.page.wait_for_timeout(3500)  # longer than the longest retry delay
            assert tablet.page.evaluate("window.mtrc.connection") == "refused"
    finally:
        tablet.page.context.close()
