"""A user study from two browsers, by touch: the supervisor's page enrolls a participant and
runs trials while the tablet is driven; the tablet shows the task with its timer, and the
questionnaire after each condition; everything lands in the study store."""

from __future__ import annotations

import json
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import uvicorn
from conftest import SYNERGIES, TOKEN, Served, Tablet, new_tablet
from playwright.sync_api import Browser

from mtrc.config import load_settings
from mtrc.server.app import create_app
from mtrc.study.questionnaire import TLX_PAIRS
from mtrc.study.store import StudyStore

PLAN = """
[study]
name = "two-screens"
repetitions = 1

[[conditions]]
name = "absolute"
approach = "synergy_absolute"

[[conditions]]
name = "relative"
approach = "synergy_relative"
settings = { synergy = "g2", speed_scale = 0.5 }

[[tasks]]
name = "pinch"
text = "Pinch the ball between thumb and first finger."

[questionnaire]
tlx_weighted = true
"""


@pytest.fixture(scope="module")
def study_server() -> Iterator[tuple[Served, Path]]:
    """A server of its own (its record directory holds the study store)."""
    with tempfile.TemporaryDirectory() as logs:
        settings = load_settings(
            **{
                "synergies.directory": SYNERGIES,
                "server.record_dir": Path(logs),
                "server.viewer": False,
            }
        )
        app = create_app(settings, token=TOKEN)
        server = uvicorn.Server(
            uvicorn.Config(
                app, host="127.0.0.1", port=0, ws_per_message_deflate=False, log_level="warning"
            )
        )
        thread = threading.Thread(target=server.run, daemon=True)
        thread.start()
        deadline = time.monotonic() + 120
        while not server.started and thread.is_alive() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert server.started, "the server did not start"
        try:
            yield Served(server.servers[0].sockets[0].getsockname()[1]), Path(logs)
        finally:
            server.should_exit = True
            thread.join(timeout=30)


def _text(page: Tablet, testid: str, fragment: str, timeout_ms: float = 30000) -> None:
    page.page.wait_for_function(
        "([id, f]) => { const e = document.querySelector(`[data-testid='${id}']`);"
        " return !!e && e.textContent.includes(f); }",
        arg=[testid, fragment],
        timeout=timeout_ms,
    )


def _type(page: Tablet, testid: str, text: str) -> None:
    page.tap(testid)
    page.page.keyboard.type(text)


def _start(desk: Tablet, tablet: Tablet) -> None:
    """Start the next trial and wait for the desk's answer: the trial running, or a refusal in
    the message line. A refusal because the tablet had lost its lease for a moment (a loaded
    machine's late keepalive) is tapped again (at most twice) once the tablet shows control
    again, as a supervisor would."""
    for _ in range(3):
        desk.page.evaluate("document.querySelector('[data-testid=study-message]').textContent=''")
        desk.tap("trial-start")
        desk.page.wait_for_function(
            "() => { const t = (id) => document.querySelector(`[data-testid='${id}']`)"
            ".textContent; return t('trial-current').includes('Running: ')"
            " || t('study-message').trim() !== ''; }",
            timeout=90000,
        )
        if "Running: " in desk.page.get_by_test_id("trial-current").inner_text():
            return
        message = desk.page.get_by_test_id("study-message").inner_text()
        assert "no tablet holds control" in message, message
        tablet.wait("s.role === 'controller'", 60000)
    raise AssertionError("the trial never started")


def _answer_questionnaire(tablet: Tablet, tlx: int, rating: int) -> None:
    tablet.page.get_by_test_id("questionnaire").wait_for(timeout=30000)
    for key in ("mental", "physical", "temporal", "performance", "effort", "frustration"):
        cell = tablet.page.get_by_test_id(f"tlx-{key}-{tlx}")
        cell.scroll_into_view_if_needed()
        tablet.tap_on(cell)
    for a, b in TLX_PAIRS:  # the weighted TLX: always the first of each pair
        cell = tablet.page.get_by_test_id(f"pair-{a}-{b}-0")
        cell.scroll_into_view_if_needed()
        tablet.tap_on(cell)
    for question in ("difficulty", "help", "intuitive"):
        cell = tablet.page.get_by_test_id(f"q-{question}-{rating}")
        cell.scroll_into_view_if_needed()
        tablet.tap_on(cell)
    submit = tablet.page.get_by_test_id("questionnaire-submit")
    submit.scroll_into_view_if_needed()
    assert submit.is_enabled()
    tablet.tap_on(submit)
    tablet.page.get_by_test_id("questionnaire").wait_for(state="detached", timeout=30000)


