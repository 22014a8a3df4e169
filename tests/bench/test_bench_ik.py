"""`mtrc bench ik`: the same reachable targets every run, an honest check, the JSON of
docs/protocol.md."""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from mtrc.bench import ik as ik_bench
from mtrc.bench import problems, report
from mtrc.bench.solvers import SOLVER_NAMES, request_dict
from mtrc.cli import main
from mtrc.config import SEED_SAFE_BOX
from mtrc.kinematics import cost
from mtrc.kinematics.model import RobotModel
from mtrc.names import ALL_JOINTS, ARM_JOINTS


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return RobotModel.build()


def _same_goals(a: problems.Goals, b: problems.Goals) -> bool:
    pairs = list(zip(a.position_targets(), b.position_targets(), strict=True)) + list(
        zip(a.rotation_targets(), b.rotation_targets(), strict=True)
    )
    return all(x[0] == y[0] and np.array_equal(x[1], y[1]) for x, y in pairs)


def test_end_to_end_writes_protocol_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A tiny run of every solver writes one sane result per problem and solver, then the
    success-vs-budget curve (0.5 to 20 ms), and the tables; in-time success never exceeds
    success as returned; peers without a cone task say so on the cone problem."""
    out = tmp_path / "bench.json"
    chosen = ["arm_pose", "palm_track", "palm_cone", "unreachable"]
    argv = ["bench", "ik", "--samples", "3", "--problems", ",".join(chosen), "--json", str(out)]
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert "arm_pose" in captured.out and "in time" in captured.out  # the table
    assert "against the CPU budget" in captured.out  # the curve's table
    assert "palm_track / placo" in captured.err  # a progress line per problem and solver
    document = json.loads(out.read_text())
    machine = document["machine"]
    assert machine["cpu"] and machine["cores"] >= 1 and machine["python"]
    assert machine["versions"]["numpy"] and machine["versions"]["pin"]
    results = document["results"]
    curve = [r for r in results if r["bench"].startswith("curve_")]
    sets = [r for r in results if not r["bench"].startswith("curve_")]
    assert [(r["bench"], r["solver"]) for r in sets] == [
        (b, s) for b in chosen for s in SOLVER_NAMES
    ]
    budgets = {(r["bench"], r["solver"]): [] for r in curve}
    for r in curve:
        budgets[(r["bench"], r["solver"])].append(r["budget_ms"])
    assert set(budgets) == {
        (f"curve_{p}", s) for p in ik_bench.CURVE_PROBLEMS for s in SOLVER_NAMES
    }
    assert all(b == list(ik_bench.CURVE_BUDGETS_MS) for b in budgets.values())
    for r in results:
        if r["bench"] == "palm_cone" and r["solver"] in ("pink", "placo"):
            assert "cone" in r["error"]
            continue
        assert "error" not in r, r
        assert r["n"] == 3
        assert 0.0 <= r["in_time_rate"] <= r["success_rate"] <= 1.0
        for t in (r["time_ms"], r["cpu_ms"]):
            assert 0.0 <= t["p50"] <= t["p99"] <= t["max"]
            assert 0.0 < t["mean"] <= t["max"]
        if r["solver"] == "mtrc":
            assert r["claim_disagreements"] == 0
        if r["bench"] == "palm_track":
            assert r["max_step_rad"] >= 0.0 and r["repeat_drift_rad"] >= 0.0
        if r["bench"] == "unreachable":
            assert r["success_rate"] == 0.0 and r["excess_error_m"]["p50"] >= 0.0
    unreachable = [r for r in sets if r["bench"] == "unreachable"]
    assert min(r["excess_error_m"]["mean"] for r in unreachable) < 1e-3  # someone was best


def test_in_time_counts_only_answers_within_the_cpu_budget() -> None:
    """An answer that is right but took more CPU time than the budget is a success as
    returned, not in time."""
    record = report.result(
        "set",
        "solver",
        [1.0, 9.0, 2.0],
        [True, True, False],
        [0.0] * 3,
        [0.0] * 3,
        budget_ms=5.0,
        tolerance=(1e-5, 1e-5),
        cpu_ms=[1.0, 6.0, 2.0],
    )
    assert record["success_rate"] == pytest.approx(2 / 3)
    assert record["in_time_rate"] == pytest.approx(1 / 3)
    assert record["cpu_over_budget"]["max"] == pytest.approx(6.0 / 5.0)


def test_no_solver_gets_a_secondary_goal(model: RobotModel) -> None:
    """Every problem asks for its primary goals alone: mtrc's requests carry no secondary
    goal, so the peers (built without posture or joints tasks) solve the same problem."""
    for build in (problems.palm_track, problems.arm_pose):
        problem = build(model, 2)
        sample = problem.samples[0]
        request = request_dict(problem, sample.goals, problem.seed_of(sample, problem.start()))
        for secondary in ("minimal_displacement", "avoid_joint_limits", "center_joints"):
            assert request.get(secondary) is None


def test_held_out_truths_are_what_their_sets_promise(model: RobotModel) -> None:
    """Near-limit truths have every arm joint within 5 % of a limit, singular truths a
    straight elbow; random seeds differ from sample to sample; cone targets are met by their
    truths and missed by a palm tilted beyond the cone."""
    arm = [ALL_JOINTS.index(j) for j in ARM_JOINTS]
    lower, upper = model.lower[arm], model.upper[arm]
    near = problems.arm_near_limits(model, 10)
    for sample in near.samples:
        assert sample.truth is not None
        q = sample.truth[arm]
        gap = np.minimum(q - lower, upper - q)
        assert np.all(gap <= problems.NEAR_LIMIT_FRACTION * (upper - lower) + 1e-12)
        assert problems.check(model, near, sample.goals, sample.truth).ok
    singular = problems.arm_singular(model, 5)
    elbow = ALL_JOINTS.index(problems.SINGULAR_JOINT)
    assert all(s.truth is not None and s.truth[elbow] == 0.0 for s in singular.samples)
    seeds = [s.seed for s in singular.samples]
    assert all(
        a is not None and b is not None and not np.array_equal(a, b)
        for a, b in itertools.pairwise(seeds)
    )
    cone = problems.palm_cone(model, 5)
    for sample in cone.samples:
        assert (
            sample.truth is not None and problems.check(model, cone, sample.goals, sample.truth).ok
        )
        _, R = model.frame_pose(sample.truth, "palm")
        beyond = pin.exp3(np.array([0.6, 0.0, 0.0])) @ R  # the normal >= 0.35 rad from down
        assert problems.cone_error(sample.goals.directions[0], beyond) >= 0.1 - 1e-9
    far = problems.unreachable(model, 5)
    home = model.home()
    for sample in far.samples:
        target = sample.goals.positions[0].position
        assert np.linalg.norm(target - model.frame_pose(home, "lwr_arm_2_link")[0]) >= 1.3


def test_a_peer_that_cannot_run_is_reported_not_skipped(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """placo's environment cannot be created: its result says why, the others still run."""
    monkeypatch.setenv("MTRC_PEERS_VENV", "/dev/null/peers")
    out = tmp_path / "bench.json"
    argv = ["bench", "ik", "--samples", "2", "--problems", "arm_pose"]
    assert main([*argv, "--solvers", "placo,least_squares", "--json", str(out)]) == 0
    results = json.loads(out.read_text())["results"]
    placo, least_squares = results[:2]
    assert all("/dev/null/peers" in r["error"] for r in results if r["solver"] == "placo")
    assert placo["solver"] == "placo" and placo["n"] == 0 and "/dev/null/peers" in placo["error"]
    assert least_squares["solver"] == "least_squares" and least_squares["n"] == 2
    assert "error" not in least_squares
    assert "arm_pose / placo: error:" in capsys.readouterr().err


