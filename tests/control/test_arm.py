"""CartesianArm: every point of the safe box is reached palm down, tele-op steps move the palm
by 1 cm, answers that would jump are refused and retried a bounded number of times, home
bypasses the jump rule only with the interlock held."""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Callable

import numpy as np
import pytest

from mtrc.config import load_settings
from mtrc.control.arm import CartesianArm
from mtrc.control.goal_tracker import JUMP_WINDOW, REJECTED_JUMP, IKAnswer, IKJob, RobotState
from mtrc.control.mapping import PalmTarget
from mtrc.control.palm_yaw import (
    ArmGeometry,
    _YawReach,
    choose_yaw,
    feasible_yaws,
    palm_down_quaternion,
    palm_tilt,
    palm_yaw,
)
from mtrc.kinematics.description import (
    HOME_PALM_POSITION,
    PALM_DOWN_QUATERNION,
    SAFE_BOX,
)
from mtrc.kinematics.model import RobotModel
from mtrc.kinematics.request import IKRequest, IKResponse
from mtrc.kinematics.solver import IKSolver
from mtrc.names import ALL_JOINTS, ARM_JOINTS

MAX_JUMP = math.radians(15.0)


@pytest.fixture(scope="module")
def solver(model: RobotModel) -> IKSolver:
    return IKSolver(model)


def _arm(model: RobotModel, **overrides: object) -> CartesianArm:
    return CartesianArm(model, load_settings(**overrides).arm)


def _state(q: np.ndarray, interlock: bool = True) -> RobotState:
    return RobotState(q.copy(), q.copy(), interlock)


def _drive(
    arm: CartesianArm,
    solver: IKSolver,
    q: np.ndarray,
    first: Callable[[RobotState], IKJob | None],
    limit: int = 200,
) -> tuple[np.ndarray, list[IKAnswer], list[int]]:
    """Run the arm's goal to its end on an ideal robot (it is where it is told at once):
    returns the final joints, every accepted answer and every answer's code."""
    model = arm.model
    state = _state(q)
    job = first(state)
    accepted: list[IKAnswer] = []
    codes: list[int] = []
    for _ in range(limit):
        if job is None:
            job = arm.poll(state)
            if job is None:
                break
        answer = IKAnswer(job, solver.solve(job.request, job.retry, job.limits))
        decision = arm.judge(answer, state)
        assert decision.status is not None
        codes.append(int(str(decision.status["error_code"])))
        if decision.targets is not None:
            assert max(abs(decision.targets[j] - q[model.index(j)]) for j in ARM_JOINTS) <= (
                MAX_JUMP + 1e-12
            ) or (arm.target == arm.home_target)
            accepted.append(answer)
            q = q.copy()
            for name, value in decision.targets.items():
                q[model.index(name)] = value
            state = _state(q)
        job = decision.job
    return q, accepted, codes


