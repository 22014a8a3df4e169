"""``mtrc study``: a scripted study from the plan to the report, offline: trials whose touch
logs are the golden logs (one on the physics backend), judged automatically by replay,
questionnaires, export to tidy CSV and the HTML report with its plots."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from mtrc.cli import _study_replay, main
from mtrc.study.plan import LiftedRule
from mtrc.study.questionnaire import TLX_KEYS
from mtrc.study.store import STORE_NAME, StudyStore
from mtrc.study.success import judge_records

HERE = Path(__file__).parent
PLAN = HERE / "seed_plan.toml"
LOGS = HERE.parent / "logs"
GRASP = LOGS / "grasp_cube.jsonl"  # the arm lifts the cube on the physics backend
PINCH = LOGS / "pinch_absolute.jsonl"  # a two-finger pinch on the absolute synergy screen


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _read(path: Path) -> list[dict[str, str]]:
    with path.open(encoding="utf-8") as file:
        return list(csv.DictReader(file))


def test_a_scripted_study_from_plan_to_report(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    record = tmp_path / "logs"
    code, out, _ = _run(capsys, "study", "create", str(PLAN), "--record", str(record))
    assert code == 0
    assert "3 conditions x 3 tasks x 2 repetitions = 18 trials per participant" in out

    store = StudyStore.in_directory(record)
    study = store.study("seed-6.3")
    p1 = store.enroll(study.id, "P01")
    trials = store.trials(participant_id=p1.id)
    # the first task of P01's first condition: lift the ball (the plan's rule), played here by
    # the cube log under a cube rule; its log's whole stretch is the trial
    first, second, third = trials[0], trials[1], trials[2]
    assert (first.task, second.task, third.task) == ("grasp-release", "grasp-release", "grasp-move")
    store.start_trial(first.id, server_ms=1003.8, log_file=str(GRASP))
    window = [r for r in _study_replay(GRASP) if 1003.8 <= r["t"] <= 23454.2]
    verdict = judge_records(LiftedRule(rule="lifted", object="cube"), window)
    assert verdict is True
    store.stop_trial(first.id, server_ms=23454.2, outcome="success", source="auto")
    # the second: the pinch log, judged by the supervisor as a failure
    store.start_trial(second.id, server_ms=1003.8, log_file=str(PINCH))
    store.stop_trial(second.id, server_ms=4154.2)
    store.mark(second.id, "failure")
    # the third is aborted (and planned again); its retry has no log at all
    store.start_trial(third.id, server_ms=0.0, log_file="session-gone.jsonl")
    store.abort_trial(third.id, server_ms=10.0)
    store.note(study.id, "needed help finding the interlock", participant_id=p1.id)
    store.answer(p1.id, first.condition, "tlx", {k: 10.0 * (i + 1) for i, k in enumerate(TLX_KEYS)})
    store.answer(p1.id, first.condition, "questions", {"difficulty": 3, "help": 2, "intuitive": 6})
    store.close()

    code, out, _ = _run(
        capsys,
        "study",
        "export",
        "seed-6.3",
        "--record",
        str(record),
        "--out",
        str(tmp_path / "out"),
    )
    assert code == 0
    assert "no Parquet files: neither pyarrow nor polars is installed (CSV only)" in out
    assert "1 trial(s) without metrics" in out and "session-gone.jsonl is missing" in out
    rows = _read(tmp_path / "out" / "trials.csv")
    assert len(rows) == 19  # 18 planned + the aborted trial's retry
    done = {r["position"]: r for r in rows if r["status"] == "done"}
    lift, pinch = done["0"], done["1"]
    assert (lift["outcome"], lift["outcome_source"], lift["time_s"]) == ("success", "auto", "22.45")
    assert float(lift["interlock_s"]) > 10.0  # held through most of the lift
    assert float(lift["palm_path_m"]) > 0.05  # the palm went down to the cube and up again
    assert (pinch["outcome"], pinch["outcome_source"]) == ("failure", "supervisor")
    assert int(pinch["gestures"]) >= 1 and float(pinch["palm_path_m"]) == 0.0
    assert [r["status"] for r in rows if r["position"] == "2"] == ["aborted", "planned"]
    answers = _read(tmp_path / "out" / "answers.csv")
    assert len(answers) == 9
    assert {a["questionnaire"] for a in answers} == {"tlx", "questions"}
    assert _read(tmp_path / "out" / "notes.csv")[0]["participant"] == "P01"

    report = tmp_path / "report.html"
    code, out, _ = _run(
        capsys, "study", "report", "seed-6.3", "--record", str(record), "--out", str(report)
    )
    assert code == 0 and out.startswith(f"wrote {report}")
    text = report.read_text()
    assert text.count("<svg") == 4  # times, success, learning, TLX
    assert "raw TLX 35" in text  # the mean of 10..60
    assert "needed help finding the interlock" in text
    again = tmp_path / "again.html"
    assert (
        _run(capsys, "study", "report", "seed-6.3", "--record", str(record), "--out", str(again))[0]
        == 0
    )
    assert again.read_bytes() == report.read_bytes()  # deterministic


def test_bad_input_to_mtrc_study_ends_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    record = tmp_path / "logs"
    bad = tmp_path / "bad.toml"
    bad.write_text(PLAN.read_text().replace('approach = "fingertips"', 'approach = "telepathy"'))
    code, _, err = _run(capsys, "study", "create", str(bad), "--record", str(record))
    assert code == 2
    assert err.count("\n") == 1 and "conditions[2].approach" in err
    assert not (record / STORE_NAME).exists()  # nothing was made
    code, _, err = _run(capsys, "study", "report", "nope", "--record", str(record))
    assert (code, err) == (
        2,
        f"mtrc study: no study named 'nope' in {record / STORE_NAME} (studies: none yet)\n",
    )
    (tmp_path / "foreign").mkdir()
    (tmp_path / "foreign" / STORE_NAME).write_text("not a database")
    code, _, err = _run(capsys, "study", "list", "--record", str(tmp_path / "foreign"))
    assert code == 2 and "not an SQLite database" in err and err.count("\n") == 1
