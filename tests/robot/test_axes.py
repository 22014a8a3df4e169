"""AxisManager (seed 5.4): rate limits, limits, initialisation, interlock, stop, all-zero."""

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
    InterlockError,
    NonFiniteValueError,
    NotControllableError,
    NotInitializedError,
    step_towards,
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


# ---- the rate limiter --------------------------------------------------------------------

finite = st.floats(-10.0, 10.0, allow_nan=False)


@settings(max_examples=200)
@given(finite, finite, st.floats(0.0, 5.0))
def test_step_towards_never_overshoots(c: float, t: float, m: float) -> None:
    """One step moves at most max_step, towards the target, and lands on it when within reach."""
    new = step_towards(c, t, m)
    assert abs(new - c) <= m + 1e-12
    assert min(c, t) <= new <= max(c, t)
    if abs(t - c) <= m:
        assert new == t


def test_step_towards_works_on_arrays_like_on_floats() -> None:
    """The array form gives the same answers as the scalar form, element by element."""
    c = np.array([0.0, 1.0, -1.0, 0.5])
    t = np.array([1.0, 0.0, -1.0, 0.52])
    m = np.array([0.1, 0.3, 0.1, 0.05])
    out = step_towards(c, t, m)
    expected = [step_towards(float(a), float(b), float(s)) for a, b, s in zip(c, t, m, strict=True)]
    assert out.tolist() == expected == [0.1, 0.7, -1.0, 0.52]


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


def test_a_target_is_reached_after_ceil_distance_over_step_ticks() -> None:
    """An axis travels at its maximum speed: 1 rad at 0.7 rad/s and 100 Hz takes 143 ticks."""
    manager = ready()
    start = HOME["lwr_arm_1_joint"]
    manager.set_targets({"lwr_arm_1_joint": start + 1.0})
    expected_ticks = math.ceil(1.0 / (0.7 / RATE))
    assert expected_ticks == 143
    for k in range(1, expected_ticks):
        result = manager.tick()
        assert result.moved
        assert current(manager)["lwr_arm_1_joint"] == pytest.approx(start + k * 0.007)
    manager.tick()
    assert current(manager)["lwr_arm_1_joint"] == start + 1.0
    assert not manager.tick().moved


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


def test_speed_scale_halves_the_speed() -> None:
    """speed_scale 0.5 moves every axis half as far per tick, so a move takes twice as long."""
    full, half = ready(), ready(speed_scale=0.5)
    for manager in (full, half):
        manager.set_targets({"lwr_arm_0_joint": 1.5, "FFJ3": 1.5})
        manager.tick()
    for name in ("lwr_arm_0_joint", "FFJ3"):
        full_step = current(full)[name] - HOME[name]
        half_step = current(half)[name] - HOME[name]
        assert half_step == pytest.approx(full_step / 2)
    assert half.max_speed("lwr_arm_0_joint") == pytest.approx(0.95)


def test_set_speed_scale_slows_a_move_in_progress_from_the_next_tick() -> None:
    """Lowering the speed scale live mid-move shrinks every later tick's step to
    v_max * s / f; the target stays, and the move still arrives."""
    manager = ready()
    manager.set_targets({"lwr_arm_0_joint": 1.5, "FFJ3": 1.5})
    manager.tick()
    assert current(manager)["lwr_arm_0_joint"] == pytest.approx(0.1 + 0.019)
    manager.set_speed_scale(0.25)
    before = current(manager)
    manager.tick()
    assert current(manager)["lwr_arm_0_joint"] - before["lwr_arm_0_joint"] == pytest.approx(
        1.9 * 0.25 / RATE
    )
    assert current(manager)["FFJ3"] - before["FFJ3"] == pytest.approx(2.0 * 0.25 / RATE)
    assert target(manager)["lwr_arm_0_joint"] == 1.5
    assert manager.speed_scale == 0.25
    assert manager.max_speed("FFJ3") == pytest.approx(0.5)
    for _ in range(400):
        manager.tick()
    assert current(manager)["lwr_arm_0_joint"] == 1.5


def test_set_speed_scale_clips_a_constant_move_and_works_without_the_interlock() -> None:
    """A constant-speed move in progress is clipped to the new, lower maximum speed (raising
    the scale again does not speed it up); changing the scale is allowed while locked and
    changes no target; a scale outside (0, 1] is refused and changes nothing."""
    manager = ready()
    manager.start_moving("lwr_arm_1_joint", -10.0)  # clipped to -0.7 rad/s
    manager.tick()
    changes: list[AxesSnapshot] = []
    manager.subscribe(changes.append)
    manager.set_speed_scale(0.5)
    assert changes, "observers were not told that the move slowed down"
    before = current(manager)["lwr_arm_1_joint"]
    manager.tick()
    assert current(manager)["lwr_arm_1_joint"] - before == pytest.approx(-0.35 / RATE)
    manager.set_speed_scale(1.0)
    before = current(manager)["lwr_arm_1_joint"]
    manager.tick()
    assert current(manager)["lwr_arm_1_joint"] - before == pytest.approx(-0.35 / RATE)
    locked = ready(engaged=False)
    held = target(locked)
    locked.set_speed_scale(0.1)
    assert locked.speed_scale == 0.1 and target(locked) == held
    for bad in (0.0, -0.1, 1.5, math.nan, math.inf):
        with pytest.raises(BadMessageError):
            locked.set_speed_scale(bad)
        assert locked.speed_scale == 0.1


