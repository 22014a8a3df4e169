"""``follow``: one step of a velocity- and acceleration-limited joint following a reference.

The simulated robot's joints and the FRI bridge's interpolation both move like this: each step
the joint takes the reference's own velocity plus what closes the gap to it, never faster than it
could still brake to match the reference within its acceleration limit, then clips the velocity
change to ``max_acceleration * dt`` and the speed to ``max_velocity``. A reference that itself
respects the limits is followed exactly; a jump (or one too fast) is approached time-optimally
without overshoot where the reference stands still.

Arrays are per joint, elementwise: positions [rad], velocities [rad/s], accelerations [rad/s^2],
``dt`` [s].
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

__all__ = ["braking_speed", "follow"]

FloatArray = npt.NDArray[np.float64]


def follow(
    position: FloatArray,
    velocity: FloatArray,
    reference: FloatArray,
    reference_velocity: FloatArray,
    max_velocity: FloatArray,
    max_acceleration: FloatArray,
    dt: float,
) -> tuple[FloatArray, FloatArray]:
    """One step of ``dt`` towards ``reference`` (where the reference is at the end of the step,
    moving at ``reference_velocity``); returns the new position and velocity."""
    gap = reference - reference_velocity * dt - position  # the gap before the reference moved
    unit = max_acceleration * dt * dt
    closing = np.minimum(np.abs(gap), braking_speed(np.abs(gap), unit)) / dt
    wanted = reference_velocity + np.sign(gap) * closing
    new_velocity = np.clip(
        wanted, velocity - max_acceleration * dt, velocity + max_acceleration * dt
    )
    new_velocity = np.clip(new_velocity, -max_velocity, max_velocity)
    return position + new_velocity * dt, new_velocity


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
