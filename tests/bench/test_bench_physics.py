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
    assert 0.0 <= record["robot_contact_share"] <= 1.0


def test_the_grasp_session_carries_the_bottle_with_the_hand_on_it() -> None:
    """The grasp session replays the golden bottle grasp's commands: the hand touches the
    bottle for a good part of it and the bottle is lifted at least 5 cm (the physics is the
    grasp's, not an empty one)."""
    grasp = physics.grasp_commands()
    record = physics.benchmark((grasp[-1][0] + 1) * physics.SAMPLE_S, "grasp", grasp)
    assert record["bench"] == "physics_grasp_rtf" and record["success_rate"] == 1.0
    assert record["robot_contact_share"] > 0.2
    assert record["lifted_m"] >= 0.05
    assert record["fallen"] == []


def test_the_command_writes_the_json(tmp_path: Path) -> None:
    out = tmp_path / "physics.json"
    assert main(["bench", "physics", "--quick", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["machine"]["quick"] is True
    busy, grasp = data["results"]
    assert busy["bench"] == "physics_rtf" and busy["n"] == 1000
    assert grasp["bench"] == "physics_grasp_rtf" and grasp["lifted_m"] >= 0.05
