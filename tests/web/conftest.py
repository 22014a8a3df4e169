"""Browser tests: the real server (uvicorn on a free loopback port, the real Runtime with the
simulated robot) and Debian's headless Chromium driven by Playwright, several fingers at once
through CDP ``Input.dispatchTouchEvent`` (reference/web.md section 3)."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import pytest
import uvicorn
from playwright.sync_api import (
    Browser,
    CDPSession,
    Locator,
    Page,
    ViewportSize,
    sync_playwright,
)
from playwright.sync_api import Error as PlaywrightError
from readiness import uvicorn_thread

from mtrc.config import load_settings
from mtrc.server.app import create_app

TOKEN = "browser-test-token"
ROOT = Path(__file__).resolve().parents[2]
SYNERGIES = ROOT / "tests" / "logs" / "synergies"
SCREENSHOTS = Path(os.environ.get("MTRC_SCREENSHOTS", ROOT / "tests" / "web" / "artifacts"))
"""Where the screens' screenshots go; MTRC_SCREENSHOTS=docs/screenshots refreshes the README's."""
CHROMIUM = "/usr/bin/chromium"
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
VIEWPORT: ViewportSize = {"width": 1280, "height": 800}  # a 10 inch tablet in landscape


class Served:
    """A running server: its base URL and page URL."""

    def __init__(self, port: int) -> None:
        self.base = f"http://127.0.0.1:{port}"
        self.page_url = f"{self.base}/?token={TOKEN}"


@pytest.fixture(scope="package")
def served() -> Iterator[Served]:
    """``mtrc serve`` on a free loopback port with the 3D view, the synthetic synergies and a
    short reconnection window."""
    with tempfile.TemporaryDirectory() as logs:
        overrides: dict[str, Any] = {
            "synergies.directory": SYNERGIES,
            "server.record_dir": Path(logs),
            "server.reconnect_s": 0.5,
            "server.viewer_port": 18080,
        }
        settings = load_settings(**overrides)
        app = create_app(settings, token=TOKEN)
        config = uvicorn.Config(
            app, host="127.0.0.1", port=0, ws_per_message_deflate=False, log_level="warning"
        )
        with uvicorn_thread(config) as port:
            yield Served(port)


@pytest.fixture(scope="package")
def browser() -> Iterator[Browser]:
    """Debian's Chromium, headless; Playwright gives every launch a fresh temporary profile
    (its own ``--user-data-dir``)."""
    with sync_playwright() as playwright:
        chromium = playwright.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        try:
            yield chromium
        finally:
            chromium.close()


class Tablet:
    """A page on a touch screen with several fingers (CDP touch points, CSS px of the page)."""

    def __init__(self, page: Page, cdp: CDPSession) -> None:
        self.page = page
        self.cdp = cdp
        self.fingers: dict[int, tuple[float, float]] = {}

    def center(self, testid: str) -> tuple[float, float]:
        box = self.page.get_by_test_id(testid).bounding_box()
        assert box is not None, testid
        return box["x"] + box["width"] / 2, box["y"] + box["height"] / 2

    def origin(self, testid: str) -> tuple[float, float]:
        box = self.page.get_by_test_id(testid).bounding_box()
        assert box is not None, testid
        return box["x"], box["y"]

    def _points(self) -> list[dict[str, Any]]:
        return [
            {"x": x, "y": y, "id": i, "radiusX": 5, "radiusY": 5, "force": 0.5}
            for i, (x, y) in self.fingers.items()
        ]

    def down(self, finger: int, x: float, y: float) -> None:
        self.fingers[finger] = (x, y)
        self.cdp.send(
            "Input.dispatchTouchEvent", {"type": "touchStart", "touchPoints": self._points()}
        )

    def move(self, moves: dict[int, tuple[float, float]]) -> None:
        self.fingers.update(moves)
        self.cdp.send(
            "Input.dispatchTouchEvent", {"type": "touchMove", "touchPoints": self._points()}
        )

    def up(self, finger: int) -> None:
        x, y = self.fingers.pop(finger)
        point = {"x": x, "y": y, "id": finger}
        self.cdp.send("Input.dispatchTouchEvent", {"type": "touchEnd", "touchPoints": [point]})

    def up_all(self) -> None:
        if not self.fingers:
            return
        self.fingers.clear()
        self.cdp.send("Input.dispatchTouchEvent", {"type": "touchEnd", "touchPoints": []})

    def tap(self, testid: str, finger: int = 5) -> None:
        """A tap of ``finger`` on the element: down and up at its centre (other fingers stay).
        While finger 0 holds the interlock, it is pressed again first if the server dropped it
        (heartbeats late on a loaded machine): the tap is meant with the interlock engaged."""
        if 0 in self.fingers:
            self.ensure_held()
        self.tap_on(self.page.get_by_test_id(testid), finger)

    def tap_until(
        self, testids: Sequence[str], taken: str, arg: Any = None, tries: int = 3
    ) -> None:
        """Tap ``testids`` in turn (a command, then its confirmation) until the JavaScript
        function ``taken`` (of ``arg``) holds, waiting 10 s each time: again, at most ``tries``
        times, only where a loaded machine dropped the interlock before the server took the
        command and refused it (``tap`` presses the interlock again first). For idempotent
        commands only."""
        for _ in range(tries):
            for testid in testids:
                self.tap(testid)
            try:
                self.page.wait_for_function(taken, arg=arg, timeout=10000)
                return
            except PlaywrightError:
                continue
        raise AssertionError(f"{' then '.join(testids)}: not taken in {tries} tries")

    def ensure_held(self) -> None:
        """Finger 0 holds the interlock and the page shows it engaged: a dropped interlock is
        lifted and pressed again, as the page asks the operator to do."""
        state = self.page.get_by_test_id("interlock").get_attribute("data-state")
        if state == "engaged":
            return
        if state == "dropped":
            self.up(0)
            self.wait_interlock("off")
        if 0 not in self.fingers:
            self.hold_interlock()
        else:
            self.wait_interlock("engaged")

    def finger_holds_interlock(self) -> bool:
        """The page still sees the interlock pressed (engaged, or dropped by the server under
        the finger): another finger's tap did not release it."""
        state = self.page.get_by_test_id("interlock").get_attribute("data-state")
        return state in ("engaged", "dropped")

    def tap_on(self, locator: Locator, finger: int = 5) -> None:
        """A tap of ``finger`` at the centre of ``locator``'s element."""
        box = locator.bounding_box()
        assert box is not None, locator
        x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
        self.down(finger, x, y)
        self.page.wait_for_timeout(30)
        self.up(finger)

    def hold_interlock(self, finger: int = 0, tries: int = 5) -> None:
        """``finger`` on the interlock button until the page shows it engaged; pressed again
        (up to ``tries`` times) if the server dropped it first (a loaded machine)."""
        for _ in range(tries):
            self.down(finger, *self.center("interlock"))
            self.page.wait_for_function(
                "['engaged', 'dropped'].includes("
                "document.querySelector('[data-testid=interlock]').dataset.state)",
                timeout=30000,
            )
            state = self.page.get_by_test_id("interlock").get_attribute("data-state")
            if state == "engaged":
                return
            self.up(finger)
            self.wait_interlock("off")
        raise AssertionError(f"the interlock did not engage in {tries} presses")

    def wait_interlock(self, state: str, timeout_ms: float = 15000) -> None:
        """Wait until the interlock button's ``data-state`` is ``state``."""
        self.page.wait_for_function(
            "(want) => document.querySelector('[data-testid=interlock]').dataset.state === want",
            arg=state,
            timeout=timeout_ms,
        )

    def message(self) -> str:
        """The page's message line."""
        return self.page.get_by_test_id("message").inner_text()

    def wait_message(self, fragment: str, timeout_ms: float = 15000) -> str:
        """Wait until the message line contains ``fragment`` (case-insensitive); its text."""
        self.page.wait_for_function(
            "(f) => document.querySelector('[data-testid=message]').textContent"
            ".toLowerCase().includes(f)",
            arg=fragment.lower(),
            timeout=timeout_ms,
        )
        return self.message()

    def state(self) -> dict[str, Any]:
        state: dict[str, Any] = self.page.evaluate("window.mtrc.state")
        return state

    def wait(self, condition: str, timeout_ms: float = 15000) -> None:
        """Wait until the JavaScript ``condition`` on ``s`` (the latest state) holds."""
        script = "(() => { const s = window.mtrc && window.mtrc.state; return !!s && (%s); })()"
        self.page.wait_for_function(script % condition, timeout=timeout_ms)

    def screenshot(self, name: str) -> Path:
        SCREENSHOTS.mkdir(parents=True, exist_ok=True)
        path = SCREENSHOTS / f"{name}.png"
        self.page.screenshot(path=str(path))
        return path


