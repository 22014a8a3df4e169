"""The IK solver: it reaches every goal type, keeps limits, fixed joints and the J1/J2 coupling,
answers the same request with the same bits in any process, and bounds its work by the budget
that the timeout sets."""

from __future__ import annotations

import json
import subprocess
import sys
from typing import Any

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from mtrc.errors import UnknownJointError
from mtrc.kinematics import cost
from mtrc.kinematics import solver as solver_module
from mtrc.kinematics.description import HOME_POSE, PALM_DOWN_QUATERNION
from mtrc.kinematics.model import RobotModel
from mtrc.kinematics.request import IKErrorCode, IKRequest, IKResponse
from mtrc.kinematics.solver import IKSolver
from mtrc.names import ALL_JOINTS, ARM_JOINTS, COUPLED_J1, FINGERTIP_LINKS, HAND_JOINTS

FLANGE = "lwr_arm_7_link"


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return RobotModel.build()


@pytest.fixture(scope="module")
def solver(model: RobotModel) -> IKSolver:
    """An offline solver (no wall-clock guard): its answers hold on a machine however busy."""
    return IKSolver(model, wall_clock_guard=False)


def _quaternion(R: np.ndarray) -> list[float]:
    return [float(v) for v in pin.Quaternion(R).coeffs()]


def _solve(solver: IKSolver, retry: int = 0, **fields: Any) -> IKResponse:
    return solver.solve(IKRequest.model_validate(fields), retry=retry)


def _q(model: RobotModel, response: IKResponse) -> np.ndarray:
    return model.q_from_dict(response.solution)


def _arm_config(model: RobotModel, rng: np.random.Generator) -> np.ndarray:
    q = np.zeros(model.nq)
    q[:7] = rng.uniform(model.lower[:7], model.upper[:7])
    return q


def _flange_goal(model: RobotModel, q: np.ndarray) -> dict[str, Any]:
    p, R = model.frame_pose(q, FLANGE)
    return {"link": FLANGE, "position": p.tolist(), "orientation": _quaternion(R)}


def _fingertip_request(model: RobotModel, q: np.ndarray, seed: np.ndarray) -> dict[str, Any]:
    goals = [{"link": f, "position": model.frame_pose(q, f)[0].tolist()} for f in FINGERTIP_LINKS]
    palm = _quaternion(model.frame_pose(q, "palm")[1])
    return {
        "seed": model.to_dict(seed),
        "position_goals": goals,
        "orientation_goals": [{"link": "palm", "orientation": palm}],
        "minimal_displacement": {"weight": 0.01},
    }


def test_the_tolerance_decides_when_a_goal_is_reached(model: RobotModel, solver: IKSolver) -> None:
    """A fingertip 2 mm from its goal counts as there with a 3 mm tolerance (the seed comes
    back unchanged: no jitter) and not with a 1 mm one (the hand moves to it)."""
    q = model.home()
    tip = model.frame_pose(q, "thtip")[0] + np.array([0.0, 0.0, 0.002])
    fields = {
        "seed": model.to_dict(q),
        "position_goals": [{"link": "thtip", "position": tip.tolist()}],
    }
    loose = _solve(solver, **fields, tolerance={"position": 0.003})
    tight = _solve(solver, **fields, tolerance={"position": 0.001})
    assert loose.ok and tight.ok
    assert np.array_equal(_q(model, loose), q)
    moved = np.linalg.norm(model.frame_pose(_q(model, tight), "thtip")[0] - tip)
    assert moved <= 0.001 and not np.array_equal(_q(model, tight), q)


