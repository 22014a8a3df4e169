"""``mtrc bench page``: does the tablet page hold the dead-man with the embedded 3D view on?

The real server (``create_app`` under uvicorn on a loopback port, the simulated robot, the 3D
view) and Debian's headless Chromium (software GL, driven by Playwright over CDP): one finger
holds the interlock button through CDP touch events for ``hold_s`` seconds while the page shows
the embedded 3D view. The server side measures what counts for safety:

- ``time_ms``: the gaps between the controller's heartbeats as they arrive at the Runtime [ms]
  (the robot stops after 250 ms without one);
- ``interlock_on``: the fraction of 10 ms samples, from the first engaged one on, in which the
  server's effective interlock (``state.interlock``) was true. A drop is not pressed again, as
  the page asks a person to do: one drop costs the rest of the hold.

Goal (issue 10): gaps p99 <= 100 ms and ``interlock_on`` >= 95 % at 1280 x 800. The same run
without the 3D view is the reference.
"""

from __future__ import annotations

import json
import platform
import socket
import tempfile
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Final

import numpy as np

from mtrc.clock import Clock
from mtrc.config import Settings, load_settings
from mtrc.touch.protocol import ClientMessage, Heartbeat

CHROMIUM: Final = "/usr/bin/chromium"
FLAGS: Final = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
)
TOKEN: Final = "bench-page-token"
SAMPLE_S: Final = 0.01
"""The effective interlock is sampled this often [s]."""


class _Watch:
    """Heartbeat arrival times and effective-interlock samples of one Runtime."""

    def __init__(self) -> None:
        self.beats: list[float] = []
        self.runtime: Any = None


def _runtime_factory(watch: _Watch) -> Any:
    from mtrc.server.runtime import Runtime

    class WatchedRuntime(Runtime):
        def handle(self, message: ClientMessage, now: float) -> None:
            if isinstance(message, Heartbeat):
                watch.beats.append(now)
            super().handle(message, now)

    def make(settings: Settings, clock: Clock) -> Any:
        watch.runtime = WatchedRuntime(settings, clock)
        return watch.runtime

    return make


@contextmanager
def _server(watch: _Watch, record_dir: Path) -> Iterator[str]:
    import uvicorn

    from mtrc.server.app import create_app

    with socket.socket() as probe:  # a free port for viser (it takes the next one if taken)
        probe.bind(("127.0.0.1", 0))
        viewer_port = probe.getsockname()[1]
    settings = load_settings(**{"server.record_dir": record_dir, "server.viewer_port": viewer_port})
    app = create_app(settings, token=TOKEN, runtime_factory=_runtime_factory(watch))
    server = uvicorn.Server(
        uvicorn.Config(
            app, host="127.0.0.1", port=0, ws_per_message_deflate=False, log_level="warning"
        )
    )
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 60.0
    while not server.started and thread.is_alive() and time.monotonic() < deadline:
        time.sleep(0.05)
    if not server.started:
        raise RuntimeError("the server did not start")
    port = server.servers[0].sockets[0].getsockname()[1]
    try:
        yield f"http://127.0.0.1:{port}/?token={TOKEN}"
    finally:
        server.should_exit = True
        thread.join(timeout=20)


def _settle(page: Any, quiet_s: float = 3.0, limit_s: float = 180.0) -> None:
    """Wait until the page has answered quickly (< 0.2 s a round trip) for ``quiet_s``: the
    3D view's first load under software GL stalls the page for many seconds."""
    start = time.monotonic()
    calm_since = time.monotonic()
    while time.monotonic() - start < limit_s:
        t = time.monotonic()
        page.evaluate("new Promise((r) => setTimeout(r, 20))")
        if time.monotonic() - t > 0.2:
            calm_since = time.monotonic()
        elif time.monotonic() - calm_since >= quiet_s:
            return
        time.sleep(0.1)


