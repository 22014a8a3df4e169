"""The page by touch alone (CDP multi-touch): every robot control works with a second finger
while one holds the interlock; the interlock button tells the truth (engaged, dropped after a
stall, observer); refusals and notices are sentences; a stale pairing token is named."""

from __future__ import annotations

from collections.abc import Callable

from conftest import Served, Tablet, new_tablet
from playwright.sync_api import Browser
from playwright.sync_api import Error as PlaywrightError

ARM_STEPS = {
    "arm-step-x+": (0, 0.01),
    "arm-step-x-": (0, -0.01),
    "arm-step-y+": (1, 0.01),
    "arm-step-y-": (1, -0.01),
    "arm-step-z+": (2, 0.01),
    "arm-step-z-": (2, -0.01),
}
PLANE_STEPS = {
    "plane-x+": (0, 0.01),
    "plane-x-": (0, -0.01),
    "plane-y+": (1, 0.01),
    "plane-y-": (1, -0.01),
    "plane-z+": (2, 0.01),
    "plane-z-": (2, -0.01),
}


def _home(tablet: Tablet) -> None:
    """Home with the interlock held (pressed again and retried if a loaded machine dropped
    the interlock before the server took the press)."""
    for _ in range(3):
        tablet.tap("arm-home")
        try:
            tablet.wait("s.palm !== null", timeout_ms=10000)
            return
        except PlaywrightError:
            continue
    raise AssertionError("Home never set a palm target")


def _tap_until(tablet: Tablet, testid: str, condition: str) -> None:
    """A tap on an idempotent control (a preset, a synergy button) until ``condition`` (a JS
    expression of the state ``s``) holds, at most three taps: a loaded machine may have
    dropped the interlock before the server took the tap, which then refused it, and the
    next tap presses the interlock again first (``Tablet.tap``)."""
    for _ in range(3):
        tablet.tap(testid)
        try:
            tablet.wait(condition, timeout_ms=10000)
            return
        except PlaywrightError:
            continue
    raise AssertionError(f"{testid} never made {condition} hold")


def _step_plane(tablet: Tablet, testid: str, axis: int, step: float) -> None:
    """A tap on a plane button moves the fingertip goal by ``step`` [m] along ``axis``; the tap
    is repeated (at most twice) only while the goal has not moved at all: a loaded machine
    may have dropped the interlock before the server took the tap, which then refused it."""
    before = tablet.state()["fingertips"][0]["world"][axis]
    moved = f"Math.abs(s.fingertips[0].world[{axis}] - {before + step}) < 1e-9"
    for _ in range(3):
        tablet.tap(testid)
        try:
            tablet.wait(moved, timeout_ms=10000)
            return
        except PlaywrightError:
            assert tablet.state()["fingertips"][0]["world"][axis] == before, testid
    raise AssertionError(f"{testid} never moved the fingertip goal")


def _step_palm(
    tablet: Tablet,
    testid: str,
    moved: Callable[[list[float]], str],
    restore: Callable[[Tablet], None],
) -> None:
    """A tap on a step button until the palm target moved as ``moved(before)`` (a JavaScript
    expression of ``s``) says. A loaded machine may drop the interlock (heartbeats late), which
    drops the palm target (``s.palm`` null): then ``restore`` sets one again and the step is
    tapped again, at most three times."""
    for _ in range(3):
        if tablet.state()["palm"] is None:
            restore(tablet)
        before = tablet.state()["palm"]
        tablet.tap(testid)
        tablet.wait(f"s.palm === null || ({moved(before)})")
        if tablet.state()["palm"] is not None:
            return
    raise AssertionError(f"{testid}: the interlock dropped the palm target three times")


def _palm_off_the_sides(tablet: Tablet) -> None:
    """Home, then steps that take the palm target off the safe box's sides (each moves it
    more than 5 mm; a step from home may be clipped)."""
    _home(tablet)
    for testid in ("arm-step-x+", "arm-step-y+", "arm-step-z-"):
        axis, _ = ARM_STEPS[testid]
        _step_palm(tablet, testid, _moved_5mm(axis), _home)


def _moved_5mm(axis: int) -> Callable[[list[float]], str]:
    """The palm target moved more than 5 mm along ``axis`` from ``before``."""
    return lambda before: f"Math.abs(s.palm[{axis}] - {before[axis]}) > 0.005"


def _moved_by(axis: int, step: float) -> Callable[[list[float]], str]:
    """The palm target moved by ``step`` [m] along ``axis`` from ``before``."""
    return lambda before: f"Math.abs(s.palm[{axis}] - {before[axis] + step}) < 1e-9"


def _screen(tablet: Tablet, mode: str) -> None:
    tablet.tap(f"tab-{mode}", finger=7)
    tablet.wait(f"s.mode === '{mode}'")


