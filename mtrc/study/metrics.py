"""Per-trial metrics from a replayed touch log (the replay output's records, docs/protocol.md
"Replay output", plus ``ik_failures``, the Runtime's running count of rejected IK answers).

A trial is a stretch ``[start_ms, end_ms]`` of its session's log on the server clock (the
records' ``t`` is the line's ``rt``). Over the records inside it:

- ``interlock_s`` [s]: time the server's effective interlock was on (each record's state holds
  until the next record, the last one until the trial's end);
- ``gestures``: distinct gestures that appeared (a pointer-count change keeps its gesture);
- ``palm_path_m`` [m, world]: the length of the palm target's path;
- ``ik_failures``: IK answers rejected during the trial.

Pure: the caller replays the log (``mtrc.server.replay``) and passes its records.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class Window:
    """A trial's stretch of its log [ms, server clock]."""

    trial_id: int
    start_ms: float
    end_ms: float


@dataclass
class TrialMetrics:
    """The metrics of one trial (module docstring)."""

    interlock_s: float = 0.0
    gestures: int = 0
    palm_path_m: float = 0.0
    ik_failures: int = 0
    records: int = 0

    def as_row(self) -> dict[str, float | int]:
        return {
            "interlock_s": round(self.interlock_s, 3),
            "gestures": self.gestures,
            "palm_path_m": round(self.palm_path_m, 4),
            "ik_failures": self.ik_failures,
        }


@dataclass
class _Running:
    window: Window
    metrics: TrialMetrics = field(default_factory=TrialMetrics)
    gesture_ids: set[int] = field(default_factory=set)
    last_t: float | None = None
    last_interlock: bool = False
    last_palm: Sequence[float] | None = None
    ik_at_start: int | None = None
    ik_last: int = 0

    def take(self, record: Mapping[str, Any]) -> None:
        t = float(record["t"])
        m = self.metrics
        if self.last_t is not None and self.last_interlock:
            m.interlock_s += (t - self.last_t) / 1000.0
        self.last_t, self.last_interlock = t, bool(record.get("interlock"))
        for gesture in record.get("gestures") or ():
            self.gesture_ids.add(int(gesture["id"]))
        palm = record.get("palm")
        if palm is not None and self.last_palm is not None:
            m.palm_path_m += math.dist(palm, self.last_palm)
        if palm is not None:
            self.last_palm = palm
        failures = int(record.get("ik_failures", 0))
        if self.ik_at_start is None:
            self.ik_at_start = failures
        self.ik_last = failures
        m.records += 1

    def finish(self, before_ik: int | None) -> TrialMetrics:
        m = self.metrics
        if self.last_t is not None and self.last_interlock:
            m.interlock_s += max(0.0, self.window.end_ms - self.last_t) / 1000.0
        m.gestures = len(self.gesture_ids)
        start = before_ik if before_ik is not None else (self.ik_at_start or 0)
        m.ik_failures = max(0, self.ik_last - start) if self.metrics.records else 0
        return m


def trial_metrics(
    records: Iterable[Mapping[str, Any]], windows: Sequence[Window]
) -> dict[int, TrialMetrics]:
    """The metrics of each window's trial, in one pass over a log's replayed ``records``
    (in time order). A window with no record inside gets zeros."""
    running = {w.trial_id: _Running(w) for w in windows}
    before: dict[int, int | None] = {w.trial_id: None for w in windows}
    for record in records:
        t = float(record["t"])
        for window in windows:
            if t < window.start_ms:
                before[window.trial_id] = int(record.get("ik_failures", 0))
            elif t <= window.end_ms:
                running[window.trial_id].take(record)
    return {tid: run.finish(before[tid]) for tid, run in running.items()}
