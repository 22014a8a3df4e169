"""Bad input never moves the robot and never takes the server down: malformed frames get an
error frame, floods and huge frames a close, lost heartbeats and dropped sockets a stop."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest
from starlette.testclient import TestClient
from starlette.websockets import WebSocketDisconnect
from test_app_harness import HELLO, TOKEN, Talk, make_app, stopped, targets, ws_url

from mtrc.touch.protocol import MAX_FRAME_BYTES

BAD_FRAMES = {
    "malformed JSON": '{"type": "heartbeat", "t": ',
    "not an object": "[1, 2, 3]",
    "unknown type": '{"type": "teleport", "t": 1}',
    "no type": '{"t": 1}',
    "wrong field type": '{"type": "interlock", "t": 1, "engaged": "yes"}',
    "string number": '{"type": "axis", "t": 1, "joint": "FFJ3", "velocity": "1"}',
    "NaN": '{"type": "axis", "t": 1, "joint": "FFJ3", "velocity": NaN}',
    "Infinity": '{"type": "pointers", "t": 1, "events": [{"id": 1, "phase": "down", '
    '"x": Infinity, "y": 3}]}',
    "-Infinity time": '{"type": "heartbeat", "t": -Infinity}',
    "out of range": '{"type": "axis", "t": 1, "joint": "FFJ3", "velocity": 1000}',
    "unknown joint": '{"type": "axis", "t": 1, "joint": "elbow", "velocity": 0.1}',
    "step too big": '{"type": "arm", "t": 1, "step": [5, 0, 0]}',
    "all_zero unconfirmed": '{"type": "all_zero", "t": 1, "confirm": false}',
    "extra field": '{"type": "stop", "t": 1, "force": true}',
    "eleven pointers": json.dumps(
        {
            "type": "pointers",
            "t": 1,
            "events": [{"id": i, "phase": "down", "x": i, "y": i} for i in range(11)],
        }
    ),
    "oversized": '{"type": "heartbeat", "t": 1, "pad": "' + "x" * (MAX_FRAME_BYTES + 10) + '"}',
}


@pytest.fixture
def client(tmp_path: Path) -> Iterator[TestClient]:
    with TestClient(make_app(tmp_path, message_burst=60, message_rate_hz=60)) as c:
        yield c


@pytest.mark.parametrize("frame", list(BAD_FRAMES.values()), ids=list(BAD_FRAMES))
def test_bad_frame_gets_error_and_moves_nothing(client: TestClient, frame: str) -> None:
    """Each kind of bad frame from the controller, interlock held, gets a `bad_message` error
    frame; the robot's targets stay, the socket and the server stay up."""
    with client.websocket_connect(ws_url()) as ws:
        talk = Talk(ws)
        talk.control()
        talk.engage()
        before = talk.fresh_state()
        talk.raw(frame)
        error = talk.error()
        after = talk.fresh_state()  # the same socket still answers
    assert error["code"] == "bad_message"
    assert isinstance(error["detail"], str) and error["detail"]
    assert targets(after) == targets(before)
    assert client.get("/healthz").json() == {"status": "ok"}


def test_binary_frame_is_refused(client: TestClient) -> None:
    """A binary frame is refused like malformed text."""
    with client.websocket_connect(ws_url()) as ws:
        talk = Talk(ws)
        talk.control()
        before = talk.fresh_state()
        ws.send_bytes(b'{"type": "stop", "t": 1}')
        assert talk.error()["code"] == "bad_message"
        assert targets(talk.fresh_state()) == targets(before)


def test_missing_or_wrong_token_is_refused_before_anything_is_sent(client: TestClient) -> None:
    """Without the token, or with a wrong one, the handshake is refused with 1008."""
    for url in ("/ws", ws_url("wrong-token-xyz"), "/ws?token="):
        with pytest.raises(WebSocketDisconnect) as refused, client.websocket_connect(url) as ws:
            ws.receive_text()
        assert refused.value.code == 1008
    assert client.get("/healthz").status_code == 200


def test_foreign_origin_is_refused(client: TestClient) -> None:
    """A browser page from another site cannot open the socket, even with the token."""
    headers = {"origin": "http://evil.example:8000"}
    with (
        pytest.raises(WebSocketDisconnect) as refused,
        client.websocket_connect(ws_url(), headers=headers) as ws,
    ):
        ws.receive_text()
    assert refused.value.code == 1008
    with client.websocket_connect(ws_url(), headers={"origin": "http://testserver"}) as ws:
        assert Talk(ws).welcome["type"] == "welcome"