def _palm(model: RobotModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return model.frame_pose(q, "palm")


BOX_GRID = list(
    itertools.product(
        *(np.linspace(lo, hi, n) for (lo, hi), n in zip(SAFE_BOX, (4, 4, 3), strict=True))
    )
)


@pytest.mark.parametrize("target", BOX_GRID, ids=lambda t: "({:.2f},{:.2f},{:.2f})".format(*t))
def test_every_point_of_the_safe_box_is_reached_palm_down_from_home(
    model: RobotModel, solver: IKSolver, target: tuple[float, float, float]
) -> None:
    """From home, the arm mode brings the palm to every grid point of the safe box, within
    1 mm and within 0.1 degree of palm down, every accepted answer within 15 degrees of where
    the arm was and collision-free; where the home yaw cannot reach, the palm is turned."""
    arm = _arm(model)
    q, accepted, _ = _drive(
        arm, solver, model.home(), lambda s: arm.move_to(PalmTarget(*target), s)
    )
    position, rotation = _palm(model, q)
    assert np.linalg.norm(position - np.array(target)) < 1e-3
    assert math.degrees(palm_tilt(rotation)) < 0.1
    assert accepted and not model.in_collision(q)
    assert not arm.busy


def test_tele_op_steps_cross_the_front_of_the_arm(model: RobotModel, solver: IKSolver) -> None:
    """1 cm steps along x across the whole box at its nearest y (where the home yaw does not
    reach) are each carried out: the palm follows every step to within 1 mm, palm down."""
    arm = _arm(model)
    q, _, _ = _drive(
        arm, solver, model.home(), lambda s: arm.move_to(PalmTarget(-0.2, -0.82, 1.1), s)
    )
    for _ in range(60):
        q, _, _ = _drive(arm, solver, q, lambda s: arm.step([0.01, 0.0, 0.0], s))
        assert arm.target is not None
        position, rotation = _palm(model, q)
        assert np.linalg.norm(position - np.array(arm.target.position)) < 1e-3
        assert math.degrees(palm_tilt(rotation)) < 0.1
    assert arm.target is not None and arm.target.x == pytest.approx(0.4)


def test_step_moves_the_target_1_cm_from_the_measured_palm_and_clips_to_the_box(
    model: RobotModel,
) -> None:
    """Without a target a step starts at the measured palm; steps add up and the target never
    leaves the safe box."""
    arm = _arm(model)
    state = _state(model.home())
    arm.step([0.0, -0.01, 0.01], state)  # home is at y_min, z_max: both clipped
    assert arm.target is not None
    assert arm.target.position == pytest.approx(HOME_PALM_POSITION, abs=1e-6)
    arm.step([0.01, 0.0, 0.0], state)
    arm.step([0.01, 0.0, 0.0], state)
    assert arm.target.x == pytest.approx(0.02, abs=1e-6)


def test_home_goal_skips_the_jump_rule_only_with_the_interlock(
    model: RobotModel, solver: IKSolver
) -> None:
    """The home move from far away is accepted while the interlock is held (one leg, seeded at
    the home pose: the arm goes to the home pose itself); without the interlock the same answer
    is rejected by the 15 degree rule."""
    far = model.home()
    far[: len(ARM_JOINTS)] += np.radians([30, 10, -20, 15, 25, -20, 30])
    arm = _arm(model)
    job = arm.go_home(_state(far))
    assert job is not None
    answer = IKAnswer(job, solver.solve(job.request, job.retry, job.limits))
    decision = arm.judge(answer, _state(far, interlock=False))
    assert decision.targets is None and decision.status == {
        "ok": False,
        "ms": answer.response.ms,
        "error_code": REJECTED_JUMP,
    }
    arm = _arm(model)
    job = arm.go_home(_state(far))
    assert job is not None
    decision = arm.judge(
        IKAnswer(job, solver.solve(job.request, job.retry, job.limits)), _state(far)
    )
    assert decision.targets is not None
    home = model.home()
    for name in ARM_JOINTS:
        assert decision.targets[name] == pytest.approx(home[model.index(name)], abs=1e-9)


def _jumping_response(model: RobotModel, q: np.ndarray) -> IKResponse:
    far = q.copy()
    far[0] += math.radians(40.0)
    return IKResponse(
        ok=True,
        error_code=0,
        solution=model.to_dict(far),
        ms=1.0,
        position_error=0.0,
        orientation_error=0.0,
    )


def test_jumping_answers_are_retried_with_new_retry_numbers_then_given_up(
    model: RobotModel,
) -> None:
    """An answer moving a joint more than 15 degrees is rejected; the goal is asked again with
    retry numbers 1, 2, ... on ever shorter legs, and given up after ``arm.ik_retries``."""
    arm = _arm(model, **{"arm.ik_retries": 3})
    state = _state(model.home())
    job = arm.move_to(PalmTarget(0.1, -1.15, 1.15), state)
    retries = []
    while job is not None:
        retries.append(job.retry)
        decision = arm.judge(IKAnswer(job, _jumping_response(model, state.measured)), state)
        assert decision.targets is None
        assert decision.status is not None and decision.status["error_code"] == REJECTED_JUMP
        job = decision.job
    assert retries == [0, 1, 2, 3]
    assert not arm.busy


def test_answers_after_cancel_are_discarded_and_older_goals_are_not_retried(
    model: RobotModel, solver: IKSolver
) -> None:
    """After ``cancel`` (stop, interlock released) an answer that arrives is ignored; an answer
    to a goal that a newer one replaced is applied if it passes, but never retried."""
    arm = _arm(model)
    state = _state(model.home())
    job = arm.move_to(PalmTarget(0.05, -1.18, 1.16), state)
    assert job is not None
    arm.cancel()
    decision = arm.judge(IKAnswer(job, solver.solve(job.request, job.retry, job.limits)), state)
    assert decision.targets is None and decision.status is None and decision.job is None
    assert arm.target is None
    old = arm.move_to(PalmTarget(0.02, -1.19, 1.17), state)
    assert old is not None
    arm.move_to(PalmTarget(0.03, -1.19, 1.17), state)
    decision = arm.judge(IKAnswer(old, solver.solve(old.request, old.retry, old.limits)), state)
    assert decision.targets is not None
    rejected = arm.judge(IKAnswer(old, _jumping_response(model, state.measured)), state)
    assert rejected.job is None


def test_legs_wait_for_the_arm_to_arrive(model: RobotModel, solver: IKSolver) -> None:
    """A far goal is approached in legs of at most 2 cm; the next leg is asked for only when
    the measured arm has come within half a degree of the last accepted answer."""
    arm = _arm(model)
    q = model.home()
    job = arm.move_to(PalmTarget(0.2, -1.0, 1.1), _state(q))
    assert job is not None
    leg = np.array(job.request.position_goals[0].position)
    assert np.linalg.norm(leg - np.array(HOME_PALM_POSITION)) == pytest.approx(0.02, abs=1e-9)
    decision = arm.judge(IKAnswer(job, solver.solve(job.request, job.retry, job.limits)), _state(q))
    assert decision.targets is not None
    targets = q.copy()
    for name, value in decision.targets.items():
        targets[model.index(name)] = value
    lagging = targets.copy()
    lagging[0] -= math.radians(1.0)  # the arm is still 1 degree away on A1
    assert arm.poll(RobotState(lagging, targets, True)) is None
    assert arm.poll(RobotState(targets, targets, True)) is not None


def test_orientation_helpers_agree_with_the_model(model: RobotModel) -> None:
    """The palm-down quaternion at yaw 0 is the home orientation; the home pose's palm has yaw
    0 and no tilt; the yaw turns the fingers about world z."""
    assert palm_down_quaternion(0.0) == pytest.approx(PALM_DOWN_QUATERNION)
    _, rotation = _palm(model, model.home())
    assert palm_yaw(rotation) == pytest.approx(0.0, abs=1e-6)
    assert palm_tilt(rotation) == pytest.approx(0.0, abs=1e-6)
    import pinocchio as pin

    x, y, z, w = palm_down_quaternion(math.radians(30.0))
    turned = pin.Quaternion(w, x, y, z).toRotationMatrix()
    assert math.degrees(palm_yaw(turned)) == pytest.approx(30.0)
    assert palm_tilt(turned) == pytest.approx(0.0, abs=1e-12)


def test_arm_geometry_predicts_the_home_elbow(model: RobotModel) -> None:
    """The reach model (law of cosines on the model's link lengths) gives the home pose's own
    elbow angle for the home palm pose."""
    geometry = ArmGeometry.from_model(model)
    wrist = geometry.wrist_centres(
        np.array(HOME_PALM_POSITION), geometry.palm_offset(), np.array([0.0])
    )
    elbow = geometry.elbow_angles(wrist)[0]
    assert elbow == pytest.approx(abs(model.home()[model.index("lwr_arm_3_joint")]), abs=1e-6)


def test_yaw_choice_keeps_the_commanded_yaw_where_it_reaches_and_turns_where_not(
    model: RobotModel,
) -> None:
    """At home the commanded yaw is kept; near the arm, where the home yaw would bend the elbow
    beyond its limit, the nearest yaw that reaches is chosen, on the side the palm already
    turned to."""
    geometry = ArmGeometry.from_model(model)
    margin = math.radians(10.0)
    assert choose_yaw(geometry, HOME_PALM_POSITION, 0.1, None, margin=margin) == 0.1
    near = (0.0, -0.85, 1.1)  # straight in front of the shoulder: the gap is centred on 0
    assert not feasible_yaws(geometry, near, [0.0], margin)[0]
    above = choose_yaw(geometry, near, 0.0, math.radians(5.0), margin=margin)
    below = choose_yaw(geometry, near, 0.0, math.radians(-5.0), margin=margin)
    assert math.radians(10.0) < above < math.radians(60.0)
    assert math.radians(-60.0) < below < math.radians(-10.0)
    for yaw in (above, below):
        assert feasible_yaws(geometry, near, [yaw], margin)[0]


def _plain_choose_yaw(
    geometry: ArmGeometry,
    anchor: tuple[float, float, float],
    commanded: float,
    measured: float | None,
    *,
    margin: float,
    yaw_range: tuple[float, float],
    offset: np.ndarray | None,
) -> float:
    """``choose_yaw`` as first written, the reference for the closed-form one: a 721-point grid
    scanned in Python, then every bisection midpoint towards the commanded yaw checked on its
    own with ``feasible_yaws``."""
    low, high = yaw_range
    commanded = max(low, min(commanded, high))
    off = geometry.palm_offset() if offset is None else offset

    def ok(yaw: float) -> bool:
        return bool(feasible_yaws(geometry, anchor, [yaw], margin, off)[0])

    def edge(good: float, bad: float) -> float:
        for _ in range(48):
            middle = 0.5 * (good + bad)
            good, bad = (middle, bad) if ok(middle) else (good, middle)
        return good

    def angles(yaws: np.ndarray) -> np.ndarray:
        return geometry.elbow_angles(geometry.wrist_centres(np.asarray(anchor), off, yaws))

    if ok(commanded):
        return commanded
    grid = np.linspace(low, high, 721)
    feasible = feasible_yaws(geometry, anchor, grid, margin, off)
    below = [i for i in range(721) if feasible[i] and grid[i] < commanded]
    above = [i for i in range(721) if feasible[i] and grid[i] > commanded]
    sides: dict[str, float] = {}
    if below:
        sides["below"] = edge(float(grid[below[-1]]), commanded)
    if above:
        sides["above"] = edge(float(grid[above[0]]), commanded)
    if not sides:
        return commanded
    if len(sides) == 1:
        return next(iter(sides.values()))
    if bool(angles(np.array([commanded]))[0] > geometry.elbow_limit - margin):
        middle = float(grid[int(np.nanargmax(angles(grid)))])
        reference = commanded if measured is None else measured
        return sides["above"] if reference >= middle else sides["below"]
    return min(sides.values(), key=lambda yaw: (abs(yaw - commanded), yaw))


@pytest.mark.parametrize("seed", range(3))
def test_yaw_choice_is_the_plain_search(model: RobotModel, seed: int) -> None:
    """The closed-form yaw choice gives the yaw of a grid scan and one-at-a-time bisection (to
    1e-12 rad: float rounding), always one the reach model admits, near the arm (where the
    commanded yaw often does not reach) and far from it, for other margins, offsets and yaw
    ranges too."""
    geometry = ArmGeometry.from_model(model)
    rng = np.random.default_rng(seed)
    turned = 0
    for k in range(60):
        near = k % 2 == 0
        anchor = (
            float(rng.uniform(-0.2, 0.2) if near else rng.uniform(-0.6, 0.6)),
            float(rng.uniform(-0.95, -0.7) if near else rng.uniform(-1.3, -0.2)),
            float(rng.uniform(0.9, 1.3) if near else rng.uniform(0.6, 1.6)),
        )
        commanded = float(rng.uniform(-2.0, 2.0))
        measured = None if k % 5 == 0 else float(rng.uniform(-1.6, 1.6))
        margin = math.radians(float(rng.choice([0.0, 5.0, 10.0, 30.0])))
        offset = None if k % 4 else geometry.palm_offset() + np.array([0.0, -0.1, -0.02])
        yaw_range = (-math.pi / 2, math.pi / 2) if k % 7 else (-1.0, 0.5)
        fast = choose_yaw(
            geometry, anchor, commanded, measured, margin=margin, yaw_range=yaw_range, offset=offset
        )
        plain = _plain_choose_yaw(
            geometry, anchor, commanded, measured, margin=margin, yaw_range=yaw_range, offset=offset
        )
        assert fast == pytest.approx(plain, abs=1e-12), (anchor, commanded, measured, margin)
        off = geometry.palm_offset() if offset is None else offset
        if feasible_yaws(geometry, anchor, [plain], margin, off)[0]:
            assert feasible_yaws(geometry, anchor, [fast], margin, off)[0]
        turned += fast != max(yaw_range[0], min(commanded, yaw_range[1]))
    assert turned > 20  # the boundaries were exercised


def test_yaw_feasibility_does_not_depend_on_the_batch(model: RobotModel) -> None:
    """A yaw's elbow bend and feasibility are the same alone and among others (the reach
    model is vectorised: the viewer of a batch and of one yaw must agree)."""
    geometry = ArmGeometry.from_model(model)
    rng = np.random.default_rng(4)
    margin = math.radians(10.0)
    for anchor in ((0.0, -0.85, 1.1), (0.15, -0.9, 0.95), (-0.3, -1.1, 1.3)):
        point = np.asarray(anchor)
        yaws = rng.uniform(-1.6, 1.6, 97)
        together = geometry.elbow_angles(
            geometry.wrist_centres(point, geometry.palm_offset(), yaws)
        )
        alone = [
            geometry.elbow_angles(
                geometry.wrist_centres(point, geometry.palm_offset(), np.array([y]))
            )[0]
            for y in yaws
        ]
        np.testing.assert_array_equal(together, alone)
        assert feasible_yaws(geometry, anchor, yaws, margin).tolist() == [
            bool(feasible_yaws(geometry, anchor, [y], margin)[0]) for y in yaws
        ]


def test_the_closed_form_of_the_reach_is_the_model(model: RobotModel) -> None:
    """The closed form the yaw choice takes its boundaries from (``_YawReach.arcs``) admits
    exactly the yaws the reach model admits, over whole turns and in the controls' range."""
    geometry = ArmGeometry.from_model(model)
    rng = np.random.default_rng(5)
    margin = math.radians(10.0)
    wrong = total = partial = 0
    for _ in range(40):
        anchor = (
            float(rng.uniform(-0.4, 0.4)),
            float(rng.uniform(-1.2, -0.6)),
            float(rng.uniform(0.8, 1.4)),
        )
        reach = _YawReach.at(geometry, anchor, margin, geometry.palm_offset())
        for low, high in ((-math.pi, math.pi), (-math.pi / 2, math.pi / 2)):
            arcs = reach.arcs(low, high)
            assert all(a <= b < c for (a, b), (c, _) in itertools.pairwise(arcs))
            yaws = rng.uniform(low, high, 200)
            truth = reach.feasible(yaws)
            inside = [any(a <= y <= b for a, b in arcs) for y in yaws]
            wrong += sum(g != bool(t) for g, t in zip(inside, truth, strict=True))
            total += len(yaws)
            partial += 0 < sum(inside) < len(yaws)
    assert wrong == 0, f"{wrong} of {total}"
    assert partial > 20  # most anchors have feasible and infeasible yaws


def test_a_legs_ik_may_move_the_arm_only_within_the_jump_window(model: RobotModel) -> None:
    """A leg's job bounds every arm joint to 0.9 x 15 degrees around the measured arm (the
    solver then never returns a branch flip the jump check would reject); the home move while
    the interlock is held is not bounded."""
    q = model.home()
    q[2] += 0.1
    state = _state(q)
    arm = _arm(model)
    job = arm.step([0.01, 0.0, 0.0], state)
    assert job is not None and job.limits is not None
    reach = JUMP_WINDOW * math.radians(15.0)
    assert list(job.limits) == list(ARM_JOINTS)
    for i, name in enumerate(ARM_JOINTS):
        low, high = job.limits[name]
        assert low == pytest.approx(q[i] - reach) and high == pytest.approx(q[i] + reach)
    home = _arm(model).go_home(state)
    assert home is not None and home.limits is None


TILTED_ONLY = PalmTarget(-0.192, -1.293, 0.955, -0.82)
"""A palm target beyond the seed's box (a user's wider ``arm.safe_box``) that no level palm
reaches at any yaw, but a palm tilted a few degrees does."""
WIDE_BOX = ((-0.35, 0.55), (-1.35, -0.65), (0.9, 1.32))


def test_a_target_no_level_palm_reaches_is_reached_tilted_within_the_cone(
    model: RobotModel, solver: IKSolver
) -> None:
    """The arm asks for the palm normal within ``arm.palm_cone_deg`` (10 deg) of down: a target
    that a level palm cannot reach at any yaw (a palm-down pose request with a large budget
    fails at every 5 degrees of yaw) is reached within 1 mm, the palm tilted no more than the
    cone; the arm asking for a level palm (cone 0) gets no closer than 1 mm."""
    for yaw in np.linspace(-math.pi / 2, math.pi / 2, 37):
        level = IKRequest(
            joints=list(ARM_JOINTS),
            seed=dict(zip(ALL_JOINTS, model.home().tolist(), strict=True)),
            timeout=0.05,
            pose_goals=[
                {
                    "link": "palm",
                    "position": TILTED_ONLY.position,
                    "orientation": palm_down_quaternion(float(yaw)),
                }
            ],
        )
        assert not solver.solve(level).ok
    results = {}
    for cone in (0.0, 10.0):
        arm = _arm(model, arm={"safe_box": WIDE_BOX, "palm_cone_deg": cone})
        q, _, _ = _drive(arm, solver, model.home(), functools.partial(arm.move_to, TILTED_ONLY))
        position = _palm(model, q)[0]
        results[cone] = (float(np.linalg.norm(position - np.array(TILTED_ONLY.position))), q)
    assert results[0.0][0] > 1e-3
    distance, q = results[10.0]
    assert distance < 1e-3
    assert 0.1 < math.degrees(palm_tilt(model.frame_pose(q, "palm")[1])) <= 10.0 + 0.06
    assert not model.in_collision(q)


def test_the_palm_stays_level_where_a_level_palm_reaches(
    model: RobotModel, solver: IKSolver
) -> None:
    """Inside the seed's box the cone is not used: 1 cm steps across the box's front keep the
    palm level to 0.01 degree and the fingers at the commanded yaw."""
    arm = _arm(model)
    q, _, _ = _drive(
        arm, solver, model.home(), lambda s: arm.move_to(PalmTarget(0.3, -1.1, 1.1, 0.3), s)
    )
    for _ in range(10):
        q, _, _ = _drive(arm, solver, q, lambda s: arm.step([-0.01, 0.0, 0.0], s))
        rotation = _palm(model, q)[1]
        assert math.degrees(palm_tilt(rotation)) < 0.01
        assert arm.target is not None
        assert palm_yaw(rotation) == pytest.approx(arm.target.yaw, abs=1e-3)
