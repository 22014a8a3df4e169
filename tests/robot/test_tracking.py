"""``follow``: a velocity- and acceleration-limited joint following a reference (the simulated
robot's joints and the FRI bridge's interpolation)."""

from __future__ import annotations

import numpy as np

from mtrc.robot.tracking import braking_speed, follow, stopping_distance

DT = 0.01  # [s]
AMAX = np.array([2.0])  # [rad/s^2]
VMAX = np.array([1.0])  # [rad/s]
UNIT = AMAX * DT * DT


def _run(
    reference: np.ndarray, position: float, velocity: float, before: float | None = None
) -> np.ndarray:
    """The joint's positions [rad] following ``reference`` (one per step) from ``position`` at
    ``velocity``; ``before``: the reference a step before the first (None: moving like the
    joint)."""
    pos, vel = np.array([position]), np.array([velocity])
    path = []
    previous = reference[0] - velocity * DT if before is None else before
    for ref in reference:
        pos, vel = follow(
            pos, vel, np.array([ref]), np.array([(ref - previous) / DT]), VMAX, AMAX, DT
        )
        previous = ref
        path.append(pos[0])
    return np.array(path)


def _braking(start: float, speed: float, steps: int, cruise: int = 10) -> np.ndarray:
    """A reference that moves at ``speed`` [rad/s] from ``start`` for ``cruise`` steps, then
    brakes at AMAX."""
    v, x, out = speed, start, []
    for k in range(steps):
        if k >= cruise:
            v = max(v - AMAX[0] * DT, 0.0)
        x += v * DT
        out.append(x)
    return np.array(out)


def _within_limits(path: np.ndarray, start: float, velocity: float) -> bool:
    v = np.diff(np.concatenate([[start - velocity * DT, start], path])) / DT
    return bool(np.all(np.abs(v) <= VMAX + 1e-9) and np.all(np.abs(np.diff(v)) <= AMAX * DT + 1e-9))


def test_a_reference_within_the_limits_is_followed_exactly() -> None:
    reference = _braking(0.0, 0.5, 60)
    path = _run(reference, 0.0, 0.5)
    assert np.abs(path - reference).max() < 1e-12


def test_a_joint_catching_up_a_reference_that_brakes_at_full_deceleration_does_not_overshoot() -> (
    None
):
    """The reference jumps 15 mm ahead, then brakes as hard as the joint can: the joint catches
    up as far as it could still stop, reaches where the reference stops and never turns back
    (before, it passed that point by 2 mm and came back)."""
    reference = _braking(0.015, 0.5, 60)
    path = _run(reference, 0.0, 0.5)
    assert np.all(np.diff(path) >= -1e-12)
    assert abs(path[-1] - reference[-1]) < 1e-12
    assert _within_limits(path, 0.0, 0.5)


def test_a_joint_does_not_go_back_to_a_reference_that_paused_but_is_sure_to_come_past_it() -> None:
    """The joint moves at 0.1 rad/s, 2 mrad ahead of a reference that stands still while its
    stream is sure to get 20 mrad further (a stream that stalled): it brakes to a stop and
    waits, it does not come back."""
    pos, vel = np.array([0.002]), np.array([0.1])
    path = []
    for _ in range(30):
        pos, vel = follow(
            pos, vel, np.zeros(1), np.zeros(1), VMAX, AMAX, DT, sure_to_reach=np.array([0.02])
        )
        path.append(pos[0])
    assert np.all(np.diff(path) >= 0.0)
    assert vel[0] == 0.0
    assert path[-1] < 0.02


def test_a_jump_to_a_reference_that_stands_still_is_reached_without_overshoot() -> None:
    path = _run(np.full(80, 0.1), 0.0, 0.0)
    assert np.all(np.diff(path) >= -1e-12)
    assert abs(path[-1] - 0.1) < 1e-12
    assert _within_limits(path, 0.0, 0.0)


def test_stopping_distance_and_braking_speed_agree() -> None:
    """From the largest step that stops within a distance, the steps that follow cover the
    rest of it: step + stopping_distance(step) <= distance, and a bit more would not fit."""
    for distance in np.linspace(0.0, 0.05, 101):
        d = np.array([distance])
        step = braking_speed(d, UNIT)
        assert step + stopping_distance(step, UNIT) <= d + 1e-15
        bigger = step + 1e-9
        assert bigger + stopping_distance(bigger, UNIT) > d
