"""``follow``: one step of a velocity- and acceleration-limited joint following a reference.

The simulated robot's joints and the FRI bridge's interpolation both move like this: each step
the joint takes the reference's own velocity plus what closes the gap to it, never faster than it
could still brake to match the reference within its acceleration limit, then clips the velocity
change to ``max_acceleration * dt`` and the speed to ``max_velocity``. A reference that itself
respects the limits is followed exactly; a jump (or one too fast) is approached time-optimally,
never faster than the joint could still stop where the reference is sure to get to, so it does
not overshoot a reference that stops, even one that brakes as hard as the joint can.

Arrays are per joint, elementwise: positions [rad], velocities [rad/s], accelerations [rad/s^2],
``dt`` [s].
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

__all__ = ["braking_speed", "follow", "stopping_distance"]

FloatArray = npt.NDArray[np.float64]


def follow(
    position: FloatArray,
    velocity: FloatArray,
    reference: FloatArray,
    reference_velocity: FloatArray,
    max_velocity: FloatArray,
    max_acceleration: FloatArray,
    dt: float,
    sure_to_reach: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray]:
    """One step of ``dt`` towards ``reference`` (where the reference is at the end of the step,
    moving at ``reference_velocity``); returns the new position and velocity.

    ``sure_to_reach`` [rad]: where the reference will at least get to (for a stream of targets,
    where it could stop at the earliest); the joint never moves so fast that it could not stop
    there, and does not go back to a reference that is sure to come past it. None: where the
    reference stops when it brakes from ``reference_velocity`` at ``max_acceleration``.
    """
    gap = reference - reference_velocity * dt - position  # the gap before the reference moved
    unit = max_acceleration * dt * dt
    closing = np.minimum(np.abs(gap), braking_speed(np.abs(gap), unit)) / dt
    wanted = reference_velocity + np.sign(gap) * closing
    if sure_to_reach is None:
        step = np.abs(reference_velocity) * dt
        sure_to_reach = reference + np.sign(reference_velocity) * stopping_distance(step, unit)
    wanted = _able_to_stop_at(sure_to_reach, wanted, position, unit, dt)
    wanted = _waiting_for_it(sure_to_reach, wanted, position, reference)
    new_velocity = np.clip(
        wanted, velocity - max_acceleration * dt, velocity + max_acceleration * dt
    )
    new_velocity = np.clip(new_velocity, -max_velocity, max_velocity)
    return position + new_velocity * dt, new_velocity


def _able_to_stop_at(
    point: FloatArray, wanted: FloatArray, position: FloatArray, unit: FloatArray, dt: float
) -> FloatArray:
    """``wanted`` [rad/s], capped so that braking from it by ``unit`` [rad] per step stops at
    ``point`` [rad] at the latest (only a velocity towards ``point`` is capped).

    A joint catching up a reference that then brakes as hard as the joint can could not brake
    harder than it: without the cap it would pass where the reference stops and turn back.
    """
    room = point - position
    reach = braking_speed(np.abs(room), unit) / dt
    return np.where(room >= 0.0, np.minimum(wanted, reach), np.maximum(wanted, -reach))


def _waiting_for_it(
    point: FloatArray, wanted: FloatArray, position: FloatArray, reference: FloatArray
) -> FloatArray:
    """``wanted`` [rad/s], but not back to a reference behind the joint that is sure to come
    past it on its way to ``point`` [rad] (one that paused, say): there the joint waits."""
    towards = np.sign(point - position)
    passing = ((position - reference) * (point - position) >= 0.0) & (position != reference)
    return np.where(passing, towards * np.maximum(towards * wanted, 0.0), wanted)


def stopping_distance(step: FloatArray, unit: FloatArray) -> FloatArray:
    """How far [rad] a joint that just took ``step`` [rad] still goes when each further step
    shrinks by ``unit`` [rad] (= a dt^2) until it stops, elementwise (``step`` excluded).

    From a step of ``(n + f) unit`` (n whole, 0 <= f < 1) the further steps are ``(n - 1 + f)
    unit`` down to ``f unit``: ``unit n (f + (n - 1) / 2)`` in all.
    """
    s = step / unit
    n = np.floor(s)
    f = s - n
    return np.asarray(unit * n * (f + (n - 1.0) / 2.0), dtype=np.float64)


def braking_speed(distance: FloatArray, unit: FloatArray) -> FloatArray:
    """The largest step [rad] from which braking by ``unit`` [rad] per step stops within
    ``distance`` [rad] (step included), elementwise; ``unit`` = a dt^2.

    A step of ``(n + f) unit`` (n whole, 0 <= f < 1) followed by steps shrinking by ``unit``
    covers ``unit (n + 1) (n / 2 + f)`` in all; solve that for the largest n, then for f.
    """
    d = distance / unit
    n = np.floor((np.sqrt(1.0 + 8.0 * d) - 1.0) / 2.0)
    n = np.where(n * (n + 1.0) / 2.0 > d, n - 1.0, n)  # guard against rounding up
    f = np.clip((d - n * (n + 1.0) / 2.0) / (n + 1.0), 0.0, 1.0)
    return np.asarray((n + f) * unit, dtype=np.float64)
