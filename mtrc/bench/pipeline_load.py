"""The load part of ``mtrc bench pipeline``: one controller at 240 Hz and 20 observers.

The server is ``create_app(settings)`` on uvicorn at 127.0.0.1 on a free port, configured as
``mtrc serve`` configures it, in a process of its own (``serve_main``; as on a real deployment,
the clients do not share its interpreter): the real Runtime with the simulated robot, IK in its
worker process, every session recorded (into a temporary folder). Only the 3D view is off (it
would take a fixed loopback port). The clients are ``websockets`` connections from this
process: the controller says ``hello``, takes the lease, selects ``synergy_absolute``, engages
the interlock, sends heartbeats every 50 ms and a two-finger pinch/rotate at 240 frames per
second; each observer says ``hello`` and counts the ``state`` frames it receives.

Message-to-target, measured in the server (``BenchRuntime``, the Runtime with a timed
``handle``): a pointer frame carries ``t`` = the client's ``time.monotonic()`` [ms] when it is
sent; when the Runtime has handled it (the hand targets set, where the frame changes them) the
server reads ``time.monotonic()`` again. Both processes read the same system-wide monotonic
clock (Linux ``CLOCK_MONOTONIC``), so the difference is the whole way from the client's send
through loopback, uvicorn, the session hub (rate limit, validation, recording) and the Runtime,
including any wait behind other work on the server's loop (the state fan-out to 21 clients).
``server_ms`` is the part inside the hub: from the hub taking the frame (its ``now``) to the
targets set. Frames that changed the hand targets are timed again as ``update_ms``. The server's
loop lag is probed like the pipeline's (a 1 ms sleep's oversleep).

Observer rate: each observer's ``state`` frames received during the controller's stream, per
second of stream (the server broadcasts at ``server.state_hz``, 30 Hz).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import multiprocessing
import secrets
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

from mtrc.bench import report
from mtrc.bench.pipeline_streams import HEARTBEAT_PERIOD_S, Stream, hello, pinch_rotate

if TYPE_CHECKING:
    from mtrc.config import Settings

Progress = Callable[[str], None]

BENCH: Final = "load_240hz_20obs"
RATE_HZ: Final = 240.0
"""The controller's pointer frames per second."""
OBSERVERS: Final = 20
START_TIMEOUT_S: Final = 60.0
"""Longest wait for the server to start, a client to connect or the robot to initialise [s]."""
STOP_TIMEOUT_S: Final = 20.0
"""Longest wait for the server process to shut down and report [s]."""

Record = tuple[float, float, float, bool, bool]
"""One pointer frame in the server: (client send t [ms], hub arrival [s], targets set [s],
targets changed, failed), times on the system-wide monotonic clock."""


# --------------------------------------------------------------------------------------------
# The server process


def _bench_runtime_factory(records: list[Record]) -> Callable[[Settings, Any], Any]:
    """A ``runtime_factory`` for ``create_app``: the real Runtime, its ``handle`` timed for
    pointer frames (records appended to ``records``)."""
    from mtrc.errors import MtrcError
    from mtrc.server.runtime import Runtime
    from mtrc.touch.protocol import ClientMessage, Pointers

    class BenchRuntime(Runtime):
        """The Runtime, timing each pointer frame until its targets are set."""

        def start(self) -> None:
            self._changed = False
            self.axes.subscribe(self._on_change)
            super().start()

        def _on_change(self, snap: Any) -> None:
            self._changed = True

        def handle(self, message: ClientMessage, now: float) -> None:
            if not isinstance(message, Pointers):
                super().handle(message, now)
                return
            self._changed = False
            try:
                super().handle(message, now)
            except MtrcError:
                records.append((message.t, now, time.monotonic(), False, True))
                raise
            records.append((message.t, now, time.monotonic(), self._changed, False))

    def factory(settings: Settings, clock: Any) -> Any:
        return BenchRuntime(settings, clock)

    return factory


