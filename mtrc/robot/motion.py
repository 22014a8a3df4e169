"""``GroupGenerator``: the online trajectory generator of one axis group (Ruckig).

One Ruckig instance per group (arm, hand) turns, every control cycle ``dt``, the group's commanded
state (position [rad], velocity [rad/s], acceleration [rad/s^2]) and one aim per joint into the
next commanded state, within each joint's velocity, acceleration and jerk limits. Ruckig is the
time-optimal, jerk-limited online generator of Franka's and MoveIt 2's stacks
(https://github.com/pantor/ruckig, MIT community version). Each joint has one of these aims:

- ``AIM_POSITION``: reach ``target`` at rest. All such joints of the group are *phase
  synchronised* (Ruckig's ``Synchronization.Phase``, falling back to time synchronisation where
  the current velocities do not allow it): they start and end together, and from rest they move
  on a straight line in joint space, so small Cartesian steps keep the palm on a near-straight
  path.
- ``AIM_VELOCITY``: reach ``velocity`` [rad/s] (a constant-speed move) and keep it; not
  synchronised.
- ``AIM_STOP``: reach velocity 0 with the joint's own deceleration bound (``decel``); not
  synchronised. Used for braking stops (the stop deceleration) and for the end of a
  constant-speed move (the motion acceleration).

The generator is deterministic: the same inputs give the same outputs, bit for bit (Ruckig does
no I/O and reads no clock). It recalculates only when its inputs change; a tick along an
unchanged trajectory costs a sample of it.
"""

from __future__ import annotations

import logging
from typing import Final

import numpy as np
import numpy.typing as npt
from ruckig import (
    ControlInterface,
    InputParameter,
    OutputParameter,
    Result,
    Ruckig,
    Synchronization,
    Trajectory,
)

__all__ = ["AIM_POSITION", "AIM_STOP", "AIM_VELOCITY", "REST_EPS", "GroupGenerator"]

_log = logging.getLogger(__name__)
FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

AIM_POSITION: Final = 0
AIM_VELOCITY: Final = 1
AIM_STOP: Final = 2

REST_EPS: Final = 1e-9
"""Velocities [rad/s] and accelerations [rad/s^2] below this count as zero (Ruckig ends its
profiles within float rounding of the target state); positions within this of a target [rad] are
snapped onto it."""

_INTERFACE = {
    AIM_POSITION: ControlInterface.Position,
    AIM_VELOCITY: ControlInterface.Velocity,
    AIM_STOP: ControlInterface.Velocity,
}
_SYNC = {
    AIM_POSITION: Synchronization.Phase,
    AIM_VELOCITY: Synchronization.No,
    AIM_STOP: Synchronization.No,
}


