"""Every non-movement has a sentence: IK codes in ``state.ik.detail``, and ``state.notice`` for
targets kept in the safe box and gestures not applied (the interlock off, a braking stop)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from test_runtime import HELLO, Page

from mtrc.control.goal_tracker import REJECTED_CHECK, REJECTED_JUMP
from mtrc.kinematics.model import RobotModel
from mtrc.server.notices import Notices, clip_detail, ik_detail
from mtrc.touch.server_messages import State


@pytest.fixture
def page(model: RobotModel) -> Iterator[Page]:
    p = Page(model)
    p.send("hello", **{k: v for k, v in HELLO.items() if k != "type"})
    p.at(0.3)  # initialised
    yield p
    p.runtime.close()


@pytest.mark.parametrize("owner", ["arm", "fingertips"])
@pytest.mark.parametrize("code", [1, 2, 3, REJECTED_JUMP, REJECTED_CHECK])
def test_every_ik_failure_code_has_a_sentence_without_jargon(owner: str, code: int) -> None:
    """Each failure code gives a sentence saying what stays and what to do, with no code
    number or field name in it; success has none."""
    text = ik_detail(code, owner)
    assert text is not None and len(text) > 40
    for jargon in ("error_code", "ik.", "IK", str(code) + " "):
        assert jargon not in text
    assert ("arm" in text) if owner == "arm" else ("hand" in text)
    assert ik_detail(0, owner) is None


def test_clip_detail_names_the_sides() -> None:
    """A target kept inside the box names each clipped side and its bound; none unclipped."""
    box = [[-0.2, 0.4], [-1.2, -0.8], [1.05, 1.17]]
    text = clip_detail([0.5, -1.0, 1.0], [0.4, -1.0, 1.05], box, "the palm target")
    assert text is not None
    assert "right (x = 40.0 cm)" in text and "bottom (z = 105.0 cm)" in text
    assert "near" not in text and "far" not in text
    assert clip_detail([0.1, -1.0, 1.1], [0.1, -1.0, 1.1], box, "the palm target") is None


def test_notices_count_each_and_a_run_once() -> None:
    """``n`` counts posts; a repeated sentence of a continuous source counts once per run."""
    notices = Notices()
    assert notices.record() is None
    notices.post("a", repeat=False)
    notices.post("a", repeat=False)
    assert notices.record() == {"n": 1, "detail": "a", "cause": "safe_box"}
    notices.end_run()
    notices.post("a", repeat=False)
    notices.post("b")
    notices.post("b")
    assert notices.record() == {"n": 4, "detail": "b", "cause": "safe_box"}


def test_a_step_beyond_the_safe_box_is_a_notice(page: Page) -> None:
    """Home is on the box's top: a step up keeps the target there and the state's notice says
    which side stopped it; the state stays a valid ``State``."""
    page.send("mode", mode="arm")
    page.engage()
    page.send("arm", home=True)
    page.wait(0.2)
    before = page.runtime.state()["notice"]
    page.send("arm", step=[0.0, 0.0, 0.01])
    state = page.runtime.state()
    assert state["notice"] is not None and state["notice"] != before
    assert "top" in state["notice"]["detail"] and "safe box" in state["notice"]["detail"]
    assert state["notice"]["cause"] == "safe_box"
    State.model_validate({**state, "role": "controller", "ack_t": None})


def test_a_pinch_with_the_interlock_off_is_a_notice_once(page: Page) -> None:
    """Gestures followed with the interlock off give one 'not applied' notice per run, and
    another after the interlock was engaged in between."""
    page.send("mode", mode="synergy_absolute")
    page.pointers((1, "down", 800.0, 700.0), (2, "down", 1100.0, 720.0))
    page.wait(0.4, beat=False)
    for k in range(1, 6):
        page.pointers((1, "move", 800.0 - 20 * k, 700.0), (2, "move", 1100.0 + 20 * k, 720.0))
    notice = page.runtime.state()["notice"]
    assert notice is not None and "interlock is off" in notice["detail"]
    assert notice["cause"] == "interlock_off"
    for k in range(6, 10):
        page.pointers((1, "move", 800.0 - 20 * k, 700.0), (2, "move", 1100.0 + 20 * k, 720.0))
    assert page.runtime.state()["notice"]["n"] == notice["n"]
    page.engage()
    page.send("interlock", engaged=False)
    page.pointers((1, "move", 500.0, 700.0), (2, "move", 1400.0, 720.0))
    assert page.runtime.state()["notice"]["n"] == notice["n"] + 1


def test_a_pinch_while_the_robot_brakes_says_it_brakes(page: Page) -> None:
    """With the interlock held, a speed-scale drop below a moving joint's speed brakes the
    robot; a pinch during the braking is not applied and the notice says the robot is braking
    (not that the interlock is off), and the hand's targets stay where the brake puts them."""
    page.send("mode", mode="synergy_absolute")
    page.engage()
    page.pointers((1, "down", 800.0, 700.0), (2, "down", 1100.0, 720.0))
    page.send("axis", joint="LFJ4", velocity=10.0)
    page.wait(0.4)
    page.send("speed_scale", value=0.1)
    assert page.runtime.axes.braking
    before = page.joints()
    for k in range(1, 6):
        page.pointers((1, "move", 800.0 - 20 * k, 700.0), (2, "move", 1100.0 + 20 * k, 720.0))
    assert page.runtime.axes.braking, "the pinch came while the robot was still braking"
    notice = page.runtime.state()["notice"]
    assert notice is not None and "braking" in notice["detail"]
    assert "interlock is off" not in notice["detail"] and notice["cause"] == "braking"
    assert page.joints() == before
