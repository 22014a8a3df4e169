"""The study routes on a real `mtrc serve`: a server killed mid-trial loses nothing (the trial,
its start and its touch log are there afterwards); the API refuses bad requests in one sentence
and changes nothing; a foreign study store is named and left alone."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import httpx
from socket_harness import free_port, page_on, wait_for

from mtrc.study.store import STORE_NAME, StudyStore

TOKEN = "study-server-token"
PLAN = Path(__file__).parents[1] / "study" / "seed_plan.toml"


@contextmanager
def serving(record: Path, backend: str = "sim") -> Iterator[tuple[int, subprocess.Popen[bytes]]]:
    """`mtrc serve` recording into ``record``; yields its port and process."""
    port = free_port()
    argv = [sys.executable, "-m", "mtrc.cli", "serve", "--host", "127.0.0.1", "--port", str(port)]
    argv += ["--token", TOKEN, "--no-viewer", "--record", str(record), "--backend", backend]
    process = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:

        def ready() -> bool:
            assert process.poll() is None, "mtrc serve ended"
            try:
                return httpx.get(f"http://127.0.0.1:{port}/healthz", timeout=2).is_success
            except httpx.HTTPError:
                return False

        assert wait_for(ready, timeout=120), "mtrc serve did not get ready"
        yield port, process
    finally:
        if process.poll() is None:
            process.send_signal(signal.SIGTERM)
            process.wait(timeout=60)


def api(port: int, action: str, body: dict[str, Any] | None = None, **query: str) -> httpx.Response:
    url = f"http://127.0.0.1:{port}/study/api/{action}"
    params = {"token": TOKEN, **query}
    if body is None and action in ("state", "tablet"):
        return httpx.get(url, params=params, timeout=30)
    return httpx.post(url, params=params, content=json.dumps(body or {}), timeout=30)


def test_a_server_killed_mid_trial_loses_nothing(tmp_path: Path) -> None:
    record = tmp_path / "logs"
    with serving(record) as (port, process), page_on(port, TOKEN) as tablet:
        assert api(port, "tablet").json() == {}  # no study: the tablet shows nothing
        assert not (record / STORE_NAME).exists()  # and asking made no store
        assert api(port, "create", {"plan": PLAN.read_text()}).status_code == 200
        refused = api(port, "start")
        assert refused.status_code == 409
        assert refused.json() == {"error": "choose or enroll a participant first"}
        assert api(port, "enroll", {"code": "P01"}).status_code == 200
        no_tablet = api(port, "start")
        assert no_tablet.json()["error"].startswith("no tablet holds control")
        tablet.take_control()
        state = api(port, "start").json()
        running = [t for t in state["trials"] if t["status"] == "running"]
        assert len(running) == 1
        shown = api(port, "tablet").json()["task"]
        assert (
            shown["running"] and shown["text"] == "Grasp the ball, lift it and put it down again."
        )
        assert api(port, "note", {"text": "started well"}).status_code == 200
        tablet.engage()
        tablet.send("mode", mode="synergy_absolute")
        tablet.wait_state(lambda s: s["mode"] == "synergy_absolute", "the absolute screen")
        os.kill(process.pid, signal.SIGKILL)
        process.wait(timeout=60)

    store = StudyStore.in_directory(record)
    study = store.study("seed-6.3")
    trial = store.trial(running[0]["id"])
    assert trial.status == "running" and trial.started_ms is not None
    assert trial.log_file is not None and trial.log_file.startswith("study-logs/session-")
    lines = (record / trial.log_file).read_text().splitlines()
    kinds = [json.loads(line)["type"] for line in lines]
    assert kinds[:3] == ["log", "hello", "control"] and "mode" in kinds  # the trial's log
    assert [n["text"] for n in store.notes(study.id)] == ["started well"]
    store.close()
    # the kept log is the session's log itself (a hard link that retention never deletes)
    assert (record / trial.log_file).samefile(record / Path(trial.log_file).name)

    # the next server carries on with the interrupted trial; aborted, it is planned again
    with serving(record) as (port, _):
        state = api(port, "state").json()
        assert (state["study"]["name"], state["participant"]) == ("seed-6.3", "P01")
        assert api(port, "tablet").json()["task"]["running"]
        state = api(port, "abort").json()
        first = [t for t in state["trials"] if t["position"] == 0]
        assert [t["status"] for t in first] == ["aborted", "planned"]


def test_bad_study_requests_are_refused_in_a_sentence(tmp_path: Path) -> None:
    record = tmp_path / "logs"
    with serving(record) as (port, _):
        url = f"http://127.0.0.1:{port}/study/api/state"
        assert httpx.get(url, params={"token": "wrong-token"}, timeout=30).status_code == 403
        page = httpx.get(f"http://127.0.0.1:{port}/study", params={"token": "nope"}, timeout=30)
        assert page.status_code == 403 and "pairing token" in page.text
        assert httpx.get(f"http://127.0.0.1:{port}/study", params={"token": TOKEN}).is_success
        assert api(port, "fly").status_code == 404
        bad_plan = api(port, "create", {"plan": PLAN.read_text().replace("= 2", "= 0")})
        assert bad_plan.status_code == 409
        assert bad_plan.json()["error"].startswith("the plan: study.repetitions:")
        not_json = httpx.post(
            f"http://127.0.0.1:{port}/study/api/enroll",
            params={"token": TOKEN},
            content=b"{",
            timeout=30,
        )
        assert (not_json.status_code, not_json.json()) == (400, {"error": "the body is not JSON"})
        assert api(port, "create", {"plan": PLAN.read_text()}).status_code == 200
        assert api(port, "enroll", {"code": "Jane Doe"}).json()["error"].endswith("never a name")
        assert api(port, "enroll", {}).json() == {"error": "code: text needed"}
        assert api(port, "mark", {"trial": 1, "outcome": "maybe"}).status_code == 400
        assert api(port, "answer", {"questionnaire": "tlx", "values": {}}).status_code == 409
        assert api(port, "state").json()["participants"] == []  # nothing changed

    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / STORE_NAME).write_bytes(b"PK\x03\x04 a zip file")
    with serving(foreign) as (port, _):
        answer = api(port, "enroll", {"code": "P01"})
        assert answer.status_code == 503
        assert "not an mtrc study store (not an SQLite database)" in answer.json()["error"]
    assert (foreign / STORE_NAME).read_bytes() == b"PK\x03\x04 a zip file"


PHYSICS_PLAN = """
[study]
name = "physics"
repetitions = 1