def test_second_would_be_controller_is_refused(client: TestClient) -> None:
    """While one page holds the lease, another's `control take` is refused, its commands get
    `not_controller`, and the robot does not move."""
    with client.websocket_connect(ws_url()) as one, client.websocket_connect(ws_url()) as two:
        first, second = Talk(one), Talk(two)
        first.control()
        before = second.fresh_state()
        second.send({"type": "control", "take": True})
        assert second.error()["code"] == "refused"
        second.send({"type": "axis", "joint": "FFJ3", "velocity": 1.0})
        assert second.error()["code"] == "not_controller"
        after = second.fresh_state()
        assert first.fresh_state()["role"] == "controller"
    assert after["role"] == "observer"
    assert targets(after) == targets(before)


def test_rate_limit_answers_with_an_error_and_keeps_the_socket(tmp_path: Path) -> None:
    """A burst beyond the rate limit gets one `rate_limited` error; the socket stays open (100
    frames: beyond a burst of 10 unless they took 1.5 s, below the flood limit of 120 in 1 s)."""
    app = make_app(tmp_path, message_burst=10, message_rate_hz=60)
    with TestClient(app) as client, client.websocket_connect(ws_url()) as ws:
        talk = Talk(ws)
        talk.send(HELLO)
        for _ in range(100):
            ws.send_text('{"type": "heartbeat", "t": 1}')
        assert talk.error()["code"] == "rate_limited"
        acked = False
        for _ in range(200):  # the same socket answers again once the bucket has refilled
            beat = talk.send({"type": "heartbeat"})
            acked = any(talk.next_of("state")["ack_t"] == beat for _ in range(3))
            if acked:
                break
        assert acked


def test_flood_closes_the_socket_and_stops_the_robot(client: TestClient) -> None:
    """A controller flooding the server is closed with 1008, the robot stops, the server stays
    up."""
    with client.websocket_connect(ws_url()) as ws:
        talk = Talk(ws)
        talk.control()
        talk.engage()
        for _ in range(400):
            ws.send_text('{"type": "heartbeat", "t": 1}')
        assert talk.closed_with() == 1008
    with client.websocket_connect(ws_url()) as ws:
        talk = Talk(ws)
        state = talk.fresh_state()
        assert not state["interlock"]
        assert stopped(talk.rests(state))
    assert client.get("/healthz").status_code == 200


def test_huge_frame_closes_the_socket(client: TestClient) -> None:
    """A frame far beyond 64 KiB closes the socket (1009); the server stays up."""
    with client.websocket_connect(ws_url()) as ws:
        talk = Talk(ws)
        ws.send_text("x" * (20 * MAX_FRAME_BYTES))
        assert talk.closed_with() == 1009
    assert client.get("/healthz").status_code == 200


def test_heartbeat_loss_stops_the_robot(client: TestClient) -> None:
    """When the controller's heartbeats stop (interlock still held), the robot stops within
    the watchdog's 250 ms (the state's interlock reads false) and brakes to rest, holding the
    targets it set at the stop."""
    with client.websocket_connect(ws_url()) as ws:
        talk = Talk(ws)
        talk.control()
        talk.engage()
        talk.send({"type": "axis", "joint": "lwr_arm_3_joint", "velocity": 0.3})
        talk.hold_for(0.1)
        state = talk.state_where(lambda s: not s["interlock"])  # no more heartbeats
        rest = talk.rests(state)
        held = talk.state_where(lambda s: s["t"] > rest["t"] + 200)
    assert stopped(rest)
    assert targets(held) == targets(state)


def test_socket_dropped_mid_gesture_stops_the_robot(client: TestClient) -> None:
    """A controller whose socket drops in the middle of a pinch, interlock held, stops the
    robot at once (it brakes to rest); another page sees it stopped and can take over."""
    with client.websocket_connect(ws_url()) as ws:
        talk = Talk(ws)
        talk.control()
        talk.send({"type": "mode", "mode": "synergy_absolute"})
        talk.engage()
        talk.send({"type": "amplitudes", "preset": "max"})  # the hand is on its way
        talk.send(
            {
                "type": "pointers",
                "events": [
                    {"id": 5, "phase": "down", "x": 300, "y": 300},
                    {"id": 6, "phase": "down", "x": 500, "y": 300},
                ],
            }
        )
        talk.hold_for(0.05)
    with client.websocket_connect(ws_url()) as ws:
        talk = Talk(ws)
        state = talk.fresh_state()
        assert not state["interlock"] and state["gestures"] == []
        assert stopped(talk.rests(state))
        assert talk.control()["role"] == "controller"


def test_token_is_also_checked_for_the_page(client: TestClient) -> None:
    """The page needs the token too; the error page says where to find it."""
    assert client.get("/").status_code == 403
    assert client.get("/?token=nope-nope-nope").status_code == 403
    page = client.get(f"/?token={TOKEN}")
    assert page.status_code == 200
    assert 'data-testid="touchpad"' in page.text
