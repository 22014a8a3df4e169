"""AxisManager (seed 5.4): jerk-limited motion, limits, initialisation, interlock, braking
stops, all-zero."""

from __future__ import annotations

import contextlib
import math
from collections.abc import Mapping

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.stateful import (
    RuleBasedStateMachine,
    initialize,
    invariant,
    precondition,
    rule,
)

from mtrc.errors import BadMessageError, ConfigError, MtrcError, RefusedError, UnknownJointError
from mtrc.robot.axes import (
    AxesSnapshot,
    AxisManager,
    AxisSpec,
    BrakingError,
    InterlockError,
    NonFiniteValueError,
    NotControllableError,
    NotInitializedError,
)

RATE = 100.0
SPECS = (
    AxisSpec("lwr_arm_0_joint", "arm", -2.9, 2.9, 1.9),
    AxisSpec("lwr_arm_1_joint", "arm", -2.0, 2.0, 0.7),
    AxisSpec("FFJ3", "hand", 0.2, 1.57, 2.0),
    AxisSpec("FFJ2", "hand", 0.0, 1.57, 2.0),
    AxisSpec("FFJ1", "hand", 0.0, 1.57, 2.0, controllable=False),
)
NAMES = tuple(s.name for s in SPECS)
HOME = {"lwr_arm_0_joint": 0.1, "lwr_arm_1_joint": -0.3, "FFJ3": 0.5, "FFJ2": 0.2, "FFJ1": 0.1}


def feed(manager: AxisManager, positions: Mapping[str, float], n: int = 20) -> None:
    for _ in range(n):
        manager.measure(positions)


def ready(speed_scale: float = 1.0, engaged: bool = True) -> AxisManager:
    """An initialised manager at HOME with the interlock engaged."""
    manager = AxisManager(SPECS, RATE, speed_scale=speed_scale, init_samples=20)
    feed(manager, HOME)
    manager.set_interlock(engaged)
    return manager


def current(manager: AxisManager) -> dict[str, float]:
    return manager.snapshot().as_dict("current_target")


def target(manager: AxisManager) -> dict[str, float]:
    return manager.snapshot().as_dict("target")


# ---- initialisation ----------------------------------------------------------------------


def test_targets_are_refused_and_nothing_is_commanded_before_20_samples() -> None:
    """Until the robot has reported 20 joint states, targets are refused and nothing is sent."""
    manager = AxisManager(SPECS, RATE)
    manager.set_interlock(True)
    feed(manager, HOME, n=19)
    assert manager.snapshot().status == "initializing"
    assert manager.snapshot().samples == 19
    with pytest.raises(NotInitializedError) as err:
        manager.set_targets({"FFJ3": 1.0})
    assert err.value.data["samples"] == 19
    assert isinstance(err.value, RefusedError)
    assert manager.tick().commands == {}
    assert all(math.isnan(v) for v in manager.snapshot().target)


def test_after_20_samples_targets_equal_the_measured_pose() -> None:
    """The 20th sample initialises targets and current targets from the robot's real pose."""
    manager = AxisManager(SPECS, RATE)
    feed(manager, {n: 0.0 for n in NAMES}, n=19)
    manager.measure(HOME)
    snap = manager.snapshot()
    assert snap.status == "ok" and snap.initialized
    assert snap.as_dict("target") == HOME == snap.as_dict("current_target")
    assert snap.as_dict("measured") == HOME
    commands = manager.tick().commands
    assert commands == {
        "arm": {"lwr_arm_0_joint": 0.1, "lwr_arm_1_joint": -0.3},
        "hand": {"FFJ3": 0.5, "FFJ2": 0.2, "FFJ1": 0.1},
    }


def test_initialisation_needs_20_samples_of_every_axis_from_any_backend() -> None:
    """Arm and hand may arrive separately; the manager waits until every axis has 20 samples."""
    manager = AxisManager(SPECS, RATE)
    arm = {n: HOME[n] for n in NAMES[:2]}
    hand = {n: HOME[n] for n in NAMES[2:]}
    feed(manager, arm, n=30)
    feed(manager, {**hand, "not_a_joint": 1.0}, n=19)
    assert manager.snapshot().status == "initializing"
    manager.measure(hand)
    assert manager.snapshot().status == "ok"
    assert target(manager) == HOME


def test_a_non_finite_measurement_is_rejected_whole() -> None:
    """A NaN in a joint state is reported and the whole sample is ignored."""
    manager = ready()
    before = manager.snapshot()
    with pytest.raises(NonFiniteValueError) as err:
        manager.measure({"FFJ3": 0.9, "FFJ2": math.nan})
    assert err.value.data["joint"] == "FFJ2"
    assert manager.snapshot() == before