[[conditions]]
name = "absolute"
approach = "synergy_absolute"

[[tasks]]
name = "ball-in-place"
text = "Leave the ball where it is."
[tasks.success]
rule = "in_zone"
object = "ball"
zone = [[0.25, 0.4], [-1.1, -1.0], [0.95, 1.1]]
hold_s = 1.0

[[tasks]]
name = "lift-ball"
text = "Lift the ball."
success = { rule = "lifted", object = "ball" }
"""


def test_success_is_judged_live_on_the_physics_backend(tmp_path: Path) -> None:
    """The default scene's ball rests inside the first task's zone (met after its hold time:
    success) and is never lifted in the second (failure); both judged by the server from
    state.scene, and the supervisor may override."""
    record = tmp_path / "logs"
    with serving(record, backend="mujoco") as (port, _), page_on(port, TOKEN) as tablet:
        tablet.take_control()
        assert api(port, "create", {"plan": PHYSICS_PLAN}).status_code == 200
        assert api(port, "enroll", {"code": "P01"}).status_code == 200
        assert api(port, "start").status_code == 200
        met = wait_for(lambda: api(port, "state").json()["auto"]["met"], timeout=60, period=0.2)
        assert met, api(port, "state").json()["auto"]
        state = api(port, "stop").json()
        assert (state["trials"][0]["outcome"], state["trials"][0]["outcome_source"]) == (
            "success",
            "auto",
        )
        assert api(port, "start").status_code == 200
        state = api(port, "stop").json()
        assert (state["trials"][1]["outcome"], state["trials"][1]["outcome_source"]) == (
            "failure",
            "auto",
        )
        state = api(port, "mark", {"trial": state["trials"][1]["id"], "outcome": "success"}).json()
        assert (state["trials"][1]["outcome"], state["trials"][1]["outcome_source"]) == (
            "success",
            "supervisor",
        )


def test_a_tablet_that_reconnects_mid_trial_leaves_a_note(tmp_path: Path) -> None:
    record = tmp_path / "logs"
    with serving(record) as (port, _):
        assert api(port, "create", {"plan": PLAN.read_text()}).status_code == 200
        assert api(port, "enroll", {"code": "P01"}).status_code == 200
        with page_on(port, TOKEN) as first:
            first.take_control()
            assert api(port, "start").status_code == 200
        with page_on(port, TOKEN) as second:  # a reload: a new session, a new log
            second.take_control()
            assert api(port, "stop", {"outcome": "success"}).status_code == 200
    with StudyStore.in_directory(record) as store:
        study = store.study("seed-6.3")
        (note,) = store.notes(study.id)
        assert note["participant"] == "P01" and note["trial"] == 1
        assert note["text"].startswith("the tablet's session changed during trial 1")
        assert store.trial(1).outcome == "success"
