"""GestureParser: grouping, count changes, settle lock, deadband and determinism (seed 5.5.1)."""

from __future__ import annotations

from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mtrc.config import GestureSettings
from mtrc.touch.parser import SINGLE_CATCH_MM, GestureEvent, GestureParser
from mtrc.touch.protocol import PointerEvent

PX_PER_MM = 4.0
SETTLE = GestureSettings(settle_s=0.25, deadband_mm=1.0)


def parser(px_per_mm: float = PX_PER_MM, **overrides: float) -> GestureParser:
    settings_ = SETTLE.model_copy(update=overrides) if overrides else SETTLE
    return GestureParser(settings_, px_per_mm=px_per_mm)


def kinds(events: list[GestureEvent]) -> list[tuple[str, int, int, bool]]:
    """(kind, gesture id, pointer count, locked) of each event."""
    return [(e.kind, e.gesture.id, len(e.gesture), e.locked) for e in events]


def ev(pid: int, phase: str, x: float = 0.0, y: float = 0.0) -> PointerEvent:
    return PointerEvent(id=pid, phase=phase, x=x, y=y)  # type: ignore[arg-type]


def test_single_catch_radius_is_the_seeds_1200_pixels_in_millimetres() -> None:
    """A one-pointer gesture catches within 1200 px of the seed's 264 dpi tablet (~115 mm)."""
    assert abs(SINGLE_CATCH_MM - 1200 / 264 * 25.4) < 1e-9
    assert parser().single_catch_px == pytest.approx(SINGLE_CATCH_MM * PX_PER_MM)


def test_far_apart_pointers_make_two_gestures() -> None:
    """Two fingers farther apart than the catch radius are two gestures, ids 1 and 2."""
    p = parser()
    far = SINGLE_CATCH_MM * PX_PER_MM + 1
    out = p.down(1, 0, 0, now=0.0) + p.down(2, far, 0, now=0.01)
    assert kinds(out) == [("add", 1, 1, True), ("add", 2, 1, True)]
    assert [g.pointer_ids for g in p.gestures()] == [(1,), (2,)]


def test_near_pointers_make_one_gesture() -> None:
    """A second finger within the catch radius joins the first finger's gesture."""
    p = parser()
    near = SINGLE_CATCH_MM * PX_PER_MM - 1
    p.down(1, 0, 0, now=0.0)
    p.down(2, near, 0, now=0.01)
    assert [g.pointer_ids for g in p.gestures()] == [(1, 2)]


def test_multi_pointer_gesture_catches_within_two_and_a_half_sizes() -> None:
    """A gesture of two or more pointers catches a new one within 2.5 x its size of its center."""
    p = parser()
    p.down(1, 1000, 1000, now=0.0)
    p.down(2, 1100, 1000, now=0.0)  # size 100, center (1050, 1000)
    p.down(3, 1050, 1000 + 249, now=0.0)
    assert [g.pointer_ids for g in p.gestures()] == [(1, 2, 3)]
    q = parser()
    q.down(1, 1000, 1000, now=0.0)
    q.down(2, 1100, 1000, now=0.0)
    q.down(3, 1050, 1000 + 251, now=0.0)
    assert [g.pointer_ids for g in q.gestures()] == [(1, 2), (3,)]


def test_new_pointer_joins_the_nearest_catching_gesture() -> None:
    """Of two gestures that could catch a pointer, the nearer one gets it."""
    p = parser()
    p.down(1, 0, 0, now=0.0)
    p.down(2, 700, 0, now=0.0)  # beyond the ~462 px single catch radius: a second gesture
    p.down(3, 400, 0, now=0.0)  # within reach of both, nearer to the second
    assert [g.pointer_ids for g in p.gestures()] == [(1,), (2, 3)]


def test_count_change_is_remove_then_add_of_the_same_gesture() -> None:
    """Adding or lifting a finger reports remove (as it was) then add (as it is now), same id."""
    p = parser()
    p.down(1, 100, 100, now=0.0)
    assert kinds(p.update(0.5)) == [("change", 1, 1, False)]
    out = p.down(2, 200, 100, now=1.0)
    assert kinds(out) == [("remove", 1, 1, False), ("add", 1, 2, True)]
    assert out[0].gesture.pointer_ids == (1,)
    assert out[1].gesture.pointer_ids == (1, 2)
    out = p.up(1, now=1.1)
    assert kinds(out) == [("remove", 1, 2, True), ("add", 1, 1, True)]
    assert out[1].gesture.pointer_ids == (2,)
    out = p.up(2, now=1.2)
    assert kinds(out) == [("remove", 1, 1, True)]
    assert p.gestures() == []


