"""The questionnaires asked after each condition: NASA-TLX (Hart & Staveland 1988: six scales
0..100, in steps of 5; the raw TLX is their mean; where the plan asks for it, the weighted TLX
from the 15 pairwise comparisons) and the plan's questions (``mtrc.study.plan.Question``).

Answers are stored as ``questionnaire`` ``tlx`` (items: the scale keys below), ``tlx_pairs``
(items: ``"a-b"`` for each pair, ``TLX_PAIRS``) or ``questions`` (items: the questions' ids).
"""

from __future__ import annotations

import itertools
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


TLX_PAIRS: Final = tuple(itertools.combinations(TLX_KEYS, 2))
"""The weighted TLX's 15 pairs; the answer item of pair ``(a, b)`` is ``"a-b"``, its value 0
when ``a`` contributed more to the workload, 1 when ``b`` did."""


def pair_item(a: str, b: str) -> str:
    return f"{a}-{b}"


def tlx_weights(pairs: Mapping[str, float]) -> dict[str, int]:
    """Each scale's weight: how often it was chosen in the 15 pairs (0..5; they sum to 15)."""
    weights = dict.fromkeys(TLX_KEYS, 0)
    for a, b in TLX_PAIRS:
        weights[b if pairs[pair_item(a, b)] >= 0.5 else a] += 1
    return weights


def weighted_tlx(values: Mapping[str, float], pairs: Mapping[str, float]) -> float:
    """The weighted TLX score [0..100]: the ratings weighted by ``tlx_weights``, over 15."""
    weights = tlx_weights(pairs)
    return sum(weights[key] * values[key] for key in TLX_KEYS) / len(TLX_PAIRS)


def check_answers(plan: Plan, questionnaire: str, values: Mapping[str, float]) -> None:
    """Refuse answers that are incomplete, unknown or off their scale (one line).

    Raises:
        StudyRefusedError: naming the first problem.
    """
    if questionnaire == "tlx":
        if not plan.questionnaire.tlx:
            raise StudyRefusedError("this study's plan asks no NASA-TLX")
        expected = {key: (0.0, 100.0) for key in TLX_KEYS}
    elif questionnaire == "tlx_pairs":
        if not plan.questionnaire.tlx_weighted:
            raise StudyRefusedError("this study's plan asks no TLX pairwise comparisons")
        expected = {pair_item(a, b): (0.0, 1.0) for a, b in TLX_PAIRS}
    elif questionnaire == "questions":
        expected = {q.id: (float(q.low), float(q.high)) for q in plan.questionnaire.questions}
    else:
        raise StudyRefusedError(f"questionnaire {questionnaire!r}: tlx, tlx_pairs or questions")
    missing = sorted(set(expected) - set(values))
    unknown = sorted(set(values) - set(expected))
    if missing:
        raise StudyRefusedError(f"{questionnaire}: no answer for {', '.join(missing)}")
    if unknown:
        raise StudyRefusedError(f"{questionnaire}: no such item {', '.join(unknown)}")
    for item, value in values.items():
        low, high = expected[item]
        if questionnaire == "tlx_pairs" and value not in (0.0, 1.0):
            raise StudyRefusedError(f"tlx_pairs.{item}: 0 (the first) or 1 (the second)")
        if not low <= value <= high:
            raise StudyRefusedError(f"{questionnaire}.{item}: {value} is not in {low}..{high}")
