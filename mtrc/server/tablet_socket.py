"""The tablet's websocket, ``WS /ws?token=T`` (docs/protocol.md): the handshake checks (token in
the query only, ``Origin``), then one ``session.Session`` per socket on the ``Hub``."""

from __future__ import annotations

import asyncio
import contextlib
import logging
from typing import Final

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from mtrc.server.auth import socket_allowed
from mtrc.server.served import Served
from mtrc.server.session import CLOSE_POLICY, Hub

_log = logging.getLogger(__name__)

YIELD_EVERY: Final = 32
"""A session's receive loop yields to the event loop after this many frames."""
NO_CLOSE_FRAME: Final = frozenset({1005, 1006})
"""Disconnect codes of a socket that ended without a closing handshake."""


def tablet_router(served: Served) -> APIRouter:
    """``WS /ws``: closed with 1008 (HTTP 403) before anything is sent without the token, with a
    foreign ``Origin`` or before the Runtime runs."""
    router = APIRouter()

    @router.websocket("/ws")
    async def session_socket(websocket: WebSocket) -> None:
        hub = served.hub
        if hub is None or not socket_allowed(websocket, served.token, cookie=False):
            await websocket.close(code=CLOSE_POLICY)
            return
        await websocket.accept()
        await run_session(websocket, hub)

    return router


async def run_session(websocket: WebSocket, hub: Hub) -> None:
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