def _hold(
    url: str, watch: _Watch, hold_s: float, viewer: bool, size: tuple[int, int]
) -> dict[str, Any]:
    """One hold of ``hold_s`` seconds; the gaps and samples of it."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=list(FLAGS))
        try:
            context = browser.new_context(
                has_touch=True, viewport={"width": size[0], "height": size[1]}
            )
            shown = "shown" if viewer else "hidden"
            context.add_init_script(f"localStorage.setItem('mtrc.viewer', '{shown}');")
            page = context.new_page()
            cdp = context.new_cdp_session(page)
            page.goto(url)
            page.wait_for_function(
                "window.mtrc && window.mtrc.state && window.mtrc.role === 'controller'"
                " && window.mtrc.state.initialized",
                timeout=60000,
            )
            box = page.get_by_test_id("interlock").bounding_box(timeout=120000)
            assert box is not None
            if viewer:
                page.wait_for_function(
                    "document.querySelector('#viewer-frame')?.contentDocument"
                    "?.querySelector('canvas')",
                    timeout=60000,
                )
                _settle(page)  # the scene arrives and its first frames are drawn
            point = {"x": box["x"] + box["width"] / 2, "y": box["y"] + box["height"] / 2, "id": 0}
            cdp.send("Input.dispatchTouchEvent", {"type": "touchStart", "touchPoints": [point]})
            runtime = watch.runtime
            deadline = time.monotonic() + 120.0
            while not runtime.interlock and time.monotonic() < deadline:
                time.sleep(SAMPLE_S)
            watch.beats.clear()
            samples: list[bool] = []
            end = time.monotonic() + hold_s
            while time.monotonic() < end:
                samples.append(bool(runtime.interlock))
                time.sleep(SAMPLE_S)
            beats = list(watch.beats)
            cdp.send("Input.dispatchTouchEvent", {"type": "touchEnd", "touchPoints": []})
            context.close()
        finally:
            browser.close()
    gaps = np.diff(np.array(beats)) * 1000.0 if len(beats) > 1 else np.array([hold_s * 1000.0])
    on = float(np.mean(samples)) if samples else 0.0
    return {
        "bench": "page_deadman_3d" if viewer else "page_deadman",
        "solver": "chromium",
        "n": int(gaps.size),
        "success_rate": on,
        "time_ms": {
            "mean": float(np.mean(gaps)),
            "p50": float(np.percentile(gaps, 50)),
            "p99": float(np.percentile(gaps, 99)),
            "max": float(np.max(gaps)),
        },
        "interlock_on": on,
        "hold_s": hold_s,
        "viewport": list(size),
        "viewer": viewer,
        "goal": "heartbeat gaps p99 <= 100 ms, interlock on >= 95 %",
        "met": bool(np.percentile(gaps, 99) <= 100.0 and on >= 0.95),
    }


def run(hold_s: float = 20.0, size: tuple[int, int] = (1280, 800)) -> list[dict[str, Any]]:
    """The hold with the 3D view on, then the reference without it."""
    results = []
    for viewer in (True, False):
        watch = _Watch()
        with tempfile.TemporaryDirectory() as logs, _server(watch, Path(logs)) as url:
            results.append(_hold(url, watch, hold_s, viewer, size))
    return results


def main(quick: bool = False, json_out: Path | None = None, seconds: int | None = None) -> int:
    """``mtrc bench page``: print one line per hold, optionally write the JSON report."""
    hold_s = float(seconds) if seconds else (8.0 if quick else 20.0)
    results = run(hold_s)
    for r in results:
        t = r["time_ms"]
        print(
            f"{r['bench']}: {r['viewport'][0]}x{r['viewport'][1]}, {r['hold_s']:.0f} s hold, "
            f"heartbeat gaps p50 {t['p50']:.1f} / p99 {t['p99']:.1f} / max {t['max']:.1f} ms, "
            f"interlock on {100 * r['interlock_on']:.1f} %"
            + (f" (goal p99 <= 100 ms, >= 95 %: {'met' if r['met'] else 'NOT met'})")
        )
    if json_out is not None:
        machine = {
            "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "python": platform.python_version(),
            "browser": CHROMIUM,
            "gl": "software (--disable-gpu)",
        }
        json_out.write_text(json.dumps({"machine": machine, "results": results}, indent=2))
    return 0
