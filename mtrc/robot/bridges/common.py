"""What every bridge shares: its errors, joint-name mapping, the thread-safe sample inbox, the
reconnection backoff and ``BridgeBase``, which implements the ``RobotBackend`` contract around
four hooks (``_open``, ``_shutdown``, ``_submit`` and, optionally, ``_collect``).

Threading (``mtrc.robot.backend``): middleware threads only put samples into the ``SampleInbox``
and read the newest command from a slot; ``poll`` and ``send`` run on the Runtime's loop and never
block. Stamps are taken with the Runtime's clock when a sample arrives.
"""

from __future__ import annotations

import importlib
import logging
import math
import threading
from abc import abstractmethod
from collections import deque
from collections.abc import Mapping, Sequence
from types import ModuleType
from typing import Final

from mtrc.bridge_settings import NamedBridgeSettings
from mtrc.clock import Clock
from mtrc.errors import ConfigError, MtrcError
from mtrc.robot.axes import AxisSpec
from mtrc.robot.backend import JointSample
from mtrc.robot.backend_base import BackendBase

__all__ = [
    "BRIDGES_EXTRA",
    "Backoff",
    "BridgeBase",
    "BridgeConnectionError",
    "BridgeUnavailableError",
    "JointNames",
    "SampleInbox",
    "UnknownBackendError",
    "require_module",
]

_log = logging.getLogger(__name__)

BRIDGES_EXTRA: Final = "pip install 'mtrc[bridges]'"
"""How to install the Python middleware of the ROS 2 and CAN bridges."""

DEFAULT_INBOX_SIZE: Final = 256
"""Samples a bridge keeps between two polls; older ones are dropped (and counted)."""


class BridgeUnavailableError(MtrcError):
    """A bridge's middleware is not installed; ``detail`` says what to install."""

    code = "bridge_unavailable"


class BridgeConnectionError(MtrcError):
    """A bridge cannot reach its robot (master down, port taken, bus missing)."""

    code = "robot_unreachable"


class UnknownBackendError(ConfigError):
    """A backend name that no bridge answers to."""


def require_module(module: str, bridge: str, install: str) -> ModuleType:
    """Import ``module`` for ``bridge``, or raise ``BridgeUnavailableError`` saying ``install``."""
    try:
        return importlib.import_module(module)
    except ImportError as error:
        raise BridgeUnavailableError(
            f"the {bridge} bridge needs the Python module {module!r}, which is not installed: "
            f"{install}",
            bridge=bridge,
            module=module,
            reason=str(error),
        ) from None


class Backoff:
    """Waits between reconnection attempts: ``initial``, doubling up to ``maximum`` [s]."""

    def __init__(self, initial: float, maximum: float) -> None:
        self._initial = float(initial)
        self._maximum = max(float(maximum), self._initial)
        self._next = self._initial

    def next(self) -> float:
        """The wait before the next attempt [s]; each call doubles the following one."""
        wait = self._next
        self._next = min(self._next * 2.0, self._maximum)
        return wait

    def reset(self) -> None:
        """After a success: the next wait is ``initial`` again."""
        self._next = self._initial


class JointNames:
    """mtrc joint names <-> the names a bridge's peer uses (prefixes, explicit map)."""

    def __init__(self, specs: Sequence[AxisSpec], settings: NamedBridgeSettings | None) -> None:
        explicit = dict(settings.joint_names) if settings else {}
        known = {s.name for s in specs}
        unknown = sorted(set(explicit) - known)
        if unknown:
            _log.debug("joint_names for joints this bridge does not drive: %s", unknown)
        prefix = {
            "arm": settings.arm_prefix if settings else "",
            "hand": settings.hand_prefix if settings else "",
        }
        self._wire = {s.name: explicit.get(s.name, prefix[s.group] + s.name) for s in specs}
        self._joint = {wire: name for name, wire in self._wire.items()}
        if len(self._joint) != len(self._wire):
            raise ConfigError("two joints map to the same wire name", names=self._wire)

    def wire(self, joint: str) -> str:
        """The peer's name for mtrc's ``joint``."""
        return self._wire[joint]

    def joint(self, wire: str) -> str | None:
        """mtrc's name for the peer's ``wire`` name, None if it is none of ours."""
        return self._joint.get(wire)


