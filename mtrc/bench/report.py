"""Benchmark figures: statistics of one problem/solver run, the machine, the table and the JSON.

The JSON is docs/protocol.md's "Benchmark output": ``{"machine": {...}, "results": [...]}``, each
result ``{"bench", "solver", "n", "success_rate", "time_ms": {"mean", "p50", "p99", "max"},
...extra figures}``. ``time_ms`` is wall time, ``cpu_ms`` the CPU time of the solving thread;
both include failures (a failure costs all the time it took). ``success_rate`` is success as
returned, ``in_time_rate`` success with the CPU time within the budget.
"""

from __future__ import annotations

import json
import math
import os
import platform
import sys
from collections.abc import Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

Result = dict[str, Any]
CURVE = "curve_"
"""Prefix of the success-vs-budget curve's bench names (``curve_<problem>``)."""


def time_stats(ms: Sequence[float]) -> dict[str, float | None]:
    """Mean, median, 99th percentile and maximum [ms] (None for an empty run)."""
    if not ms:
        return {"mean": None, "p50": None, "p99": None, "max": None}
    values = np.asarray(ms, dtype=float)
    return {
        "mean": float(values.mean()),
        "p50": float(np.percentile(values, 50)),
        "p99": float(np.percentile(values, 99)),
        "max": float(values.max()),
    }


def spread(values: Sequence[float], keys: Sequence[str] = ("p50", "p99", "max")) -> dict[str, Any]:
    """Some of ``time_stats``'s figures of ``values`` (None for none)."""
    stats = time_stats(values)
    return {key: stats[key] for key in keys}


def result(
    bench: str,
    solver: str,
    ms: Sequence[float],
    ok: Sequence[bool],
    position_errors: Sequence[float],
    orientation_errors: Sequence[float],
    budget_ms: float,
    tolerance: tuple[float, float],
    cpu_ms: Sequence[float],
    **extra: Any,
) -> Result:
    """One result record of docs/protocol.md with the shared extra figures.

    Extras: ``budget_ms``, ``tolerance`` (position [m], orientation [rad]), the median and
    worst goal errors of the answers, ``position_error_m`` / ``orientation_error_rad``, the CPU
    times ``cpu_ms``, ``in_time_rate`` (success within the CPU budget) and ``cpu_over_budget``
    (p99 and max of CPU time / budget).
    """
    n = len(ms)
    in_time = [k and c <= budget_ms for k, c in zip(ok, cpu_ms, strict=True)]
    ratio = [c / budget_ms for c in cpu_ms]

    def errors(values: Sequence[float]) -> dict[str, float | None]:
        finite = [v for v in values if math.isfinite(v)]
        if not finite:
            return {"p50": None, "max": None}
        return {"p50": float(np.percentile(finite, 50)), "max": float(max(finite))}

    record: Result = {
        "bench": bench,
        "solver": solver,
        "n": n,
        "success_rate": (sum(ok) / n) if n else 0.0,
        "time_ms": time_stats(ms),
        "in_time_rate": (sum(in_time) / n) if n else 0.0,
        "cpu_ms": time_stats(cpu_ms),
        "cpu_over_budget": {
            "p99": float(np.percentile(ratio, 99)) if n else None,
            "max": max(ratio) if n else None,
        },
        "budget_ms": budget_ms,
        "tolerance": {"position": tolerance[0], "orientation": tolerance[1]},
        "position_error_m": errors(position_errors),
        "orientation_error_rad": errors(orientation_errors),
    }
    record.update(extra)
    return record


def error_result(bench: str, solver: str, message: str) -> Result:
    """The record of a solver that could not run: no samples, and why."""
    return {
        "bench": bench,
        "solver": solver,
        "n": 0,
        "success_rate": 0.0,
        "time_ms": time_stats([]),
        "error": message,
    }


def add_excess_errors(records: Sequence[Result], errors: Sequence[Sequence[float]]) -> None:
    """Give each record (of the solvers that ran, in order) ``excess_error_m``: how much farther
    from its target each answer is than the best answer any of them returned for it [m]
    (``{"mean", "p50", "max"}``)."""
    ran = [r for r in records if "error" not in r]
    if not ran or not errors or not errors[0]:
        return
    best = np.min(np.array(errors, dtype=float), axis=0)
    for record, own in zip(ran, errors, strict=True):
        excess = np.array(own, dtype=float) - best
        record["excess_error_m"] = {
            "mean": float(excess.mean()),
            "p50": float(np.percentile(excess, 50)),
            "max": float(excess.max()),
        }


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _version(distribution: str) -> str | None:
    try:
        return metadata.version(distribution)
    except metadata.PackageNotFoundError:
        return None


