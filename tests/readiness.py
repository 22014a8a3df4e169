"""Waiting for servers in tests (no tests here), on a loaded machine: poll with generous bounds,
never a fixed sleep that assumes speed.

- ``wait_for``: poll a condition until it holds or a bound passes.
- ``wait_healthy``: poll a server's ``GET /healthz`` on loopback until it answers 200, failing
  at once (with the server's own words) when its process has ended.
- ``uvicorn_thread``: an app served by uvicorn in a thread of this process, once it listens.
"""

from __future__ import annotations

import contextlib
import ssl
import threading
import time
from collections.abc import Callable, Iterator

import httpx
import uvicorn

WAIT_S = 60.0
"""Generous bound on waiting for anything on a loaded machine [s]."""
START_S = 120.0
"""Generous bound on a server's start-up (a process that imports pinocchio, viser, ...) [s]."""


def wait_for(condition: Callable[[], bool], timeout: float = WAIT_S, period: float = 0.02) -> bool:
    """Poll ``condition`` until it holds (True) or ``timeout`` [s] passes (False)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(period)
    return condition()


def wait_healthy(
    port: int,
    alive: Callable[[], None] = lambda: None,
    *,
    scheme: str = "http",
    verify: ssl.SSLContext | bool = True,
    timeout: float = START_S,
) -> None:
    """Wait until ``GET {scheme}://127.0.0.1:{port}/healthz`` answers 200.

    Args:
        port: the server's loopback port.
        alive: raises (an ``AssertionError`` with the server's output) once the server's
            process has ended, so that a failed start fails the test at once.
        scheme: ``http`` or ``https``.
        verify: httpx's ``verify`` (an SSL context trusting the server's certificate).
        timeout: bound on the whole wait [s].
    """

    def healthy() -> bool:
        alive()
        with contextlib.suppress(httpx.HTTPError):
            url = f"{scheme}://127.0.0.1:{port}/healthz"
            return httpx.get(url, timeout=2, verify=verify).status_code == 200
        return False

    assert wait_for(healthy, timeout=timeout, period=0.05), f"no server ready on port {port}"


@contextlib.contextmanager
def uvicorn_thread(config: uvicorn.Config, timeout: float = WAIT_S) -> Iterator[int]:
    """Serve ``config`` (its port 0: any free one) in a daemon thread; yield the port once it
    listens; stop it on the way out."""
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    try:
        assert wait_for(lambda: server.started or not thread.is_alive(), timeout), "no start-up"
        assert server.started, "the server did not start"
        yield int(server.servers[0].sockets[0].getsockname()[1])
    finally:
        server.should_exit = True
        thread.join(timeout=30)
