"""The Runtime: controller messages move the simulated robot as the page expects, the robot
stops when the interlock, the heartbeats or the socket go, refused messages change nothing,
and ``state``/``welcome`` carry docs/protocol.md's fields."""

from __future__ import annotations

import json
import math
import re
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mtrc.clock import VirtualClock
from mtrc.config import load_settings
from mtrc.errors import MtrcError, RefusedError
from mtrc.kinematics.description import HOME_PALM_POSITION
from mtrc.kinematics.model import RobotModel
from mtrc.names import ALL_JOINTS, ARM_JOINTS, COUPLED_J1
from mtrc.robot.backend import JointSample
from mtrc.robot.sim import SimulatedRobot
from mtrc.server.runtime import (
    HEARTBEAT_TIMEOUT_S,
    NO_SYNERGY_DATA,
    Runtime,
    axis_manager,
    axis_specs,
    create_backends,
)
from mtrc.touch.protocol import MODES, parse_client_message
from mtrc.touch.server_messages import State, Welcome

SYNERGIES = Path(__file__).resolve().parents[1] / "logs" / "synergies"
HELLO = {"type": "hello", "width": 2048, "height": 1536, "px_per_mm": 264 / 25.4, "dpr": 1}


class Page:
    """A controller page talking to a Runtime on a virtual clock [s]."""

    def __init__(self, model: RobotModel, synergies: Path | None = SYNERGIES, **keys: Any):
        overrides = {"synergies.directory": synergies, **keys}
        self.settings = load_settings(**overrides)
        self.clock = VirtualClock(0.0)
        self.runtime = Runtime(self.settings, self.clock, ik_inline=True, model=model)
        self.runtime.start()
        self.last_beat = 0.0

    def at(self, t: float) -> Page:
        """Let time run to ``t`` [s] (the Runtime polled as the server would)."""
        while self.clock.now() < t:
            step = min(t, self.runtime.next_due())
            self.clock.set(max(step, self.clock.now()))
            self.runtime.poll(self.clock.now())
        return self

    def wait(self, seconds: float, beat: bool = True) -> Page:
        """Let ``seconds`` pass, sending heartbeats every 50 ms if ``beat``."""
        end = self.clock.now() + seconds
        while beat and self.last_beat + 0.05 <= end:
            self.at(self.last_beat + 0.05)
            self.send("heartbeat")
        return self.at(end)

    def send(self, kind: str, **fields: Any) -> None:
        now = self.clock.now()
        if kind == "heartbeat":
            self.last_beat = now
        message = parse_client_message(json.dumps({"type": kind, "t": now * 1000, **fields}))
        self.runtime.poll(now)
        self.runtime.handle(message, now)

    def engage(self) -> None:
        self.send("interlock", engaged=True)
        self.last_beat = self.clock.now()

    def pointers(self, *events: tuple[int, str, float, float]) -> None:
        self.send(
            "pointers", events=[{"id": i, "phase": p, "x": x, "y": y} for i, p, x, y in events]
        )

    def joints(self, field: str = "target") -> dict[str, float]:
        state = self.runtime.state()
        return dict(zip(state["joints"]["names"], state["joints"][field], strict=True))

    def brakes_to_rest(self) -> bool:
        """A braking stop (docs/protocol.md "Stopping"): the targets are fixed at once; every
        current target moves on towards its target only (never back) until it is there, within
        2 s; then the robot holds (targets == current targets, within float rounding)."""
        targets = np.array(self.runtime.axes.snapshot().target)
        path = [np.array(self.runtime.axes.snapshot().current_target)]
        for _ in range(200):
            self.wait(0.01)  # heartbeats go on: the interlock, if engaged, stays
            path.append(np.array(self.runtime.axes.snapshot().current_target))
        steps = np.diff(np.array(path), axis=0) * np.sign(targets - path[0])
        snap = self.runtime.axes.snapshot()
        return bool(
            np.all(steps >= -1e-12)
            and np.allclose(snap.target, targets, atol=1e-9)
            and snap.target == snap.current_target
            and not self.runtime.axes.braking
        )


