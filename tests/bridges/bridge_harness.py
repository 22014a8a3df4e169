"""Shared by the bridge tests: the robot's axes and a loop that does what the Runtime does with a
backend (poll -> measure, staleness -> lose_robot, tick -> send)."""

from __future__ import annotations

import contextlib
import itertools
import json
import socket
import subprocess
import threading
import time
from collections.abc import Callable
from typing import IO, Any

import pytest

from mtrc.clock import Clock, MonotonicClock
from mtrc.names import ARM_JOINTS, COUPLED_J1, HAND_JOINTS
from mtrc.robot.axes import AxisManager, AxisSpec
from mtrc.robot.backend import RobotBackend, is_stale

WAIT_S = 20.0
"""Longest wait for anything to happen over loopback [s]."""

ARM_UPPER = (2.90, 2.00, 2.90, 2.00, 2.90, 2.00, 2.90)
ARM_VELOCITY = (1.90, 1.90, 2.25, 2.25, 2.25, 3.14, 3.14)

ARM_SPECS = tuple(
    AxisSpec(name, "arm", -upper, upper, v)
    for name, upper, v in zip(ARM_JOINTS, ARM_UPPER, ARM_VELOCITY, strict=True)
)
HAND_SPECS = tuple(
    AxisSpec(name, "hand", -0.35, 1.57, 2.0, controllable=name not in COUPLED_J1)
    for name in HAND_JOINTS
)


def wait_for(condition: Callable[[], bool], timeout: float = WAIT_S, period: float = 0.01) -> bool:
    """Poll ``condition`` until it holds or ``timeout`` [s] has passed; return whether it held."""
    deadline = time.monotonic() + timeout
    while True:
        if condition():
            return True
        if time.monotonic() > deadline:
            return False
        time.sleep(period)


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    """A port on 127.0.0.1 that is free now."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Driver:
    """The Runtime's use of one backend and an AxisManager, one ``step`` per 10 ms tick."""

    def __init__(self, backend: RobotBackend, axes: AxisManager, clock: Clock) -> None:
        self.backend = backend
        self.axes = axes
        self.clock = clock
        self.fresh = False
        self.sent: list[dict[str, float]] = []

    def step(self) -> None:
        now = self.clock.now()
        for sample in self.backend.poll(now):
            assert sample.stamp <= now
            self.axes.measure(sample.positions)
        stale = is_stale(self.backend, now)
        if stale and self.fresh:
            self.axes.lose_robot(self.backend.joints)
        self.fresh = not stale
        mine = set(self.backend.joints)
        for commands in self.axes.tick().commands.values():
            ours = {k: v for k, v in commands.items() if k in mine}
            if ours:
                self.backend.send(ours)
                self.sent.append(ours)

    def run_until(self, condition: Callable[[], bool], timeout: float = WAIT_S) -> bool:
        """Step every 10 ms until ``condition`` holds (True) or ``timeout`` [s] passes (False)."""

        def stepped() -> bool:
            self.step()
            return condition()

        return wait_for(stepped, timeout)


class Peer:
    """A fake robot in a subprocess: JSON lines on stdout, words on stdin (pause, resume, quit).

    ``messages`` collects every JSON object it printed; its stderr is kept for failure reports.
    """

    def __init__(self, argv: list[str], env: dict[str, str]) -> None:
        self.messages: list[dict[str, Any]] = []
        self.stderr: list[str] = []
        self.process = subprocess.Popen(
            argv,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
        assert self.process.stdout is not None and self.process.stderr is not None
        self._threads = [
            threading.Thread(target=self._read, args=(self.process.stdout,), daemon=True),
            threading.Thread(target=self._keep, args=(self.process.stderr,), daemon=True),
        ]
        for thread in self._threads:
            thread.start()

    def _read(self, stream: IO[str]) -> None:
        for line in stream:
            with contextlib.suppress(ValueError):
                self.messages.append(json.loads(line))

    def _keep(self, stream: IO[str]) -> None:
        for line in stream:
            self.stderr.append(line)
            del self.stderr[:-50]

    def wait_ready(self, timeout: float = WAIT_S) -> None:
        ok = wait_for(lambda: any(m.get("ready") for m in self.messages) or not self.alive, timeout)
        assert ok and self.alive, "the fake robot did not start:\n" + "".join(self.stderr)

    @property
    def alive(self) -> bool:
        return self.process.poll() is None

    def received(self, topic: str) -> list[dict[str, Any]]:
        return [m for m in list(self.messages) if m.get("topic") == topic]

    def tell(self, word: str) -> None:
        assert self.process.stdin is not None
        self.process.stdin.write(word + "\n")
        self.process.stdin.flush()

    def stop(self) -> None:
        """Quit (or, failing that within 5 s, kill) the process; idempotent."""
        if self.alive:
            with contextlib.suppress(OSError):
                self.tell("quit")
            try:
                self.process.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=5.0)
        for thread in self._threads:
            thread.join(timeout=2.0)
        for stream in (self.process.stdin, self.process.stdout, self.process.stderr):
            if stream is not None:
                stream.close()