def test_limits_keep_the_whole_search_within_them(model: RobotModel, solver: IKSolver) -> None:
    """With the arm joints bounded to 0.2 rad around the seed, a far pose goal gets an answer
    inside the bounds (approximate: the nearest the search found), where without them the
    solver goes all the way; a bound beyond a joint's own limit stops at that limit, and an
    unknown joint is refused."""
    q = model.home()
    target = _arm_config(model, np.random.default_rng(3))
    fields = {
        "joints": list(ARM_JOINTS),
        "seed": model.to_dict(q),
        "pose_goals": [_flange_goal(model, target)],
        "approximate": True,
    }
    request = IKRequest.model_validate(fields)
    window = {name: (float(q[i]) - 0.2, float(q[i]) + 0.2) for i, name in enumerate(ARM_JOINTS)}
    window["lwr_arm_0_joint"] = (float(q[0]) - 0.2, 10.0)  # beyond the joint's own limit
    free = solver.solve(request)
    bounded = solver.solve(request, limits=window)
    assert free.ok and np.abs(_q(model, free)[:7] - q[:7]).max() > 0.2
    assert not bounded.ok
    arm = _q(model, bounded)[:7]
    for i, name in enumerate(ARM_JOINTS):
        low, high = window[name]
        assert max(low, model.lower[i]) - 1e-12 <= arm[i] <= min(high, model.upper[i]) + 1e-12
    assert bounded.position_error > free.position_error
    with pytest.raises(UnknownJointError, match="nosuchjoint"):
        solver.solve(request, limits={"nosuchjoint": (0.0, 1.0)})


def _hand_config(model: RobotModel, rng: np.random.Generator) -> np.ndarray:
    q = model.home()
    q[:7] += rng.uniform(-0.3, 0.3, 7)
    q[7:] = rng.uniform(model.lower[7:], model.upper[7:])
    return model.couple_j1(model.clip(q))


# --- convergence -------------------------------------------------------------------------------


def test_arm_pose_goals_are_reached_from_zero(model: RobotModel, solver: IKSolver) -> None:
    """Flange poses of random arm configurations are solved to 1e-5 m / 1e-5 rad from q = 0
    (given the time: the benchmark measures how fast)."""
    rng = np.random.default_rng(11)
    for _ in range(20):
        response = _solve(
            solver,
            joints=list(ARM_JOINTS),
            pose_goals=[_flange_goal(model, _arm_config(model, rng))],
            timeout=0.05,
        )
        assert response.ok and response.error_code == 0
        assert response.position_error <= 1e-5 and response.orientation_error <= 1e-5


def test_position_and_orientation_goals_are_reached(model: RobotModel, solver: IKSolver) -> None:
    """Separate position and orientation goals on one link are both met, and reported so."""
    q = _arm_config(model, np.random.default_rng(3))
    p, R = model.frame_pose(q, "palm")
    response = _solve(
        solver,
        joints=list(ARM_JOINTS),
        seed=HOME_POSE,
        position_goals=[{"link": "palm", "position": p.tolist()}],
        orientation_goals=[{"link": "palm", "orientation": _quaternion(R)}],
    )
    assert response.ok
    p2, R2 = model.frame_pose(_q(model, response), "palm")
    assert np.linalg.norm(p2 - p) <= 1e-5
    assert np.linalg.norm(pin.log3(R2.T @ R)) <= 1e-5


def test_orientation_only_goal(model: RobotModel, solver: IKSolver) -> None:
    """An orientation goal alone turns the palm palm-down and leaves its position free."""
    response = _solve(
        solver,
        seed=model.to_dict(model.home() + 0.2),
        orientation_goals=[{"link": "palm", "orientation": list(PALM_DOWN_QUATERNION)}],
    )
    assert response.ok and response.orientation_error <= 1e-5 and response.position_error == 0


def test_fingertip_goals_are_reached_warm_and_cold(model: RobotModel, solver: IKSolver) -> None:
    """Five fingertip positions plus the palm orientation are met from near and from home."""
    rng = np.random.default_rng(5)
    for _ in range(5):
        q = _hand_config(model, rng)
        warm = model.clip(q + rng.uniform(-0.1, 0.1, model.nq))
        for seed in (warm, model.home()):
            response = _solve(solver, timeout=0.05, **_fingertip_request(model, q, seed))
            assert response.ok, response
            assert response.position_error <= 1e-5 and response.orientation_error <= 1e-5


