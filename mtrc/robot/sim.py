"""``SimulatedRobot``: the default backend, a kinematic simulation of the arm and the hand.

Each joint behaves like a position-controlled joint (the coupled finger joints J1 and J2 are
tracked each, as commanded): its servo follows the commanded position ``lag_s`` late (default
20 ms, whole steps), under its spec's velocity limit and an acceleration limit
(``mtrc.robot.tracking.follow``), and never leaves its position limits. So a command that
respects the joint's limits is followed exactly, a little behind; a jump is approached as fast
as the limits allow and a command that stands still is reached without overshoot, as on a real
arm. The simulation integrates in fixed steps
of 1 / ``rate_hz`` on the Runtime's clock and produces one measured sample per step (a command
sent at a tick shows in the samples from the next tick on).

Assumptions, where the real robot is not modelled:

- Acceleration limits default to ``ACCELERATION_HEADROOM`` (2) times each joint's stop
  deceleration (``AxisSpec.stop_deceleration``), the highest acceleration the AxisManager
  commands: a real joint's drive is stronger than its motion limits.
- The servo lag is one time constant for every joint, not measured.
- Measurement noise is uniform in [-noise, +noise], independent per joint and sample, from a
  seeded generator. Defaults: the hand's hall sensors are accurate to 0.2 degrees (seed 3.2),
  modelled as +-0.1 degree (half that resolution); the arm's encoders are exact (no noise).
  Measured values may lie slightly outside the limits near a limit, as real sensors do.
- A joint that would pass a limit stops dead there (only after an overshoot: commands are
  clipped into the limits and the tracking brakes in time).

Determinism: the same specs, initial pose, seed, commands and ``poll`` times give the same
samples, bit for bit, however the polls split the time.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from typing import Final

import numpy as np
import numpy.typing as npt

from mtrc.clock import Clock
from mtrc.errors import ConfigError
from mtrc.robot.axes import AxisSpec
from mtrc.robot.backend import JointSample
from mtrc.robot.backend_base import BackendBase
from mtrc.robot.tracking import follow

__all__ = [
    "ACCELERATION_HEADROOM",
    "DEFAULT_LAG_S",
    "DEFAULT_MAX_STEPS_PER_POLL",
    "DEFAULT_NOISE_RAD",
    "HALL_RESOLUTION_RAD",
    "SimulatedRobot",
]

FloatArray = npt.NDArray[np.float64]

ACCELERATION_HEADROOM: Final = 2.0
"""Default acceleration limit of a joint = this times its stop deceleration [rad/s^2]."""

DEFAULT_LAG_S: Final = 0.02
"""How late the servo follows the commanded position [s] (assumption)."""

HALL_RESOLUTION_RAD: Final = math.radians(0.2)
"""The Shadow hand's joint sensors are accurate to 0.2 degrees (seed 3.2) [rad]."""

DEFAULT_NOISE_RAD: Final[Mapping[str, float]] = {"arm": 0.0, "hand": HALL_RESOLUTION_RAD / 2}
"""Half-width of the uniform measurement noise per group [rad]."""

DEFAULT_MAX_STEPS_PER_POLL: Final = 1000
"""At most this many steps (10 s at 100 Hz) are simulated and returned by one ``poll``."""

_STEP_EPS: Final = 1e-9
"""Steps due are ``floor(elapsed * rate + eps)``, so that e.g. 0.29 s at 100 Hz is 29 steps."""


