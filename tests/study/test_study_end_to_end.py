"""A scripted study end to end, offline (issue 15, Deliver 6): plan -> trials driven by
replayed touch logs, one of them on the physics backend and judged automatically by the desk
(the server's study logic) -> questionnaires -> export -> report."""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import pytest

from mtrc.cli import _study_replay, main
from mtrc.study.desk import StudyDesk
from mtrc.study.errors import StudyRefusedError
from mtrc.study.questionnaire import TLX_KEYS
from mtrc.study.store import StudyStore

LOGS = Path(__file__).parents[1] / "logs"
GRASP = LOGS / "grasp_cube.jsonl"  # the arm lifts the cube on the physics backend (23 s)
PINCH = LOGS / "pinch_absolute.jsonl"  # a two-finger pinch on the absolute synergy screen
PLAN = """
[study]
name = "e2e"
repetitions = 1

[[conditions]]
name = "absolute"
approach = "synergy_absolute"

[[conditions]]
name = "fingertips"
approach = "fingertips"

[[tasks]]
name = "lift"
text = "Lift the cube."
object = "cube"
success = { rule = "lifted", object = "cube", height_m = 0.05, hold_s = 2.0 }

[[tasks]]
name = "pinch"
text = "Pinch with two fingers."
"""


class Replayed:
    """The desk's inputs from a replayed log: the clock follows the records' ``t`` (the
    server clock of the log's ``rt``), the scene is the record's."""

    def __init__(self) -> None:
        self.t_s = 0.0
        self.scene: Mapping[str, Any] | None = None
        self.log: str | None = None

    def play(self, desk: StudyDesk, log: Path, records: Sequence[Mapping[str, Any]]) -> None:
        """One trial over ``records`` of ``log``: start at the first, sample each, stop."""
        self.log = str(log)
        for index, record in enumerate(records):
            self.t_s, self.scene = record["t"] / 1000.0, record.get("scene")
            if index == 0:
                desk.start()
            desk.sample()
        desk.stop()


def _answer(desk: StudyDesk, tlx: float, difficulty: int) -> None:
    desk.answer("tlx", dict.fromkeys(TLX_KEYS, tlx))
    desk.answer("questions", {"difficulty": difficulty, "help": 1, "intuitive": 7})


def test_a_scripted_study_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    record = tmp_path / "logs"
    grasp = list(_study_replay(GRASP))
    pinch = list(_study_replay(PINCH))
    before_lift = [r for r in grasp if r["t"] < 17000.0]  # the cube still on the table

    inputs = Replayed()
    store = StudyStore.in_directory(record)
    desk = StudyDesk(store, lambda: inputs.t_s, lambda: inputs.log, lambda: inputs.scene)
    desk.create(PLAN)
    for code, lift_records in (("P01", grasp), ("P02", before_lift)):
        desk.enroll(code)
        for _condition in range(2):
            for _task in range(2):
                trial = desk.running() or store.next_trial(desk.participant.id)  # type: ignore[union-attr]
                assert trial is not None
                if trial.task == "lift":
                    inputs.play(desk, GRASP, lift_records)
                else:
                    inputs.play(desk, PINCH, pinch)
                    desk.mark(trial.id, "success" if code == "P01" else "failure")
            assert desk.tablet()["questionnaire"]["tlx"]  # due after the condition
            with pytest.raises(StudyRefusedError, match="has not answered the questionnaire"):
                desk.start()
            _answer(desk, 20.0 if code == "P01" else 70.0, 2 if code == "P01" else 6)
        assert desk.tablet() == {"done": True}
    desk.note("P02 let go of the cube early")
    store.close()

    assert main(["study", "export", "e2e", "--record", str(record), "--out", str(tmp_path)]) == 0
    with (tmp_path / "trials.csv").open() as file:
        rows = list(csv.DictReader(file))
    lifts = {(r["participant"], r["condition"]): r for r in rows if r["task"] == "lift"}
    for condition in ("absolute", "fingertips"):
        assert lifts["P01", condition]["outcome"] == "success"
        assert lifts["P02", condition]["outcome"] == "failure"
        assert lifts["P01", condition]["outcome_source"] == "auto"
        assert float(lifts["P01", condition]["time_s"]) > float(lifts["P02", condition]["time_s"])
        assert float(lifts["P01", condition]["palm_path_m"]) > 0.05
    pinches = [r for r in rows if r["task"] == "pinch"]
    assert {r["outcome_source"] for r in pinches} == {"supervisor"}
    assert all(int(r["gestures"]) >= 1 for r in pinches)
    # the two participants met the conditions in the two orders of the Latin square
    orders = {
        p: [r["condition"] for r in rows if r["participant"] == p][::2] for p in ("P01", "P02")
    }
    assert orders == {"P01": ["absolute", "fingertips"], "P02": ["fingertips", "absolute"]}
    with (tmp_path / "answers.csv").open() as file:
        assert len(list(csv.DictReader(file))) == 2 * 2 * (6 + 3)
    capsys.readouterr()

    report = tmp_path / "e2e.html"
    assert main(["study", "report", "e2e", "--record", str(record), "--out", str(report)]) == 0
    text = report.read_text()
    assert text.count("<svg") == 4
    assert "raw TLX 45" in text  # (20 + 70) / 2 for each condition
    assert "0.50" in text  # every lift and pinch: one success in two
    assert "P02 let go of the cube early" in text