def test_per_goal_tolerance_is_honoured(model: RobotModel, solver: IKSolver) -> None:
    """A goal's own looser tolerance ends the search early, with the error within it."""
    q = _arm_config(model, np.random.default_rng(8))
    p, _ = model.frame_pose(q, FLANGE)
    loose = _solve(
        solver,
        joints=list(ARM_JOINTS),
        position_goals=[{"link": FLANGE, "position": p.tolist(), "tolerance": 0.01}],
    )
    tight = _solve(
        solver, joints=list(ARM_JOINTS), position_goals=[{"link": FLANGE, "position": p.tolist()}]
    )
    assert loose.ok and tight.ok
    assert loose.position_error <= 0.01
    assert loose.evaluations <= tight.evaluations


@pytest.mark.parametrize(
    "secondary", ["avoid_joint_limits", "center_joints", "minimal_displacement"]
)
def test_secondary_goals_never_block_success(
    model: RobotModel, solver: IKSolver, secondary: str
) -> None:
    """With any secondary goal the primary goals are still met within tolerance."""
    rng = np.random.default_rng(13)
    for _ in range(5):
        response = _solve(
            solver,
            joints=list(ARM_JOINTS),
            pose_goals=[_flange_goal(model, _arm_config(model, rng))],
            timeout=0.05,
            **{secondary: {"weight": 0.1}},
        )
        assert response.ok


def test_center_joints_pulls_redundancy_to_the_middle(model: RobotModel, solver: IKSolver) -> None:
    """With center_joints the redundant arm settles nearer mid-range than without."""
    q = _arm_config(model, np.random.default_rng(21))
    seed = model.to_dict(model.clip(q + 0.8))
    common = {"joints": list(ARM_JOINTS), "seed": seed, "pose_goals": [_flange_goal(model, q)]}
    plain = _solve(
        solver, **common, tolerance={"position": 1e-9, "orientation": 1e-9}, timeout=0.004
    )
    centred = _solve(
        solver,
        **common,
        tolerance={"position": 1e-9, "orientation": 1e-9},
        timeout=0.004,
        center_joints={"weight": 1.0},
        approximate=True,
    )
    span = model.upper[:7] - model.lower[:7]
    spread = lambda r: float(np.sum((_q(model, r)[:7] / span) ** 2))  # noqa: E731
    assert centred.position_error <= 1e-6
    assert spread(centred) < spread(plain) or not plain.ok


# --- limits, fixed joints, coupling -----------------------------------------------------------


@settings(max_examples=25, deadline=None, derandomize=True)
@given(
    seed=st.integers(min_value=0, max_value=2**31),
    moving=st.sets(st.sampled_from(ALL_JOINTS), min_size=1, max_size=12),
    fixed=st.sets(st.sampled_from(ALL_JOINTS), max_size=5),
)
def test_limits_and_fixed_joints_always_hold(seed: int, moving: set[str], fixed: set[str]) -> None:
    """Every answer, reached or approximate, lies within the joint limits, and joints that may
    not move keep their (clipped) seed values; a finger's J1 follows its solved J2."""
    model = RobotModel.build()
    solver = IKSolver(model)
    rng = np.random.default_rng(seed)
    start = rng.uniform(model.lower - 0.5, model.upper + 0.5)  # partly outside the limits
    target = rng.uniform(model.lower, model.upper)
    links = ["palm", "fftip", "thtip", FLANGE]
    response = _solve(
        solver,
        joints=sorted(moving),
        fixed_joints=sorted(fixed),
        seed=model.to_dict(start),
        timeout=0.001,
        approximate=True,
        pose_goals=[_flange_goal(model, target)],
        position_goals=[
            {"link": link, "position": model.frame_pose(target, link)[0].tolist()} for link in links
        ],
    )
    q = _q(model, response)
    assert np.all(q >= model.lower) and np.all(q <= model.upper)
    clipped = model.clip(start)
    solved = (moving - fixed) - set(COUPLED_J1)
    for name in ALL_JOINTS:
        i = model.index(name)
        if name in COUPLED_J1 and COUPLED_J1[name] in solved:
            assert q[i] == q[model.index(COUPLED_J1[name])]
        elif name not in solved:
            assert q[i] == clipped[i], name


