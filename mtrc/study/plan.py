"""A study plan: conditions (the seed's approaches and their settings) x tasks x repetitions,
read from TOML and checked, and each participant's counterbalanced order (seed 6.3).

A plan (see docs/study.md for a full example)::

    [study]
    name = "seed-6.3"
    repetitions = 3

    [[conditions]]
    name = "absolute"
    approach = "synergy_absolute"
    settings = { synergy = "g3" }

    [[tasks]]
    name = "grasp-release"
    text = "Grasp the ball, lift it and put it down again."
    success = { rule = "lifted", object = "ball", height_m = 0.05, hold_s = 2.0 }

Order: the conditions follow a balanced Latin square (Williams design) row chosen by the
participant's enrolment number, so every condition comes first equally often and, for an even
number of conditions, every condition follows every other once; within a condition the tasks
come in the plan's order (the seed's rising difficulty), each repeated ``repetitions`` times in
a row (learning shows as the repetitions' times).
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Final, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from mtrc.study.errors import PlanError

APPROACHES: Final = ("synergy_absolute", "synergy_relative", "fingertips")
"""The seed's three approaches (seed 4.3.2, 4.3.3, 4.4), named as the page's modes."""
NAME: Final = r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$"
"""Names of studies, conditions, tasks and questions: letters, digits, ``_ . -``."""
Box = tuple[tuple[float, float], tuple[float, float], tuple[float, float]]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ConditionSettings(_Strict):
    """What a condition fixes besides its approach."""

    synergy: Literal["g1", "g2", "g3", "g4", "g5", "g6", "g7", "g8", "g9"] | None = None
    """The grasp synergy the synergy approaches use (unset: the page's current one)."""
    settle_s: float | None = Field(None, ge=0.0, le=10.0)
    """The gesture settle time [s] (seed: 1.0; mtrc's default 0.25)."""
    speed_scale: float | None = Field(None, gt=0.0, le=1.0)
    """The live speed scale for the condition's trials (0 < s <= 1)."""


class Condition(_Strict):
    """One approach with its settings."""

    name: Annotated[str, Field(pattern=NAME)]
    approach: Literal["synergy_absolute", "synergy_relative", "fingertips"]
    settings: ConditionSettings = ConditionSettings()


class SupervisorRule(_Strict):
    """The supervisor marks success or failure."""

    rule: Literal["supervisor"] = "supervisor"


class LiftedRule(_Strict):
    """Success: ``object`` lifted at least ``height_m`` above where it lay and held there for
    ``hold_s`` (seed 6.3's "grasp an object")."""

    rule: Literal["lifted"]
    object: str
    height_m: float = Field(0.05, gt=0.0, le=1.0)
    hold_s: float = Field(2.0, ge=0.0, le=60.0)


class ZoneRule(_Strict):
    """Success: ``object`` rests inside ``zone``, a box ``[[x0, x1], [y0, y1], [z0, z1]]`` [m,
    world] (seed 6.3's "put it into a box")."""

    rule: Literal["in_zone"]
    object: str
    zone: Box
    hold_s: float = Field(1.0, ge=0.0, le=60.0)

    @model_validator(mode="after")
    def _ordered(self) -> ZoneRule:
        for axis, (low, high) in zip("xyz", self.zone, strict=True):
            if not low < high:
                raise ValueError(f"zone's {axis} range [{low}, {high}] is empty")
        return self


SuccessRule = Annotated[SupervisorRule | LiftedRule | ZoneRule, Field(discriminator="rule")]


class Task(_Strict):
    """A task as the operator reads it on the tablet, with its success rule."""

    name: Annotated[str, Field(pattern=NAME)]
    text: Annotated[str, Field(min_length=1, max_length=300)]
    object: str | None = None
    """The object the task uses (for the report; the rule names its own)."""
    success: SuccessRule = SupervisorRule()


class Question(_Strict):
    """A question after each condition, answered on a scale ``low`` .. ``high``."""

    id: Annotated[str, Field(pattern=NAME)]
    text: Annotated[str, Field(min_length=1, max_length=300)]
    low: int = 1
    high: int = 7
    low_label: str = ""
    high_label: str = ""

    @model_validator(mode="after")
    def _scale(self) -> Question:
        if not self.low < self.high:
            raise ValueError(f"scale {self.low}..{self.high} is empty")
        return self


SEED_QUESTIONS: Final = (
    Question(
        id="difficulty",
        text="How difficult were the tasks with this control?",
        low_label="very easy",
        high_label="very difficult",
    ),
    Question(
        id="help",
        text="How much help did you need?",
        low_label="none",
        high_label="a lot",
    ),
    Question(
        id="intuitive",
        text="How intuitive was this control?",
        low_label="not at all",
        high_label="very",
    ),
)
"""The seed's questions after a task was done several times (seed 6.3)."""


class Questionnaire(_Strict):
    """What the tablet asks after each condition: raw NASA-TLX and the plan's questions."""

    tlx: bool = True
    tlx_weighted: bool = False
    """Also the 15 pairwise comparisons of the weighted NASA-TLX (needs ``tlx``)."""
    questions: tuple[Question, ...] = SEED_QUESTIONS

    @model_validator(mode="after")
    def _weighted_needs_scales(self) -> Questionnaire:
        if self.tlx_weighted and not self.tlx:
            raise ValueError("tlx_weighted needs tlx = true (the weights weigh the six scales)")
        return self


class StudyHead(_Strict):
    name: Annotated[str, Field(pattern=NAME)]
    description: str = ""
    repetitions: int = Field(3, ge=1, le=50)


class Plan(_Strict):
    """A whole study plan (module docstring)."""

    study: StudyHead
    conditions: Annotated[tuple[Condition, ...], Field(min_length=1, max_length=12)]
    tasks: Annotated[tuple[Task, ...], Field(min_length=1, max_length=50)]
    questionnaire: Questionnaire = Questionnaire()

    @model_validator(mode="after")
    def _unique(self) -> Plan:
        for what, names in (
            ("conditions", [c.name for c in self.conditions]),
            ("tasks", [t.name for t in self.tasks]),
            ("questionnaire.questions", [q.id for q in self.questionnaire.questions]),
        ):
            seen: set[str] = set()
            for name in names:
                if name in seen:
                    raise ValueError(f"{what}: the name {name!r} is used twice")
                seen.add(name)
        return self

    def condition(self, name: str) -> Condition:
        return next(c for c in self.conditions if c.name == name)

    def task(self, name: str) -> Task:
        return next(t for t in self.tasks if t.name == name)


def _where(loc: tuple[int | str, ...]) -> str:
    """``('conditions', 1, 'approach')`` -> ``conditions[1].approach``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part in ("supervisor", "lifted", "in_zone") and out.endswith("success"):
            continue  # the discriminated union's tag: the rule is named by the field itself
        else:
            out += f".{part}" if out else str(part)
    return out


def parse_plan(text: str, source: str = "plan") -> Plan:
    """The plan in TOML ``text``.

    Raises:
        PlanError: one line naming ``source`` and the problem (TOML syntax with its line, or
            the field and why).
    """
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise PlanError(f"{source}: not valid TOML: {error}", source=source) from None
    return plan_from_dict(raw, source)


def plan_from_dict(raw: dict[str, Any], source: str = "plan") -> Plan:
    """The plan in the parsed TOML ``raw`` (``parse_plan``)."""
    try:
        return Plan.model_validate(raw)
    except ValidationError as error:
        first = error.errors()[0]
        where = _where(tuple(first["loc"]))
        message = re.sub(r"^Value error, ", "", first["msg"])
        if first["type"] == "missing":
            message = "missing"
        elif first["type"] == "extra_forbidden":
            message = "unknown key"
        elif first["type"] == "literal_error":
            message = f"{message}, got {first['input']!r}"
        more = error.error_count() - 1
        tail = f" (and {more} more problem{'s' if more > 1 else ''})" if more else ""
        prefix = f"{where}: " if where else ""
        raise PlanError(f"{source}: {prefix}{message}{tail}", source=source) from None


def read_plan(path: Path) -> tuple[Plan, str]:
    """The plan in the TOML file ``path`` and its text (kept in the store with the study).

    Raises:
        PlanError: unreadable or bad (``parse_plan``).
    """
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        why = getattr(error, "strerror", None) or str(error)
        raise PlanError(f"{path}: cannot read the plan ({why})", source=str(path)) from None
    return parse_plan(text, str(path)), text


def williams_rows(n: int) -> list[list[int]]:
    """The rows of a balanced Latin square over ``n`` conditions (Williams 1949): each row an
    order of ``0 .. n-1``; ``n`` rows for even ``n``, ``2 n`` (each row and its mirror) for odd
    ``n``, so that every condition follows every other equally often across the rows."""
    if n < 1:
        raise ValueError("a Latin square needs at least one condition")
    first = [0]
    low, high = 1, n - 1
    for k in range(1, n):
        if k % 2:
            first.append(low)
            low += 1
        else:
            first.append(high)
            high -= 1
    rows = [[(c + shift) % n for c in first] for shift in range(n)]
    if n % 2:
        rows += [list(reversed(row)) for row in rows]
    return rows


@dataclass(frozen=True)
class PlannedTrial:
    """One trial of a participant's schedule; ``position`` counts from 0."""

    position: int
    condition: str
    task: str
    repetition: int


def condition_order(plan: Plan, participant_number: int) -> list[str]:
    """The conditions' names in the order of participant ``participant_number`` (0-based
    enrolment number): row ``number mod rows`` of ``williams_rows``."""
    rows = williams_rows(len(plan.conditions))
    return [plan.conditions[i].name for i in rows[participant_number % len(rows)]]


def schedule(plan: Plan, participant_number: int) -> list[PlannedTrial]:
    """Every trial of participant ``participant_number`` in order (module docstring)."""
    trials: list[PlannedTrial] = []
    for condition in condition_order(plan, participant_number):
        for task in plan.tasks:
            for repetition in range(1, plan.study.repetitions + 1):
                trials.append(PlannedTrial(len(trials), condition, task.name, repetition))
    return trials