@pytest.fixture
def page(model: RobotModel) -> Iterator[Page]:
    p = Page(model)
    p.send("hello", **{k: v for k, v in HELLO.items() if k != "type"})
    p.at(0.3)  # the simulated robot's first 20 samples: initialised
    yield p
    p.runtime.close()


def _flexion(joints: dict[str, float]) -> float:
    return sum(joints[f"{f}J{j}"] for f in ("FF", "MF", "RF", "LF") for j in (2, 3))


def _pinch(page: Page, start: float, end: float, frames: int = 30) -> None:
    """A two-finger gesture around the screen's middle, its size going from ``start`` to
    ``end`` [px] (the fingers level, so the orientation stays)."""
    for k in range(frames + 1):
        half = (start + (end - start) * k / frames) / 2
        page.pointers((1, "move", 1024 - half, 768), (2, "move", 1024 + half, 768))
        page.wait(0.012)


def _two_fingers(page: Page, size: float = 900.0) -> None:
    page.pointers((1, "down", 1024 - size / 2, 768), (2, "down", 1024 + size / 2, 768))
    page.wait(0.3)  # the settle lock ends


# --------------------------------------------------------------------------------------------
# welcome and state


def test_welcome_describes_joints_synergies_and_modes(page: Page) -> None:
    """``welcome`` lists every joint with its group, limits and speed (the coupled J1 joints
    naming their J2), the loaded synergies and the screens, and validates as the protocol's
    Welcome with a role added."""
    welcome = page.runtime.welcome()
    Welcome.model_validate({**welcome, "role": "controller"})
    assert [j["name"] for j in welcome["joints"]] == list(ALL_JOINTS)
    assert {j["group"] for j in welcome["joints"][:7]} == {"arm"}
    assert all(j["lower"] < j["upper"] and j["max_velocity"] > 0 for j in welcome["joints"])
    assert {j["name"]: j["coupled_to"] for j in welcome["joints"] if j["coupled_to"]} == COUPLED_J1
    assert welcome["synergies"] == [f"g{i}" for i in range(1, 9)]
    assert welcome["modes"] == list(MODES)


def test_state_is_json_safe_before_the_robot_is_measured(model: RobotModel) -> None:
    """Before the first joint states, ``state`` says initializing with null joint values (no
    NaN); once the simulated robot has sent 20 samples it is ok and holds the home pose."""
    p = Page(model)
    state = p.runtime.state()
    assert state["robot"] == "initializing" and not state["initialized"]
    assert state["joints"]["measured"] == [None] * len(ALL_JOINTS)
    json.dumps(state, allow_nan=False)
    State.model_validate({**state, "role": "observer", "ack_t": None})
    p.at(0.25)
    state = p.runtime.state()
    assert state["robot"] == "ok" and state["initialized"] and state["interlock"] is False
    json.dumps(state, allow_nan=False)
    State.model_validate({**state, "role": "controller", "ack_t": None})
    q = model.q_from_dict(
        dict(zip(state["joints"]["names"], state["joints"]["measured"], strict=True))
    )
    assert np.allclose(model.frame_pose(q, "palm")[0], HOME_PALM_POSITION, atol=0.005)
    p.runtime.close()


# --------------------------------------------------------------------------------------------
# synergy screens


def test_pinch_closes_the_hand_while_the_interlock_is_held(page: Page) -> None:
    """In the absolute synergy screen a pinch closes the hand's targets and the hand follows;
    spreading opens them again."""
    page.send("mode", mode="synergy_absolute")
    page.send("synergy", name="g1")
    page.engage()
    _two_fingers(page)
    opened = page.joints()
    _pinch(page, 900.0, 250.0)
    closed = page.joints()
    assert _flexion(closed) > _flexion(opened) + 0.5
    page.wait(1.0)
    assert _flexion(page.joints("measured")) == pytest.approx(_flexion(closed), abs=0.05)
    _pinch(page, 250.0, 1100.0)
    assert _flexion(page.joints()) < _flexion(closed) - 0.5