# ---- moving to targets -------------------------------------------------------------------


def trace(manager: AxisManager, ticks: int) -> np.ndarray:
    """The current targets before and after each of ``ticks`` ticks, shape (ticks + 1, n)."""
    path = [manager.snapshot().current_target]
    for _ in range(ticks):
        manager.tick()
        path.append(manager.snapshot().current_target)
    return np.array(path)


def derivatives(path: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Velocity, acceleration and jerk of a path sampled every tick, by finite differences."""
    v = np.diff(path, axis=0) * RATE
    a = np.diff(v, axis=0) * RATE
    return v, a, np.diff(a, axis=0) * RATE


def within_limits(path: np.ndarray, specs: tuple[AxisSpec, ...] = SPECS) -> None:
    """Every commanded velocity, acceleration and jerk within the axes' limits (braking may
    decelerate at the stop deceleration), up to float rounding."""
    v, a, j = derivatives(path)
    for k, spec in enumerate(specs):
        assert np.abs(v[:, k]).max(initial=0.0) <= spec.max_velocity * (1 + 1e-9), spec.name
        assert np.abs(a[:, k]).max(initial=0.0) <= spec.stop_deceleration + 1e-6, spec.name
        assert np.abs(j[:, k]).max(initial=0.0) <= spec.jerk * (1 + 1e-6) + 1e-3, spec.name


def test_a_target_is_reached_time_optimally_within_the_velocity_acceleration_and_jerk_limits() -> (
    None
):
    """1.5 rad at 0.7 rad/s, 0.5 rad/s^2 and 10 rad/s^3 (the arm's defaults) takes at least
    the acceleration-limited minimum, 1.5 / 0.7 + 0.7 / 0.5 = 3.54 s, and at most that plus the
    two jerk ramps (2 x 0.05 s); the axis ends exactly on its target, at rest, never past it,
    at top speed 0.7 rad/s and accelerating no more than 0.5 rad/s^2."""
    manager = ready()
    start = HOME["lwr_arm_1_joint"]
    manager.set_targets({"lwr_arm_1_joint": start + 1.5})
    path = trace(manager, 500)
    joint = path[:, NAMES.index("lwr_arm_1_joint")]
    arrived = int(np.argmax(joint == start + 1.5))
    assert 1.5 / 0.7 + 0.7 / 0.5 <= arrived / RATE <= 1.5 / 0.7 + 0.7 / 0.5 + 0.1 + 0.02
    assert np.all(joint <= start + 1.5) and np.all(np.diff(joint) >= 0.0)
    v, a, _ = derivatives(path)
    assert np.abs(v[:, 1]).max() == pytest.approx(0.7)
    assert np.abs(a[:, 1]).max() <= 0.5 + 1e-9
    within_limits(path)
    assert not manager.tick().moved
    assert manager.commanded_velocity()["lwr_arm_1_joint"] == 0.0


def test_joints_of_a_group_start_and_end_together() -> None:
    """A move of several joints of one group is synchronised: they start on the same tick and
    arrive on the same tick, however different their distances; from rest they move on a
    straight line in joint space (each joint's share of the way is the same at every tick)."""
    manager = ready()
    goal = {"lwr_arm_0_joint": 1.1, "lwr_arm_1_joint": -0.1, "FFJ3": 1.5, "FFJ2": 0.25}
    manager.set_targets(goal)
    path = trace(manager, 400)
    for group in (("lwr_arm_0_joint", "lwr_arm_1_joint"), ("FFJ3", "FFJ2")):
        cols = [NAMES.index(name) for name in group]
        done = [int(np.argmax(path[:, c] == goal[n])) for c, n in zip(cols, group, strict=True)]
        assert done[0] == done[1] > 10, group
        share = [
            (path[:, c] - HOME[n]) / (goal[n] - HOME[n]) for c, n in zip(cols, group, strict=True)
        ]
        assert np.allclose(share[0], share[1], atol=1e-9), group
    within_limits(path)


def test_targets_are_clipped_into_the_limits() -> None:
    """A target beyond a limit means 'as far as allowed': the limit."""
    manager = ready()
    manager.set_targets({"lwr_arm_1_joint": 5.0, "FFJ3": -1.0})
    assert target(manager)["lwr_arm_1_joint"] == 2.0
    assert target(manager)["FFJ3"] == 0.2


def test_force_jumps_the_current_target() -> None:
    """With force, the next command is the target itself (seed 5.4.4)."""
    manager = ready()
    manager.set_targets({"FFJ2": 1.2}, force=True)
    assert manager.tick().commands["hand"]["FFJ2"] == 1.2


def test_speed_scale_halves_the_top_speed() -> None:
    """speed_scale 0.5: every axis's top speed in a long move is half its maximum."""
    for scale in (1.0, 0.5):
        manager = ready(speed_scale=scale)
        manager.set_targets({"lwr_arm_1_joint": 1.9, "FFJ3": 1.5})
        v, _, _ = derivatives(trace(manager, 1500))
        for name in ("lwr_arm_1_joint", "FFJ3"):
            top = np.abs(v[:, NAMES.index(name)]).max()
            assert top == pytest.approx(scale * SPECS[NAMES.index(name)].max_velocity)
    assert ready(speed_scale=0.5).max_speed("lwr_arm_0_joint") == pytest.approx(0.95)


def test_a_live_speed_scale_above_the_speeds_slows_a_move_and_one_below_brakes() -> None:
    """Lowering the scale mid-move to a speed above every joint's current speed: the move
    goes on, no faster than the new maximum, and arrives. Lowering it below a joint's speed
    is a stop (docs/protocol.md "Stopping"): every moving joint brakes to rest, never turning back,
    moves are refused until then, and the targets are where the joints come to rest."""
    manager = ready()
    manager.set_targets({"lwr_arm_0_joint": -2.5})
    trace(manager, 20)  # the arm still slow: 0.5 rad/s^2 for 0.2 s
    manager.set_speed_scale(0.3)
    assert not manager.braking and target(manager)["lwr_arm_0_joint"] == -2.5
    path = trace(manager, 1200)
    assert current(manager)["lwr_arm_0_joint"] == -2.5
    v, _, _ = derivatives(path)
    assert np.abs(v[:, 0]).max() <= 0.3 * 1.9 * (1 + 1e-9)
    manager.set_speed_scale(1.0)
    manager.set_targets({"lwr_arm_0_joint": 2.5})
    trace(manager, 400)
    speed = abs(manager.commanded_velocity()["lwr_arm_0_joint"])
    assert speed > 1.0
    manager.set_speed_scale(0.1)
    assert manager.braking
    with pytest.raises(BrakingError):
        manager.set_targets({"FFJ3": 1.0})
    rest = target(manager)["lwr_arm_0_joint"]
    path = trace(manager, 300)
    assert np.all(np.diff(path[:, 0]) >= 0.0)
    assert not manager.braking
    assert current(manager)["lwr_arm_0_joint"] == pytest.approx(rest, abs=1e-9)
    within_limits(path)
    manager.set_targets({"FFJ3": 1.0})  # accepted again


def test_set_speed_scale_clips_a_constant_move_and_works_without_the_interlock() -> None:
    """A constant-speed move still ramping up is clipped to the new, lower maximum speed
    (raising the scale again does not speed it up); changing the scale is allowed while
    locked and changes no target; a scale outside (0, 1] is refused and changes nothing."""
    manager = ready()
    manager.start_moving("lwr_arm_1_joint", -10.0)  # clipped to -0.7 rad/s
    manager.tick()
    changes: list[AxesSnapshot] = []
    manager.subscribe(changes.append)
    manager.set_speed_scale(0.5)
    assert changes, "observers were not told that the move slowed down"
    assert not manager.braking
    trace(manager, 200)
    assert manager.commanded_velocity()["lwr_arm_1_joint"] == pytest.approx(-0.35)
    manager.set_speed_scale(1.0)
    trace(manager, 50)
    assert manager.commanded_velocity()["lwr_arm_1_joint"] == pytest.approx(-0.35)
    locked = ready(engaged=False)
    held = target(locked)
    locked.set_speed_scale(0.1)
    assert locked.speed_scale == 0.1 and target(locked) == held
    for bad in (0.0, -0.1, 1.5, math.nan, math.inf):
        with pytest.raises(BadMessageError):
            locked.set_speed_scale(bad)
        assert locked.speed_scale == 0.1


# ---- constant-speed moves ----------------------------------------------------------------


def test_a_constant_move_ramps_up_to_its_speed_and_down_to_stop_at_the_limit() -> None:
    """An axis button ramps the axis up to a constant speed (target = current target while it
    moves) and, near the limit, ramps it down to stop exactly on the limit, never past it,
    without an error."""
    manager = ready()
    used = manager.start_moving("FFJ3", 0.5)
    assert used == 0.5
    path = trace(manager, 300)
    joint = path[:, NAMES.index("FFJ3")]
    v, _, _ = derivatives(path)
    assert v[0, 2] < 0.1 and np.abs(v[:, 2]).max() == pytest.approx(0.5)
    assert np.all(np.diff(joint) >= 0.0) and np.all(joint <= 1.57)
    assert current(manager)["FFJ3"] == 1.57 == target(manager)["FFJ3"]
    within_limits(path)
    assert not manager.tick().moved
    manager.stop_moving("FFJ3")
    assert current(manager)["FFJ3"] == 1.57


def test_ending_a_constant_move_ramps_down_and_holds_where_it_comes_to_rest() -> None:
    """Velocity 0 (the button released) ramps the axis down at its motion acceleration; it
    holds where it comes to rest, which is its target at once."""
    manager = ready()
    manager.start_moving("FFJ3", 1.0)
    trace(manager, 30)
    at_release = current(manager)["FFJ3"]
    manager.start_moving("FFJ3", 0.0)
    rest = target(manager)["FFJ3"]
    assert rest > at_release
    path = trace(manager, 100)
    assert np.all(np.diff(path[:, 2]) >= 0.0)
    assert current(manager)["FFJ3"] == pytest.approx(rest, abs=1e-9)
    assert target(manager)["FFJ3"] == current(manager)["FFJ3"]
    within_limits(path)


def test_a_constant_move_is_clipped_to_the_max_speed() -> None:
    """A too-fast request moves at the axis's maximum speed."""
    manager = ready()
    assert manager.start_moving("FFJ2", 10.0) == 2.0
    trace(manager, 30)
    assert manager.commanded_velocity()["FFJ2"] == pytest.approx(2.0)


def test_a_constant_move_starts_from_the_axis_motion_now() -> None:
    """Pressing an axis button mid-move continues from the current command and its speed:
    no jump in position or speed, however the direction changes."""
    manager = ready()
    manager.set_targets({"lwr_arm_0_joint": 2.0})
    first = trace(manager, 100)
    manager.start_moving("lwr_arm_0_joint", -1.0)
    second = trace(manager, 400)
    path = np.concatenate([first, second[1:]])
    within_limits(path)
    assert manager.commanded_velocity()["lwr_arm_0_joint"] == pytest.approx(-1.0)


def test_a_target_cancels_a_constant_move() -> None:
    """The newest command for an axis wins: a target ends its constant move."""
    manager = ready()
    manager.start_moving("FFJ2", 1.0)
    manager.tick()
    manager.set_targets({"FFJ2": 0.25})
    within_limits(trace(manager, 100))
    assert current(manager)["FFJ2"] == 0.25


# ---- interlock ---------------------------------------------------------------------------


def test_the_manager_starts_locked() -> None:
    """Nothing can move the robot until the interlock is engaged."""
    manager = ready(engaged=False)
    assert not manager.interlock_engaged
    with pytest.raises(InterlockError):
        manager.set_targets({"FFJ3": 1.0})
    with pytest.raises(InterlockError):
        manager.start_moving("FFJ3", 1.0)
    with pytest.raises(InterlockError):
        manager.all_zero(confirm=True)


def test_releasing_the_interlock_brakes_to_rest_and_engaging_does_not_resume() -> None:
    """Releasing brakes every moving axis to rest along its motion; the targets become the
    rest positions at once, so engaging again leaves the robot where it stopped."""
    manager = ready()
    manager.set_targets({"lwr_arm_0_joint": 2.0, "FFJ3": 1.5})
    trace(manager, 20)
    manager.set_interlock(False)
    rest = target(manager)
    assert rest["lwr_arm_0_joint"] < 2.0 and rest["FFJ3"] < 1.5
    with pytest.raises(InterlockError):
        manager.set_targets({"lwr_arm_0_joint": 2.0})
    path = trace(manager, 300)
    assert np.all(np.diff(path[:, 0]) >= 0.0) and np.all(np.diff(path[:, 2]) >= 0.0)
    within_limits(path)
    held = current(manager)
    assert held == pytest.approx(rest, abs=1e-9) and target(manager) == held
    manager.set_interlock(True)
    for _ in range(50):
        assert not manager.tick().moved
    assert current(manager) == held


@settings(max_examples=40, deadline=None)
@given(
    moves=st.lists(st.floats(-3.0, 3.0), min_size=5, max_size=5),
    ops=st.lists(
        st.one_of(
            st.tuples(st.just("measure"), st.lists(st.floats(-3.0, 3.0), min_size=5, max_size=5)),
            st.tuples(st.just("tick"), st.none()),
            st.tuples(st.just("target"), st.floats(-3.0, 3.0)),
            st.tuples(st.just("move"), st.floats(-3.0, 3.0)),
            st.tuples(st.just("stop"), st.none()),
            st.tuples(st.just("all_zero"), st.none()),
        ),
        max_size=40,
    ),
)
def test_while_locked_nothing_moves(moves: list[float], ops: list[tuple[str, object]]) -> None:
    """Once the interlock is released and the robot has braked to rest, whatever happens,
    every command stays where it came to rest, until the interlock is engaged again."""
    manager = ready()
    manager.set_targets(dict(zip(NAMES[:4], moves, strict=False)))
    for _ in range(7):
        manager.tick()
    manager.set_interlock(False)
    rest = manager.snapshot().target
    trace(manager, 300)  # braking to rest
    held = manager.snapshot()
    assert held.target == pytest.approx(rest, abs=1e-9)
    for op, arg in ops:
        if op == "measure":
            assert isinstance(arg, list)
            manager.measure(dict(zip(NAMES, arg, strict=True)))
        elif op == "tick":
            result = manager.tick()
            assert not result.moved
            flat = {**result.commands["arm"], **result.commands["hand"]}
            assert flat == held.as_dict("current_target")
        elif op == "stop":
            manager.stop()  # allowed, and a no-op while locked
        elif op == "target":
            assert isinstance(arg, float)
            with pytest.raises(InterlockError):
                manager.set_targets({"FFJ3": arg})
        elif op == "move":
            assert isinstance(arg, float)
            with pytest.raises(InterlockError):
                manager.start_moving("FFJ3", arg if arg != 0.0 else 1.0)
        else:
            with pytest.raises(InterlockError):
                manager.all_zero(confirm=True)
        snap = manager.snapshot()
        assert snap.current_target == held.current_target
        assert snap.target == held.target == held.current_target


# ---- stop and all-zero -------------------------------------------------------------------


def test_stop_brakes_to_rest_cancels_moves_and_refuses_moves_until_rest() -> None:
    """Stop brakes every axis to standstill and holds there (docs/protocol.md "Stopping"): a
    constant move ends, nothing turns back, new targets are refused while braking and taken
    again at rest; an axis at rest stays exactly where it is."""
    manager = ready()
    manager.set_targets({"lwr_arm_0_joint": 2.0})
    manager.start_moving("FFJ3", 1.0)
    trace(manager, 20)
    still = current(manager)["FFJ2"]
    manager.stop()
    assert manager.braking
    with pytest.raises(BrakingError):
        manager.start_moving("FFJ2", 1.0)
    path = trace(manager, 300)
    assert np.all(np.diff(path[:, 0]) >= 0.0) and np.all(np.diff(path[:, 2]) >= 0.0)
    assert np.all(path[:, 3] == still)
    within_limits(path)
    assert not manager.braking and target(manager) == current(manager)
    manager.set_targets({"FFJ2": 1.0})


def test_all_zero_needs_a_confirmation() -> None:
    """Without confirm, all-zero is refused and nothing changes."""
    manager = ready()
    manager.set_targets({"FFJ2": 1.0})
    before = manager.snapshot()
    with pytest.raises(RefusedError) as err:
        manager.all_zero(confirm=False)
    assert "confirm" in err.value.detail
    assert manager.snapshot() == before


def test_all_zero_moves_every_controllable_axis_to_zero_through_the_generator() -> None:
    """Confirmed all-zero targets 0 (or the nearest limit) and moves there within the limits,
    arriving at rest."""
    manager = ready()
    manager.all_zero(confirm=True)
    targets = target(manager)
    assert targets == {
        "lwr_arm_0_joint": 0.0,
        "lwr_arm_1_joint": 0.0,
        "FFJ3": 0.2,  # its lower limit
        "FFJ2": 0.0,
        "FFJ1": 0.1,  # measured only: keeps its target
    }
    path = trace(manager, 400)
    within_limits(path)
    assert current(manager) == targets


# ---- bad input ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("targets", "error", "joint"),
    [
        ({"FFJ3": 1.0, "FFJ2": math.nan}, NonFiniteValueError, "FFJ2"),
        ({"FFJ3": 1.0, "FFJ2": math.inf}, NonFiniteValueError, "FFJ2"),
        ({"FFJ3": 1.0, "FFJ9": 0.5}, UnknownJointError, "FFJ9"),
        ({"FFJ3": 1.0, "FFJ1": 0.5}, NotControllableError, "FFJ1"),
    ],
)
def test_bad_targets_change_nothing(
    targets: dict[str, float], error: type[MtrcError], joint: str
) -> None:
    """A call with one bad entry is refused as a whole, naming the joint; nothing changes."""
    manager = ready()
    before = manager.snapshot()
    with pytest.raises(error) as err:
        manager.set_targets(targets)
    assert err.value.data["joint"] == joint
    assert joint in err.value.detail
    assert manager.snapshot() == before
    manager.tick()
    assert manager.snapshot() == before


def test_bad_constant_moves_change_nothing() -> None:
    """A NaN speed, an unknown joint or a measured-only joint is refused; nothing moves."""
    manager = ready()
    before = manager.snapshot()
    with pytest.raises(NonFiniteValueError) as err:
        manager.start_moving("FFJ3", math.nan)
    assert isinstance(err.value, BadMessageError)
    with pytest.raises(UnknownJointError):
        manager.start_moving("nope", 1.0)
    with pytest.raises(NotControllableError):
        manager.start_moving("FFJ1", 1.0)
    manager.tick()
    assert manager.snapshot() == before


def test_bad_specs_and_settings_are_configuration_errors() -> None:
    """Impossible axis definitions are caught when the robot is described, with the joint."""
    with pytest.raises(ConfigError, match="FFJ3"):
        AxisSpec("FFJ3", "hand", 1.0, 0.0, 1.0)
    with pytest.raises(ConfigError):
        AxisSpec("FFJ3", "hand", 0.0, 1.0, 0.0)
    with pytest.raises(ConfigError):
        AxisSpec("x", "leg", 0.0, 1.0, 1.0)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="unique"):
        AxisManager([SPECS[0], SPECS[0]], RATE)
    with pytest.raises(ConfigError):
        AxisManager(SPECS, RATE, speed_scale=1.5)
    with pytest.raises(ConfigError):
        AxisManager(SPECS, 0.0)


