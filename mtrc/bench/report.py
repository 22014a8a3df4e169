"""Benchmark figures: statistics of one problem/solver run, the machine, the table and the JSON.

The JSON is docs/protocol.md's "Benchmark output": ``{"machine": {...}, "results": [...]}``, each
result ``{"bench", "solver", "n", "success_rate", "time_ms": {"mean", "p50", "p99", "max"},
...extra figures}``. Times include failures (a failure costs all the time it took).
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
    **extra: Any,
) -> Result:
    """One result record of docs/protocol.md with the shared extra figures.

    Extras: ``budget_ms``, ``tolerance`` (position [m], orientation [rad]), and the median and
    worst goal errors of the answers, ``position_error_m`` / ``orientation_error_rad``.
    """
    n = len(ms)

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


def write_json(path: Path, machine_info: dict[str, Any], results: Sequence[Result]) -> None:
    """Write docs/protocol.md's benchmark JSON to ``path``."""
    document = {"machine": machine_info, "results": list(results)}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(document, indent=2, allow_nan=False) + "\n")
