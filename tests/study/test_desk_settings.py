"""A condition's settings that the page cannot apply are checked when its trial starts: a
gesture settle time other than the server's refuses the trial in one sentence, and nothing is
started."""

from __future__ import annotations

from pathlib import Path

import pytest

from mtrc.study.desk import StudyDesk
from mtrc.study.errors import StudyRefusedError
from mtrc.study.store import StudyStore

PLAN = """
[study]
name = "settle"
repetitions = 1

[[conditions]]
name = "seedlike"
approach = "synergy_absolute"
settings = { settle_s = 1.0 }

[[tasks]]
name = "pinch"
text = "Pinch."
"""


def _desk(tmp_path: Path, settle_s: float) -> StudyDesk:
    store = StudyStore.in_directory(tmp_path)
    desk = StudyDesk(store, lambda: 1.0, lambda: "session.jsonl", lambda: None, settle_s)
    desk.create(PLAN)
    desk.enroll("P01")
    return desk


def test_a_condition_asking_for_another_settle_time_does_not_start(tmp_path: Path) -> None:
    desk = _desk(tmp_path, settle_s=0.25)
    with pytest.raises(StudyRefusedError, match=r"needs a gesture settle time of 1 s.*0\.25 s"):
        desk.start()
    assert desk.running() is None
    assert desk.store.next_trial(1) is not None  # still planned


def test_the_same_settle_time_starts(tmp_path: Path) -> None:
    desk = _desk(tmp_path, settle_s=1.0)
    trial = desk.start()
    assert desk.running() == trial and trial.condition == "seedlike"
