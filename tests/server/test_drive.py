"""The server's drive task: the Runtime is polled when due and as soon as an IK answer arrives;
a step that keeps failing is logged without flooding."""

from __future__ import annotations

import asyncio
import contextlib
import socket

import pytest

from mtrc.clock import MonotonicClock
from mtrc.server import drive as drive_module
from mtrc.server.drive import RepeatedFailure, drive
from mtrc.server.ik_worker import HasFileno

WAIT_S = 10.0
"""How long a test waits for something that must happen [s] (generous: never a figure)."""


class _Runtime:
    """Due only in an hour; its answer signal is a socket the test rings."""

    def __init__(self, signal: socket.socket) -> None:
        self.signal: socket.socket = signal
        self.restart_to: socket.socket | None = None
        """A poll takes this as its new signal, closing the old one (a restarted worker)."""
        self.polls = 0
        self.polled = asyncio.Event()
        self.clock = MonotonicClock()

    def poll(self, now: float) -> None:
        self.polls += 1
        self.polled.set()
        self.signal.setblocking(False)
        with contextlib.suppress(BlockingIOError):  # take the answer in
            self.signal.recv(64)
        if self.restart_to is not None:
            self.signal.close()
            self.signal, self.restart_to = self.restart_to, None

    def next_due(self) -> float:
        return self.clock.now() + 3600.0

    def answer_signal(self) -> HasFileno | None:
        return self.signal


async def _next_poll(runtime: _Runtime) -> int:
    runtime.polled.clear()
    await asyncio.wait_for(runtime.polled.wait(), WAIT_S)
    return runtime.polls


def test_an_ik_answer_is_taken_in_at_once_not_at_the_next_due_time(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """With nothing due for an hour (and the longest wait an hour too), each answer arriving
    on the signal gets a poll at once; after a poll that restarted the worker (a new pipe, the
    old one closed), the new pipe is watched."""
    monkeypatch.setattr(drive_module, "MAX_WAIT_S", 3600.0)

    async def scenario() -> None:
        first, first_peer = socket.socketpair()
        second, second_peer = socket.socketpair()
        runtime = _Runtime(first)
        task = asyncio.create_task(drive(runtime, runtime.clock, RepeatedFailure("poll")))
        try:
            assert await _next_poll(runtime) == 1  # the start
            first_peer.send(b"a")
            assert await _next_poll(runtime) == 2
            first_peer.send(b"b")
            assert await _next_poll(runtime) == 3
            runtime.restart_to = second  # the answer's poll restarts the worker
            first_peer.send(b"c")
            assert await _next_poll(runtime) == 4
            second_peer.send(b"d")  # the new pipe is watched
            assert await _next_poll(runtime) == 5
        finally:
            task.cancel()
            with pytest.raises(asyncio.CancelledError):
                await task
            for end in (first_peer, second, second_peer):
                end.close()

    asyncio.run(scenario())


def test_a_step_failing_again_and_again_is_logged_without_flooding(
    caplog: pytest.LogCaptureFixture,
) -> None:
    """A server task whose step keeps failing (say a robot poll at 100 Hz) logs its traceback
    the 1st, 10th, 100th and 1000th time in a row, and from 1 again after a success."""
    failure = RepeatedFailure("Runtime.poll")
    with caplog.at_level("ERROR", logger="mtrc.server.drive"):
        for _ in range(1000):
            try:
                raise RuntimeError("the robot is unplugged")
            except RuntimeError:
                failure.failed()
        failure.passed()
        try:
            raise RuntimeError("again")
        except RuntimeError:
            failure.failed()
    lines = [record.getMessage() for record in caplog.records]
    assert lines == [f"Runtime.poll failed ({n} times in a row)" for n in (1, 10, 100, 1000, 1)]
    assert all(record.exc_info is not None for record in caplog.records)
