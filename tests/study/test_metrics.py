"""Per-trial metrics over replay records: only the trial's stretch counts; the interlock's
time runs to the trial's end; gestures are counted once; IK failures are those of the trial."""

from __future__ import annotations

from typing import Any

from mtrc.study.metrics import Window, trial_metrics


def _record(t: float, **fields: Any) -> dict[str, Any]:
    return {"t": t, "interlock": False, "gestures": [], "palm": None, "ik_failures": 0, **fields}


def test_only_the_trials_stretch_counts() -> None:
    records = [
        _record(0.0, interlock=True, ik_failures=2, palm=[0.0, 0.0, 1.0]),  # before the trial
        _record(1000.0, interlock=True, ik_failures=2, palm=[0.0, 0.0, 1.0]),
        _record(1500.0, interlock=True, gestures=[{"id": 4}], palm=[0.3, 0.0, 1.0], ik_failures=3),
        _record(2000.0, interlock=False, gestures=[{"id": 4}, {"id": 5}], palm=[0.3, 0.4, 1.0]),
        _record(2500.0, interlock=True, ik_failures=5),
        _record(9000.0, interlock=True, palm=[9.0, 9.0, 9.0], ik_failures=9),  # after it
    ]
    metrics = trial_metrics(records, [Window(7, 1000.0, 3000.0), Window(8, 5000.0, 6000.0)])
    trial = metrics[7]
    assert trial.interlock_s == 1.0 + 0.5  # 1.0..2.0 s held, then 2.5 s to the end at 3.0 s
    assert trial.gestures == 2
    assert abs(trial.palm_path_m - 0.7) < 1e-12  # 0.3 along x, then 0.4 along y
    assert trial.ik_failures == 3  # 2 before the trial, 5 at its last record
    assert metrics[8].as_row() == {
        "interlock_s": 0.0,
        "gestures": 0,
        "palm_path_m": 0.0,
        "ik_failures": 0,
    }
