"""The ROS 2 bridge against a second cyclonedds participant in a subprocess (the robot), on
loopback only, in a random DDS domain per test run."""

from __future__ import annotations

import os
import random
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from bridge_harness import (
    ARM_SPECS,
    HAND_SPECS,
    Peer,
    check_goals_arrive,
    check_silent_robot_is_lost_and_reinitialised,
    wait_for,
)

from mtrc.bridge_settings import Ros2BridgeSettings
from mtrc.clock import MonotonicClock
from mtrc.robot.bridges.ros2 import Ros2Bridge

LOOPBACK = (
    '<CycloneDDS><Domain Id="any"><General><Interfaces><NetworkInterface name="lo"/>'
    "</Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery>"
    "<ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>20"
    '</MaxAutoParticipantIndex><Peers><Peer address="127.0.0.1"/></Peers></Discovery>'
    "</Domain></CycloneDDS>"
)
DOMAIN = random.SystemRandom().randrange(1, 230)
PEER = Path(__file__).with_name("ros2_fake_robot.py")
SPECS = ARM_SPECS + HAND_SPECS


def start_peer() -> Peer:
    env = {**os.environ, "CYCLONEDDS_URI": LOOPBACK}
    peer = Peer([sys.executable, str(PEER), str(DOMAIN)], env)
    peer.wait_ready()
    return peer


@pytest.fixture
def peer() -> Iterator[Peer]:
    fake = start_peer()
    yield fake
    fake.stop()


@pytest.fixture
def bridge() -> Iterator[Ros2Bridge]:
    settings = Ros2BridgeSettings(domain_id=DOMAIN, cyclonedds_config=LOOPBACK, hand_prefix="rh_")
    backend = Ros2Bridge(SPECS, settings, MonotonicClock())
    backend.connect()
    yield backend
    backend.close()


def measure_all(bridge: Ros2Bridge) -> dict[str, float]:
    """Poll until every joint was measured; return the newest positions."""
    seen: dict[str, float] = {}
    clock = MonotonicClock()

    def complete() -> bool:
        before = clock.now()
        for sample in bridge.poll(clock.now()):
            assert before <= sample.stamp <= clock.now()  # stamped on our clock, fresh
            seen.update(sample.positions)
        return len(seen) == len(SPECS)

    assert wait_for(complete), f"never measured {sorted(set(bridge.joints) - seen.keys())}"
    return seen


def test_commands_arrive_at_the_robot_and_its_joint_states_come_back(
    peer: Peer, bridge: Ros2Bridge
) -> None:
    """Hand goals arrive as JointState with rh_ names, arm goals as RMLPositionInputParameters
    with 7 entries [rad, rad/s, rad/s^2]; the robot's joint states come back through poll()."""
    measured = measure_all(bridge)
    assert measured["lwr_arm_3_joint"] == pytest.approx(0.1)
    assert measured["FFJ3"] == pytest.approx(0.2)

    check_goals_arrive(bridge, peer, lambda: measure_all(bridge))


def test_a_silent_robot_is_lost_and_the_axis_manager_starts_afresh(
    peer: Peer, bridge: Ros2Bridge
) -> None:
    """When the robot stops publishing, last_stamp stops advancing and the status reads
    'lost'; when it publishes again, the AxisManager re-initialises from 20 fresh samples."""
    check_silent_robot_is_lost_and_reinitialised(bridge, peer, SPECS)


def test_a_restarted_robot_is_found_again(bridge: Ros2Bridge) -> None:
    """A robot process that dies and starts again is rediscovered: states flow again."""
    first = start_peer()
    try:
        measure_all(bridge)
    finally:
        first.stop()
    second = start_peer()
    try:
        bridge.poll(MonotonicClock().now())
        measure_all(bridge)
    finally:
        second.stop()