def test_j1_follows_j2_when_fingers_move(model: RobotModel, solver: IKSolver) -> None:
    """Every answer that moves finger joints has J1 == J2 on each finger, even from a seed
    where they differ."""
    rng = np.random.default_rng(17)
    for _ in range(5):
        q = _hand_config(model, rng)
        seed = model.clip(q + rng.uniform(-0.1, 0.1, model.nq))  # J1 != J2 here
        response = _solve(solver, **_fingertip_request(model, q, seed))
        assert response.ok
        for j1, j2 in COUPLED_J1.items():
            assert response.solution[j1] == response.solution[j2]


# --- minimal displacement, tracking, retries -----------------------------------------------


def test_minimal_displacement_picks_the_nearer_of_two_solutions(
    model: RobotModel, solver: IKSolver
) -> None:
    """Of two arm configurations with the same flange pose (a wrist flip), the answer is the
    one nearer the seed, on either side."""
    qa = np.zeros(model.nq)
    qa[:7] = [0.4, 0.6, -0.3, -1.0, 0.5, 0.8, 0.2]
    qb = qa.copy()
    qb[4], qb[5], qb[6] = 0.5 - np.pi, -0.8, 0.2 - np.pi
    goal = _flange_goal(model, qa)
    assert np.allclose(model.frame_pose(qb, FLANGE)[0], goal["position"])
    for fraction, nearer, farther in ((0.3, qa, qb), (0.7, qb, qa)):
        seed = qa + fraction * (qb - qa)
        response = _solve(
            solver,
            joints=list(ARM_JOINTS),
            seed=model.to_dict(seed),
            pose_goals=[goal],
            minimal_displacement={"weight": 0.01},
        )
        q = _q(model, response)
        assert response.ok
        assert np.abs(q - nearer).max() < 0.5 < np.abs(q - farther).max()


def test_tracking_small_steps_moves_little_and_resolving_changes_nothing(
    model: RobotModel, solver: IKSolver
) -> None:
    """Palm steps of 2 mm give joint steps below 0.05 rad, and re-solving a goal from its own
    answer returns that answer bit for bit."""
    seed = dict(HOME_POSE)
    p, _ = model.frame_pose(model.home(), "palm")
    for k in range(30):
        target = p + 0.002 * (k + 1) * np.array([0.6, 0.0, -0.8])
        request = {
            "joints": list(ARM_JOINTS),
            "seed": seed,
            "position_goals": [{"link": "palm", "position": target.tolist()}],
            "orientation_goals": [{"link": "palm", "orientation": list(PALM_DOWN_QUATERNION)}],
            "minimal_displacement": {"weight": 0.01},
        }
        response = _solve(solver, **request)
        assert response.ok
        assert max(abs(response.solution[j] - seed[j]) for j in ALL_JOINTS) <= 0.05
        again = _solve(solver, **{**request, "seed": response.solution})
        assert again.solution == response.solution
        assert again.evaluations == 1
        seed = response.solution


def test_a_retry_is_deterministic_and_may_differ(model: RobotModel, solver: IKSolver) -> None:
    """The same retry number gives the same answer; another retry starts elsewhere."""
    request = {
        "joints": list(ARM_JOINTS),
        "pose_goals": [_flange_goal(model, _arm_config(model, np.random.default_rng(2)))],
    }
    first = _solve(solver, retry=1, **request)
    assert first.ok
    assert _solve(solver, retry=1, **request).solution == first.solution
    assert _solve(solver, retry=0, **request).solution != first.solution


