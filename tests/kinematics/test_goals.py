"""IK goals: residuals vanish at their targets, errors are distances and angles, and every
goal's Jacobian matches finite differences of its residual."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from mtrc.kinematics.goals import (
    ORIENTATION_SCALE,
    AvoidJointLimitsGoal,
    CenterJointsGoal,
    DirectionGoal,
    FrameGoal,
    MinimalDisplacementGoal,
    OrientationGoal,
    PoseGoal,
    PositionGoal,
)
from mtrc.kinematics.model import RobotModel


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return RobotModel.build()


def _quaternion(R: np.ndarray) -> tuple[float, float, float, float]:
    x, y, z, w = pin.Quaternion(R).coeffs()
    return (float(x), float(y), float(z), float(w))


def _residual(model: RobotModel, goal: FrameGoal, q: np.ndarray) -> np.ndarray:
    p, R = model.frame_pose(q, goal.link)
    return goal.residual(p, R)


def _check_jacobian(model: RobotModel, goal: FrameGoal, q: np.ndarray) -> None:
    _, R = model.frame_pose(q, goal.link)
    analytic = goal.jacobian(R, model.frame_jacobian(q, goal.link))
    h = 1e-6
    numeric = np.zeros_like(analytic)
    for i in range(model.nq):
        dq = np.zeros(model.nq)
        dq[i] = h
        numeric[:, i] = (_residual(model, goal, q + dq) - _residual(model, goal, q - dq)) / (2 * h)
    np.testing.assert_allclose(analytic, numeric, atol=1e-6)


def _goals(model: RobotModel, target_q: np.ndarray) -> list[FrameGoal]:
    p, _ = model.frame_pose(target_q, "fftip")
    pf, Rf = model.frame_pose(target_q, "lwr_arm_7_link")
    return [
        PositionGoal("fftip", tuple(p), 1.0, 1e-5),
        OrientationGoal("palm", _quaternion(model.frame_pose(target_q, "palm")[1]), 1.0, 1e-5),
        PoseGoal("lwr_arm_7_link", tuple(pf), _quaternion(Rf), 2.0, 1e-5, 1e-5),
    ]


def test_residuals_vanish_at_the_target(model: RobotModel) -> None:
    """A goal made from a configuration's own poses has zero residual and zero error there."""
    q = model.clip(np.random.default_rng(1).uniform(model.lower, model.upper))
    for goal in _goals(model, q):
        r = _residual(model, goal, q)
        assert np.abs(r).max() < 1e-9
        assert max(goal.errors(r)) < 1e-9


def test_errors_are_distance_and_rotation_angle(model: RobotModel) -> None:
    """Position error is the distance to the target [m]; orientation error the angle [rad]."""
    q = model.home()
    p, R = model.frame_pose(q, "lwr_arm_7_link")
    turned = R @ pin.exp3(np.array([0.0, 0.0, 0.3]))
    goal = PoseGoal(
        "lwr_arm_7_link", tuple(p + np.array([0.03, 0.04, 0.0])), _quaternion(turned), 1, 1, 1
    )
    position_error, orientation_error = goal.errors(goal.residual(p, R))
    assert position_error == pytest.approx(0.05)
    assert orientation_error == pytest.approx(0.3)
    assert goal.block_weights == (1.0, ORIENTATION_SCALE)


@settings(max_examples=15, deadline=None, derandomize=True)
@given(st.integers(min_value=0, max_value=2**31))
def test_frame_goal_jacobians_match_finite_differences(seed: int) -> None:
    """Position, orientation and pose Jacobians equal central differences of the residuals
    (away from a half-turn error, where the rotation log itself is singular)."""
    model = RobotModel.build()
    rng = np.random.default_rng(seed)
    target = rng.uniform(model.lower, model.upper)
    q = np.clip(rng.uniform(model.lower, model.upper), model.lower + 1e-3, model.upper - 1e-3)
    for goal in _goals(model, target):
        assume(goal.errors(_residual(model, goal, q))[1] < 3.0)
        _check_jacobian(model, goal, q)