# ---- constant-speed moves ----------------------------------------------------------------


def test_a_constant_move_ramps_at_its_speed_and_stops_at_the_limit() -> None:
    """An axis button moves the axis at a constant speed until the limit, without an error."""
    manager = ready()
    used = manager.start_moving("FFJ3", 0.5)
    assert used == 0.5
    for k in range(1, 11):
        manager.tick()
        assert current(manager)["FFJ3"] == pytest.approx(0.5 + k * 0.005)
        assert target(manager)["FFJ3"] == current(manager)["FFJ3"]
    for _ in range(300):
        manager.tick()
    assert current(manager)["FFJ3"] == 1.57
    assert not manager.tick().moved
    manager.stop_moving("FFJ3")
    assert current(manager)["FFJ3"] == 1.57


def test_a_constant_move_is_clipped_to_the_max_speed_and_zero_stops_it() -> None:
    """A too-fast request moves at the axis's maximum speed; velocity 0 stops the axis."""
    manager = ready()
    assert manager.start_moving("lwr_arm_1_joint", -10.0) == -0.7
    manager.tick()
    assert current(manager)["lwr_arm_1_joint"] == pytest.approx(-0.307)
    assert manager.start_moving("lwr_arm_1_joint", 0.0) == 0.0
    held = current(manager)["lwr_arm_1_joint"]
    manager.tick()
    assert current(manager)["lwr_arm_1_joint"] == held


def test_a_constant_move_starts_where_the_axis_is_commanded_now() -> None:
    """Pressing an axis button mid-move moves from the current command, not the old target."""
    manager = ready()
    manager.set_targets({"lwr_arm_0_joint": 2.0})
    manager.tick()
    manager.start_moving("lwr_arm_0_joint", -1.0)
    manager.tick()
    assert current(manager)["lwr_arm_0_joint"] == pytest.approx(0.1 + 0.019 - 0.01)


def test_a_target_cancels_a_constant_move() -> None:
    """The newest command for an axis wins: a target ends its constant move."""
    manager = ready()
    manager.start_moving("FFJ2", 1.0)
    manager.tick()
    manager.set_targets({"FFJ2": 0.25})
    for _ in range(10):
        manager.tick()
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


def test_releasing_the_interlock_holds_the_measured_pose_and_engaging_does_not_resume() -> None:
    """Releasing copies measured values into targets and current targets; the old target is
    forgotten, so engaging again leaves the robot where it is."""
    manager = ready()
    manager.set_targets({"lwr_arm_0_joint": 2.0})
    for _ in range(10):
        manager.tick()
    measured_now = {**HOME, "lwr_arm_0_joint": 0.25}
    manager.measure(measured_now)
    manager.set_interlock(False)
    assert target(manager) == measured_now == current(manager)
    with pytest.raises(InterlockError):
        manager.set_targets({"lwr_arm_0_joint": 2.0})
    manager.set_interlock(True)
    for _ in range(50):
        assert not manager.tick().moved
    assert current(manager) == measured_now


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
    """Once the interlock is released, whatever happens, every command stays at the pose
    measured when it was released, until it is engaged again."""
    manager = ready()
    manager.set_targets(dict(zip(NAMES[:4], moves, strict=False)))
    for _ in range(7):
        manager.tick()
    manager.set_interlock(False)
    held = manager.snapshot()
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


def test_stop_copies_the_measured_pose_and_cancels_moves() -> None:
    """Stop halts every axis where the robot is (seed 5.4.6)."""
    manager = ready()
    manager.set_targets({"lwr_arm_0_joint": 2.0})
    manager.start_moving("FFJ3", 1.0)
    for _ in range(5):
        manager.tick()
    measured_now = {**HOME, "lwr_arm_0_joint": 0.15, "FFJ3": 0.52}
    manager.measure(measured_now)
    manager.stop()
    assert target(manager) == measured_now == current(manager)
    for _ in range(5):
        assert not manager.tick().moved


def test_all_zero_needs_a_confirmation() -> None:
    """Without confirm, all-zero is refused and nothing changes."""
    manager = ready()
    manager.set_targets({"FFJ2": 1.0})
    before = manager.snapshot()
    with pytest.raises(RefusedError) as err:
        manager.all_zero(confirm=False)
    assert "confirm" in err.value.detail
    assert manager.snapshot() == before


