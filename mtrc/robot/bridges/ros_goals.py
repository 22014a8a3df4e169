"""What the ROS 1 and ROS 2 bridges share: turning commands into the TAMS topics' goals and
joint states back into positions (bridges.md 0).

- Hand joints go out as ``sensor_msgs/JointState`` on ``hand_goal_topic``: wire names, positions
  [rad], no velocities or efforts.
- Arm joints go out as ``ros_fri_msgs/RMLPositionInputParameters`` on ``arm_goal_topic``: 7
  entries each, in joint order 0..6: target positions [rad], target velocities 0 [rad/s] (come
  to rest at the target), ``arm_max_acceleration`` (default: the axes' stop deceleration, the
  most the AxisManager commands) [rad/s^2] and ``arm_max_velocity`` (default: the axes'
  ``max_velocity``) [rad/s]. The arm node clamps them again and runs Reflexxes: a node whose
  own limits are lower (TAMS ``ros_fri.launch``: 0.3-0.5 rad/s^2) follows a braking stop only
  at those, and overshoots it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from mtrc.bridge_settings import RosTopics
from mtrc.errors import ConfigError
from mtrc.names import ARM_JOINTS
from mtrc.robot.axes import AxisSpec
from mtrc.robot.bridges.common import JointNames

__all__ = ["ArmGoal", "HandGoal", "RosGoals"]


@dataclass(frozen=True)
class ArmGoal:
    """The content of one ``RMLPositionInputParameters`` (7 entries each)."""

    target_position: tuple[float, ...]
    target_velocity: tuple[float, ...]
    max_acceleration: tuple[float, ...]
    max_velocity: tuple[float, ...]


@dataclass(frozen=True)
class HandGoal:
    """The content of one hand ``JointState`` goal: wire names and positions [rad]."""

    names: tuple[str, ...]
    positions: tuple[float, ...]


class RosGoals:
    """Commands -> goals, wire joint states -> positions, for one bridge's joints."""

    def __init__(self, specs: Sequence[AxisSpec], settings: RosTopics) -> None:
        self.names = JointNames(specs, settings)
        arm = [s for s in specs if s.group == "arm"]
        if arm and sorted(s.name for s in arm) != sorted(ARM_JOINTS):
            raise ConfigError(
                f"an arm on ROS is driven as a whole (RMLPositionInputParameters has 7 entries): "
                f"give all of {list(ARM_JOINTS)}",
                joints=[s.name for s in arm],
            )
        by_name = {s.name: s for s in arm}
        self.has_arm = bool(arm)
        self.hand = tuple(s.name for s in specs if s.group == "hand")
        self._max_velocity = settings.arm_max_velocity or tuple(
            by_name[j].max_velocity for j in ARM_JOINTS if j in by_name
        )
        self._max_acceleration = settings.arm_max_acceleration or tuple(
            by_name[j].stop_deceleration for j in ARM_JOINTS if j in by_name
        )
        self._arm: dict[str, float] = {}

    def hand_goal(self, commands: dict[str, float]) -> HandGoal | None:
        """The hand part of ``commands``, None if there is none."""
        ours = [j for j in self.hand if j in commands]
        if not ours:
            return None
        return HandGoal(
            names=tuple(self.names.wire(j) for j in ours),
            positions=tuple(commands[j] for j in ours),
        )

    def arm_goal(self, commands: dict[str, float]) -> ArmGoal | None:
        """The arm goal after ``commands`` (joints not in them keep their last command); None
        if there are no arm commands or some arm joint has never been commanded."""
        if not self.has_arm or not any(j in commands for j in ARM_JOINTS):
            return None
        self._arm.update({j: commands[j] for j in ARM_JOINTS if j in commands})
        if len(self._arm) < len(ARM_JOINTS):
            return None
        return ArmGoal(
            target_position=tuple(self._arm[j] for j in ARM_JOINTS),
            target_velocity=(0.0,) * len(ARM_JOINTS),
            max_acceleration=tuple(self._max_acceleration),
            max_velocity=tuple(self._max_velocity),
        )

    def positions(self, names: Sequence[str], values: Sequence[float]) -> dict[str, float]:
        """mtrc name -> position [rad] for the names that are this bridge's joints; a message
        whose ``position`` is shorter than its ``name`` gives only the joints it covers."""
        out: dict[str, float] = {}
        for wire, value in zip(names, values, strict=False):
            joint = self.names.joint(wire)
            if joint is not None and math.isfinite(value):
                out[joint] = float(value)
        return out

    def reset(self) -> None:
        """Forget the last arm command (after a reconnection)."""
        self._arm.clear()
