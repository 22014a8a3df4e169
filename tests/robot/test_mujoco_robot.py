"""MujocoRobot: the physics backend moves the robot as commanded, holds the objects on the
table, reports what falls off, puts the scene back, and gives the same states for the same
commands, bit for bit, however fast its thread runs."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import pytest

from mtrc.clock import VirtualClock
from mtrc.config import load_settings
from mtrc.errors import ConfigError, RefusedError, UnknownJointError
from mtrc.kinematics.description import HOME_POSE
from mtrc.kinematics.model import RobotModel
from mtrc.robot.axes import NonFiniteValueError
from mtrc.robot.backend import JointSample, RobotBackend
from mtrc.robot.physics.backend import MujocoRobot
from mtrc.scene_settings import DEFAULT_OBJECTS, SceneObject, SceneSettings
from mtrc.server.runtime import Runtime, axis_specs
from mtrc.touch.protocol import SceneReset
from mtrc.touch.server_messages import State

DT = 0.01
MODEL = RobotModel.build()
SPECS = axis_specs(MODEL)
A1 = "lwr_arm_0_joint"

KNOCK_SCENE = SceneSettings(
    table_x=(-0.35, 0.15),
    objects=(
        SceneObject(
            name="domino",
            shape="box",
            size=(0.04, 0.04, 0.16),
            mass=0.15,
            position=(0.12, -1.33),
        ),
    ),
)
"""A tall block 3 cm from the table's +x edge, in the path of the fingertips when the wrist is
flexed down and A1 swings the hand towards +x."""


def physics(scene: SceneSettings | None = None, wait: bool = True) -> MujocoRobot:
    scene = SceneSettings() if scene is None else scene
    robot = MujocoRobot(SPECS, HOME_POSE, VirtualClock(), scene, wait=wait)
    robot.connect()
    return robot


def clock_of(robot: MujocoRobot) -> VirtualClock:
    clock = robot._clock
    assert isinstance(clock, VirtualClock)
    return clock


def run(
    robot: MujocoRobot, seconds: float, command: Callable[[int], dict[str, float]] | None = None
) -> list[JointSample]:
    """Advance the clock in 10 ms steps, sending ``command(k)`` before each poll."""
    clock = clock_of(robot)
    samples: list[JointSample] = []
    for k in range(round(seconds / DT)):
        if command is not None:
            robot.send(command(k))
        samples += robot.poll(clock.advance(DT))
    return samples


def caught_up(robot: RobotBackend, now: float, poll: Callable[[float], object]) -> None:
    """Call ``poll(now)`` (the backend's or the Runtime's) until a backend that does not wait
    has returned its samples up to ``now`` (30 s at most)."""
    end = time.monotonic() + 30.0
    while (robot.last_stamp is None or robot.last_stamp < now - DT / 2) and time.monotonic() < end:
        poll(now)
        time.sleep(0.001)


def draining(robot: MujocoRobot, samples: list[JointSample]) -> Callable[[float], None]:
    """A poll that keeps what it gets in ``samples``."""

    def poll(now: float) -> None:
        samples.extend(robot.poll(now))

    return poll


def knock(k: int) -> dict[str, float]:
    """Flex the wrist down (fingertips at z ~ 1.09 m), then swing A1 by 0.3 rad over 2 s."""
    swing = 0.3 * min(max(k - 100, 0) / 200, 1.0)
    return {"WRJ1": 0.48, A1: HOME_POSE[A1] + swing}


def poses(robot: MujocoRobot) -> dict[str, Any]:
    return {o["name"]: o for o in robot.scene_state()["objects"]}


# --------------------------------------------------------------------------------------------
# The backend contract


def test_it_is_a_robot_backend_that_refuses_work_before_connect() -> None:
    robot = MujocoRobot(SPECS, HOME_POSE, VirtualClock(), SceneSettings(), wait=True)
    assert isinstance(robot, RobotBackend)
    with pytest.raises(RefusedError):
        robot.send({A1: 0.0})
    with pytest.raises(RefusedError):
        robot.poll(1.0)


def test_bad_commands_change_nothing() -> None:
    robot = physics()
    try:
        with pytest.raises(UnknownJointError):
            robot.send({"FFJ3": 0.5, "elbow": 1.0})
        with pytest.raises(NonFiniteValueError):
            robot.send({"FFJ3": 0.5, "MFJ3": math.nan})
        last = run(robot, 0.5)[-1].positions
        assert abs(last["FFJ3"] - HOME_POSE["FFJ3"]) < 1e-3
    finally:
        robot.close()


def test_samples_come_at_100_hz_on_the_clock_and_track_the_commands() -> None:
    robot = physics()
    try:
        target = {A1: HOME_POSE[A1] + 0.1, "FFJ3": 0.8, "THJ4": 0.6}
        samples = run(robot, 1.5, lambda k: target)
        assert len(samples) == 150
        assert [s.stamp for s in samples[:3]] == pytest.approx([0.01, 0.02, 0.03])
        assert set(samples[-1].positions) == {s.name for s in SPECS}
        for joint, value in target.items():
            assert samples[-1].positions[joint] == pytest.approx(value, abs=0.01)
    finally:
        robot.close()


def test_the_runtime_reads_initializing_then_ok_then_lost_when_the_physics_falls_behind() -> None:
    """Live (no waiting): the robot is ``initializing`` until 20 samples came, ``ok`` while
    the physics keeps up, ``lost`` when the clock runs 5 s ahead of it (its thread held, as a
    starved process would be: else a fast physics may catch up within the Runtime's poll),
    and ``ok`` again once it has caught up."""
    clock = VirtualClock()
    robot = MujocoRobot(SPECS, HOME_POSE, clock, SceneSettings(), wait=False)
    runtime = Runtime(load_settings(), clock, ik_inline=True, model=MODEL, backends=[robot])
    runtime.start()
    try:
        runtime.poll(clock.now())  # the physics' clock starts at 0: a sample is due at each DT
        assert runtime.state()["robot"] == "initializing"
        for _ in range(30):
            now = clock.advance(DT)
            caught_up(robot, now, runtime.poll)
        assert runtime.state()["robot"] == "ok"
        with robot._cond:  # the physics thread waits for this lock (reentrant for us)
            now = clock.advance(5.0)
            runtime.poll(now)
            assert runtime.state()["robot"] == "lost"
        caught_up(robot, now, runtime.poll)
        caught_up(robot, clock.advance(DT), runtime.poll)
        assert runtime.state()["robot"] == "ok"
    finally:
        runtime.close()


# --------------------------------------------------------------------------------------------
# Determinism


def test_the_same_commands_give_the_same_states_bit_for_bit_waiting_or_not() -> None:
    """Twice with ``poll`` waiting (replay) and once live: the same samples and object poses,
    although the live thread finishes its samples at other moments."""

    def close_hand(k: int) -> dict[str, float]:
        return {"FFJ3": min(k / 100, 1.2), "MFJ2": min(k / 80, 1.0), "WRJ1": 0.3, **knock(k)}

    results = []
    for wait in (True, True, False):
        robot = physics(KNOCK_SCENE, wait=wait)
        try:
            assert robot.poll(0.0) == []  # live, the sample grid starts at the first poll
            samples = run(robot, 2.0, close_hand)
            caught_up(robot, clock_of(robot).now(), draining(robot, samples))
            results.append(([(s.stamp, dict(s.positions)) for s in samples], poses(robot)))
        finally:
            robot.close()
    assert len(results[0][0]) == 200
    assert results[0] == results[1] == results[2]


# --------------------------------------------------------------------------------------------
# The scene


def test_the_objects_rest_on_the_table() -> None:
    robot = physics()
    try:
        run(robot, 2.0)
        scene = robot.scene_state()
        assert scene["detail"] is None
        assert [o["name"] for o in scene["objects"]] == [o.name for o in DEFAULT_OBJECTS]
        table_z = SceneSettings().table_z
        for obj, pose in zip(DEFAULT_OBJECTS, scene["objects"], strict=True):
            x, y, z = pose["position"]
            assert pose["on_table"]
            assert math.dist((x, y), obj.position) < 0.001, obj.name
            assert z == pytest.approx(table_z + obj.half_height, abs=0.003), obj.name
            assert pose["quaternion"][3] == pytest.approx(1.0, abs=1e-3), obj.name
    finally:
        robot.close()


def test_an_object_knocked_off_the_table_is_named_and_reset_puts_it_back() -> None:
    robot = physics(KNOCK_SCENE)
    try:
        run(robot, 4.0, knock)
        domino = poses(robot)["domino"]
        assert not domino["on_table"] and domino["position"][2] < 0.5
        assert robot.scene_state()["detail"] == (
            "The domino fell off the table; reset the scene to put it back."
        )
        robot.send({"WRJ1": 0.0})  # the fingers up, out of the way
        run(robot, 1.0)
        robot.reset_scene()
        run(robot, 0.5)
        domino = poses(robot)["domino"]
        assert domino["on_table"] and robot.scene_state()["detail"] is None
        assert domino["position"] == pytest.approx([0.12, -1.33, 0.97 + 0.08], abs=0.003)
    finally:
        robot.close()


def test_the_coupled_j1_and_j2_share_their_tendon_like_the_real_hand() -> None:
    """One drive moves J1 + J2; in free motion the coupling spring splits it equally, whatever
    split the targets asked for."""
    robot = physics()
    try:
        last = run(robot, 1.5, lambda k: {"FFJ2": 0.8, "FFJ1": 0.2, "MFJ2": 0.3, "MFJ1": 0.3})
        positions = last[-1].positions
        assert positions["FFJ2"] == pytest.approx(0.5, abs=0.01)
        assert positions["FFJ1"] == pytest.approx(0.5, abs=0.01)
        assert positions["MFJ2"] == pytest.approx(0.3, abs=0.01)
        assert positions["MFJ1"] == pytest.approx(0.3, abs=0.01)
    finally:
        robot.close()


# --------------------------------------------------------------------------------------------
# Through the Runtime and the settings


def test_the_runtime_shows_the_scene_and_resets_it_only_on_the_physics_backend() -> None:
    clock = VirtualClock()
    runtime = Runtime(load_settings(**{"robot.backend": "mujoco"}), clock, ik_inline=True)
    runtime.start()
    try:
        for _ in range(30):
            runtime.poll(clock.advance(DT))
        state = runtime.state()
        assert state["robot"] == "ok"
        frame = State.model_validate({**state, "role": "controller", "ack_t": None})
        assert frame.scene is not None
        assert [o.name for o in frame.scene.objects] == [o.name for o in DEFAULT_OBJECTS]
        runtime.handle(SceneReset(t=0.0), clock.now())
    finally:
        runtime.close()
    sim = Runtime(load_settings(), clock, ik_inline=True, model=MODEL)
    sim.start()
    try:
        assert sim.state()["scene"] is None
        with pytest.raises(RefusedError, match="no scene to reset"):
            sim.handle(SceneReset(t=0.0), clock.now())
    finally:
        sim.close()


@pytest.mark.parametrize(
    ("objects", "named"),
    [
        (
            [
                {
                    "name": "can",
                    "shape": "cylinder",
                    "size": [0.03],
                    "mass": 0.3,
                    "position": [0, -1],
                }
            ],
            "needs 2 size numbers",
        ),
        (
            [{"name": "can", "shape": "sphere", "size": [0.03], "mass": 0.3, "position": [2, -1]}],
            "is not on the table",
        ),
    ],
)
def test_a_bad_scene_is_refused_naming_the_problem(objects: list[Any], named: str) -> None:
    with pytest.raises(ConfigError, match=named) as info:
        load_settings(**{"scene.objects": objects})
    assert "scene" in str(info.value) and "'can'" in str(info.value)
    assert "\n" not in str(info.value)
