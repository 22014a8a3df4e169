"""The study store: one SQLite file (standard library ``sqlite3``) under the record directory.

Tables: ``studies`` (the plan's TOML kept whole), ``conditions``, ``tasks``, ``participants``
(an anonymous code, never a name), ``trials`` (the schedule; start, end, outcome and the touch
log that recorded each), ``answers`` (questionnaire items per participant and condition) and
``notes`` (the supervisor's). Every event is its own committed transaction in WAL mode with
``synchronous=FULL``, so a crash of the server loses nothing already acknowledged.

The schema is versioned by ``PRAGMA user_version`` and migrated forward step by step
(``MIGRATIONS``); the file is marked as mtrc's by ``PRAGMA application_id``. Before anything is
written, a file is checked read-only: not SQLite, damaged, another program's, or from a newer
mtrc is refused with one line, and the file is left as it was.

Times: ``*_at`` columns are UTC ISO 8601 strings from the injected wall clock (only for people
reading them); ``started_ms`` / ``ended_ms`` are the server's clock [ms], the time base of the
touch log's ``rt``, so a trial's stretch of its log is found without the wall clock.
"""

from __future__ import annotations

import json
import re
import sqlite3
from collections.abc import Callable, Iterator, Mapping
from contextlib import closing, contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Final, Literal

from mtrc.study.errors import StudyRefusedError, StudyStoreError
from mtrc.study.plan import Plan, parse_plan, schedule

STORE_NAME: Final = "studies.sqlite"
"""The store's file name inside the record directory."""
APPLICATION_ID: Final = 0x6D747263
"""``PRAGMA application_id`` of an mtrc study store: ``b"mtrc"``."""
SQLITE_MAGIC: Final = b"SQLite format 3\x00"
CODE: Final = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,15}$")
"""A participant's anonymous code: up to 16 letters, digits, ``_`` or ``-`` (e.g. ``P07``)."""

MIGRATIONS: Final = (
    """
    CREATE TABLE studies (
        id INTEGER PRIMARY KEY,
        name TEXT NOT NULL UNIQUE,
        plan_toml TEXT NOT NULL,
        created_at TEXT NOT NULL
    );
    CREATE TABLE conditions (
        id INTEGER PRIMARY KEY,
        study_id INTEGER NOT NULL REFERENCES studies(id),
        name TEXT NOT NULL,
        approach TEXT NOT NULL,
        settings_json TEXT NOT NULL,
        UNIQUE (study_id, name)
    );
    CREATE TABLE tasks (
        id INTEGER PRIMARY KEY,
        study_id INTEGER NOT NULL REFERENCES studies(id),
        name TEXT NOT NULL,
        text TEXT NOT NULL,
        object TEXT,
        success_json TEXT NOT NULL,
        UNIQUE (study_id, name)
    );
    CREATE TABLE participants (
        id INTEGER PRIMARY KEY,
        study_id INTEGER NOT NULL REFERENCES studies(id),
        code TEXT NOT NULL,
        number INTEGER NOT NULL,
        enrolled_at TEXT NOT NULL,
        UNIQUE (study_id, code)
    );
    CREATE TABLE trials (
        id INTEGER PRIMARY KEY,
        participant_id INTEGER NOT NULL REFERENCES participants(id),
        position INTEGER NOT NULL,
        attempt INTEGER NOT NULL DEFAULT 1,
        condition_id INTEGER NOT NULL REFERENCES conditions(id),
        task_id INTEGER NOT NULL REFERENCES tasks(id),
        repetition INTEGER NOT NULL,
        status TEXT NOT NULL CHECK (status IN ('planned', 'running', 'done', 'aborted')),
        started_at TEXT, started_ms REAL,
        ended_at TEXT, ended_ms REAL,
        outcome TEXT CHECK (outcome IN ('success', 'failure')),
        outcome_source TEXT CHECK (outcome_source IN ('supervisor', 'auto')),
        log_file TEXT,
        UNIQUE (participant_id, position, attempt)
    );
    CREATE TABLE answers (
        id INTEGER PRIMARY KEY,
        participant_id INTEGER NOT NULL REFERENCES participants(id),
        condition_id INTEGER NOT NULL REFERENCES conditions(id),
        questionnaire TEXT NOT NULL,
        item TEXT NOT NULL,
        value REAL NOT NULL,
        answered_at TEXT NOT NULL,
        UNIQUE (participant_id, condition_id, questionnaire, item)
    );
    CREATE TABLE notes (
        id INTEGER PRIMARY KEY,
        study_id INTEGER NOT NULL REFERENCES studies(id),
        participant_id INTEGER REFERENCES participants(id),
        trial_id INTEGER REFERENCES trials(id),
        text TEXT NOT NULL,
        written_at TEXT NOT NULL
    );
    """,
)
"""``MIGRATIONS[i]`` takes the schema from version ``i`` to ``i + 1``."""
SCHEMA_VERSION: Final = len(MIGRATIONS)

