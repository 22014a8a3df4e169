"""Automatic success rules over object poses: a lift must be held without a break, a zone
entered and stayed in; a missing object is never a success."""

from __future__ import annotations

from mtrc.study.plan import LiftedRule, SupervisorRule, ZoneRule
from mtrc.study.success import SuccessJudge


def _scene(z: float, x: float = 0.0) -> dict[str, object]:
    return {"objects": [{"name": "ball", "position": [x, -1.0, z], "quaternion": [0, 0, 0, 1]}]}


def _verdicts(judge: SuccessJudge, samples: list[tuple[float, float]]) -> list[bool | None]:
    return [judge.update(t, _scene(z)) for t, z in samples]


def test_a_lift_counts_only_when_held_for_the_hold_time_without_a_break() -> None:
    rule = LiftedRule(rule="lifted", object="ball", height_m=0.05, hold_s=2.0)
    judge = SuccessJudge(rule)
    # rests at 1.0, lifted 6 cm for 1.5 s, dips to 4 cm, lifted again for 2 s, put down
    samples = [(0.0, 1.0), (1.0, 1.06), (2.5, 1.06), (2.6, 1.04), (3.0, 1.06), (4.9, 1.07)]
    assert _verdicts(judge, samples) == [False] * 6
    assert judge.update(5.0, _scene(1.07)) is True
    assert judge.update(6.0, _scene(1.0)) is True  # put down afterwards: still a success


def test_a_zone_must_be_entered_and_an_absent_object_never_succeeds() -> None:
    rule = ZoneRule(rule="in_zone", object="ball", zone=((0.2, 0.4), (-1.1, -0.9), (0.9, 1.1)))
    judge = SuccessJudge(rule)
    assert judge.update(0.0, _scene(1.0, x=0.0)) is False
    assert judge.update(1.0, _scene(1.0, x=0.3)) is False
    assert judge.update(2.0, _scene(1.0, x=0.3)) is True
    elsewhere = SuccessJudge(rule)
    assert elsewhere.update(0.0, None) is False and elsewhere.update(9.0, None) is False
    assert elsewhere.missing
    assert SuccessJudge(SupervisorRule()).update(0.0, _scene(1.0)) is None
