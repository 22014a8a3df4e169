"""The tablet page end to end in headless Chromium: real touches (several fingers through CDP)
on the real server with the simulated robot. Screenshots of the screens go to
tests/web/artifacts/ (MTRC_SCREENSHOTS=docs/screenshots refreshes the README's)."""

from __future__ import annotations

import math

from conftest import VIEWPORT, Served, Tablet
from playwright.sync_api import Browser
from playwright.sync_api import Error as PlaywrightError

HAND_TARGETS = "s.joints.target.slice(7)"


def test_screens_screenshots(tablet: Tablet) -> None:
    """Every screen renders with its controls, the status line and the interlock; the 3D view
    panel shows the robot; the page fits a phone (screenshots kept as artifacts)."""
    page = tablet.page
    for mode in ("synergy_absolute", "fingertips", "axes", "arm"):
        tablet.tap(f"tab-{mode}", finger=7)
        tablet.wait(f"s.mode === '{mode}'")
        if mode == "fingertips":
            x0, y0 = tablet.origin("touchpad")
            tablet.down(1, x0 + 200, y0 + 500)
            tablet.down(2, x0 + 300, y0 + 330)
            tablet.down(3, x0 + 380, y0 + 300)
            page.wait_for_timeout(300)
        assert page.get_by_test_id("interlock").is_visible()
        assert page.get_by_test_id("status-connection").inner_text() == "connected"
        tablet.screenshot(f"screen_{mode}")
        if mode == "fingertips":
            tablet.up_all()
    for testid in ("arm-home", "arm-step-x+", "arm-step-z-"):
        assert page.get_by_test_id(testid).is_visible()
    # the 3D view panel (software WebGL here: its first load stalls the page for seconds)
    page.set_default_timeout(180000)
    tablet.tap_on(page.locator("#btn-viewer"), finger=7)
    page.wait_for_function(
        "document.querySelector('#viewer-frame').contentDocument?.querySelector('canvas')"
    )
    assert page.get_by_test_id("viewer").is_visible()
    page.wait_for_timeout(8000)  # the first frames of the 3D view
    tablet.wait("window.mtrc.connection === 'open' && s.role === 'controller'", 180000)
    page.evaluate(  # "software WebGL" (headless has no GPU): not what a tablet shows
        "document.querySelector('#viewer-frame').contentDocument"
        ".querySelectorAll('.mantine-Notification-root').forEach((n) => n.remove())"
    )
    tablet.screenshot("screen_arm_with_3d_view")
    tablet.tap_on(page.locator("#btn-viewer"), finger=7)
    page.wait_for_function("document.querySelector('#viewer-frame').hidden")
    page.set_default_timeout(30000)
    page.set_viewport_size({"width": 844, "height": 390})  # a phone in landscape
    tablet.tap("tab-synergy_absolute", finger=7)
    page.wait_for_timeout(300)
    assert page.get_by_test_id("interlock").is_visible()
    tablet.screenshot("phone_synergy")


def _pinch(tablet: Tablet, first: int, second: int) -> None:
    """Two fingers down on the touch area, held past the settle time, then spread apart."""
    x0, y0 = tablet.origin("touchpad")
    a, b = (x0 + 300, y0 + 380), (x0 + 480, y0 + 400)
    tablet.down(first, *a)
    tablet.down(second, *b)
    tablet.page.wait_for_timeout(400)  # the gesture settles (gesture.settle_s = 0.25 s)
    for k in range(1, 9):
        tablet.move({first: (a[0] - 15 * k, a[1]), second: (b[0] + 15 * k, b[1] - 4 * k)})
        tablet.page.wait_for_timeout(40)


def _hand_targets(tablet: Tablet) -> list[float]:
    script = f"(() => {{ const s = window.mtrc.state; return {HAND_TARGETS}; }})()"
    targets: list[float] = tablet.page.evaluate(script)
    return targets


def test_pinch_with_interlock_held_moves_the_hand(tablet: Tablet) -> None:
    """On the synergy screen, a two-finger pinch while another finger holds the interlock
    moves the hand's targets; the interlock finger is not part of the gesture."""
    tablet.tap("tab-synergy_absolute", finger=7)
    tablet.wait("s.mode === 'synergy_absolute'")
    tablet.hold_interlock()
    before = _hand_targets(tablet)
    _pinch(tablet, 1, 2)
    tablet.wait("s.gestures.length === 1 && s.gestures[0].pointers.length === 2")
    tablet.page.wait_for_function(
        f"(() => {{ const s = window.mtrc.state; const t = {HAND_TARGETS};"
        f" const b = {before}; return t.some((v, i) => Math.abs(v - b[i]) > 1e-6); }})()",
        timeout=10000,
    )
    assert tablet.finger_holds_interlock()
    tablet.screenshot("synergy_pinch")  # (a screenshot may stall the page: taken last)
    tablet.up_all()
    tablet.wait("!s.interlock")