def test_gesture_is_locked_for_the_settle_time_and_its_end_is_reported() -> None:
    """A new gesture is locked for settle_s; moves meanwhile are locked; then an unlock change."""
    p = parser()
    out = p.down(1, 100, 100, now=10.0)
    assert kinds(out) == [("add", 1, 1, True)]
    assert p.next_unlock() == pytest.approx(10.25)
    out = p.move(1, 120, 100, now=10.1)
    assert kinds(out) == [("change", 1, 1, True)]
    assert p.gestures()[0].center == (120.0, 100.0)
    assert p.update(10.2) == []
    out = p.update(10.25)
    assert kinds(out) == [("change", 1, 1, False)]
    assert p.next_unlock() is None
    assert p.update(11.0) == []
    out = p.move(1, 140, 100, now=11.0)
    assert kinds(out) == [("change", 1, 1, False)]


def test_count_change_locks_again() -> None:
    """A gesture that changes its pointer count is locked again for settle_s."""
    p = parser()
    p.down(1, 100, 100, now=0.0)
    p.update(1.0)
    assert not p.gestures()[0].locked
    p.down(2, 150, 100, now=1.0)
    assert p.gestures()[0].locked
    assert kinds(p.update(1.3)) == [("change", 1, 2, False)]


def test_configured_settle_time_is_used() -> None:
    """The seed's 1 s lock is reproducible through configuration; 0 means never locked."""
    p = parser(settle_s=1.0)
    p.down(1, 0, 0, now=0.0)
    assert p.update(0.99) == []
    assert kinds(p.update(1.0)) == [("change", 1, 1, False)]
    q = parser(settle_s=0.0)
    assert kinds(q.down(1, 0, 0, now=0.0)) == [("add", 1, 1, False)]
    assert q.next_unlock() is None


def test_any_call_reports_a_due_unlock_first() -> None:
    """A lock that ended before an event is reported before that event's own output."""
    p = parser()
    p.down(1, 100, 100, now=0.0)
    out = p.down(2, 150, 100, now=0.5)
    assert kinds(out) == [("change", 1, 1, False), ("remove", 1, 1, False), ("add", 1, 2, True)]


def test_deadband_suppresses_sub_millimetre_noise() -> None:
    """Jitter below deadband_mm produces no events and does not move the gesture."""
    p = parser()
    p.down(1, 100, 100, now=0.0)
    for i, (dx, dy) in enumerate([(1.5, 0), (-1.5, 1), (0, -2), (2, 2), (-3, 0)]):
        assert p.move(1, 100 + dx, 100 + dy, now=0.01 * (i + 1)) == []
    assert p.gestures()[0].center == (100.0, 100.0)


def test_deadband_passes_a_real_move() -> None:
    """A move of at least deadband_mm from the last passed-on position is passed on whole."""
    p = parser()
    p.down(1, 100, 100, now=0.0)
    assert p.move(1, 102.5, 100, now=0.01) == []  # 0.625 mm
    out = p.move(1, 104.5, 100, now=0.02)  # 1.125 mm from where it was last passed on
    assert kinds(out) == [("change", 1, 1, True)]
    assert out[0].gesture.center == (104.5, 100.0)
    assert p.move(1, 107.0, 100, now=0.03) == []  # 0.625 mm from 104.5
    assert p.move(1, 108.5, 100, now=0.04) != []  # 1 mm: passed on


def test_px_per_mm_scales_the_deadband() -> None:
    """The deadband is in millimetres: the same pixel move passes on a coarse screen only."""
    coarse, fine = parser(px_per_mm=4.0), parser(px_per_mm=8.0)
    for p in (coarse, fine):
        p.down(1, 100, 100, now=0.0)
    assert coarse.move(1, 106, 100, now=0.1) != []  # 1.5 mm
    assert fine.move(1, 106, 100, now=0.1) == []  # 0.75 mm
    assert fine.deadband_px == pytest.approx(2 * coarse.deadband_px)


def test_px_per_mm_scales_the_catch_radius() -> None:
    """The single-pointer catch radius is in millimetres: 600 px apart is near on a dense
    screen and far on a coarse one; a new hello's scale applies to later pointers."""
    coarse, dense = parser(px_per_mm=4.0), parser(px_per_mm=8.0)
    for p in (coarse, dense):
        p.down(1, 0, 0, now=0.0)
        p.down(2, 600, 0, now=0.0)
    assert len(coarse.gestures()) == 2
    assert len(dense.gestures()) == 1
    later = parser(px_per_mm=4.0)
    later.set_px_per_mm(8.0)
    later.down(1, 0, 0, now=0.0)
    later.down(2, 600, 0, now=0.0)
    assert len(later.gestures()) == 1
    with pytest.raises(ValueError):
        later.set_px_per_mm(0.0)