def test_presets_need_the_interlock(page: Page) -> None:
    """The amplitude buttons are refused while the interlock is released and change nothing;
    held, they set all amplitudes to 50 or 0 and the hand targets with them."""
    page.send("mode", mode="synergy_relative")
    before = (page.runtime.state()["amplitudes"], page.joints())
    with pytest.raises(RefusedError):
        page.send("amplitudes", preset="max")
    assert (page.runtime.state()["amplitudes"], page.joints()) == before
    page.engage()
    page.send("amplitudes", preset="max")
    assert page.runtime.state()["amplitudes"] == [50.0, 50.0, 50.0]
    assert page.joints() != before[1]


def test_no_synergy_data_says_so_once_per_visit(model: RobotModel, tmp_path: Path) -> None:
    """Without synergy files the synergy screens report one clear error (the first pointers
    frame, not taken), then follow the fingers without moving anything; the buttons are
    refused each time; ``welcome`` lists no synergy."""
    p = Page(model, synergies=tmp_path / "missing")
    p.at(0.3)
    p.engage()
    assert p.runtime.welcome()["synergies"] == []
    p.send("mode", mode="synergy_absolute")
    before = p.joints()
    with pytest.raises(RefusedError, match="no synergy data: run `mtrc synergies build`"):
        p.pointers((1, "down", 100, 100))
    assert p.runtime.state()["gestures"] == []
    p.pointers((2, "down", 500, 500))  # no second error
    assert len(p.runtime.state()["gestures"]) == 1
    for kind, fields in (("synergy", {"name": "g1"}), ("amplitudes", {"preset": "max"})):
        with pytest.raises(RefusedError) as refused:
            p.send(kind, **fields)
        assert refused.value.detail.startswith(NO_SYNERGY_DATA)
    assert p.joints() == before
    p.runtime.close()


# --------------------------------------------------------------------------------------------
# stopping


def test_releasing_the_interlock_stops_the_robot_mid_gesture(page: Page) -> None:
    """Released mid-pinch: the hand brakes to rest and holds there, the interlock reads false,
    the fingers' further moves change no target, and engaging again resumes nothing until the
    gesture moves."""
    page.send("mode", mode="synergy_absolute")
    page.engage()
    _two_fingers(page)
    _pinch(page, 900.0, 600.0, frames=10)
    page.send("interlock", engaged=False)
    assert page.runtime.state()["interlock"] is False and page.brakes_to_rest()
    frozen = page.joints()
    _pinch(page, 600.0, 250.0, frames=10)
    assert page.joints() == frozen
    page.engage()
    page.wait(0.2)
    assert page.joints() == frozen
    _pinch(page, 250.0, 400.0, frames=5)
    assert page.joints() != frozen


def test_heartbeat_loss_stops_the_robot_after_250_ms(page: Page) -> None:
    """With heartbeats every 50 ms the interlock stays engaged; when they stop, the robot stops
    250 ms after the last one (not before) and the interlock reads false until engaged again."""
    page.engage()
    page.send("axis", joint="FFJ3", velocity=0.5)
    page.wait(1.0)
    assert page.runtime.interlock
    last = page.last_beat
    page.at(last + HEARTBEAT_TIMEOUT_S - 0.001)
    assert page.runtime.interlock
    page.at(last + HEARTBEAT_TIMEOUT_S)
    assert not page.runtime.interlock and page.brakes_to_rest()
    page.send("heartbeat")  # a late heartbeat does not engage again
    assert not page.runtime.interlock
    page.engage()
    assert page.runtime.interlock


def test_the_watchdog_judges_on_ticks_and_messages_so_a_replay_agrees(page: Page) -> None:
    """The heartbeat watchdog stops the robot on the first AxisManager tick or message after the
    deadline, never at the moment the server's drive task happens to poll: so a replay of the
    log (which polls only at the messages' receive times) stops it at the same moment."""
    page.engage()
    page.wait(0.2)
    beat = page.last_beat + 0.003  # off the 10 ms grid
    page.at(beat)
    page.send("heartbeat")
    page.runtime.poll(beat + HEARTBEAT_TIMEOUT_S + 0.001)  # past the deadline, between ticks
    assert page.runtime.interlock
    page.clock.set(beat + HEARTBEAT_TIMEOUT_S + 0.002)
    page.send("heartbeat")  # a message past the deadline: judged first, so too late
    assert not page.runtime.interlock