def check_silent_robot_is_lost_and_reinitialised(
    bridge: RobotBackend, peer: Peer, specs: list[AxisSpec]
) -> None:
    """Through an AxisManager on ``bridge``: targets are reached at the rate limit; when
    ``peer`` pauses, last_stamp freezes and the status reads 'lost'; when it resumes, the
    AxisManager re-initialises from 20 fresh samples and holds the targets it had."""
    axes = AxisManager(specs, rate_hz=100.0)
    driver = Driver(bridge, axes, MonotonicClock())
    assert driver.run_until(lambda: axes.status == "ok")
    axes.set_interlock(True)
    axes.set_targets({"FFJ3": 0.5, "lwr_arm_1_joint": 0.3})

    def measured() -> dict[str, float]:
        return axes.snapshot().as_dict("measured")

    assert driver.run_until(lambda: abs(measured()["FFJ3"] - 0.5) < 1e-9)
    assert driver.run_until(lambda: abs(measured()["lwr_arm_1_joint"] - 0.3) < 1e-9)
    max_step = axes.max_speed("FFJ3") / axes.rate_hz
    ffj3 = [c["FFJ3"] for c in driver.sent if "FFJ3" in c]
    assert all(abs(b - a) <= max_step + 1e-12 for a, b in itertools.pairwise(ffj3))

    peer.tell("pause")
    assert driver.run_until(lambda: axes.status == "lost")
    frozen = bridge.last_stamp
    driver.run_until(lambda: False, timeout=0.1)
    assert bridge.last_stamp == frozen
    peer.tell("resume")
    assert driver.run_until(lambda: axes.status == "ok")
    assert axes.snapshot().samples == axes.init_samples
    assert abs(axes.snapshot().as_dict("target")["FFJ3"] - 0.5) < 1e-9


def check_goals_arrive(
    bridge: RobotBackend, peer: Peer, measure: Callable[[], dict[str, float]]
) -> None:
    """A command to every joint reaches ``peer``: arm goals with 7 entries (positions, zero
    velocities, the arm's stop decelerations, the arm's speed limits), hand goals with ``rh_``
    names; the robot then reports the commanded positions (``measure``: every joint's newest
    measured value)."""
    command = {name: 0.01 * i for i, name in enumerate(bridge.joints)}

    def delivered() -> bool:  # the first goals may precede the connection: repeat, as ticks do
        bridge.send(command)
        return bool(peer.received("arm")) and bool(peer.received("hand"))

    assert wait_for(delivered)
    arm = peer.received("arm")[-1]
    assert arm["position"] == [command[j] for j in ARM_JOINTS]
    assert arm["velocity"] == [0.0] * 7
    assert arm["max_acceleration"] == [s.stop_deceleration for s in ARM_SPECS]
    assert arm["max_velocity"] == list(ARM_VELOCITY)
    hand = peer.received("hand")[-1]
    assert hand["name"] == [f"rh_{s.name}" for s in HAND_SPECS]
    assert hand["position"] == [command[s.name] for s in HAND_SPECS]
    assert wait_for(lambda: measure() == pytest.approx(command))