# ---- losing the robot --------------------------------------------------------------------


def test_a_lost_robot_stops_refuses_targets_and_reinitialises_after_20_fresh_samples() -> None:
    """When joint states go stale the robot stops at its last measured values (nothing better
    is known), targets are refused and nothing is sent until 20 fresh samples arrive; then the
    targets start from the robot's new pose."""
    manager = ready()
    manager.set_targets({"lwr_arm_0_joint": 2.0})
    for _ in range(10):
        manager.tick()
    last = {**HOME, "lwr_arm_0_joint": 0.2}
    manager.measure(last)
    manager.lose_robot()
    assert manager.snapshot().status == "lost"
    assert target(manager) == last == current(manager)
    assert manager.tick().commands == {}
    with pytest.raises(NotInitializedError) as err:
        manager.set_targets({"FFJ3": 1.0})
    assert "stopped arriving" in err.value.detail
    fresh = {**HOME, "lwr_arm_0_joint": 0.3}
    feed(manager, fresh, n=19)
    assert manager.snapshot().status == "lost"
    manager.measure(fresh)
    assert manager.snapshot().status == "ok"
    assert target(manager) == fresh == current(manager)
    manager.set_targets({"FFJ3": 1.0})  # accepted again


def test_losing_one_group_holds_it_and_brakes_the_other() -> None:
    """If only the hand's joint states went stale, the hand stops at its last measured values
    and gets no commands; the arm, moving, brakes to rest (a bridge fault of another group)
    and keeps being commanded; 20 fresh hand samples re-initialise the hand only."""
    manager = ready()
    manager.set_targets({"lwr_arm_0_joint": 2.0})
    trace(manager, 50)
    moving = current(manager)["lwr_arm_0_joint"]
    manager.lose_robot(["FFJ3", "FFJ2", "FFJ1"])
    assert manager.braking and target(manager)["lwr_arm_0_joint"] > moving
    result = manager.tick()
    assert list(result.commands) == ["arm"]
    path = trace(manager, 300)
    assert np.all(np.diff(path[:, 0]) >= 0.0)
    arm_rest = current(manager)["lwr_arm_0_joint"]
    feed(manager, {n: HOME[n] for n in NAMES[:2]}, n=50)
    assert manager.snapshot().status == "lost"
    feed(manager, {n: HOME[n] for n in NAMES[2:]}, n=20)
    assert manager.snapshot().status == "ok"
    assert current(manager)["lwr_arm_0_joint"] == arm_rest  # the arm keeps its command