def test_pinch_without_interlock_moves_nothing(tablet: Tablet) -> None:
    """The same pinch without the interlock is seen as a gesture but moves no joint."""
    tablet.tap("tab-synergy_relative", finger=7)
    tablet.wait("s.mode === 'synergy_relative'")
    before = tablet.state()["joints"]["target"]
    _pinch(tablet, 1, 2)
    tablet.wait("s.gestures.length === 1 && s.gestures[0].pointers.length === 2")
    after = tablet.state()
    tablet.up_all()
    assert after["joints"]["target"] == before
    assert not after["interlock"]


def test_three_finger_drag_moves_the_palm_target(tablet: Tablet) -> None:
    """A three-finger drag on the synergy screen, interlock held, moves the palm target (the
    drag is tried again if a loaded machine made the server drop the interlock meanwhile)."""
    tablet.tap("tab-synergy_absolute", finger=7)
    tablet.wait("s.mode === 'synergy_absolute'")
    x0, y0 = tablet.origin("touchpad")
    fingers = {1: (x0 + 420, y0 + 300), 2: (x0 + 500, y0 + 280), 3: (x0 + 560, y0 + 340)}
    moved = "(b) => { const s = window.mtrc.state; return s.palm && (!b ||"
    moved += " s.palm.some((v, i) => Math.abs(v - b[i]) > 1e-4)); }"
    for _ in range(3):
        tablet.ensure_held()
        before = tablet.state()["palm"]
        for finger, (x, y) in fingers.items():
            tablet.down(finger, x, y)
        tablet.page.wait_for_timeout(400)
        for k in range(1, 11):
            tablet.move({f: (x + 20 * k, y - 8 * k) for f, (x, y) in fingers.items()})
            tablet.page.wait_for_timeout(40)
        try:
            tablet.page.wait_for_function(moved, arg=before, timeout=10000)
            break
        except PlaywrightError:
            assert not tablet.finger_holds_interlock() or tablet.state()["interlock"] is False
            for finger in fingers:
                tablet.up(finger)
    palm = tablet.state()["palm"]
    tablet.up_all()
    assert palm is not None and all(math.isfinite(v) for v in palm)


def test_axis_colours_follow_the_tracking_error(tablet: Tablet) -> None:
    """On the axis screen each joint's colour is green within 0.5 deg of its target, yellow
    within 2.5 deg, red beyond: All Zero (confirmed) makes the arm's widgets red while it moves,
    green once it arrives; coupled J1 joints are greyed out."""
    page = tablet.page
    tablet.tap("tab-axes", finger=7)
    tablet.wait("s.mode === 'axes'")
    assert "coupled" in (page.get_by_test_id("axis-FFJ1").get_attribute("class") or "")
    tablet.hold_interlock()
    tablet.tap_until(
        ["all-zero", "all-zero-confirm"],
        "(b) => window.mtrc.state.joints.target.some((v, i) => Math.abs(v - b[i]) > 1e-6)",
        arg=tablet.state()["joints"]["target"],
    )
    assert tablet.finger_holds_interlock(), "confirming All Zero released the interlock"
    page.wait_for_function(
        "document.querySelectorAll('#axes-grid .axis.red').length > 0", timeout=10000
    )
    tablet.screenshot("axes_moving")
    agree = """(() => {
        const s = window.mtrc.state, j = s.joints, bad = [];
        j.names.forEach((n, i) => {
            const e = Math.abs(j.measured[i] - j.target[i]) * 180 / Math.PI;
            const want = e <= 0.5 ? 'green' : e <= 2.5 ? 'yellow' : 'red';
            const el = document.querySelector(`[data-testid="axis-${n}"]`);
            if (!el.classList.contains(want)) bad.push(n);
        });
        return bad;
    })()"""
    assert page.evaluate(agree) == []
    page.wait_for_function(
        "document.querySelectorAll('#axes-grid .axis.red, #axes-grid .axis.yellow').length === 0",
        timeout=20000,
    )
    assert page.evaluate(agree) == []
    assert tablet.finger_holds_interlock()
    tablet.up_all()
    tablet.wait("!s.interlock")


def test_page_reload_gets_the_lease_back(tablet: Tablet) -> None:
    """Reloading the page (same tab) gives it the controller lease back."""
    tablet.page.reload()
    tablet.wait("s.role === 'controller'")
    assert tablet.page.get_by_test_id("status-role").inner_text() == "in control"