def test_unknown_solver_is_refused_in_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    """A misspelt --solvers name ends in one line and exit code 2, before anything runs."""
    assert main(["bench", "ik", "--solvers", "mtrc,bioik"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "bioik" in err


def test_generation_is_deterministic_and_reachable(model: RobotModel) -> None:
    """The same seed gives the same targets; each target is FK of its sampled configuration."""
    builds: list[Callable[[], problems.Problem]] = [
        lambda: problems.arm_pose(model, 4),
        lambda: problems.fingertips(model, 3, 4, cold=False),
        lambda: problems.palm_track(model, 4),
    ]
    for build in builds:
        first, second = build(), build()
        assert len(first.samples) == 4
        for a, b in zip(first.samples, second.samples, strict=True):
            assert _same_goals(a.goals, b.goals)
            if a.truth is not None:
                assert b.truth is not None and np.array_equal(a.truth, b.truth)
                assert problems.check(model, first, a.goals, a.truth).ok


def test_cold_and_warm_fingertips_share_targets(model: RobotModel) -> None:
    """fingertips_k_cold has fingertips_k's targets, seeded at home instead of near the answer."""
    warm = problems.fingertips(model, 5, 3, cold=False)
    cold = problems.fingertips(model, 5, 3, cold=True)
    home = model.home()
    for w, c in zip(warm.samples, cold.samples, strict=True):
        assert _same_goals(w.goals, c.goals)
        assert len(w.goals.positions) == 5 and len(w.goals.orientations) == 1
        assert c.seed is not None and np.array_equal(c.seed, home)
        assert w.seed is not None and w.truth is not None
        assert np.max(np.abs(w.seed - w.truth)) <= problems.SEED_NOISE_RAD + 1e-12


def test_palm_path_stays_in_the_box_with_small_steps(model: RobotModel) -> None:
    """Palm targets: inside the safe box, <= 1 cm and <= 1 degree apart, from home on."""
    problem = problems.palm_track(model, 300)
    home_position, home_rotation = model.frame_pose(model.home(), "palm")
    positions = [home_position] + [s.goals.poses[0].position for s in problem.samples]
    rotations = [home_rotation] + [s.goals.poses[0].rotation for s in problem.samples]
    lo = np.array([r[0] for r in SEED_SAFE_BOX]) - 1e-12
    hi = np.array([r[1] for r in SEED_SAFE_BOX]) + 1e-12
    assert all(np.all(lo <= p) and np.all(p <= hi) for p in positions)
    steps = np.linalg.norm(np.diff(np.array(positions), axis=0), axis=1)
    assert steps.max() <= 0.01 + 1e-12
    turns = [problems.rotation_angle(a, b) for a, b in itertools.pairwise(rotations)]
    assert max(turns) <= math.radians(1.0) + 1e-9
    assert problem.tracking and problem.movable == ARM_JOINTS


def test_check_rejects_wrong_answers(model: RobotModel) -> None:
    """A perturbed, out-of-limits or fixed-joint-moving answer fails; the true one passes."""
    problem = problems.arm_pose(model, 1)
    sample = problem.samples[0]
    assert sample.truth is not None
    truth = sample.truth
    assert problems.check(model, problem, sample.goals, truth).ok
    nudged = truth.copy()
    nudged[ALL_JOINTS.index("lwr_arm_3_joint")] += 1e-3
    verdict = problems.check(model, problem, sample.goals, nudged)
    assert not verdict.ok and verdict.position_error > problem.tolerance_m
    beyond = truth.copy()
    beyond[0] = model.upper[0] + 1e-3
    assert not problems.check(model, problem, sample.goals, beyond).ok
    hand_moved = truth.copy()
    hand_moved[ALL_JOINTS.index("FFJ3")] += 0.2  # the flange does not notice, the check does
    verdict = problems.check(model, problem, sample.goals, hand_moved)
    assert verdict.position_error <= problem.tolerance_m and not verdict.ok
    assert not problems.check(model, problem, sample.goals, np.full(len(ALL_JOINTS), np.nan)).ok


def test_fingertip_check_needs_every_goal(model: RobotModel) -> None:
    """With several fingertips, one finger off target is enough to fail."""
    problem = problems.fingertips(model, 5, 1, cold=False)
    sample = problem.samples[0]
    assert sample.truth is not None
    off = sample.truth.copy()
    off[ALL_JOINTS.index("LFJ3")] += 0.01
    verdict = problems.check(model, problem, sample.goals, off)
    assert not verdict.ok and verdict.orientation_error <= problem.tolerance_rad


def test_quaternion_round_trip() -> None:
    """Matrix <-> [x, y, z, w] conversions agree (the requests carry quaternions)."""
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        R = problems.quaternion_to_matrix(q)
        back = problems.quaternion_to_matrix(problems.matrix_to_quaternion(R))
        assert np.allclose(R, back, atol=1e-12)


def test_ik_cost_prints_the_calibration_table(capsys: pytest.CaptureFixture[str]) -> None:
    """`mtrc bench ik-cost` prints a table with every coefficient mtrc/kinematics/cost.py
    holds, and each measured shape's CPU time against its timeout."""
    assert main(["bench", "ik-cost", "--quick"]) == 0
    out = capsys.readouterr().out
    for name in cost.EVALUATION_US:
        assert f'"{name}": ' in out
    assert "REQUEST_US = " in out and "COLLISION_CHECK_US = " in out
    ratios = [line for line in out.splitlines() if line.strip().endswith(tuple("0123456789"))]
    assert any("arm palm position + cone" in line for line in ratios)