async def _serve(conn: Connection, overrides: dict[str, Any]) -> None:
    import uvicorn

    from mtrc.config import load_settings
    from mtrc.server.app import create_app
    from mtrc.server.session import HARD_MAX_FRAME_BYTES

    settings = load_settings(**overrides)
    records: list[Record] = []
    app = create_app(settings, runtime_factory=_bench_runtime_factory(records))
    server = uvicorn.Server(
        uvicorn.Config(
            app,
            host="127.0.0.1",
            port=0,
            ws_per_message_deflate=False,
            ws_max_size=HARD_MAX_FRAME_BYTES,
            log_level="warning",
            lifespan="on",
        )
    )
    serving = asyncio.create_task(server.serve())
    started = time.monotonic()
    while not server.started:
        if serving.done() or time.monotonic() - started > START_TIMEOUT_S:
            conn.send(("failed", "the server did not start"))
            return
        await asyncio.sleep(0.02)
    port = int(server.servers[0].sockets[0].getsockname()[1])
    lags: list[tuple[float, float]] = []
    stopping = False

    async def probe() -> None:
        while not stopping:
            before = time.monotonic()
            await asyncio.sleep(0.001)
            after = time.monotonic()
            lags.append((after, (after - before - 0.001) * 1e3))

    probing = asyncio.create_task(probe())
    conn.send(("ready", port))
    with contextlib.suppress(EOFError, OSError):  # a parent gone away also means stop
        while not conn.poll():
            await asyncio.sleep(0.05)
        conn.recv()
    stopping = True
    await probing
    server.should_exit = True
    await serving
    conn.send(("done", {"records": records, "lags": lags}))


def serve_main(conn: Connection, overrides: dict[str, Any]) -> None:
    """The server process: serve until told to stop, then report the timings and exit."""
    try:
        asyncio.run(_serve(conn, overrides))
    except Exception as error:  # tell the parent instead of dying silently
        with contextlib.suppress(OSError):
            conn.send(("failed", f"{type(error).__name__}: {error}"))
    finally:
        conn.close()


# --------------------------------------------------------------------------------------------
# The clients


def _is_state(text: str) -> bool:
    """A ``state`` frame (cheap test first: the server writes ``type`` first)."""
    if text.startswith('{"type":"state"'):
        return True
    if text.startswith('{"type":'):
        return False
    try:
        return bool(json.loads(text).get("type") == "state")
    except (ValueError, AttributeError):
        return False


@dataclass
class _Observer:
    states: list[float] = field(default_factory=list)
    """Receive times of ``state`` frames [monotonic s]."""
    ready: asyncio.Event = field(default_factory=asyncio.Event)


@dataclass
class _Controller:
    sent: int = 0
    errors: list[dict[str, Any]] = field(default_factory=list)
    states: list[float] = field(default_factory=list)
    start: float = 0.0
    end: float = 0.0


async def _observer(url: str, me: _Observer, stop: asyncio.Event, number: int) -> None:
    from websockets.asyncio.client import connect

    async with connect(url, compression=None, open_timeout=START_TIMEOUT_S) as ws:
        await ws.send(json.dumps(hello(time.monotonic() * 1e3, client_id=f"observer-{number}")))
        while not stop.is_set():
            try:
                text = await asyncio.wait_for(ws.recv(), timeout=0.5)
            except TimeoutError:
                continue
            if isinstance(text, str) and _is_state(text):
                me.states.append(time.monotonic())
                me.ready.set()


