"""RobotBackend: the contract every bridge keeps, and the staleness rule built on it."""

from __future__ import annotations

import math
from collections.abc import Mapping

import pytest

from mtrc.robot.backend import STALE_AFTER_S, JointSample, RobotBackend, is_stale, sample_age


class Loopback:
    """The smallest backend: echoes its commands back as samples."""

    def __init__(self) -> None:
        self.name = "loopback"
        self.joints = ("FFJ3",)
        self.last_stamp: float | None = None
        self.problem: str | None = None
        self._pending: dict[str, float] = {}

    def connect(self) -> None:
        pass

    def close(self) -> None:
        pass

    def send(self, commands: Mapping[str, float]) -> None:
        self._pending.update(commands)

    def poll(self, now: float) -> list[JointSample]:
        if not self._pending:
            return []
        self.last_stamp = now
        sample = JointSample(stamp=now, positions=self._pending)
        self._pending = {}
        return [sample]


def test_a_minimal_bridge_satisfies_the_protocol() -> None:
    """Anything with name, joints, last_stamp, problem, connect, close, send and poll is a
    backend."""
    backend: RobotBackend = Loopback()
    assert isinstance(backend, RobotBackend)
    backend.send({"FFJ3": 0.4})
    assert [dict(s.positions) for s in backend.poll(1.0)] == [{"FFJ3": 0.4}]


def test_a_joint_sample_is_an_immutable_copy() -> None:
    """A sample cannot be changed afterwards, neither through it nor through what it copied."""
    positions = {"FFJ3": 0.4}
    sample = JointSample(stamp=1.0, positions=positions)
    positions["FFJ3"] = 9.0
    assert sample.positions["FFJ3"] == 0.4
    with pytest.raises(TypeError):
        sample.positions["FFJ3"] = 1.0  # type: ignore[index]


def test_joint_states_older_than_200_ms_are_stale() -> None:
    """The robot counts as lost when its newest joint state is more than 200 ms old, or when
    none has arrived yet."""
    backend = Loopback()
    assert sample_age(backend, 5.0) == math.inf and is_stale(backend, 5.0)
    backend.send({"FFJ3": 0.1})
    backend.poll(5.0)
    assert not is_stale(backend, 5.19)
    assert is_stale(backend, 5.21)
    assert STALE_AFTER_S == 0.2