def test_arm_screen_by_touch_with_the_interlock_held(tablet: Tablet) -> None:
    """Arm screen, one finger on the interlock: a tap of another finger on Home sends the palm
    target home, and each step button moves it 1 cm along its axis (from a target away from
    the safe box's sides)."""
    _screen(tablet, "arm")
    tablet.hold_interlock()
    _palm_off_the_sides(tablet)
    for testid, (axis, step) in ARM_STEPS.items():
        _step_palm(tablet, testid, _moved_by(axis, step), _palm_off_the_sides)
    assert tablet.finger_holds_interlock()


def test_a_press_that_slides_off_the_button_does_nothing(tablet: Tablet) -> None:
    """A finger that goes down on a step button and slides off it before lifting sends
    nothing: the palm target stays."""
    _screen(tablet, "arm")
    tablet.hold_interlock()
    _home(tablet)
    tablet.page.wait_for_timeout(300)
    tablet.ensure_held()
    before = tablet.state()["palm"]
    x, y = tablet.center("arm-step-x+")
    tablet.down(5, x, y)
    assert "pressed" in (tablet.page.get_by_test_id("arm-step-x+").get_attribute("class") or "")
    tablet.move({5: (x + 300, y + 200)})
    tablet.up(5)
    tablet.page.wait_for_timeout(500)
    assert tablet.state()["palm"] == before