def test_a_closed_socket_stops_the_robot_and_lifts_the_fingers(page: Page) -> None:
    """``controller_lost``: the robot brakes to rest, the interlock reads false, no gesture is
    left."""
    page.send("mode", mode="synergy_absolute")
    page.engage()
    page.pointers((1, "down", 500, 500), (2, "down", 900, 600))
    page.send("axis", joint="lwr_arm_0_joint", velocity=0.3)
    page.wait(0.2)
    page.runtime.controller_lost(page.clock.now())
    assert page.runtime.state()["gestures"] == []
    assert not page.runtime.interlock and page.brakes_to_rest()


def test_stop_brakes_to_rest_and_all_zero_needs_the_interlock(page: Page) -> None:
    """``stop`` brakes the robot to rest, refusing moves until then; ``all_zero`` is refused
    while released (nothing changes) and, held, sets every target to 0 within its limits."""
    page.send("mode", mode="axes")
    before = page.joints()
    with pytest.raises(RefusedError):
        page.send("all_zero", confirm=True)
    with pytest.raises(RefusedError):
        page.send("axis", joint="MFJ3", velocity=0.5)
    assert page.joints() == before
    page.engage()
    page.send("axis", joint="MFJ3", velocity=1.0)
    page.wait(0.3)
    assert page.joints()["MFJ3"] > before["MFJ3"] + 0.2
    page.send("stop")
    with pytest.raises(RefusedError, match="braking"):
        page.send("axis", joint="MFJ3", velocity=0.5)
    assert page.brakes_to_rest()
    page.send("all_zero", confirm=True)
    for spec in page.runtime.axes.specs:
        assert page.joints()[spec.name] == min(max(0.0, spec.lower), spec.upper)


def _visible(page: Page) -> str:
    state = page.runtime.state()
    return json.dumps({k: v for k, v in state.items() if k not in ("t", "ik")})


def test_a_refused_message_changes_nothing(page: Page) -> None:
    """Messages the Runtime refuses raise a RefusedError and leave the state as it was;
    ``control`` is accepted and ignored."""
    page.send("mode", mode="arm")
    page.send("control", take=True)
    before = _visible(page)
    for kind, fields in (
        ("arm", {"step": [0.01, 0, 0]}),
        ("arm", {"home": True}),
        ("plane", {"offset": [0, 0, 0.01]}),
        ("axis", {"joint": "FFJ3", "velocity": 0.2}),
        ("all_zero", {"confirm": True}),
        ("amplitudes", {"preset": "zero"}),
    ):
        with pytest.raises(RefusedError):
            page.send(kind, **fields)
        assert _visible(page) == before


# --------------------------------------------------------------------------------------------
# the live speed scale (additive extension of docs/protocol.md)


def _speed(page: Page, joint: str, seconds: float) -> float:
    """How fast ``joint``'s current target moves over the next ``seconds`` [rad/s]."""
    start = page.joints("current_target")[joint]
    page.wait(seconds)
    return abs(page.joints("current_target")[joint] - start) / seconds


def test_speed_scale_slows_a_move_in_progress(page: Page) -> None:
    """Lowering the speed scale mid-move below a joint's speed brakes the robot to rest
    (docs/protocol.md "Stopping"); lowering it above the speeds slows All Zero's move without a
    stop; later moves go at the new fraction of their maximum speed; ``state.speed_scale``
    shows the new value under the configured maximum."""
    page.send("mode", mode="axes")
    page.engage()
    specs = {spec.name: spec for spec in page.runtime.axes.specs}
    page.send("axis", joint="FFJ3", velocity=10.0)  # as fast as allowed
    page.wait(0.3)
    assert _speed(page, "FFJ3", 0.05) == pytest.approx(specs["FFJ3"].max_velocity, rel=0.02)
    page.send("speed_scale", value=0.25)
    assert page.runtime.state()["speed_scale"] == {"value": 0.25, "max": 1.0}
    assert page.runtime.axes.braking and page.brakes_to_rest()
    page.send("axis", joint="FFJ3", velocity=-10.0)
    page.wait(0.2)
    assert _speed(page, "FFJ3", 0.1) == pytest.approx(0.25 * specs["FFJ3"].max_velocity, rel=0.02)
    page.send("axis", joint="FFJ3", velocity=0.0)
    page.wait(0.5)
    page.send("all_zero", confirm=True)
    start, goal = page.joints("current_target"), page.joints()
    arm = max(ARM_JOINTS, key=lambda name: abs(goal[name] - start[name]))
    assert abs(goal[arm] - start[arm]) > 1.0, "All Zero should move an arm joint far"
    page.wait(1.0)
    page.send("speed_scale", value=0.3)  # above every joint's speed so far: no stop
    assert not page.runtime.axes.braking
    top = max(_speed(page, arm, 0.1) for _ in range(30))
    assert top == pytest.approx(0.3 * specs[arm].max_velocity, rel=0.05)


