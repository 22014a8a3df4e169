"""One typed snapshot per broadcast: every page gets the same state (completed with its own
role, heartbeat echo and recording), it is the Runtime's snapshot as the wire model `State`
reads it, and the 3D view draws that same snapshot."""

from __future__ import annotations

import asyncio
import json
import math
from typing import Any

from mtrc.clock import VirtualClock
from mtrc.config import load_settings
from mtrc.kinematics.model import RobotModel
from mtrc.server.runtime import Runtime
from mtrc.server.session import Hub
from mtrc.server.viewer import frame_from
from mtrc.server.wire import StateFrame
from mtrc.touch.server_messages import State, StateSnapshot

HELLO = '{"type": "hello", "t": 0, "v": 1, "width": 1000, "height": 700, "px_per_mm": 4, "dpr": 1}'


class Link:
    """A socket that keeps what was sent."""

    def __init__(self) -> None:
        self.sent: list[str] = []

    async def send_text(self, data: str) -> None:
        self.sent.append(data)

    async def close(self, code: int = 1000, reason: str | None = None) -> None:
        pass


def _states(link: Link) -> list[str]:
    return [text for text in link.sent if json.loads(text)["type"] == "state"]


def _broadcast(model: RobotModel) -> tuple[StateFrame, list[str], list[str]]:
    """A Runtime on the simulated robot, initialised; a controller (who sent a heartbeat) and
    an observer; one broadcast. Returns the frame and each page's state texts."""
    clock = VirtualClock()
    runtime = Runtime(load_settings(), clock, ik_inline=True, model=model)
    runtime.start()
    try:
        for _ in range(30):
            runtime.poll(clock.advance(0.01))

        async def run() -> tuple[StateFrame, list[str], list[str]]:
            hub = Hub(runtime, clock.now)
            controller_link, observer_link = Link(), Link()
            controller, observer = hub.open(controller_link), hub.open(observer_link)
            senders = [asyncio.create_task(s.run_sender()) for s in (controller, observer)]
            hub.receive(controller, HELLO)
            hub.receive(controller, '{"type": "control", "t": 1, "take": true}')
            hub.receive(controller, '{"type": "heartbeat", "t": 250.5}')
            frame = hub.broadcast()
            assert frame is not None
            for _ in range(5):
                await asyncio.sleep(0)
            for task in senders:
                task.cancel()
            return frame, _states(controller_link), _states(observer_link)

        return asyncio.run(run())
    finally:
        runtime.close()


def _shared(text: str) -> dict[str, Any]:
    fields: dict[str, Any] = json.loads(text)
    for key in ("role", "ack_t", "recording"):
        fields.pop(key, None)
    return fields


def test_every_page_gets_the_one_snapshot_completed_with_its_own_fields(
    model: RobotModel,
) -> None:
    frame, controller, observer = _broadcast(model)
    assert len(controller) == 1 and len(observer) == 1
    mine, theirs = State.model_validate_json(controller[0]), State.model_validate_json(observer[0])
    assert (mine.role, mine.ack_t) == ("controller", 250.5)
    assert (theirs.role, theirs.ack_t) == ("observer", None)
    # the same bytes up to the per-page fields, and those are the snapshot's encoding
    head = controller[0][: controller[0].index(',"role":')]
    assert observer[0].startswith(head + ',"role":')
    assert _shared(controller[0]) == json.loads(frame.snapshot.model_dump_json())
    # the wire model reads back the snapshot the Runtime built
    assert StateSnapshot.model_validate(_shared(controller[0])) == frame.snapshot
    joints = frame.snapshot.joints
    assert mine.initialized and len(joints.names) == len(model.joint_names)
    assert all(value is not None for value in joints.measured)


def test_the_3d_view_draws_the_snapshot_the_pages_get(model: RobotModel) -> None:
    frame, controller, _ = _broadcast(model)
    sent = State.model_validate_json(controller[0]).joints
    view = frame_from(frame.snapshot, list(model.joint_names))
    index = {name: i for i, name in enumerate(sent.names)}
    for name, measured, target in zip(model.joint_names, view.measured, view.target, strict=True):
        sent_measured, sent_target = sent.measured[index[name]], sent.target[index[name]]
        assert sent_measured is not None and sent_target is not None
        assert math.isclose(measured, sent_measured, abs_tol=0.0)
        assert math.isclose(target, sent_target, abs_tol=0.0)