def test_a_group_lost_before_the_first_initialisation_commands_nothing_until_all_report() -> None:
    """The arm reports, the hand has not yet, and the arm falls silent before the manager was
    ever initialised (a loaded machine at start-up): ticks command nothing (no group has a
    measured position to start from) until both groups have sent their 20 samples."""
    manager = AxisManager(SPECS, RATE, init_samples=20)
    feed(manager, {n: HOME[n] for n in NAMES[:2]}, n=5)
    manager.lose_robot(["lwr_arm_0_joint", "lwr_arm_1_joint"])
    assert manager.snapshot().status == "lost"
    assert manager.tick().commands == {}
    feed(manager, {n: HOME[n] for n in NAMES[2:]}, n=20)
    assert manager.tick().commands == {}  # the arm still has no fresh samples
    feed(manager, {n: HOME[n] for n in NAMES[:2]}, n=20)
    assert manager.snapshot().status == "ok"
    assert manager.tick().commands == {
        "arm": {n: HOME[n] for n in NAMES[:2]},
        "hand": {n: HOME[n] for n in NAMES[2:]},
    }


# ---- observers ---------------------------------------------------------------------------


def test_observers_see_changes_but_not_ticks() -> None:
    """Observers get a snapshot after initialisation, interlock and target changes; a failing
    observer does not break the manager; unsubscribing ends the notifications."""
    manager = AxisManager(SPECS, RATE)
    seen: list[AxesSnapshot] = []

    def broken(_: AxesSnapshot) -> None:
        raise RuntimeError("observer bug")

    manager.subscribe(broken)
    unsubscribe = manager.subscribe(seen.append)
    feed(manager, HOME)
    assert [s.status for s in seen] == ["ok"]
    manager.set_interlock(True)
    assert seen[-1].interlock
    manager.set_targets({"FFJ3": 1.0})
    assert seen[-1].as_dict("target")["FFJ3"] == 1.0
    count = len(seen)
    manager.tick()
    manager.set_targets({"FFJ3": 1.0})  # no change
    assert len(seen) == count
    unsubscribe()
    unsubscribe()
    manager.stop()
    assert len(seen) == count


