"""The server's life: health before and after start-up, the robot held on shutdown and on
SIGINT/SIGTERM, the settings read-out, TLS, the 3D view relayed through the main port, and
`mtrc serve` / `mtrc cert` on the command line."""

from __future__ import annotations

import asyncio
import ssl
import stat
import time
from pathlib import Path
from typing import Any

import httpx
import pytest
import uvicorn
from readiness import uvicorn_thread, wait_healthy
from starlette.testclient import TestClient
from starlette.websockets import WebSocketDisconnect
from test_app_harness import TOKEN, Talk, settings, stopped, ws_url

from mtrc import cli
from mtrc.clock import Clock
from mtrc.config import Settings
from mtrc.server.app import create_app, page_urls
from mtrc.server.banner import print_banner
from mtrc.server.runtime import Runtime
from mtrc.server.tls import write_certificate
from mtrc.server.viewer import RobotViewer


class Recording:
    """Keeps the Runtime the app builds, for inspection after shutdown."""

    def __init__(self) -> None:
        self.runtime: Runtime | None = None

    def __call__(self, s: Settings, clock: Clock) -> Runtime:
        self.runtime = Runtime(s, clock, ik_inline=True)
        return self.runtime


def test_health_is_ok_only_while_running(tmp_path: Path) -> None:
    """`/healthz` answers 503 before start-up and `{"status": "ok"}` once ready."""
    app = create_app(settings(tmp_path), token=TOKEN, runtime_factory=Recording())
    assert TestClient(app).get("/healthz").status_code == 503
    with TestClient(app) as client:
        answer = client.get("/healthz")
    assert (answer.status_code, answer.json()) == (200, {"status": "ok"})


def test_shutdown_holds_the_robot_before_the_backends_close(tmp_path: Path) -> None:
    """Stopping the server while the controller moves an axis stops the robot (targets :=
    measured), then closes the backends."""
    made = Recording()
    with (
        TestClient(create_app(settings(tmp_path), token=TOKEN, runtime_factory=made)) as client,
        client.websocket_connect(ws_url()) as ws,
    ):
        talk = Talk(ws)
        talk.control()
        talk.engage()
        talk.send({"type": "axis", "joint": "lwr_arm_0_joint", "velocity": 0.5})
        talk.hold_for(0.1)
    runtime = made.runtime
    assert runtime is not None
    snap = runtime.axes.snapshot()
    assert not snap.interlock
    assert snap.target == snap.current_target
    assert all(not backend._connected for backend in runtime.backends)  # type: ignore[attr-defined]


def test_signal_hold_stops_the_robot_and_refuses_the_lease(tmp_path: Path) -> None:
    """What SIGINT/SIGTERM do first (`Served.hold`, thread-safe): the robot stops at once and
    nobody can take the lease any more."""
    app = create_app(settings(tmp_path), token=TOKEN, runtime_factory=Recording())
    with TestClient(app) as client, client.websocket_connect(ws_url()) as ws:
        talk = Talk(ws)
        talk.control()
        talk.engage()
        app.state.mtrc.hold()
        state = talk.state_where(lambda s: s["role"] == "observer")
        talk.send({"type": "control", "take": True})
        error = talk.error()
        assert error["code"] == "refused" and error["cause"] is None
    assert stopped(state)


def test_settings_readout_needs_the_token(tmp_path: Path) -> None:
    """The page reads the server's speed scale from `/settings.json` (read-only)."""
    s = settings(tmp_path)
    with TestClient(create_app(s, token=TOKEN, runtime_factory=Recording())) as client:
        assert client.get("/settings.json").status_code == 403
        shown = client.get(f"/settings.json?token={TOKEN}").json()
    assert shown["axes"]["speed_scale"] == s.axes.speed_scale