class SimulatedRobot(BackendBase):
    """A simulated arm and hand, as a ``RobotBackend``.

    Args:
        specs: the joints it simulates (limits and max velocities are taken from here).
        initial: the starting position of every joint [rad] (the composition root passes the
            home pose); must lie within the limits.
        clock: the Runtime's clock; the simulation starts at ``clock.now()`` on ``connect``.
        rate_hz: integration and sample rate [Hz].
        max_acceleration: [rad/s^2], one value for all joints or per joint name (missing names
            get ``ACCELERATION_HEADROOM`` times their stop deceleration).
        lag_s: how late the servo follows the command [s] (>= 0, rounded to whole steps).
        noise_rad: measurement noise half-width [rad], one value or per joint name (missing
            names get their group's default from ``DEFAULT_NOISE_RAD``).
        seed: seeds the measurement noise.
        name: the backend's name.
        max_steps_per_poll: cap on the steps one ``poll`` simulates. If more are due (the clock
            jumped, or nobody polled for a long time), the excess time is skipped with the robot
            held still, the last ``max_steps_per_poll`` steps up to ``now`` are simulated, and the
            skipped steps are counted in ``skipped_steps``.
    """

    def __init__(
        self,
        specs: Sequence[AxisSpec],
        initial: Mapping[str, float],
        clock: Clock,
        rate_hz: float = 100.0,
        max_acceleration: Mapping[str, float] | float | None = None,
        noise_rad: Mapping[str, float] | float | None = None,
        seed: int = 0,
        name: str = "sim",
        max_steps_per_poll: int = DEFAULT_MAX_STEPS_PER_POLL,
        lag_s: float = DEFAULT_LAG_S,
    ) -> None:
        super().__init__(name, specs)
        if not (math.isfinite(rate_hz) and rate_hz > 0.0):
            raise ConfigError(f"the simulation rate must be > 0 Hz, not {rate_hz}")
        if max_steps_per_poll < 1:
            raise ConfigError(f"max_steps_per_poll must be >= 1, not {max_steps_per_poll}")
        self._index = {n: i for i, n in enumerate(self._joints)}
        self._clock = clock
        self._rate_hz = float(rate_hz)
        self._dt = 1.0 / self._rate_hz
        self._max_steps = int(max_steps_per_poll)
        self._lower = np.array([s.lower for s in self._specs], dtype=np.float64)
        self._upper = np.array([s.upper for s in self._specs], dtype=np.float64)
        self._vmax = np.array([s.max_velocity for s in self._specs], dtype=np.float64)
        if not (math.isfinite(lag_s) and lag_s >= 0.0):
            raise ConfigError(f"the servo lag must be >= 0 s, not {lag_s}")
        self._lag_steps = round(lag_s * self._rate_hz)
        headroom = {s.name: ACCELERATION_HEADROOM * s.stop_deceleration for s in self._specs}
        self._amax = self._per_joint(max_acceleration, headroom, "acceleration")
        if not np.all(self._amax > 0.0):
            raise ConfigError("accelerations must be > 0 rad/s^2")
        self._noise = self._per_joint(noise_rad, DEFAULT_NOISE_RAD, "noise")
        if not np.all(self._noise >= 0.0):
            raise ConfigError("noise half-widths must be >= 0 rad")
        self._pos = self._initial_positions(initial)
        self._vel = np.zeros(len(self._joints))
        self._cmd = self._pos.copy()
        self._ref = self._pos.copy()  # the servo's reference: the command lag_s ago [rad]
        self._delay: deque[FloatArray] = deque([self._pos.copy()] * self._lag_steps)
        self._rng = np.random.default_rng(seed)
        self._connected = False
        self._t0 = 0.0
        self._steps = 0
        self.skipped_steps = 0
        """Steps skipped (robot held still) because a poll was due more than the cap."""

    # ---- RobotBackend ----------------------------------------------------------------------

    @property
    def connected(self) -> bool:
        """Whether the simulation runs (``connect`` called, ``close`` not since)."""
        return self._connected

    def connect(self) -> None:
        """Start (or resume) the simulation at ``clock.now()``; idempotent."""
        if self._connected:
            return
        self._connected = True
        self._t0 = self._clock.now()
        self._steps = 0
        self._vel[:] = 0.0  # a robot that was disconnected stood still
        self._ref = self._pos.copy()
        self._delay = deque([self._cmd.copy()] * self._lag_steps)

    def close(self) -> None:
        """Stop the simulation; the robot keeps its state for a later ``connect``."""
        self._connected = False

    def send(self, commands: Mapping[str, float]) -> None:
        """Command positions [rad] (clipped into the limits). Atomic: an unknown joint
        (``UnknownJointError``) or a non-finite value (``NonFiniteValueError``) changes nothing.
        """
        for joint, value in self._checked(commands).items():
            self._cmd[self._index[joint]] = value

    def poll(self, now: float) -> list[JointSample]:
        """Simulate up to ``now`` [s] in whole steps; return one sample per step, oldest first.

        At most ``max_steps_per_poll`` samples per call (see the class docstring). A ``now``
        before the last step returns nothing.
        """
        self._require_connected()
        due = math.floor((now - self._t0) * self._rate_hz + _STEP_EPS) - self._steps
        if due <= 0:
            return []
        if due > self._max_steps:
            self.skipped_steps += due - self._max_steps
            self._steps += due - self._max_steps
            due = self._max_steps
        samples: list[JointSample] = []
        for _ in range(due):
            self._integrate()
            self._steps += 1
            samples.append(self._sample(self._t0 + self._steps / self._rate_hz))
        return self._received(samples)

    # ---- inspection (tests, viewer) --------------------------------------------------------

    @property
    def true_positions(self) -> dict[str, float]:
        """The simulated (noise-free) joint positions [rad]."""
        return dict(zip(self._joints, self._pos.tolist(), strict=True))

    @property
    def velocities(self) -> dict[str, float]:
        """The simulated joint velocities [rad/s]."""
        return dict(zip(self._joints, self._vel.tolist(), strict=True))

    @property
    def commanded(self) -> dict[str, float]:
        """The commanded positions [rad] (the initial pose before the first ``send``)."""
        return dict(zip(self._joints, self._cmd.tolist(), strict=True))

    # ---- the simulation --------------------------------------------------------------------

    def _integrate(self) -> None:
        """One step: the servo's reference is the command ``lag_s`` ago; the joint follows it."""
        self._delay.append(self._cmd.copy())
        previous, self._ref = self._ref, self._delay.popleft()
        ref_velocity = (self._ref - previous) / self._dt
        pos, vel = follow(
            self._pos, self._vel, self._ref, ref_velocity, self._vmax, self._amax, self._dt
        )
        at_limit = (pos < self._lower) | (pos > self._upper)
        self._pos = np.clip(pos, self._lower, self._upper)
        self._vel = np.where(at_limit, 0.0, vel)

    def _sample(self, stamp: float) -> JointSample:
        noise = self._rng.uniform(-1.0, 1.0, size=len(self._joints)) * self._noise
        measured = self._pos + noise
        return JointSample(
            stamp=stamp, positions=dict(zip(self._joints, measured.tolist(), strict=True))
        )

    # ---- helpers ---------------------------------------------------------------------------

    def _lookup(self, joint: str) -> int:
        """The index of ``joint``; ``UnknownJointError`` for one it does not simulate."""
        return self._index[self._joint_spec(joint).name]

    def _per_joint(
        self, value: Mapping[str, float] | float | None, defaults: Mapping[str, float], what: str
    ) -> FloatArray:
        """Per-joint values: one for all, or per joint name; missing names get ``defaults``,
        keyed by joint name or, failing that, by group."""
        if value is None or isinstance(value, Mapping):
            given = {} if value is None else dict(value)
            for joint in given:
                self._lookup(joint)
            out = [
                float(given.get(s.name, defaults.get(s.name, defaults.get(s.group, math.nan))))
                for s in self._specs
            ]
        else:
            out = [float(value)] * len(self._specs)
        array = np.array(out, dtype=np.float64)
        if not np.all(np.isfinite(array)):
            raise ConfigError(f"every joint's {what} must be a finite number")
        return array

    def _initial_positions(self, initial: Mapping[str, float]) -> FloatArray:
        for joint in initial:
            self._lookup(joint)
        missing = [j for j in self._joints if j not in initial]
        if missing:
            raise ConfigError(
                f"the initial pose lacks joints {missing}; give every simulated joint [rad]",
                joints=missing,
            )
        pos = np.array([float(initial[j]) for j in self._joints], dtype=np.float64)
        outside = [
            j
            for j, p, lo, hi in zip(self._joints, pos, self._lower, self._upper, strict=True)
            if not lo <= p <= hi
        ]
        if outside:
            raise ConfigError(
                f"the initial pose puts joints {outside} outside their limits (or is not finite)",
                joints=outside,
            )
        return pos
