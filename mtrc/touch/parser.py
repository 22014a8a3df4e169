"""GestureParser: pointer events in, gesture events out (seed 5.5.1; docs/architecture.md "Seed
semantics kept").

The parser is fed raw pointer events (``down``, ``move``, ``up``, ``cancel``) in CSS pixels with
the caller's time [s] (never the wall clock), and answers with ``GestureEvent`` lists:

- grouping: a new pointer joins the nearest gesture whose center lies within its catch radius,
  2.5 x its size; a one-pointer gesture (size 0) catches within ``SINGLE_CATCH_MM``, the seed's
  1200 pixels on its 264 dpi tablet, converted with the session's ``px_per_mm``. Else the pointer
  starts a new gesture. Ties in distance go to the older gesture (smaller id). Gesture ids are
  1, 2, 3, ... per parser and never reused;
- a pointer-count change is reported as ``remove`` (the gesture as it was) then ``add`` (as it
  is now) with the same id; the last pointer leaving reports ``remove`` alone;
- settle lock: a gesture is ``locked`` (controls ignore it) for ``settle_s`` after it appears or
  its count changes, i.e. while ``now < changed_at + settle_s``. Moves meanwhile update its
  geometry and are reported locked. The end of a lock is reported as a ``change`` with
  ``locked=False`` by the first call whose ``now`` reaches it (``update(now)`` does nothing else;
  ``next_unlock()`` tells a caller when to call it);
- deadband: a pointer's movement is passed on only once it is ``deadband_mm`` (converted with
  ``px_per_mm``) from the position last passed on; the gesture's geometry uses passed-on
  positions only, so sub-deadband jitter produces no event and moves nothing.

Robustness, so that a misbehaving page can never raise here: a ``move``/``up``/``cancel`` for an
id that is not down is ignored; a second ``down`` for an id that is down is taken as the lost
``up`` followed by the new ``down``; a ``down`` while ``MAX_POINTERS_DOWN`` pointers are down is
ignored (and so are that pointer's later events); ``cancel`` is treated as ``up``; a ``now``
earlier than a previous one is taken as the previous one. The same calls with the same times
give the same events.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, Final, Literal

from mtrc.config import GestureSettings
from mtrc.touch.gesture import Gesture, Pointer, distance
from mtrc.touch.protocol import MAX_POINTERS_DOWN, PointerEvent

SEED_DPI: Final = 264.0
"""Pixel density of the seed's tablet [px/inch]."""

SINGLE_CATCH_MM: Final = 1200.0 / (SEED_DPI / 25.4)
"""Catch radius of a one-pointer gesture [mm]: the seed's 1200 px at 264 dpi (about 115 mm)."""

CATCH_FACTOR: Final = 2.5
"""A gesture of two or more pointers catches new pointers within this multiple of its size."""

CSS_PX_PER_MM: Final = 96.0 / 25.4
"""The CSS reference pixel density [px/mm], used until a ``hello`` gives the real one."""

GestureEventKind = Literal["add", "change", "remove"]


@dataclass(frozen=True, slots=True)
class GestureEvent:
    """One gesture added, changed or removed.

    Attributes:
        kind: ``add`` (appeared, or its pointer count changed: after the ``remove``),
            ``change`` (a pointer moved beyond the deadband, or the lock ended), ``remove``
            (disappeared, or its pointer count is about to change: before the ``add``).
        gesture: for ``remove`` the gesture as it was, otherwise as it is now.
        t: the time of the event [s].
    """

    kind: GestureEventKind
    gesture: Gesture
    t: float

    @property
    def locked(self) -> bool:
        """True while controls must ignore the gesture."""
        return self.gesture.locked


@dataclass(slots=True)
class _Tracked:
    """A pointer that is down: its gesture, its raw position and its passed-on one [CSS px]."""

    gesture_id: int
    raw_x: float
    raw_y: float
    passed_x: float
    passed_y: float