@pytest.fixture
def tablet(served: Served, browser: Browser) -> Iterator[Tablet]:
    """A fresh tablet page holding the controller lease, robot initialised; the 3D view panel
    starts hidden (software WebGL costs CPU here)."""
    context = browser.new_context(has_touch=True, viewport=VIEWPORT)
    context.add_init_script("localStorage.setItem('mtrc.viewer', 'hidden');")
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    cdp = context.new_cdp_session(page)
    cdp.send("Emulation.setTouchEmulationEnabled", {"enabled": True, "maxTouchPoints": 5})
    page.goto(served.page_url)
    tablet = Tablet(page, cdp)
    tablet.wait("s.role === 'controller' && s.initialized && s.robot === 'ok'")
    try:
        yield tablet
        assert not errors, errors
    finally:
        tablet.up_all()
        if page.evaluate("window.mtrc.role") == "controller":
            tablet.tap("control")  # give the lease up for the next test
            page.wait_for_function("window.mtrc.role === 'observer'")
        context.close()


def new_tablet(browser: Browser, url: str, viewport: ViewportSize = VIEWPORT) -> Tablet:
    """Another touch page at ``url`` (its context closes with ``tablet.page.context``)."""
    context = browser.new_context(has_touch=True, viewport=viewport)
    context.add_init_script("localStorage.setItem('mtrc.viewer', 'hidden');")
    page = context.new_page()
    cdp = context.new_cdp_session(page)
    cdp.send("Emulation.setTouchEmulationEnabled", {"enabled": True, "maxTouchPoints": 5})
    page.goto(url)
    return Tablet(page, cdp)
