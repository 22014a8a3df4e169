"""The questionnaires asked after each condition: raw NASA-TLX (Hart & Staveland 1988: six
scales 0..100, in steps of 5; the raw TLX is their mean, without the weighting by the 15
pairwise comparisons) and the plan's questions (``mtrc.study.plan.Question``).

Answers are stored as ``questionnaire`` ``tlx`` (items: the scale keys below) or
``questions`` (items: the questions' ids).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Final

from mtrc.study.errors import StudyRefusedError
from mtrc.study.plan import Plan


@dataclass(frozen=True)
class TlxScale:
    key: str
    title: str
    question: str
    low: str
    high: str


TLX_SCALES: Final = (
    TlxScale(
        "mental", "Mental demand", "How mentally demanding was the task?", "Very low", "Very high"
    ),
    TlxScale(
        "physical",
        "Physical demand",
        "How physically demanding was the task?",
        "Very low",
        "Very high",
    ),
    TlxScale(
        "temporal",
        "Temporal demand",
        "How hurried or rushed was the pace of the task?",
        "Very low",
        "Very high",
    ),
    TlxScale(
        "performance",
        "Performance",
        "How successful were you in accomplishing what you were asked to do?",
        "Perfect",
        "Failure",
    ),
    TlxScale(
        "effort",
        "Effort",
        "How hard did you have to work to accomplish your level of performance?",
        "Very low",
        "Very high",
    ),
    TlxScale(
        "frustration",
        "Frustration",
        "How insecure, discouraged, irritated, stressed and annoyed were you?",
        "Very low",
        "Very high",
    ),
)
TLX_KEYS: Final = tuple(scale.key for scale in TLX_SCALES)


def raw_tlx(values: Mapping[str, float]) -> float:
    """The raw TLX score: the mean of the six scales [0..100]."""
    return sum(values[key] for key in TLX_KEYS) / len(TLX_KEYS)


def check_answers(plan: Plan, questionnaire: str, values: Mapping[str, float]) -> None:
    """Refuse answers that are incomplete, unknown or off their scale (one line).

    Raises:
        StudyRefusedError: naming the first problem.
    """
    if questionnaire == "tlx":
        if not plan.questionnaire.tlx:
            raise StudyRefusedError("this study's plan asks no NASA-TLX")
        expected = {key: (0.0, 100.0) for key in TLX_KEYS}
    elif questionnaire == "questions":
        expected = {q.id: (float(q.low), float(q.high)) for q in plan.questionnaire.questions}
    else:
        raise StudyRefusedError(f"questionnaire {questionnaire!r}: tlx or questions")
    missing = sorted(set(expected) - set(values))
    unknown = sorted(set(values) - set(expected))
    if missing:
        raise StudyRefusedError(f"{questionnaire}: no answer for {', '.join(missing)}")
    if unknown:
        raise StudyRefusedError(f"{questionnaire}: no such item {', '.join(unknown)}")
    for item, value in values.items():
        low, high = expected[item]
        if not low <= value <= high:
            raise StudyRefusedError(f"{questionnaire}.{item}: {value} is not in {low}..{high}")
