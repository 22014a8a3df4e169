"""CartesianArm: the palm target, its IK goals and the safety checks of their answers (seed
5.5.2, docs/architecture.md "Seed semantics kept").

Pure logic, no clock and no I/O: the Runtime passes the robot's state in (``RobotState``: joint
values [rad] in ``mtrc.names.ALL_JOINTS`` order), posts the ``IKJob``s returned here to its IK
mailbox, and hands the answers back to ``judge``, which says which joint targets to apply.
Positions are metres in the world frame (floor below the arm base, z up, y falling towards the
front of the robot), angles radians.

The palm target (``PalmTarget``: position and yaw) is kept inside the safe box (seed Table 4.3)
and the yaw range. Tele-op steps move it by 1 cm (``arm`` message ``step``); ``home`` sends it
to (0, y_min, z_max) with yaw 0 (seed 5.5.2).

Requests: IK for the arm joints only (``joints`` = the seven arm joints, the hand held at its
targets), seeded with the current joint targets (where the robot is heading), a position goal
for the ``palm`` and direction goals (``direction_goals``): where a level palm reaches the
position at the yaw (``palm_yaw.feasible_yaws``, no elbow margin), the palm normal exactly down
and the fingers (palm +z) exactly along the yaw's horizontal direction (a palm-down pose, solved
in closed form: ``mtrc.kinematics.arm_start``); where it does not, a cone goal instead: the palm
normal within ``arm.palm_cone_deg`` (10 deg) of world down, the yaw free (the solver's local
search from the seed, which tilts the palm no more than it needs). Then a
minimal-displacement goal, ``avoid_collisions``, and the work budget ``arm.ik_timeout_s``.
(A cone everywhere was tried first: within the legs' jump window it let the solver tilt the
palm 2-3 degrees where a level answer lay just outside the window.)

The yaw is the commanded one, turned by ``mtrc.control.palm_yaw.choose_yaw`` to the nearest
yaw a level palm reaches; goal ids, legs, checks and retries are
``mtrc.control.goal_tracker.GoalTracker``'s.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Final

import numpy as np
import numpy.typing as npt

from mtrc.config import ArmSettings
from mtrc.control.goal_tracker import (
    MINIMAL_DISPLACEMENT,
    GoalTracker,
    IKJob,
    RobotState,
    leg_towards,
)
from mtrc.control.mapping import YAW_RANGE, Box, PalmTarget, Range, home_palm
from mtrc.control.palm_yaw import ArmGeometry, choose_yaw, feasible_yaws, palm_yaw
from mtrc.kinematics.description import HOME_POSE, PALM_NORMAL_IN_PALM
from mtrc.kinematics.model import RobotModel
from mtrc.kinematics.request import (
    DirectionGoalSpec,
    IKErrorCode,
    IKRequest,
    IKResponse,
    PositionGoalSpec,
    Tolerance,
)
from mtrc.names import ARM_JOINTS, PALM_LINK

FloatArray = npt.NDArray[np.float64]

ARM_TOLERANCE: Final = Tolerance(position=1e-4, orientation=1e-3)
"""The palm goal's tolerances: 0.1 mm [m], 0.06 deg [rad] (outside a cone)."""
FINGERS_IN_PALM: Final = (0.0, 0.0, 1.0)
"""The fingers' direction in the palm frame (its +z; ``palm_yaw``)."""
DOWN: Final = (0.0, 0.0, -1.0)


# --------------------------------------------------------------------------------------------
# The Cartesian arm


def _box_of(settings: ArmSettings) -> Box:
    (x0, x1), (y0, y1), (z0, z1) = settings.safe_box
    return ((x0, x1), (y0, y1), (z0, z1))