def test_joint_goal_jacobians_match_finite_differences(model: RobotModel) -> None:
    """Secondary goals' diagonal Jacobians equal central differences of their residuals."""
    rng = np.random.default_rng(7)
    lower, upper = model.lower[:7], model.upper[:7]
    seed = rng.uniform(lower, upper)
    goals = [
        MinimalDisplacementGoal(0.1, seed, model.max_velocity[:7]),
        CenterJointsGoal(0.1, lower, upper),
        AvoidJointLimitsGoal(0.1, lower, upper),
    ]
    x = rng.uniform(lower, upper)
    h = 1e-7
    for goal in goals:
        numeric = (goal.residual(x + h) - goal.residual(x - h)) / (2 * h)
        np.testing.assert_allclose(goal.jacobian_diagonal(x), numeric, atol=1e-6)


def test_minimal_displacement_weighs_slow_joints_more(model: RobotModel) -> None:
    """The same joint motion costs more on a slower joint (1 / max velocity, BioIK)."""
    vmax = np.array([1.0, 2.0, 4.0])
    goal = MinimalDisplacementGoal(1.0, np.zeros(3), vmax)
    assert goal.scale.sum() == pytest.approx(1.0)
    r = goal.residual(np.full(3, 0.1))
    assert r[0] > r[1] > r[2] > 0
    assert np.abs(goal.residual(np.zeros(3))).max() == 0.0


def test_joint_limit_goals_shape(model: RobotModel) -> None:
    """Centering is zero mid-range; limit avoidance is zero in the middle half, 0.5 at a limit."""
    lower, upper = np.array([-1.0]), np.array([1.0])
    center = CenterJointsGoal(1.0, lower, upper)
    avoid = AvoidJointLimitsGoal(1.0, lower, upper)
    assert center.residual(np.array([0.0]))[0] == 0.0
    assert center.residual(np.array([1.0]))[0] == pytest.approx(0.5)
    assert avoid.residual(np.array([0.4]))[0] == 0.0
    assert avoid.residual(np.array([1.0]))[0] == pytest.approx(0.5)
    assert avoid.residual(np.array([-1.0]))[0] == pytest.approx(0.5)


def _axis_angle(v: np.ndarray, d: np.ndarray) -> float:
    return float(np.arctan2(np.linalg.norm(np.cross(v, d)), v @ d))


def test_direction_goal_jacobian_matches_finite_differences(model: RobotModel) -> None:
    """An exact direction goal (the palm normal along a world direction): its Jacobian is the
    derivative of its residual, and the residual vanishes when the axis points that way."""
    rng = np.random.default_rng(5)
    q = model.clip(rng.uniform(model.lower, model.upper))
    goal = DirectionGoal("palm", (0.0, -1.0, 0.0), (0.3, 0.2, -1.0), 0.0, 1.0, 1e-5)
    _check_jacobian(model, goal, q)
    _, R = model.frame_pose(q, "palm")
    along = DirectionGoal("palm", (0.0, -1.0, 0.0), tuple(R @ [0.0, -1.0, 0.0]), 0.0, 1.0, 1e-5)
    assert np.linalg.norm(along.residual(np.zeros(3), R)) < 1e-12


@settings(max_examples=50, deadline=None, derandomize=True)
@given(st.floats(0.0, 3.0), st.floats(0.0, 1.2), st.floats(-3.1, 3.1))
def test_cone_goal_is_met_inside_and_measures_the_angle_outside(
    angle: float, max_angle: float, turn: float
) -> None:
    """A cone goal's residual is zero with the axis inside the cone; outside, its error is the
    angle by which the axis lies outside it [rad]."""
    d = np.array([0.0, 0.0, -1.0])
    axis = np.array([np.sin(angle) * np.cos(turn), np.sin(angle) * np.sin(turn), -np.cos(angle)])
    goal = DirectionGoal("palm", (1.0, 0.0, 0.0), tuple(d), max_angle, 1.0, 1e-5)
    R = np.eye(3)
    R[:, 0] = axis  # only the goal's axis (palm x) matters
    r = goal.residual(np.zeros(3), R)
    outside = max(0.0, _axis_angle(axis, d) - max_angle)
    assert goal.errors(r)[1] == pytest.approx(outside, abs=1e-9)
    if outside == 0.0:
        assert not r.any()
