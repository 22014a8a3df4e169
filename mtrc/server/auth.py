"""The pairing token (docs/protocol.md "Pairing"): from the ``token`` query parameter or the
``mtrc_token`` cookie that the page and the viewer set, compared in constant time; a websocket
whose ``Origin`` is not the served host is refused like a wrong token."""

from __future__ import annotations

import secrets
from typing import Any, Final
from urllib.parse import urlsplit

from fastapi import Request, WebSocket
from fastapi.responses import HTMLResponse, Response

TOKEN_COOKIE: Final = "mtrc_token"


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


def given_token(query: Any, cookies: Any) -> str | None:
    """The token a request gives: its ``token`` query parameter, else its cookie."""
    value = query.get("token")
    if value is None:
        value = cookies.get(TOKEN_COOKIE)
    return value if isinstance(value, str) else None


def request_ok(request: Request, token: str) -> bool:
    """The request gives the pairing token (query or cookie)."""
    return token_ok(given_token(request.query_params, request.cookies), token)


def forbidden_page() -> HTMLResponse:
    """The 403 page of a request without the pairing token."""
    return HTMLResponse(
        "<!doctype html><meta charset=utf-8><title>mtrc</title>"
        "<p>This page needs the pairing token. Open the address (or scan the QR code) that "
        "<code>mtrc serve</code> printed when it started.</p>",
        status_code=403,
    )


def set_cookie(response: Response, request: Request, token: str) -> None:
    """Give the browser the token as an http-only, same-site cookie."""
    response.set_cookie(
        TOKEN_COOKIE,
        token,
        httponly=True,
        samesite="strict",
        secure=request.url.scheme == "https",
    )


def socket_allowed(websocket: WebSocket, token: str, *, cookie: bool = True) -> bool:
    """The websocket gives the token (the cookie only when ``cookie``) and comes from the
    served host."""
    cookies = websocket.cookies if cookie else {}
    if not token_ok(given_token(websocket.query_params, cookies), token):
        return False
    return origin_ok(websocket.headers.get("origin"), websocket.headers.get("host"))