def test_viewer_is_relayed_through_the_main_port(tmp_path: Path) -> None:
    """The 3D view's page and websocket come through the main server (viser stays on
    loopback); both need the token."""

    def viewer(s: Settings, model: Any) -> RobotViewer:
        return RobotViewer(model, port=0)

    app = create_app(
        settings(tmp_path, viewer=True),
        token=TOKEN,
        runtime_factory=Recording(),
        viewer_factory=viewer,
    )
    with TestClient(app) as client:
        assert client.get("/viewer/").status_code == 403
        page = client.get(f"/viewer/?token={TOKEN}")
        assert page.status_code == 200 and "<html" in page.text.lower()
        with client.websocket_connect(ws_url()) as ws:
            assert Talk(ws).welcome["viewer_url"].startswith("/viewer/")
        with (
            pytest.raises(WebSocketDisconnect),
            client.websocket_connect("/viewer", subprotocols=["viser-v0"]) as ws,
        ):
            ws.receive_bytes()
        import viser

        protocol = f"viser-v{viser.__version__}"
        with client.websocket_connect(f"/viewer?token={TOKEN}", subprotocols=[protocol]) as ws:
            first = ws.receive_bytes()  # viser's scene, relayed
        assert len(first) > 100
        assert app.state.mtrc.viewer.server.get_host() == "127.0.0.1"


def test_tls_serves_the_page_and_healthz(tmp_path: Path) -> None:
    """With a certificate from `mtrc cert`, the server speaks HTTPS."""
    cert, key = write_certificate(tmp_path / "tls", names=["localhost", "127.0.0.1"])
    app = create_app(settings(tmp_path), token=TOKEN, runtime_factory=Recording())
    config = uvicorn.Config(
        app,
        host="127.0.0.1",
        port=0,
        ssl_certfile=str(cert),
        ssl_keyfile=str(key),
        log_level="warning",
    )
    context = ssl.create_default_context(cafile=str(cert))
    with uvicorn_thread(config) as port, httpx.Client(verify=context) as http:
        health = http.get(f"https://127.0.0.1:{port}/healthz")
        page = http.get(f"https://127.0.0.1:{port}/?token={TOKEN}")
    assert health.json() == {"status": "ok"}
    assert page.status_code == 200


def test_cert_writes_a_private_key_and_a_certificate(tmp_path: Path) -> None:
    """`mtrc cert DIR` writes a key only its owner can read and a certificate that TLS loads."""
    assert cli.main(["cert", str(tmp_path)]) == 0
    cert, key = tmp_path / "mtrc-cert.pem", tmp_path / "mtrc-key.pem"
    assert stat.S_IMODE(key.stat().st_mode) == 0o600
    ssl.create_default_context(ssl.Purpose.CLIENT_AUTH).load_cert_chain(cert, key)


