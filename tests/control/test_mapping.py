"""Linear and relative maps (seed Def. 6 and 9) and the seed's mapping tables (4.3.2-4.3.4)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from mtrc.config import SEED_SAFE_BOX
from mtrc.control.mapping import (
    SEED_PX_PER_MM,
    SEED_SCREEN,
    SIZE_CLOSED_MM,
    SIZE_OPEN_MM,
    YAW_RANGE,
    AbsoluteMapping,
    LinearMap,
    PalmTarget,
    RelativeMap,
    Screen,
    clip,
    home_palm,
    lm,
    rm,
    wrap_angle,
)
from mtrc.touch.gesture import Gesture, Pointer

finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)
(X_MIN, X_MAX), (Y_MIN, Y_MAX), (Z_MIN, Z_MAX) = SEED_SAFE_BOX


def gesture(*points: tuple[float, float], gid: int = 1) -> Gesture:
    """An unlocked gesture of pointers 1, 2, ... touched down in the order given."""
    return Gesture.of(gid, [Pointer(i + 1, x, y, order=i) for i, (x, y) in enumerate(points)])


def two(cx: float, cy: float, spread: float, angle: float = 0.0) -> Gesture:
    """Two pointers ``spread`` px apart around (cx, cy): the thumb below, the line from the
    thumb to the center turned ``angle`` rad clockwise from straight up (|angle| < pi/2)."""
    dx, dy = math.sin(angle) * spread / 2, -math.cos(angle) * spread / 2
    return gesture((cx + dx, cy + dy), (cx - dx, cy - dy))


def three(cx: float, cy: float, size: float, angle: float = 0.0) -> Gesture:
    """Three pointers with center (cx, cy) and size ``size`` [px]: the thumb farthest from the
    center, the line from it to the center turned ``angle`` rad clockwise from straight up."""
    # thumb 2r from the center, two fingers at sqrt(r^2 + (0.75 r)^2) = 1.25 r: size 3 r
    r = size / 3
    up = (math.sin(angle), -math.cos(angle))
    side = (math.cos(angle), math.sin(angle))
    thumb = (cx - 2 * r * up[0], cy - 2 * r * up[1])
    fingers = [
        (cx + r * up[0] + k * 0.75 * r * side[0], cy + r * up[1] + k * 0.75 * r * side[1])
        for k in (1, -1)
    ]
    return gesture(thumb, *fingers)


def test_test_gestures_have_the_asked_geometry() -> None:
    """The helpers build gestures with the center, size and orientation asked for."""
    for g in (two(300, 400, 250, 0.3), three(300, 400, 250, 0.3)):
        assert g.center == pytest.approx((300, 400))
        assert g.size == pytest.approx(250)
        assert g.orientation == pytest.approx(0.3)


# --- lm and rm: the definitions --------------------------------------------------------------


def test_clip_is_max_min_and_accepts_reversed_limits() -> None:
    """clip(v_min, v_max, v) = max(v_min, min(v, v_max)); reversed limits act the same
    (the seed's footnote 1)."""
    assert clip(-50, 50, 70) == 50
    assert clip(-50, 50, -70) == -50
    assert clip(-50, 50, 12.5) == 12.5
    assert clip(50, -50, 70) == 50


@given(finite, finite, finite, finite, finite)
def test_lm_is_the_clipped_line_through_two_points(
    x1: float, x2: float, y2: float, p: float, d: float
) -> None:
    """lm passes through both points (within its limits) and is the formula of eq. 4.6."""
    y1 = x1 + (abs(d) + 1.0)
    low, high = sorted((x2, y2))
    assert lm((x1, x2), (y1, y2), low, high, x1) == pytest.approx(x2, abs=1e-6 * (1 + abs(x2)))
    assert lm((x1, x2), (y1, y2), low, high, y1) == pytest.approx(y2, abs=1e-6 * (1 + abs(y2)))
    m = (y2 - x2) / (y1 - x1)
    expected = max(low, min(p * m + x2 - m * x1, high))  # eq. 4.6 literally
    scale = 1e-9 * (1 + abs(p * m) + abs(x2) + abs(m * x1))
    assert lm((x1, x2), (y1, y2), low, high, p) == pytest.approx(expected, abs=scale)
    assert low <= lm((x1, x2), (y1, y2), low, high, p) <= high


def test_lm_needs_two_property_values() -> None:
    """A line through two points with the same property value is refused."""
    with pytest.raises(ValueError, match="two different"):
        lm((1.0, 0.0), (1.0, 5.0), 0, 5, 1.0)
    with pytest.raises(ValueError):
        LinearMap((1.0, 0.0), (1.0, 5.0), 0, 5)


@given(finite, st.floats(0.1, 1e4), finite, finite)
def test_rm_is_old_value_plus_rate_times_change_clipped(
    c_v: float, c_p: float, v: float, dp: float
) -> None:
    """rm(c_v, c_p, v_min, v_max, v_old, dp) = clip(v_min, v_max, v_old + c_v / c_p * dp)."""
    out = rm(c_v, c_p, -50, 50, v, dp)
    assert out == max(-50, min(v + c_v / c_p * dp, 50))
    assert RelativeMap(c_v, c_p, -50, 50)(v, dp) == out


def test_rm_rate_example_of_the_seed() -> None:
    """The seed's example rate: 25 per 1000 px is 0.025 per px (seed l.541)."""
    assert RelativeMap(25, 1000, -50, 50).rate == 0.025
    assert rm(25, 1000, -50, 50, 0.0, 400) == pytest.approx(10.0)


def test_rm_needs_a_nonzero_property_change() -> None:
    """A rate per zero property change is refused."""
    with pytest.raises(ValueError):
        rm(1, 0, -1, 1, 0, 1)


# --- the seed's numbers on the seed's screen -------------------------------------------------


def test_constants_are_the_seeds_pixels_in_millimetres() -> None:
    """1200 and 300 seed px are 115.45 and 28.86 mm at 264 dpi, and exactly 1200 and 300 px
    again on a screen with the seed's px_per_mm."""
    assert pytest.approx(1200 * 25.4 / 264) == SIZE_OPEN_MM
    assert pytest.approx(300 * 25.4 / 264) == SIZE_CLOSED_MM
    assert SEED_SCREEN.px(SIZE_OPEN_MM) == 1200.0
    assert SEED_SCREEN.px(SIZE_CLOSED_MM) == 300.0


def test_absolute_amplitudes_on_the_seed_screen() -> None:
    """On the seed's 2048 px wide tablet: size 1200 -> alpha1 50, 300 -> -50, 750 -> 0;
    x 512 -> alpha2 50, 1536 -> -50, 1024 -> 0; orientation -pi/2 -> alpha3 50, pi/2 -> -50."""
    m = AbsoluteMapping.for_screen(SEED_SCREEN)
    # alpha2 over the middle half of the width (l.513-515, setCanvasSize l.1568), not over the
    # (0, 1000 px) that Listing 5.27 starts from (l.1555) before setCanvasSize replaces it.
    assert m.alpha1(1200) == 50 and m.alpha1(300) == -50 and m.alpha1(750) == 0
    assert m.alpha2(512) == 50 and m.alpha2(1536) == -50 and m.alpha2(1024) == 0
    assert m.alpha3(-math.pi / 2) == 50 and m.alpha3(math.pi / 2) == -50 and m.alpha3(0) == 0
    # a gesture: 750 px wide, centered, upright
    assert m.amplitudes(two(1024, 768, 750)) == pytest.approx((0, 0, 0), abs=1e-9)
    assert m.amplitudes(two(512, 768, 1200)) == pytest.approx((50, 50, 0))


def test_absolute_amplitudes_are_clipped_to_plus_minus_50() -> None:
    """Beyond the mapped band (wide spread, far left, turned far) the amplitudes stop at
    +-50."""
    m = AbsoluteMapping.for_screen(SEED_SCREEN)
    assert m.alpha1(2000) == 50 and m.alpha1(10) == -50
    assert m.alpha2(0) == 50 and m.alpha2(2048) == -50
    assert m.alpha3(-3.0) == 50 and m.alpha3(3.0) == -50


@given(st.floats(0, 2048), st.floats(0, 1536), st.floats(0, 3000), st.floats(-1.5, 1.5))
def test_absolute_amplitudes_always_in_range(
    cx: float, cy: float, spread: float, angle: float
) -> None:
    """Whatever the two-pointer gesture, each amplitude is within [-50, 50]."""
    amps = AbsoluteMapping.for_screen(SEED_SCREEN).amplitudes(two(cx, cy, spread, angle))
    assert all(-50 <= a <= 50 for a in amps)


def test_absolute_palm_on_the_seed_screen() -> None:
    """Three pointers: x 512 -> x_min, 1536 -> x_max; y 1152 (3/4 height) -> z_min, 384 -> z_max
    (seed Listing 5.27)."""
    m = AbsoluteMapping.for_screen(SEED_SCREEN)
    assert m.palm_x(512) == X_MIN and m.palm_x(1536) == X_MAX
    assert m.palm_x(1024) == pytest.approx((X_MIN + X_MAX) / 2)
    assert m.palm_z(1152) == Z_MIN and m.palm_z(384) == Z_MAX
    assert m.palm_z(768) == pytest.approx((Z_MIN + Z_MAX) / 2)


def test_seed_example_gesture_moves_the_palm_by_the_definitions() -> None:
    """The seed's three-pointer example (Fig. 4.6) as an arm gesture: its size and orientation
    are those of the definitions, not of the seed's arithmetic.

    The seed (l.438-448) computes s = 508.8 and o = 0.1414 rad, slipping on c_y - p1_y (-366.7,
    not -376.8); the definitions (eq. 4.3, 4.5) give 502.2 and 0.1444, and those set palm y and
    yaw: the definitions win."""
    g = gesture((400, 800), (440, 200), (520, 300))
    assert g.size == pytest.approx(502.2, abs=0.05)
    assert g.orientation == pytest.approx(0.1444, abs=5e-5)
    palm = AbsoluteMapping.for_screen(SEED_SCREEN).palm(g)
    assert palm.x == X_MIN  # c_x 453.3 < 512: clipped at the box's edge
    assert palm.z == pytest.approx(Z_MAX - (433.333 - 384) / 768 * (Z_MAX - Z_MIN), abs=1e-5)
    assert palm.y == pytest.approx(Y_MAX - (g.size - 300) / 900 * (Y_MAX - Y_MIN))
    assert palm.yaw == pytest.approx(-g.orientation)


def test_palm_extensions_y_from_size_and_yaw_from_orientation() -> None:
    """Spreading three fingers from 300 to 1200 seed px brings the palm from y_max to y_min;
    turning them from -pi/2 to pi/2 turns the palm's yaw from +pi/2 to -pi/2."""
    m = AbsoluteMapping.for_screen(SEED_SCREEN)
    assert m.palm_y(300) == Y_MAX and m.palm_y(1200) == Y_MIN
    assert m.palm_y(100) == Y_MAX and m.palm_y(5000) == Y_MIN
    assert m.palm_yaw(-math.pi / 2) == YAW_RANGE[1] and m.palm_yaw(math.pi / 2) == YAW_RANGE[0]
    assert m.palm_yaw(0.3) == pytest.approx(-0.3)
    assert m.palm_yaw(3.0) == YAW_RANGE[0]


@given(st.floats(-500, 3000), st.floats(-500, 2000), st.floats(0, 4000), st.floats(-3.1, 3.1))
def test_absolute_palm_stays_in_the_safe_box(
    cx: float, cy: float, size: float, angle: float
) -> None:
    """Wherever a three-pointer gesture is, however big or turned, the palm target is inside
    the safe box (seed Table 4.3) and the yaw range."""
    p = AbsoluteMapping.for_screen(SEED_SCREEN).palm(three(cx, cy, size, angle))
    assert X_MIN <= p.x <= X_MAX and Y_MIN <= p.y <= Y_MAX and Z_MIN <= p.z <= Z_MAX
    assert YAW_RANGE[0] <= p.yaw <= YAW_RANGE[1]


def test_relative_rates_on_the_seed_screen() -> None:
    """Relative: alpha1 and alpha2 change 50 per 1200 px, alpha3 40 per pi; palm x by the box's
    x range per 2200 px, z by its z range per -1000 px (seed 4.3.3, Listing 5.30)."""
    from mtrc.control.mapping import RelativeMapping

    m = RelativeMapping.for_screen(SEED_SCREEN)
    assert m.alpha1.rate == 50 / 1200 and m.alpha2.rate == 50 / 1200
    assert m.alpha3.rate == 40 / math.pi
    assert m.palm_x.rate == pytest.approx((X_MAX - X_MIN) / 2200, rel=1e-15)
    assert m.palm_z.rate == pytest.approx((Z_MAX - Z_MIN) / -1000, rel=1e-15)
    assert m.alpha1(0.0, 1200) == 50 and m.alpha1(0.0, 600) == 25
    assert m.palm_x(0.0, 1100) == pytest.approx(0.3)
    assert m.palm_z(1.1, -500) == pytest.approx(1.16)
    # extensions: y half its range per 1200 px of size, against it; yaw 0.4 pi per pi
    assert m.palm_y(-1.0, 1200) == pytest.approx(-1.2)
    assert m.palm_yaw(0.0, math.pi / 4) == pytest.approx(-0.4 * math.pi / 4)


def test_relative_gesture_changes_move_amplitudes_and_palm() -> None:
    """A two-pointer gesture spread by 120 px, moved 240 px right and turned 0.1 rad raises
    alpha1 by 5, alpha2 by 10 and alpha3 by 40 * 0.1 / pi; the same changes of a three-pointer
    gesture move the palm right and (moving up) higher, within the box."""
    from mtrc.control.mapping import RelativeMapping

    m = RelativeMapping.for_screen(SEED_SCREEN)
    old, new = two(1000, 700, 500, 0.0), two(1240, 700, 620, 0.1)
    a = m.amplitudes(old, new, (0.0, 0.0, 0.0))
    assert a == pytest.approx((5.0, 10.0, 40 * 0.1 / math.pi))
    old3, new3 = three(1000, 800, 600), three(1220, 700, 600)
    p = m.palm(old3, new3, PalmTarget(0.0, -1.0, 1.1))
    assert p.x == pytest.approx(0.06) and p.z == pytest.approx(1.112)
    assert p.y == pytest.approx(-1.0) and p.yaw == pytest.approx(0.0, abs=1e-12)


def test_relative_clipping() -> None:
    """Relative changes stop at [-50, 50] and at the safe box."""
    from mtrc.control.mapping import RelativeMapping

    m = RelativeMapping.for_screen(SEED_SCREEN)
    assert m.alpha1(45.0, 1200) == 50 and m.alpha2(-45.0, -1200) == -50
    assert m.palm_x(0.3, 10000) == X_MAX and m.palm_z(1.1, 10000) == Z_MIN


def test_orientation_change_across_straight_down_is_small() -> None:
    """A gesture turning through straight down (o jumps from pi to -pi) changes alpha3 and the
    yaw by its small real turn, not by a full turn."""
    from mtrc.control.mapping import RelativeMapping

    assert wrap_angle((-math.pi + 0.01) - (math.pi - 0.01)) == pytest.approx(0.02)
    assert wrap_angle(math.pi) == math.pi and wrap_angle(-math.pi) == math.pi
    m = RelativeMapping.for_screen(SEED_SCREEN)
    # turned upside down: the thumb (pointer 2, chosen as the lower) is now above, o near pi,
    # then just past straight down
    g = gesture((100.0, 100.0), (100.0, 300.0))
    old, new = g.with_moved(2, 99.0, 0.0), g.with_moved(2, 101.0, 0.0)
    assert old.orientation == pytest.approx(math.pi - 0.01, abs=1e-4)
    assert new.orientation == pytest.approx(-math.pi + 0.01, abs=1e-4)
    turn = wrap_angle(new.orientation - old.orientation)
    assert turn == pytest.approx(0.02, abs=1e-4)
    assert m.amplitudes(old, new, (0.0, 0.0, 0.0))[2] == pytest.approx(40 / math.pi * turn)


# --- screens ---------------------------------------------------------------------------------


@given(st.floats(1.0, 40.0), st.floats(0.2, 0.8), st.floats(0.2, 0.8), st.floats(10, 150))
def test_same_physical_gesture_same_amplitudes_on_any_screen(
    px_per_mm: float, fx: float, fy: float, spread_mm: float
) -> None:
    """The same physical gesture (size in mm, position as a fraction of the screen, same
    turn) gives the same amplitudes and palm target on a screen of another pixel density."""
    seed = SEED_SCREEN
    other = Screen(
        seed.width / seed.px_per_mm * px_per_mm, seed.height / seed.px_per_mm * px_per_mm, px_per_mm
    )
    results = []
    for screen in (seed, other):
        m = AbsoluteMapping.for_screen(screen)
        s = screen.px_per_mm
        g2 = two(fx * screen.width, fy * screen.height, spread_mm * s, 0.2)
        g3 = three(fx * screen.width, fy * screen.height, spread_mm * s, 0.2)
        results.append((m.amplitudes(g2), m.palm(g3).position))
    (a_seed, p_seed), (a_other, p_other) = results
    assert a_other == pytest.approx(a_seed, abs=1e-9)
    assert p_other == pytest.approx(p_seed, abs=1e-12)


def test_relative_rates_scale_with_px_per_mm() -> None:
    """Moving a gesture 115.45 mm changes alpha2 by 50 whatever the screen's pixel density."""
    from mtrc.control.mapping import RelativeMapping

    for px_per_mm in (SEED_PX_PER_MM, 96 / 25.4, 6.5):
        m = RelativeMapping.for_screen(Screen(1000, 700, px_per_mm))
        assert m.alpha2(0.0, SIZE_OPEN_MM * px_per_mm) == pytest.approx(50.0)


def test_screen_rejects_nonsense() -> None:
    """A screen has positive finite width, height and px_per_mm."""
    with pytest.raises(ValueError):
        Screen(0, 100, 4)
    with pytest.raises(ValueError):
        Screen(100, 100, math.nan)


def test_home_palm_is_the_seeds_home() -> None:
    """The home palm target is (0, y_min, z_max), yaw 0 (seed 5.5.2)."""
    assert home_palm() == PalmTarget(0.0, Y_MIN, Z_MAX, 0.0)
    assert PalmTarget(9, 9, 9, 9).clipped(SEED_SAFE_BOX) == PalmTarget(
        X_MAX, Y_MAX, Z_MAX, YAW_RANGE[1]
    )
