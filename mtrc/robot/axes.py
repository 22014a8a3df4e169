"""The AxisManager (seed 5.4): joint targets in, jerk-limited joint commands out.

Every joint of the robot is an *axis* with a target (where it shall end up), a current target (what
is commanded now), a measured value (what the robot reports), limits, and a maximum velocity,
acceleration and jerk. The manager is pure and clock-driven: it never reads time, starts no
threads and knows no asyncio. The Runtime calls ``tick()`` once per period (1 / ``rate_hz``),
feeds measured joint states through ``measure()`` and sends the commands that ``tick()`` returns
to the backends.

Rules (SI units throughout: [rad], [rad/s], [rad/s^2], [rad/s^3], [s]):

- Initialisation (seed 5.4.3): until every axis has ``init_samples`` measured samples, targets are
  refused and ``tick()`` returns no commands; then measured values are copied into the targets and
  current targets. Before that, values that do not exist yet read NaN in snapshots.
- Motion (replaces the seed's rate limit, 5.4.4): each group (arm, hand) has one online
  trajectory generator (``mtrc.robot.motion.GroupGenerator``, Ruckig). Every tick it moves the
  group's current targets (with their velocities and accelerations) towards the targets within
  each axis's ``max_velocity * speed_scale``, ``max_acceleration`` and ``max_jerk``, phase
  synchronised: the axes of a group that move to targets start and end together. A
  constant-speed move (``start_moving``) ramps up to its speed and, when it ends or nears a
  limit, down again.
- Speed scale: given at construction and changeable live (``set_speed_scale``); a change
  applies from the next tick on. Dropping it below an axis's current speed is a stop (below).
- Limits: targets are clipped into ``[lower, upper]``, and so are measured values copied into
  targets and the commands sent.
- Stops (docs/protocol.md "Stopping"): ``stop()``, releasing the interlock, a speed drop below a
  current speed and ``lose_robot`` of another group *brake*: every moving axis decelerates along
  its current motion to standstill at its ``stop_deceleration`` (within its jerk limit), and its
  target becomes the position where it comes to rest. The command never reverses. An axis at rest
  stays where it is. While a group brakes, targets and moves are refused (``BrakingError``).
- Interlock: the manager starts locked. Releasing brakes as above and cancels constant moves;
  targets are refused until the interlock is engaged again, and engaging resumes nothing (the old
  targets were overwritten by the rest positions).
- Robot lost: ``lose_robot(joints)``: the groups of ``joints`` stop where they were last measured
  (targets := last measured values; nothing better is known) and get no commands; the other
  groups brake. Targets are refused until the lost axes have ``init_samples`` fresh samples;
  then the lost groups start from their measured values.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Final, Literal

import numpy as np
import numpy.typing as npt

from mtrc.errors import BadMessageError, ConfigError, RefusedError, UnknownJointError
from mtrc.robot.motion import AIM_POSITION, AIM_STOP, AIM_VELOCITY, REST_EPS, GroupGenerator

__all__ = [
    "GROUPS",
    "STOP_TIME_S",
    "AxesSnapshot",
    "AxisManager",
    "AxisSpec",
    "BrakingError",
    "Group",
    "InterlockError",
    "NonFiniteValueError",
    "NotControllableError",
    "NotInitializedError",
    "Status",
    "TickResult",
]

_log = logging.getLogger(__name__)

Group = Literal["arm", "hand"]
Status = Literal["initializing", "ok", "lost"]
FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

GROUPS: Final[tuple[Group, ...]] = ("arm", "hand")
"""The axis groups, in the order commands are grouped (seed 5.4.5: arm first, then hand)."""

DEFAULT_MAX_ACCELERATION: Final[dict[str, float]] = {"arm": 0.5, "hand": 10.0}
"""Motion acceleration limits per group where an ``AxisSpec`` gives none [rad/s^2]; the robot
description (``mtrc.kinematics.description.MOTION_LIMITS``) gives every joint its own."""

DEFAULT_MAX_JERK: Final[dict[str, float]] = {"arm": 10.0, "hand": 200.0}
"""Jerk limits per group where an ``AxisSpec`` gives none [rad/s^3]."""

STOP_TIME_S: Final = 1.5
"""A braking stop decelerates at least at ``max_velocity / STOP_TIME_S``, so that with the jerk
ramps a joint at full speed is at rest within 2 s (docs/protocol.md "Stopping")."""


# --------------------------------------------------------------------------------------------
# Errors


class NotInitializedError(RefusedError):
    """A request before the manager has measured every axis ``init_samples`` times (seed 5.4.3),
    or while the robot is lost."""


class InterlockError(RefusedError):
    """A request that moves the robot while the interlock is not engaged."""

    cause = "interlock_off"


class NotControllableError(RefusedError):
    """A target or move for an axis that is measured only (e.g. a coupled finger joint)."""


class BrakingError(RefusedError):
    """A request while a group brakes to a stop; it is taken once the robot stands still."""

    cause = "braking"


class NonFiniteValueError(BadMessageError):
    """A NaN or infinite target, velocity or measured value."""


# --------------------------------------------------------------------------------------------
# Value types


@dataclass(frozen=True)
class AxisSpec:
    """One axis (joint) of the robot.

    Attributes:
        name: the joint name (docs/protocol.md), e.g. ``lwr_arm_0_joint`` or ``FFJ3``.
        group: ``"arm"`` or ``"hand"``: which command group (and usually backend) drives it.
        lower: lower position limit [rad].
        upper: upper position limit [rad], ``>= lower``.
        max_velocity: the axis's maximum speed [rad/s], ``> 0``, before ``speed_scale``.
        controllable: ``False`` for axes that are measured but take no targets (e.g. coupled J1).
        max_acceleration: the motion acceleration limit [rad/s^2], ``> 0``; NaN (default): the
            group's ``DEFAULT_MAX_ACCELERATION``.
        max_jerk: the jerk limit [rad/s^3], ``> 0``; NaN (default): ``DEFAULT_MAX_JERK``.
    """

    name: str
    group: Group
    lower: float
    upper: float
    max_velocity: float
    controllable: bool = True
    max_acceleration: float = math.nan
    max_jerk: float = math.nan

    @property
    def acceleration(self) -> float:
        """The motion acceleration limit [rad/s^2] (the group default where none is given)."""
        a = self.max_acceleration
        return DEFAULT_MAX_ACCELERATION[self.group] if math.isnan(a) else a

    @property
    def jerk(self) -> float:
        """The jerk limit [rad/s^3] (the group default where none is given)."""
        j = self.max_jerk
        return DEFAULT_MAX_JERK[self.group] if math.isnan(j) else j

    @property
    def stop_deceleration(self) -> float:
        """The deceleration of a braking stop [rad/s^2]: the motion limit, or more where that
        would not stop full speed within ``STOP_TIME_S`` (plus the jerk ramps)."""
        return max(self.acceleration, self.max_velocity / STOP_TIME_S)

    def __post_init__(self) -> None:
        data = {"joint": self.name, "lower": self.lower, "upper": self.upper}
        if not self.name:
            raise ConfigError("an axis needs a non-empty name", **data)
        if self.group not in GROUPS:
            raise ConfigError(
                f"axis {self.name!r} has group {self.group!r}; use 'arm' or 'hand'",
                group=self.group,
                **data,
            )
        if not (math.isfinite(self.lower) and math.isfinite(self.upper)):
            raise ConfigError(f"axis {self.name!r} needs finite limits [rad]", **data)
        if self.lower > self.upper:
            raise ConfigError(
                f"axis {self.name!r} has lower limit {self.lower} rad above its upper limit "
                f"{self.upper} rad",
                **data,
            )
        if not (math.isfinite(self.max_velocity) and self.max_velocity > 0.0):
            raise ConfigError(
                f"axis {self.name!r} needs a finite max_velocity > 0 rad/s, "
                f"not {self.max_velocity}",
                max_velocity=self.max_velocity,
                **data,
            )
        for what, value in (
            ("max_acceleration", self.max_acceleration),
            ("max_jerk", self.max_jerk),
        ):
            if not (math.isnan(value) or (math.isfinite(value) and value > 0.0)):
                raise ConfigError(
                    f"axis {self.name!r} needs a finite {what} > 0, not {value}",
                    **{what: value},
                    **data,
                )


@dataclass(frozen=True)
class AxesSnapshot:
    """An immutable picture of all axes, in ``names`` order.

    Attributes:
        names: the axis names.
        target: where each axis shall end up [rad] (NaN before the first initialisation; two
            snapshots with the same values compare equal, NaN included).
        current_target: what is commanded now [rad] (NaN before the first initialisation).
        measured: the latest measured value [rad] (NaN until the axis has been measured).
        initialized: ``status == "ok"``: targets are accepted (if the interlock is engaged) and
            commands are produced.
        interlock: the interlock is engaged (the robot may move).
        status: ``"initializing"``, ``"ok"`` or ``"lost"`` (docs/protocol.md ``state.robot``).
        samples: fresh samples counted towards (re-)initialisation, the minimum over all axes,
            capped at ``init_samples`` (for an "initialising 12/20" display).
    """

    names: tuple[str, ...]
    target: tuple[float, ...]
    current_target: tuple[float, ...]
    measured: tuple[float, ...]
    initialized: bool
    interlock: bool
    status: Status
    samples: int

    def as_dict(self, field: Literal["target", "current_target", "measured"]) -> dict[str, float]:
        """Return one of the value tuples as a mapping name -> value [rad]."""
        values: tuple[float, ...] = getattr(self, field)
        return dict(zip(self.names, values, strict=True))


@dataclass(frozen=True)
class TickResult:
    """What one ``AxisManager.tick()`` produced.

    Attributes:
        commands: current targets [rad] grouped ``{"arm": {name: rad}, "hand": {...}}`` (only
            groups that have axes); empty before initialisation and while the robot is lost.
        moved: whether any current target changed in this tick.
    """

    commands: dict[str, dict[str, float]]
    moved: bool


Observer = Callable[[AxesSnapshot], None]


# --------------------------------------------------------------------------------------------
# The rate limiter


# --------------------------------------------------------------------------------------------
# The manager


class AxisManager:
    """Targets, motion, interlock, initialisation and stops for all axes (seed 5.4).

    Args:
        specs: the axes, in the order of every list (``names``); names must be unique.
        rate_hz: tick rate ``f`` [Hz]; ``tick()`` is one period 1 / f.
        speed_scale: every axis's maximum speed is ``max_velocity * speed_scale`` (0 < s <= 1),
            at first (``set_speed_scale`` changes it live).
        init_samples: measured samples of every axis needed before targets are accepted.
    """

    def __init__(
        self,
        specs: Sequence[AxisSpec],
        rate_hz: float,
        speed_scale: float = 1.0,
        init_samples: int = 20,
    ) -> None:
        _check_settings(specs, rate_hz, speed_scale, init_samples)
        self._specs = tuple(specs)
        self._names = tuple(s.name for s in self._specs)
        self._index = {name: i for i, name in enumerate(self._names)}
        self._rate_hz = float(rate_hz)
        self._dt = 1.0 / self._rate_hz
        self._speed_scale = float(speed_scale)
        self._init_samples = int(init_samples)
        self._lower = np.array([s.lower for s in self._specs], dtype=np.float64)
        self._upper = np.array([s.upper for s in self._specs], dtype=np.float64)
        self._base_speed = np.array([s.max_velocity for s in self._specs])  # [rad/s], unscaled
        self._max_speed = self._base_speed * self._speed_scale
        self._accel = np.array([s.acceleration for s in self._specs])
        self._jerk = np.array([s.jerk for s in self._specs])
        self._stop_decel = np.array([s.stop_deceleration for s in self._specs])
        self._groups = {
            g: tuple(i for i, s in enumerate(self._specs) if s.group == g) for g in GROUPS
        }
        self._group_index = {g: np.array(idx, dtype=np.int64) for g, idx in self._groups.items()}
        self._group_slice = {  # a group's axes are usually contiguous: views, no copies
            g: slice(idx[0], idx[-1] + 1)
            if idx and list(idx) == list(range(idx[0], idx[-1] + 1))
            else self._group_index[g]
            for g, idx in self._groups.items()
        }
        self._generators = {
            g: GroupGenerator(self._accel[list(idx)], self._jerk[list(idx)], self._dt)
            for g, idx in self._groups.items()
            if idx
        }
        self._controllable = tuple(s.controllable for s in self._specs)
        n = len(self._specs)
        self._target = np.full(n, np.nan)
        self._current = np.full(n, np.nan)
        self._measured = np.full(n, np.nan)
        self._velocity = np.zeros(n)  # constant moves [rad/s]; 0 = none
        self._speed_cap = np.full(n, np.inf)  # a constant move ending at a limit keeps its speed
        self._aim = np.full(n, AIM_POSITION, dtype=np.int64)
        self._decel = self._accel.copy()  # [rad/s^2] of AIM_STOP axes
        self._braking = np.zeros(n, dtype=bool)  # part of a braking stop (targets refused)
        self._stop_sign = np.zeros(n)  # direction of motion when the stop began
        self._samples = np.zeros(n, dtype=np.int64)
        self._status: Status = "initializing"
        self._uninitialised: set[Group] = {g for g, idx in self._groups.items() if idx}
        self._lost: set[Group] = set()
        self._engaged = False
        self._observers: list[Observer] = []

    # ---- read-only views -------------------------------------------------------------------

    @property
    def names(self) -> tuple[str, ...]:
        """The axis names, in the order of every list."""
        return self._names

    @property
    def specs(self) -> tuple[AxisSpec, ...]:
        """The axis specifications, in ``names`` order."""
        return self._specs

    @property
    def rate_hz(self) -> float:
        """The tick rate [Hz]."""
        return self._rate_hz

    @property
    def speed_scale(self) -> float:
        """The live speed scale: every axis's maximum speed is ``max_velocity`` times this."""
        return self._speed_scale

    @property
    def init_samples(self) -> int:
        """Samples of every axis needed before targets are accepted."""
        return self._init_samples

    @property
    def status(self) -> Status:
        """``"initializing"`` (never initialised yet), ``"ok"`` or ``"lost"``."""
        return self._status

    @property
    def initialized(self) -> bool:
        """Whether targets are accepted (given the interlock) and commands produced."""
        return self._status == "ok"

    @property
    def interlock_engaged(self) -> bool:
        """Whether the interlock is engaged (the robot may move)."""
        return self._engaged

    @property
    def braking(self) -> bool:
        """Whether a braking stop is in progress (targets and moves are refused until rest)."""
        return bool(self._braking.any())

    def max_speed(self, name: str) -> float:
        """The axis's maximum speed after the live ``speed_scale`` [rad/s]."""
        return float(self._max_speed[self._lookup(name)])

    def commanded_velocity(self) -> dict[str, float]:
        """The commanded velocity of every axis [rad/s] (0 before initialisation)."""
        return dict(zip(self._names, self._state(1).tolist(), strict=True))

    def commanded_acceleration(self) -> dict[str, float]:
        """The commanded acceleration of every axis [rad/s^2] (0 before initialisation)."""
        return dict(zip(self._names, self._state(2).tolist(), strict=True))

    def snapshot(self) -> AxesSnapshot:
        """Return an immutable picture of all axes."""
        return AxesSnapshot(
            names=self._names,
            target=_values(self._target),
            current_target=_values(self._current),
            measured=_values(self._measured),
            initialized=self.initialized,
            interlock=self._engaged,
            status=self._status,
            samples=int(self._samples.min()),
        )

    def joint_values(self) -> tuple[FloatArray, FloatArray]:
        """Copies of the measured values and of the targets [rad] in ``names`` order (NaN:
        not known yet): what the controls need, without a whole ``snapshot``."""
        return self._measured.copy(), self._target.copy()

    # ---- observers -------------------------------------------------------------------------

    def subscribe(self, callback: Observer) -> Callable[[], None]:
        """Call ``callback(snapshot)`` after every change of targets, moves, interlock,
        initialisation or status (not after ticks: use ``TickResult.moved``).

        Callbacks run synchronously, in subscription order, after the change is complete. A
        callback that raises is logged and does not affect the manager or other callbacks.
        Returns a function that unsubscribes (calling it twice is harmless).
        """
        self._observers.append(callback)

        def unsubscribe() -> None:
            if callback in self._observers:
                self._observers.remove(callback)

        return unsubscribe

    def _notify(self) -> None:
        if not self._observers:
            return
        snap = self.snapshot()
        for callback in list(self._observers):
            try:
                callback(snap)
            except Exception:
                _log.exception("an AxisManager observer failed")

    # ---- measurements and initialisation ---------------------------------------------------

    def measure(self, positions: Mapping[str, float]) -> None:
        """Record one joint-state sample: name -> measured position [rad].

        A sample may cover only some axes (arm and hand arrive from different backends); names
        that are not axes are ignored. A non-finite value rejects the whole sample (nothing
        changes). Each axis counts its samples; when every axis has ``init_samples`` of them
        while not initialised, the measured values of the groups that were never initialised
        or lost are copied into their targets and current targets (the other groups keep their
        commands).
        """
        index = self._index
        idx: list[int] = []
        values: list[float] = []
        for name, value in positions.items():
            i = index.get(name)
            if i is None:
                continue
            v = float(value)
            if not math.isfinite(v):
                raise NonFiniteValueError(
                    f"the robot reported {v} rad for joint {name!r}; the sample was ignored",
                    joint=name,
                    value=v,
                )
            idx.append(i)
            values.append(v)
        if idx:
            self._measured[idx] = values
            self._samples[idx] = np.minimum(self._samples[idx] + 1, self._init_samples)
        if self._status != "ok" and bool(np.all(self._samples >= self._init_samples)):
            self._status = "ok"
            for group in sorted(self._uninitialised):
                self._hold_measured(group)
            self._uninitialised.clear()
            self._lost.clear()
            self._notify()

    def lose_robot(self, joints: Iterable[str] | None = None) -> None:
        """The joint states of ``joints`` (default: all axes) went stale: stop and re-initialise.

        The groups of ``joints`` stop at their last measured values (targets and current
        targets := measured, if initialised; nothing better is known) and get no commands; the
        other groups brake to a stop (a bridge fault of another group). Constant moves are
        cancelled and targets are refused (status ``"lost"``) until the lost axes have
        ``init_samples`` fresh samples again; then their groups start from the measured values.
        Unknown names raise and change nothing.
        """
        idx = list(range(len(self._names))) if joints is None else self._lookup_all(joints)
        if not idx:
            return
        groups = {self._specs[i].group for i in idx}
        if self._status != "initializing":
            for group in sorted(groups - self._lost):
                self._hold_measured(group)
            self._brake(set(self._generators) - groups - self._lost)
        self._velocity[:] = 0.0
        self._samples[idx] = 0
        self._lost |= groups
        self._uninitialised |= groups
        self._status = "lost"
        self._notify()

    # ---- the tick --------------------------------------------------------------------------

    def tick(self) -> TickResult:
        """Advance one period (1 / ``rate_hz``) and return the commands to send.

        Each group's generator advances its current targets one period towards the targets
        (or the constant moves' speeds, or a standstill while braking), within the limits.
        Nothing is commanded before initialisation, and nothing to a lost group.
        """
        if self._status == "initializing":
            return TickResult(commands={}, moved=False)
        moved = False
        for group in self._generators:
            if group not in self._uninitialised:  # lost, or lost before it was ever measured
                moved = self._advance(group) or moved
        return TickResult(commands=self._commands(), moved=moved)

    def _advance(self, group: Group) -> bool:
        """One period of one group's generator; whether its current targets moved."""
        idx = self._group_index[group]
        at = self._group_slice[group]
        gen = self._generators[group]
        aims = self._aim[at]
        steady = not aims.any()  # every axis heads for a position target
        if not steady:
            self._guard_limits(idx, gen)
        target = self._target[at]
        if steady and gen.at_rest(target):
            return False
        before = gen.position
        vmax = np.minimum(self._max_speed[at], self._speed_cap[at])
        gen.step(aims, target, self._velocity[at], vmax, self._decel[at])
        if not steady:
            self._finish_stops(idx, gen, before)
            moving = self._aim[idx] == AIM_VELOCITY
            if moving.any():
                self._target[idx[moving]] = gen.position[moving]
        # np.minimum/np.maximum: the same values as np.clip at a fraction of its call overhead
        self._current[at] = np.minimum(np.maximum(gen.position, self._lower[at]), self._upper[at])
        return bool((before != gen.position).any())

    def _guard_limits(self, idx: IntArray, gen: GroupGenerator) -> None:
        """A constant move that could not stop before its limit at the motion acceleration
        (an upper bound of the jerk-limited braking distance, two ticks to spare) ends: the
        axis heads for the limit and stops on it."""
        moving = self._aim[idx] == AIM_VELOCITY
        if not moving.any():
            return
        v = self._velocity[idx]
        speed = np.abs(gen.velocity)
        a, j = self._accel[idx], self._jerk[idx]
        top = speed + a * a / (2.0 * j)  # if still accelerating at a: undo that first
        braking_distance = top * a / j + top * (top / a + a / j) / 2.0 + 2.0 * speed * self._dt
        limit = np.where(v > 0.0, self._upper[idx], self._lower[idx])
        room = (limit - gen.position) * np.sign(v)
        ending = moving & (room <= braking_distance)
        if ending.any():
            where = idx[ending]
            self._aim[where] = AIM_POSITION
            self._target[where] = limit[ending]
            self._speed_cap[where] = np.abs(v[ending])
            self._velocity[where] = 0.0

    def _finish_stops(self, idx: IntArray, gen: GroupGenerator, before: FloatArray) -> None:
        """Stopping axes that came to rest hold there (target := rest); one that would turn
        back (float rounding at the end of a brake) stops where it was instead."""
        stopping = self._aim[idx] == AIM_STOP
        if not stopping.any():
            return
        sign = self._stop_sign[idx]
        back = stopping & ((gen.position - before) * sign < 0.0)
        gen.position[back] = before[back]
        turned = stopping & (back | (gen.velocity * sign < 0.0))
        still = (np.abs(gen.velocity) <= REST_EPS) & (np.abs(gen.acceleration) <= REST_EPS)
        rest = stopping & (still | turned)
        if not rest.any():
            return
        gen.velocity[rest] = 0.0
        gen.acceleration[rest] = 0.0
        where = idx[rest]
        self._aim[where] = AIM_POSITION
        # the rest position was predicted at the stop (the target); where the brake ended
        # within float rounding of it, it stays exactly the target
        ended = np.clip(gen.position[rest], self._lower[where], self._upper[where])
        predicted = self._target[where]
        self._target[where] = np.where(np.abs(ended - predicted) <= REST_EPS, predicted, ended)
        gen.position[rest] = self._target[where]
        self._braking[where] = False

    def _commands(self) -> dict[str, dict[str, float]]:
        current, names = self._current.tolist(), self._names
        return {
            group: {names[i]: current[i] for i in idx}
            for group, idx in self._groups.items()
            if idx and group not in self._uninitialised
        }

    # ---- targets ---------------------------------------------------------------------------

    def set_targets(self, targets: Mapping[str, float], force: bool = False) -> None:
        """Set targets [rad] for some axes; the generator moves there within the limits.

        Values are clipped into each axis's limits (a target beyond a limit means "as far as
        allowed"). A target cancels that axis's constant move. ``force`` sets the current targets
        too, at rest (seed 5.4.4): the next command jumps there, beyond the generator's limits;
        for tests and tools, never used by the server. The call is atomic: an unknown name
        (``UnknownJointError``), a non-finite value (``NonFiniteValueError``), a non-controllable
        axis (``NotControllableError``), a lost or uninitialised robot (``NotInitializedError``),
        a disengaged interlock (``InterlockError``) or a braking stop (``BrakingError``) raise
        and change nothing.
        """
        # checked in this order, each for every name first: names, values, controllability
        index = self._index
        idx = [index[name] if name in index else self._lookup(name) for name in targets]
        values = [float(v) for v in targets.values()]
        if not all(map(math.isfinite, values)):
            for name, v in targets.items():
                self._finite(name, v)  # raises for the first non-finite value
        for i in idx:
            if not self._controllable[i]:
                self._require_controllable(i)  # raises
        self._require_accepting()
        if not idx:
            return
        where = np.array(idx)
        clipped = np.minimum(np.maximum(values, self._lower[where]), self._upper[where])  # clip
        changed = bool(
            (self._target[where] != clipped).any()
            or self._velocity[where].any()
            or self._aim[where].any()
            or (force and (self._current[where] != clipped).any())
        )
        self._target[where] = clipped
        self._velocity[where] = 0.0
        self._speed_cap[where] = np.inf
        self._aim[where] = AIM_POSITION
        if force:
            self._force(where, clipped)
        if changed:
            self._notify()

    def _force(self, where: IntArray, values: FloatArray) -> None:
        self._current[where] = values
        for group, gidx in self._group_index.items():
            mine = np.isin(gidx, where)
            if mine.any():
                gen = self._generators[group]
                gen.position[mine] = self._current[gidx[mine]]
                gen.velocity[mine] = 0.0
                gen.acceleration[mine] = 0.0

    def start_moving(self, name: str, velocity: float) -> float:
        """Move one axis at a constant ``velocity`` [rad/s] (seed 5.4.4); 0 ends the move.

        The velocity is clipped to +-max speed; the move ramps up from the axis's current
        motion (any pending target is dropped), and ramps down to stop at a limit without error.
        Returns the velocity used [rad/s]. Refused like ``set_targets``.
        """
        i = self._lookup(name)
        v = self._finite(name, velocity)
        if v == 0.0:
            self.stop_moving(name)
            return 0.0
        self._require_controllable(i)
        self._require_accepting()
        v = float(np.clip(v, -self._max_speed[i], self._max_speed[i]))
        limit = self._upper[i] if v > 0.0 else self._lower[i]
        self._target[i] = self._current[i]
        if self._current[i] == limit:
            self._aim[i] = AIM_POSITION  # at the limit already: nothing moves
        else:
            self._aim[i] = AIM_VELOCITY
            self._velocity[i] = v
        self._speed_cap[i] = np.inf
        self._notify()
        return v

    def stop_moving(self, name: str) -> None:
        """End a constant move of one axis (always allowed; a no-op if it is not moving).

        The axis ramps down at its motion acceleration and holds where it comes to rest (its
        target becomes that position at once).
        """
        i = self._lookup(name)
        if self._velocity[i] != 0.0:
            self._velocity[i] = 0.0
            self._stop_axes(np.array([i]), self._accel, braking=False)
            self._notify()

    def stop(self) -> None:
        """Brake every moving axis to standstill and hold there (docs/protocol.md "Stopping").

        Always allowed. While locked it does nothing (releasing the interlock already stopped
        the robot); before initialisation there is nothing to stop; a lost group has stopped.
        """
        if self._status == "initializing" or not self._engaged:
            return
        if self._brake(set(self._generators) - self._lost):
            self._notify()

    def all_zero(self, confirm: bool) -> None:
        """Set every controllable axis's target to 0 rad (clipped into its limits).

        Only with ``confirm=True`` (the user accepted the danger of the straight joint-space
        path, seed 5.4.6); else ``RefusedError`` and nothing changes. The move goes through the
        generator like any other (no force). Cancels constant moves. Refused like
        ``set_targets``.
        """
        if confirm is not True:
            raise RefusedError(
                "all axes to zero needs an explicit confirmation (confirm: true): the straight "
                "path in joint space may hit the robot or its surroundings",
                action="all_zero",
            )
        self._require_accepting()
        for i, spec in enumerate(self._specs):
            if spec.controllable:
                self._target[i] = min(max(0.0, spec.lower), spec.upper)
                self._aim[i] = AIM_POSITION
        self._velocity[:] = 0.0
        self._speed_cap[:] = np.inf
        self._notify()

    # ---- speed scale -----------------------------------------------------------------------

    def set_speed_scale(self, speed_scale: float) -> None:
        """Change the speed scale live: from the next tick on, every axis's maximum speed is
        ``max_velocity * speed_scale`` [rad/s].

        Always allowed (interlock held or not, robot initialised or not); a ceiling, if any, is
        the caller's business. Targets are kept: a move in progress goes on at the new speed.
        A scale below an axis's current commanded speed is a stop: every moving axis brakes to
        standstill (docs/protocol.md "Stopping"). Constant moves in progress are clipped to the new
        maximum speed (and observers told); raising the scale later does not speed them up
        again, a new ``start_moving`` does. A non-finite value or one outside (0, 1] raises
        ``BadMessageError`` and changes nothing.
        """
        scale = float(speed_scale)
        if not (math.isfinite(scale) and 0.0 < scale <= 1.0):
            raise BadMessageError(
                f"a speed scale must lie in (0, 1], not {scale}", speed_scale=scale
            )
        self._speed_scale = scale
        self._max_speed = self._base_speed * scale
        changed = False
        too_fast = np.abs(self._state(1)) > self._max_speed * (1.0 + 1e-9)
        if too_fast.any() and self._status != "initializing":
            changed = self._brake(set(self._generators) - self._lost)
        clipped = np.clip(self._velocity, -self._max_speed, self._max_speed)
        if not np.array_equal(clipped, self._velocity):
            self._velocity = clipped
            changed = True
        if changed:
            self._notify()

    # ---- interlock -------------------------------------------------------------------------

    def set_interlock(self, engaged: bool) -> None:
        """Engage (``True``) or release (``False``) the dead-man interlock.

        Releasing locks the manager: every moving axis brakes to standstill and holds there,
        constant moves are cancelled, and targets are refused until it is engaged again.
        Engaging only lifts the refusal; it never resumes an old posture.
        """
        engaged = bool(engaged)
        if engaged == self._engaged:
            return
        self._engaged = engaged
        if not engaged and self._status != "initializing":
            self._brake(set(self._generators) - self._lost)
        self._notify()

    # ---- helpers ---------------------------------------------------------------------------

    def _brake(self, groups: Iterable[Group]) -> bool:
        """Braking stop of ``groups``: moving axes decelerate at their stop deceleration to
        standstill, axes at rest hold where they are; targets := where each comes to rest.
        Returns whether anything changed."""
        changed = False
        for group in sorted(groups):
            idx = self._group_index[group]
            before = (self._target[idx].copy(), self._aim[idx].copy(), self._velocity[idx].copy())
            self._velocity[idx] = 0.0
            self._stop_axes(idx, self._stop_decel, braking=True)
            after = (self._target[idx], self._aim[idx], self._velocity[idx])
            changed = changed or any(
                not np.array_equal(a, b) for a, b in zip(before, after, strict=True)
            )
        return changed

    def _stop_axes(self, where: IntArray, decel: FloatArray, braking: bool) -> None:
        """Axes ``where`` (one group) decelerate at ``decel`` to standstill (``AIM_STOP``);
        those at rest hold; every target := the predicted rest position."""
        group = self._specs[int(where[0])].group
        gidx = self._group_index[group]
        gen = self._generators[group]
        mine = np.isin(gidx, where)
        v, a = gen.velocity, gen.acceleration
        moving = mine & ((v != 0.0) | (a != 0.0))
        rest = gen.rest_positions(decel[gidx])
        hold = gidx[mine & ~moving]
        self._aim[hold] = AIM_POSITION
        self._target[hold] = self._current[hold]
        self._braking[hold] = False
        go = gidx[moving]
        self._aim[go] = AIM_STOP
        self._decel[go] = decel[go]
        self._braking[go] = braking
        self._stop_sign[go] = np.where(v[moving] != 0.0, np.sign(v[moving]), np.sign(a[moving]))
        self._target[go] = np.clip(rest[moving], self._lower[go], self._upper[go])

    def _hold_measured(self, group: Group) -> None:
        """The group's targets and current targets := measured values (clipped into limits),
        at rest; no moves."""
        idx = self._group_index[group]
        held = np.clip(self._measured[idx], self._lower[idx], self._upper[idx])
        self._target[idx] = held
        self._current[idx] = held
        self._velocity[idx] = 0.0
        self._speed_cap[idx] = np.inf
        self._aim[idx] = AIM_POSITION
        self._braking[idx] = False
        self._generators[group].reset(held)

    def _state(self, order: int) -> FloatArray:
        """The commanded velocity (order 1) or acceleration (2) of every axis."""
        out = np.zeros(len(self._names))
        for group, gen in self._generators.items():
            out[self._group_index[group]] = gen.velocity if order == 1 else gen.acceleration
        return out

    def _lookup(self, name: str) -> int:
        i = self._index.get(name)
        if i is None:
            raise UnknownJointError(
                f"{name!r} is not a joint of this robot (joints: {', '.join(self._names)})",
                joint=name,
                known=self._names,
            )
        return i

    def _lookup_all(self, names: Iterable[str]) -> list[int]:
        return [self._lookup(name) for name in names]

    def _finite(self, name: str, value: float) -> float:
        v = float(value)
        if not math.isfinite(v):
            i = self._index[name]
            raise NonFiniteValueError(
                f"{v} is not a usable value for joint {name!r}; use a finite number "
                f"(limits {self._lower[i]:.4f} .. {self._upper[i]:.4f} rad)",
                joint=name,
                value=v,
                lower=float(self._lower[i]),
                upper=float(self._upper[i]),
            )
        return v

    def _require_controllable(self, i: int) -> None:
        spec = self._specs[i]
        if not spec.controllable:
            raise NotControllableError(
                f"joint {spec.name!r} takes no targets of its own (it is measured only, e.g. "
                "coupled to another joint); command the joint that drives it",
                joint=spec.name,
            )

    def _require_accepting(self) -> None:
        if self._status != "ok":
            got = int(self._samples.min())
            if self._status == "lost":
                detail = (
                    "the robot's joint states stopped arriving; targets are refused until "
                    f"{self._init_samples} fresh samples have been received ({got} so far)"
                )
            else:
                detail = (
                    "waiting for the robot's joint states; targets are refused until "
                    f"{self._init_samples} samples have been received ({got} so far)"
                )
            raise NotInitializedError(
                detail, status=self._status, samples=got, needed=self._init_samples
            )
        if not self._engaged:
            raise InterlockError(
                "the interlock is not engaged; hold the interlock button to move the robot",
                interlock=False,
            )
        if self._braking.any():
            raise BrakingError(
                "the robot is braking to a stop; new moves are taken once it stands still",
                braking=True,
            )


_NAN: Final = float("nan")


def _values(array: FloatArray) -> tuple[float, ...]:
    """The array as a tuple of floats; every NaN is the one object ``_NAN``, so that snapshots
    taken before initialisation compare equal (tuples compare items by identity first)."""
    return tuple([_NAN if v != v else v for v in array.tolist()])  # v != v: NaN


def _check_settings(
    specs: Sequence[AxisSpec], rate_hz: float, speed_scale: float, init_samples: int
) -> None:
    if not specs:
        raise ConfigError("an AxisManager needs at least one axis")
    names = [s.name for s in specs]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ConfigError(f"axis names must be unique; repeated: {duplicates}", joints=duplicates)
    if not (math.isfinite(rate_hz) and rate_hz > 0.0):
        raise ConfigError(f"axes.rate_hz must be a finite number > 0 Hz, not {rate_hz}")
    if not (0.0 < speed_scale <= 1.0):
        raise ConfigError(f"axes.speed_scale must lie in (0, 1], not {speed_scale}")
    if init_samples < 1:
        raise ConfigError(f"axes.init_samples must be at least 1, not {init_samples}")
