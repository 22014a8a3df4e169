"""The web application: ``create_app(settings)`` (FastAPI) and ``serve(settings)`` (uvicorn).

Routes (docs/protocol.md):

- ``GET /?token=T``: the tablet page (``web/index.html``); its files under ``/static/``.
- ``GET /healthz``: ``{"status": "ok"}`` (200) once the Runtime runs, 503 before.
- ``GET /token-check?token=T``: ``{"valid": true}`` (200) or ``{"valid": false}`` (403).
- ``WS /ws?token=T``: the session websocket (``session.Hub``).
- ``GET /study?token=T`` and ``/study/api/...``: the supervisor's page of a user study and its
  API (``study_routes.py``).
- ``GET /viewer/`` and ``WS /viewer``: viser's client and its websocket, relayed to viser's own
  loopback port (``viewer.py``), so one port and one certificate cover everything.

Auth: the pairing token, compared in constant time, from the ``token`` query parameter or the
``mtrc_token`` cookie that the page and the viewer set (the viser client opens its websocket
without a query). A websocket whose ``Origin`` is not the served host is refused like a wrong
token: the handshake is closed with 1008 (HTTP 403) before anything is sent.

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
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final, Protocol
from urllib.parse import urlsplit

from fastapi import FastAPI, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse, RedirectResponse, Response
from fastapi.staticfiles import StaticFiles
from starlette.middleware.gzip import GZipMiddleware

from mtrc.clock import Clock, MonotonicClock
from mtrc.config import Settings
from mtrc.errors import MtrcError
from mtrc.server.drive import RepeatedFailure, drive
from mtrc.server.ik_worker import HasFileno
from mtrc.server.recording import Recorder
from mtrc.server.relay import relay_viewer
from mtrc.server.session import CLOSE_POLICY, Hub, Limits, RuntimeLike
from mtrc.server.viewer import RobotViewer, frame_from
from mtrc.server.viewer_page import viewer_client_html

_log = logging.getLogger(__name__)

TOKEN_COOKIE: Final = "mtrc_token"
WS_PING_INTERVAL_S: Final = 3.0
"""Keepalive pings go to every websocket this often [s] (uvicorn's ``ws_ping_interval``)."""
WS_PING_TIMEOUT_S: Final = 4.0
"""A socket whose pong is this late [s] is closed (uvicorn's ``ws_ping_timeout``): a frozen page
that never closes its socket is found within interval + timeout = 7 s (docs/protocol.md: its lease
returns within 12 s)."""
YIELD_EVERY: Final = 32
"""A session's receive loop yields to the event loop after this many frames."""
NO_CLOSE_FRAME: Final = frozenset({1005, 1006})
"""Disconnect codes of a socket that ended without a closing handshake."""
WEB_DIR: Final = Path(__file__).resolve().parents[2] / "web"
"""The page's files in the source tree (``server.web_dir`` overrides)."""


class ServedRuntime(RuntimeLike, Protocol):
    """What the app needs of ``mtrc.server.runtime.Runtime`` beyond the hub's part."""

    model: Any
    axes: Any

    def start(self) -> None: ...
    def close(self, wait: Callable[[float], None] | None = None) -> None: ...
    def poll(self, now: float) -> None: ...
    def next_due(self) -> float: ...
    def answer_signal(self) -> HasFileno | None: ...


RuntimeFactory = Callable[[Settings, Clock], ServedRuntime]
ViewerFactory = Callable[[Settings, Any], RobotViewer]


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


@dataclass
class Served:
    """What the lifespan built; ``app.state.mtrc``."""

    settings: Settings
    token: str
    clock: Clock
    runtime: ServedRuntime | None = None
    hub: Hub | None = None
    viewer: RobotViewer | None = None
    ready: bool = False
    loop: asyncio.AbstractEventLoop | None = None
    tasks: list[asyncio.Task[None]] = field(default_factory=list)
    failure: MtrcError | None = None
    """The ``MtrcError`` that made start-up fail (e.g. a bridge's middleware is missing)."""

    def hold(self) -> None:
        """Stop the robot now (targets := measured) and take the lease away; thread-safe, for
        signal handlers: the work runs on the event loop."""
        loop, hub = self.loop, self.hub
        if loop is None or hub is None or loop.is_closed():
            return

        loop.call_soon_threadsafe(hub.hold)


def token_ok(given: str | None, token: str) -> bool:
    """``given`` is the pairing token (constant-time comparison)."""
    return given is not None and secrets.compare_digest(given.encode(), token.encode())


def origin_ok(origin: str | None, host: str | None) -> bool:
    """A browser's ``Origin`` names the host it was served from (scripts send none)."""
    if origin is None:
        return True
    if host is None:
        return False
    netloc = urlsplit(origin).netloc.lower()
    return netloc == host.lower()


def _given_token(query: Any, cookies: Any) -> str | None:
    value = query.get("token")
    if value is None:
        value = cookies.get(TOKEN_COOKIE)
    return value if isinstance(value, str) else None


def _forbidden_page() -> HTMLResponse:
    return HTMLResponse(
        "<!doctype html><meta charset=utf-8><title>mtrc</title>"
        "<p>This page needs the pairing token. Open the address (or scan the QR code) that "
        "<code>mtrc serve</code> printed when it started.</p>",
        status_code=403,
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

    @app.get("/healthz")
    async def healthz() -> JSONResponse:
        if not served.ready:
            return JSONResponse({"status": "starting"}, status_code=503)
        return JSONResponse({"status": "ok"})

    @app.get("/token-check")
    async def token_check(request: Request) -> JSONResponse:
        """Whether ``?token=`` is this server's pairing token: 200 or 403 (for a page whose
        websocket handshake was refused, e.g. after a restart with a new token)."""
        valid = token_ok(request.query_params.get("token"), served.token)
        return JSONResponse({"valid": valid}, status_code=200 if valid else 403)

    @app.get("/")
    async def page(request: Request) -> Response:
        if not token_ok(request.query_params.get("token"), served.token):
            return _forbidden_page()
        response = FileResponse(web_dir / "index.html", headers={"Cache-Control": "no-store"})
        _set_cookie(response, request, served.token)
        return response

    @app.get("/settings.json")
    async def page_settings(request: Request) -> JSONResponse:
        """The configured settings, read-only, for pages and scripts (an additive extension of
        docs/protocol.md; the live speed scale is in ``state.speed_scale``)."""
        if not token_ok(_given_token(request.query_params, request.cookies), served.token):
            return JSONResponse({"error": "pairing token needed"}, status_code=403)
        return JSONResponse(
            {
                "axes": {
                    "speed_scale": settings.axes.speed_scale,
                    "rate_hz": settings.axes.rate_hz,
                },
                "gesture": settings.gesture.model_dump(),
                "arm": {"safe_box": settings.arm.safe_box},
                "server": {"state_hz": server.state_hz, "viewer": server.viewer},
            },
            headers={"Cache-Control": "no-store"},
        )

    @app.get("/viewer")
    async def viewer_redirect(request: Request) -> Response:
        query = request.url.query
        return RedirectResponse("/viewer/" + (f"?{query}" if query else ""), status_code=307)

    @app.get("/viewer/")
    async def viewer_page(request: Request) -> Response:
        if served.viewer is None:
            return HTMLResponse("<p>The 3D view is off (mtrc serve --no-viewer).</p>", 404)
        if not token_ok(_given_token(request.query_params, request.cookies), served.token):
            return _forbidden_page()
        response = HTMLResponse(viewer_client_html(), headers={"Cache-Control": "no-cache"})
        _set_cookie(response, request, served.token)
        return response

    @app.websocket("/viewer")
    async def viewer_socket(websocket: WebSocket) -> None:
        viewer = served.viewer
        if viewer is None or not _socket_allowed(websocket, served.token):
            await websocket.close(code=CLOSE_POLICY)
            return
        await relay_viewer(websocket, viewer.ws_url)

    @app.websocket("/ws")
    async def session_socket(websocket: WebSocket) -> None:
        hub = served.hub
        if hub is None or not _socket_allowed(websocket, served.token, cookie=False):
            await websocket.close(code=CLOSE_POLICY)
            return
        await websocket.accept()
        await _run_session(websocket, hub)

    # the user-study screen: the supervisor's page and its API (docs/study.md)
    from mtrc.server.study_routes import study_router

    app.include_router(
        study_router(
            served,
            web_dir,
            token_ok=lambda r: token_ok(_given_token(r.query_params, r.cookies), served.token),
            forbidden=_forbidden_page,
        )
    )
    app.mount("/static", StaticFiles(directory=web_dir), name="static")
    return app


def _set_cookie(response: Response, request: Request, token: str) -> None:
    response.set_cookie(
        TOKEN_COOKIE,
        token,
        httponly=True,
        samesite="strict",
        secure=request.url.scheme == "https",
    )


def _socket_allowed(websocket: WebSocket, token: str, *, cookie: bool = True) -> bool:
    cookies = websocket.cookies if cookie else {}
    given = _given_token(websocket.query_params, cookies)
    if not token_ok(given, token):
        return False
    return origin_ok(websocket.headers.get("origin"), websocket.headers.get("host"))


async def _run_session(websocket: WebSocket, hub: Hub) -> None:
    """One session: receive frames until the socket closes (yielding to the loop every
    ``YIELD_EVERY`` frames); a second task sends."""
    client = websocket.client
    remote = f"{client.host}:{client.port}" if client else None
    session = hub.open(websocket, remote)
    sender = asyncio.create_task(session.run_sender(), name=f"mtrc-send-{session.number}")
    close_code: int | None = None
    reason = ""
    abnormal = False
    handled = 0
    try:
        while True:
            frame = await websocket.receive()
            if frame["type"] == "websocket.disconnect":
                abnormal = frame.get("code") in NO_CLOSE_FRAME
                break
            text = frame.get("text")
            if text is not None:
                verdict = hub.receive(session, text)
            else:
                verdict = hub.receive(session, frame.get("bytes") or b"", binary=True)
            if verdict.close_code is not None:
                close_code, reason = verdict.close_code, verdict.reason
                break
            handled += 1
            if handled % YIELD_EVERY == 0:
                # queued frames are received without a pause: let the other sessions and the
                # drive task (the heartbeat watchdog) run, so that one client's backlog never
                # delays another's heartbeats for long
                await asyncio.sleep(0)
    except WebSocketDisconnect:
        pass
    except Exception:
        _log.exception("session %d failed", session.number)
        close_code = 1011
    finally:
        hub.close(session, abnormal=abnormal)
        sender.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await sender
    if close_code is not None:
        with contextlib.suppress(Exception):
            await websocket.close(code=close_code, reason=reason)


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
                fields = frame.fields if frame is not None else runtime.state()
                joints = fields.get("joints") or {}
                viewer.offer(
                    frame_from(
                        joints.get("names") or names,
                        joints.get("measured") or (),
                        joints.get("target"),
                        names,
                        fields,
                    )
                )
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
