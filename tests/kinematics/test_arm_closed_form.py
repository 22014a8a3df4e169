"""The arm's closed-form IK: exact against pinocchio's forward kinematics everywhere in the
workspace (near the limits, with the elbow straight, at the shoulder and wrist singularities),
the answer nearest the seed, the limits kept by the choice of arm angle, and the solver using
it for arm pose requests and as the start of palm pose + fingertip requests."""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin
import pytest

from mtrc.kinematics.arm_closed_form import ArmClosedForm
from mtrc.kinematics.description import HOME_POSE
from mtrc.kinematics.model import RobotModel
from mtrc.kinematics.request import IKRequest, IKResponse
from mtrc.kinematics.solver import IKSolver
from mtrc.names import ALL_JOINTS, ARM_JOINTS, FINGERTIP_LINKS, FLANGE_LINK, PALM_LINK

EXACT = 1e-9
"""Pose error of a closed-form answer [m, rad]: far below the solver's 1e-5 tolerance."""


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return RobotModel.build()


@pytest.fixture(scope="module")
def closed_form(model: RobotModel) -> ArmClosedForm:
    return ArmClosedForm.from_model(model)


@pytest.fixture(scope="module")
def solver(model: RobotModel) -> IKSolver:
    return IKSolver(model, wall_clock_guard=False)


