"""The web application: ``create_app(settings)`` (FastAPI) and ``serve(settings)`` (uvicorn).

Routes (docs/protocol.md), one router per concern:

- ``page_routes.py``: ``GET /?token=T``, the tablet page (``web/index.html``); its files under
  ``/static/``.
- ``health_routes.py``: ``GET /healthz`` (200 once the Runtime runs, 503 before),
  ``GET /token-check?token=T`` (200 or 403) and ``GET /settings.json``.
- ``tablet_socket.py``: ``WS /ws?token=T``, the session websocket (``session.Hub``).
- ``study_routes.py``: ``GET /study?token=T`` and ``/study/api/...``, the supervisor's page of
  a user study and its API.
- ``viewer_routes.py``: ``GET /viewer/`` and ``WS /viewer``, viser's client and its websocket,
  relayed to viser's own loopback port (``viewer.py``), so one port and one certificate cover
  everything.

Auth (``auth.py``): the pairing token, compared in constant time, from the ``token`` query
parameter or the ``mtrc_token`` cookie that the page and the viewer set (the viser client opens
its websocket without a query). A websocket whose ``Origin`` is not the served host is refused
like a wrong token: the handshake is closed with 1008 (HTTP 403) before anything is sent.

The lifespan owns the Runtime (with its backends), the viewer and the recorder. One event loop
drives everything: a task polls the Runtime when it is due, another broadcasts ``state`` at
``server.state_hz`` (<= 30 Hz) and offers the viewer its next frame. On shutdown (and at once on
SIGINT/SIGTERM) the robot is stopped and held before the Runtime closes its backends.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import secrets
import time
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any, Final

from fastapi import FastAPI
from starlette.middleware.gzip import GZipMiddleware

from mtrc.clock import Clock, MonotonicClock
from mtrc.config import Settings
from mtrc.errors import MtrcError
from mtrc.server.auth import forbidden_page, request_ok
from mtrc.server.drive import RepeatedFailure, drive
from mtrc.server.health_routes import health_router
from mtrc.server.page_routes import page_router, static_files
from mtrc.server.recording import Recorder
from mtrc.server.served import RuntimeFactory, Served, ServedRuntime, ViewerFactory
from mtrc.server.session import Hub, Limits
from mtrc.server.study_routes import study_router
from mtrc.server.tablet_socket import tablet_router
from mtrc.server.viewer import RobotViewer, frame_from
from mtrc.server.viewer_routes import viewer_router

_log = logging.getLogger(__name__)

WS_PING_INTERVAL_S: Final = 3.0
"""Keepalive pings go to every websocket this often [s] (uvicorn's ``ws_ping_interval``)."""
WS_PING_TIMEOUT_S: Final = 4.0
"""A socket whose pong is this late [s] is closed (uvicorn's ``ws_ping_timeout``): a frozen page
that never closes its socket is found within interval + timeout = 7 s (docs/protocol.md: its lease
returns within 12 s)."""
WEB_DIR: Final = Path(__file__).resolve().parents[2] / "web"
"""The page's files in the source tree (``server.web_dir`` overrides)."""


def default_runtime(settings: Settings, clock: Clock) -> ServedRuntime:
    """The real Runtime: simulated or configured backends, IK in its own process."""
    from mtrc.server.runtime import Runtime

    runtime: ServedRuntime = Runtime(settings, clock)
    return runtime


def default_viewer(settings: Settings, model: Any) -> RobotViewer:
    """viser on loopback at ``server.viewer_port``, showing ``arm.safe_box`` (and the
    ``[scene]`` objects when a group runs on the mujoco physics backend)."""
    physics = "mujoco" in (settings.robot.backend_for("arm"), settings.robot.backend_for("hand"))
    return RobotViewer(
        model,
        port=settings.server.viewer_port,
        safe_box=settings.arm.safe_box,
        rate_hz=min(30.0, settings.server.state_hz),
        scene=settings.scene if physics else None,
    )


def create_app(
    settings: Settings,
    *,
    token: str | None = None,
    clock: Clock | None = None,
    runtime_factory: RuntimeFactory | None = None,
    viewer_factory: ViewerFactory | None = None,
) -> FastAPI:
    """The FastAPI application of ``mtrc serve``.

    Args:
        settings: all settings; ``[server]`` is used here.
        token: the pairing token; default ``server.token`` or a fresh random one
            (``app.state.mtrc.token``).
        clock: the server's clock (default the monotonic clock).
        runtime_factory: builds the Runtime (tests substitute one); default the real one.
        viewer_factory: builds the 3D view when ``server.viewer`` is on.
    """
    server = settings.server
    served = Served(
        settings=settings,
        token=token or server.token or secrets.token_urlsafe(12),
        clock=clock or MonotonicClock(),
    )
    web_dir = server.web_dir or WEB_DIR

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        served.loop = asyncio.get_running_loop()
        try:
            runtime = (runtime_factory or default_runtime)(settings, served.clock)
        except MtrcError as error:
            served.failure = error  # `serve` reports it in one line
            raise
        served.runtime = runtime
        viewer: RobotViewer | None = None
        try:
            runtime.start()
            if server.viewer:
                viewer = (viewer_factory or default_viewer)(settings, runtime.model)
                viewer.start()
                served.viewer = viewer
            recorder = Recorder(
                server.record_dir,
                keep_days=server.record_keep_days,
                keep_files=server.record_keep_files,
                metadata={"config": settings.model_dump(mode="json", exclude={"server"})},
            )
            recorder.prune()
            served.hub = Hub(
                runtime,
                served.clock.now,
                recorder=recorder,
                limits=Limits(
                    rate_hz=server.message_rate_hz,
                    burst=server.message_burst,
                    reconnect_s=server.reconnect_s,
                ),
                viewer_url="/viewer/?hideViserLogo" if viewer is not None else None,
            )
            served.tasks = [
                asyncio.create_task(
                    drive(runtime, served.clock, RepeatedFailure("Runtime.poll", _log)),
                    name="mtrc-drive",
                ),
                asyncio.create_task(_broadcast(served), name="mtrc-broadcast"),
            ]
            served.ready = True
            yield
        except MtrcError as error:
            if not served.ready:
                served.failure = error  # start-up failed (e.g. the robot is unreachable)
            raise
        finally:
            served.ready = False
            if served.hub is not None:
                served.hub.shutdown()  # the robot stops and no one controls it any more
            for task in served.tasks:
                task.cancel()
            for task in served.tasks:
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await task
            try:
                # the robot brakes to rest (on a real clock) and is held, backends closed, IK
                # worker stopped
                real = isinstance(served.clock, MonotonicClock)
                runtime.close(wait=time.sleep if real else None)
            finally:
                if viewer is not None:
                    viewer.close()

    app = FastAPI(title="mtrc", lifespan=lifespan, docs_url=None, redoc_url=None)
    app.state.mtrc = served
    app.add_middleware(GZipMiddleware, minimum_size=2048)
    app.include_router(health_router(served))
    app.include_router(page_router(served, web_dir))
    app.include_router(tablet_router(served))
    app.include_router(viewer_router(served))
    app.include_router(
        study_router(
            served,
            web_dir,
            token_ok=lambda request: request_ok(request, served.token),
            forbidden=forbidden_page,
        )
    )
    app.mount("/static", static_files(web_dir), name="static")
    return app


async def _broadcast(served: Served) -> None:
    """``state`` to every session and a frame to the 3D view, at ``server.state_hz``."""
    period = 1.0 / served.settings.server.state_hz
    hub, runtime = served.hub, served.runtime
    assert hub is not None and runtime is not None
    names = tuple(getattr(runtime.model, "joint_names", ()))
    failure = RepeatedFailure("state broadcast", _log)
    while True:
        try:
            frame = hub.broadcast()
            viewer = served.viewer
            if viewer is not None and (frame is not None or viewer.clients() > 0):
                snapshot = frame.snapshot if frame is not None else runtime.snapshot()
                viewer.offer(frame_from(snapshot, names))
            failure.passed()
        except Exception:
            failure.failed()
        await asyncio.sleep(period)


# --------------------------------------------------------------------------------------------
# mtrc serve


def page_urls(settings: Settings, token: str) -> list[str]:
    """The page's addresses to open on a tablet (``addresses.page_urls``): ``server.public_url``
    when set, else one per non-loopback interface address of this machine (or the configured
    host), then localhost."""
    from mtrc.server.addresses import page_urls as urls

    server = settings.server
    return urls(
        server.host,
        server.port,
        token,
        tls=server.certfile is not None,
        public_url=server.public_url,
    )


def serve(settings: Settings, token: str | None = None) -> int:
    """Run the server until SIGINT/SIGTERM; print the page's URL and a QR code first.

    Raises:
        MtrcError: start-up failed (a bridge's middleware is missing, the robot is unreachable,
            a bad setting): raised here, instead of uvicorn's traceback, for the CLI's one line.
    """
    import uvicorn

    from mtrc.errors import ConfigError
    from mtrc.server import oplog
    from mtrc.server.banner import print_banner
    from mtrc.server.listen import bind_listener
    from mtrc.server.recording import check_record_dir
    from mtrc.server.session import HARD_MAX_FRAME_BYTES

    server = settings.server
    if (server.certfile is None) != (server.keyfile is None):
        raise ConfigError("give both --certfile and --keyfile (see `mtrc cert`), or neither")
    for path in (server.certfile, server.keyfile):
        if path is not None and not path.is_file():
            raise ConfigError(f"cannot read {path}; make a certificate with `mtrc cert DIR`")
    check_record_dir(server.record_dir)
    listener = bind_listener(server.host, server.port)  # a busy port: one line, exit 2
    oplog.configure()
    token = token or server.token or secrets.token_urlsafe(12)
    app = create_app(settings, token=token)
    served: Served = app.state.mtrc
    config = uvicorn.Config(
        _quiet_startup_failure(app, served),
        host=server.host,
        port=server.port,
        ws_per_message_deflate=False,
        ws_max_size=HARD_MAX_FRAME_BYTES,
        ws_ping_interval=WS_PING_INTERVAL_S,
        ws_ping_timeout=WS_PING_TIMEOUT_S,
        ssl_certfile=str(server.certfile) if server.certfile else None,
        ssl_keyfile=str(server.keyfile) if server.keyfile else None,
        log_level="warning",
        lifespan="on",
    )

    class _Server(uvicorn.Server):
        def handle_exit(self, sig: int, frame: Any) -> None:
            served.hold()  # the robot stops before anything else shuts down
            super().handle_exit(sig, frame)

    uv = _Server(config)
    uvicorn_log = logging.getLogger("uvicorn.error")
    quiet = _StartupFailureFilter(served)
    uvicorn_log.addFilter(quiet)

    async def run() -> None:
        try:
            await uv.serve(sockets=[listener])
        except SystemExit:  # uvicorn's exit after a failed start-up
            if served.failure is None:
                raise

    async def main() -> None:
        task = asyncio.create_task(run())
        while not uv.started and not task.done():
            await asyncio.sleep(0.05)
        if uv.started:
            print_banner(page_urls(settings, token), viewer=server.viewer)
        await task

    try:
        asyncio.run(main())
    finally:
        uvicorn_log.removeFilter(quiet)
        listener.close()
    if served.failure is not None:
        raise served.failure from None
    return 0 if uv.started else 1


class _StartupFailureFilter(logging.Filter):
    """Drops uvicorn's own report of a start-up that failed with an ``MtrcError`` (``serve``
    raises it instead, for the CLI's one line)."""

    def __init__(self, served: Served) -> None:
        super().__init__()
        self._served = served

    def filter(self, record: logging.LogRecord) -> bool:
        return self._served.failure is None


def _quiet_startup_failure(app: FastAPI, served: Served) -> Any:
    """``app`` for uvicorn, except that a start-up failing with an ``MtrcError`` is reported to
    uvicorn without Starlette's traceback (``serve`` raises the error itself)."""

    async def asgi(scope: Any, receive: Any, send: Any) -> None:
        if scope["type"] != "lifespan":
            await app(scope, receive, send)
            return

        async def send_quietly(message: Any) -> None:
            if message["type"] == "lifespan.startup.failed" and served.failure is not None:
                message = {"type": "lifespan.startup.failed", "message": ""}
            await send(message)

        await app(scope, receive, send_quietly)

    return asgi
