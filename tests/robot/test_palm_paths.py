"""Straight palm paths: ten 1 cm tele-op steps of the palm, tapped quickly one after the other,
move the palm along the straight line to the goal (within 1 cm of it, the palm tilting at most
3 degrees on the way), through the real Runtime, IK and the simulated robot."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest

from mtrc.clock import VirtualClock
from mtrc.config import load_settings
from mtrc.kinematics.description import PALM_NORMAL_IN_PALM
from mtrc.kinematics.model import RobotModel
from mtrc.server.runtime import Runtime
from mtrc.touch.protocol import parse_client_message


class Arm:
    """The arm screen on a Runtime with the simulated robot (virtual clock) [s, m]."""

    def __init__(self, model: RobotModel) -> None:
        self.model = model
        self.clock = VirtualClock(0.0)
        self.runtime = Runtime(load_settings(), self.clock, ik_inline=True, model=model)
        self.runtime.start()
        self.ticks = 0
        self.run(0.3)
        self.send("hello", width=2048, height=1536, px_per_mm=10.0, dpr=1)
        self.send("mode", mode="arm")
        self.send("interlock", engaged=True)

    def send(self, kind: str, **fields: Any) -> None:
        now = self.clock.now()
        message = parse_client_message(json.dumps({"type": kind, "t": now * 1000, **fields}))
        self.runtime.poll(now)
        self.runtime.handle(message, now)

    def run(self, seconds: float) -> None:
        """Let time pass tick by tick, heartbeats every 50 ms."""
        for _ in range(round(seconds * 100)):
            self.clock.advance(0.01)
            self.runtime.poll(self.clock.now())
            self.ticks += 1
            if self.ticks % 5 == 0:
                self.send("heartbeat")

    def palm(self) -> tuple[np.ndarray, np.ndarray]:
        """The measured palm position [m, world] and normal (unit vector, world)."""
        q = self.model.q_from_dict(self.runtime.axes.snapshot().as_dict("measured"))
        position, rotation = self.model.frame_pose(q, "palm")
        return np.array(position), np.array(rotation) @ np.array(PALM_NORMAL_IN_PALM)


@pytest.mark.parametrize(
    "step", [(0.01, 0.0, 0.0), (-0.01, 0.0, 0.0), (0.0, 0.01, 0.0), (0.0, 0.0, -0.01)]
)
def test_ten_quick_1_cm_steps_move_the_palm_straight_and_level(
    model: RobotModel, step: tuple[float, float, float]
) -> None:
    """From home, ten taps of a 1 cm step 50 ms apart: the palm ends 10 cm away (within
    1 mm), never more than 1 cm off the straight line on the way, and its normal turns at most
    3 degrees from where it started."""
    arm = Arm(model)
    start, normal = arm.palm()
    path = [(start, normal)]
    for _ in range(10):
        arm.send("arm", step=list(step))
        for _ in range(5):
            arm.run(0.01)
            path.append(arm.palm())
    for _ in range(1200):  # at most 12 s more
        arm.run(0.01)
        path.append(arm.palm())
        if np.linalg.norm(path[-1][0] - start - 10 * np.array(step)) < 1e-4:
            break
    positions = np.array([p for p, _ in path])
    normals = np.array([n for _, n in path])
    goal = start + 10 * np.array(step)
    assert np.linalg.norm(positions[-1] - goal) < 0.001
    along = (goal - start) / np.linalg.norm(goal - start)
    offsets = positions - start
    off_line = np.linalg.norm(offsets - np.outer(offsets @ along, along), axis=1)
    assert off_line.max() <= 0.01
    tilt = np.degrees(np.arccos(np.clip(normals @ normal, -1.0, 1.0)))
    assert tilt.max() <= 3.0
    arm.runtime.close()
