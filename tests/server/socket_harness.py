"""Helpers for the attack tests over a real socket (no tests here): the app of `mtrc serve` on
uvicorn in a thread of this process, configured as `serve` configures it (keepalive pings, frame
limit), and a websocket page that reads in a thread of its own, with heartbeats on demand."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import uvicorn
from fastapi import FastAPI
from readiness import WAIT_S, uvicorn_thread, wait_for, wait_healthy
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

from mtrc.server.app import WS_PING_INTERVAL_S, WS_PING_TIMEOUT_S
from mtrc.server.session import HARD_MAX_FRAME_BYTES

HELLO = {"v": 1, "width": 1000, "height": 700, "px_per_mm": 4.0, "dpr": 1}
State = dict[str, Any]


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@contextlib.contextmanager
def mtrc_serve(tmp_path: Path, token: str, **env: str) -> Iterator[tuple[int, Path, Path]]:
    """`mtrc serve` as a process on a free loopback port; yields its port, stdout and stderr
    files (read them after the block: the server is stopped by SIGTERM on the way out)."""
    port = free_port()
    out, err = tmp_path / "serve.stdout", tmp_path / "serve.stderr"
    argv = [sys.executable, "-m", "mtrc.cli", "serve", "--host", "127.0.0.1", "--port", str(port)]
    argv += ["--token", token, "--no-viewer", "--record", str(tmp_path / "logs")]
    with open(out, "w") as stdout, open(err, "w") as stderr:
        process = subprocess.Popen(argv, stdout=stdout, stderr=stderr, env={**os.environ, **env})
    try:

        def alive() -> None:
            assert process.poll() is None, err.read_text()

        wait_healthy(port, alive)
        yield port, out, err
    finally:
        process.send_signal(signal.SIGTERM)
        try:
            process.wait(timeout=60)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


@contextlib.contextmanager
def on_uvicorn(app: FastAPI) -> Iterator[int]:
    """``app`` served by uvicorn on a free loopback port in a thread, with the websocket
    settings of `mtrc serve`; yields the port."""
    config = uvicorn.Config(
        app,
        host="127.0.0.1",
        port=0,
        ws_per_message_deflate=False,
        ws_max_size=HARD_MAX_FRAME_BYTES,
        ws_ping_interval=WS_PING_INTERVAL_S,
        ws_ping_timeout=WS_PING_TIMEOUT_S,
        log_level="warning",
    )
    with uvicorn_thread(config) as port:
        yield port


class Page:
    """A websocket client doing what the tablet page does; every frame it receives is kept.

    ``beat()`` starts heartbeats every 50 ms; each heartbeat's round trip (until a ``state``
    echoes its ``t`` in ``ack_t``) is kept in ``rtt_ms``.
    """

    def __init__(self, port: int, token: str) -> None:
        self.ws: ClientConnection = connect(
            f"ws://127.0.0.1:{port}/ws?token={token}", max_size=None, open_timeout=WAIT_S
        )
        self.welcome: State = json.loads(self.ws.recv(timeout=WAIT_S))
        self.states: list[State] = []
        self.errors: list[State] = []
        self.rtt_ms: list[float] = []
        self.close_code: int | None = None
        self._sent: dict[float, float] = {}
        self._lock = threading.Lock()
        self._beating = threading.Event()
        self._done = threading.Event()
        self._threads = [
            threading.Thread(target=self._read, daemon=True),
            threading.Thread(target=self._beat, daemon=True),
        ]
        for thread in self._threads:
            thread.start()

    @property
    def state(self) -> State | None:
        return self.states[-1] if self.states else None

    def send(self, kind: str, t: float | None = None, **fields: Any) -> float:
        t = time.monotonic() * 1000.0 if t is None else t
        with self._lock:
            self.ws.send(json.dumps({"type": kind, "t": t, **fields}))
        return t

    def raw(self, text: str) -> None:
        with self._lock:
            self.ws.send(text)

    def _read(self) -> None:
        try:
            for text in self.ws:
                frame = json.loads(text)
                if frame["type"] == "state":
                    sent = self._sent.pop(frame.get("ack_t"), None)
                    if sent is not None:
                        self.rtt_ms.append(time.monotonic() * 1000.0 - sent)
                    self.states.append(frame)
                elif frame["type"] == "error":
                    self.errors.append(frame)
        except ConnectionClosed as closed:
            self.close_code = closed.rcvd.code if closed.rcvd is not None else 1006
        except Exception:
            self.close_code = 1006
        else:
            self.close_code = self.ws.close_code or 1006

    def _beat(self) -> None:
        while not self._done.wait(0.05):
            if self._beating.is_set():
                t = time.monotonic() * 1000.0
                self._sent[t] = t
                with contextlib.suppress(Exception):
                    self.send("heartbeat", t=t)

    def wait_state(
        self, check: Callable[[State], bool], what: str, timeout: float = WAIT_S
    ) -> State:
        """The first newest state for which ``check`` holds, within ``timeout`` [s]."""
        found: list[State] = []

        def holds() -> bool:
            state = self.state
            if state is not None and check(state):
                found.append(state)
                return True
            return False

        if not wait_for(holds, timeout=timeout):
            raise AssertionError(f"never {what}; errors {self.errors[-3:]}")
        return found[0]

    def wait_error(self, check: Callable[[State], bool], what: str) -> State:
        found: list[State] = []

        def holds() -> bool:
            found[:] = [e for e in self.errors if check(e)]
            return bool(found)

        assert wait_for(holds), f"no error frame {what}; errors {self.errors[-3:]}"
        return found[0]

    def take_control(self) -> State:
        """Hello and the lease; returns once granted and the robot initialised."""
        self.send("hello", **HELLO)
        self.send("control", take=True)
        return self.wait_state(
            lambda s: s["role"] == "controller" and s["initialized"], "controller, initialised"
        )

    def engage(self) -> State:
        """Hold the interlock, heartbeats every 50 ms from now on."""
        self._beating.set()
        self.send("interlock", engaged=True)
        return self.wait_state(lambda s: s["interlock"], "interlock engaged")

    def stop_beating(self) -> None:
        self._beating.clear()

    def rtt_p50(self) -> float:
        """The median heartbeat round trip so far [ms] (NaN before any)."""
        return statistics.median(self.rtt_ms) if self.rtt_ms else float("nan")

    def close(self) -> None:
        self._done.set()
        with contextlib.suppress(Exception):
            self.ws.close()
        for thread in self._threads:
            thread.join(timeout=10)


@contextlib.contextmanager
def page_on(port: int, token: str) -> Iterator[Page]:
    page = Page(port, token)
    try:
        yield page
    finally:
        page.close()