_CHILD = """
import json, sys
from mtrc.kinematics.model import RobotModel
from mtrc.kinematics.request import IKRequest
from mtrc.kinematics.solver import IKSolver
solver = IKSolver(RobotModel.build(), wall_clock_guard=False)  # the budget alone: load-proof
for line in sys.stdin:
    r = solver.solve(IKRequest.model_validate_json(line), retry=1)
    print(json.dumps({"solution": r.solution, "evaluations": r.evaluations, "ok": r.ok}))
"""


def test_same_request_same_bits_in_two_processes(model: RobotModel) -> None:
    """Two fresh processes answer the same requests (including the memetic phase and an
    unreachable goal) with identical joint values, bit for bit."""
    rng = np.random.default_rng(4)
    requests = [
        {"joints": list(ARM_JOINTS), "pose_goals": [_flange_goal(model, _arm_config(model, rng))]}
        for _ in range(3)
    ]
    requests.append(
        {"position_goals": [{"link": "palm", "position": [3.0, 0.0, 1.0]}], "approximate": True}
    )
    text = "".join(json.dumps(r) + "\n" for r in requests)
    outputs = [
        subprocess.run(
            [sys.executable, "-c", _CHILD], input=text, capture_output=True, text=True, check=True
        ).stdout
        for _ in range(2)
    ]
    assert outputs[0] == outputs[1]
    answers = [json.loads(line) for line in outputs[0].splitlines()]
    assert len(answers) == 4 and all(a["ok"] for a in answers[:3]) and not answers[3]["ok"]


# --- budget, failures, collisions ------------------------------------------------------------


def test_unreachable_goal_spends_exactly_its_budget(model: RobotModel) -> None:
    """An unreachable goal ends with ok false, a non-zero error code, the best answer found
    when approximate (nearer than the seed), and no more work than the timeout buys."""
    solver = IKSolver(model, wall_clock_guard=False)  # the budget alone, however busy the machine
    goal = {"link": "palm", "position": [3.0, 0.0, 1.0]}
    for attempts in (1, 3):
        fields = {
            "position_goals": [goal],
            "approximate": True,
            "timeout": 0.002,
            "attempts": attempts,
        }
        approx = _solve(solver, **fields)
        assert not approx.ok and approx.error_code == IKErrorCode.NO_SOLUTION
        assert approx.evaluations == solver.budget(IKRequest.model_validate(fields))
    seed_distance = float(
        np.linalg.norm(model.frame_pose(model.home(), "palm")[0] - goal["position"])
    )
    approx = _solve(solver, seed=HOME_POSE, position_goals=[goal], approximate=True, timeout=0.002)
    assert approx.position_error < seed_distance - 0.5
    exact = _solve(solver, seed=HOME_POSE, position_goals=[goal], timeout=0.002)
    assert not exact.ok and exact.error_code == IKErrorCode.NO_SOLUTION
    assert exact.solution == HOME_POSE  # without approximate: the seed, nothing moves
    assert exact.position_error == pytest.approx(seed_distance)


def test_budget_follows_the_timeout_and_the_work(model: RobotModel, solver: IKSolver) -> None:
    """The budget buys timeout x attempts of CPU time at the calibrated cost of the request's
    structure: a whole-robot request with six goals gets fewer evaluations than an arm request
    with one, more attempts buy proportionally more, a tiny timeout still buys one."""

    def budget(**fields: Any) -> int:
        return solver.budget(IKRequest.model_validate(fields))

    arm = {"joints": list(ARM_JOINTS), "position_goals": [{"link": "palm", "position": [0, -1, 1]}]}
    tips = [{"link": link, "position": [0, -1, 1]} for link in FINGERTIP_LINKS]
    whole = {
        "position_goals": tips,
        "orientation_goals": [{"link": "palm", "orientation": list(PALM_DOWN_QUATERNION)}],
    }
    assert budget(**arm, timeout=0.005) > budget(**whole, timeout=0.005) > 0
    n, walked, kinds = solver.structure(IKRequest.model_validate(arm))
    each_s = cost.evaluation_us(n, walked, kinds) * 1e-6
    one = budget(**arm, timeout=0.005)
    assert one * each_s <= 0.005 < (one + 1) * each_s + cost.SAFETY * cost.REQUEST_US * 1e-6
    assert budget(**arm, timeout=0.005, attempts=3) >= 3 * one
    assert budget(**arm, timeout=1e-9) == 1


