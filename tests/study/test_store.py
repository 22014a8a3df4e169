"""The study store: events survive a killed process; foreign, damaged and newer files are
refused in one line and left unchanged; trials follow their life cycle."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
from datetime import UTC, datetime
from pathlib import Path

import pytest

from mtrc.study.errors import StudyRefusedError, StudyStoreError
from mtrc.study.store import STORE_NAME, StudyStore

PLAN = Path(__file__).with_name("seed_plan.toml")
FIXED = datetime(2026, 1, 2, 3, 4, 5, tzinfo=UTC)


def _store(directory: Path) -> StudyStore:
    return StudyStore.in_directory(directory, wall_clock=lambda: FIXED)


CHILD = textwrap.dedent(
    """
    import sys
    from pathlib import Path
    from mtrc.study.store import StudyStore

    store = StudyStore.in_directory(Path(sys.argv[1]))
    study = store.create_study(Path(sys.argv[2]).read_text())
    participant = store.enroll(study.id, "P01")
    trial = store.next_trial(participant.id)
    store.start_trial(trial.id, server_ms=1234.5, log_file="session-x.jsonl")
    print("started", trial.id, flush=True)
    n = 0
    while True:  # notes until killed, each acknowledged after its commit
        n += 1
        store.note(study.id, f"note {n}", participant_id=participant.id, trial_id=trial.id)
        print("noted", n, flush=True)
    """
)


def test_a_process_killed_mid_trial_loses_nothing_it_acknowledged(tmp_path: Path) -> None:
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(tmp_path), str(PLAN)],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert child.stdout is not None
    acknowledged = 0
    started = None
    for line in child.stdout:
        word, number = line.split()
        if word == "started":
            started = int(number)
        else:
            acknowledged = int(number)
        if acknowledged >= 50:
            break
    os.kill(child.pid, signal.SIGKILL)
    child.wait(timeout=30)
    assert child.returncode == -signal.SIGKILL
    assert (tmp_path / f"{STORE_NAME}-wal").exists()  # the kill left the WAL unmerged

    store = _store(tmp_path)
    study = store.study("seed-6.3")
    trial = store.trial(started or 0)
    assert trial.status == "running"
    assert trial.started_ms == 1234.5
    assert trial.log_file == "session-x.jsonl"
    texts = [note["text"] for note in store.notes(study.id)]
    assert texts[:acknowledged] == [f"note {n}" for n in range(1, acknowledged + 1)]
    # the interrupted trial can still be ended
    assert store.stop_trial(trial.id, server_ms=9234.5).duration_s == 8.0


def _refused(path: Path) -> str:
    before = path.read_bytes()
    with pytest.raises(StudyStoreError) as caught:
        StudyStore(path)
    assert path.read_bytes() == before
    assert "\n" not in caught.value.detail
    return caught.value.detail


def test_a_file_that_is_not_sqlite_is_refused_unchanged(tmp_path: Path) -> None:
    path = tmp_path / STORE_NAME
    path.write_text("participant,time\nP01,12.5\n")
    assert "not an SQLite database" in _refused(path)


def test_another_programs_database_is_refused_unchanged(tmp_path: Path) -> None:
    path = tmp_path / STORE_NAME
    with sqlite3.connect(path) as db:
        db.execute("CREATE TABLE photos (id INTEGER PRIMARY KEY, name TEXT)")
        db.execute("INSERT INTO photos (name) VALUES ('cat.jpg')")
    db.close()
    assert "another program's SQLite database" in _refused(path)
    with sqlite3.connect(path) as db:
        assert db.execute("SELECT name FROM photos").fetchall() == [("cat.jpg",)]
    db.close()


def test_a_damaged_store_is_refused_unchanged(tmp_path: Path) -> None:
    store = _store(tmp_path)
    study = store.create_study(PLAN.read_text())
    for n in range(40):
        store.enroll(study.id, f"P{n:02d}")
    store.close()
    path = tmp_path / STORE_NAME
    data = bytearray(path.read_bytes())
    page = 4096
    assert len(data) > 4 * page  # the participants' trials span several pages
    data[2 * page + 8 : 2 * page + 400] = b"\xa5" * 392  # one page's cells overwritten
    path.write_bytes(bytes(data))
    assert "damaged" in _refused(path)


def test_a_store_of_a_newer_mtrc_is_refused_unchanged(tmp_path: Path) -> None:
    _store(tmp_path).close()
    path = tmp_path / STORE_NAME
    with sqlite3.connect(path) as db:
        db.execute("PRAGMA user_version = 99")
    db.close()
    assert "newer mtrc (schema 99" in _refused(path)


def test_a_new_store_is_in_wal_mode_with_the_current_schema(tmp_path: Path) -> None:
    store = _store(tmp_path)
    assert store.schema_version() == 1
    store.close()
    with sqlite3.connect(tmp_path / STORE_NAME) as db:
        assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        assert db.execute("PRAGMA application_id").fetchone()[0] == 0x6D747263
    db.close()
    assert _store(tmp_path).studies() == []  # reopening migrates nothing and keeps it


def test_enrolment_writes_each_participants_counterbalanced_schedule(tmp_path: Path) -> None:
    store = _store(tmp_path)
    study = store.create_study(PLAN.read_text())
    firsts = []
    for code in ("P01", "P02", "P03"):
        participant = store.enroll(study.id, code)
        trials = store.trials(participant_id=participant.id)
        assert len(trials) == 3 * 3 * 2  # conditions x tasks x repetitions
        firsts.append(trials[0].condition)
    assert sorted(firsts) == ["absolute", "fingertips", "relative"]


def test_names_and_reused_codes_are_refused(tmp_path: Path) -> None:
    store = _store(tmp_path)
    study = store.create_study(PLAN.read_text())
    store.enroll(study.id, "P01")
    with pytest.raises(StudyRefusedError, match="never a name"):
        store.enroll(study.id, "Jane Doe")
    with pytest.raises(StudyRefusedError, match=r"enrolled in seed-6\.3 already"):
        store.enroll(study.id, "P01")
    with pytest.raises(StudyRefusedError, match="exists already"):
        store.create_study(PLAN.read_text())
    assert [p.code for p in store.participants(study.id)] == ["P01"]


def test_a_trial_runs_alone_and_an_aborted_one_is_planned_again(tmp_path: Path) -> None:
    store = _store(tmp_path)
    study = store.create_study(PLAN.read_text())
    first = store.enroll(study.id, "P01")
    second = store.enroll(study.id, "P02")
    trial = store.next_trial(first.id)
    assert trial is not None
    store.start_trial(trial.id, server_ms=100.0, log_file=None)
    other = store.next_trial(second.id)
    assert other is not None
    with pytest.raises(StudyRefusedError, match="still running"):
        store.start_trial(other.id, server_ms=200.0, log_file=None)
    store.abort_trial(trial.id, server_ms=300.0)
    again = store.next_trial(first.id)
    assert again is not None
    assert (again.position, again.attempt, again.status) == (0, 2, "planned")
    store.start_trial(again.id, server_ms=400.0, log_file=None)
    done = store.stop_trial(again.id, server_ms=2400.0, outcome="failure", source="auto")
    assert (done.outcome, done.outcome_source, done.duration_s) == ("failure", "auto", 2.0)
    overridden = store.mark(again.id, "success")
    assert (overridden.outcome, overridden.outcome_source) == ("success", "supervisor")
    assert overridden.started_at == FIXED.isoformat(timespec="milliseconds")