def test_serve_passes_its_options_to_the_server(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """`mtrc serve` options become settings (docs/protocol.md's flags)."""
    seen: list[Settings] = []

    def serve(s: Settings) -> int:
        seen.append(s)
        return 0

    monkeypatch.setattr("mtrc.server.app.serve", serve)
    argv = ["serve", "--host", "127.0.0.1", "--port", "9001", "--token", "abcdefgh12"]
    argv += ["--viewer-port", "9002", "--no-viewer", "--record", str(tmp_path / "rec")]
    argv += ["--backend", "sim"]
    assert cli.main(argv) == 0
    (s,) = seen
    assert (s.server.host, s.server.port, s.server.token) == ("127.0.0.1", 9001, "abcdefgh12")
    assert (s.server.viewer_port, s.server.viewer) == (9002, False)
    assert s.server.record_dir == tmp_path / "rec"


def test_banner_prints_the_page_url_with_token_and_a_qr_code(tmp_path: Path) -> None:
    """The start-up banner names the page's address with the token, and draws a QR code."""
    import io

    urls = page_urls(settings(tmp_path), "tok-12345678")
    assert urls[-1] == "http://localhost:8000/?token=tok-12345678"
    out = io.StringIO()
    print_banner(urls, viewer=True, out=out)
    text = out.getvalue()
    assert urls[0] in text and "/viewer/?token=tok-12345678" in text
    assert "█" in text or "▀" in text


def test_event_loop_is_not_blocked_by_the_viewer(tmp_path: Path) -> None:
    """The view updates on its own thread: offering frames returns at once."""
    from mtrc.kinematics.model import RobotModel
    from mtrc.server.viewer import Frame

    model = RobotModel.build()
    viewer = RobotViewer(model, port=0)
    viewer.start()
    try:
        q = tuple(float(v) for v in model.home())

        async def offer() -> None:
            for _ in range(100):
                viewer.offer(Frame(q, q, (0.0, -1.0, 1.1), ()))
                await asyncio.sleep(0)

        asyncio.run(offer())
        for _ in range(100):
            if viewer.updates:
                break
            time.sleep(0.02)
        assert viewer.updates >= 1
    finally:
        viewer.close()


def test_mtrc_serve_prints_the_page_and_stops_cleanly_on_sigterm(tmp_path: Path) -> None:
    """`mtrc serve` prints the page's URL with its token and a QR code, serves the page and the
    websocket, records the session, and on SIGTERM (`docker stop`) shuts down without an error
    (uvicorn passes the signal on once it is done, the usual way to report it)."""
    import json
    import signal
    import socket
    import subprocess
    import sys

    from websockets.sync.client import connect

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    token = "serve-test-token"
    command = [sys.executable, "-m", "mtrc.cli", "serve", "--host", "127.0.0.1"]
    command += ["--port", str(port), "--token", token, "--no-viewer", "--record", str(tmp_path)]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        base = f"http://127.0.0.1:{port}"

        def alive() -> None:
            assert process.poll() is None, process.communicate()

        wait_healthy(port, alive)
        assert httpx.get(f"{base}/?token={token}").status_code == 200
        with connect(f"ws://127.0.0.1:{port}/ws?token={token}") as ws:
            assert json.loads(ws.recv(timeout=10))["type"] == "welcome"
            ws.send(json.dumps({"type": "control", "t": 1, "take": True}))
            ws.recv(timeout=10)
        process.send_signal(signal.SIGTERM)
        out, err = process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode in (0, -signal.SIGTERM), err
    assert "Traceback" not in err, err
    assert f"http://127.0.0.1:{port}/?token={token}" in out
    assert "█" in out or "▀" in out  # the QR code
    assert list(tmp_path.glob("session-*.jsonl"))


def test_viewer_shows_nothing_until_the_robot_is_measured() -> None:
    """Before joint states arrive (nulls in `state`) the view keeps its pose; measured values
    then move it, and the same values again are not redrawn."""
    from mtrc.kinematics.model import RobotModel
    from mtrc.server.viewer import frame_from
    from mtrc.touch.server_messages import JointsState, SpeedScaleState, StateSnapshot

    def snapshot(
        values: list[float | None], palm: tuple[float, float, float] | None
    ) -> StateSnapshot:
        return StateSnapshot(
            t=0.0,
            robot="ok" if palm else "initializing",
            initialized=palm is not None,
            interlock=False,
            mode=None,
            joints=JointsState(names=names, target=values, current_target=values, measured=values),
            gestures=[],
            amplitudes=(0.0, 0.0, 0.0),
            palm=palm,
            fingertips=[],
            ik=None,
            speed_scale=SpeedScaleState(value=1.0, max=1.0),
        )

    model = RobotModel.build()
    viewer = RobotViewer(model, port=0)
    viewer.start()
    try:
        names = list(model.joint_names)
        unknown = frame_from(snapshot([None] * len(names), None), names)
        assert not viewer.apply(unknown)
        home: list[float | None] = [float(v) for v in model.home()]
        known = frame_from(snapshot(home, (0.0, -1.2, 1.17)), names)
        assert viewer.apply(known)
        assert not viewer.apply(known)
    finally:
        viewer.close()
