"""The attacks of issue 16 replayed over a real socket, the server on uvicorn as `mtrc serve`
runs it (keepalive pings, frame limit), each against the defect it once found: a flood from
another process, a full record disk, an integer of 5000 digits, messages before `hello`, a frozen
page that never closes its socket, and a hung IK worker (the real worker process, SIGSTOP)."""

from __future__ import annotations

import json
import logging
import multiprocessing
import os
import signal
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from socket_harness import WAIT_S, Page, State, mtrc_serve, on_uvicorn, page_on, wait_for
from test_app_harness import TOKEN, make_app, settings, targets

from mtrc.server import recording
from mtrc.server.app import create_app
from mtrc.touch.log import TouchLogWriter, read_touch_log

HERE = Path(__file__).resolve().parent


def session_logs(tmp_path: Path) -> list[Path]:
    return sorted((tmp_path / "logs").glob("session-*.jsonl"))


def replays(log: Path, tmp_path: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "mtrc.cli", "replay", str(log), "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


# --------------------------------------------------------------------------------------------
# 1. Flood


def test_a_flood_is_closed_with_1008_and_the_controller_keeps_its_interlock(
    tmp_path: Path,
) -> None:
    """Another process sends heartbeats as fast as it can to `mtrc serve` (a process of its
    own): the server closes it with 1008 and says so in the operator log, its dropped frames
    cost the log a summary line per second (not a line each), and meanwhile the controller's
    interlock is never dropped."""
    with (
        mtrc_serve(tmp_path, TOKEN) as (port, _, err),
        page_on(port, TOKEN) as controller,
    ):
        controller.take_control()
        controller.engage()
        engaged_from, beats_from = len(controller.states), len(controller.rtt_ms)
        flood = subprocess.run(
            [sys.executable, str(HERE / "flooder.py"), str(port), TOKEN],
            capture_output=True,
            text=True,
            timeout=WAIT_S * 3,
            check=False,
        )
        result = json.loads(flood.stdout)
        seen = len(controller.states)
        assert wait_for(lambda: len(controller.states) > seen + 10)  # it goes on afterwards
        during = controller.states[engaged_from:]
        rtt = sorted(controller.rtt_ms[beats_from:])
        print(  # a figure for the report, not an assertion (it depends on the machine)
            f"\nflood of {result['sent']} frames closed after {result['seconds']:.2f} s; "
            f"controller heartbeat round trip p50 {rtt[len(rtt) // 2]:.1f} ms, "
            f"max {rtt[-1]:.1f} ms over {len(rtt)} heartbeats meanwhile"
        )
        assert controller.close_code is None
    assert result["code"] == 1008, flood.stderr
    assert all(state["interlock"] for state in during), "the controller was dropped"
    assert "session 2 closed (1008): more than 800 frames in 1 s" in err.read_text()
    flood_log = session_logs(tmp_path)[-1]
    lines = [json.loads(line) for line in flood_log.read_text().splitlines()]
    summaries = [line for line in lines if "frames dropped" in line.get("error", "")]
    assert result["sent"] > len(lines)
    assert 1 <= len(summaries) <= 3
    assert len(lines) <= 2 * 400 + 5  # at most the flood limit of messages, plus the summaries


# --------------------------------------------------------------------------------------------
# 2. A full record disk


DISK_FULL = threading.Event()
"""Set by the test: from then on every log write hits a full disk."""


class FillingDisk(TouchLogWriter):
    """A touch log on a disk that fills up when ``DISK_FULL`` is set: its file is then swapped
    for /dev/full, where every flush fails with ENOSPC, as on a full disk."""

    def _line(self, obj: Any) -> None:
        if DISK_FULL.is_set() and self._file is not None and self._file.name != "/dev/full":
            self._file.close()
            self._file = open("/dev/full", "a", encoding="utf-8")  # noqa: SIM115
        super()._line(obj)


@pytest.fixture
def filling_disk(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    DISK_FULL.clear()
    monkeypatch.setattr(recording, "TouchLogWriter", FillingDisk)
    yield
    DISK_FULL.clear()


def test_a_full_record_disk_stops_the_recording_not_the_session(
    tmp_path: Path, filling_disk: None, caplog: pytest.LogCaptureFixture
) -> None:
    """The disk fills up mid-session: the page gets an error frame, `state.recording` says
    recording stopped and why, the operator log says so once, and the controller goes on
    driving the robot with its interlock held."""
    caplog.set_level(logging.INFO, logger="mtrc.operator")
    with on_uvicorn(make_app(tmp_path)) as port, page_on(port, TOKEN) as page:
        page.take_control()
        assert page.state is not None and page.state["recording"] == {"on": True, "detail": None}
        page.engage()
        DISK_FULL.set()
        page.send("mode", mode="axes")
        error = page.wait_error(lambda e: e["code"] == "recording_stopped", "recording stopped")
        state = page.wait_state(lambda s: not s["recording"]["on"], "recording off")
        before = targets(state)["FFJ3"]
        page.send("axis", joint="FFJ3", velocity=0.3)
        moved = page.wait_state(lambda s: targets(s)["FFJ3"] > before + 0.05, "FFJ3 moving")
        page.send("axis", joint="FFJ3", velocity=0.0)
        assert page.close_code is None
    assert "disk is full" in error["detail"]
    assert "disk is full" in state["recording"]["detail"]
    assert moved["interlock"] and moved["robot"] == "ok"
    stopped_lines = [r for r in caplog.records if "recording stopped" in r.getMessage()]
    assert len(stopped_lines) == 1


# --------------------------------------------------------------------------------------------
# 3. Integers of more than 4300 digits, and 6. messages before hello


def test_an_integer_of_5000_digits_is_a_bad_message_recorded_as_invalid(tmp_path: Path) -> None:
    """Python refuses to convert integers of more than 4300 digits: such a frame gets
    `bad_message`, is recorded as `invalid`, and the session goes on."""
    huge = '{"type": "heartbeat", "t": ' + "9" * 5000 + "}"
    with on_uvicorn(make_app(tmp_path)) as port, page_on(port, TOKEN) as page:
        page.take_control()
        page.raw(huge)
        error = page.wait_error(lambda e: "digits" in e["detail"], "about the digits")
        page.send("mode", mode="axes")
        page.wait_state(lambda s: s["mode"] == "axes", "axes mode after it")
        assert page.close_code is None
    assert error["code"] == "bad_message"
    (log,) = session_logs(tmp_path)
    invalid = [e.invalid for e in read_touch_log(log) if e.invalid is not None]
    assert any("digits" in record.error for record in invalid)
    assert replays(log, tmp_path).returncode == 0


def test_messages_before_hello_are_refused_and_the_log_replays(tmp_path: Path) -> None:
    """A client that takes the lease and moves before saying hello gets `bad_message` ("hello
    first") for each message, changes nothing, and its recorded log replays."""
    with on_uvicorn(make_app(tmp_path)) as port, page_on(port, TOKEN) as page:
        for kind, fields in [
            ("control", {"take": True}),
            ("interlock", {"engaged": True}),
            ("axis", {"joint": "FFJ3", "velocity": 0.5}),
        ]:
            page.send(kind, **fields)
        assert wait_for(lambda: len(page.errors) >= 3)
        page.send("hello", v=1, width=1000, height=700, px_per_mm=4.0, dpr=1)
        page.send("heartbeat", t=12345.0)
        state = page.wait_state(lambda s: s["ack_t"] == 12345.0, "the heartbeat echoed")
    assert [e["code"] for e in page.errors] == ["bad_message"] * 3
    assert all("hello first" in e["detail"] for e in page.errors)
    assert state["role"] == "observer" and not state["interlock"]
    (log,) = session_logs(tmp_path)
    messages = [e.message.type for e in read_touch_log(log) if e.message is not None]
    assert messages[0] == "hello"
    done = replays(log, tmp_path)
    assert done.returncode == 0, done.stderr


# --------------------------------------------------------------------------------------------
# 4. A frozen page that never closes its socket


def test_a_frozen_pages_lease_comes_back_without_its_socket_closing(tmp_path: Path) -> None:
    """The controller's page freezes (its process stopped: the socket stays open, nothing
    answers): the robot stops at once, the keepalive pings find the dead socket, and another
    page gets the lease well before the old 40 s."""
    with on_uvicorn(make_app(tmp_path)) as port:
        frozen = subprocess.Popen(
            [sys.executable, str(HERE / "frozen_page.py"), str(port), TOKEN],
            stdout=subprocess.PIPE,
            text=True,
        )
        try:
            assert frozen.stdout is not None
            assert frozen.stdout.readline().strip() == "controller"
            with page_on(port, TOKEN) as other:
                other.send("hello", v=1, width=1000, height=700, px_per_mm=4.0, dpr=1)
                other.send("control", take=True)
                other.wait_error(lambda e: e["code"] == "refused", "refused while it holds it")
                os.kill(frozen.pid, signal.SIGSTOP)
                other.wait_state(lambda s: not s["interlock"], "the robot stopped")

                def granted() -> bool:
                    other.send("control", take=True)
                    return wait_for(lambda: _role(other) == "controller", timeout=0.5)

                assert wait_for(granted, timeout=30.0), "the lease never came back"
        finally:
            frozen.kill()
            frozen.wait(timeout=30)


def _role(page: Page) -> str | None:
    state = page.state
    return None if state is None else str(state["role"])


# --------------------------------------------------------------------------------------------
# 5. A hung IK worker


def _ik_workers() -> set[int]:
    return {
        p.pid
        for p in multiprocessing.active_children()
        if p.name == "mtrc-ik-worker" and p.pid is not None
    }


def test_a_hung_ik_worker_is_reported_and_replaced_and_the_arm_follows_again(
    tmp_path: Path,
) -> None:
    """The real IK worker process is stopped (SIGSTOP) while the arm moves: the next job is
    reported in `state.ik` (not ok, error code 3, a sentence), the worker is replaced, and the
    palm follows the tele-op buttons again."""
    app = create_app(settings(tmp_path), token=TOKEN)  # the real Runtime: IK in its process
    with on_uvicorn(app) as port, page_on(port, TOKEN) as page:
        page.take_control()
        page.engage()

        def answered() -> bool:  # a step now and then (the worker starts up meanwhile)
            if page.state is not None and not page.state["interlock"]:
                page.send("interlock", engaged=True)  # a loaded machine may trip it
            page.send("arm", step=[0.0, 0.0, -0.01])
            return wait_for(lambda: (page.state or {}).get("ik") is not None, timeout=5.0)

        assert wait_for(answered, timeout=4 * WAIT_S), "never a first IK answer"
        (worker,) = _ik_workers()
        try:
            os.kill(worker, signal.SIGSTOP)
            page.send("arm", step=[0.0, 0.0, -0.01])
            failed = page.wait_state(_hung_report, "ik 3 with its sentence")
            assert wait_for(lambda: bool(_ik_workers() - {worker})), "no new worker"
            before = page.wait_state(lambda s: True, "a state")

            def follows() -> bool:  # a step now and then, until the arm moves with IK ok
                if page.state is not None and not page.state["interlock"]:
                    page.send("interlock", engaged=True)  # a loaded machine may trip it
                page.send("arm", step=[0.01, 0.0, 0.0])
                return wait_for(lambda: _follows(before, page.state), timeout=2.0)

            assert wait_for(follows, timeout=4 * WAIT_S), "the arm never followed again"
            moved = page.state
            assert moved is not None
        finally:
            if worker in _ik_workers():
                os.kill(worker, signal.SIGKILL)
    assert failed["ik"]["ok"] is False and failed["ik"]["detail"]
    assert worker not in _ik_workers()
    assert moved["ik"]["ok"]


def _hung_report(state: State) -> bool:
    ik = state["ik"] or {}
    return ik.get("error_code") == 3 and "hung" in str(ik.get("detail"))


def _follows(before: State, now: State | None) -> bool:
    """IK answers ok and some arm joint's target moved by more than 1 mrad since ``before``."""
    if now is None or not (now["ik"] or {}).get("ok"):
        return False
    old, new = targets(before), targets(now)
    return any(abs(new[name] - old[name]) > 1e-3 for name in old if name.startswith("lwr_arm"))
