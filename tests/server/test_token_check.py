"""``GET /token-check``: a page whose websocket was refused learns whether its pairing token is
still this server's; and ``/viewer/`` serves viser's client with the page's pause script."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from starlette.testclient import TestClient
from test_app_harness import TOKEN, settings

from mtrc.config import Settings
from mtrc.server.app import create_app
from mtrc.server.viewer import RobotViewer
from mtrc.server.viewer_page import PACE_SCRIPT


def test_token_check_says_whether_the_token_is_valid(tmp_path: Path) -> None:
    """The right token gets 200 and valid; a wrong or missing one 403, and the page's old
    cookie does not count."""
    with TestClient(create_app(settings(tmp_path), token=TOKEN)) as client:
        ok = client.get(f"/token-check?token={TOKEN}")
        assert ok.status_code == 200 and ok.json() == {"valid": True}
        wrong = client.get("/token-check?token=an-old-token")
        assert wrong.status_code == 403 and wrong.json() == {"valid": False}
        assert client.get("/token-check").status_code == 403
        client.cookies.set("mtrc_token", TOKEN)
        assert client.get("/token-check?token=an-old-token").status_code == 403


def test_the_viewer_page_loads_the_pause_script_first(tmp_path: Path) -> None:
    """``/viewer/`` is viser's client with ``viewer-pace.js`` as the first script of its head
    (before viser's own), and the script is served."""

    def viewer(s: Settings, model: Any) -> RobotViewer:
        return RobotViewer(model, port=0)

    app = create_app(settings(tmp_path, viewer=True), token=TOKEN, viewer_factory=viewer)
    with TestClient(app) as client:
        page = client.get(f"/viewer/?token={TOKEN}")
        assert page.status_code == 200
        head = page.text.split("<head>", 1)[1]
        assert head.startswith(PACE_SCRIPT)
        assert head.index(PACE_SCRIPT) < head.index("<script data-p")
        script = client.get("/static/viewer-pace.js")
        assert script.status_code == 200 and "mtrcPace" in script.text