async def _controller(url: str, me: _Controller, seconds: float, observers_ready: Any) -> None:
    from websockets.asyncio.client import ClientConnection, connect

    def t_ms() -> float:
        return time.monotonic() * 1e3

    async def state_where(ws: ClientConnection, check: Callable[[dict[str, Any]], bool]) -> None:
        deadline = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < deadline:
            frame = json.loads(await asyncio.wait_for(ws.recv(), timeout=START_TIMEOUT_S))
            if frame.get("type") == "error":
                me.errors.append(frame)
            elif frame.get("type") == "state" and check(frame):
                return
        raise TimeoutError("the controller's session did not reach the expected state")

    async with connect(url, compression=None, open_timeout=START_TIMEOUT_S) as ws:
        await ws.send(json.dumps(hello(t_ms(), client_id="bench-controller")))
        await ws.send(json.dumps({"type": "control", "t": t_ms(), "take": True}))
        await state_where(ws, lambda s: s.get("role") == "controller" and bool(s["initialized"]))
        await ws.send(json.dumps({"type": "mode", "t": t_ms(), "mode": "synergy_absolute"}))
        await ws.send(json.dumps({"type": "interlock", "t": t_ms(), "engaged": True}))
        await state_where(ws, lambda s: bool(s["interlock"]))
        if me.errors:
            raise RuntimeError(f"the controller's session failed: {me.errors[0]}")
        await observers_ready()
        streaming = True

        async def beats() -> None:
            while streaming:
                await ws.send(json.dumps({"type": "heartbeat", "t": t_ms()}))
                await asyncio.sleep(HEARTBEAT_PERIOD_S)

        async def read() -> None:
            async for text in ws:
                if not isinstance(text, str):
                    continue
                if _is_state(text):
                    me.states.append(time.monotonic())
                    continue
                frame = json.loads(text)
                if frame.get("type") == "error":
                    me.errors.append(frame)

        beating = asyncio.create_task(beats())
        reading = asyncio.create_task(read())
        stream = Stream(pinch_rotate, first_id=1)
        period = 1.0 / RATE_HZ
        frames = max(2, round(seconds * RATE_HZ))
        me.start = time.monotonic()
        for k in range(frames + 1):
            delay = me.start + k * period - time.monotonic()
            if delay > 0:
                await asyncio.sleep(delay)
            frame = stream.frame(k * period, t_ms()) if k < frames else stream.lift(t_ms())
            frame["t"] = t_ms()  # stamped last: the send time
            await ws.send(json.dumps(frame))
            me.sent += 1
        me.end = time.monotonic()
        streaming = False
        await asyncio.sleep(0.2)  # the last frames' errors, if any
        await ws.send(json.dumps({"type": "interlock", "t": t_ms(), "engaged": False}))
        beating.cancel()
        reading.cancel()
        for task in (beating, reading):
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task


async def _clients(url: str, seconds: float, observers: int) -> tuple[_Controller, list[_Observer]]:
    stop = asyncio.Event()
    watchers = [_Observer() for _ in range(observers)]
    tasks = [
        asyncio.create_task(_observer(url, me, stop, i)) for i, me in enumerate(watchers, start=1)
    ]

    async def observers_ready() -> None:
        waiting = [asyncio.create_task(me.ready.wait()) for me in watchers]
        _, pending = await asyncio.wait(waiting, timeout=START_TIMEOUT_S)
        for task in pending:
            task.cancel()
        failed = [t for t in tasks if t.done() and t.exception() is not None]
        if pending or failed:
            reason = failed[0].exception() if failed else "no state within the time"
            raise RuntimeError(f"{len(pending) or len(failed)} observer(s) failed: {reason}")

    controller = _Controller()
    try:
        await asyncio.wait_for(
            _controller(url, controller, seconds, observers_ready),
            timeout=seconds + 3 * START_TIMEOUT_S,
        )
    finally:
        stop.set()
        for task in tasks:
            with contextlib.suppress(Exception):
                await asyncio.wait_for(task, timeout=5.0)
    return controller, watchers


# --------------------------------------------------------------------------------------------
# The run


