"""Direct fingertip mapping: fingers become thtip, fftip, mftip, rftip, lftip in touch-down
order, the seed's lift rules hold, screen millimetres land on the plane b + t e1 + s e2, the plane
never moves so far that the palm must leave the safe box, and the IK puts the robot's fingertips
on the fingers with the palm down."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mtrc.config import Settings, load_settings
from mtrc.control.fingertips import BASE_XY, FINGERTIP_TOLERANCE, FingertipControl, plane_bounds
from mtrc.control.goal_tracker import IKAnswer, RobotState
from mtrc.control.mapping import SEED_SCREEN, Screen
from mtrc.control.palm_yaw import palm_tilt
from mtrc.kinematics.model import RobotModel
from mtrc.kinematics.solver import IKSolver
from mtrc.names import FINGERTIP_LINKS
from mtrc.touch.protocol import PointerEvent

IPAD = Screen(1024.0, 768.0, 132 / 25.4)


@pytest.fixture(scope="module")
def settings() -> Settings:
    return load_settings()


def _control(model: RobotModel, settings: Settings, screen: Screen = IPAD) -> FingertipControl:
    return FingertipControl(
        model, settings.fingertips, settings.arm, settings.gesture, screen=screen
    )


def _ev(pointer: int, phase: str, x: float = 0.0, y: float = 0.0) -> PointerEvent:
    return PointerEvent(id=pointer, phase=phase, x=x, y=y)  # type: ignore[arg-type]


def _mm(screen: Screen, x_mm: float, y_mm: float) -> tuple[float, float]:
    return (x_mm * screen.px_per_mm, y_mm * screen.px_per_mm)


def test_screen_millimetres_map_onto_the_plane(model: RobotModel, settings: Settings) -> None:
    """The screen's top-left corner is b = (0.1, -1.1, z0); 10 mm to the right is 1 cm towards
    world -x (e1), 10 mm down is 1 cm towards world +y (e2), whatever the pixel density."""
    for screen in (IPAD, SEED_SCREEN):
        control = _control(model, settings, screen)
        z0 = settings.fingertips.plane_z
        assert control.base == (BASE_XY[0], BASE_XY[1], z0)
        assert control.world(0.0, 0.0) == control.base
        x, y = _mm(screen, 10.0, 20.0)
        assert control.world(x, y) == pytest.approx((0.09, -1.08, z0), abs=1e-12)


def test_the_default_plane_keeps_the_palm_in_the_safe_box(settings: Settings) -> None:
    """z0 lies where a palm 0..6 cm above the fingertips stays inside the box's z range, and
    the default plane base is inside the bounds that keep the palm in the box."""
    box = settings.arm.safe_box
    z0 = settings.fingertips.plane_z
    assert box[2][0] <= z0 and z0 + 0.06 <= box[2][1]
    low, high = plane_bounds(box, IPAD)
    base = (BASE_XY[0], BASE_XY[1], z0)
    assert all(lo <= b <= hi for lo, b, hi in zip(low, base, high, strict=True))


def test_fingers_take_the_links_in_touch_down_order_up_to_five(
    model: RobotModel, settings: Settings
) -> None:
    """The first finger down is the thumb, then first, middle, ring and little finger; a sixth
    finger is ignored."""
    control = _control(model, settings)
    for i in range(6):
        control.feed([_ev(10 + i, "down", *_mm(IPAD, 20.0 + 25.0 * i, 60.0))])
    assert [tip.link for tip in control.tips] == list(FINGERTIP_LINKS)
    assert [tip.pointer for tip in control.tips] == [10, 11, 12, 13, 14]


def test_lift_rules_of_the_seed(model: RobotModel, settings: Settings) -> None:
    """A lifted finger with a later finger still down is kept (not present, same goal); the
    last present finger's lift removes it together with the not-present ones after it (seed
    5.2.2); once no finger is down, nothing is left (not even a not-present thumb)."""
    control = _control(model, settings)
    control.feed([_ev(1, "down", 100, 400), _ev(2, "down", 200, 150), _ev(3, "down", 300, 130)])
    before = control.records()
    assert control.feed([_ev(2, "up")]) is False  # kept: the goals do not change
    records = control.records()
    assert [r["present"] for r in records] == [True, False, True]
    assert records[1]["world"] == before[1]["world"] and records[1]["pointer"] is None
    assert control.feed([_ev(3, "up")]) is True  # the last present one: removed
    assert [(t.link, t.present) for t in control.tips] == [("thtip", True), ("fftip", False)]
    assert control.feed([_ev(1, "up")]) is True  # the last present: it and fftip after it go
    assert control.tips == []
    control.feed([_ev(4, "down", 100, 400), _ev(5, "down", 200, 150)])
    control.feed([_ev(4, "up")])
    assert [(t.link, t.present) for t in control.tips] == [("thtip", False), ("fftip", True)]
    assert control.feed([_ev(5, "up")]) is True  # no finger left on the screen: all go
    assert control.tips == []


def test_a_finger_put_back_near_a_lifted_fingertip_takes_it_over(
    model: RobotModel, settings: Settings
) -> None:
    """Within 15 mm of a not-present fingertip a new finger re-registers it (present again,
    moved to the new touch); farther away it takes the next free link."""
    control = _control(model, settings)
    control.feed([_ev(1, "down", 100, 400), _ev(2, "down", 200, 150)])
    control.feed([_ev(1, "up")])
    near = (100 + 10 * IPAD.px_per_mm, 400.0)
    assert control.feed([_ev(7, "down", *near)]) is True
    thumb = control.tips[0]
    assert (thumb.link, thumb.pointer, thumb.present, thumb.screen) == ("thtip", 7, True, near)
    control.feed([_ev(7, "up")])
    far = (100 + 40 * IPAD.px_per_mm, 400.0)
    control.feed([_ev(8, "down", *far)])
    assert [(t.link, t.present) for t in control.tips] == [
        ("thtip", False),
        ("fftip", True),
        ("mftip", True),
    ]


def test_sub_millimetre_jitter_moves_nothing(model: RobotModel, settings: Settings) -> None:
    """A finger's movement below the 1 mm deadband changes no goal; a larger one does."""
    control = _control(model, settings)
    control.feed([_ev(1, "down", 300, 300)])
    assert control.feed([_ev(1, "move", 300 + 0.5 * IPAD.px_per_mm, 300)]) is False
    assert control.goals()[0][1] == control.world(300, 300)
    assert control.feed([_ev(1, "move", 300 + 2.0 * IPAD.px_per_mm, 300)]) is True