def test_all_zero_moves_every_controllable_axis_to_zero_at_the_rate_limit() -> None:
    """Confirmed all-zero targets 0 (or the nearest limit) and moves there at max speed."""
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
    manager.tick()
    assert current(manager)["lwr_arm_1_joint"] == pytest.approx(-0.3 + 0.007)
    for _ in range(100):
        manager.tick()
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
    """When joint states go stale the robot stops, targets are refused and nothing is sent
    until 20 fresh samples arrive; then the targets start from the robot's new pose."""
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


def test_losing_one_backend_waits_for_its_joints_only() -> None:
    """If only the hand's joint states went stale, 20 fresh hand samples re-initialise."""
    manager = ready()
    manager.lose_robot(["FFJ3", "FFJ2", "FFJ1"])
    feed(manager, {n: HOME[n] for n in NAMES[:2]}, n=50)
    assert manager.snapshot().status == "lost"
    feed(manager, {n: HOME[n] for n in NAMES[2:]}, n=20)
    assert manager.snapshot().status == "ok"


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
SM_RATE = 50.0
SM_SCALE = 0.5
SM_STEP = {s.name: s.max_velocity * SM_SCALE / SM_RATE for s in SM_SPECS}
wide = st.floats(-3.0, 3.0, allow_nan=False)
names = st.sampled_from(SM_NAMES)
controllable = st.sampled_from(tuple(s.name for s in SM_SPECS if s.controllable))


class AxisManagerMachine(RuleBasedStateMachine):
    """Arbitrary sequences of samples, targets, moves, interlock toggles, stops, losses and
    live speed-scale changes."""

    def __init__(self) -> None:
        super().__init__()
        self.m = AxisManager(SM_SPECS, SM_RATE, speed_scale=SM_SCALE, init_samples=3)

    def step(self, name: str) -> float:
        """The largest step of axis ``name`` per tick at the live speed scale [rad]."""
        return SM_STEP[name] * self.m.speed_scale / SM_SCALE

    @initialize(
        pose=st.lists(st.floats(-1.2, 2.2), min_size=4, max_size=4),
        samples=st.sampled_from([3, 3, 3, 1]),
        engaged=st.booleans(),
    )
    def start(self, pose: list[float], samples: int, engaged: bool) -> None:
        for _ in range(samples):
            self.m.measure(dict(zip(SM_NAMES, pose, strict=True)))
        self.m.set_interlock(engaged)

    @rule(values=st.dictionaries(names, st.floats(-1.2, 2.2), min_size=1))
    def measure(self, values: dict[str, float]) -> None:
        self.m.measure(values)

    @rule(pose=st.lists(st.floats(-1.2, 2.2), min_size=4, max_size=4))
    def measure_all(self, pose: list[float]) -> None:
        self.m.measure(dict(zip(SM_NAMES, pose, strict=True)))

    @rule(values=st.dictionaries(controllable, wide), force=st.booleans())
    def set_targets(self, values: dict[str, float], force: bool) -> None:
        before = self.m.snapshot()
        try:
            self.m.set_targets(values, force=force)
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
            assert abs(used) <= self.step(name) * SM_RATE + 1e-12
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
        self.m.set_speed_scale(scale)
        assert self.m.snapshot() == before  # no target moves by a scale change

    @rule(confirm=st.booleans())
    def all_zero(self, confirm: bool) -> None:
        with contextlib.suppress(RefusedError):
            self.m.all_zero(confirm)

    @precondition(lambda self: self.m.initialized)
    @rule(joints=st.lists(names, max_size=2))
    def lose(self, joints: list[str]) -> None:
        self.m.lose_robot(joints or None)

    @rule(n=st.integers(1, 30))
    def tick(self, n: int) -> None:
        for _ in range(n):
            before = self.m.snapshot()
            result = self.m.tick()
            after = self.m.snapshot()
            if not after.initialized:
                assert result.commands == {}
                assert after == before
                continue
            for name, c0, c1 in zip(
                SM_NAMES, before.current_target, after.current_target, strict=True
            ):
                assert abs(c1 - c0) <= self.step(name) + 1e-12, name
            if not after.interlock:
                assert after == before and not result.moved
            flat = {**result.commands["arm"], **result.commands["hand"]}
            assert flat == after.as_dict("current_target")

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
        if snap.initialized and not snap.interlock:
            assert snap.target == snap.current_target


AxisManagerMachine.TestCase.settings = settings(
    max_examples=60, stateful_step_count=30, deadline=None
)
test_axis_manager_rate_limit_and_limits_hold_for_any_sequence = AxisManagerMachine.TestCase
test_axis_manager_rate_limit_and_limits_hold_for_any_sequence.__doc__ = (
    "For any sequence of samples, targets, moves, interlock toggles, stops, losses and speed "
    "scale changes, a tick never moves a current target more than v_max * speed_scale / f (the "
    "live scale), nothing leaves its limits, and nothing moves while locked."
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
