"""Pointers and gestures (seed 4.3.1, Definitions 1-5): center, size, thumb pointer, orientation.

Coordinates are CSS pixels of the touch area, origin top-left, y growing downwards; angles are
radians. Everything here is a pure function or an immutable value: the ``GestureParser`` builds
new ``Gesture`` values as pointers come, move and go.

- position ``c(G)``: the mean of the pointer positions (seed eq. 4.2);
- size ``s(G)``: twice the mean distance of the pointers from ``c(G)`` (seed eq. 4.3). Two
  pointers ``d`` apart have size ``d``; one pointer has size 0. The seed's worked example
  (Fig. 4.6) slips in its arithmetic (``c_y - p1_y`` is -366.7, not -376.8): its gesture
  (400, 800), (440, 200), (520, 300) has size 502.2 and orientation 0.1444 rad, not 508.8 and
  0.1414 rad;
- thumb pointer ``th(G)`` (seed eq. 4.4): the only pointer of a one-pointer gesture; of two, the
  lower on screen (larger y), on a tie the one that touched down first; of three or more, the one
  farthest from ``c(G)``, on a tie the one that touched down first. It is chosen only when the
  pointer count changes (``with_pointer``, ``without_pointer``), never when pointers move, so a
  rotating gesture keeps its thumb;
- orientation ``o(G) = sign(v_x) * arccos(-v_y / |v|)`` with ``v = c(G) - th(G)`` and
  ``sign(0) = +1`` (seed eq. 4.5 with the worked example's sign convention, docs/architecture.md):
  the clockwise angle on screen from straight up to ``v``, in ``(-pi, pi]``. It is 0 for a
  one-pointer gesture and whenever ``|v| = 0``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

Point = tuple[float, float]
"""A position on the touch area (x, y) [CSS px]."""


@dataclass(frozen=True, slots=True)
class Pointer:
    """A finger on the touch area (seed Definition 1).

    Attributes:
        id: the browser's pointer id.
        x: horizontal position [CSS px], growing to the right.
        y: vertical position [CSS px], growing downwards.
        order: rank of its touch-down among all pointers of a parser (earlier is smaller).
        down_t: time of its touch-down [s].
    """

    id: int
    x: float
    y: float
    order: int = 0
    down_t: float = 0.0

    @property
    def position(self) -> Point:
        """(x, y) [CSS px]."""
        return (self.x, self.y)

    def moved_to(self, x: float, y: float) -> Pointer:
        """The same pointer at another position."""
        return Pointer(self.id, x, y, self.order, self.down_t)


def center(points: Sequence[Point]) -> Point:
    """c(G): the mean of ``points`` [CSS px] (seed eq. 4.2); exactly independent of their order.

    Raises:
        ValueError: no points.
    """
    if not points:
        raise ValueError("a gesture has at least one pointer")
    n = len(points)
    return (math.fsum(p[0] for p in points) / n, math.fsum(p[1] for p in points) / n)


def distance(a: Point, b: Point) -> float:
    """Euclidean distance [CSS px]."""
    return math.hypot(b[0] - a[0], b[1] - a[1])


def size(points: Sequence[Point]) -> float:
    """s(G): twice the mean distance of ``points`` from their center [CSS px] (seed eq. 4.3).

    0 for a single point; exactly independent of the points' order.
    """
    if len(points) < 2:
        return 0.0
    c = center(points)
    return 2.0 * math.fsum(distance(c, p) for p in points) / len(points)


def orientation(v: Point) -> float:
    """o for the vector ``v = c(G) - th(G)`` [rad] (seed eq. 4.5; docs/architecture.md "Seed
    semantics kept").

    ``sign(v_x) * arccos(-v_y / |v|)`` with ``sign(0) = +1``: 0 when ``v`` points up on screen,
    +pi/2 right, -pi/2 left, pi down; always in ``(-pi, pi]``; 0 for ``|v| = 0``. Computed as
    ``atan2(v_x, -v_y)``, which is the same angle and exact near 0 and pi.
    """
    vx, vy = v
    if vx == 0.0 and vy == 0.0:
        return 0.0
    angle = math.atan2(vx if vx != 0.0 else 0.0, -vy)
    return math.pi if angle <= -math.pi else angle


def choose_thumb(pointers: Sequence[Pointer]) -> Pointer:
    """th(G) (seed eq. 4.4): see the module docstring; ties go to the earliest touch-down.

    Raises:
        ValueError: no pointers.
    """
    if not pointers:
        raise ValueError("a gesture has at least one pointer")
    if len(pointers) == 1:
        return pointers[0]
    if len(pointers) == 2:
        return min(pointers, key=lambda p: (-p.y, p.order))
    c = center([p.position for p in pointers])
    return min(pointers, key=lambda p: (-distance(c, p.position), p.order))


def _in_down_order(pointers: Iterable[Pointer]) -> tuple[Pointer, ...]:
    return tuple(sorted(pointers, key=lambda p: (p.order, p.id)))


@dataclass(frozen=True)
class Gesture:
    """A set of pointers (seed Definition 2) with its thumb pointer and lock state.

    Attributes:
        id: small integer, unique per parser.
        pointers: the pointers in down order (at least one).
        thumb: id of the thumb pointer, chosen at the last pointer-count change.
        locked: True while controls must ignore the gesture (settle time after it appeared or
            its pointer count changed).
    """

    id: int
    pointers: tuple[Pointer, ...]
    thumb: int
    locked: bool = False
    _by_id: dict[int, Pointer] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.pointers:
            raise ValueError("a gesture has at least one pointer")
        by_id = {p.id: p for p in self.pointers}
        if len(by_id) != len(self.pointers):
            raise ValueError("a gesture's pointer ids must be distinct")
        if self.thumb not in by_id:
            raise ValueError(f"thumb {self.thumb} is not a pointer of the gesture")
        object.__setattr__(self, "_by_id", by_id)

    @classmethod
    def of(cls, gesture_id: int, pointers: Iterable[Pointer], locked: bool = False) -> Gesture:
        """A gesture with its thumb chosen now (as at a pointer-count change)."""
        ordered = _in_down_order(pointers)
        return cls(gesture_id, ordered, choose_thumb(ordered).id, locked)

    # -- pointer-count changes: the thumb is chosen anew ------------------------------------

    def with_pointer(self, pointer: Pointer) -> Gesture:
        """This gesture with ``pointer`` added; the thumb is chosen anew."""
        return Gesture.of(self.id, (*self.pointers, pointer), self.locked)

    def without_pointer(self, pointer_id: int) -> Gesture | None:
        """This gesture without ``pointer_id`` (thumb chosen anew), or None if it was the last."""
        rest = [p for p in self.pointers if p.id != pointer_id]
        return Gesture.of(self.id, rest, self.locked) if rest else None

    # -- moves: the thumb stays the same pointer --------------------------------------------

    def with_moved(self, pointer_id: int, x: float, y: float) -> Gesture:
        """This gesture with one pointer at a new position; the thumb stays the same pointer."""
        moved = tuple(p.moved_to(x, y) if p.id == pointer_id else p for p in self.pointers)
        return Gesture(self.id, moved, self.thumb, self.locked)

    def with_locked(self, locked: bool) -> Gesture:
        """This gesture with another lock state."""
        return (
            self if locked == self.locked else Gesture(self.id, self.pointers, self.thumb, locked)
        )

    # -- properties (seed Definitions 3-5) ----------------------------------------------------

    def __contains__(self, pointer_id: object) -> bool:
        return pointer_id in self._by_id

    def __len__(self) -> int:
        return len(self.pointers)

    def pointer(self, pointer_id: int) -> Pointer:
        """The pointer with this id.

        Raises:
            KeyError: not a pointer of this gesture.
        """
        return self._by_id[pointer_id]

    @property
    def pointer_ids(self) -> tuple[int, ...]:
        """Pointer ids in down order."""
        return tuple(p.id for p in self.pointers)

    @property
    def thumb_pointer(self) -> Pointer:
        """th(G)."""
        return self._by_id[self.thumb]

    @cached_property
    def center(self) -> Point:
        """c(G) [CSS px]."""
        return center([p.position for p in self.pointers])

    @cached_property
    def size(self) -> float:
        """s(G) [CSS px]: 0 for one pointer."""
        return size([p.position for p in self.pointers])

    @cached_property
    def orientation(self) -> float:
        """o(G) [rad] in (-pi, pi]: 0 for one pointer."""
        if len(self.pointers) < 2:
            return 0.0
        cx, cy = self.center
        th = self.thumb_pointer
        return orientation((cx - th.x, cy - th.y))

    def to_record(self) -> dict[str, Any]:
        """The replay output's / ``state``'s gesture record (docs/protocol.md)."""
        return {
            "id": self.id,
            "pointers": list(self.pointer_ids),
            "center": [self.center[0], self.center[1]],
            "size": self.size,
            "orientation": self.orientation,
            "thumb": self.thumb,
            "locked": self.locked,
        }
