"""The CAN bridge on python-can's virtual bus, with a fake hand in the same process (the virtual
bus is in-process) that speaks the example DBC: it echoes commanded positions back as measured
ones, at 100 Hz, and can fall silent."""

from __future__ import annotations

import itertools
import threading
import uuid
from collections.abc import Iterator
from pathlib import Path

import can
import cantools
import pytest
from bridge_harness import HAND_SPECS, Driver, wait_for
from cantools.database.can import Database

from mtrc.bridge_settings import CanBridgeSettings
from mtrc.clock import MonotonicClock
from mtrc.errors import ConfigError, RefusedError, UnknownJointError
from mtrc.robot.axes import AxisManager
from mtrc.robot.backend import JointSample
from mtrc.robot.bridges.can import EXAMPLE_DBC, CanBridge
from mtrc.robot.bridges.common import BridgeConnectionError

RESOLUTION = 1e-4  # the example DBC's scaling [rad]
START = {s.name: 0.1 for s in HAND_SPECS}


class FakeHand:
    """Decodes command frames, and sends every joint's position (the last command) at 100 Hz."""

    def __init__(self, channel: str, db: Database) -> None:
        self.db = db
        self.bus = can.Bus(interface="virtual", channel=channel)
        self.positions = dict(START)
        self.received: list[dict[str, float]] = []
        self.talking = threading.Event()
        self.talking.set()
        self._stop = threading.Event()
        self._threads = [
            threading.Thread(target=self._listen, daemon=True),
            threading.Thread(target=self._talk, daemon=True),
        ]
        for t in self._threads:
            t.start()

    def _listen(self) -> None:
        while not self._stop.is_set():
            frame = self.bus.recv(timeout=0.05)
            if frame is None or not 0x110 <= frame.arbitration_id < 0x116:
                continue
            decoded = self.db.decode_message(frame.arbitration_id, frame.data)
            assert isinstance(decoded, dict)
            command = {k.removesuffix("_cmd"): float(v) for k, v in decoded.items()}  # type: ignore[arg-type]
            self.received.append(command)
            self.positions.update(command)

    def _talk(self) -> None:
        while not self._stop.wait(0.01):
            if not self.talking.is_set():
                continue
            for message in self.db.messages:
                if message.name.startswith("HAND_POS_"):
                    values = {s.name: self.positions[s.name[:-4]] for s in message.signals}
                    data = message.encode(values)
                    self.bus.send(can.Message(arbitration_id=message.frame_id, data=data))

    def latest(self) -> dict[str, float]:
        """The newest command of every joint received so far [rad]."""
        merged: dict[str, float] = {}
        for command in list(self.received):
            merged.update(command)
        return merged

    def close(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(timeout=2.0)
        self.bus.shutdown()


@pytest.fixture
def channel() -> str:
    return f"mtrc-test-{uuid.uuid4().hex[:8]}"


@pytest.fixture
def hand(channel: str) -> Iterator[FakeHand]:
    db = cantools.database.load_file(str(EXAMPLE_DBC))
    assert isinstance(db, Database)
    fake = FakeHand(channel, db)
    yield fake
    fake.close()


@pytest.fixture
def bridge(channel: str) -> Iterator[CanBridge]:
    settings = CanBridgeSettings(
        interface="virtual", channel=channel, dbc=EXAMPLE_DBC, reconnect_initial_s=0.05
    )
    backend = CanBridge(HAND_SPECS, settings, MonotonicClock())
    backend.connect()
    yield backend
    backend.close()


def collect(bridge: CanBridge, joints: set[str]) -> dict[str, float]:
    """Poll until every joint of ``joints`` was measured; return the newest values."""
    seen: dict[str, float] = {}
    samples: list[JointSample] = []

    def complete() -> bool:
        got = bridge.poll(MonotonicClock().now())
        samples.extend(got)
        for sample in got:
            seen.update(sample.positions)
        return joints <= seen.keys()

    assert wait_for(complete), f"no measurement of {sorted(joints - seen.keys())}"
    return seen


def test_commands_reach_the_hand_in_radians_and_its_positions_come_back(
    hand: FakeHand, bridge: CanBridge
) -> None:
    """Commands through the bridge arrive at the hand as the DBC's signals, in radians, and the
    hand's positions come back through poll() with fresh stamps (this process's monotonic
    clock, never ahead of it, and later for the later measurements; the first ones may have
    been received before the test began, while the fixture started the bridge)."""
    clock = MonotonicClock()
    all_joints = set(bridge.joints)
    measured = collect(bridge, all_joints)
    assert measured == pytest.approx(START, abs=RESOLUTION)
    first = bridge.last_stamp
    assert first is not None and first <= clock.now()

    goal = {name: 0.05 * i - 0.3 for i, name in enumerate(bridge.joints)}
    bridge.send(goal)
    assert wait_for(lambda: hand.latest().keys() >= goal.keys())
    assert hand.latest() == pytest.approx(goal, abs=RESOLUTION / 2 + 1e-9)

    def echoed() -> bool:
        return collect(bridge, all_joints) == pytest.approx(goal, abs=RESOLUTION)

    assert wait_for(echoed)
    assert bridge.last_stamp is not None and first < bridge.last_stamp <= clock.now()


def test_send_clips_into_the_limits_and_refuses_unknown_joints(
    hand: FakeHand, bridge: CanBridge
) -> None:
    """A command beyond a joint's limit arrives as the limit; an unknown joint sends nothing."""
    with pytest.raises(UnknownJointError):
        bridge.send({"FFJ3": 0.2, "lwr_arm_0_joint": 0.0})
    bridge.send({s.name: 9.0 for s in HAND_SPECS})
    assert wait_for(lambda: len(hand.latest()) == len(HAND_SPECS))
    assert hand.latest()["FFJ3"] == pytest.approx(1.57, abs=RESOLUTION)
    assert all(c.get("FFJ3") != pytest.approx(0.2) for c in hand.received)


def test_the_axis_manager_is_lost_when_the_hand_falls_silent_and_starts_afresh(
    hand: FakeHand, bridge: CanBridge
) -> None:
    """Through an AxisManager: 20 samples initialise it, targets move the hand within its
    speed limit; when the hand stops talking, last_stamp stops advancing and the status reads
    'lost'; when it talks again, the manager re-initialises from 20 fresh samples."""
    clock = MonotonicClock()
    axes = AxisManager(HAND_SPECS, rate_hz=100.0)
    driver = Driver(bridge, axes, clock)
    assert driver.run_until(lambda: axes.status == "ok")
    axes.set_interlock(True)
    axes.set_targets({"FFJ3": 0.5})

    def arrived() -> bool:
        snap = axes.snapshot()
        return snap.current_target[snap.names.index("FFJ3")] == 0.5 and (
            abs(snap.as_dict("measured")["FFJ3"] - 0.5) < 2e-4
        )

    assert driver.run_until(arrived)
    sent = [c["FFJ3"] for c in driver.sent]
    max_step = axes.max_speed("FFJ3") / axes.rate_hz
    assert all(abs(b - a) <= max_step + 1e-12 for a, b in itertools.pairwise(sent))
    assert max(sent) == pytest.approx(0.5)

    hand.talking.clear()
    assert driver.run_until(lambda: axes.status == "lost")
    frozen = bridge.last_stamp
    driver.run_until(lambda: False, timeout=0.1)
    assert bridge.last_stamp == frozen
    with pytest.raises(RefusedError):  # targets are refused while the robot is lost
        axes.set_targets({"FFJ3": 0.2})

    hand.positions["FFJ3"] = 0.3  # someone moved it meanwhile
    hand.talking.set()
    assert driver.run_until(lambda: axes.status == "ok")
    snapshot = axes.snapshot()
    assert snapshot.samples == axes.init_samples
    assert snapshot.as_dict("target")["FFJ3"] == pytest.approx(0.3, abs=RESOLUTION)


def test_the_bridge_reopens_the_bus_after_a_bus_error(hand: FakeHand, bridge: CanBridge) -> None:
    """A bus that fails (here: closed under the bridge's feet) is reopened with backoff, and
    positions flow again."""
    collect(bridge, {"FFJ3"})
    broken = bridge._bus
    assert broken is not None
    broken.shutdown()
    assert wait_for(lambda: bridge._bus is not None and bridge._bus is not broken)
    bridge.poll(MonotonicClock().now())
    assert collect(bridge, set(bridge.joints))["FFJ3"] == pytest.approx(0.1, abs=RESOLUTION)
    assert bridge.problem is None


def test_a_missing_dbc_file_says_the_hands_protocol_is_not_public() -> None:
    """Without can.dbc the bridge refuses to start and says that the lab must supply one."""
    with pytest.raises(ConfigError, match="not public"):
        CanBridge(HAND_SPECS, CanBridgeSettings(interface="virtual"), MonotonicClock())


def test_a_dbc_without_a_joints_measurement_is_refused(tmp_path: Path) -> None:
    """Every joint needs a measurement signal; the error names the joints that lack one."""
    text = EXAMPLE_DBC.read_text().replace("WRJ2_pos", "XXJ2_pos")
    dbc = tmp_path / "partial.dbc"
    dbc.write_text(text)
    with pytest.raises(ConfigError, match="WRJ2"):
        CanBridge(HAND_SPECS, CanBridgeSettings(interface="virtual", dbc=dbc), MonotonicClock())


def test_an_unreachable_bus_fails_at_connect_in_one_line() -> None:
    """A bus that cannot be opened (no such interface) fails connect() with one clear line."""
    settings = CanBridgeSettings(interface="no-such-interface", dbc=EXAMPLE_DBC)
    backend = CanBridge(HAND_SPECS, settings, MonotonicClock())
    with pytest.raises(BridgeConnectionError, match="cannot open CAN bus") as info:
        backend.connect()
    assert "\n" not in str(info.value)
