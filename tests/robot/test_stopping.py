"""Braking stops as an operator sees them (docs/protocol.md "Stopping"): for every stop cause, a
joint moving fast brakes along its motion, never turns back, and rests within its braking
distance; the robot then holds there. Runs the real Runtime with simulated arm and hand robots
(noise-free, so the measured values show the motion itself) on a virtual clock."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from mtrc.clock import VirtualClock
from mtrc.config import load_settings
from mtrc.kinematics.description import HOME_POSE
from mtrc.kinematics.model import RobotModel
from mtrc.robot.axes import AxisSpec
from mtrc.robot.backend import JointSample
from mtrc.robot.sim import DEFAULT_LAG_S, SimulatedRobot
from mtrc.server.runtime import Runtime, axis_specs
from mtrc.touch.protocol import parse_client_message

RATE = 100.0


class SilentSim(SimulatedRobot):
    """A simulated robot whose joint states can stop arriving (a bridge fault)."""

    silent = False

    def poll(self, now: float) -> list[JointSample]:
        stamp = self.last_stamp
        samples = super().poll(now)
        if not self.silent:
            return samples
        self._last_stamp = stamp  # nothing arrived
        return []


class Rig:
    """A controller driving a Runtime with separate arm and hand simulations [s, rad]."""

    def __init__(self, model: RobotModel) -> None:
        self.clock = VirtualClock(0.0)
        specs = axis_specs(model)
        self.spec = {s.name: s for s in specs}
        self.sims = {
            group: SilentSim(
                [s for s in specs if s.group == group],
                initial={s.name: HOME_POSE[s.name] for s in specs if s.group == group},
                clock=self.clock,
                noise_rad=0.0,
                name=group,
            )
            for group in ("arm", "hand")
        }
        self.runtime = Runtime(
            load_settings(),
            self.clock,
            ik_inline=True,
            model=model,
            backends=list(self.sims.values()),
        )
        self.runtime.start()
        self.last_beat = 0.0
        self.run(0.3)  # initialised

    def send(self, kind: str, **fields: Any) -> None:
        now = self.clock.now()
        message = parse_client_message(json.dumps({"type": kind, "t": now * 1000, **fields}))
        self.runtime.poll(now)
        self.runtime.handle(message, now)
        if kind in ("heartbeat", "interlock"):
            self.last_beat = now

    def tick(self, beat: bool = True) -> None:
        """One tick of time; a heartbeat every 50 ms if ``beat``."""
        self.clock.advance(1.0 / RATE)
        self.runtime.poll(self.clock.now())
        if beat and self.clock.now() - self.last_beat >= 0.05 - 1e-9:
            self.send("heartbeat")

    def run(self, seconds: float, beat: bool = True) -> None:
        for _ in range(round(seconds * RATE)):
            self.tick(beat)

    def measured(self, joint: str) -> float:
        return float(self.runtime.axes.snapshot().as_dict("measured")[joint])


def braking_distance(spec: AxisSpec, speed: float) -> float:
    """An upper bound of how far a jerk-limited brake from ``speed`` [rad/s] goes [rad]: the
    joint may still be accelerating at its motion limit a0, which takes a0 / j to undo (gaining
    a0^2 / 2j of speed), then it brakes at its stop deceleration d (ramping in d / j); plus the
    simulated servo's lag (the measured joint trails the command by speed * lag)."""
    a0, d, j = spec.acceleration, spec.stop_deceleration, spec.jerk
    top = speed + a0 * a0 / (2.0 * j)
    return top * a0 / j + top * (top / d + d / j) / 2.0 + speed * (DEFAULT_LAG_S + 2.0 / RATE)


def stop_by(cause: str, rig: Rig, joint: str) -> tuple[bool, float]:
    """Stop the robot by ``cause``; return whether heartbeats go on afterwards and how long
    the server takes to notice [s] (heartbeats: 250 ms; joint states: 200 ms)."""
    if cause == "interlock released":
        rig.send("interlock", engaged=False)
    elif cause == "heartbeats lost":
        return False, 0.25
    elif cause == "socket closed":
        rig.runtime.controller_lost(rig.clock.now())
    elif cause == "stop":
        rig.send("stop")
    elif cause == "speed scale drop":
        rig.send("speed_scale", value=0.1)
    elif cause == "bridge fault of the other group":
        other = "hand" if rig.spec[joint].group == "arm" else "arm"
        rig.sims[other].silent = True
        return True, 0.21
    else:
        raise AssertionError(cause)
    return True, 0.0