def test_plane_moves_are_clipped_to_keep_the_palm_in_the_box(
    model: RobotModel, settings: Settings
) -> None:
    """``move_plane`` shifts every goal by the offset; an offset that would take the palm out of
    the box stops at the bound, and a new screen geometry clips the plane again."""
    control = _control(model, settings)
    control.feed([_ev(1, "down", 300, 300)])
    before = np.array(control.goals()[0][1])
    assert control.move_plane([0.01, -0.02, 0.01]) is True
    assert np.array(control.goals()[0][1]) - before == pytest.approx([0.01, -0.02, 0.01])
    control.move_plane([0.0, 1.0, 1.0])
    low, high = plane_bounds(settings.arm.safe_box, IPAD)
    assert control.base[1] == pytest.approx(high[1]) and control.base[2] == pytest.approx(high[2])
    assert control.move_plane([0.0, 0.1, 0.0]) is False  # already at the bound
    wide = Screen(3000.0, 2000.0, 5.0)
    control.set_screen(wide)
    low, high = plane_bounds(settings.arm.safe_box, wide)
    assert all(lo <= b <= hi for lo, b, hi in zip(low, control.base, high, strict=True))


def test_every_request_has_a_palm_down_goal_and_minimal_displacement(
    model: RobotModel, settings: Settings
) -> None:
    """Each fingertip request names every fingertip in use, a palm orientation goal that
    points the palm down, a minimal-displacement goal, collision avoidance, all joints free."""
    control = _control(model, settings)
    control.feed([_ev(1, "down", 200, 400), _ev(2, "down", 260, 150)])
    q = model.home()
    job = control.new_goal(RobotState(q.copy(), q.copy(), True))
    assert job is not None
    request = job.request
    assert [g.link for g in request.position_goals] == ["thtip", "fftip"]
    assert request.joints is None and request.avoid_collisions and request.approximate
    assert request.minimal_displacement is not None
    (orientation,) = request.orientation_goals
    import pinocchio as pin

    x, y, z, w = orientation.orientation
    assert palm_tilt(pin.Quaternion(w, x, y, z).toRotationMatrix()) == pytest.approx(0, abs=1e-9)


@pytest.mark.parametrize(
    "layout_mm",
    [
        [(30.0, 90.0)],
        [(45.0, 85.0), (60.0, 30.0)],
        [(40.0, 100.0), (60.0, 30.0), (80.0, 25.0)],
        [(30.0, 100.0), (55.0, 35.0), (75.0, 28.0), (95.0, 32.0), (112.0, 45.0)],
    ],
    ids=["1", "2", "3", "5"],
)
def test_fingertips_reach_their_goals_palm_down_inside_the_box(
    model: RobotModel, settings: Settings, layout_mm: list[tuple[float, float]]
) -> None:
    """From home, one to five fingers resting on the screen are reached by the robot's
    fingertips within the solver's tolerance (3 mm), the palm within 10 degrees of down and
    inside the safe box, each accepted answer within 15 degrees of the arm's previous joints."""
    solver = IKSolver(model)
    control = _control(model, settings, SEED_SCREEN)
    control.feed(
        [_ev(i + 1, "down", *_mm(SEED_SCREEN, x, y)) for i, (x, y) in enumerate(layout_mm)]
    )
    q = model.home()
    state = RobotState(q.copy(), q.copy(), True)
    job = control.new_goal(state)
    for _ in range(100):
        if job is None:
            job = control.poll(state)
            if job is None:
                break
        decision = control.judge(
            IKAnswer(job, solver.solve(job.request, job.retry, job.limits)), state
        )
        if decision.targets is not None:
            new = model.q_from_dict(decision.targets)
            assert np.max(np.abs(new[:7] - q[:7])) <= math.radians(15.0) + 1e-12
            q = new
            state = RobotState(q.copy(), q.copy(), True)
        job = decision.job
    for link, goal in control.goals():
        distance = np.linalg.norm(model.frame_pose(q, link)[0] - np.array(goal))
        assert distance <= FINGERTIP_TOLERANCE.position + 1e-9
    position, rotation = model.frame_pose(q, "palm")
    assert math.degrees(palm_tilt(rotation)) < 10.0
    for value, (low, high) in zip(position, settings.arm.safe_box, strict=True):
        assert low <= value <= high
    assert not model.in_collision(q)
