"""The hub's state fan-out: a slow client gets only the latest state and never holds up the
others; a client that stops reading cannot make the server queue without bound."""

from __future__ import annotations

import asyncio
import json
from typing import Any

from mtrc.server.session import OUTBOX_LIMIT, Hub
from mtrc.touch.protocol import ClientMessage
from mtrc.touch.server_messages import JointsState, SpeedScaleState, StateSnapshot

HELLO = '{"type": "hello", "t": 0, "v": 1, "width": 1000, "height": 700, "px_per_mm": 4, "dpr": 1}'


class CountingRuntime:
    """A stand-in Runtime whose state counts the broadcasts."""

    def __init__(self) -> None:
        self.n = 0
        self.handled: list[str] = []
        self.lost = 0

    def poll(self, now: float) -> None:
        pass

    def handle(self, message: ClientMessage, now: float) -> None:
        self.handled.append(message.type)

    def controller_lost(self, now: float) -> None:
        self.lost += 1

    def snapshot(self) -> StateSnapshot:
        self.n += 1
        return StateSnapshot(
            t=float(self.n),
            robot="ok",
            initialized=True,
            interlock=False,
            mode=None,
            joints=JointsState(names=[], target=[], current_target=[], measured=[]),
            gestures=[],
            amplitudes=(0.0, 0.0, 0.0),
            palm=None,
            fingertips=[],
            ik=None,
            speed_scale=SpeedScaleState(value=1.0, max=1.0),
        )

    def welcome(self) -> dict[str, Any]:
        return {"type": "welcome", "v": 1, "joints": [], "synergies": [], "modes": []}


class Link:
    """A socket that records what was sent; a stuck one never finishes a send."""

    def __init__(self, stuck: bool = False) -> None:
        self.sent: list[dict[str, Any]] = []
        self.stuck = stuck
        self._never = asyncio.Event()

    async def send_text(self, data: str) -> None:
        if self.stuck:
            await self._never.wait()
        self.sent.append(json.loads(data))

    async def close(self, code: int = 1000, reason: str | None = None) -> None:
        pass


def test_slow_client_gets_latest_state_only_and_others_are_not_delayed() -> None:
    """With one client stuck mid-send, the other receives every broadcast; the stuck one keeps
    at most one state waiting (the newest), not a queue."""

    async def run() -> None:
        runtime = CountingRuntime()
        hub = Hub(runtime, lambda: 1.0)
        slow_link, fast_link = Link(stuck=True), Link()
        slow, fast = hub.open(slow_link), hub.open(fast_link)
        tasks = [asyncio.create_task(s.run_sender()) for s in (slow, fast)]
        for _ in range(50):
            hub.broadcast()
            await asyncio.sleep(0)
            await asyncio.sleep(0)
        states = [f for f in fast_link.sent if f["type"] == "state"]
        assert [s["t"] for s in states] == [float(i) for i in range(1, 51)]
        assert all(s["role"] == "observer" and s["ack_t"] is None for s in states)
        assert slow.pending() <= 1
        for task in tasks:
            task.cancel()

    asyncio.run(run())


def test_unread_error_frames_are_bounded() -> None:
    """A client that sends garbage but never reads gets at most OUTBOX_LIMIT error frames
    queued; the rest are dropped instead of growing memory."""

    async def run() -> None:
        hub = Hub(CountingRuntime(), lambda: 1.0)
        session = hub.open(Link(stuck=True))
        for _ in range(OUTBOX_LIMIT * 3):
            hub.receive(session, "not json")
        assert session.pending() <= OUTBOX_LIMIT

    asyncio.run(run())


def test_observer_heartbeats_do_not_reach_the_runtime() -> None:
    """An observer's heartbeat only sets its own ack_t; the controller's go to the Runtime's
    watchdog."""

    async def run() -> None:
        runtime = CountingRuntime()
        hub = Hub(runtime, lambda: 1.0)
        observer, controller = hub.open(Link()), hub.open(Link())
        for session in (observer, controller):
            hub.receive(session, HELLO)
        hub.receive(controller, '{"type": "control", "t": 1, "take": true}')
        hub.receive(observer, '{"type": "heartbeat", "t": 7}')
        hub.receive(controller, '{"type": "heartbeat", "t": 9}')
        assert runtime.handled == ["hello", "heartbeat"]  # the controller's, at the grant
        assert (observer.ack_t, controller.ack_t) == (7, 9)
        hub.close(controller)
        assert runtime.lost == 1

    asyncio.run(run())