def test_stalled_machine_guard_is_reported(
    model: RobotModel, monkeypatch: pytest.MonkeyPatch
) -> None:
    """When the wall-clock guard fires, the answer says so with its own error code."""
    solver = IKSolver(model)  # the live server's worker: with the guard
    monkeypatch.setattr(solver_module, "GUARD_FACTOR", 0.0)
    monkeypatch.setattr(solver_module, "GUARD_OFFSET_S", -1.0)
    response = _solve(
        solver,
        joints=list(ARM_JOINTS),
        pose_goals=[_flange_goal(model, _arm_config(model, np.random.default_rng(1)))],
    )
    assert not response.ok and response.error_code == IKErrorCode.STALLED
    assert response.evaluations == 0


def test_an_offline_solver_answers_the_same_on_a_stalled_machine(
    model: RobotModel, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Without the wall-clock guard (replay, the synergy build, ``mtrc ik``) a machine so busy
    that the guard would fire at once still gets the full answer, the same bits as an idle one."""
    request = {
        "joints": list(ARM_JOINTS),
        "pose_goals": [_flange_goal(model, _arm_config(model, np.random.default_rng(1)))],
        "timeout": 0.05,
    }
    idle = _solve(IKSolver(model, wall_clock_guard=False), **request)
    monkeypatch.setattr(solver_module, "GUARD_FACTOR", 0.0)
    monkeypatch.setattr(solver_module, "GUARD_OFFSET_S", -1.0)
    busy = _solve(IKSolver(model, wall_clock_guard=False), **request)
    assert busy.ok and busy.error_code == IKErrorCode.SUCCESS
    assert busy.solution == idle.solution and busy.evaluations == idle.evaluations


def test_avoid_collisions_rejects_answers_inside_the_table(
    model: RobotModel, solver: IKSolver
) -> None:
    """A palm goal below the table top is reached when collisions are allowed, and refused
    with the collision error code (and a collision-free solution) when they are not."""
    request = {
        "joints": list(ARM_JOINTS),
        "seed": HOME_POSE,
        "position_goals": [{"link": "palm", "position": [0.1, -0.9, 0.7]}],
        "timeout": 0.004,
    }
    allowed = _solve(solver, **request)
    assert allowed.ok and model.in_collision(_q(model, allowed))
    refused = _solve(solver, **request, avoid_collisions=True)
    assert not refused.ok and refused.error_code == IKErrorCode.COLLISION
    assert not model.in_collision(_q(model, refused))
    assert refused.evaluations <= solver.budget(IKRequest.model_validate(request))


def test_avoid_collisions_accepts_free_answers(model: RobotModel, solver: IKSolver) -> None:
    """A reachable, collision-free palm pose is solved with avoid_collisions on."""
    response = _solve(
        solver,
        joints=list(ARM_JOINTS),
        seed=HOME_POSE,
        position_goals=[{"link": "palm", "position": [0.1, -1.0, 1.1]}],
        orientation_goals=[{"link": "palm", "orientation": list(PALM_DOWN_QUATERNION)}],
        avoid_collisions=True,
    )
    assert response.ok and not model.in_collision(_q(model, response))


# --- requests -----------------------------------------------------------------------------------


def test_request_defaults_follow_the_protocol() -> None:
    """Omitted fields take docs/protocol.md's defaults."""
    request = IKRequest.model_validate(
        {"position_goals": [{"link": "palm", "position": [0, 0, 1]}]}
    )
    assert request.joints is None and request.fixed_joints == [] and request.seed == {}
    assert request.timeout == 0.005 and request.approximate is False and request.attempts == 1
    assert request.tolerance.position == 1e-5 and request.tolerance.orientation == 1e-5
    assert request.position_goals[0].weight == 1.0 and request.position_goals[0].tolerance is None
    assert request.minimal_displacement is None and request.avoid_collisions is False


def test_quaternions_are_normalised_and_zero_is_refused() -> None:
    """A non-unit quaternion is normalised; a zero one is a validation error."""
    request = IKRequest.model_validate(
        {"orientation_goals": [{"link": "palm", "orientation": [0, 0, 0, 2]}]}
    )
    assert request.orientation_goals[0].orientation == (0.0, 0.0, 0.0, 1.0)
    with pytest.raises(ValidationError, match="zero norm"):
        IKRequest.model_validate(
            {"orientation_goals": [{"link": "palm", "orientation": [0, 0, 0, 0]}]}
        )


@pytest.mark.parametrize(
    "bad",
    [
        {"position_goals": [{"link": "palm", "position": [float("nan"), 0, 1]}]},
        {"seed": {"FFJ9": 0.1}},
        {"joints": ["elbow"]},
        {"timeout": 0},
        {"attempts": 0},
        {"position_goals": [{"link": "palm", "position": [0, 1]}]},
        {"position_goals": [{"link": "palm", "position": [0, 0, 1], "weight": -1}]},
        {"typo_field": 1},
    ],
)
def test_malformed_requests_are_refused(bad: dict[str, Any]) -> None:
    """Non-finite numbers, unknown joints, bad sizes, weights and unknown fields are refused."""
    with pytest.raises(ValidationError):
        IKRequest.model_validate(bad)


def test_unknown_link_is_a_clear_error(solver: IKSolver) -> None:
    """A goal on a link the robot does not have raises an UnknownJointError naming it."""
    with pytest.raises(UnknownJointError, match="nosuchlink"):
        _solve(solver, position_goals=[{"link": "nosuchlink", "position": [0, 0, 1]}])


def test_request_digest_is_canonical() -> None:
    """Two spellings of one request hash alike; a retry hashes differently."""
    a = IKRequest.model_validate({"timeout": 0.005, "seed": {"FFJ1": 0.1, "FFJ2": 0.2}})
    b = IKRequest.model_validate({"seed": {"FFJ2": 0.2, "FFJ1": 0.1}})
    assert a.digest() == b.digest() != a.digest(retry=1)


def test_float_rounding_does_not_change_the_random_start(
    model: RobotModel, solver: IKSolver
) -> None:
    """A goal one float ulp away (the last bits of a goal computed on another machine) hashes
    like the goal itself, so the global search starts alike and the answers agree to float
    rounding, where a 1 micrometre move is another request."""
    goal = _flange_goal(model, _arm_config(model, np.random.default_rng(11)))
    fields = {"joints": list(ARM_JOINTS), "seed": model.to_dict(model.home()), "pose_goals": [goal]}
    request = IKRequest.model_validate(fields)
    nudged = dict(goal, position=[float(np.nextafter(v, 2.0)) for v in goal["position"]])
    moved = dict(goal, position=[v + 1e-6 for v in goal["position"]])
    same = IKRequest.model_validate({**fields, "pose_goals": [nudged]})
    other = IKRequest.model_validate({**fields, "pose_goals": [moved]})
    assert same != request
    assert same.digest() == request.digest() != other.digest()
    a, b = solver.solve(request, retry=1), solver.solve(same, retry=1)
    assert a.ok == b.ok
    np.testing.assert_allclose(_q(model, a), _q(model, b), atol=1e-9)


def test_no_goals_returns_the_seed(model: RobotModel, solver: IKSolver) -> None:
    """A request without primary goals succeeds at once with the (clipped) seed."""
    response = _solve(solver, seed={"FFJ3": 5.0})
    assert response.ok and response.evaluations == 1
    assert response.solution["FFJ3"] == model.upper[model.index("FFJ3")]
    assert set(response.solution) == set(ALL_JOINTS) and len(HAND_JOINTS) == 24


# --- direction and cone goals ----------------------------------------------------------------


def _palm_normal(model: RobotModel, response: IKResponse) -> np.ndarray:
    _, R = model.frame_pose(_q(model, response), "palm")
    return np.asarray(R @ np.array([0.0, -1.0, 0.0]))


def test_cone_goal_keeps_the_palm_normal_within_its_angle(
    model: RobotModel, solver: IKSolver
) -> None:
    """A palm position with its normal within 0.25 rad of down is reached, the normal inside
    the cone; with max_angle 0 the normal points straight down."""
    down = np.array([0.0, 0.0, -1.0])
    for max_angle in (0.25, 0.0):
        response = _solve(
            solver,
            joints=list(ARM_JOINTS),
            seed=HOME_POSE,
            position_goals=[{"link": "palm", "position": [0.15, -0.95, 1.1]}],
            direction_goals=[
                {
                    "link": "palm",
                    "axis": [0, -1, 0],
                    "direction": [0, 0, -1],
                    "max_angle": max_angle,
                }
            ],
            timeout=0.05,
        )
        assert response.ok and response.orientation_error <= 1e-5
        angle = float(np.arccos(np.clip(_palm_normal(model, response) @ down, -1.0, 1.0)))
        assert angle <= max_angle + 2e-5


def test_direction_goal_with_a_zero_axis_is_refused() -> None:
    """A direction goal whose axis or direction has no length is refused at validation."""
    for field in ("axis", "direction"):
        goal = {"link": "palm", "axis": [0, -1, 0], "direction": [0, 0, -1], field: [0, 0, 0]}
        with pytest.raises(ValidationError):
            IKRequest.model_validate({"direction_goals": [goal]})


@pytest.mark.parametrize(
    ("position", "yaw"),
    [((0.0, -1.1, 1.1), 0.0), ((0.3, -0.9, 1.06), 0.6), ((-0.15, -1.0, 1.1), -0.4)],
)
def test_a_level_palm_asked_by_direction_goals_is_solved_in_closed_form(
    model: RobotModel, solver: IKSolver, position: tuple[float, float, float], yaw: float
) -> None:
    """The arm control's palm request (palm position, normal exactly down, fingers exactly
    along the yaw) is answered as the same palm pose asked directly: level to 1e-9 rad, on the
    fingers' yaw, at the pose request's joints, within a handful of evaluations."""
    seed = dict(HOME_POSE)
    fingers = [float(np.sin(yaw)), float(-np.cos(yaw)), 0.0]
    by_directions = _solve(
        solver,
        joints=list(ARM_JOINTS),
        seed=seed,
        position_goals=[{"link": "palm", "position": list(position)}],
        direction_goals=[
            {"link": "palm", "axis": [0.0, -1.0, 0.0], "direction": [0.0, 0.0, -1.0]},
            {"link": "palm", "axis": [0.0, 0.0, 1.0], "direction": fingers},
        ],
    )
    turn = pin.Quaternion(pin.AngleAxis(yaw, np.array([0.0, 0.0, 1.0])))
    down = pin.Quaternion(np.array(PALM_DOWN_QUATERNION))  # coefficients x, y, z, w
    by_pose = _solve(
        solver,
        joints=list(ARM_JOINTS),
        seed=seed,
        pose_goals=[
            {
                "link": "palm",
                "position": list(position),
                "orientation": _quaternion((turn * down).matrix()),
            }
        ],
    )
    assert by_directions.ok and by_pose.ok
    assert by_directions.evaluations is not None and by_directions.evaluations <= 10
    p, R = model.frame_pose(_q(model, by_directions), "palm")
    assert np.linalg.norm(p - np.array(position)) < 1e-9
    assert float(R[:, 1] @ np.array([0.0, 0.0, 1.0])) == pytest.approx(1.0, abs=1e-12)
    assert np.allclose(R[:, 2], fingers, atol=1e-9)
    assert np.allclose(_q(model, by_directions), _q(model, by_pose), atol=1e-7)
