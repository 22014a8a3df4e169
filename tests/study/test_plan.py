"""Study plans: the seed's plan reads; every bad plan is refused with one line naming the
problem; the Latin square balances the order of the approaches."""

from __future__ import annotations

import itertools
from collections import Counter
from pathlib import Path

import pytest

from mtrc.study.errors import PlanError
from mtrc.study.plan import condition_order, parse_plan, read_plan, schedule, williams_rows

PLAN = Path(__file__).with_name("seed_plan.toml")
GOOD = PLAN.read_text()


def test_the_seed_plan_reads_with_the_seed_questions() -> None:
    plan, text = read_plan(PLAN)
    assert text == GOOD
    assert [c.approach for c in plan.conditions] == [
        "synergy_absolute",
        "synergy_relative",
        "fingertips",
    ]
    assert [t.success.rule for t in plan.tasks] == ["lifted", "supervisor", "in_zone"]
    assert [q.id for q in plan.questionnaire.questions] == ["difficulty", "help", "intuitive"]
    assert plan.questionnaire.tlx


BAD = {
    "TOML syntax": (GOOD.replace("repetitions = 2", "repetitions = "), "not valid TOML"),
    "an unknown approach": (
        GOOD.replace('"synergy_relative"', '"joystick"'),
        "conditions[1].approach: Input should be 'synergy_absolute', 'synergy_relative' or "
        "'fingertips', got 'joystick'",
    ),
    "no tasks": (GOOD.split("[[tasks]]")[0], "tasks: missing"),
    "a misspelt key": (
        GOOD.replace("repetitions = 2", "repetition = 2"),
        "study.repetition: unknown key",
    ),
    "zero repetitions": (
        GOOD.replace("repetitions = 2", "repetitions = 0"),
        "study.repetitions: Input should be greater than or equal to 1",
    ),
    "a condition twice": (
        GOOD.replace('name = "relative"', 'name = "absolute"'),
        "conditions: the name 'absolute' is used twice",
    ),
    "an unknown success rule": (
        GOOD.replace('rule = "lifted"', 'rule = "levitated"'),
        "tasks[0].success",
    ),
    "an empty zone": (
        GOOD.replace("[0.95, 1.1]", "[1.1, 0.95]"),
        "tasks[2].success: zone's z range [1.1, 0.95] is empty",
    ),
    "an unknown synergy": (
        GOOD.replace(
            'synergy = "g3" }\n\n[[conditions]]\nname = "fingertips"',
            'synergy = "g10" }\n\n[[conditions]]\nname = "fingertips"',
        ),
        "conditions[1].settings.synergy: Input should be 'g1'",
    ),
    "a study name with a space": (
        GOOD.replace('name = "seed-6.3"', 'name = "seed 6.3"'),
        "study.name: String should match pattern",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_plan_is_refused_in_one_line_naming_the_problem(case: str) -> None:
    text, expected = BAD[case]
    assert text != GOOD
    with pytest.raises(PlanError) as caught:
        parse_plan(text, "plan.toml")
    detail = caught.value.detail
    assert detail.startswith("plan.toml: ")
    assert expected in detail
    assert "\n" not in detail


def test_an_unreadable_plan_is_named(tmp_path: Path) -> None:
    with pytest.raises(PlanError, match=r"missing.toml: cannot read the plan"):
        read_plan(tmp_path / "missing.toml")


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 6])
def test_every_row_of_the_latin_square_is_an_order_and_positions_balance(n: int) -> None:
    rows = williams_rows(n)
    assert all(sorted(row) == list(range(n)) for row in rows)
    for position in range(n):
        counts = Counter(row[position] for row in rows)
        assert len(set(counts.values())) == 1 and len(counts) == n
    # carry-over: every ordered pair of neighbours appears equally often (Williams)
    pairs = Counter(pair for row in rows for pair in itertools.pairwise(row))
    assert len(pairs) == n * (n - 1) or n == 1
    assert len(set(pairs.values())) <= 1


def test_participants_take_the_rows_in_turn_and_tasks_rise_within_a_condition() -> None:
    plan = parse_plan(GOOD)
    orders = [tuple(condition_order(plan, number)) for number in range(6)]
    assert len(set(orders)) == 6  # three conditions: six rows, then they repeat
    assert condition_order(plan, 6) == list(orders[0])
    trials = schedule(plan, 1)
    assert [t.position for t in trials] == list(range(18))
    first_condition = [t for t in trials if t.condition == orders[1][0]]
    assert [(t.task, t.repetition) for t in first_condition] == [
        ("grasp-release", 1),
        ("grasp-release", 2),
        ("grasp-move", 1),
        ("grasp-move", 2),
        ("into-box", 1),
        ("into-box", 2),
    ]