class CartesianArm(GoalTracker):
    """The palm target and its IK goals (module docstring).

    Args:
        model: the robot model (its lengths and frames).
        settings: ``arm.*``: safe box, jump limit, retries, IK budget, elbow margin.
        yaw_range: the palm yaw's range [rad].
    """

    def __init__(
        self, model: RobotModel, settings: ArmSettings, yaw_range: Range = YAW_RANGE
    ) -> None:
        super().__init__("arm", settings.ik_retries, math.radians(settings.max_jump_deg))
        self.model = model
        self.box: Box = _box_of(settings)
        self.yaw_range = yaw_range
        self.geometry = ArmGeometry.from_model(model)
        self.margin = math.radians(settings.elbow_margin_deg)
        self.timeout = float(settings.ik_timeout_s)
        self.cone = math.radians(settings.palm_cone_deg)
        self._target: PalmTarget | None = None
        self._home = False

    @property
    def target(self) -> PalmTarget | None:
        """The palm target (in the box and the yaw range), or None when there is none."""
        return self._target

    @property
    def home_target(self) -> PalmTarget:
        """The home palm target (0, y_min, z_max), yaw 0."""
        return home_palm(self.box)

    def palm_of(self, q: FloatArray) -> PalmTarget:
        """The palm pose of the joint values ``q`` [rad] (position [m], yaw [rad])."""
        position, rotation = self.model.frame_pose(q, PALM_LINK)
        return PalmTarget(
            float(position[0]), float(position[1]), float(position[2]), palm_yaw(rotation)
        )

    def reference(self, state: RobotState) -> PalmTarget | None:
        """Where a relative move starts: the target, else the measured palm clipped into the
        box and the yaw range (None before the robot is measured)."""
        if self._target is not None:
            return self._target
        if not state.known:
            return None
        return self.palm_of(state.measured).clipped(self.box, self.yaw_range)

    def move_to(self, target: PalmTarget, state: RobotState) -> IKJob | None:
        """A new palm target (clipped into the box and the yaw range); returns the first job."""
        self._target = target.clipped(self.box, self.yaw_range)
        self._home = False
        return self._new_goal(state)

    def step(self, delta: Sequence[float], state: RobotState) -> IKJob | None:
        """Move the palm target by ``delta`` [m, world] from ``reference``."""
        start = self.reference(state)
        if start is None:
            return None
        dx, dy, dz = (float(v) for v in delta)
        return self.move_to(PalmTarget(start.x + dx, start.y + dy, start.z + dz, start.yaw), state)

    def go_home(self, state: RobotState) -> IKJob | None:
        """Send the palm home (seed 5.5.2): one leg, the jump check skipped while the interlock
        is held; the IK starts from the home pose's arm joints."""
        self._target = self.home_target
        self._home = True
        return self._new_goal(state)

    def cancel(self) -> None:
        """Drop the goal and the target (the next move starts from the measured palm)."""
        super().cancel()
        self._target = None
        self._home = False

    # -- GoalTracker -----------------------------------------------------------------------------

    def _skips_jump_check(self, state: RobotState) -> bool:
        return self._home

    def _waits_for_arrival(self) -> bool:
        return not self._home

    def _request(self, state: RobotState, fraction: float) -> tuple[IKRequest, bool] | None:
        target = self._target
        if target is None:
            return None
        seed = state.seed()
        measured_yaw = self.palm_of(state.measured).yaw
        if self._home:
            seed.update({name: HOME_POSE[name] for name in ARM_JOINTS})
            leg, full = target, True
        else:
            goal = PalmTarget(target.x, target.y, target.z, self.yaw_for(target, measured_yaw))
            leg, full = leg_towards(self.palm_of(state.targets), goal, fraction)
        yaw = self.yaw_for(leg, measured_yaw)
        return self.request(leg.position, yaw, seed), full

    def yaw_for(self, palm: PalmTarget, measured_yaw: float | None) -> float:
        """The yaw [rad] to ask for at ``palm``'s position, ``palm.yaw`` preferred
        (``choose_yaw``)."""
        return choose_yaw(
            self.geometry,
            palm.position,
            palm.yaw,
            measured_yaw,
            margin=self.margin,
            yaw_range=self.yaw_range,
        )

    def request(
        self, position: Sequence[float], yaw: float, seed: Mapping[str, float]
    ) -> IKRequest:
        """The IK request putting the palm at ``position`` [m] level with its fingers along
        ``yaw`` [rad]; where no level palm reaches ``position`` at ``yaw``, its normal within
        ``cone`` of down instead, the yaw free; the arm joints only, from ``seed`` [rad]."""
        point = (float(position[0]), float(position[1]), float(position[2]))
        level = bool(feasible_yaws(self.geometry, point, [yaw], 0.0)[0])
        normal = DirectionGoalSpec(
            link=PALM_LINK,
            axis=PALM_NORMAL_IN_PALM,
            direction=DOWN,
            max_angle=0.0 if level else self.cone,
        )
        if not level:
            return self._palm_request(point, [normal], seed)
        fingers = DirectionGoalSpec(
            link=PALM_LINK, axis=FINGERS_IN_PALM, direction=(math.sin(yaw), -math.cos(yaw), 0.0)
        )
        return self._palm_request(point, [normal, fingers], seed)

    def _palm_request(
        self,
        point: tuple[float, float, float],
        directions: list[DirectionGoalSpec],
        seed: Mapping[str, float],
    ) -> IKRequest:
        return IKRequest(
            joints=list(ARM_JOINTS),
            seed=dict(seed),
            timeout=self.timeout,
            tolerance=ARM_TOLERANCE,
            position_goals=[PositionGoalSpec(link=PALM_LINK, position=point)],
            direction_goals=directions,
            minimal_displacement=MINIMAL_DISPLACEMENT,
            avoid_collisions=True,
        )

    def _check(self, response: IKResponse, state: RobotState) -> int:
        return 0 if response.error_code == IKErrorCode.SUCCESS else int(response.error_code)
