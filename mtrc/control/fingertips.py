"""Direct fingertip mapping (seed 4.4, 5.2.2, 5.6): fingers on the screen are fingertips of
the robot hand on a plane in the world.

Pure logic, no clock: the Runtime feeds the raw pointer events of the fingertip screen
(``feed``), posts the ``IKJob``s returned by ``new_goal`` and ``poll`` to its IK mailbox, and
applies what ``judge`` accepts. Screen coordinates are CSS pixels (origin top-left, y down),
world coordinates metres (floor below the arm base, z up), angles radians.

Fingers (seed 5.6, extended to five): the fingers take the links ``thtip``, ``fftip``,
``mftip``, ``rftip``, ``lftip`` in the order they touch down; a sixth finger is ignored. A
finger's movement is passed on once it is ``gesture.deadband_mm`` from where it was last passed
on (sub-millimetre touch noise moves nothing). Lifting a finger (seed 5.2.2):

- if a finger that touched down later is still on the screen, the lifted one is marked *not
  present*: it stays in every request at its last position;
- otherwise (it was the last present one in touch-down order) it is removed, together with
  every not-present finger after it, and is no longer requested;
- when no finger is left on the screen, every fingertip is removed (an extension: the seed's
  rules would keep a not-present fingertip before the last one for ever, e.g. after the whole
  hand lifted in one frame, thumb first).

A finger put down within ``fingertips.return_radius_mm`` of a not-present fingertip takes it
over again (the nearest one) and is present; any other new finger takes the next link after the
last one in use. So the fingertips in use are always the first n links.

Mapping (seed 4.4, eq. 4.10 with the page's calibrated scale): a pointer at (x, y) px is
(t, s) = (x, y) / px_per_mm / 1000 m from the screen's top-left corner, and goes to
``b + t e1 + s e2`` with ``e1 = (-1, 0, 0)`` (screen right is world -x), ``e2 = (0, 1, 0)``
(screen down is world +y, towards the robot) and ``b = (0.1, -1.1, z0) + offset``.

The plane's height z0 (``fingertips.plane_z``, 1.07 m): the seed's 1.2 m would put the palm
above its own box (z 1.05..1.17). With the palm down the fingertips are never above the palm,
and the IK's answers for one to five fingers on a plane keep the palm 0 to 0.055 m above it
(``PALM_ABOVE_PLANE`` allows 0.06 m); z0 = 1.07 m leaves the palm at 1.07 .. 1.13 m, inside the
box with room on both sides. The palm then sits about ``PALM_BEHIND_CENTRE`` (0.15 m) behind
the middle of the touched area, along the fingers.

Moving the plane (``move_plane``, the ``plane`` message): the offset is added and then clipped
so that the palm can stay in the safe box wherever the fingers are on the screen: the middle of
the mapped screen, moved ``PALM_BEHIND_CENTRE`` back along world +y, must lie inside the box's
x and y ranges, and the plane's height within ``[z_min, z_max - 0.06]`` (``plane_bounds``).
A new screen geometry (``hello``) clips the plane again.

Requests: IK for all joints (arm and hand), seeded with the current joint targets, a position
goal per fingertip in use, a palm-down orientation goal (yaw: ``arm.choose_yaw`` for the palm
the fingers imply, the home yaw preferred: the operator's fingers point up the screen, which is
world -y), a minimal-displacement goal and ``avoid_collisions``. The requests are approximate
(``approximate: true``): an operator's finger layout rarely fits the hand's exactly, and the
best fit is wanted; the work budget (``fingertips.ik_timeout_s``, 20 ms of CPU time) is about
what the gradient phase needs from a nearby start. The spread (J4) of a finger in use whose outer
neighbour is idle is held (``spread_locks``): the IK would otherwise pull it into that finger,
and the collision check would leave only far-away answers. An answer is accepted when it is
collision-free, its worst fingertip is within ``fingertips.max_error_m`` of its goal, the palm
normal within ``fingertips.max_tilt_deg`` of straight down, the palm inside the safe box
(``BOX_SLACK``), and no arm joint moves more than
``arm.max_jump_deg`` from its measured value (the seed applies its 15 degree rule per joint;
here it guards the arm only: fingers must be free to follow a finger put down elsewhere, and the
AxisManager limits their speed). Goals far from the hand are approached in legs like the arm's
(``mtrc.control.goal_tracker.GoalTracker``), every fingertip moving at most ``MAX_LEG_M`` per leg.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from mtrc.config import ArmSettings, FingertipSettings, GestureSettings
from mtrc.control.goal_tracker import (
    MAX_LEG_M,
    MINIMAL_DISPLACEMENT,
    REJECTED_CHECK,
    GoalTracker,
    IKJob,
    RobotState,
)
from mtrc.control.mapping import SEED_SCREEN, YAW_RANGE, Box, Screen
from mtrc.control.palm_yaw import (
    ArmGeometry,
    choose_yaw,
    palm_down_quaternion,
    palm_tilt,
    palm_yaw,
)
from mtrc.kinematics.model import RobotModel
from mtrc.kinematics.request import (
    IKErrorCode,
    IKRequest,
    IKResponse,
    OrientationGoalSpec,
    PositionGoalSpec,
    Tolerance,
)
from mtrc.names import ALL_JOINTS, FINGERTIP_LINKS, PALM_LINK
from mtrc.touch.protocol import PointerEvent

Vec3 = tuple[float, float, float]

E1: Final[Vec3] = (-1.0, 0.0, 0.0)
"""World direction of the screen's x (to the right) (seed 4.4)."""
E2: Final[Vec3] = (0.0, 1.0, 0.0)
"""World direction of the screen's y (downwards) (seed 4.4)."""
BASE_XY: Final = (0.1, -1.1)
"""The plane base's x and y [m, world] (seed 4.4): where the screen's top-left corner maps."""
PALM_ABOVE_PLANE: Final = (0.0, 0.06)
"""How far the palm stays above the fingertips' plane for the postures the IK picks [m]."""
PALM_BEHIND_CENTRE: Final = 0.15
"""How far the palm sits behind (world +y) the middle of the mapped screen [m]."""
TIPS_AHEAD_OF_PALM: Final = (0.0, -0.15, -0.025)
"""The fingertips' middle relative to the palm at yaw 0 [m]: ahead along the fingers and a
little below (for the yaw choice)."""
BOX_SLACK: Final = 0.0
"""An accepted answer's palm may lie this far outside the safe box [m]."""
FINGERTIP_TOLERANCE: Final = Tolerance(position=3e-3, orientation=0.05)
"""Within these (3 mm [m], 2.9 deg [rad]) the solver stops early; farther answers are judged
by the control's checks (``fingertips.max_error_m``, ``fingertips.max_tilt_deg``)."""