class GestureParser:
    """Turns pointer events into gesture events (see the module docstring).

    Args:
        settings: ``settle_s`` [s] and ``deadband_mm`` [mm]; the defaults when None.
        px_per_mm: the screen's CSS pixels per millimetre (``hello.px_per_mm``).
    """

    def __init__(
        self, settings: GestureSettings | None = None, *, px_per_mm: float = CSS_PX_PER_MM
    ) -> None:
        settings = settings if settings is not None else GestureSettings()
        self._settle_s = float(settings.settle_s)
        self._deadband_mm = float(settings.deadband_mm)
        self._px_per_mm = 1.0
        self.set_px_per_mm(px_per_mm)
        self._gestures: dict[int, Gesture] = {}
        self._unlock_at: dict[int, float] = {}
        self._tracked: dict[int, _Tracked] = {}
        self._next_gesture_id = 1
        self._next_order = 0
        self._now = -math.inf

    # -- geometry ---------------------------------------------------------------------------

    @property
    def px_per_mm(self) -> float:
        """CSS pixels per millimetre of the screen."""
        return self._px_per_mm

    def set_px_per_mm(self, px_per_mm: float) -> None:
        """Set the screen scale (a new ``hello``); applies to later events.

        Raises:
            ValueError: not a positive finite number.
        """
        if not (math.isfinite(px_per_mm) and px_per_mm > 0.0):
            raise ValueError(f"px_per_mm must be a positive finite number, got {px_per_mm}")
        self._px_per_mm = float(px_per_mm)

    @property
    def deadband_px(self) -> float:
        """The movement deadband [CSS px]."""
        return self._deadband_mm * self._px_per_mm

    @property
    def single_catch_px(self) -> float:
        """Catch radius of a one-pointer gesture [CSS px]."""
        return SINGLE_CATCH_MM * self._px_per_mm

    def catch_radius(self, gesture: Gesture) -> float:
        """Distance from the gesture's center within which it catches a new pointer [CSS px]."""
        if len(gesture) < 2:
            return self.single_catch_px
        return CATCH_FACTOR * gesture.size

    # -- queries ----------------------------------------------------------------------------

    def gestures(self) -> list[Gesture]:
        """The current gestures, in id order."""
        return [self._gestures[gid] for gid in sorted(self._gestures)]

    def records(self) -> list[dict[str, Any]]:
        """The current gestures as replay-output records, in id order."""
        return [g.to_record() for g in self.gestures()]

    def next_unlock(self) -> float | None:
        """The earliest time a lock ends [s], or None if no gesture is locked."""
        return min(self._unlock_at.values(), default=None)

    # -- input ------------------------------------------------------------------------------

    def feed(self, events: Iterable[PointerEvent], now: float) -> list[GestureEvent]:
        """Process one ``pointers`` frame received at ``now`` [s], in order.

        Lock ends due at ``now`` are reported first. Within the frame, a ``change`` of a gesture
        that a later ``change`` of the same gesture supersedes (with no ``add``/``remove`` of it
        in between) is left out: the frame's final geometry is what counts.
        """
        out = self.update(now)
        for event in events:
            if event.phase == "down":
                out += self.down(event.id, event.x, event.y, now)
            elif event.phase == "move":
                out += self.move(event.id, event.x, event.y, now)
            else:
                out += self.up(event.id, now)
        return coalesce(out)

    def update(self, now: float) -> list[GestureEvent]:
        """Report the locks that have ended by ``now`` [s] as unlocked ``change`` events."""
        now = self._advance(now)
        if not self._unlock_at:  # nothing locked (the usual case)
            return []
        ended = sorted(gid for gid, until in self._unlock_at.items() if now >= until)
        out: list[GestureEvent] = []
        for gid in ended:
            del self._unlock_at[gid]
            gesture = self._gestures[gid].with_locked(False)
            self._gestures[gid] = gesture
            out.append(GestureEvent("change", gesture, now))
        return out

    def down(self, pointer_id: int, x: float, y: float, now: float) -> list[GestureEvent]:
        """A pointer touched down at (x, y) [CSS px]."""
        out = self.update(now)
        now = self._now
        if pointer_id in self._tracked:
            out += self._lift(pointer_id, now)
        if len(self._tracked) >= MAX_POINTERS_DOWN:
            return out
        pointer = Pointer(pointer_id, float(x), float(y), self._next_order, now)
        self._next_order += 1
        target = self._catching(pointer)
        if target is None:
            gid = self._next_gesture_id
            self._next_gesture_id += 1
            gesture = Gesture.of(gid, [pointer])
        else:
            gid = target.id
            out.append(GestureEvent("remove", target, now))
            gesture = target.with_pointer(pointer)
        self._tracked[pointer_id] = _Tracked(gid, pointer.x, pointer.y, pointer.x, pointer.y)
        out.append(self._added(gesture, now))
        return out

    def move(self, pointer_id: int, x: float, y: float, now: float) -> list[GestureEvent]:
        """A pointer that is down moved to (x, y) [CSS px]; passed on beyond the deadband."""
        out = self.update(now)
        tracked = self._tracked.get(pointer_id)
        if tracked is None:
            return out
        tracked.raw_x, tracked.raw_y = float(x), float(y)
        moved = distance((tracked.passed_x, tracked.passed_y), (tracked.raw_x, tracked.raw_y))
        if moved == 0.0 or moved < self.deadband_px:
            return out
        tracked.passed_x, tracked.passed_y = tracked.raw_x, tracked.raw_y
        gesture = self._gestures[tracked.gesture_id].with_moved(
            pointer_id, tracked.passed_x, tracked.passed_y
        )
        self._gestures[gesture.id] = gesture
        out.append(GestureEvent("change", gesture, self._now))
        return out

    def up(self, pointer_id: int, now: float) -> list[GestureEvent]:
        """A pointer that is down lifted (or was cancelled)."""
        out = self.update(now)
        if pointer_id in self._tracked:
            out += self._lift(pointer_id, self._now)
        return out

    cancel = up

    def clear(self, now: float) -> list[GestureEvent]:
        """Lift every pointer (the controller left, or a new touch geometry): ``remove`` each
        gesture, in id order."""
        now = self._advance(now)
        out = [GestureEvent("remove", g, now) for g in self.gestures()]
        self._gestures.clear()
        self._unlock_at.clear()
        self._tracked.clear()
        return out

    # -- internals --------------------------------------------------------------------------

    def _advance(self, now: float) -> float:
        if not math.isfinite(now):
            raise ValueError(f"time must be finite, got {now}")
        self._now = max(self._now, float(now))
        return self._now

    def _catching(self, pointer: Pointer) -> Gesture | None:
        best: Gesture | None = None
        best_distance = math.inf
        for gid in sorted(self._gestures):
            gesture = self._gestures[gid]
            d = distance(gesture.center, pointer.position)
            if d <= self.catch_radius(gesture) and d < best_distance:
                best, best_distance = gesture, d
        return best

    def _added(self, gesture: Gesture, now: float) -> GestureEvent:
        """Store a gesture that appeared or changed its count, locked for the settle time."""
        until = now + self._settle_s
        locked = now < until
        gesture = gesture.with_locked(locked)
        self._gestures[gesture.id] = gesture
        if locked:
            self._unlock_at[gesture.id] = until
        else:
            self._unlock_at.pop(gesture.id, None)
        return GestureEvent("add", gesture, now)

    def _lift(self, pointer_id: int, now: float) -> list[GestureEvent]:
        tracked = self._tracked.pop(pointer_id)
        before = self._gestures[tracked.gesture_id]
        out = [GestureEvent("remove", before, now)]
        after = before.without_pointer(pointer_id)
        if after is None:
            del self._gestures[before.id]
            self._unlock_at.pop(before.id, None)
        else:
            out.append(self._added(after, now))
        return out


def coalesce(events: list[GestureEvent]) -> list[GestureEvent]:
    """Leave out each ``change`` that a later ``change`` of the same gesture supersedes with no
    ``add`` or ``remove`` of that gesture in between; the order of the rest is kept."""
    keep = [True] * len(events)
    pending: dict[int, int] = {}
    for index, event in enumerate(events):
        gid = event.gesture.id
        if event.kind == "change":
            if gid in pending:
                keep[pending[gid]] = False
            pending[gid] = index
        else:
            pending.pop(gid, None)
    return [event for event, kept in zip(events, keep, strict=True) if kept]