def test_speed_scale_above_the_configured_ceiling_is_refused(model: RobotModel) -> None:
    """With ``axes.speed_scale = 0.5`` a page may go down to any fraction but not above 0.5:
    0.8 is refused with a sentence naming both numbers and changes nothing; 0.5 itself is
    accepted."""
    p = Page(model, **{"axes.speed_scale": 0.5})
    p.send("hello", **{k: v for k, v in HELLO.items() if k != "type"})
    p.at(0.3)
    p.engage()
    p.send("speed_scale", value=0.2)
    before = _visible(p)
    with pytest.raises(RefusedError) as refused:
        p.send("speed_scale", value=0.8)
    assert "0.8" in refused.value.detail and "0.5" in refused.value.detail
    assert _visible(p) == before
    assert p.runtime.state()["speed_scale"] == {"value": 0.2, "max": 0.5}
    assert p.runtime.axes.max_speed("FFJ3") == pytest.approx(
        0.2 * p.runtime.axes.specs[ALL_JOINTS.index("FFJ3")].max_velocity
    )
    p.send("speed_scale", value=0.5)
    assert p.runtime.state()["speed_scale"] == {"value": 0.5, "max": 0.5}
    p.runtime.close()


def test_speed_scale_works_without_the_interlock_and_outlives_the_controller(
    page: Page,
) -> None:
    """The scale may be lowered with the interlock released (nothing moves); it stays when
    the controller's socket closes (server-wide, like the robot), so the next move is slow;
    ``welcome`` keeps reporting the configured maximum speeds."""
    welcome = page.runtime.welcome()
    before = page.joints()
    page.send("speed_scale", value=0.1)
    assert page.joints() == before and not page.runtime.interlock
    page.runtime.controller_lost(page.clock.now())
    state = page.runtime.state()
    assert state["speed_scale"] == {"value": 0.1, "max": 1.0}
    State.model_validate({**state, "role": "observer", "ack_t": None})
    assert page.runtime.welcome() == welcome
    page.engage()
    page.send("axis", joint="MFJ3", velocity=10.0)
    max_velocity = page.runtime.axes.specs[ALL_JOINTS.index("MFJ3")].max_velocity
    page.wait(0.1)  # ramping up
    assert _speed(page, "MFJ3", 0.1) == pytest.approx(0.1 * max_velocity, rel=0.15)


# --------------------------------------------------------------------------------------------
# arm and fingertips


def test_arm_steps_and_home_move_the_palm(page: Page, model: RobotModel) -> None:
    """Tele-op steps move the palm target by 1 cm from the measured palm and the arm follows;
    home sends it to (0, y_min, z_max) and the arm gets there; every state shows the target."""
    page.send("mode", mode="arm")
    page.engage()
    start = model.frame_pose(model.q_from_dict(page.joints("measured")), "palm")[0]
    for _ in range(3):
        page.send("arm", step=[0.01, 0.0, -0.01])
        page.wait(1.5)
    palm = page.runtime.state()["palm"]
    assert np.allclose(palm, start + np.array([0.03, 0.0, -0.03]), atol=1e-9)
    reached = model.frame_pose(model.q_from_dict(page.joints("measured")), "palm")[0]
    assert np.linalg.norm(reached - np.array(palm)) < 0.001
    assert page.runtime.state()["ik"]["ok"] is True
    page.send("arm", home=True)
    page.wait(6.0)
    assert page.runtime.state()["palm"] == [0.0, -1.2, 1.17]
    reached = model.frame_pose(model.q_from_dict(page.joints("measured")), "palm")[0]
    assert np.linalg.norm(reached - np.array(HOME_PALM_POSITION)) < 0.001