@dataclass
class Fingertip:
    """One fingertip of the mapping.

    Attributes:
        link: the hand link it moves (``thtip`` ...).
        pointer: the pointer id controlling it, None while not present.
        present: a finger is on it.
        screen: its last passed-on screen position (x, y) [CSS px].
    """

    link: str
    pointer: int | None
    present: bool
    screen: tuple[float, float]


def plane_bounds(box: Box, screen: Screen) -> tuple[Vec3, Vec3]:
    """The lowest and highest plane base ``b`` [m, world] that keeps the palm in ``box`` for
    fingers anywhere on ``screen`` (module docstring)."""
    width = screen.width / screen.px_per_mm / 1000.0
    height = screen.height / screen.px_per_mm / 1000.0
    (x0, x1), (y0, y1), (z0, z1) = box
    back = height / 2.0 + PALM_BEHIND_CENTRE
    low = (x0 + width / 2.0, y0 - back, z0 - PALM_ABOVE_PLANE[0])
    high = (x1 + width / 2.0, y1 - back, z1 - PALM_ABOVE_PLANE[1])
    return low, high


def _clip3(value: Sequence[float], low: Vec3, high: Vec3) -> Vec3:
    out = [
        min(max(float(v), lo), hi) if lo <= hi else (lo + hi) / 2.0
        for v, lo, hi in zip(value, low, high, strict=True)
    ]
    return (out[0], out[1], out[2])


def spread_locks(links: Sequence[str]) -> list[str]:
    """The J4 (spread) joints held still for fingertips ``links`` in use: a finger in use whose
    neighbour away from the thumb is not in use keeps its spread, so that it is not pulled into
    that idle neighbour (the idle finger stays where it is; the IK's collision check would
    reject the answer, and only far-away answers would remain)."""
    fingers = [link[:2].upper() for link in links if link != "thtip"]
    order = ("FF", "MF", "RF", "LF")
    return [
        f"{finger}J4"
        for finger, neighbour in itertools.pairwise(order)
        if finger in fingers and neighbour not in fingers
    ]