# ---- the stateful property ---------------------------------------------------------------

SM_SPECS = (
    AxisSpec("a", "arm", -1.0, 1.0, 1.5),
    AxisSpec("b", "arm", -0.5, 2.0, 0.4),
    AxisSpec("h", "hand", 0.0, 1.5, 3.0),
    AxisSpec("c", "hand", 0.0, 1.5, 3.0, controllable=False),
)
SM_NAMES = tuple(s.name for s in SM_SPECS)
SM_RATE = 100.0
SM_SCALE = 0.5
wide = st.floats(-3.0, 3.0, allow_nan=False)
names = st.sampled_from(SM_NAMES)
controllable = st.sampled_from(tuple(s.name for s in SM_SPECS if s.controllable))


class AxisManagerMachine(RuleBasedStateMachine):
    """Arbitrary sequences of samples, targets, moves, interlock toggles, stops, losses and
    live speed-scale changes."""

    def __init__(self) -> None:
        super().__init__()
        self.m = AxisManager(SM_SPECS, SM_RATE, speed_scale=SM_SCALE, init_samples=3)
        self.path: list[tuple[float, ...]] = []  # commanded positions since the last jump

    def jumped(self) -> None:
        """The command may jump here (force, (re-)initialisation): differences start over."""
        self.path = []

    @initialize(
        pose=st.lists(st.floats(-1.2, 2.2), min_size=4, max_size=4),
        samples=st.sampled_from([3, 3, 3, 1]),
        engaged=st.booleans(),
    )
    def start(self, pose: list[float], samples: int, engaged: bool) -> None:
        for _ in range(samples):
            self.m.measure(dict(zip(SM_NAMES, pose, strict=True)))
        self.m.set_interlock(engaged)

    def _measure(self, values: dict[str, float]) -> None:
        status = self.m.status
        self.m.measure(values)
        if self.m.status != status:
            self.jumped()

    @rule(values=st.dictionaries(names, st.floats(-1.2, 2.2), min_size=1))
    def measure(self, values: dict[str, float]) -> None:
        self._measure(values)

    @rule(pose=st.lists(st.floats(-1.2, 2.2), min_size=4, max_size=4))
    def measure_all(self, pose: list[float]) -> None:
        self._measure(dict(zip(SM_NAMES, pose, strict=True)))

    @rule(values=st.dictionaries(controllable, wide), force=st.booleans())
    def set_targets(self, values: dict[str, float], force: bool) -> None:
        before = self.m.snapshot()
        try:
            self.m.set_targets(values, force=force)
            if force:
                self.jumped()
        except RefusedError:
            assert self.m.snapshot() == before

    @rule(values=st.dictionaries(names, st.floats()))
    def set_any_targets(self, values: dict[str, float]) -> None:
        before = self.m.snapshot()
        try:
            self.m.set_targets(values)
        except MtrcError:
            assert self.m.snapshot() == before

    @rule(engaged=st.booleans())
    def interlock(self, engaged: bool) -> None:
        self.m.set_interlock(engaged)

    @rule(name=controllable, velocity=st.floats(-4.0, 4.0))
    def start_moving(self, name: str, velocity: float) -> None:
        try:
            used = self.m.start_moving(name, velocity)
            assert abs(used) <= self.m.max_speed(name) + 1e-12
        except RefusedError:
            pass

    @rule(name=names)
    def stop_moving(self, name: str) -> None:
        self.m.stop_moving(name)

    @rule()
    def stop(self) -> None:
        self.m.stop()

    @rule(scale=st.floats(0.01, 1.0))
    def speed_scale(self, scale: float) -> None:
        before = self.m.snapshot()
        speeds = self.m.commanded_velocity()
        self.m.set_speed_scale(scale)
        if all(abs(speeds[s.name]) <= s.max_velocity * scale for s in SM_SPECS):
            assert self.m.snapshot() == before  # no stop, no target moves
        else:
            assert self.m.braking or self.m.status == "initializing"

    @rule(confirm=st.booleans())
    def all_zero(self, confirm: bool) -> None:
        with contextlib.suppress(RefusedError):
            self.m.all_zero(confirm)

    @precondition(lambda self: self.m.initialized)
    @rule(joints=st.lists(names, max_size=2))
    def lose(self, joints: list[str]) -> None:
        self.m.lose_robot(joints or None)
        self.jumped()  # a lost group's command jumps to its last measured values

    @rule(n=st.integers(1, 30))
    def tick(self, n: int) -> None:
        for _ in range(n):
            before = self.m.snapshot()
            braking = self.m.braking
            result = self.m.tick()
            after = self.m.snapshot()
            if after.status == "initializing":
                assert result.commands == {}
                assert after == before
                continue
            if not after.interlock and not braking:
                assert after == before and not result.moved
            flat = {name: rad for group in result.commands.values() for name, rad in group.items()}
            assert flat == {n: v for n, v in after.as_dict("current_target").items() if n in flat}
            if after.status == "ok":
                assert set(flat) == set(SM_NAMES)
            self.path.append(after.current_target)
            self.check_limits()

    def check_limits(self) -> None:
        """Commanded velocity, acceleration and jerk within each axis's limits."""
        if len(self.path) < 2:
            return
        within_limits(np.array(self.path[-4:]), SM_SPECS)

    @invariant()
    def within_limits(self) -> None:
        snap = self.m.snapshot()
        if snap.status == "initializing":
            return
        for spec, t, c in zip(SM_SPECS, snap.target, snap.current_target, strict=True):
            assert spec.lower <= c <= spec.upper
            assert spec.lower <= t <= spec.upper

    @invariant()
    def locked_means_holding(self) -> None:
        snap = self.m.snapshot()
        if snap.initialized and not snap.interlock and not self.m.braking:
            assert snap.target == snap.current_target