Outcome = Literal["success", "failure"]
OutcomeSource = Literal["supervisor", "auto"]
WallClock = Callable[[], datetime]


def utc_now() -> datetime:
    """The wall clock of a live server (UTC)."""
    return datetime.now(UTC)


@dataclass(frozen=True)
class Study:
    id: int
    name: str
    plan: Plan
    plan_toml: str


@dataclass(frozen=True)
class Participant:
    id: int
    study_id: int
    code: str
    number: int
    """0-based enrolment number: the Latin-square row."""


@dataclass(frozen=True)
class Trial:
    """One trial row with its condition's and task's names."""

    id: int
    participant_id: int
    position: int
    attempt: int
    condition: str
    approach: str
    task: str
    repetition: int
    status: str
    started_ms: float | None
    ended_ms: float | None
    outcome: str | None
    outcome_source: str | None
    log_file: str | None
    started_at: str | None
    ended_at: str | None

    @property
    def duration_s(self) -> float | None:
        """Task time [s] from the server clock, once the trial ended."""
        if self.started_ms is None or self.ended_ms is None:
            return None
        return (self.ended_ms - self.started_ms) / 1000.0


def check_file(path: Path) -> None:
    """Refuse ``path`` unless it is missing, empty, or an mtrc study store this version can
    read; reads only (the file is left as it was).

    Raises:
        StudyStoreError: one line naming the file and why.
    """
    path = Path(path)
    if not path.exists() or path.stat().st_size == 0:
        return
    if path.is_dir():
        raise StudyStoreError(f"{path}: is a directory, not a study store", path=str(path))
    with path.open("rb") as file:
        head = file.read(len(SQLITE_MAGIC))
    if head != SQLITE_MAGIC:
        raise StudyStoreError(
            f"{path}: not an mtrc study store (not an SQLite database); left unchanged",
            path=str(path),
        )
    try:
        with closing(sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True)) as db:
            app_id = db.execute("PRAGMA application_id").fetchone()[0]
            version = db.execute("PRAGMA user_version").fetchone()[0]
            tables = db.execute("SELECT count(*) FROM sqlite_master").fetchone()[0]
            check = db.execute("PRAGMA quick_check").fetchone()[0]
    except sqlite3.DatabaseError as error:
        raise StudyStoreError(
            f"{path}: the study store is damaged ({error}); left unchanged", path=str(path)
        ) from None
    if check != "ok":
        first = " ".join(str(check).split())[:160]  # the first problem, on one line
        raise StudyStoreError(
            f"{path}: the study store is damaged ({first}); left unchanged", path=str(path)
        )
    if app_id != APPLICATION_ID and (app_id != 0 or tables):
        raise StudyStoreError(
            f"{path}: not an mtrc study store (another program's SQLite database); left unchanged",
            path=str(path),
        )
    if version > SCHEMA_VERSION:
        raise StudyStoreError(
            f"{path}: made by a newer mtrc (schema {version}, this one reads up to "
            f"{SCHEMA_VERSION}); left unchanged",
            path=str(path),
        )


