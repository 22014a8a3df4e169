"""The server's drive task: runs the Runtime's time on the event loop (``mtrc serve``, and
``mtrc bench pipeline`` the same way).

The task calls ``runtime.poll(now)`` and then waits until the first of: ``runtime.next_due()``
(the next 100 Hz tick or the end of a settle lock) and an IK answer
arriving (``runtime.answer_signal()`` turning readable, watched with ``loop.add_reader``), so
that an accepted answer reaches the AxisManager at once rather than at the next tick. It never
blocks the loop: the wait is an ``await``, and a poll that raises is logged
(``RepeatedFailure``) and tried again at the next due time.

After a stall of the loop, the order in which this task and the sockets' frames then run does
not matter to the heartbeat watchdog: every frame is handled after a poll up to its own handling
time (``Hub._handle``), so a heartbeat that waited in the socket through a stall counts from
when it is handled, whichever runs first.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
from typing import Final, Protocol

from mtrc.clock import Clock
from mtrc.server.ik_worker import HasFileno

__all__ = ["MAX_WAIT_S", "MIN_WAIT_S", "DrivenRuntime", "RepeatedFailure", "drive"]

MIN_WAIT_S: Final = 0.0005
"""The shortest wait between polls [s]: a due time already past yields to the loop this long."""
MAX_WAIT_S: Final = 0.1
"""The longest wait between polls [s]."""

_log = logging.getLogger(__name__)


class DrivenRuntime(Protocol):
    """What ``drive`` needs of ``mtrc.server.runtime.Runtime``."""

    def poll(self, now: float) -> None: ...
    def next_due(self) -> float: ...
    def answer_signal(self) -> HasFileno | None: ...


class RepeatedFailure:
    """Logs a task's failing step with its traceback the 1st, 10th, 100th and every 1000th
    time in a row, so that a step failing at 100 Hz neither floods the log nor goes unseen.

    Args:
        what: the step, as the log line names it.
        log: the logger to write to.
    """

    def __init__(self, what: str, log: logging.Logger = _log) -> None:
        self.what = what
        self.log = log
        self.in_a_row = 0

    def passed(self) -> None:
        """The step succeeded: the count starts over."""
        self.in_a_row = 0

    def failed(self) -> None:
        """The step raised (call from the ``except`` block: the traceback is logged)."""
        self.in_a_row += 1
        if self.in_a_row in (1, 10, 100) or self.in_a_row % 1000 == 0:
            self.log.exception("%s failed (%d times in a row)", self.what, self.in_a_row)


class _AnswerWatch:
    """Sets ``event`` once the Runtime's current answer signal turns readable.

    One-shot: the first readiness stops the watch (an answer not yet read would otherwise keep
    ringing), and ``follow`` after the poll that read it watches again. It watches a duplicate
    of the signal's file descriptor, its own to close: the mailbox may close the signal (a
    restarted worker) before ``follow`` sees the new one, and the loop must never be left
    watching a number the system may give to another file meanwhile.
    """

    def __init__(self, loop: asyncio.AbstractEventLoop, event: asyncio.Event) -> None:
        self._loop = loop
        self._event = event
        self._signal: HasFileno | None = None
        self._fd: int | None = None
        self._armed = False

    def follow(self, signal: HasFileno | None) -> None:
        """Watch ``signal`` (the IK worker's pipe; it changes when the worker is restarted)."""
        if signal is not self._signal:
            self.stop()
            self._signal = signal
            if signal is not None:
                with contextlib.suppress(OSError, ValueError):  # closed: the next one will do
                    self._fd = os.dup(signal.fileno())
        if self._fd is not None and not self._armed:
            self._loop.add_reader(self._fd, self._ring)
            self._armed = True

    def stop(self) -> None:
        """Watch nothing."""
        self._disarm()
        if self._fd is not None:
            os.close(self._fd)
        self._signal = self._fd = None

    def _ring(self) -> None:
        self._disarm()
        self._event.set()

    def _disarm(self) -> None:
        if self._armed and self._fd is not None:
            self._loop.remove_reader(self._fd)
        self._armed = False


async def drive(runtime: DrivenRuntime, clock: Clock, failure: RepeatedFailure) -> None:
    """Poll ``runtime`` whenever it is due or an IK answer has arrived, until cancelled."""
    answered = asyncio.Event()
    watch = _AnswerWatch(asyncio.get_running_loop(), answered)
    try:
        while True:
            try:
                runtime.poll(clock.now())
                failure.passed()
            except Exception:
                failure.failed()
            watch.follow(runtime.answer_signal())
            answered.clear()
            delay = min(max(runtime.next_due() - clock.now(), MIN_WAIT_S), MAX_WAIT_S)
            with contextlib.suppress(TimeoutError):
                async with asyncio.timeout(delay):
                    await answered.wait()
    finally:
        watch.stop()