AxisManagerMachine.TestCase.settings = settings(
    max_examples=60, stateful_step_count=30, deadline=None
)
test_axis_manager_motion_limits_and_limits_hold_for_any_sequence = AxisManagerMachine.TestCase
test_axis_manager_motion_limits_and_limits_hold_for_any_sequence.__doc__ = (
    "For any sequence of samples, targets, moves, interlock toggles, stops, losses and speed "
    "scale changes, the commands never move faster, accelerate or jerk more than each axis "
    "allows (braking at its stop deceleration), nothing leaves its limits, and nothing moves "
    "while locked once the robot has braked to rest."
)


def test_joint_values_are_copies_of_measured_and_targets() -> None:
    """The controls' view (measured, targets) is NaN before the first samples, then the
    snapshot's values; changing the copies changes nothing in the manager."""
    fresh = AxisManager(SPECS, RATE, init_samples=20)
    measured, targets = fresh.joint_values()
    assert np.isnan(measured).all() and np.isnan(targets).all()
    manager = ready()
    manager.set_targets({SPECS[0].name: 0.3})
    measured, targets = manager.joint_values()
    snap = manager.snapshot()
    assert measured.tolist() == list(snap.measured)
    assert targets.tolist() == list(snap.target)
    measured[:] = targets[:] = 9.0
    assert manager.snapshot() == snap
