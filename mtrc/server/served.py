"""What the app's lifespan builds and every router reads: ``Served`` (``app.state.mtrc``), and
``ServedRuntime``, what the app needs of the Runtime."""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

from mtrc.clock import Clock
from mtrc.config import Settings
from mtrc.errors import MtrcError
from mtrc.server.ik_worker import HasFileno
from mtrc.server.session import Hub, RuntimeLike
from mtrc.server.viewer import RobotViewer


class ServedRuntime(RuntimeLike, Protocol):
    """What the app needs of ``mtrc.server.runtime.Runtime`` beyond the hub's part."""

    model: Any
    axes: Any

    def start(self) -> None: ...
    def close(self, wait: Callable[[float], None] | None = None) -> None: ...
    def poll(self, now: float) -> None: ...
    def next_due(self) -> float: ...
    def answer_signal(self) -> HasFileno | None: ...


RuntimeFactory = Callable[[Settings, Clock], ServedRuntime]
ViewerFactory = Callable[[Settings, Any], RobotViewer]


@dataclass
class Served:
    """What the lifespan built; ``app.state.mtrc``."""

    settings: Settings
    token: str
    clock: Clock
    runtime: ServedRuntime | None = None
    hub: Hub | None = None
    viewer: RobotViewer | None = None
    ready: bool = False
    loop: asyncio.AbstractEventLoop | None = None
    tasks: list[asyncio.Task[None]] = field(default_factory=list)
    failure: MtrcError | None = None
    """The ``MtrcError`` that made start-up fail (e.g. a bridge's middleware is missing)."""

    def hold(self) -> None:
        """Stop the robot now (targets := measured) and take the lease away; thread-safe, for
        signal handlers: the work runs on the event loop."""
        loop, hub = self.loop, self.hub
        if loop is None or hub is None or loop.is_closed():
            return

        loop.call_soon_threadsafe(hub.hold)
