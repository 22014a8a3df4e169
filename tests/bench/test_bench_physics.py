"""``mtrc bench physics`` measures the physics backend's real-time factor and writes
docs/protocol.md's benchmark JSON."""

from __future__ import annotations

import json
from pathlib import Path

from mtrc.bench import physics
from mtrc.cli import main


def test_the_physics_bench_reports_real_time_factors_for_the_full_scene() -> None:
    record = physics.benchmark(1.0)
    assert (record["bench"], record["solver"], record["n"]) == ("physics_rtf", "mujoco", 100)
    assert record["success_rate"] == 1.0  # the physics did not diverge
    assert (record["joints"], record["objects"]) == (31, 5)
    assert record["real_time_factor"] > 0.0 and record["cpu_real_time_factor"] > 0.0
    assert record["cpu_left_percent"] < 100.0
    assert set(record["time_ms"]) == {"mean", "p50", "p99", "max"}


def test_the_command_writes_the_json(tmp_path: Path) -> None:
    out = tmp_path / "physics.json"
    assert main(["bench", "physics", "--quick", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["machine"]["quick"] is True
    [result] = data["results"]
    assert result["bench"] == "physics_rtf" and result["n"] == 1000