class StudyStore:
    """The study store at ``path`` (created with the current schema when missing).

    Args:
        path: the SQLite file (``record_dir / STORE_NAME``).
        wall_clock: the wall clock of the ``*_at`` columns (default UTC now).

    Raises:
        StudyStoreError: the file is refused (``check_file``) or cannot be opened for writing.
    """

    def __init__(self, path: Path, wall_clock: WallClock = utc_now) -> None:
        self.path = Path(path)
        self._now = wall_clock
        check_file(self.path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._db = sqlite3.connect(self.path, isolation_level=None, check_same_thread=False)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=FULL")
            self._db.execute("PRAGMA foreign_keys=ON")
            self._migrate()
        except (OSError, sqlite3.Error) as error:
            raise StudyStoreError(
                f"{self.path}: cannot open the study store ({error})", path=str(self.path)
            ) from None

    @classmethod
    def in_directory(cls, record_dir: Path, wall_clock: WallClock = utc_now) -> StudyStore:
        """The store of a record directory."""
        return cls(Path(record_dir) / STORE_NAME, wall_clock)

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> StudyStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- plumbing ------------------------------------------------------------------------------

    @contextmanager
    def _transaction(self) -> Iterator[sqlite3.Connection]:
        """One event: committed on success (durable at return), rolled back on an error."""
        self._db.execute("BEGIN IMMEDIATE")
        try:
            yield self._db
        except BaseException:
            self._db.execute("ROLLBACK")
            raise
        self._db.execute("COMMIT")

    def _migrate(self) -> None:
        version = self._db.execute("PRAGMA user_version").fetchone()[0]
        for step in range(version, SCHEMA_VERSION):
            with self._transaction() as db:
                for statement in MIGRATIONS[step].split(";"):
                    if statement.strip():
                        db.execute(statement)
                db.execute(f"PRAGMA application_id={APPLICATION_ID}")
                db.execute(f"PRAGMA user_version={step + 1}")

    def _stamp(self) -> str:
        return self._now().astimezone(UTC).isoformat(timespec="milliseconds")

    def schema_version(self) -> int:
        return int(self._db.execute("PRAGMA user_version").fetchone()[0])

    # -- studies -------------------------------------------------------------------------------

    def create_study(self, plan_toml: str, source: str = "plan") -> Study:
        """A new study from a plan's TOML text (kept whole), with its conditions and tasks.

        Raises:
            PlanError: the plan is bad (nothing is written).
            StudyRefusedError: a study of that name exists.
        """
        plan = parse_plan(plan_toml, source)
        name = plan.study.name
        with self._transaction() as db:
            if db.execute("SELECT 1 FROM studies WHERE name = ?", (name,)).fetchone():
                raise StudyRefusedError(
                    f"a study named {name!r} exists already in {self.path}; rename it in "
                    "the plan's [study] name",
                    study=name,
                )
            study_id = db.execute(
                "INSERT INTO studies (name, plan_toml, created_at) VALUES (?, ?, ?)",
                (name, plan_toml, self._stamp()),
            ).lastrowid
            for condition in plan.conditions:
                db.execute(
                    "INSERT INTO conditions (study_id, name, approach, settings_json) "
                    "VALUES (?, ?, ?, ?)",
                    (
                        study_id,
                        condition.name,
                        condition.approach,
                        condition.settings.model_dump_json(exclude_none=True),
                    ),
                )
            for task in plan.tasks:
                db.execute(
                    "INSERT INTO tasks (study_id, name, text, object, success_json) "
                    "VALUES (?, ?, ?, ?, ?)",
                    (study_id, task.name, task.text, task.object, task.success.model_dump_json()),
                )
        assert study_id is not None
        return Study(study_id, name, plan, plan_toml)

    def studies(self) -> list[str]:
        """Every study's name, oldest first."""
        return [row[0] for row in self._db.execute("SELECT name FROM studies ORDER BY id")]

    def study(self, name: str) -> Study:
        """The study called ``name``.

        Raises:
            StudyRefusedError: there is none (the line lists the studies there are).
        """
        row = self._db.execute(
            "SELECT id, name, plan_toml FROM studies WHERE name = ?", (name,)
        ).fetchone()
        if row is None:
            known = ", ".join(self.studies()) or "none yet"
            raise StudyRefusedError(
                f"no study named {name!r} in {self.path} (studies: {known})", study=name
            )
        return Study(row[0], row[1], parse_plan(row[2], f"study {name}"), row[2])

    def study_of(self, study_id: int) -> Study:
        row = self._db.execute("SELECT name FROM studies WHERE id = ?", (study_id,)).fetchone()
        if row is None:
            raise StudyRefusedError(f"no study number {study_id}", study_id=study_id)
        return self.study(row[0])

    # -- participants --------------------------------------------------------------------------

    def enroll(self, study_id: int, code: str) -> Participant:
        """Enroll a participant by anonymous ``code`` and write their schedule (the
        Latin-square row of their enrolment number).

        Raises:
            StudyRefusedError: a bad or already used code.
        """
        if not CODE.match(code):
            raise StudyRefusedError(
                f"participant code {code!r}: use an anonymous code of up to 16 letters, digits, "
                "_ or - (e.g. P07), never a name",
                code=code,
            )
        study = self.study_of(study_id)
        ids = self._ids(study_id)
        with self._transaction() as db:
            if db.execute(
                "SELECT 1 FROM participants WHERE study_id = ? AND code = ?", (study_id, code)
            ).fetchone():
                raise StudyRefusedError(
                    f"participant {code} is enrolled in {study.name} already", code=code
                )
            number = db.execute(
                "SELECT count(*) FROM participants WHERE study_id = ?", (study_id,)
            ).fetchone()[0]
            participant_id = db.execute(
                "INSERT INTO participants (study_id, code, number, enrolled_at) "
                "VALUES (?, ?, ?, ?)",
                (study_id, code, number, self._stamp()),
            ).lastrowid
            for planned in schedule(study.plan, number):
                db.execute(
                    "INSERT INTO trials (participant_id, position, condition_id, task_id, "
                    "repetition, status) VALUES (?, ?, ?, ?, ?, 'planned')",
                    (
                        participant_id,
                        planned.position,
                        ids["condition"][planned.condition],
                        ids["task"][planned.task],
                        planned.repetition,
                    ),
                )
        assert participant_id is not None
        return Participant(participant_id, study_id, code, number)

    def _ids(self, study_id: int) -> dict[str, dict[str, int]]:
        return {
            kind: dict(
                self._db.execute(f"SELECT name, id FROM {kind}s WHERE study_id = ?", (study_id,))
            )
            for kind in ("condition", "task")
        }

    def participants(self, study_id: int) -> list[Participant]:
        rows = self._db.execute(
            "SELECT id, study_id, code, number FROM participants WHERE study_id = ? "
            "ORDER BY number",
            (study_id,),
        )
        return [Participant(*row) for row in rows]

    def participant(self, participant_id: int) -> Participant:
        row = self._db.execute(
            "SELECT id, study_id, code, number FROM participants WHERE id = ?",
            (participant_id,),
        ).fetchone()
        if row is None:
            raise StudyRefusedError(f"no participant number {participant_id}")
        return Participant(*row)

    # -- trials --------------------------------------------------------------------------------

    _TRIAL_SELECT: Final = (
        "SELECT t.id, t.participant_id, t.position, t.attempt, c.name, c.approach, k.name, "
        "t.repetition, t.status, t.started_ms, t.ended_ms, t.outcome, t.outcome_source, "
        "t.log_file, t.started_at, t.ended_at FROM trials t "
        "JOIN conditions c ON c.id = t.condition_id JOIN tasks k ON k.id = t.task_id "
    )

    def trials(
        self, *, participant_id: int | None = None, study_id: int | None = None
    ) -> list[Trial]:
        """Trials of a participant or a whole study, in schedule order."""
        if participant_id is not None:
            where, arg = "WHERE t.participant_id = ?", participant_id
        elif study_id is not None:
            where = "JOIN participants p ON p.id = t.participant_id WHERE p.study_id = ?"
            arg = study_id
        else:
            raise ValueError("give participant_id or study_id")
        rows = self._db.execute(
            self._TRIAL_SELECT + where + " ORDER BY t.participant_id, t.position, t.attempt",
            (arg,),
        )
        return [Trial(*row) for row in rows]

    def trial(self, trial_id: int) -> Trial:
        row = self._db.execute(self._TRIAL_SELECT + "WHERE t.id = ?", (trial_id,)).fetchone()
        if row is None:
            raise StudyRefusedError(f"no trial number {trial_id}", trial_id=trial_id)
        return Trial(*row)

    def next_trial(self, participant_id: int) -> Trial | None:
        """The participant's running trial, else their first planned one; None when done."""
        for trial in self.trials(participant_id=participant_id):
            if trial.status in ("running", "planned"):
                return trial
        return None

    def running_trial(self, study_id: int) -> Trial | None:
        row = self._db.execute(
            self._TRIAL_SELECT + "JOIN participants p ON p.id = t.participant_id "
            "WHERE p.study_id = ? AND t.status = 'running'",
            (study_id,),
        ).fetchone()
        return None if row is None else Trial(*row)

    def start_trial(self, trial_id: int, *, server_ms: float, log_file: str | None) -> Trial:
        """Start a planned trial at ``server_ms`` [ms, server clock] recorded in ``log_file``.

        Raises:
            StudyRefusedError: the trial is not planned, or another trial of the study runs.
        """
        trial = self.trial(trial_id)
        if trial.status != "planned":
            raise StudyRefusedError(f"trial {trial_id} is {trial.status}, not planned")
        participant = self.participant(trial.participant_id)
        running = self.running_trial(participant.study_id)
        if running is not None:
            raise StudyRefusedError(
                f"trial {running.id} is still running: stop or abort it first",
                trial_id=running.id,
            )
        with self._transaction() as db:
            db.execute(
                "UPDATE trials SET status = 'running', started_ms = ?, started_at = ?, "
                "log_file = ? WHERE id = ?",
                (server_ms, self._stamp(), log_file, trial_id),
            )
        return self.trial(trial_id)

    def _running(self, trial_id: int) -> Trial:
        trial = self.trial(trial_id)
        if trial.status != "running":
            raise StudyRefusedError(f"trial {trial_id} is {trial.status}, not running")
        return trial

    def stop_trial(
        self,
        trial_id: int,
        *,
        server_ms: float,
        outcome: Outcome | None = None,
        source: OutcomeSource = "supervisor",
    ) -> Trial:
        """End a running trial at ``server_ms`` [ms], with its outcome when known."""
        self._running(trial_id)
        with self._transaction() as db:
            db.execute(
                "UPDATE trials SET status = 'done', ended_ms = ?, ended_at = ?, "
                "outcome = ?, outcome_source = ? WHERE id = ?",
                (server_ms, self._stamp(), outcome, source if outcome else None, trial_id),
            )
        return self.trial(trial_id)

    def abort_trial(self, trial_id: int, *, server_ms: float) -> Trial:
        """Abort a running trial; the same trial is planned again as the next attempt."""
        trial = self._running(trial_id)
        with self._transaction() as db:
            db.execute(
                "UPDATE trials SET status = 'aborted', ended_ms = ?, ended_at = ? WHERE id = ?",
                (server_ms, self._stamp(), trial_id),
            )
            db.execute(
                "INSERT INTO trials (participant_id, position, attempt, condition_id, task_id, "
                "repetition, status) SELECT participant_id, position, attempt + 1, "
                "condition_id, task_id, repetition, 'planned' FROM trials WHERE id = ?",
                (trial_id,),
            )
        return self.trial(trial.id)

    def mark(self, trial_id: int, outcome: Outcome, source: OutcomeSource = "supervisor") -> Trial:
        """Set (or override) the outcome of a running or done trial."""
        trial = self.trial(trial_id)
        if trial.status not in ("running", "done"):
            raise StudyRefusedError(f"trial {trial_id} is {trial.status}: nothing to mark")
        if outcome not in ("success", "failure"):
            raise StudyRefusedError(f"outcome {outcome!r}: success or failure")
        with self._transaction() as db:
            db.execute(
                "UPDATE trials SET outcome = ?, outcome_source = ? WHERE id = ?",
                (outcome, source, trial_id),
            )
        return self.trial(trial_id)

    # -- questionnaires and notes --------------------------------------------------------------

    def answer(
        self, participant_id: int, condition: str, questionnaire: str, values: Mapping[str, float]
    ) -> None:
        """Store (or replace) a participant's answers for one condition in one transaction."""
        participant = self.participant(participant_id)
        ids = self._ids(participant.study_id)["condition"]
        if condition not in ids:
            raise StudyRefusedError(f"no condition {condition!r} in this study")
        stamp = self._stamp()
        with self._transaction() as db:
            for item, value in values.items():
                db.execute(
                    "INSERT INTO answers (participant_id, condition_id, questionnaire, item, "
                    "value, answered_at) VALUES (?, ?, ?, ?, ?, ?) ON CONFLICT "
                    "(participant_id, condition_id, questionnaire, item) DO UPDATE SET "
                    "value = excluded.value, answered_at = excluded.answered_at",
                    (participant_id, ids[condition], questionnaire, item, float(value), stamp),
                )

    def answers(self, study_id: int) -> list[dict[str, Any]]:
        """Every answer of the study: participant, condition, approach, questionnaire, item,
        value, answered_at."""
        rows = self._db.execute(
            "SELECT p.code, c.name, c.approach, a.questionnaire, a.item, a.value, a.answered_at "
            "FROM answers a JOIN participants p ON p.id = a.participant_id "
            "JOIN conditions c ON c.id = a.condition_id WHERE p.study_id = ? "
            "ORDER BY p.number, c.id, a.questionnaire, a.id",
            (study_id,),
        )
        keys = ("participant", "condition", "approach", "questionnaire", "item", "value")
        return [{**dict(zip(keys, row[:6], strict=True)), "answered_at": row[6]} for row in rows]

    def answered(self, participant_id: int, condition: str) -> set[str]:
        """The questionnaires a participant has answered for ``condition``."""
        rows = self._db.execute(
            "SELECT DISTINCT a.questionnaire FROM answers a JOIN conditions c "
            "ON c.id = a.condition_id WHERE a.participant_id = ? AND c.name = ?",
            (participant_id, condition),
        )
        return {row[0] for row in rows}

    def note(
        self,
        study_id: int,
        text: str,
        *,
        participant_id: int | None = None,
        trial_id: int | None = None,
    ) -> None:
        """A supervisor's note (1..2000 characters)."""
        text = text.strip()
        if not 0 < len(text) <= 2000:
            raise StudyRefusedError("a note has 1 to 2000 characters")
        with self._transaction() as db:
            db.execute(
                "INSERT INTO notes (study_id, participant_id, trial_id, text, written_at) "
                "VALUES (?, ?, ?, ?, ?)",
                (study_id, participant_id, trial_id, text, self._stamp()),
            )

    def notes(self, study_id: int) -> list[dict[str, Any]]:
        rows = self._db.execute(
            "SELECT p.code, n.trial_id, n.text, n.written_at FROM notes n "
            "LEFT JOIN participants p ON p.id = n.participant_id WHERE n.study_id = ? "
            "ORDER BY n.id",
            (study_id,),
        )
        keys = ("participant", "trial", "text", "written_at")
        return [dict(zip(keys, row, strict=True)) for row in rows]

    def settings_of(self, study_id: int, condition: str) -> dict[str, Any]:
        row = self._db.execute(
            "SELECT settings_json FROM conditions WHERE study_id = ? AND name = ?",
            (study_id, condition),
        ).fetchone()
        return {} if row is None else dict(json.loads(row[0]))