def test_stop_clears_the_palm_target(page: Page) -> None:
    """After ``stop`` no palm target is left; the next step starts where the arm stopped."""
    page.send("mode", mode="arm")
    page.engage()
    page.send("arm", step=[0.01, 0.0, 0.0])
    page.send("stop")
    assert page.runtime.state()["palm"] is None


def test_fingertips_follow_the_fingers(page: Page, model: RobotModel) -> None:
    """In the fingertip screen two fingers become thtip and fftip goals on the plane, the
    robot's fingertips get there with the palm in the safe box, and a plane move shifts the
    goals."""
    page.send("mode", mode="fingertips")
    page.engage()
    page.pointers((1, "down", 400.0, 900.0), (2, "down", 620.0, 300.0))
    page.wait(15.0)  # the arm approaches in 2 cm legs, each from rest
    tips = page.runtime.state()["fingertips"]
    assert [t["link"] for t in tips] == ["thtip", "fftip"]
    q = model.q_from_dict(page.joints("measured"))
    for tip in tips:
        assert np.linalg.norm(model.frame_pose(q, tip["link"])[0] - tip["world"]) < 0.005
    page.send("plane", offset=[0.0, 0.0, 0.01])
    moved = page.runtime.state()["fingertips"]
    assert moved[0]["world"][2] == pytest.approx(tips[0]["world"][2] + 0.01)


# --------------------------------------------------------------------------------------------
# time, backends, lifecycle


def test_poll_runs_whole_ticks_and_next_due_is_the_next_tick(page: Page) -> None:
    """``poll`` catches up in whole ticks at axes.rate_hz; ``next_due`` is the next tick, or an
    earlier settle-lock end."""
    page.engage()
    page.send("axis", joint="FFJ3", velocity=1.0)
    reference = axis_manager(page.runtime.model, page.settings)  # the same axes, ticked here
    reference.set_speed_scale(page.runtime.axes.speed_scale)
    for _ in range(20):
        reference.measure(page.runtime.axes.snapshot().as_dict("current_target"))
    reference.set_interlock(True)
    reference.start_moving("FFJ3", 1.0)
    t0 = page.clock.now()
    page.clock.set(t0 + 0.1)
    page.runtime.poll(t0 + 0.1)
    after = []
    for _ in range(10):
        reference.tick()
        after.append(reference.snapshot().as_dict("current_target")["FFJ3"])
    # 10 ticks (9 depending on the grid) of the same generator
    assert page.joints("current_target")["FFJ3"] in after[-2:]
    due = page.runtime.next_due()
    assert page.clock.now() < due <= page.clock.now() + 0.01 + 1e-9


def test_backends_follow_the_robot_settings(model: RobotModel) -> None:
    """The default is one simulated robot for arm and hand; arm and hand may sit on different
    backends (one bridge per backend name, created by the registry, not yet connected); the
    hand on FRI, which drives the arm only, is a configuration error naming the fix."""
    clock = VirtualClock()
    (sim,) = create_backends(load_settings(), model, clock)
    assert isinstance(sim, SimulatedRobot) and sim.joints == ALL_JOINTS
    fri, hand = create_backends(load_settings(**{"robot.arm_backend": "fri"}), model, clock)
    assert (fri.name, fri.joints, fri.last_stamp) == ("fri:arm", ARM_JOINTS, None)
    assert isinstance(hand, SimulatedRobot) and hand.joints == ALL_JOINTS[len(ARM_JOINTS) :]
    with pytest.raises(MtrcError, match="another backend"):
        create_backends(load_settings(**{"robot.backend": "fri"}), model, clock)


class Wrapped:
    """A backend around a simulated robot whose ``poll`` decides which samples pass."""

    def __init__(self, inner: SimulatedRobot) -> None:
        self.inner = inner
        self.name = inner.name
        self.joints = inner.joints
        self.last_stamp: float | None = None
        self.problem: str | None = None
        self.connect, self.close, self.send = inner.connect, inner.close, inner.send


