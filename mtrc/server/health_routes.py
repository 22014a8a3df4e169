"""Health and settings: ``GET /healthz``, ``GET /token-check`` and ``GET /settings.json``."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse

from mtrc.server.auth import request_ok, token_ok
from mtrc.server.served import Served


def health_router(served: Served) -> APIRouter:
    """The routes a page or a script asks before (or beside) the websocket."""
    router = APIRouter()
    settings = served.settings

    @router.get("/healthz")
    async def healthz() -> JSONResponse:
        """``{"status": "ok"}`` (200) once the Runtime runs, 503 before."""
        if not served.ready:
            return JSONResponse({"status": "starting"}, status_code=503)
        return JSONResponse({"status": "ok"})

    @router.get("/token-check")
    async def token_check(request: Request) -> JSONResponse:
        """Whether ``?token=`` is this server's pairing token: 200 or 403 (for a page whose
        websocket handshake was refused, e.g. after a restart with a new token)."""
        valid = token_ok(request.query_params.get("token"), served.token)
        return JSONResponse({"valid": valid}, status_code=200 if valid else 403)

    @router.get("/settings.json")
    async def page_settings(request: Request) -> JSONResponse:
        """The configured settings, read-only, for pages and scripts (an additive extension of
        docs/protocol.md; the live speed scale is in ``state.speed_scale``)."""
        if not request_ok(request, served.token):
            return JSONResponse({"error": "pairing token needed"}, status_code=403)
        return JSONResponse(
            {
                "axes": {
                    "speed_scale": settings.axes.speed_scale,
                    "rate_hz": settings.axes.rate_hz,
                },
                "gesture": settings.gesture.model_dump(),
                "arm": {"safe_box": settings.arm.safe_box},
                "server": {"state_hz": settings.server.state_hz, "viewer": settings.server.viewer},
            },
            headers={"Cache-Control": "no-store"},
        )

    return router