class GroupGenerator:
    """The commanded state of one group's joints and the Ruckig instance that advances it.

    Args:
        max_acceleration: motion acceleration limits per joint [rad/s^2] (> 0).
        max_jerk: jerk limits per joint [rad/s^3] (> 0).
        dt: the control cycle [s] (1 / ``axes.rate_hz``).

    Attributes:
        position, velocity, acceleration: the commanded state [rad], [rad/s], [rad/s^2]; the
            caller may read them and, between steps, ``reset`` them.
    """

    def __init__(self, max_acceleration: FloatArray, max_jerk: FloatArray, dt: float) -> None:
        n = len(max_acceleration)
        self._n = n
        self._amax = np.asarray(max_acceleration, dtype=np.float64).copy()
        self._jmax = np.asarray(max_jerk, dtype=np.float64).copy()
        self._ruckig = Ruckig(n, float(dt))
        self._in = InputParameter(n)
        self._out = OutputParameter(n)
        self._in.max_jerk = self._jmax.tolist()
        self._in.target_acceleration = [0.0] * n
        self._zeros = [0.0] * n
        self._amax_list = self._amax.tolist()
        self._aims: tuple[int, ...] = ()
        self._position_inputs = False
        """Whether ``_in`` holds the all-position inputs (zero target velocity, motion limits)."""
        self._planner = Ruckig(n)  # offline: where a brake now would end
        self._plan_in = InputParameter(n)
        self._plan_in.control_interface = ControlInterface.Velocity
        self._plan_in.synchronization = Synchronization.No
        self._plan_in.max_jerk = self._jmax.tolist()
        self._plan_in.target_velocity = [0.0] * n
        self._plan_in.target_acceleration = [0.0] * n
        self.position: FloatArray = np.zeros(n)
        self.velocity: FloatArray = np.zeros(n)
        self.acceleration: FloatArray = np.zeros(n)
        self.failures = 0
        """Cycles in which Ruckig could not find a trajectory (the group braked instead)."""

    def reset(self, position: FloatArray) -> None:
        """Stand still at ``position`` [rad]."""
        self.position = np.asarray(position, dtype=np.float64).copy()
        self.velocity = np.zeros(self._n)
        self.acceleration = np.zeros(self._n)

    def at_rest(self, target: FloatArray) -> bool:
        """Whether every joint stands still exactly on ``target`` [rad] (nothing to compute)."""
        # cheapest test first: a moving group (the common case while targets stream) fails it
        return not (
            self.velocity.any() or self.acceleration.any() or (self.position != target).any()
        )

    def rest_positions(self, decel: FloatArray) -> FloatArray:
        """Where each joint comes to rest [rad] if it brakes now from its commanded state to
        velocity 0 within ``decel`` [rad/s^2] (per joint, at least its motion limit) and its
        jerk limit, each on its own (what ``AIM_STOP`` does)."""
        inp = self._plan_in
        inp.current_position = self.position.tolist()
        inp.current_velocity = self.velocity.tolist()
        inp.current_acceleration = self.acceleration.tolist()
        inp.max_velocity = np.maximum(np.abs(self.velocity), 1.0).tolist()  # unused: velocity
        inp.max_acceleration = np.maximum(decel, self._amax).tolist()
        trajectory = Trajectory(self._n)
        if self._planner.calculate(inp, trajectory) not in (Result.Working, Result.Finished):
            return self.position.copy()
        final = trajectory.at_time(trajectory.duration)[0]
        return np.array(final, dtype=np.float64)

    def step(
        self,
        aims: IntArray,
        target: FloatArray,
        velocity: FloatArray,
        max_velocity: FloatArray,
        decel: FloatArray,
    ) -> None:
        """Advance the commanded state by one cycle.

        Args:
            aims: per joint ``AIM_POSITION``, ``AIM_VELOCITY`` or ``AIM_STOP``.
            target: positions to reach at rest (``AIM_POSITION`` joints) [rad].
            velocity: velocities to reach (``AIM_VELOCITY`` joints) [rad/s].
            max_velocity: velocity limits per joint [rad/s] (> 0), speed scales included.
            decel: acceleration bounds of ``AIM_STOP`` joints [rad/s^2] (>= their motion limit).

        A joint that reaches its position target within ``REST_EPS`` at rest is put exactly on
        it. If Ruckig finds no trajectory (not expected within its documented inputs), the
        group brakes every joint to standstill instead and ``failures`` counts it.
        """
        inp = self._in
        aim_list = tuple(aims.tolist())
        if aim_list != self._aims:
            self._aims = aim_list
            inp.per_dof_control_interface = [_INTERFACE[a] for a in aim_list]
            inp.per_dof_synchronization = [_SYNC[a] for a in aim_list]
        inp.current_position = self.position.tolist()
        inp.current_velocity = self.velocity.tolist()
        inp.current_acceleration = self.acceleration.tolist()
        inp.max_velocity = max_velocity.tolist()
        all_position = not any(aim_list)  # AIM_POSITION == 0: the common case, cheaply
        if all_position:
            inp.target_position = target.tolist()
            if not self._position_inputs:  # the zero target velocity and motion limits stay set
                inp.target_velocity = self._zeros
                inp.max_acceleration = self._amax_list
                self._position_inputs = True
        else:
            self._position_inputs = False
            stopping = aims == AIM_STOP
            inp.target_position = np.where(aims == AIM_POSITION, target, self.position).tolist()
            inp.target_velocity = np.where(aims == AIM_VELOCITY, velocity, 0.0).tolist()
            inp.max_acceleration = np.where(
                stopping, np.maximum(decel, self._amax), self._amax
            ).tolist()
        result = self._ruckig.update(inp, self._out)
        if result not in (Result.Working, Result.Finished):
            self.failures += 1
            _log.error("the trajectory generator failed (%s); braking the group", result)
            self._brake(decel)
            return
        self._take(self._out)
        if all_position and result != Result.Finished:
            return  # synchronised: every joint arrives in the cycle the trajectory finishes
        arrived = (
            (aims == AIM_POSITION)
            & (np.abs(self.position - target) <= REST_EPS)
            & (np.abs(self.velocity) <= REST_EPS)
            & (np.abs(self.acceleration) <= REST_EPS)
        )
        if arrived.any():
            self.position = np.where(arrived, target, self.position)
            self.velocity[arrived] = 0.0
            self.acceleration[arrived] = 0.0

    def _take(self, out: OutputParameter) -> None:
        self.position = np.array(out.new_position, dtype=np.float64)
        self.velocity = np.array(out.new_velocity, dtype=np.float64)
        self.acceleration = np.array(out.new_acceleration, dtype=np.float64)

    def _brake(self, decel: FloatArray) -> None:
        """Fallback: every joint to velocity 0, unsynchronised (always solvable)."""
        inp = self._in
        self._aims = (AIM_STOP,) * self._n
        self._position_inputs = False
        inp.per_dof_control_interface = [ControlInterface.Velocity] * self._n
        inp.per_dof_synchronization = [Synchronization.No] * self._n
        inp.target_velocity = [0.0] * self._n
        inp.max_acceleration = np.maximum(decel, self._amax).tolist()
        if self._ruckig.update(inp, self._out) in (Result.Working, Result.Finished):
            self._take(self._out)
        else:  # nothing better is known: hold where the command is
            self.velocity[:] = 0.0
            self.acceleration[:] = 0.0