def _result(
    controller: _Controller,
    observers: list[_Observer],
    records: list[Record],
    lags: list[tuple[float, float]],
    wall_s: float,
) -> report.Result:
    window = controller.end - controller.start
    in_window = [
        [t for t in me.states if controller.start <= t <= controller.end] for me in observers
    ]
    hz = [len(states) / window for states in in_window] if window > 0 else []
    failed = sum(1 for r in records if r[4]) + sum(
        1 for e in controller.errors if e.get("ref") in ("pointers", None)
    )
    n = controller.sent
    end_to_end = [(done - sent_ms / 1e3) * 1e3 for sent_ms, _, done, _, _ in records]
    server = [(done - arrival) * 1e3 for _, arrival, done, _, _ in records]
    updates = [(done - sent_ms / 1e3) * 1e3 for sent_ms, _, done, changed, _ in records if changed]
    controller_states = [t for t in controller.states if controller.start <= t <= controller.end]
    record: report.Result = {
        "bench": BENCH,
        "solver": "mtrc",
        "n": n,
        "success_rate": max(0, n - failed) / n if n else 0.0,
        "time_ms": report.time_stats(end_to_end),
        "processed": len(records),
        "server_ms": report.spread(server),
        "update_ms": report.spread(updates),
        "updates": len(updates),
        "loop_lag_ms": report.spread(
            [lag for t, lag in lags if controller.start <= t <= controller.end]
        ),
        "observers": len(observers),
        "observer_state_hz": {
            "min": min(hz) if hz else None,
            "mean": sum(hz) / len(hz) if hz else None,
        },
        "observers_with_states": sum(1 for states in in_window if states),
        "controller_state_hz": len(controller_states) / window if window > 0 else None,
        "rate_hz": (n - 1) / window if window > 0 else 0.0,
        "wall_s": round(wall_s, 3),
    }
    if controller.errors:
        record["errors"] = sorted(
            {f"{e.get('code')}: {e.get('detail')}" for e in controller.errors}
        )[:5]
    return record


def run(
    settings: Settings, seconds: float, progress: Progress, observers: int = OBSERVERS
) -> report.Result:
    """Serve, connect the controller and the observers, stream for ``seconds``, shut down; the
    ``load_240hz_20obs`` result."""
    started = time.perf_counter()
    token = settings.server.token or secrets.token_urlsafe(12)
    with tempfile.TemporaryDirectory(prefix="mtrc-bench-load-") as logs:
        overrides: dict[str, Any] = {
            "server.token": token,
            "server.viewer": False,
            "server.record_dir": Path(logs),
            "server.host": "127.0.0.1",
        }
        if settings.config_file is not None:
            overrides["config_file"] = settings.config_file
        overrides.update(_setting_overrides(settings))
        context = multiprocessing.get_context("spawn")
        parent, child = context.Pipe(duplex=True)
        process = context.Process(
            target=serve_main, args=(child, overrides), name="mtrc-bench-server", daemon=False
        )
        process.start()
        child.close()
        try:
            if not parent.poll(START_TIMEOUT_S):
                raise RuntimeError("the server process did not start")
            kind, value = parent.recv()
            if kind != "ready":
                raise RuntimeError(f"the server failed: {value}")
            port = int(value)
            progress(f"{BENCH}: server on 127.0.0.1:{port} ({time.perf_counter() - started:.1f} s)")
            url = f"ws://127.0.0.1:{port}/ws?token={token}"
            controller, watchers = asyncio.run(_clients(url, seconds, observers))
            parent.send("stop")
            if not parent.poll(STOP_TIMEOUT_S):
                raise RuntimeError("the server process did not report")
            kind, value = parent.recv()
            if kind != "done":
                raise RuntimeError(f"the server failed: {value}")
        finally:
            with contextlib.suppress(OSError):
                parent.send("stop")
            process.join(STOP_TIMEOUT_S)
            if process.is_alive():
                process.terminate()
                process.join(5.0)
            parent.close()
    return _result(
        controller, watchers, value["records"], value["lags"], time.perf_counter() - started
    )


def _setting_overrides(settings: Settings) -> dict[str, Any]:
    """The caller's settings that shape the pipeline (gesture, axes, arm, synergies) as dotted
    overrides for the server process."""
    out: dict[str, Any] = {}
    for section in ("gesture", "axes", "arm", "synergies"):
        for key, value in getattr(settings, section).model_dump().items():
            out[f"{section}.{key}"] = value
    out["server.state_hz"] = settings.server.state_hz
    return out