def test_a_study_run_from_the_supervisors_page_and_the_tablet(
    study_server: tuple[Served, Path], browser: Browser
) -> None:
    served, record = study_server
    tablet = new_tablet(browser, served.page_url)
    desk = new_tablet(browser, f"{served.base}/study?token={TOKEN}")
    errors: list[str] = []
    for page in (tablet.page, desk.page):
        page.on("pageerror", lambda error: errors.append(str(error)))
    try:
        tablet.wait("s.role === 'controller' && s.initialized && s.robot === 'ok'", 60000)
        _type(desk, "study-plan", PLAN)
        desk.tap("study-create")
        _text(desk, "study-name", "two-screens")
        desk.tap("trial-start")
        _text(desk, "study-message", "choose or enroll a participant first")
        _type(desk, "participant-code", "P01")
        desk.tap("enroll")
        _text(desk, "participants", "P01 (0/2)")
        _text(tablet, "study-task", "Pinch the ball between thumb and first finger.")
        _text(tablet, "study-task", "Next task.")

        # trial 1 on the absolute screen: the supervisor starts it (the tablet, on the arm
        # screen, switches to the condition's screen), the operator pinches
        tablet.tap("tab-arm", finger=7)
        tablet.wait("s.mode === 'arm'", 30000)
        _start(desk, tablet)
        tablet.wait("s.mode === 'synergy_absolute'", 30000)
        tablet.page.wait_for_function(
            "parseFloat(document.querySelector('[data-testid=study-timer]').textContent) > 0.5",
            timeout=30000,
        )  # the timer runs on the tablet
        _text(desk, "trial-current", "Running: Pinch the ball")
        tablet.hold_interlock()
        box = tablet.page.get_by_test_id("touchpad").bounding_box()
        assert box is not None
        cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
        tablet.down(1, cx - 150, cy)
        tablet.down(2, cx + 150, cy)
        for step in range(1, 11):
            tablet.move({1: (cx - 150 + 10 * step, cy), 2: (cx + 150 - 10 * step, cy)})
            tablet.page.wait_for_timeout(40)
        _text(desk, "live-mode", "Synergy abs.")
        _text(desk, "live-gestures", "gestures 1")
        tablet.ensure_held()  # a loaded machine may have dropped it (late heartbeats)
        _text(desk, "live-interlock", "interlock held")
        desk.screenshot("study_supervisor")
        tablet.screenshot("study_tablet_task")
        tablet.up(1)
        tablet.up(2)
        tablet.up(0)
        desk.tap("trial-success")
        _text(desk, "trials", "success (supervisor)")

        # the absolute condition is done: its questionnaire on the tablet, the next trial waits
        tablet.page.get_by_test_id("questionnaire").wait_for(timeout=30000)
        tablet.screenshot("study_tablet_questionnaire")
        desk.tap("trial-start")
        _text(desk, "study-message", "has not answered the questionnaire on absolute yet")
        _answer_questionnaire(tablet, tlx=35, rating=5)

        # trial 2 on the relative screen: stopped, then judged a failure
        _text(tablet, "study-task", "Screen: Synergy rel.")
        _start(desk, tablet)
        tablet.wait("s.mode === 'synergy_relative' && s.speed_scale.value === 0.5", 30000)
        _text(desk, "trial-current", "Running: Pinch the ball")
        _type(desk, "note-text", "asked where the relative screen is")
        desk.tap("note-add")
        desk.tap("trial-stop")
        _text(desk, "trial-current", "Questionnaire on relative")
        desk.tap("trial-failure")
        _text(desk, "trials", "failure (supervisor)")
        _answer_questionnaire(tablet, tlx=60, rating=2)
        _text(desk, "trial-current", "P01 has done every trial.")
        assert tablet.page.get_by_test_id("study-task").count() == 0
        assert not errors, errors
    finally:
        tablet.up_all()
        tablet.page.context.close()
        desk.page.context.close()

    with StudyStore.in_directory(record) as store:
        study = store.study("two-screens")
        trials = store.trials(study_id=study.id)
        assert [(t.condition, t.status, t.outcome) for t in trials] == [
            ("absolute", "done", "success"),
            ("relative", "done", "failure"),
        ]
        assert all(t.log_file and (record / t.log_file).is_file() for t in trials)
        assert trials[0].log_file == trials[1].log_file  # the tablet's one session
        lines = [json.loads(line) for line in (record / trials[0].log_file).open()]
        assert {"type": "speed_scale", "value": 0.5} in [
            {k: m[k] for k in ("type", "value")} for m in lines if m["type"] == "speed_scale"
        ]  # the relative condition's setting, sent by the tablet and so recorded
        assert {"type": "synergy", "name": "g2"} in [
            {k: m[k] for k in ("type", "name")} for m in lines if m["type"] == "synergy"
        ]
        answers = store.answers(study.id)
        assert len(answers) == 2 * (6 + 15 + 3)
        pairs = {a["value"] for a in answers if a["questionnaire"] == "tlx_pairs"}
        assert pairs == {0.0}
        tlx = {(a["condition"], a["value"]) for a in answers if a["questionnaire"] == "tlx"}
        assert tlx == {("absolute", 35.0), ("relative", 60.0)}
        assert [n["text"] for n in store.notes(study.id)] == ["asked where the relative screen is"]
