"""The ``RobotBackend`` protocol: everything that moves joints (the simulated robot, the physics
backend, the ROS 1, ROS 2, FRI and CAN bridges) looks like this to the Runtime. Their shared
plumbing is ``mtrc.robot.backend_base.BackendBase``.

Threading contract: the Runtime calls ``connect``, ``send``, ``poll`` and ``close`` from its one
event loop (or, in replay, from the replay loop), never concurrently. ``send`` and ``poll`` must
not block: a bridge whose middleware runs its own threads (rospy, cyclonedds, python-can
notifiers, an FRI UDP socket) lets those threads only put received joint states into a
thread-safe queue and take outgoing commands from one; ``poll`` drains the received queue and
``send`` hands the newest command over (replacing an unsent one). No callback into the Runtime
ever runs on a middleware thread.

Time: every ``JointSample.stamp`` is on the Runtime's clock (the ``now`` passed to ``poll``, or
earlier), not the middleware's, so staleness is judged on one clock.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Final, Protocol, runtime_checkable

__all__ = ["STALE_AFTER_S", "JointSample", "RobotBackend", "is_stale", "sample_age"]

STALE_AFTER_S: Final = 0.2
"""Joint states older than this [s] mean the robot is lost (the AxisManager's ``lose_robot``)."""


@dataclass(frozen=True)
class JointSample:
    """One measured joint state.

    Attributes:
        stamp: when it was received or measured [s, on the Runtime's clock].
        positions: joint name -> measured position [rad]; a read-only copy of what was given.
    """

    stamp: float
    positions: Mapping[str, float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "positions", MappingProxyType(dict(self.positions)))


@runtime_checkable
class RobotBackend(Protocol):
    """Something that drives and measures some of the robot's joints."""

    @property
    def name(self) -> str:
        """A short name for logs and status, e.g. ``"sim"``, ``"ros1:arm"``."""
        ...

    @property
    def joints(self) -> tuple[str, ...]:
        """The joints it drives and measures, in its own order."""
        ...

    @property
    def last_stamp(self) -> float | None:
        """The ``stamp`` of the newest sample returned by ``poll`` [s], ``None`` before any."""
        ...

    @property
    def problem(self) -> str | None:
        """What keeps it from following its commands or reporting joint states, as a sentence
        for a person (a middleware that does not answer, a physics that diverged); None while
        all is well. ``state.robot_detail`` shows it while the robot is not ``ok``."""
        ...

    def connect(self) -> None:
        """Open the connection (idempotent). Raises an ``MtrcError`` if the robot is unreachable."""
        ...

    def close(self) -> None:
        """Release the connection (idempotent). The Runtime stops the robot before closing."""
        ...

    def send(self, commands: Mapping[str, float]) -> None:
        """Command positions [rad] for some or all of ``joints``.

        Values are clipped into the joints' limits; an unknown joint raises
        ``UnknownJointError`` and sends nothing. Must not block.
        """
        ...

    def poll(self, now: float) -> list[JointSample]:
        """Return the samples received since the last poll, oldest first (possibly none).

        ``now`` is the Runtime's clock [s]. The number returned per call is bounded by the
        backend (documented there). Must not block.
        """
        ...


def sample_age(backend: RobotBackend, now: float) -> float:
    """Age of the backend's newest sample at ``now`` [s]; ``inf`` before the first sample."""
    stamp = backend.last_stamp
    return math.inf if stamp is None else now - stamp


def is_stale(backend: RobotBackend, now: float, max_age: float = STALE_AFTER_S) -> bool:
    """Whether the backend's newest sample is older than ``max_age`` [s] (or there is none).

    The Runtime calls ``AxisManager.lose_robot(backend.joints)`` when this turns true.
    """
    return sample_age(backend, now) > max_age
