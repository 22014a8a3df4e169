"""`mtrc bench pipeline`: a short real run writes docs/protocol.md's JSON with figures of real work.

One run of 2 s per stream (``--samples 2``) is shared by the tests below; they check what the
run produced, never how fast it was.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
from typing import Any

import pytest

from mtrc.bench.pipeline_streams import Stream, pinch_rotate, three_finger_drag
from mtrc.cli import main
from mtrc.touch.gesture import orientation
from mtrc.touch.protocol import Pointers, parse_client_message

SECONDS = 2
BENCHES = ["pipeline_synergy", "pipeline_arm", "load_240hz_20obs"]
MOTION = ["motion_generator_31", "motion_braking", "motion_palm_far"]
PHYSICS = ["physics_rtf", "physics_grasp_rtf"]


class Run:
    """The outcome of one ``mtrc bench pipeline --samples 2 --json OUT``."""

    def __init__(self, code: int, out: str, err: str, document: dict[str, Any]) -> None:
        self.code, self.out, self.err, self.document = code, out, err, document
        self.results = {r["bench"]: r for r in document["results"]}


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Run:
    path = tmp_path_factory.mktemp("bench") / "pipeline.json"
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["bench", "pipeline", "--samples", str(SECONDS), "--json", str(path)])
    return Run(code, out.getvalue(), err.getvalue(), json.loads(path.read_text()))


def test_writes_protocol_json_with_the_three_results(run: Run) -> None:
    """The run exits 0, prints a table and progress lines, and writes {machine, results} with
    the pipeline's three results and the three motion results, each in docs/protocol.md's result
    shape."""
    assert run.code == 0
    assert all(name in run.out for name in BENCHES + MOTION)  # the tables on stdout
    assert all(f"{name}: n=" in run.err for name in BENCHES)  # a progress line per result
    assert all(f"{name}: " in run.err for name in MOTION)
    machine = run.document["machine"]
    assert machine["cpu"] and machine["cores"] >= 1 and machine["stream_s"] == SECONDS
    assert [r["bench"] for r in run.document["results"]] == (
        BENCHES[:2] + MOTION + PHYSICS + BENCHES[2:]
    )
    for r in run.document["results"]:
        assert set(r["time_ms"]) == {"mean", "p50", "p99", "max"}
    for r in (run.results[name] for name in BENCHES):
        assert "error" not in r, r
        assert r["solver"] == "mtrc"
        assert isinstance(r["n"], int) and r["success_rate"] == 1.0
        assert set(r["time_ms"]) == {"mean", "p50", "p99", "max"}
        assert set(r["loop_lag_ms"]) == {"p50", "p99", "max"}
        assert "goals" in r and "goals_met" in r


def test_the_physics_figures_are_the_full_robot_with_five_objects(run: Run) -> None:
    """The physics backend's real-time factor is measured with the whole robot and the scene's
    five objects: the busy session for the stream's length, the bottle grasp once through,
    lifting the bottle (real physics, not an empty scene); both printed."""
    busy, grasp = (run.results[name] for name in PHYSICS)
    for r in (busy, grasp):
        assert "error" not in r, r
        assert (r["joints"], r["objects"], r["success_rate"]) == (31, 5, 1.0)
        assert r["real_time_factor"] > 0.0 and r["cpu_left_percent"] < 100.0
        assert f"{r['bench']}: {r['n']} samples" in run.out
    assert busy["n"] == SECONDS * 100
    assert grasp["lifted_m"] >= 0.05 and grasp["fallen"] == []


def test_every_message_sent_was_processed(run: Run) -> None:
    """n counts every pointer frame of a stream (one per period, plus the lifting frame), and
    each one was handled without an error, in the pipeline and through the server."""
    pipeline_frames = SECONDS * 120 + 1
    assert run.results["pipeline_synergy"]["n"] == pipeline_frames
    assert run.results["pipeline_arm"]["n"] == pipeline_frames
    load = run.results["load_240hz_20obs"]
    assert load["n"] == SECONDS * 240 + 1
    assert load["processed"] == load["n"]
    assert "errors" not in load


def test_percentiles_are_ordered(run: Run) -> None:
    """Every reported spread has p50 <= p99 <= max, and times are not negative."""
    for r in (run.results[name] for name in BENCHES):
        spreads = [r["time_ms"], r["loop_lag_ms"], r["update_ms"]]
        spreads += [
            r[key] for key in ("cpu_ms", "handle_ms", "server_ms", "goal_to_command_ms") if key in r
        ]
        for figures in spreads:
            if figures["p50"] is None:
                continue
            assert figures["p50"] <= figures["p99"] <= figures["max"], (r["bench"], figures)
        assert r["time_ms"]["p50"] >= 0.0


def test_the_streams_move_the_robot_targets(run: Run) -> None:
    """The bench measures real work: the two-finger stream changed the hand targets, the
    three-finger stream's palm goals were solved and changed the arm targets, and the load
    stream changed the hand targets through the server."""
    synergy = run.results["pipeline_synergy"]
    assert synergy["target_changes"] > 0 and synergy["updates"] > 0
    arm = run.results["pipeline_arm"]
    assert arm["target_changes"] > 0 and arm["updates"] > 0
    assert arm["ik_answers_per_s"] > 0.0
    assert arm["goal_to_command_ms"]["p50"] is not None
    assert run.results["load_240hz_20obs"]["updates"] > 0


def test_every_observer_received_states(run: Run) -> None:
    """All 20 observers received state frames during the load stream."""
    load = run.results["load_240hz_20obs"]
    assert load["observers"] == 20
    assert load["observers_with_states"] == 20
    assert load["observer_state_hz"]["min"] > 0.0


def test_stream_frames_are_valid_wire_messages() -> None:
    """The benchmark's frames are what a page may send: fingers go down once, then move, then
    go up; the pinch's thumb is the lower finger, so the gesture turns as intended."""
    for gesture, fingers in ((pinch_rotate, 2), (three_finger_drag, 3)):
        stream = Stream(gesture, first_id=5)
        frames = [stream.frame(k / 120, float(k)) for k in range(30)] + [stream.lift(30.0)]
        parsed = [parse_client_message(json.dumps(frame)) for frame in frames]
        assert all(isinstance(p, Pointers) and len(p.events) == fingers for p in parsed)
        phases = [{e.phase for e in p.events} for p in parsed if isinstance(p, Pointers)]
        assert phases[0] == {"down"} and phases[-1] == {"up"}
        assert all(phase == {"move"} for phase in phases[1:-1])
    for s in (0.0, 0.4, 1.1):
        thumb, finger = pinch_rotate(s)
        assert thumb[1] > finger[1]
        center = ((thumb[0] + finger[0]) / 2, (thumb[1] + finger[1]) / 2)
        v = (center[0] - thumb[0], center[1] - thumb[1])
        assert orientation(v) == pytest.approx(0.9 * math.sin(2 * math.pi * 0.45 * s))


def test_the_motion_figures_are_what_an_operator_would_see(run: Run) -> None:
    """The generator ran every tick for the 31 joints; every arm joint at full speed brakes to
    rest within 2 s, forwards; the far palm goal is reached, straight and level."""
    cost = run.results["motion_generator_31"]
    assert cost["joints"] == 31 and cost["n"] > 1000
    for clock in ("time_ms", "cpu_ms"):
        assert 0.0 < cost[clock]["p50"] <= cost[clock]["p99"] <= cost[clock]["max"]
    braking = run.results["motion_braking"]["joints"]
    assert len(braking) == 7
    for joint in braking.values():
        assert 0.0 < joint["time_s"] <= 2.0 and joint["distance_rad"] > 0.0
    palm = run.results["motion_palm_far"]
    assert palm["success_rate"] == 1.0 and palm["distance_m"] == pytest.approx(0.3, abs=1e-3)
    assert palm["max_tilt_deg"] <= 3.0 and palm["max_off_line_m"] <= 0.01
    assert 0.0 < palm["mean_speed_m_s"] <= palm["peak_speed_m_s"]
