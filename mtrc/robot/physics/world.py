"""``PhysicsWorld``: one MuJoCo simulation of the robot and its scene, stepped in whole steps.

Single-threaded and free of time: it knows only step counts, so the same commands at the same
steps give the same states, bit for bit. ``MujocoRobot`` runs it on a thread of its own.

Commands are joint positions [rad] by mtrc joint name; each actuator's control is its joint's
command, except a coupled finger's J0 tendon, whose control is the sum of its J1 and J2
commands (``model.py``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Final

import mujoco
import numpy as np

from mtrc.names import COUPLED_J1
from mtrc.robot.physics.model import PhysicsModel

__all__ = ["FALL_DEPTH_M", "ObjectPose", "PhysicsWorld"]

FALL_DEPTH_M: Final = 0.05
"""An object whose centre is this far below the table top [m] has fallen off the table."""

_J2_TO_J1: Final = {j2: j1 for j1, j2 in COUPLED_J1.items()}


@dataclass(frozen=True)
class ObjectPose:
    """An object's pose in the world frame: position [m], quaternion ``[x, y, z, w]``, and
    whether it is still on the table."""

    name: str
    position: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]
    on_table: bool


class PhysicsWorld:
    """The simulation (module docstring).

    Args:
        physics: the compiled model.
        initial: every joint's starting position [rad] (also its first command).
        table_z: the table top [m], for telling fallen objects.
    """

    def __init__(self, physics: PhysicsModel, initial: Mapping[str, float], table_z: float) -> None:
        self.physics = physics
        self.model = physics.model
        self.data = mujoco.MjData(self.model)
        self._table_z = table_z
        self._qpos_index = np.asarray(physics.qpos, dtype=np.intp)
        self._object_index = np.asarray(
            [[a + i for i in range(7)] for a in physics.object_qpos], dtype=np.intp
        ).reshape(-1, 7)
        self._commands = {joint: float(initial[joint]) for joint in physics.joints}
        for joint, address in zip(physics.joints, physics.qpos, strict=True):
            self.data.qpos[address] = self._commands[joint]
        self._place_objects()
        self._apply_controls()
        mujoco.mj_forward(self.model, self.data)
        self.steps = 0
        """Physics steps taken."""

    @property
    def timestep(self) -> float:
        """The physics step [s]."""
        return float(self.model.opt.timestep)

    def command(self, commands: Mapping[str, float]) -> None:
        """New position commands [rad] for some joints (already checked and clipped)."""
        for joint, value in commands.items():
            self._commands[joint] = float(value)
        self._apply_controls()

    def step(self, n: int) -> None:
        """Advance ``n`` physics steps."""
        mujoco.mj_step(self.model, self.data, nstep=n)
        self.steps += n

    def reset_objects(self) -> None:
        """Put every object back where the scene starts it, at rest; clear a divergence by
        putting the robot at rest at its commands."""
        if self.diverged:
            mujoco.mj_resetData(self.model, self.data)
            for joint, address in zip(self.physics.joints, self.physics.qpos, strict=True):
                self.data.qpos[address] = self._commands[joint]
            self._apply_controls()
        self._place_objects()
        mujoco.mj_forward(self.model, self.data)

    @property
    def diverged(self) -> bool:
        """Whether the simulation became unstable (MuJoCo's bad-acceleration warning, or a
        non-finite state)."""
        bad = self.data.warning[int(mujoco.mjtWarning.mjWARN_BADQACC)].number > 0
        return bool(bad or not np.all(np.isfinite(self.data.qpos)))

    def positions(self) -> dict[str, float]:
        """Every joint's position [rad]."""
        values: list[float] = self.data.qpos[self._qpos_index].tolist()
        return dict(zip(self.physics.joints, values, strict=True))

    def objects(self) -> list[ObjectPose]:
        """Every object's pose now."""
        rows: list[list[float]] = self.data.qpos[self._object_index].tolist()
        low = self._table_z - FALL_DEPTH_M
        return [
            ObjectPose(obj.name, (x, y, z), (qx, qy, qz, qw), math.isfinite(z) and z > low)
            for obj, (x, y, z, qw, qx, qy, qz) in zip(self.physics.objects, rows, strict=True)
        ]

    def _place_objects(self) -> None:
        qpos, qvel = self.data.qpos, self.data.qvel
        for start, qa, va in zip(
            self.physics.object_start,
            self.physics.object_qpos,
            self.physics.object_qvel,
            strict=True,
        ):
            qpos[qa : qa + 7] = start
            qvel[va : va + 6] = 0.0

    def _apply_controls(self) -> None:
        ctrl = self.data.ctrl
        for joint, index in self.physics.actuators.items():
            value = self._commands[joint]
            j1 = _J2_TO_J1.get(joint)
            ctrl[index] = value if j1 is None else value + self._commands[j1]
