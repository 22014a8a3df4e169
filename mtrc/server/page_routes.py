"""The tablet page's routes: ``GET /?token=T`` (``web/index.html``, setting the token cookie)
and its files under ``/static/``."""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter, Request
from fastapi.responses import FileResponse, Response
from fastapi.staticfiles import StaticFiles

from mtrc.server.auth import forbidden_page, set_cookie, token_ok
from mtrc.server.served import Served


def page_router(served: Served, web_dir: Path) -> APIRouter:
    """``GET /``: the page for the pairing token, a 403 page without it."""
    router = APIRouter()

    @router.get("/")
    async def page(request: Request) -> Response:
        if not token_ok(request.query_params.get("token"), served.token):
            return forbidden_page()
        response = FileResponse(web_dir / "index.html", headers={"Cache-Control": "no-store"})
        set_cookie(response, request, served.token)
        return response

    return router


def static_files(web_dir: Path) -> StaticFiles:
    """The page's files, to mount at ``/static``."""
    return StaticFiles(directory=web_dir)
