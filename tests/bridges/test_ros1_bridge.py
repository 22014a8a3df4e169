"""The ROS 1 bridge with Debian's rospy, against a rosmaster this module starts on 127.0.0.1 and
an independent rospy node in a subprocess (Debian's /usr/bin/python3) playing the robot.

rospy allows one node per process, so the tests of this module share one master (started here,
killed at the end) and the bridge's node; each test starts its own robot process.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from bridge_harness import (
    ARM_SPECS,
    HAND_SPECS,
    WAIT_S,
    Driver,
    Peer,
    check_goals_arrive,
    check_silent_robot_is_lost_and_reinitialised,
    free_port,
    wait_for,
)

from mtrc.bridge_settings import Ros1BridgeSettings
from mtrc.clock import MonotonicClock
from mtrc.names import ARM_JOINTS
from mtrc.robot.axes import AxisManager
from mtrc.robot.bridges.common import BridgeConnectionError
from mtrc.robot.bridges.ros1 import Ros1Bridge, master_knows
from mtrc.robot.bridges.ros1_msgs import RML_MSG_FILE, import_ros

DEBIAN_PYTHON = "/usr/bin/python3"
PEER = Path(__file__).with_name("ros1_fake_robot.py")
SPECS = ARM_SPECS + HAND_SPECS
LAB_MSG = (  # TAMS-Group/tams_lwr ros_fri_msgs/msg/RMLPositionInputParameters.msg
    "Header header\n"
    "float64[] TargetPositionVector\n"
    "float64[] TargetVelocityVector\n"
    "float64[] MaxAccelerationVector\n"
    "float64[] MaxVelocityVector\n"
)
HEADER_MD5 = "2176decaecbce78abc3b96ef049fabed"  # std_msgs/Header
LAB_MD5 = "95fe3018d395b0d640a569ba0fcce380"

pytestmark = pytest.mark.filterwarnings("ignore:notifyAll:DeprecationWarning")  # rospy's


class Master:
    """A rosmaster on 127.0.0.1:port, started and killed by the tests."""

    def __init__(self, port: int, env: dict[str, str]) -> None:
        self.uri = f"http://127.0.0.1:{port}"
        self.port, self.env = port, env
        self.process: subprocess.Popen[bytes] | None = None

    def start(self) -> None:
        argv = [DEBIAN_PYTHON, "/usr/bin/rosmaster", "--core", "-p", str(self.port)]
        self.process = subprocess.Popen(
            argv, env=self.env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
        )
        up = wait_for(lambda: master_knows(self.uri, "/nobody", 0.5) is not None, WAIT_S, 0.1)
        assert up, f"rosmaster did not start on {self.uri}"

    def stop(self) -> None:
        if self.process is not None:
            self.process.terminate()
            try:
                self.process.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=10.0)
            self.process = None


@pytest.fixture(scope="module")
def master(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Master]:
    home = tmp_path_factory.mktemp("ros_home")
    port = free_port()
    saved = {k: os.environ.get(k) for k in ("ROS_HOME", "ROS_IP", "ROS_HOSTNAME")}
    os.environ.update(ROS_HOME=str(home), ROS_IP="127.0.0.1")
    os.environ.pop("ROS_HOSTNAME", None)
    env = {
        "PATH": "/usr/bin:/bin",
        "HOME": str(home),
        "ROS_HOME": str(home),
        "ROS_IP": "127.0.0.1",
        "ROS_MASTER_URI": f"http://127.0.0.1:{port}",
    }
    ros = Master(port, env)
    ros.start()
    yield ros
    rospy = import_ros().rospy
    if rospy.core.is_initialized():  # unregister the node while the master still answers
        rospy.signal_shutdown("the ROS 1 bridge tests are done")
    ros.stop()
    for key, value in saved.items():
        if value is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = value


def start_peer(master: Master) -> Peer:
    peer = Peer([DEBIAN_PYTHON, str(PEER)], master.env)
    peer.wait_ready()
    return peer


@pytest.fixture
def peer(master: Master) -> Iterator[Peer]:
    fake = start_peer(master)
    yield fake
    fake.stop()


@pytest.fixture
def bridge(master: Master) -> Iterator[Ros1Bridge]:
    settings = Ros1BridgeSettings(
        master_uri=master.uri,
        ip="127.0.0.1",
        node_name="mtrc_test",
        hand_prefix="rh_",
        reconnect_initial_s=0.1,
        reconnect_max_s=0.5,
    )
    backend = Ros1Bridge(SPECS, settings, MonotonicClock())
    backend.connect()
    yield backend
    backend.close()


def measure_all(bridge: Ros1Bridge) -> dict[str, float]:
    """Poll until every joint was measured; return the newest positions."""
    seen: dict[str, float] = {}
    clock = MonotonicClock()

    def complete() -> bool:
        before = clock.now()
        for sample in bridge.poll(clock.now()):
            assert sample.stamp <= clock.now()
            assert sample.stamp >= before - 0.5  # received just now, not replayed
            seen.update(sample.positions)
        return len(seen) == len(SPECS)

    assert wait_for(complete), f"never measured {sorted(set(bridge.joints) - seen.keys())}"
    return seen


def test_our_message_has_the_labs_fields_and_md5sum() -> None:
    """The project's .msg is the lab's text, and genpy's class from it has the lab's md5sum:
    md5 of "<Header md5> header" plus the four float64[] lines (genmsg's md5 text)."""
    assert RML_MSG_FILE.read_text() == LAB_MSG
    md5_text = LAB_MSG.replace("Header header", f"{HEADER_MD5} header").strip()
    assert hashlib.md5(md5_text.encode()).hexdigest() == LAB_MD5
    bridge = Ros1Bridge(ARM_SPECS, Ros1BridgeSettings(), MonotonicClock())
    rml = bridge._rml
    assert (rml._type, rml._md5sum) == ("ros_fri_msgs/RMLPositionInputParameters", LAB_MD5)
    assert list(rml.__slots__) == [
        "header",
        "TargetPositionVector",
        "TargetVelocityVector",
        "MaxAccelerationVector",
        "MaxVelocityVector",
    ]


def test_commands_arrive_at_the_robot_and_its_joint_states_come_back(
    peer: Peer, bridge: Ros1Bridge
) -> None:
    """Arm goals reach a node using the lab's message (md5sums agree) with 7 entries [rad,
    rad/s, rad/s^2], hand goals arrive with rh_ names; the robot's states come back via poll()."""
    assert peer.messages[0]["md5sum"] == LAB_MD5
    measured = measure_all(bridge)
    assert measured["lwr_arm_3_joint"] == pytest.approx(0.1)
    assert measured["FFJ3"] == pytest.approx(0.2)

    check_goals_arrive(bridge, peer, lambda: measure_all(bridge))


def test_a_silent_robot_is_lost_and_the_axis_manager_starts_afresh(
    peer: Peer, bridge: Ros1Bridge
) -> None:
    """When the robot stops publishing, last_stamp stops advancing and the status reads
    'lost'; when it publishes again, the AxisManager re-initialises from 20 fresh samples."""
    check_silent_robot_is_lost_and_reinitialised(bridge, peer, SPECS)


def test_after_a_master_restart_the_bridge_registers_again(
    master: Master, bridge: Ros1Bridge
) -> None:
    """The master dies (the bridge reports it and retries with backoff) and comes back with the
    robot's node: the bridge registers its topics again and states flow, without a restart."""
    first = start_peer(master)
    try:
        measure_all(bridge)
    finally:
        first.stop()
    master.stop()
    assert wait_for(lambda: bridge.problem is not None and "does not answer" in bridge.problem)
    bridge.poll(MonotonicClock().now())  # drop the first robot's last states, now stale
    master.start()
    second = start_peer(master)
    try:
        measure_all(bridge)
        assert wait_for(lambda: bridge.problem is None)
    finally:
        second.stop()


def test_an_unreachable_master_fails_connect_in_one_line(master: Master) -> None:
    """connect() to a master that does not answer raises one line naming the URI."""
    uri = f"http://127.0.0.1:{free_port()}"
    settings = Ros1BridgeSettings(master_uri=uri, connect_timeout_s=0.5)
    backend = Ros1Bridge(HAND_SPECS, settings, MonotonicClock())
    with pytest.raises(BridgeConnectionError, match=uri) as info:
        backend.connect()
    assert "\n" not in str(info.value)


def test_the_arm_gets_goals_within_its_velocity_acceleration_and_jerk_limits(
    peer: Peer, bridge: Ros1Bridge
) -> None:
    """An axis move at full speed and a braking stop through the AxisManager: the goals the
    robot receives, tick by tick, stay within each arm joint's speed, stop deceleration and
    jerk limits, the stop never turns the joint back, and every goal tells the arm node a
    maximum acceleration the stop fits in."""
    axes = AxisManager(SPECS, rate_hz=100.0)
    driver = Driver(bridge, axes, MonotonicClock())
    assert driver.run_until(lambda: axes.status == "ok")
    axes.set_interlock(True)
    axes.start_moving("lwr_arm_5_joint", -10.0)  # clipped to the joint's maximum speed
    speed = axes.commanded_velocity
    assert driver.run_until(lambda: speed()["lwr_arm_5_joint"] <= -0.45)  # 0.9 s of ticks
    axes.stop()
    assert driver.run_until(lambda: not axes.braking)
    driver.run_until(lambda: False, timeout=0.3)
    sent = [tuple(c[j] for j in ARM_JOINTS) for c in driver.sent if ARM_JOINTS[0] in c]
    tick_of = {goal: k for k, goal in enumerate(sent)}
    goals = peer.received("arm")
    assert wait_for(lambda: len(peer.received("arm")) >= len(sent) * 0.8)
    goals = peer.received("arm")
    found = [tick_of[tuple(g["position"])] for g in goals if tuple(g["position"]) in tick_of]
    assert len(found) >= len(sent) * 0.8 and found == sorted(found)
    ticks = sorted(set(found))  # at rest every goal is the same (the last tick's)
    positions = np.array([sent[k] for k in ticks])
    dt = np.diff(ticks)[:, None] / 100.0
    v = np.diff(positions, axis=0) / dt
    joint = ARM_JOINTS.index("lwr_arm_5_joint")
    assert np.abs(v[:, joint]).max() > 0.3  # it did move fast
    assert np.all(np.abs(v) <= np.array([s.max_velocity for s in ARM_SPECS]) * (1 + 1e-9))
    run = [i for i in range(len(ticks) - 3) if ticks[i + 3] - ticks[i] == 3]  # 4 in a row
    assert len(run) > 50
    for i in run:
        a = np.diff(v[i : i + 3], axis=0) * 100.0
        j = np.diff(a, axis=0) * 100.0
        for k, spec in enumerate(ARM_SPECS):
            assert np.abs(a[:, k]).max() <= spec.stop_deceleration + 1e-6
            assert abs(j[0, k]) <= spec.jerk * (1 + 1e-6) + 1e-3
    stop = np.argmax(np.abs(v[:, joint]))
    assert np.all(np.diff(positions[stop:, joint]) <= 0.0), "the stop turned back"
    decel = [s.stop_deceleration for s in ARM_SPECS]
    assert all(g["max_acceleration"] == decel for g in goals)
