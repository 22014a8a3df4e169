"""Tidy tables of a study: one row per trial, per answer, per note; written as CSV (and
Parquet where pyarrow or polars is installed).

``trials``: study, participant, order (the Latin-square row), position, attempt, condition,
approach, task, repetition, status, outcome, outcome_source, time_s (task time from the server
clock), started_at, ended_at, log_file, and the replay metrics (``mtrc.study.metrics``; empty
where the trial has no log). ``answers``: participant, condition, approach, questionnaire
(``tlx`` or ``questions``), item, value, answered_at. ``notes``: participant, trial, text,
written_at.
"""

from __future__ import annotations

import csv
import importlib.util
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Final

from mtrc.study.metrics import TrialMetrics
from mtrc.study.store import Study, StudyStore

TRIAL_COLUMNS: Final = (
    "study",
    "participant",
    "order",
    "position",
    "attempt",
    "condition",
    "approach",
    "task",
    "repetition",
    "status",
    "outcome",
    "outcome_source",
    "time_s",
    "started_at",
    "ended_at",
    "log_file",
    "interlock_s",
    "gestures",
    "palm_path_m",
    "ik_failures",
)
ANSWER_COLUMNS: Final = (
    "participant",
    "condition",
    "approach",
    "questionnaire",
    "item",
    "value",
    "answered_at",
)
NOTE_COLUMNS: Final = ("participant", "trial", "text", "written_at")

Row = dict[str, Any]


def trial_rows(
    store: StudyStore, study: Study, metrics: Mapping[int, TrialMetrics] | None = None
) -> list[Row]:
    """Every trial of ``study`` as a tidy row (module docstring), in schedule order."""
    metrics = metrics or {}
    people = {p.id: p for p in store.participants(study.id)}
    rows: list[Row] = []
    for trial in store.trials(study_id=study.id):
        person = people[trial.participant_id]
        found = metrics.get(trial.id)
        rows.append(
            {
                "study": study.name,
                "participant": person.code,
                "order": person.number,
                "position": trial.position,
                "attempt": trial.attempt,
                "condition": trial.condition,
                "approach": trial.approach,
                "task": trial.task,
                "repetition": trial.repetition,
                "status": trial.status,
                "outcome": trial.outcome,
                "outcome_source": trial.outcome_source,
                "time_s": None if trial.duration_s is None else round(trial.duration_s, 3),
                "started_at": trial.started_at,
                "ended_at": trial.ended_at,
                "log_file": trial.log_file,
                **(found.as_row() if found is not None else {}),
            }
        )
    return rows


def tables(
    store: StudyStore, study: Study, metrics: Mapping[int, TrialMetrics] | None = None
) -> dict[str, tuple[Sequence[str], list[Row]]]:
    """The study's three tables: name -> (columns, rows)."""
    return {
        "trials": (TRIAL_COLUMNS, trial_rows(store, study, metrics)),
        "answers": (ANSWER_COLUMNS, store.answers(study.id)),
        "notes": (NOTE_COLUMNS, store.notes(study.id)),
    }


def write_csv(out: Path, columns: Sequence[str], rows: Sequence[Row]) -> None:
    """``rows`` as CSV with a header; None as an empty cell."""
    with out.open("w", encoding="utf-8", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=list(columns), lineterminator="\n")
        writer.writeheader()
        for row in rows:
            writer.writerow({c: "" if row.get(c) is None else row.get(c) for c in columns})


def parquet_engine() -> str | None:
    """``pyarrow`` or ``polars``, whichever is installed (in that order), else None."""
    for name in ("pyarrow", "polars"):
        if importlib.util.find_spec(name) is not None:
            return name
    return None


def write_parquet(out: Path, columns: Sequence[str], rows: Sequence[Row], engine: str) -> None:
    """``rows`` as Parquet through ``engine`` (``parquet_engine``)."""
    data = {c: [row.get(c) for row in rows] for c in columns}
    if engine == "pyarrow":
        import pyarrow as pa  # type: ignore[import-not-found, unused-ignore]
        import pyarrow.parquet as pq  # type: ignore[import-not-found, unused-ignore]

        pq.write_table(pa.table(data), out)
    else:
        import polars as pl  # type: ignore[import-not-found, unused-ignore]

        pl.DataFrame(data, strict=False).write_parquet(out)


def export(
    store: StudyStore,
    study: Study,
    out_dir: Path,
    metrics: Mapping[int, TrialMetrics] | None = None,
) -> list[str]:
    """Write ``trials.csv``, ``answers.csv``, ``notes.csv`` (and ``.parquet`` twins where an
    engine is installed) into ``out_dir``; returns one line per thing done or not done."""
    out_dir.mkdir(parents=True, exist_ok=True)
    engine = parquet_engine()
    lines = []
    for name, (columns, rows) in tables(store, study, metrics).items():
        write_csv(out_dir / f"{name}.csv", columns, rows)
        written = [f"{name}.csv"]
        if engine is not None:
            write_parquet(out_dir / f"{name}.parquet", columns, rows, engine)
            written.append(f"{name}.parquet")
        lines.append(
            f"wrote {out_dir / written[0]}"
            + (" and .parquet" if engine else "")
            + f" ({len(rows)} rows)"
        )
    if engine is None:
        lines.append("no Parquet files: neither pyarrow nor polars is installed (CSV only)")
    return lines
