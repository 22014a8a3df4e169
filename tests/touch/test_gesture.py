"""Gesture geometry follows the seed's Definitions 3-5 (4.3.1) with docs/architecture.md's
conventions."""

from __future__ import annotations

import math

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from mtrc.touch.gesture import (
    Gesture,
    Pointer,
    center,
    choose_thumb,
    orientation,
    size,
)
from mtrc.touch.server_messages import GestureRecord


def seed_orientation(vx: float, vy: float) -> float:
    """docs/architecture.md's formula, literally: sign(v_x) * arccos(-v_y / |v|), sign(0) = +1."""
    sign = 1.0 if vx >= 0 else -1.0
    return sign * math.acos(-vy / math.hypot(vx, vy))


def gesture(*points: tuple[float, float]) -> Gesture:
    """A gesture of pointers 1, 2, ... touched down in the order given."""
    return Gesture.of(1, [Pointer(i + 1, x, y, order=i) for i, (x, y) in enumerate(points)])


def angle_gap(a: float, b: float) -> float:
    """|a - b| modulo 2 pi, in [0, pi]."""
    gap = (a - b) % (2 * math.pi)
    return min(gap, 2 * math.pi - gap)


def test_two_pointers_center_size_thumb_orientation() -> None:
    """Two pointers: center is the midpoint, size their distance, thumb the lower one."""
    g = gesture((100, 100), (200, 300))
    assert g.center == (150.0, 200.0)
    assert g.size == pytest.approx(math.hypot(100, 200))
    assert g.thumb == 2
    # v = c - th = (-50, -100): up and to the left, counter-clockwise from straight up.
    assert g.orientation == pytest.approx(-math.atan(0.5))
    assert g.orientation == pytest.approx(seed_orientation(-50, -100))


def test_two_pointers_thumb_is_lower_whatever_the_down_order() -> None:
    """The thumb of two pointers is the one with larger y, whichever touched down first."""
    assert gesture((0, 500), (0, 100)).thumb == 1
    assert gesture((0, 100), (0, 500)).thumb == 2


def test_two_pointers_tie_goes_to_first_down() -> None:
    """Two pointers at the same height: the one that touched down first is the thumb."""
    g = Gesture.of(1, [Pointer(7, 300, 50, order=5), Pointer(3, 100, 50, order=2)])
    assert g.thumb == 3
    assert g.pointer_ids == (3, 7)
    assert g.orientation == pytest.approx(math.pi / 2)


def test_seed_worked_example_by_the_definitions() -> None:
    """The seed's 3-pointer example (Fig. 4.6), computed by its definitions, not its slips."""
    g = gesture((400, 800), (440, 200), (520, 300))
    cx, cy = 1360 / 3, 1300 / 3
    assert g.center == pytest.approx((cx, cy))
    distances = [math.hypot(cx - x, cy - y) for x, y in ((400, 800), (440, 200), (520, 300))]
    assert g.size == pytest.approx(2 / 3 * sum(distances))
    assert g.size == pytest.approx(502.2069, abs=1e-3)
    assert g.thumb == 1  # farthest from the center
    assert g.orientation == pytest.approx(seed_orientation(cx - 400, cy - 800))
    assert g.orientation == pytest.approx(0.144442, abs=1e-6)  # about 8.3 degrees clockwise


def test_three_pointers_thumb_is_farthest_from_center() -> None:
    """With three or more pointers the thumb is the one farthest from the center."""
    assert gesture((0, 0), (10, 0), (300, 0)).thumb == 3
    assert gesture((500, 0), (0, 0), (10, 0), (20, 0)).thumb == 1


def test_three_pointers_tie_goes_to_first_down() -> None:
    """Two pointers equally far from the center: the one that touched down first is the thumb."""
    g = Gesture.of(
        1,
        [Pointer(5, -100, 0, order=3), Pointer(6, 100, 0, order=1), Pointer(7, 0, 0, order=2)],
    )
    assert g.thumb == 6


@pytest.mark.parametrize(
    ("v", "expected"),
    [
        ((0.0, -1.0), 0.0),
        ((1.0, -1.0), math.pi / 4),
        ((1.0, 0.0), math.pi / 2),
        ((1.0, 1.0), 3 * math.pi / 4),
        ((0.0, 1.0), math.pi),
        ((-0.0, 1.0), math.pi),
        ((-1e-300, 1.0), math.pi),
        ((-1.0, 1.0), -3 * math.pi / 4),
        ((-1.0, 0.0), -math.pi / 2),
        ((-1.0, -1.0), -math.pi / 4),
        ((0.0, 0.0), 0.0),
    ],
)
def test_orientation_sign_in_each_quadrant(v: tuple[float, float], expected: float) -> None:
    """Clockwise on screen from straight up is positive; straight down is +pi; |v| = 0 gives 0."""
    assert orientation(v) == pytest.approx(expected, abs=1e-15)
    assert -math.pi < orientation(v) <= math.pi
    if v != (0.0, 0.0) and v[0] != -1e-300:
        assert orientation(v) == pytest.approx(seed_orientation(*v), abs=1e-12)


def test_orientation_of_a_gesture_pointing_down() -> None:
    """A gesture whose thumb moved above the others points down: orientation +pi, not -pi."""
    g = gesture((100, 100), (100, 300))  # thumb 2 (lower)
    g = g.with_moved(2, 100, 0).with_moved(1, 100, 200)
    assert g.thumb == 2
    assert g.orientation == math.pi


def test_one_pointer_has_size_and_orientation_zero() -> None:
    """A one-pointer gesture: size 0, orientation 0, the pointer is its own thumb and center."""
    g = gesture((123.5, 456.25))
    assert (g.size, g.orientation, g.thumb, g.center) == (0.0, 0.0, 1, (123.5, 456.25))


