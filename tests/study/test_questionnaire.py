"""Questionnaires: the weighted TLX from its 15 pairs; incomplete, unknown and off-scale
answers refused in one line; a weighted plan asks the pairs after each condition."""

from __future__ import annotations

from pathlib import Path

import pytest

from mtrc.study.desk import StudyDesk
from mtrc.study.errors import PlanError, StudyRefusedError
from mtrc.study.plan import parse_plan
from mtrc.study.questionnaire import (
    TLX_KEYS,
    TLX_PAIRS,
    check_answers,
    pair_item,
    raw_tlx,
    tlx_weights,
    weighted_tlx,
)
from mtrc.study.store import StudyStore

PLAN = """
[study]
name = "weighted"
repetitions = 1

[[conditions]]
name = "absolute"
approach = "synergy_absolute"

[[tasks]]
name = "pinch"
text = "Pinch."

[questionnaire]
tlx_weighted = true
questions = []
"""
FIRST = {pair_item(a, b): 0.0 for a, b in TLX_PAIRS}  # always the first of the pair
RATINGS = {
    "mental": 80.0,
    "physical": 10.0,
    "temporal": 50.0,
    "performance": 30.0,
    "effort": 60.0,
    "frustration": 20.0,
}


def test_the_weighted_tlx_weighs_each_scale_by_how_often_it_was_chosen() -> None:
    assert len(TLX_PAIRS) == 15
    weights = tlx_weights(FIRST)
    assert weights == {
        "mental": 5,
        "physical": 4,
        "temporal": 3,
        "performance": 2,
        "effort": 1,
        "frustration": 0,
    }
    assert weighted_tlx(RATINGS, FIRST) == (400 + 40 + 150 + 60 + 60 + 0) / 15
    assert raw_tlx(RATINGS) == 250 / 6


def test_bad_answers_are_refused_in_one_line() -> None:
    plan = parse_plan(PLAN)
    with pytest.raises(StudyRefusedError, match="no answer for frustration"):
        check_answers(plan, "tlx", {k: 50.0 for k in TLX_KEYS[:5]})
    with pytest.raises(StudyRefusedError, match=r"tlx\.mental: 101.0 is not in 0.0..100.0"):
        check_answers(plan, "tlx", {**RATINGS, "mental": 101.0})
    with pytest.raises(StudyRefusedError, match="no such item boredom"):
        check_answers(plan, "tlx", {**RATINGS, "boredom": 1.0})
    with pytest.raises(StudyRefusedError, match=r"0 \(the first\) or 1"):
        check_answers(plan, "tlx_pairs", {**FIRST, "mental-physical": 0.5})
    check_answers(plan, "tlx_pairs", FIRST)
    with pytest.raises(PlanError, match="tlx_weighted needs tlx = true"):
        parse_plan(PLAN.replace("tlx_weighted = true", "tlx = false\ntlx_weighted = true"))


def test_a_weighted_plan_asks_the_pairs_after_the_condition(tmp_path: Path) -> None:
    t = [0.0]
    store = StudyStore.in_directory(tmp_path)
    desk = StudyDesk(store, lambda: t[0], lambda: None, lambda: None)
    desk.create(PLAN)
    desk.enroll("P01")
    trial = desk.running() or store.next_trial(1)
    assert trial is not None
    store.start_trial(trial.id, server_ms=0.0, log_file=None)
    desk.stop("success")
    due = desk.tablet()["questionnaire"]
    assert [pair[:3:2] for pair in due["pairs"]] == [list(p) for p in TLX_PAIRS]
    desk.answer("tlx", RATINGS)
    assert desk.tablet()["questionnaire"]["tlx"] == []  # only the pairs are left
    desk.answer("tlx_pairs", FIRST)
    assert desk.tablet() == {"done": True}
    kinds = {a["questionnaire"] for a in store.answers(1)}
    assert kinds == {"tlx", "tlx_pairs"}
