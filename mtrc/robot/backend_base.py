"""``BackendBase``: the plumbing every ``RobotBackend`` shares (the simulated robot, the physics
backend and the bridges).

It holds the backend's name, its joints and their limits, the stamp of the newest sample
``poll`` returned and the problem it reports, and it checks commands the same way for all: an
unknown joint (``UnknownJointError``) or a non-finite value (``NonFiniteValueError``) sends
nothing, every other value is clipped into its joint's limits [rad]. What a backend does with
the commands and where its samples come from stay its own.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence

from mtrc.errors import ConfigError, RefusedError, UnknownJointError
from mtrc.robot.axes import AxisSpec, NonFiniteValueError
from mtrc.robot.backend import JointSample

__all__ = ["BackendBase"]


class BackendBase(ABC):
    """Name, joints, ``last_stamp``, ``problem`` and command checks of a backend for ``specs``.

    Args:
        name: the backend's name for logs and status, e.g. ``"sim"`` or ``"ros1:arm"``.
        specs: the joints it drives and measures (at least one, names unique).

    Raises:
        ConfigError: no joint, or a joint name twice.
    """

    def __init__(self, name: str, specs: Sequence[AxisSpec]) -> None:
        if not specs:
            raise ConfigError(f"backend {name!r} needs at least one joint", backend=name)
        self._name = name
        self._specs = tuple(specs)
        self._joints = tuple(s.name for s in self._specs)
        self._spec = {s.name: s for s in self._specs}
        if len(self._spec) != len(self._joints):
            raise ConfigError("joint names must be unique", joints=self._joints)
        self._last_stamp: float | None = None
        self._problem: str | None = None

    # ---- RobotBackend ----------------------------------------------------------------------

    @property
    def name(self) -> str:
        """The backend's name, e.g. ``"sim"`` or ``"ros1:arm"``."""
        return self._name

    @property
    def joints(self) -> tuple[str, ...]:
        """The joints it drives and measures, in ``specs`` order."""
        return self._joints

    @property
    def last_stamp(self) -> float | None:
        """The stamp of the newest sample ``poll`` returned [s], None before any."""
        return self._last_stamp

    @property
    def problem(self) -> str | None:
        """What keeps the backend from following its commands or reporting joint states, as a
        sentence for a person (e.g. a middleware that does not answer); None while all is
        well."""
        return self._problem

    @property
    @abstractmethod
    def connected(self) -> bool:
        """Whether ``connect`` succeeded and ``close`` has not been called since."""

    # ---- helpers for subclasses ------------------------------------------------------------

    def _checked(self, commands: Mapping[str, float]) -> dict[str, float]:
        """``commands`` [rad] clipped into the joints' limits, after checking all of them.

        Raises:
            RefusedError: the backend is not connected.
            UnknownJointError: a joint it does not drive.
            NonFiniteValueError: a value that is not a finite number.
        """
        self._require_connected()
        clipped: dict[str, float] = {}
        for joint, value in commands.items():
            spec = self._joint_spec(joint)
            v = float(value)
            if not math.isfinite(v):
                raise NonFiniteValueError(
                    f"command {v} for joint {joint!r} is not a finite number [rad]",
                    joint=joint,
                    value=v,
                )
            clipped[joint] = min(max(v, spec.lower), spec.upper)
        return clipped

    def _received(self, samples: list[JointSample]) -> list[JointSample]:
        """``samples`` (oldest first), after noting the newest one's stamp in ``last_stamp``."""
        if samples:
            self._last_stamp = samples[-1].stamp
        return samples

    def _joint_spec(self, joint: str) -> AxisSpec:
        """The spec of ``joint``; ``UnknownJointError`` for a joint this backend does not drive."""
        spec = self._spec.get(joint)
        if spec is None:
            raise UnknownJointError(
                f"backend {self._name!r} does not drive joint {joint!r}",
                joint=joint,
                known=self._joints,
            )
        return spec

    def _require_connected(self) -> None:
        if not self.connected:
            raise RefusedError(
                f"backend {self._name!r} is not connected; call connect() first",
                backend=self._name,
            )