class Silenceable(Wrapped):
    """A backend whose joint states can be held back, like a robot that falls silent."""

    def __init__(self, inner: SimulatedRobot, silent: bool = False) -> None:
        super().__init__(inner)
        self.silent = silent

    def poll(self, now: float) -> list[JointSample]:
        samples = self.inner.poll(now)
        if self.silent:
            return []
        if samples:
            self.last_stamp = samples[-1].stamp
        return samples


def test_a_backend_that_falls_silent_makes_the_robot_lost_once_and_then_starts_afresh(
    model: RobotModel,
) -> None:
    """A backend that has not sent yet keeps the robot initializing (not lost); when its
    samples stop for more than 200 ms the robot is lost, once per silence (its joints stop,
    targets are refused); when they return, 20 fresh samples make it ok again. Meanwhile
    ``state.robot_detail`` says in words what is missing, with the problem the backend
    reports."""
    clock = VirtualClock()
    specs = axis_specs(model)
    home = dict(zip(ALL_JOINTS, model.home().tolist(), strict=True))

    def sim(group: str) -> SimulatedRobot:
        mine = [s for s in specs if s.group == group]
        return SimulatedRobot(mine, initial={s.name: home[s.name] for s in mine}, clock=clock)

    arm, hand = Silenceable(sim("arm")), Silenceable(sim("hand"), silent=True)
    runtime = Runtime(load_settings(), clock, ik_inline=True, model=model, backends=[arm, hand])
    losses: list[tuple[str, ...]] = []
    lose = runtime.axes.lose_robot

    def counted(joints: Any = None) -> None:
        losses.append(tuple(joints or ()))
        lose(joints)

    runtime.axes.lose_robot = counted  # type: ignore[method-assign]

    def run(seconds: float) -> str:
        end = clock.now() + seconds
        while clock.now() < end:
            clock.set(min(end, runtime.next_due()))
            runtime.poll(clock.now())
        return str(runtime.state()["robot"])

    runtime.start()
    assert run(1.0) == "initializing" and losses == []
    assert runtime.state()["robot_detail"] == "sim: no joint states yet"
    hand.silent = False
    assert run(0.3) == "ok"
    assert runtime.state()["robot_detail"] is None
    hand.silent, hand.problem = True, "the hand's bus does not answer"
    assert run(1.0) == "lost"
    assert losses == [hand.joints]
    assert re.fullmatch(
        r"sim: no joint states for 1\.[01] s \(the hand's bus does not answer\)",
        str(runtime.state()["robot_detail"]),
    )
    now = clock.now()
    runtime.handle(parse_client_message('{"type":"interlock","t":0,"engaged":true}'), now)
    with pytest.raises(RefusedError, match="stopped arriving"):
        runtime.handle(
            parse_client_message('{"type":"axis","t":0,"joint":"FFJ3","velocity":0.5}'), now
        )
    hand.silent, hand.problem = False, None
    assert run(0.1) == "lost"  # 10 of 20 fresh samples
    assert runtime.state()["robot_detail"] == "joint states are back: collecting 20 fresh ones"
    assert run(0.2) == "ok" and losses == [hand.joints]
    runtime.close()


class Lagging(Wrapped):
    """A backend whose joint states arrive ``lag`` seconds late (a link that lags, a physics
    that falls behind): every sample comes, but only once it is that old."""

    def __init__(self, inner: SimulatedRobot, lag: float = 0.0) -> None:
        super().__init__(inner)
        self.lag = lag
        self._held: list[JointSample] = []

    def poll(self, now: float) -> list[JointSample]:
        self._held += self.inner.poll(now)
        due = [s for s in self._held if s.stamp <= now - self.lag + 1e-9]
        self._held = self._held[len(due) :]
        if due:
            self.last_stamp = due[-1].stamp
        return due


