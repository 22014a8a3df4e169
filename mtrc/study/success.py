"""Automatic success from the physics backend's object poses (``state.scene``, the replay
records' ``scene``): a task's rule (``mtrc.study.plan``) judged over a trial's samples.

- ``lifted``: the object's centre rose at least ``height_m`` above where it was at the trial's
  first sample and stayed there for ``hold_s`` without a break;
- ``in_zone``: the object's centre stayed inside the zone box for ``hold_s``.

A judge is fed samples in time order and says ``True`` from the moment the rule was met (it
stays met: releasing the object afterwards is the task's end, not a failure). ``supervisor``
rules are not judged (None). Positions [m, world], times [s].
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from mtrc.study.plan import LiftedRule, SupervisorRule, ZoneRule

Rule = SupervisorRule | LiftedRule | ZoneRule


def object_position(scene: Mapping[str, Any] | None, name: str) -> Sequence[float] | None:
    """The position of object ``name`` in a ``scene`` record, or None."""
    for item in (scene or {}).get("objects") or ():
        if item.get("name") == name:
            position: Sequence[float] = item["position"]
            return position
    return None


class SuccessJudge:
    """Judges one trial's rule over its samples (module docstring)."""

    def __init__(self, rule: Rule) -> None:
        self.rule = rule
        self._baseline_z: float | None = None
        self._since: float | None = None
        self.met = False
        self.missing = False
        """True when a sample lacked the rule's object (e.g. not on the physics backend)."""

    @property
    def judged(self) -> bool:
        """Whether this rule can be judged automatically."""
        return not isinstance(self.rule, SupervisorRule)

    def update(self, t_s: float, scene: Mapping[str, Any] | None) -> bool | None:
        """Take the sample at ``t_s``; the verdict so far (None for supervisor rules)."""
        rule = self.rule
        if isinstance(rule, SupervisorRule):
            return None
        if self.met:
            return True
        position = object_position(scene, rule.object)
        if position is None:
            self.missing = True
            self._since = None
            return False
        if isinstance(rule, LiftedRule):
            if self._baseline_z is None:
                self._baseline_z = float(position[2])
            inside = position[2] - self._baseline_z >= rule.height_m
        else:
            inside = all(
                low <= value <= high for value, (low, high) in zip(position, rule.zone, strict=True)
            )
        if not inside:
            self._since = None
            return False
        if self._since is None:
            self._since = t_s
        self.met = t_s - self._since >= rule.hold_s
        return self.met


def judge_records(rule: Rule, records: Iterable[Mapping[str, Any]]) -> bool | None:
    """The verdict of ``rule`` over replay records (``t`` [ms], ``scene``) of one trial."""
    judge = SuccessJudge(rule)
    verdict: bool | None = None
    for record in records:
        verdict = judge.update(float(record["t"]) / 1000.0, record.get("scene"))
    return verdict if judge.judged else None
