"""Helpers for the server's websocket tests (no tests here): an app on the real Runtime with the
simulated robot, IK inline and the synthetic synergies, and small websocket conversations."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from fastapi import FastAPI
from starlette.testclient import WebSocketTestSession
from starlette.websockets import WebSocketDisconnect

from mtrc.clock import Clock
from mtrc.config import Settings, load_settings
from mtrc.server.app import create_app
from mtrc.server.runtime import Runtime

TOKEN = "test-token-0123"
SYNERGIES = Path(__file__).resolve().parents[1] / "logs" / "synergies"
HELLO = {"type": "hello", "v": 1, "width": 1000, "height": 700, "px_per_mm": 4.0, "dpr": 1}
State = dict[str, Any]


def settings(tmp_path: Path, **server: Any) -> Settings:
    """Settings for a test server: logs under ``tmp_path``, no 3D view, synthetic synergies."""
    overrides = {f"server.{key}": value for key, value in server.items()}
    return load_settings(
        **{
            "synergies.directory": SYNERGIES,
            "server.record_dir": tmp_path / "logs",
            "server.viewer": False,
            **overrides,
        }
    )


def make_app(tmp_path: Path, **server: Any) -> FastAPI:
    """The app of ``mtrc serve`` on the real Runtime (IK inline: no worker process)."""

    def runtime(s: Settings, clock: Clock) -> Runtime:
        return Runtime(s, clock, ik_inline=True)

    return create_app(settings(tmp_path, **server), token=TOKEN, runtime_factory=runtime)


def ws_url(token: str = TOKEN) -> str:
    return f"/ws?token={token}"


class Talk:
    """A websocket conversation with a client clock ``t`` [ms] that moves on by 1 per message."""

    def __init__(self, ws: WebSocketTestSession) -> None:
        self.ws = ws
        self.t = 0.0
        self.errors: list[State] = []
        self.welcome = self.next_of("welcome")
        self.said_hello = False

    def send(self, message: dict[str, Any]) -> float:
        self.said_hello = self.said_hello or message.get("type") == "hello"
        self.t += 1.0
        self.ws.send_text(json.dumps({"t": self.t, **message}))
        return self.t

    def raw(self, text: str) -> None:
        self.ws.send_text(text)

    def next_of(self, kind: str, limit: int = 400) -> State:
        """The next frame of type ``kind`` (errors met on the way are kept in ``errors``)."""
        for _ in range(limit):
            frame: State = json.loads(self.ws.receive_text())
            if frame["type"] == kind:
                return frame
            if frame["type"] == "error":
                self.errors.append(frame)
        raise AssertionError(f"no {kind} frame in {limit} frames")

    def error(self, limit: int = 400) -> State:
        """The next error frame (one already received first)."""
        if self.errors:
            return self.errors.pop(0)
        return self.next_of("error", limit)

    def state_where(self, check: Callable[[State], bool], limit: int = 300) -> State:
        """The first state for which ``check`` holds (states come at 30 Hz)."""
        for _ in range(limit):
            state = self.next_of("state")
            if check(state):
                return state
        raise AssertionError("no state satisfied the condition")

    def rests(self, state: State) -> State:
        """After a stop that ``state`` shows: the first state in which the robot has braked to
        rest (docs/protocol.md "Stopping", within 2 s); its targets are ``state``'s, fixed at the
        stop."""
        rest = self.state_where(lambda s: s["joints"]["target"] == s["joints"]["current_target"])
        assert targets(rest) == targets(state), "the targets changed while braking"
        return rest

    def fresh_state(self) -> State:
        """A state that reflects everything sent so far (it echoes a new heartbeat; a page
        that has not said hello says it first: nothing else counts before it)."""
        if not self.said_hello:
            self.send(HELLO)
        beat = self.send({"type": "heartbeat"})
        return self.state_where(lambda s: s["ack_t"] == beat)

    def control(self, hello: dict[str, Any] | None = None) -> State:
        """Say hello, take the lease, wait until it is granted and the robot initialised."""
        self.send(hello or HELLO)
        self.send({"type": "control", "take": True})
        return self.state_where(lambda s: s["role"] == "controller" and s["initialized"])

    def engage(self) -> State:
        """Engage the interlock (and keep it engaged by heartbeats from the caller)."""
        self.send({"type": "interlock", "engaged": True})
        return self.state_where(lambda s: s["interlock"])

    def hold_for(self, seconds: float) -> None:
        """Keep the interlock alive with heartbeats for ``seconds`` of wall time."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.send({"type": "heartbeat"})
            time.sleep(0.03)

    def closed_with(self, limit: int = 2000) -> int:
        """Read until the server closes the socket; its close code."""
        try:
            for _ in range(limit):
                self.ws.receive_text()
        except WebSocketDisconnect as closed:
            return int(closed.code)
        raise AssertionError("the server did not close the socket")


def targets(state: State) -> dict[str, float]:
    joints = state["joints"]
    return dict(zip(joints["names"], joints["target"], strict=True))


def stopped(state: State) -> bool:
    """The robot is stopped: interlock off and every current target at its target."""
    joints = state["joints"]
    return not state["interlock"] and joints["target"] == joints["current_target"]