def machine(extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """The machine and the software versions that produced the figures."""
    info: dict[str, Any] = {
        "cpu": _cpu_model(),
        "cores": os.cpu_count(),
        "usable_cores": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "os": platform.platform(),
        "python": platform.python_version(),
        "implementation": sys.implementation.name,
        "versions": {
            name: _version(name)
            for name in ("mtrc", "numpy", "scipy", "pin", "pin-pink", "qpsolvers", "daqp")
        },
    }
    if extra:
        info.update(extra)
    return info


def _number(value: Any, digits: int = 2) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        if value != 0.0 and (abs(value) < 10 ** (-digits) or abs(value) >= 1e5):
            return f"{value:.1e}"
        return f"{value:.{digits}f}"
    return str(value)


EXTRA_COLUMNS = ("max_step_rad", "repeat_drift_rad")


def table(results: Sequence[Result]) -> str:
    """A readable fixed-width table of the results."""
    header = [
        "bench",
        "solver",
        "n",
        "success",
        "mean ms",
        "p50 ms",
        "p99 ms",
        "max ms",
        "pos err p50",
        "rot err p50",
        *EXTRA_COLUMNS,
    ]
    rows = [header]
    notes = []
    for r in results:
        t = r["time_ms"]
        if "error" in r:
            notes.append(f"{r['bench']} / {r['solver']}: {r['error']}")
            rows.append([r["bench"], r["solver"], "0", "error", *["-"] * (len(header) - 4)])
            continue
        rows.append(
            [
                r["bench"],
                r["solver"],
                str(r["n"]),
                f"{100.0 * r['success_rate']:.2f}%",
                _number(t["mean"]),
                _number(t["p50"]),
                _number(t["p99"]),
                _number(t["max"]),
                _number(r.get("position_error_m", {}).get("p50")),
                _number(r.get("orientation_error_rad", {}).get("p50")),
                *(_number(r.get(c), 4) for c in EXTRA_COLUMNS),
            ]
        )
    widths = [max(len(row[i]) for row in rows) for i in range(len(header))]
    lines = []
    for j, row in enumerate(rows):
        cells = [
            c.ljust(w) if i < 2 else c.rjust(w)
            for i, (c, w) in enumerate(zip(row, widths, strict=True))
        ]
        lines.append("  ".join(cells).rstrip())
        if j == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines + notes)


def ik_table(results: Sequence[Result]) -> str:
    """The IK benchmark's table: in-time and returned success, CPU times (wall p50 beside)."""
    header = [
        "bench",
        "solver",
        "n",
        "in time",
        "returned",
        "cpu p50",
        "cpu p99",
        "cpu max",
        "wall p50",
        "p99/budget",
        "pos err p50",
        "rot err p50",
        "excess p50",
    ]
    rows = [header]
    notes = []
    for r in results:
        if "error" in r:
            notes.append(f"{r['bench']} / {r['solver']}: {r['error']}")
            rows.append([r["bench"], r["solver"], "0", "error", *["-"] * (len(header) - 4)])
            continue
        c = r["cpu_ms"]
        rows.append(
            [
                r["bench"],
                r["solver"],
                str(r["n"]),
                f"{100.0 * r['in_time_rate']:.1f}%",
                f"{100.0 * r['success_rate']:.1f}%",
                _number(c["p50"]),
                _number(c["p99"]),
                _number(c["max"]),
                _number(r["time_ms"]["p50"]),
                _number(r.get("cpu_over_budget", {}).get("p99")),
                _number(r.get("position_error_m", {}).get("p50")),
                _number(r.get("orientation_error_rad", {}).get("p50")),
                _number(r.get("excess_error_m", {}).get("p50")),
            ]
        )
    return _layout(rows) + ("\n" + "\n".join(notes) if notes else "")


def curve_table(results: Sequence[Result]) -> str:
    """In-time success per solver (rows) and budget (columns), per curve problem; '' if none."""
    curves: dict[str, dict[str, dict[float, str]]] = {}
    budgets: list[float] = []
    for r in results:
        if not r["bench"].startswith(CURVE):
            continue
        budget = float(r.get("budget_ms", 0.0))
        if budget not in budgets:
            budgets.append(budget)
        cell = "-" if "error" in r else f"{100.0 * r['in_time_rate']:.1f}%"
        curves.setdefault(r["bench"][len(CURVE) :], {}).setdefault(r["solver"], {})[budget] = cell
    if not curves:
        return ""
    budgets.sort()
    rows = [["problem", "solver", *(f"{b:g} ms" for b in budgets)]]
    for problem, per_solver in curves.items():
        for solver, cells in per_solver.items():
            rows.append([problem, solver, *(cells.get(b, "-") for b in budgets)])
    return _layout(rows)


def _layout(rows: list[list[str]]) -> str:
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    lines = []
    for j, row in enumerate(rows):
        cells = [
            c.ljust(w) if i < 2 else c.rjust(w)
            for i, (c, w) in enumerate(zip(row, widths, strict=True))
        ]
        lines.append("  ".join(cells).rstrip())
        if j == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)


def write_json(path: Path, machine_info: dict[str, Any], results: Sequence[Result]) -> None:
    """Write docs/protocol.md's benchmark JSON to ``path``."""
    document = {"machine": machine_info, "results": list(results)}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(document, indent=2, allow_nan=False) + "\n")