def test_synergy_controls_by_touch_with_the_interlock_held(tablet: Tablet) -> None:
    """Synergy screen, interlock held: 50 sets every amplitude to 50, 0 back to 0, and a
    synergy button selects it (marked) and moves the hand to its posture."""
    _screen(tablet, "synergy_absolute")
    tablet.hold_interlock()
    _tap_until(tablet, "amp-max", "s.amplitudes.every((a) => a === 50)")
    before = tablet.state()["joints"]["target"]
    page = tablet.page
    box = page.locator("[data-testid='synergy-select'] button[data-value='g2']").bounding_box()
    assert box is not None
    for _ in range(3):  # again only if a dropped interlock kept the hand from moving
        tablet.ensure_held()
        tablet.down(5, box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
        tablet.up(5)
        page.wait_for_function(
            "document.querySelector(\"[data-value='g2']\").getAttribute('aria-checked') === 'true'"
        )
        try:
            tablet.page.wait_for_function(
                "(b) => window.mtrc.state.joints.target.some((v, i) => Math.abs(v - b[i]) > 1e-6)",
                arg=before,
                timeout=10000,
            )
            break
        except PlaywrightError:
            continue
    else:
        raise AssertionError("selecting g2 never moved the hand")
    _tap_until(tablet, "amp-zero", "s.amplitudes.every((a) => a === 0)")
    assert tablet.finger_holds_interlock()


def test_fingertip_plane_buttons_by_touch(tablet: Tablet) -> None:
    """Fingertip screen: a finger on the touch area is a fingertip goal; with the interlock
    held, each plane button moves that goal 1 cm along its axis."""
    _screen(tablet, "fingertips")
    tablet.hold_interlock()
    x0, y0 = tablet.origin("touchpad")
    tablet.down(1, x0 + 300, y0 + 300)
    tablet.wait("s.fingertips.length === 1")
    for testid, (axis, step) in PLANE_STEPS.items():
        _step_plane(tablet, testid, axis, step)
    tablet.up(1)


def _hold_jog(tablet: Tablet, testid: str, index: int, sign: int) -> None:
    """Holding a jog button moves the joint's target by more than 0.01 rad in its direction;
    the hold is repeated (at most twice, from where the target then is) when it did not: a
    loaded machine may have dropped the interlock before or during the press."""
    for _ in range(3):
        tablet.ensure_held()
        start = tablet.state()["joints"]["target"][index]
        x, y = tablet.center(testid)
        tablet.down(5, x, y)
        try:
            tablet.wait(f"({sign}) * (s.joints.target[{index}] - {start}) > 0.01", 10000)
            tablet.up(5)
            return
        except PlaywrightError:
            tablet.up(5)
    raise AssertionError(f"{testid} never moved the joint")


def test_axes_screen_by_touch_with_the_interlock_held(tablet: Tablet) -> None:
    """Axes screen, interlock held: holding + moves a joint's target up, - down; Stop holds
    it; All Zero asks first, Cancel changes nothing, and Yes sends every target to 0."""
    page = tablet.page
    _screen(tablet, "axes")
    tablet.hold_interlock()
    joint = "lwr_arm_1_joint"
    index = tablet.state()["joints"]["names"].index(joint)
    for sign, testid in ((1, f"axis-{joint}-plus"), (-1, f"axis-{joint}-minus")):
        _hold_jog(tablet, testid, index, sign)
    tablet.tap("stop")
    tablet.page.wait_for_timeout(300)
    tablet.tap("all-zero")
    assert page.get_by_test_id("all-zero-confirm").is_visible()
    targets = tablet.state()["joints"]["target"]
    tablet.tap("all-zero-cancel")
    assert not page.get_by_test_id("all-zero-confirm").is_visible()
    page.wait_for_timeout(300)
    assert tablet.state()["joints"]["target"] == targets
    tablet.tap_until(
        ["all-zero", "all-zero-confirm"], "(i) => window.mtrc.state.joints.target[i] === 0", index
    )
    assert tablet.finger_holds_interlock()


def test_robot_commands_without_the_interlock_are_refused_in_words(tablet: Tablet) -> None:
    """Without the interlock, a step press moves nothing and the message says why and what
    to do, and goes once the interlock is held; a pinch is followed but not applied, and the
    read-out and message say so; once the interlock is held, that message, no longer true,
    goes too."""
    _screen(tablet, "arm")
    tablet.tap("arm-home")
    text = tablet.wait_message("interlock is off")
    assert "round button" in text
    assert tablet.state()["palm"] is None
    tablet.hold_interlock()  # the refusal's cause was the interlock: its message goes
    assert "interlock is off" not in tablet.message()
    tablet.up(0)
    tablet.wait_interlock("off")
    _screen(tablet, "synergy_absolute")
    x0, y0 = tablet.origin("touchpad")
    tablet.down(1, x0 + 300, y0 + 380)
    tablet.down(2, x0 + 480, y0 + 400)
    tablet.page.wait_for_timeout(400)
    for k in range(1, 8):
        tablet.move({1: (x0 + 300 - 15 * k, y0 + 380), 2: (x0 + 480 + 15 * k, y0 + 400)})
        tablet.page.wait_for_timeout(40)
    tablet.wait_message("does not follow your fingers")
    assert "not applied" in tablet.page.get_by_test_id("amplitudes").inner_text()
    tablet.hold_interlock()  # returns once the page shows it engaged, in the same state frame
    assert "interlock is off" not in tablet.message()
    assert "not applied" not in tablet.page.get_by_test_id("amplitudes").inner_text()
    tablet.up_all()


def test_a_palm_target_clipped_to_the_safe_box_is_said(tablet: Tablet) -> None:
    """Home is on the safe box's top and near sides: a step up from there stays at the top,
    and the message names the side."""
    _screen(tablet, "arm")
    tablet.hold_interlock()
    _home(tablet)
    home = tablet.state()["palm"]
    tablet.tap_until(
        ["arm-step-z+"], "() => document.querySelector('#message').textContent.includes('safe box')"
    )
    text = tablet.message()
    assert "top" in text
    assert tablet.state()["palm"] == home


def test_the_interlock_shows_dropped_after_a_stall(tablet: Tablet) -> None:
    """The button shows engaged only while the server's interlock is on: a 400 ms stall of
    the page's main thread stops the heartbeats, the server drops the interlock, and the
    button (still pressed) shows dropped and says to press again; lifting shows off, a new
    press engaged."""
    page = tablet.page
    interlock = page.get_by_test_id("interlock")
    assert interlock.get_attribute("data-state") == "off"
    tablet.hold_interlock()
    tablet.cdp.send(
        "Runtime.evaluate",
        {"expression": "{ const end = performance.now() + 400; while (performance.now() < end); }"},
    )
    tablet.wait_interlock("dropped")
    assert not tablet.state()["interlock"]
    assert "press again" in interlock.inner_text()
    assert "press again" in tablet.message()
    assert "dropped" in page.get_by_test_id("status-interlock").inner_text()
    tablet.screenshot("interlock_dropped")
    tablet.up(0)
    tablet.wait_interlock("off")
    tablet.hold_interlock()


def test_an_observer_sees_a_disabled_interlock_and_can_ask_for_control(
    tablet: Tablet, served: Served, browser: Browser
) -> None:
    """A second page is an observer: its interlock is disabled and says it only watches, its
    status says so, a press on a robot control tells it to take control; its Take control
    is refused in plain words while the first page drives, and granted once it gives up."""
    observer = new_tablet(browser, served.page_url)
    try:
        observer.page.wait_for_function("window.mtrc.state && window.mtrc.role === 'observer'")
        interlock = observer.page.get_by_test_id("interlock")
        observer.wait_interlock("observer")
        assert interlock.is_disabled()
        assert "watching" in interlock.inner_text()
        assert "watching" in observer.page.get_by_test_id("status-role").inner_text()
        tablet.hold_interlock()  # the controller holds it: the observer's stays disabled
        observer.page.wait_for_function("window.mtrc.state.interlock")
        assert interlock.get_attribute("data-state") == "observer"
        observer.tap("amp-max")
        observer.wait_message("only watches")
        observer.tap("control")
        text = observer.wait_message("another page is driving")
        assert "lease" not in text and "controller" not in text
        observer.screenshot("observer")
        tablet.up(0)
        tablet.tap("control")  # the first page gives up
        tablet.page.wait_for_function("window.mtrc.role === 'observer'")
        observer.tap("control")
        observer.page.wait_for_function("window.mtrc.role === 'controller'")
        observer.wait_interlock("off")
        observer.tap("control")
        observer.page.wait_for_function("window.mtrc.role === 'observer'")
    finally:
        observer.page.context.close()