class FingertipControl(GoalTracker):
    """Direct fingertip mapping (module docstring).

    Args:
        model: the robot model.
        settings: ``fingertips.*`` (plane height, return radius, checks, IK budget).
        arm: ``arm.*`` (safe box, jump limit, retries, elbow margin).
        gesture: ``gesture.deadband_mm``.
        screen: the touch area's geometry; the seed's tablet until a ``hello``.
    """

    def __init__(
        self,
        model: RobotModel,
        settings: FingertipSettings,
        arm: ArmSettings,
        gesture: GestureSettings,
        screen: Screen = SEED_SCREEN,
    ) -> None:
        super().__init__("fingertips", arm.ik_retries, math.radians(arm.max_jump_deg))
        self.model = model
        (bx0, bx1), (by0, by1), (bz0, bz1) = arm.safe_box
        self.box: Box = ((bx0, bx1), (by0, by1), (bz0, bz1))
        self.geometry = ArmGeometry.from_model(model)
        self.margin = math.radians(arm.elbow_margin_deg)
        self.timeout = float(settings.ik_timeout_s)
        self.max_error = float(settings.max_error_m)
        self.max_tilt = math.radians(settings.max_tilt_deg)
        self.return_radius_mm = float(settings.return_radius_mm)
        self.deadband_mm = float(gesture.deadband_mm)
        self._z0 = float(settings.plane_z)
        self._screen = screen
        self._offset: Vec3 = (0.0, 0.0, 0.0)
        self._base: Vec3 = self._clipped_base((0.0, 0.0, 0.0))
        self._tips: list[Fingertip] = []

    # -- geometry ------------------------------------------------------------------------------

    @property
    def base(self) -> Vec3:
        """The plane's base b [m, world]: where the screen's top-left corner maps."""
        return self._base

    @property
    def screen(self) -> Screen:
        """The touch area's geometry."""
        return self._screen

    def _clipped_base(self, offset: Sequence[float]) -> Vec3:
        low, high = plane_bounds(self.box, self._screen)
        wanted = (BASE_XY[0] + offset[0], BASE_XY[1] + offset[1], self._z0 + offset[2])
        return _clip3(wanted, low, high)

    def world(self, x: float, y: float) -> Vec3:
        """The world point [m] of the screen point (x, y) [CSS px] (seed 4.4, eq. 4.10)."""
        t = x / self._screen.px_per_mm / 1000.0
        s = y / self._screen.px_per_mm / 1000.0
        b = self._base
        return (
            b[0] + t * E1[0] + s * E2[0],
            b[1] + t * E1[1] + s * E2[1],
            b[2] + t * E1[2] + s * E2[2],
        )

    def set_screen(self, screen: Screen) -> None:
        """A new touch geometry (``hello``): every finger is lifted (the fingertips are
        forgotten) and the plane clipped again."""
        self._screen = screen
        self._tips = []
        self._base = self._clipped_base(self._offset_now())

    def _offset_now(self) -> Vec3:
        return (
            self._base[0] - BASE_XY[0],
            self._base[1] - BASE_XY[1],
            self._base[2] - self._z0,
        )

    def move_plane(self, offset: Sequence[float]) -> bool:
        """Move the plane by ``offset`` [m, world], clipped (module docstring); True if it
        moved."""
        current = self._offset_now()
        wanted = tuple(c + float(d) for c, d in zip(current, offset, strict=True))
        base = self._clipped_base(wanted)
        moved = base != self._base
        self._base = base
        return moved

    # -- fingers -------------------------------------------------------------------------------

    @property
    def tips(self) -> list[Fingertip]:
        """The fingertips in use, in link order."""
        return list(self._tips)

    def clear(self) -> None:
        """Forget every fingertip (another screen, the controller left)."""
        self._tips = []

    def records(self) -> list[dict[str, Any]]:
        """The fingertips as replay-output records: link, pointer, present, world [m]."""
        return [
            {
                "link": tip.link,
                "pointer": tip.pointer,
                "present": tip.present,
                "world": list(self.world(*tip.screen)),
            }
            for tip in self._tips
        ]

    def feed(self, events: Iterable[PointerEvent]) -> bool:
        """Apply one frame's pointer events in order; True if a fingertip in use appeared,
        moved (beyond the deadband) or was removed, i.e. a new goal is due."""
        changed = False
        for event in events:
            if event.phase == "down":
                changed |= self._down(event.id, event.x, event.y)
            elif event.phase == "move":
                changed |= self._move(event.id, event.x, event.y)
            else:
                changed |= self._up(event.id)
        return changed

    def _find(self, pointer: int) -> int | None:
        for i, tip in enumerate(self._tips):
            if tip.present and tip.pointer == pointer:
                return i
        return None

    def _down(self, pointer: int, x: float, y: float) -> bool:
        changed = False
        if self._find(pointer) is not None:  # a lost ``up``: lift it first
            changed = self._up(pointer)
        radius = self.return_radius_mm * self._screen.px_per_mm
        best: tuple[float, int] | None = None
        for i, tip in enumerate(self._tips):
            if tip.present:
                continue
            d = math.hypot(tip.screen[0] - x, tip.screen[1] - y)
            if d <= radius and (best is None or d < best[0]):
                best = (d, i)
        if best is not None:
            tip = self._tips[best[1]]
            tip.pointer, tip.present, tip.screen = pointer, True, (float(x), float(y))
            return True
        if len(self._tips) >= len(FINGERTIP_LINKS):
            return changed
        link = FINGERTIP_LINKS[len(self._tips)]
        self._tips.append(Fingertip(link, pointer, True, (float(x), float(y))))
        return True

    def _move(self, pointer: int, x: float, y: float) -> bool:
        i = self._find(pointer)
        if i is None:
            return False
        tip = self._tips[i]
        moved = math.hypot(tip.screen[0] - x, tip.screen[1] - y)
        if moved == 0.0 or moved < self.deadband_mm * self._screen.px_per_mm:
            return False
        tip.screen = (float(x), float(y))
        return True

    def _up(self, pointer: int) -> bool:
        i = self._find(pointer)
        if i is None:
            return False
        if any(tip.present for tip in self._tips[i + 1 :]):
            self._tips[i].present = False
            self._tips[i].pointer = None
            return False  # it stays where it is: the goals do not change
        del self._tips[i:]
        if not any(tip.present for tip in self._tips):
            self._tips = []  # the hand has left the screen: no orphans stay behind
        return True

    # -- goals ---------------------------------------------------------------------------------

    def new_goal(self, state: RobotState) -> IKJob | None:
        """A goal for the fingertips in use: the first leg's job, or None (no fingertip, or
        the robot is not measured yet)."""
        if not self._tips:
            self._active = False
            return None
        return self._new_goal(state)

    def goals(self) -> list[tuple[str, Vec3]]:
        """The goal of every fingertip in use: (link, world position [m])."""
        return [(tip.link, self.world(*tip.screen)) for tip in self._tips]

    def _joints(self) -> Sequence[str]:
        return ALL_JOINTS

    def _request(self, state: RobotState, fraction: float) -> tuple[IKRequest, bool] | None:
        goals = self.goals()
        if not goals:
            return None
        starts = np.array(
            [self.model.frame_pose(state.targets, link)[0] for link, _ in goals], dtype=np.float64
        )
        ends = np.array([p for _, p in goals], dtype=np.float64)
        longest = float(np.max(np.linalg.norm(ends - starts, axis=1)))
        scale = min(1.0, MAX_LEG_M / longest) if longest > 0.0 else 1.0
        scale *= fraction
        full = scale >= 1.0
        legs = ends if full else starts + scale * (ends - starts)
        measured_yaw = palm_yaw(self.model.frame_pose(state.measured, PALM_LINK)[1])
        yaw = choose_yaw(
            self.geometry,
            legs.mean(axis=0).tolist(),
            0.0,
            measured_yaw,
            margin=self.margin,
            yaw_range=YAW_RANGE,
            offset=self.geometry.palm_offset() + np.asarray(TIPS_AHEAD_OF_PALM),
        )
        request = IKRequest(
            seed=state.seed(),
            fixed_joints=spread_locks([link for link, _ in goals]),
            timeout=self.timeout,
            approximate=True,
            tolerance=FINGERTIP_TOLERANCE,
            position_goals=[
                PositionGoalSpec(link=link, position=(float(p[0]), float(p[1]), float(p[2])))
                for (link, _), p in zip(goals, legs, strict=True)
            ],
            orientation_goals=[
                OrientationGoalSpec(link=PALM_LINK, orientation=palm_down_quaternion(yaw))
            ],
            minimal_displacement=MINIMAL_DISPLACEMENT,
            avoid_collisions=True,
        )
        return request, full

    def _usable(self, response: IKResponse) -> bool:
        return response.error_code in (IKErrorCode.SUCCESS, IKErrorCode.NO_SOLUTION)

    def _check(self, response: IKResponse, state: RobotState) -> int:
        if response.position_error > self.max_error:
            return REJECTED_CHECK
        q = self.model.q_from_dict(response.solution)
        position, rotation = self.model.frame_pose(q, PALM_LINK)
        if palm_tilt(rotation) > self.max_tilt:
            return REJECTED_CHECK
        for value, (low, high) in zip(position, self.box, strict=True):
            if not low - BOX_SLACK <= float(value) <= high + BOX_SLACK:
                return REJECTED_CHECK
        return 0