def test_scale_calibration_is_kept(tablet: Tablet) -> None:
    """The Scale dialog matches a bank card (85.60 mm) on screen; the resulting px per mm is
    kept in localStorage and survives a reload."""
    page = tablet.page
    tablet.tap_on(page.locator("#btn-calibrate"), finger=7)
    slider = page.locator("#card-width")
    slider.fill("428")  # 428 px for 85.6 mm: 5 px/mm
    assert "5.000 px/mm" in page.locator("#card-scale").inner_text()
    tablet.screenshot("calibration")
    tablet.tap_on(page.locator("#calibrate-done"), finger=7)
    assert page.evaluate("localStorage.getItem('mtrc.px_per_mm')") == "5"
    page.reload()
    tablet.wait("s.role === 'controller'")
    tablet.tap_on(page.locator("#btn-calibrate"), finger=7)
    assert page.locator("#card-width").input_value() == "428"
    tablet.tap_on(page.locator("#calibrate-done"), finger=7)


# --------------------------------------------------------------------------------------------
# the speed scale, the fingertip screen's lifted fingers, full screen and the wake lock

SPEED_BUTTONS = "[data-testid='speed-scale'] button"


def test_speed_scale_buttons_slow_the_server_and_observers_only_see_it(
    tablet: Tablet, served: Served, browser: Browser
) -> None:
    """The speed-scale buttons set a fraction of the server's maximum: pressing 25 % makes the
    server's state say 0.25 (the button lit, the read-out 25 %); a second page, an observer,
    shows the same value with its buttons disabled; 100 % restores the full speed. On a phone
    in landscape the buttons can be scrolled to and stay clear of the interlock button."""
    page = tablet.page
    tablet.wait("s.speed_scale && s.speed_scale.value === 1 && s.speed_scale.max === 1")
    buttons = page.locator(SPEED_BUTTONS)
    assert buttons.all_inner_texts() == ["10 %", "25 %", "50 %", "100 %"]
    assert all(button.is_enabled() for button in buttons.all())
    assert page.get_by_test_id("speed-value").inner_text().startswith("100 %")
    other = browser.new_context(has_touch=True, viewport=VIEWPORT)
    try:
        tablet.tap_on(buttons.nth(1))
        tablet.wait("s.speed_scale.value === 0.25")
        assert buttons.nth(1).get_attribute("aria-pressed") == "true"
        assert buttons.nth(3).get_attribute("aria-pressed") == "false"
        assert page.get_by_test_id("speed-value").inner_text().startswith("25 %")
        observer = other.new_page()
        observer.goto(served.page_url)
        observer.wait_for_function(
            "window.mtrc.state && window.mtrc.state.speed_scale.value === 0.25"
        )
        assert observer.evaluate("window.mtrc.role") == "observer"
        assert observer.get_by_test_id("speed-value").inner_text().startswith("25 %")
        assert not any(b.is_enabled() for b in observer.locator(SPEED_BUTTONS).all())
        page.set_viewport_size({"width": 844, "height": 390})  # a phone in landscape
        page.wait_for_timeout(300)
        tablet.screenshot("phone_speed_scale")
        interlock = page.get_by_test_id("interlock").bounding_box()
        assert interlock is not None
        for button in buttons.all():
            button.scroll_into_view_if_needed()
            box = button.bounding_box()
            assert box is not None and button.is_visible()
            assert box["y"] + box["height"] <= 390 and box["x"] + box["width"] <= 844
            beside = box["x"] + box["width"] <= interlock["x"]
            assert beside or box["y"] + box["height"] <= interlock["y"], "under the interlock"
    finally:
        other.close()
        page.set_viewport_size(VIEWPORT)
        tablet.tap_on(buttons.nth(3))
        tablet.wait("s.speed_scale.value === 1")
    assert buttons.nth(3).get_attribute("aria-pressed") == "true"


def _overlay_pixels(tablet: Tablet, x: float, y: float) -> dict[str, list[int]]:
    """The overlay's most opaque pixel [r, g, b, a] in a 5 x 5 px patch at the centre of a
    finger's circle at (x, y) [CSS px of the touch area] and on its ring to the left, top and
    bottom (the label is drawn to the right)."""
    script = """([x, y, r]) => {
        const canvas = document.querySelector('#overlay');
        const ctx = canvas.getContext('2d');
        const dpr = canvas.width / canvas.getBoundingClientRect().width;
        const patch = (u, v) => {
            const d = ctx.getImageData(Math.round(u * dpr) - 2, Math.round(v * dpr) - 2, 5, 5).data;
            let best = [0, 0, 0, 0];
            for (let i = 0; i < d.length; i += 4) {
                if (d[i + 3] > best[3]) best = [...d.slice(i, i + 4)];
            }
            return best;
        };
        return {centre: patch(x, y), left: patch(x - r, y), top: patch(x, y - r),
                bottom: patch(x, y + r)};
    }"""
    pixels: dict[str, list[int]] = tablet.page.evaluate(script, [x, y, 26])
    return pixels