class SampleInbox:
    """A bounded, thread-safe queue of joint states, stamped on arrival with ``clock``."""

    def __init__(self, clock: Clock, size: int = DEFAULT_INBOX_SIZE) -> None:
        self._clock = clock
        self._queue: deque[tuple[float, dict[str, float]]] = deque(maxlen=size)
        self._lock = threading.Lock()
        self.dropped = 0
        """Samples dropped because nobody polled for ``size`` samples."""

    def put(self, positions: Mapping[str, float]) -> None:
        """Queue one sample (any thread); non-finite values are left out."""
        clean = {k: float(v) for k, v in positions.items() if math.isfinite(v)}
        if not clean:
            return
        stamp = self._clock.now()
        with self._lock:
            if len(self._queue) == self._queue.maxlen:
                self.dropped += 1
            self._queue.append((stamp, clean))

    def drain(self, now: float) -> list[JointSample]:
        """Everything queued, oldest first, with stamps no later than ``now``."""
        with self._lock:
            items = list(self._queue)
            self._queue.clear()
        return [JointSample(stamp=min(stamp, now), positions=pos) for stamp, pos in items]

    def clear(self) -> None:
        """Forget what is queued."""
        with self._lock:
            self._queue.clear()


class BridgeBase(BackendBase):
    """A ``RobotBackend`` for joints ``specs``; subclasses talk to the middleware.

    Hooks: ``_open()`` (connect; raise ``MtrcError``), ``_shutdown()`` (release everything),
    ``_submit(commands)`` (hand validated, clipped commands [rad] to the middleware without
    blocking) and ``_collect(now)`` (default: drain the inbox). ``poll`` returns at most
    ``DEFAULT_INBOX_SIZE`` samples.
    """

    def __init__(self, name: str, specs: Sequence[AxisSpec], clock: Clock) -> None:
        super().__init__(name, specs)
        self._clock = clock
        self._inbox = SampleInbox(clock)
        self._connected = False

    # ---- RobotBackend ----------------------------------------------------------------------

    @property
    def connected(self) -> bool:
        """Whether ``connect`` succeeded and ``close`` has not been called since."""
        return self._connected

    def connect(self) -> None:
        """Open the connection (idempotent); raises ``MtrcError`` if the robot is unreachable."""
        if self._connected:
            return
        self._inbox.clear()
        self._open()
        self._connected = True

    def close(self) -> None:
        """Release the connection (idempotent)."""
        if not self._connected:
            return
        self._connected = False
        self._shutdown()

    def send(self, commands: Mapping[str, float]) -> None:
        """Command positions [rad], clipped into the limits. Atomic: an unknown joint or a
        non-finite value raises and sends nothing. Never blocks."""
        clipped = self._checked(commands)
        if clipped:
            self._submit(clipped)

    def poll(self, now: float) -> list[JointSample]:
        """The samples received since the last poll, oldest first; never blocks."""
        self._require_connected()
        return self._received(self._collect(now))

    # ---- hooks -----------------------------------------------------------------------------

    @abstractmethod
    def _open(self) -> None: ...

    @abstractmethod
    def _shutdown(self) -> None: ...

    @abstractmethod
    def _submit(self, commands: dict[str, float]) -> None: ...

    def _collect(self, now: float) -> list[JointSample]:
        return self._inbox.drain(now)

    # ---- helpers ---------------------------------------------------------------------------

    def _report(self, problem: str | None) -> None:
        """Set ``problem`` and log changes (from any thread)."""
        if problem != self._problem:
            if problem is None:
                _log.info("%s: connection restored", self._name)
            else:
                _log.warning("%s: %s", self._name, problem)
        self._problem = problem
