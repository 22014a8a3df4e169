"""SimulatedRobot: the default backend tracks commands like a robot would, deterministically."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mtrc.clock import VirtualClock
from mtrc.errors import ConfigError, RefusedError, UnknownJointError
from mtrc.robot.axes import AxisManager, AxisSpec, NonFiniteValueError
from mtrc.robot.backend import JointSample, RobotBackend
from mtrc.robot.sim import HALL_RESOLUTION_RAD, SimulatedRobot

DT = 0.01
SPECS = (
    AxisSpec("lwr_arm_0_joint", "arm", -2.97, 2.97, 1.9),
    AxisSpec("lwr_arm_1_joint", "arm", -2.09, 2.09, 1.9),
    AxisSpec("FFJ3", "hand", 0.0, 1.57, 2.0),
    AxisSpec("THJ5", "hand", -1.05, 1.05, 4.0),
)
NAMES = tuple(s.name for s in SPECS)
HOME = {"lwr_arm_0_joint": 0.0, "lwr_arm_1_joint": 0.5, "FFJ3": 0.0, "THJ5": 0.2}
ACCEL = {s.name: 2.0 * s.stop_deceleration for s in SPECS}  # the simulation's default


def robot(seed: int = 0, noise: float | None = 0.0) -> tuple[SimulatedRobot, VirtualClock]:
    clock = VirtualClock()
    sim = SimulatedRobot(SPECS, HOME, clock, noise_rad=noise, seed=seed)
    sim.connect()
    return sim, clock


def run(sim: SimulatedRobot, clock: VirtualClock, seconds: float) -> list[JointSample]:
    """Advance in irregular chunks (as a real event loop would) and collect every sample."""
    samples: list[JointSample] = []
    end = clock.now() + seconds
    chunks = [0.0037, 0.011, 0.0, 0.02, 0.0063]
    k = 0
    while clock.now() < end - 1e-12:
        clock.set(min(clock.now() + chunks[k % len(chunks)], end))
        samples += sim.poll(clock.now())
        k += 1
    return samples


def track(samples: list[JointSample], name: str) -> np.ndarray:
    return np.array([s.positions[name] for s in samples])


def test_is_a_robot_backend() -> None:
    """The Runtime can drive the simulated robot like any bridge."""
    sim, _ = robot()
    assert isinstance(sim, RobotBackend)
    assert sim.joints == NAMES and sim.name == "sim"


def test_it_starts_and_holds_at_the_initial_pose() -> None:
    """Before any command the robot holds the pose it was started in."""
    sim, clock = robot()
    assert sim.true_positions == HOME == sim.commanded
    samples = run(sim, clock, 1.0)
    assert all(dict(s.positions) == HOME for s in samples)


def test_it_samples_at_100_hz_on_the_given_clock() -> None:
    """Over one virtual second, polled irregularly, it reports 100 samples, 10 ms apart."""
    sim, clock = robot()
    samples = run(sim, clock, 1.0)
    assert len(samples) == 100
    stamps = np.array([s.stamp for s in samples])
    assert stamps[0] == pytest.approx(DT)
    assert stamps[-1] == pytest.approx(1.0) and stamps[-1] <= clock.now()
    assert np.allclose(np.diff(stamps), DT)
    assert sim.last_stamp == stamps[-1]
    assert sim.poll(clock.now()) == []


def test_it_converges_to_a_command_within_velocity_and_acceleration_limits() -> None:
    """A commanded pose is reached exactly, without overshoot, never faster than each joint's
    max velocity or acceleration (by default twice each joint's stop deceleration)."""
    sim, clock = robot()
    command = {"lwr_arm_0_joint": 1.0, "lwr_arm_1_joint": -0.4, "FFJ3": 1.5, "THJ5": -0.9}
    sim.send(command)
    samples = run(sim, clock, 4.0)
    for spec in SPECS:
        xs = np.concatenate([[HOME[spec.name]], track(samples, spec.name)])
        steps = np.diff(xs)
        accel = np.diff(np.concatenate([[0.0], steps]))
        assert np.all(np.abs(steps) <= spec.max_velocity * DT + 1e-12), spec.name
        assert np.all(np.abs(accel) <= ACCEL[spec.name] * DT * DT * (1 + 1e-9)), spec.name
        direction = math.copysign(1.0, command[spec.name] - HOME[spec.name])
        assert np.all(direction * (xs - command[spec.name]) <= 1e-12), spec.name
        assert xs[-1] == command[spec.name]
    # 1 rad at 2.53 rad/s^2 with 1.9 rad/s max: about 2 * sqrt(1 / 2.53) = 1.26 s, accelerating
    # then braking (plus the 20 ms lag); it is there well before 2 s.
    arm0 = track(samples, "lwr_arm_0_joint")
    assert arm0[int(2.0 / DT)] == 1.0


def test_commands_are_clipped_and_bad_commands_change_nothing() -> None:
    """Commands beyond a limit stop at the limit; unknown joints or NaN are refused whole."""
    sim, clock = robot()
    sim.send({"FFJ3": 9.0})
    assert sim.commanded["FFJ3"] == 1.57
    with pytest.raises(UnknownJointError):
        sim.send({"lwr_arm_0_joint": 1.0, "FFJ9": 0.0})
    with pytest.raises(NonFiniteValueError):
        sim.send({"lwr_arm_0_joint": 1.0, "THJ5": math.nan})
    assert sim.commanded == {**HOME, "FFJ3": 1.57}
    samples = run(sim, clock, 2.0)
    assert samples[-1].positions["FFJ3"] == 1.57


@settings(max_examples=25, deadline=None)
@given(
    st.lists(
        st.tuples(st.sampled_from(NAMES), st.floats(-5.0, 5.0), st.floats(0.0, 0.3)),
        min_size=1,
        max_size=12,
    )
)
def test_it_never_leaves_the_limits(commands: list[tuple[str, float, float]]) -> None:
    """Whatever is commanded, and whenever, every joint stays within its limits."""
    sim, clock = robot()
    for name, value, wait in commands:
        sim.send({name: value})
        clock.advance(wait)
        for sample in sim.poll(clock.now()):
            for spec in SPECS:
                assert spec.lower <= sample.positions[spec.name] <= spec.upper


def test_the_same_seed_gives_the_same_samples_bit_for_bit() -> None:
    """Two robots with the same seed, commands and clock produce identical samples; polling
    in other chunks does not change them; another seed gives other noise."""
    a, clock_a = robot(seed=7, noise=None)
    b, clock_b = robot(seed=7, noise=None)
    c, clock_c = robot(seed=8, noise=None)
    for sim in (a, b, c):
        sim.send({"lwr_arm_0_joint": 0.3, "FFJ3": 0.8})
    samples_a = run(a, clock_a, 1.0)
    samples_b: list[JointSample] = []
    for _ in range(4):
        clock_b.advance(0.25)
        samples_b += b.poll(clock_b.now())
    samples_c = run(c, clock_c, 1.0)
    assert samples_a == samples_b
    assert [s.positions["FFJ3"] for s in samples_a] != [s.positions["FFJ3"] for s in samples_c]


def test_hand_noise_stays_within_the_hall_sensor_accuracy_and_arm_is_exact() -> None:
    """The hand's measured angles are off by at most 0.1 degree (half the sensors' 0.2 degree
    accuracy), spread across that band; the arm's encoders read the exact angle."""
    sim, clock = robot(noise=None)
    samples = run(sim, clock, 2.0)
    for name in ("FFJ3", "THJ5"):
        errors = track(samples, name) - HOME[name]
        assert np.all(np.abs(errors) <= HALL_RESOLUTION_RAD / 2 + 1e-15)
        assert errors.max() - errors.min() > HALL_RESOLUTION_RAD / 2
    for name in ("lwr_arm_0_joint", "lwr_arm_1_joint"):
        assert np.all(track(samples, name) == HOME[name])


def test_a_clock_jump_returns_a_bounded_number_of_samples() -> None:
    """After hours without a poll, one poll returns at most its cap, ending at the present."""
    clock = VirtualClock()
    sim = SimulatedRobot(SPECS, HOME, clock, noise_rad=0.0, max_steps_per_poll=50)
    sim.connect()
    clock.advance(3 * 3600.0)
    samples = sim.poll(clock.now())
    assert len(samples) == 50
    assert samples[-1].stamp == pytest.approx(clock.now())
    assert sim.skipped_steps == 3 * 3600 * 100 - 50
    clock.advance(0.05)
    assert len(sim.poll(clock.now())) == 5


def test_it_must_be_connected_and_configured_sensibly() -> None:
    """Polling an unconnected robot, or starting outside the limits, is a clear error."""
    clock = VirtualClock()
    sim = SimulatedRobot(SPECS, HOME, clock)
    with pytest.raises(RefusedError, match="connect"):
        sim.poll(1.0)
    with pytest.raises(ConfigError, match="FFJ3"):
        SimulatedRobot(SPECS, {**HOME, "FFJ3": -1.0}, clock)
    with pytest.raises(ConfigError, match="lacks"):
        SimulatedRobot(SPECS, {"FFJ3": 0.0}, clock)


def test_closed_loop_with_the_axis_manager_reaches_a_target() -> None:
    """AxisManager and simulated robot on a virtual clock: the manager initialises from the
    robot's samples, and a target set afterwards is reached by the robot."""
    clock = VirtualClock()
    sim = SimulatedRobot(SPECS, HOME, clock, seed=3)
    sim.connect()
    axes = AxisManager(SPECS, rate_hz=100.0, speed_scale=0.5)

    def cycle() -> None:
        clock.advance(DT)
        for sample in sim.poll(clock.now()):
            axes.measure(sample.positions)
        commands = axes.tick().commands
        sim.send({name: rad for group in commands.values() for name, rad in group.items()})

    for _ in range(20):
        cycle()
    assert axes.status == "ok"
    axes.set_interlock(True)
    goal = {"lwr_arm_0_joint": -0.6, "lwr_arm_1_joint": 0.9, "FFJ3": 1.2, "THJ5": 0.7}
    axes.set_targets(goal)
    for _ in range(300):
        cycle()
    assert sim.true_positions == goal
    measured = axes.snapshot().as_dict("measured")
    for name, value in goal.items():
        assert abs(measured[name] - value) <= HALL_RESOLUTION_RAD / 2 + 1e-15