def test_coinciding_pointers_have_orientation_zero() -> None:
    """Pointers on the same spot: size 0 and orientation 0 (no direction to measure)."""
    g = gesture((50, 50), (50, 50), (50, 50))
    assert (g.size, g.orientation) == (0.0, 0.0)


def test_thumb_is_kept_on_moves_and_chosen_again_on_count_change() -> None:
    """Moving pointers never changes the thumb; adding or removing a pointer chooses it anew."""
    g = gesture((0, 0), (0, 100))
    assert g.thumb == 2
    g = g.with_moved(2, 0, -100)  # the thumb is now the upper pointer
    assert g.thumb == 2
    g3 = g.with_pointer(Pointer(3, 0, 500, order=2))
    assert g3.thumb == 3  # farthest from the new center
    back = g3.without_pointer(3)
    assert back is not None and back.thumb == 1  # lower of the two now
    single = back.without_pointer(1)
    assert single is not None and single.thumb == 2
    assert single.without_pointer(2) is None


def test_record_has_the_replay_output_shape() -> None:
    """A gesture's record has the replay output's fields, pointer ids in down order."""
    g = Gesture.of(4, [Pointer(9, 0, 0, order=1), Pointer(2, 0, 10, order=0)], locked=True)
    assert g.to_record() == {
        "id": 4,
        "pointers": [2, 9],
        "center": [0.0, 5.0],
        "size": 10.0,
        "orientation": 0.0,
        "thumb": 2,
        "locked": True,
    }
    assert GestureRecord.model_validate(g.to_record()).model_dump(mode="json") == g.to_record()


def test_invalid_gestures_are_refused() -> None:
    """A gesture needs pointers, distinct ids and a thumb among them."""
    with pytest.raises(ValueError):
        Gesture.of(1, [])
    with pytest.raises(ValueError):
        Gesture(1, (Pointer(1, 0, 0), Pointer(1, 1, 1)), 1)
    with pytest.raises(ValueError):
        Gesture(1, (Pointer(1, 0, 0),), 2)
    with pytest.raises(ValueError):
        center([])
    with pytest.raises(ValueError):
        choose_thumb([])


coord = st.floats(min_value=0, max_value=2000, allow_nan=False)
points = st.lists(st.tuples(coord, coord), min_size=1, max_size=10)
offset = st.floats(min_value=-1000, max_value=1000, allow_nan=False)


def thumb_vector(g: Gesture) -> float:
    cx, cy = g.center
    return math.hypot(cx - g.thumb_pointer.x, cy - g.thumb_pointer.y)


@settings(max_examples=80, deadline=None)
@given(pts=points, dx=offset, dy=offset)
def test_size_and_orientation_are_translation_invariant(
    pts: list[tuple[float, float]], dx: float, dy: float
) -> None:
    """Sliding a whole gesture over the screen changes neither its size nor its orientation."""
    g = gesture(*pts)
    assume(len(pts) == 1 or thumb_vector(g) >= 1.0)
    moved = g
    for p in g.pointers:
        moved = moved.with_moved(p.id, p.x + dx, p.y + dy)
    assert moved.size == pytest.approx(g.size, rel=1e-9, abs=1e-9)
    assert angle_gap(moved.orientation, g.orientation) <= 1e-9
    assert moved.center == pytest.approx((g.center[0] + dx, g.center[1] + dy))


@settings(max_examples=80, deadline=None)
@given(
    pts=st.lists(st.tuples(coord, coord), min_size=2, max_size=10),
    phi=st.floats(min_value=-math.pi, max_value=math.pi),
    qx=coord,
    qy=coord,
)
def test_rotation_turns_orientation_by_the_angle_and_keeps_size(
    pts: list[tuple[float, float]], phi: float, qx: float, qy: float
) -> None:
    """Turning a gesture by phi (clockwise on screen) about any point turns o(G) by phi; size
    stays. The thumb stays the same pointer, as only count changes choose it."""
    g = gesture(*pts)
    assume(thumb_vector(g) >= 1.0)
    c, s = math.cos(phi), math.sin(phi)
    turned = g
    for p in g.pointers:
        rx, ry = p.x - qx, p.y - qy
        turned = turned.with_moved(p.id, qx + c * rx - s * ry, qy + s * rx + c * ry)
    assert turned.thumb == g.thumb
    assert turned.size == pytest.approx(g.size, rel=1e-9, abs=1e-9)
    assert angle_gap(turned.orientation, g.orientation + phi) <= 1e-9
    assert -math.pi < turned.orientation <= math.pi


@settings(max_examples=80, deadline=None)
@given(pts=points, data=st.data())
def test_center_and_size_do_not_depend_on_pointer_order(
    pts: list[tuple[float, float]], data: st.DataObject
) -> None:
    """The center and size of a set of pointers are the same, bit for bit, in any order."""
    shuffled = data.draw(st.permutations(pts))
    assert center(shuffled) == center(pts)
    assert size(shuffled) == size(pts)


@settings(max_examples=80, deadline=None)
@given(pts=st.lists(st.tuples(coord, coord), min_size=2, max_size=10))
def test_orientation_is_in_range_and_matches_the_formula(pts: list[tuple[float, float]]) -> None:
    """o(G) is always in (-pi, pi] and equals sign(v_x) arccos(-v_y / |v|)."""
    g = gesture(*pts)
    assert -math.pi < g.orientation <= math.pi
    cx, cy = g.center
    vx, vy = cx - g.thumb_pointer.x, cy - g.thumb_pointer.y
    if math.hypot(vx, vy) >= 1.0:
        assert angle_gap(g.orientation, seed_orientation(vx, vy)) <= 1e-6