def test_feed_processes_a_frame_and_keeps_its_final_geometry() -> None:
    """A pointers frame is processed in order; superseded moves of a gesture are left out."""
    p = parser()
    out = p.feed(
        [ev(1, "down", 100, 100), ev(2, "down", 200, 100), ev(1, "move", 120, 100)]
        + [ev(2, "move", 200, 100 + 10 * k) for k in range(1, 6)],
        now=0.0,
    )
    assert kinds(out) == [
        ("add", 1, 1, True),
        ("remove", 1, 1, True),
        ("add", 1, 2, True),
        ("change", 1, 2, True),
    ]
    assert out[-1].gesture.center == (160.0, 125.0)
    out = p.feed([ev(2, "cancel", 200, 150)], now=1.0)
    assert kinds(out) == [("change", 1, 2, False), ("remove", 1, 2, False), ("add", 1, 1, True)]


def test_unknown_ids_and_repeated_downs_are_handled() -> None:
    """A move or up of a pointer that is not down is ignored; a repeated down is up + down."""
    p = parser()
    assert p.move(5, 10, 10, now=0.0) == []
    assert p.up(5, now=0.0) == []
    p.down(1, 100, 100, now=0.0)
    out = p.down(1, 300, 300, now=0.1)
    assert kinds(out) == [("remove", 1, 1, True), ("add", 2, 1, True)]
    assert [(g.id, g.center) for g in p.gestures()] == [(2, (300.0, 300.0))]


def test_at_most_ten_pointers_are_tracked() -> None:
    """An eleventh finger down is ignored, and so are its moves and its lift."""
    p = parser()
    for i in range(10):
        p.down(i, 10.0 * i, 0, now=0.0)
    assert p.down(10, 50, 50, now=0.0) == []
    assert p.move(10, 60, 60, now=0.1) == []
    assert p.up(10, now=0.2) == []
    assert sum(len(g) for g in p.gestures()) == 10
    p.up(0, now=0.3)
    assert kinds(p.down(11, 5, 5, now=0.4))[-1][0] == "add"


def test_gesture_ids_increase_and_are_not_reused() -> None:
    """Each new gesture gets the next id, even after earlier ones are gone."""
    p = parser()
    ids = []
    for k in range(4):
        ids.append(p.down(k, 0, 0, now=float(k))[-1].gesture.id)
        p.up(k, now=float(k) + 0.5)
    assert ids == [1, 2, 3, 4]


def test_time_going_backwards_is_taken_as_no_time_passing() -> None:
    """An earlier `now` than before neither raises nor ends a lock early."""
    p = parser()
    p.down(1, 0, 0, now=5.0)
    assert p.update(1.0) == []
    assert p.gestures()[0].locked
    assert kinds(p.update(5.25)) == [("change", 1, 1, False)]


def test_clear_removes_every_gesture() -> None:
    """Clearing (the controller left) removes every gesture in id order."""
    p = parser()
    p.down(1, 0, 0, now=0.0)
    p.down(2, 2000, 0, now=0.0)
    assert kinds(p.clear(now=1.0)) == [("remove", 1, 1, True), ("remove", 2, 1, True)]
    assert p.gestures() == [] and p.next_unlock() is None
    assert p.move(1, 5, 5, now=1.1) == []


def test_records_match_the_replay_output() -> None:
    """The current gestures convert to the replay output's gesture records."""
    p = parser()
    p.down(3, 100, 100, now=0.0)
    p.down(4, 100, 300, now=0.0)
    assert p.records() == [
        {
            "id": 1,
            "pointers": [3, 4],
            "center": [100.0, 200.0],
            "size": 200.0,
            "orientation": 0.0,
            "thumb": 4,
            "locked": True,
        }
    ]


event_strategy = st.tuples(
    st.integers(0, 12),
    st.sampled_from(["down", "move", "move", "move", "up", "cancel"]),
    st.floats(0, 1500),
    st.floats(0, 1000),
)
frames_strategy = st.lists(
    st.tuples(st.floats(0, 0.5), st.lists(event_strategy, max_size=8)), max_size=12
)


def run(frames: list[tuple[float, list[tuple[int, str, float, float]]]]) -> list[Any]:
    """Feed the frames to a fresh parser; return every event and state as plain data."""
    p = parser()
    now = 0.0
    trace: list[Any] = []
    for dt, events in frames:
        now += dt
        out = p.feed([ev(*e) for e in events], now)
        trace.append([(e.kind, e.t, e.gesture.to_record()) for e in out])
        trace.append(p.records())
        downs = [pid for g in p.gestures() for pid in g.pointer_ids]
        assert len(downs) == len(set(downs)) <= 10
    return trace


@settings(max_examples=40, deadline=None)
@given(frames=frames_strategy)
def test_same_events_and_times_give_the_same_output(
    frames: list[tuple[float, list[tuple[int, str, float, float]]]],
) -> None:
    """Feeding the same frames at the same times twice gives identical events and gestures, and
    any sequence (however odd) is handled without an error."""
    assert run(frames) == run(frames)
