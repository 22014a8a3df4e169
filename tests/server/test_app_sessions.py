"""Sessions over the real app: a reloading page gets its lease back, every session is recorded
as a replayable touch log (invalid frames included), old logs are pruned."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

from starlette.testclient import TestClient
from test_app_harness import HELLO, State, Talk, make_app, settings, stopped, targets, ws_url

from mtrc.names import HAND_JOINTS
from mtrc.server.replay import read_entries, replay_records
from mtrc.touch.log import read_log_header, read_touch_log


def test_reloaded_page_gets_its_lease_back(tmp_path: Path) -> None:
    """A controller whose socket closes stops the robot at once; for 10 s nobody else gets the
    lease, and the same page (same client_id) gets it back just by saying hello."""
    with TestClient(make_app(tmp_path)) as client:
        hello = {**HELLO, "client_id": "page-A"}
        with client.websocket_connect(ws_url()) as ws:
            talk = Talk(ws)
            talk.control(hello)
            talk.engage()
        with client.websocket_connect(ws_url()) as ws:
            intruder = Talk(ws)
            intruder.send({**HELLO, "client_id": "page-B"})
            intruder.send({"type": "control", "take": True})
            assert intruder.error()["code"] == "refused"
            assert stopped(intruder.fresh_state())
            with client.websocket_connect(ws_url()) as again:
                page = Talk(again)
                page.send(hello)
                state = page.state_where(lambda s: s["role"] == "controller")
                assert not state["interlock"]  # engaging again is the page's own act
                assert intruder.fresh_state()["role"] == "observer"


def test_kept_lease_expires(tmp_path: Path) -> None:
    """After the reconnection window another page may take the lease."""
    with TestClient(make_app(tmp_path, reconnect_s=0.2)) as client:
        with client.websocket_connect(ws_url()) as ws:
            Talk(ws).control({**HELLO, "client_id": "page-A"})
        time.sleep(0.3)
        with client.websocket_connect(ws_url()) as ws:
            other = Talk(ws)
            assert other.control({**HELLO, "client_id": "page-B"})["role"] == "controller"


def test_session_is_recorded_as_a_replayable_touch_log(tmp_path: Path) -> None:
    """Every frame is in the session's log, line by line as it arrives: valid messages with
    `rt`, malformed ones, a message before `hello` and an observer's commands as `invalid` lines;
    the log reads back."""
    with TestClient(make_app(tmp_path)) as client, client.websocket_connect(ws_url()) as ws:
        talk = Talk(ws)
        talk.send({"type": "stop"})  # before hello: refused
        assert "hello first" in talk.error()["detail"]
        talk.send(HELLO)
        talk.send({"type": "stop"})  # as an observer: refused
        talk.error()
        talk.control()
        talk.raw("{broken")
        talk.error()
        talk.send({"type": "mode", "mode": "axes"})
        talk.fresh_state()
        logs = sorted((tmp_path / "logs").glob("session-*.jsonl"))
        assert len(logs) == 1
        written = logs[0].read_text().splitlines()  # already there while the socket lives
        assert any('"mode":"axes"' in line for line in written)
    header = read_log_header(logs[0])
    assert header is not None and header["mtrc"] and header["created"]
    entries = list(read_touch_log(logs[0]))
    kinds = [e.message.type if e.message else "invalid" for e in entries]
    assert kinds[:6] == ["invalid", "hello", "invalid", "hello", "control", "invalid"]
    assert "mode" in kinds and "heartbeat" in kinds
    invalid = [e.invalid for e in entries if e.invalid is not None]
    assert invalid[0].error.startswith("bad_message: hello first")
    assert invalid[1].error.startswith("not_controller")
    assert "not valid JSON" in invalid[2].error
    assert all(e.rt is not None for e in entries if e.message is not None)
    lines = [json.loads(line) for line in logs[0].read_text().splitlines()]
    assert lines[2]["type"] == "hello" and lines[2]["width"] == HELLO["width"]


def test_old_logs_are_pruned(tmp_path: Path) -> None:
    """Session logs beyond the retention (age and count) are deleted at start-up; other files
    in the folder are left alone."""
    logs = tmp_path / "logs"
    logs.mkdir()
    old = logs / "session-20200101-000000-0001.jsonl"
    old.write_text("{}\n")
    os.utime(old, (time.time() - 40 * 86400,) * 2)
    recent = [logs / f"session-20260101-00000{i}-0001.jsonl" for i in range(3)]
    for i, path in enumerate(recent):
        path.write_text("{}\n")
        os.utime(path, (time.time() - 100 + i,) * 2)
    other = logs / "notes.txt"
    other.write_text("keep me")
    with TestClient(make_app(tmp_path, record_keep_days=30, record_keep_files=2)):
        pass
    assert not old.exists()
    assert not recent[0].exists()
    assert recent[1].exists() and recent[2].exists()
    assert other.exists()


def _live_pinch(folder: Path) -> tuple[State, Path]:
    """A live pinch session in a server recording to ``folder``: its last state and its log."""
    with TestClient(make_app(folder)) as client, client.websocket_connect(ws_url()) as ws:
        talk = Talk(ws)
        talk.control()
        talk.send({"type": "mode", "mode": "synergy_absolute"})
        talk.engage()
        talk.send(
            {
                "type": "pointers",
                "events": [
                    {"id": 1, "phase": "down", "x": 400, "y": 300},
                    {"id": 2, "phase": "down", "x": 600, "y": 320},
                ],
            }
        )
        talk.hold_for(0.35)
        for k in range(1, 6):
            talk.send(
                {
                    "type": "pointers",
                    "events": [{"id": 2, "phase": "move", "x": 600 + 30 * k, "y": 320}],
                }
            )
        live = talk.fresh_state()
    (log,) = (folder / "logs").glob("session-*.jsonl")
    return live, log


def test_recorded_session_replays_to_the_same_hand_targets(tmp_path: Path) -> None:
    """A live pinch session's log, replayed by `mtrc replay`'s engine, ends with the same
    gestures' amplitudes and the same hand targets as the live robot had.

    The session is tried again (at most three times) when the live dead-man fired: on a loaded
    machine this test's own heartbeats can come late, and the live server then stops the hand
    at a moment of its clock that the log does not record (replay sees the gap only at the next
    message), so the two need not agree then; that is the dead-man working, not replay."""
    for attempt in range(3):
        live, log = _live_pinch(tmp_path / f"try{attempt}")
        if live["interlock"]:
            break
    assert live["interlock"], "the dead-man fired in each of three tries"
    *_, last = replay_records(read_entries(log), settings(tmp_path / f"try{attempt}"))
    assert live["amplitudes"] != [0.0, 0.0, 0.0]
    assert last["amplitudes"] == live["amplitudes"]
    assert {n: last["targets"][n] for n in HAND_JOINTS} == {
        n: targets(live)[n] for n in HAND_JOINTS
    }