def test_late_joint_states_keep_the_robot_lost_until_they_are_current_again(
    model: RobotModel,
) -> None:
    """Joint states that lag 1 s behind make the robot lost, and it stays lost while they
    keep lagging, although far more than 20 of them arrive (they must not re-initialise it on
    states a second old: targets stay refused); once they are current again it is ok."""
    clock = VirtualClock()
    specs = axis_specs(model)
    home = dict(zip(ALL_JOINTS, model.home().tolist(), strict=True))
    robot = Lagging(SimulatedRobot(specs, initial=home, clock=clock))
    runtime = Runtime(load_settings(), clock, ik_inline=True, model=model, backends=[robot])

    def run(seconds: float) -> list[str]:
        seen = []
        end = clock.now() + seconds
        while clock.now() < end:
            clock.set(min(end, runtime.next_due()))
            runtime.poll(clock.now())
            seen.append(str(runtime.state()["robot"]))
        return seen

    runtime.start()
    assert run(0.5)[-1] == "ok"
    robot.lag = 1.0
    seen = run(3.0)
    assert "lost" in seen and seen[-1] == "lost"
    assert "ok" not in seen[seen.index("lost") :], "late joint states re-initialised the robot"
    now = clock.now()
    runtime.handle(parse_client_message('{"type":"interlock","t":0,"engaged":true}'), now)
    with pytest.raises(RefusedError, match="stopped arriving"):
        runtime.handle(
            parse_client_message('{"type":"axis","t":0,"joint":"FFJ3","velocity":0.5}'), now
        )
    robot.lag = 0.0
    assert run(0.3)[-1] == "ok"
    runtime.close()


def test_close_holds_the_robot_and_closes_the_backends(model: RobotModel) -> None:
    """``close`` stops the robot and holds it, then closes the backends: with a ``wait`` it
    ticks on (waiting for each tick) until the braking stop is over, so the robot gets the
    whole ramp and holds where it came to rest."""
    clock = VirtualClock()
    sim = SimulatedRobot(
        axis_specs(model),
        initial=dict(zip(ALL_JOINTS, model.home().tolist(), strict=True)),
        clock=clock,
    )
    runtime = Runtime(load_settings(), clock, ik_inline=True, model=model, backends=[sim])
    runtime.start()
    clock.set(0.3)
    runtime.poll(0.3)
    runtime.handle(parse_client_message('{"type":"interlock","t":0,"engaged":true}'), 0.3)
    runtime.handle(
        parse_client_message('{"type":"axis","t":0,"joint":"lwr_arm_0_joint","velocity":0.5}'),
        0.3,
    )
    clock.set(1.5)
    runtime.poll(1.5)
    runtime.close(wait=clock.advance)
    snap = runtime.axes.snapshot()
    assert snap.target == snap.current_target and not snap.interlock
    assert sim.commanded["lwr_arm_0_joint"] == pytest.approx(snap.target[0])
    with pytest.raises(RefusedError):
        sim.poll(1.0)  # closed


def test_ik_in_a_worker_process_moves_the_arm(model: RobotModel) -> None:
    """With the IK in its worker process (the live server's set-up) a tele-op step is answered
    through ``poll`` and the arm's targets change; ``close`` ends the worker. The Runtime's
    clock is virtual, 10 ms per round, so a loaded machine cannot starve the heartbeats."""
    clock = VirtualClock(0.0)
    runtime = Runtime(load_settings(), clock, model=model)
    runtime.start()

    def beat() -> None:
        clock.set(clock.now() + 0.01)
        runtime.poll(clock.now())
        runtime.handle(parse_client_message('{"type":"heartbeat","t":0}'), clock.now())

    try:
        while not runtime.axes.initialized:
            beat()
        runtime.handle(
            parse_client_message('{"type":"interlock","t":0,"engaged":true}'), clock.now()
        )
        before = runtime.axes.snapshot().target[: len(ARM_JOINTS)]
        runtime.handle(parse_client_message('{"type":"arm","t":0,"step":[0.01,0,0]}'), clock.now())
        deadline = time.monotonic() + 120.0
        while runtime.state()["ik"] is None and time.monotonic() < deadline:
            beat()
            time.sleep(0.01)  # the worker process solves meanwhile
        assert runtime.state()["ik"]["ok"] is True
        assert runtime.axes.snapshot().target[: len(ARM_JOINTS)] != before
    finally:
        runtime.close()
    assert math.isfinite(runtime.state()["t"])