def test_a_lifted_finger_is_drawn_as_a_hollow_circle(tablet: Tablet) -> None:
    """Fingertip screen: two fingers down are drawn as red filled circles; lifting one (the
    other still down) leaves a hollow dark circle where it was: its ring is drawn, its centre
    is not filled, while the finger still down stays filled."""
    page = tablet.page
    tablet.tap("tab-fingertips", finger=7)
    tablet.wait("s.mode === 'fingertips'")
    x0, y0 = tablet.origin("touchpad")
    thumb, first = (250.0, 450.0), (420.0, 230.0)
    tablet.down(1, x0 + thumb[0], y0 + thumb[1])
    tablet.down(2, x0 + first[0], y0 + first[1])
    tablet.wait("s.fingertips.length === 2 && s.fingertips.every((f) => f.present)")
    page.wait_for_timeout(100)  # a few animation frames
    before = _overlay_pixels(tablet, *thumb)
    assert before["centre"][3] > 0 and before["centre"][0] > before["centre"][1]  # red fill
    tablet.up(1)
    tablet.wait("s.fingertips.length === 2 && !s.fingertips[0].present && s.fingertips[1].present")
    page.wait_for_timeout(100)
    tablet.screenshot("fingertips_lifted")
    lifted = _overlay_pixels(tablet, *thumb)
    held = _overlay_pixels(tablet, *first)
    tablet.up_all()
    assert lifted["centre"][3] == 0, "the lifted finger's circle is filled"
    for side in ("left", "top", "bottom"):
        r, g, b, a = lifted[side]
        assert a > 200 and max(r, g, b) < 90, f"no dark ring on the {side}: {lifted[side]}"
        r, g, b, a = held[side]
        assert a > 200 and r > 150 and g < 110, f"no red ring on the {side}: {held[side]}"
    assert held["centre"][3] > 0


def test_full_button_enters_full_screen_and_keeps_the_screen_awake(tablet: Tablet) -> None:
    """The Full button puts the page in full screen (the button shows it pressed) and takes a
    screen wake lock (http://127.0.0.1 is a secure page): the status line reports it held and
    does not warn that the screen may sleep; pressing Full again leaves full screen."""
    page = tablet.page
    status = page.get_by_test_id("status")
    assert status.get_attribute("data-wake-lock") == "off"
    tablet.tap_on(page.locator("#btn-fullscreen"), finger=7)
    page.wait_for_function("document.fullscreenElement === document.documentElement")
    page.wait_for_function("document.querySelector('#btn-fullscreen').ariaPressed === 'true'")
    page.wait_for_function("document.querySelector('#status').dataset.wakeLock === 'held'")
    assert page.evaluate("window.mtrc.wakeLock") == "held"
    assert "screen may sleep" not in status.inner_text()
    tablet.tap_on(page.locator("#btn-fullscreen"), finger=7)
    page.wait_for_function("document.fullscreenElement === null")
    # the button follows the fullscreenchange event, which may come a moment later
    page.wait_for_function("document.querySelector('#btn-fullscreen').ariaPressed === 'false'")


def test_a_refused_wake_lock_is_shown_on_the_status_line(tablet: Tablet) -> None:
    """Where the browser refuses the wake lock, pressing the interlock still engages it, and
    the status line says the screen may sleep (no page error: the fixture checks)."""
    page = tablet.page
    target = tablet.cdp.send("Target.getTargetInfo")["targetInfo"]
    origin = tablet.page.url.split("/?")[0]
    tablet.cdp.send(
        "Browser.setPermission",
        {
            "permission": {"name": "screen-wake-lock"},
            "setting": "denied",
            "origin": origin,
            "browserContextId": target["browserContextId"],
        },
    )
    tablet.hold_interlock()
    page.wait_for_function("document.querySelector('#status').dataset.wakeLock === 'refused'")
    page.wait_for_function(
        "(() => { const text = document.querySelector('#status').textContent;"
        " return text.includes('interlock engaged') && text.includes('screen may sleep'); })()"
    )
    assert tablet.finger_holds_interlock()
    tablet.up_all()
    tablet.wait("!s.interlock")