CAUSES = (
    "interlock released",
    "heartbeats lost",
    "socket closed",
    "stop",
    "speed scale drop",
    "bridge fault of the other group",
)
# (joint, velocity [rad/s], run time [s]): the hand's FFJ3 reaches its full 2 rad/s; the arm's
# A1, limited to 0.3 rad/s^2, speeds up for 3 s (its range allows little more before it must
# brake to stay inside its limits)
MOVES = (("lwr_arm_0_joint", -1.9, 3.0), ("FFJ3", 2.0, 0.3))


def _brake_and_record(rig: Rig, joint: str, beat: bool) -> list[float]:
    path = [rig.measured(joint)]
    for _ in range(round(4.0 * RATE)):  # within 2 s at rest, and 2 s to show it holds
        rig.tick(beat)
        path.append(rig.measured(joint))
    return path


@pytest.mark.parametrize(("joint", "velocity", "seconds"), MOVES)
@pytest.mark.parametrize("cause", CAUSES)
def test_every_stop_brakes_along_the_motion_and_rests_within_the_braking_distance(
    model: RobotModel, cause: str, joint: str, velocity: float, seconds: float
) -> None:
    """At speed, each stop cause: the measured joint moves on in its direction only (never
    back), is at rest within 2 s, no further than its braking distance, and stays there; the
    target shows that rest position."""
    rig = Rig(model)
    rig.send("interlock", engaged=True)
    rig.send("axis", joint=joint, velocity=velocity)
    rig.run(seconds)
    speed = abs(rig.runtime.axes.commanded_velocity()[joint])
    assert speed > (1.99 if joint == "FFJ3" else 0.85)  # really moving fast
    beat, notice = stop_by(cause, rig, joint)
    rig.run(notice, beat)
    speed = abs(rig.runtime.axes.commanded_velocity()[joint])
    path = np.array(_brake_and_record(rig, joint, beat))
    steps = np.diff(path) * math.copysign(1.0, velocity)
    assert np.all(steps >= -1e-12), f"the joint turned back by {-steps.min():.3g} rad"
    travelled = abs(path[-1] - path[0])
    assert travelled <= braking_distance(rig.spec[joint], speed)
    at_rest = round(2.0 * RATE)
    assert np.all(np.abs(path[at_rest:] - path[-1]) <= 1e-9), "not at rest 2 s after the stop"
    snap = rig.runtime.axes.snapshot()
    assert snap.as_dict("target")[joint] == snap.as_dict("current_target")[joint]
    assert abs(snap.as_dict("target")[joint] - path[-1]) < 1e-6
    rig.runtime.close()


@pytest.mark.parametrize(("joint", "velocity", "seconds"), MOVES)
def test_shutting_the_server_down_brakes_before_the_backends_close(
    model: RobotModel, joint: str, velocity: float, seconds: float
) -> None:
    """SIGINT/SIGTERM close the Runtime: it keeps ticking until the robot is at rest, so the
    backends get the whole braking ramp (never a jump back) before they close."""
    rig = Rig(model)
    rig.send("interlock", engaged=True)
    rig.send("axis", joint=joint, velocity=velocity)
    rig.run(seconds)
    sim = rig.sims[rig.spec[joint].group]
    commands: list[float] = []
    send: Callable[..., None] = sim.send

    def recording(values: dict[str, float]) -> None:
        commands.append(values[joint])
        send(values)

    sim.send = recording  # type: ignore[method-assign]
    start = sim.commanded[joint]
    rig.runtime.close(wait=rig.clock.advance)
    assert not rig.runtime.axes.braking
    path = np.array([start, *commands]) * math.copysign(1.0, velocity)
    assert np.all(np.diff(path) >= 0.0)
    assert len(commands) > 10  # a ramp, not one jump
    speed = abs(np.diff(path[:2])[0]) * RATE
    assert abs(path[-1] - path[0]) <= braking_distance(rig.spec[joint], speed)


def test_a_lost_group_holds_its_last_measured_values_and_the_other_group_brakes(
    model: RobotModel,
) -> None:
    """When the arm's joint states stop, the arm's targets become its last measured values (no
    commands go to it); the hand, moving, brakes to rest instead of jumping back."""
    rig = Rig(model)
    rig.send("interlock", engaged=True)
    rig.send("axis", joint="FFJ3", velocity=2.0)
    rig.send("axis", joint="lwr_arm_0_joint", velocity=-1.0)
    rig.run(0.3)
    rig.sims["arm"].silent = True
    last_arm = rig.measured("lwr_arm_0_joint")
    hand_before = rig.measured("FFJ3")
    rig.run(1.0)
    snap = rig.runtime.axes.snapshot()
    assert snap.status == "lost"
    assert snap.as_dict("target")["lwr_arm_0_joint"] == last_arm
    assert snap.as_dict("target")["FFJ3"] == snap.as_dict("current_target")["FFJ3"]
    assert snap.as_dict("target")["FFJ3"] > hand_before  # braked forwards, did not jump back
    rig.runtime.close()