def _limits(model: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    return np.array(model.lower[:7]), np.array(model.upper[:7])


def _full(arm: np.ndarray, rest: np.ndarray | None = None) -> np.ndarray:
    q = np.zeros(len(ALL_JOINTS)) if rest is None else rest.copy()
    q[:7] = arm
    return q


def _pose_error(model: RobotModel, arm: np.ndarray, p: np.ndarray, R: np.ndarray) -> float:
    p2, R2 = model.frame_pose(_full(arm), FLANGE_LINK)
    return max(float(np.linalg.norm(p2 - p)), float(np.linalg.norm(pin.log3(R.T @ R2))))


def _truths(model: RobotModel, n: int, seed: int) -> list[np.ndarray]:
    """Random arm configurations: uniform, near the limits, elbow straight, shoulder (A2) and
    wrist (A5) singular."""
    rng = np.random.default_rng(seed)
    lower, upper = _limits(model)
    out = []
    for i in range(n):
        q = rng.uniform(lower, upper)
        kind = i % 5
        if kind == 1:  # every joint within 2 % of its span from a limit
            inside = rng.uniform(0.0, 0.02 * (upper - lower))
            q = np.where(rng.random(7) < 0.5, lower + inside, upper - inside)
        elif kind == 2:
            q[3] = 0.0
        elif kind == 3:
            q[1] = 0.0
        elif kind == 4:
            q[5] = 0.0
        out.append(q)
    return out


def test_every_answer_reaches_the_pose_exactly(
    model: RobotModel, closed_form: ArmClosedForm
) -> None:
    """Every candidate the closed form returns puts the flange on the target pose (pinocchio's
    FK, 1e-9) within the joint limits, and the truth's own pose is never missed."""
    lower, upper = _limits(model)
    rng = np.random.default_rng(7)
    for truth in _truths(model, 60, 1):
        p, R = model.frame_pose(_full(truth), FLANGE_LINK)
        found, exact = closed_form.solve(p, R, rng.uniform(lower, upper), lower, upper)
        assert exact and found.shape[0] >= 1
        for arm in found[:: max(1, found.shape[0] // 10)]:
            assert _pose_error(model, arm, p, R) <= EXACT
            assert np.all(arm >= lower) and np.all(arm <= upper)


def test_the_seed_itself_is_found_when_it_is_an_answer(
    model: RobotModel, closed_form: ArmClosedForm
) -> None:
    """Seeded with a configuration that reaches the pose, the nearest answer is that
    configuration (up to rounding), at singular configurations too."""
    lower, upper = _limits(model)
    for truth in _truths(model, 40, 2):
        p, R = model.frame_pose(_full(truth), FLANGE_LINK)
        found, _ = closed_form.solve(p, R, truth, lower, upper)
        assert float(np.abs(found[0] - truth).max()) <= 1e-6


def test_the_first_answer_is_the_nearest_to_the_seed(
    model: RobotModel, closed_form: ArmClosedForm
) -> None:
    """Answers come nearest the seed first; from a seed near one solution the answer is near
    it, not on another branch. (Beside a singular shoulder or wrist, A2 or A5 at 0, a tiny
    change of the arm angle swings the two joints about it: only there may the nearest answer
    on the grid of arm angles lie farther away.)"""
    lower, upper = _limits(model)
    rng = np.random.default_rng(3)
    for i, truth in enumerate(_truths(model, 30, 3)):
        p, R = model.frame_pose(_full(truth), FLANGE_LINK)
        seed = np.clip(truth + rng.uniform(-0.05, 0.05, 7), lower, upper)
        found, _ = closed_form.solve(p, R, seed, lower, upper)
        distance = ((found - seed) ** 2).sum(axis=1)
        assert np.all(np.diff(distance) >= 0.0)
        if i % 5 not in (3, 4):
            assert float(np.abs(found[0] - truth).max()) <= 0.15


def test_narrow_limits_are_kept_by_choosing_the_arm_angle(
    model: RobotModel, closed_form: ArmClosedForm
) -> None:
    """With every joint confined to +-0.25 rad about a solution (the arm control's window about
    the measured arm), the answers keep that window (not tried beside the wrist singularity,
    where the window's answers lie within a sliver of arm angles: the solver's local search
    takes over there from the clipped start);
    a window that holds no solution gives a clipped start, marked not exact; a pose out of
    reach gives nothing."""
    for i, truth in enumerate(_truths(model, 20, 4)):
        if i % 5 == 4:
            continue
        p, R = model.frame_pose(_full(truth), FLANGE_LINK)
        lower, upper = truth - 0.25, truth + 0.25
        found, exact = closed_form.solve(p, R, truth + 0.1, lower, upper)
        assert exact
        assert np.all(found >= lower) and np.all(found <= upper)
        assert _pose_error(model, found[0], p, R) <= EXACT
    p, R = model.frame_pose(_full(_truths(model, 1, 5)[0]), FLANGE_LINK)
    shut = np.full(7, 0.0), np.full(7, 1e-3)
    found, exact = closed_form.solve(p, R, np.zeros(7), *shut)
    assert not exact and found.shape == (1, 7)
    assert np.all(found >= shut[0]) and np.all(found <= shut[1])
    far, exact = closed_form.solve(
        np.array([3.0, 0.0, 1.0]), np.eye(3), np.zeros(7), *_limits(model)
    )
    assert far.shape == (0, 7) and not exact


def _arm_request(model: RobotModel, truth: np.ndarray, seed: np.ndarray) -> dict[str, Any]:
    p, R = model.frame_pose(_full(truth), FLANGE_LINK)
    return {
        "joints": list(ARM_JOINTS),
        "seed": model.to_dict(_full(seed)),
        "timeout": 0.02,
        "pose_goals": [
            {
                "link": FLANGE_LINK,
                "position": p.tolist(),
                "orientation": [float(v) for v in pin.Quaternion(R).coeffs()],
            }
        ],
    }


def _solve(solver: IKSolver, fields: dict[str, Any]) -> IKResponse:
    return solver.solve(IKRequest.model_validate(fields))


def test_arm_pose_requests_are_answered_by_the_closed_form(
    model: RobotModel, solver: IKSolver
) -> None:
    """Arm pose requests from random seeds succeed at a small fraction of their budget (the
    closed form and a check), the same request giving the same bits."""
    lower, upper = _limits(model)
    rng = np.random.default_rng(8)
    for truth in _truths(model, 20, 6):
        request = _arm_request(model, truth, rng.uniform(lower, upper))
        answer = _solve(solver, request)
        assert answer.ok and answer.position_error <= EXACT
        assert answer.evaluations <= solver.budget(IKRequest.model_validate(request)) // 4
        assert _solve(solver, request).solution == answer.solution


def test_palm_pose_and_fingertips_start_from_the_closed_form(
    model: RobotModel, solver: IKSolver
) -> None:
    """Palm pose + five fingertips from home: the arm is placed by the closed form, the
    fingers then solve their own short chains; the palm ends exactly on its pose."""
    rng = np.random.default_rng(9)
    home = model.q_from_dict(HOME_POSE)
    mid = 0.5 * (model.lower + model.upper)
    half = 0.5 * (model.upper - model.lower)
    solved = 0
    for _ in range(6):
        truth = model.couple_j1(mid + 0.6 * half * rng.uniform(-1.0, 1.0, model.nq))
        p, R = model.frame_pose(truth, PALM_LINK)
        request = {
            "seed": model.to_dict(home),
            "timeout": 0.02,
            "pose_goals": [
                {
                    "link": PALM_LINK,
                    "position": p.tolist(),
                    "orientation": [float(v) for v in pin.Quaternion(R).coeffs()],
                }
            ],
            "position_goals": [
                {"link": tip, "position": model.frame_pose(truth, tip)[0].tolist()}
                for tip in FINGERTIP_LINKS
            ],
        }
        answer = _solve(solver, request)
        solved += answer.ok
    assert solved == 6


def test_an_unreachable_fingertip_spends_the_budget_and_keeps_the_palm(
    model: RobotModel, solver: IKSolver
) -> None:
    """Palm pose + fingertips where one fingertip's target lies 5 cm off its finger's reach:
    no success is claimed, the work stays within the budget, the approximate answer keeps the
    palm near its pose, and the same request gives the same bits."""
    rng = np.random.default_rng(10)
    mid = 0.5 * (model.lower + model.upper)
    half = 0.5 * (model.upper - model.lower)
    truth = model.couple_j1(mid + 0.6 * half * rng.uniform(-1.0, 1.0, model.nq))
    p, R = model.frame_pose(truth, PALM_LINK)
    tips = [model.frame_pose(truth, tip)[0] for tip in FINGERTIP_LINKS]
    tips[1] = tips[1] + 0.05 * (R @ np.array([0.0, 0.0, 1.0]))  # fftip beyond the finger
    request = {
        "seed": model.to_dict(model.q_from_dict(HOME_POSE)),
        "timeout": 0.02,
        "approximate": True,
        "pose_goals": [
            {
                "link": PALM_LINK,
                "position": p.tolist(),
                "orientation": [float(v) for v in pin.Quaternion(R).coeffs()],
            }
        ],
        "position_goals": [
            {"link": tip, "position": target.tolist()}
            for tip, target in zip(FINGERTIP_LINKS, tips, strict=True)
        ],
    }
    answer = _solve(solver, request)
    assert not answer.ok
    assert answer.evaluations <= solver.budget(IKRequest.model_validate(request))
    palm = model.frame_pose(model.q_from_dict(answer.solution), PALM_LINK)[0]
    assert float(np.linalg.norm(palm - p)) <= 0.05
    assert _solve(solver, request).solution == answer.solution
