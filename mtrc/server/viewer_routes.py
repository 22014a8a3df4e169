"""The 3D view through the main port: ``GET /viewer/`` (viser's client) and ``WS /viewer``,
relayed to viser's own loopback port (``viewer.py``), so one port and one certificate cover
everything. The viser client opens its websocket without a query: the token comes from the
cookie that ``/viewer/`` sets."""

from __future__ import annotations

from fastapi import APIRouter, Request, WebSocket
from fastapi.responses import HTMLResponse, RedirectResponse, Response

from mtrc.server.auth import forbidden_page, request_ok, set_cookie, socket_allowed
from mtrc.server.relay import relay_viewer
from mtrc.server.served import Served
from mtrc.server.session import CLOSE_POLICY
from mtrc.server.viewer_page import viewer_client_html


def viewer_router(served: Served) -> APIRouter:
    """The viewer's page and websocket (404 and a refused handshake while the view is off)."""
    router = APIRouter()

    @router.get("/viewer")
    async def viewer_redirect(request: Request) -> Response:
        query = request.url.query
        return RedirectResponse("/viewer/" + (f"?{query}" if query else ""), status_code=307)

    @router.get("/viewer/")
    async def viewer_page(request: Request) -> Response:
        if served.viewer is None:
            return HTMLResponse("<p>The 3D view is off (mtrc serve --no-viewer).</p>", 404)
        if not request_ok(request, served.token):
            return forbidden_page()
        response = HTMLResponse(viewer_client_html(), headers={"Cache-Control": "no-cache"})
        set_cookie(response, request, served.token)
        return response

    @router.websocket("/viewer")
    async def viewer_socket(websocket: WebSocket) -> None:
        viewer = served.viewer
        if viewer is None or not socket_allowed(websocket, served.token):
            await websocket.close(code=CLOSE_POLICY)
            return
        await relay_viewer(websocket, viewer.ws_url)

    return router
