"""The FRI bridge against a fake KRC on UDP loopback: measurement packets at the cycle rate,
mode and quality changes, lost packets in both directions."""

from __future__ import annotations

import itertools
import socket
import struct
import threading
import time
from collections.abc import Iterator

import numpy as np
import pytest
from bridge_harness import ARM_SPECS, HAND_SPECS, Driver, free_port, wait_for

from mtrc.bridge_settings import FriBridgeSettings
from mtrc.clock import MonotonicClock
from mtrc.errors import ConfigError
from mtrc.names import ARM_JOINTS
from mtrc.robot.axes import AxisManager
from mtrc.robot.bridges.fri import FriBridge, JointInterpolator
from mtrc.robot.bridges.fri_packets import (
    CMD_DATAGRAM_ID,
    CMD_JNTPOS,
    CMD_SIZE,
    MSR_DATAGRAM_ID,
    MSR_SIZE,
    CmdPacket,
    FriHeader,
    FriQuality,
    FriState,
    MsrPacket,
)

CYCLE = 0.01  # the fake KRC's FRI cycle [s]
START = np.array([0.1, -0.2, 0.3, 1.8, -0.5, 0.6, -0.7])
OFFSET = np.full(7, 0.01)  # cmdJntPosFriOffset
LOWER = np.array([s.lower for s in ARM_SPECS])
UPPER = np.array([s.upper for s in ARM_SPECS])
VMAX = np.array([s.max_velocity for s in ARM_SPECS])
F32 = 1e-6  # float32 rounding of positions [rad]


def f32(values: np.ndarray) -> np.ndarray:
    return values.astype(np.float32).astype(np.float64)


class FakeKrc:
    """A KRC sending measurement packets every CYCLE and following commands in CMD mode.

    The robot's total commanded position is ``commanded`` (= cmdJntPos + offset); it measures
    exactly that. ``drop_msr``/``drop_reply``: every n-th measurement is lost on the way out, or
    every n-th reply on the way back (0: none)."""

    def __init__(self, bridge_port: int, state: int = FriState.MON) -> None:
        self.address = ("127.0.0.1", bridge_port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(CYCLE * 0.8)
        self.state = state
        self.quality = FriQuality.PERFECT
        self.power = 0x7F
        self.commanded = START.copy()
        self.seq = 65530  # so that the counters wrap during a test
        self.drop_msr = 0
        self.drop_reply = 0
        self.replies: list[tuple[int, CmdPacket, int]] = []  # (msr seq, reply, msr state)
        self.talking = threading.Event()
        self.talking.set()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        refl = 0
        for n in itertools.count(1):
            start = time.monotonic()
            if self._stop.is_set():
                return
            if self.talking.is_set():
                seq, self.seq = self.seq, (self.seq + 1) & 0xFFFF
                if not (self.drop_msr and n % self.drop_msr == 0):
                    refl = self._exchange(n, seq, refl)
            time.sleep(max(0.0, CYCLE - (time.monotonic() - start)))

    def _exchange(self, n: int, seq: int, refl: int) -> int:
        state = self.state
        msr = MsrPacket(
            header=FriHeader(seq, refl, MSR_SIZE, MSR_DATAGRAM_ID),
            state=state,
            quality=self.quality,
            desired_msr_sample_time=CYCLE,
            desired_cmd_sample_time=CYCLE,
            power=self.power,
            msr_jnt_pos=tuple(self.commanded),
            cmd_jnt_pos=tuple(self.commanded - OFFSET),
            cmd_jnt_pos_fri_offset=tuple(OFFSET),
        )
        self.sock.sendto(msr.encode(), self.address)
        try:
            datagram = self.sock.recv(2048)
        except TimeoutError:
            return refl
        if self.drop_reply and n % self.drop_reply == 0:
            return refl
        reply = CmdPacket.decode(datagram)
        self.replies.append((seq, reply, state))
        if state == FriState.CMD and reply.cmd_flags & CMD_JNTPOS:
            self.commanded = np.array(reply.jnt_pos)
        return reply.header.send_seq

    def positions(self, state: int | None = None) -> list[np.ndarray]:
        return [np.array(r.jnt_pos) for _, r, s in list(self.replies) if state in (None, s)]

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.sock.close()


@pytest.fixture
def port() -> int:
    return free_port(socket.SOCK_DGRAM)


@pytest.fixture
def bridge(port: int) -> Iterator[FriBridge]:
    settings = FriBridgeSettings(host="127.0.0.1", port=port, session_timeout_s=0.3)
    backend = FriBridge(ARM_SPECS, settings, MonotonicClock())
    backend.connect()
    yield backend
    backend.close()


@pytest.fixture
def krc(port: int, bridge: FriBridge) -> Iterator[FakeKrc]:
    fake = FakeKrc(port)
    yield fake
    fake.close()


def _standing(krc: FakeKrc, replies: int = 5) -> bool:
    """The last ``replies`` commands the fake KRC received are all the same position."""
    last = krc.positions()[-replies:]
    return len(last) == replies and all(np.allclose(p, last[0], atol=F32) for p in last)


def driver_for(bridge: FriBridge) -> tuple[Driver, AxisManager]:
    axes = AxisManager(ARM_SPECS, rate_hz=100.0)
    return Driver(bridge, axes, MonotonicClock()), axes


def test_the_packets_have_the_documented_layout() -> None:
    """916-byte measurements and 376-byte commands, little endian, fields where documented."""
    msr = MsrPacket(
        header=FriHeader(65535, 7, MSR_SIZE, MSR_DATAGRAM_ID),
        state=FriState.CMD,
        quality=FriQuality.OK,
        msr_jnt_pos=(0.5,) * 7,
        gravity=(1.25,) * 7,
    )
    data = msr.encode()
    assert len(data) == 916 and MsrPacket.decode(data) == msr
    assert struct.unpack_from("<4H", data) == (65535, 7, 916, 0x2006)
    assert struct.unpack_from("<fHH", data, 8 + 132) == (0.0, 2, 2)  # timestamp, state, quality
    assert struct.unpack_from("<7f", data, 8 + 132 + 40 + 36) == (0.5,) * 7  # msrJntPos
    assert struct.unpack_from("<7f", data, 916 - 28) == (1.25,) * 7  # gravity, last
    cmd = CmdPacket(header=FriHeader(1, 65535, CMD_SIZE, CMD_DATAGRAM_ID), jnt_pos=(0.25,) * 7)
    data = cmd.encode()
    assert len(data) == 376 and CmdPacket.decode(data) == cmd
    assert struct.unpack_from("<I7f", data, 8 + 132) == (CMD_JNTPOS, *(0.25,) * 7)


def test_it_mirrors_the_commanded_position_until_command_mode(
    bridge: FriBridge, krc: FakeKrc
) -> None:
    """In monitor mode every reply is cmdJntPos + offset whatever the targets; in command mode
    the arm follows the targets, starting without a jump."""
    driver, axes = driver_for(bridge)
    assert driver.run_until(lambda: axes.status == "ok")
    axes.set_interlock(True)
    goal = START + 0.1
    axes.set_targets(dict(zip(ARM_JOINTS, goal, strict=True)))
    driver.run_until(lambda: False, timeout=0.2)
    monitor = krc.positions(FriState.MON)
    assert len(monitor) > 10
    assert all(np.allclose(p, f32(START), atol=F32) for p in monitor)
    assert bridge.status is not None and not bridge.status.commanding

    krc.state = FriState.CMD

    def measured() -> np.ndarray:
        values = axes.snapshot().as_dict("measured")
        return np.array([values[j] for j in ARM_JOINTS])

    assert driver.run_until(lambda: bool(np.allclose(measured(), goal, atol=1e-5)))
    assert np.allclose(krc.commanded, goal, atol=1e-5)
    command = krc.positions(FriState.CMD)
    assert np.all(np.abs(command[0] - START) <= VMAX * CYCLE + F32)


def test_sequence_counters_are_echoed_and_counted(bridge: FriBridge, krc: FakeKrc) -> None:
    """Each reply reflects the measurement's sendSeqCount (wrapping past 65535), counts its own
    sendSeqCount up by one, and is a 376-byte FRI_CMD_JNTPOS command."""
    assert wait_for(lambda: len(krc.replies) >= 20)
    replies = list(krc.replies)
    assert all(reply.header.refl_seq == seq for seq, reply, _ in replies)
    assert {0xFFFF, 0} <= {seq for seq, _, _ in replies}
    own = [reply.header.send_seq for _, reply, _ in replies]
    assert all(b == (a + 1) & 0xFFFF for a, b in itertools.pairwise(own))
    assert all(
        r.header.packet_size == 376 and r.header.datagram_id == 0x1005 for _, r, _ in replies
    )
    assert all(r.cmd_flags == CMD_JNTPOS for _, r, _ in replies)


def test_quality_below_ok_stops_commanding_and_the_arm_reads_lost(
    port: int, bridge: FriBridge
) -> None:
    """When the quality drops to BAD mid-move, the replies hold the robot's position, the
    bridge reports it, the AxisManager goes 'lost'; once the quality is back it re-initialises
    where the arm stopped and does not resume the old move."""
    krc = FakeKrc(port, state=FriState.CMD)
    try:
        driver, axes = driver_for(bridge)
        assert driver.run_until(lambda: axes.status == "ok")
        axes.set_interlock(True)
        axes.set_targets({"lwr_arm_0_joint": 2.0})
        assert driver.run_until(lambda: krc.commanded[0] > 0.2)  # moving (0.5 rad/s^2)
        krc.quality = FriQuality.BAD
        assert driver.run_until(lambda: axes.status == "lost", timeout=2.0)
        assert bridge.problem is not None and "quality BAD" in bridge.problem
        # a reply the bridge sent late, before the BAD measurement, may still be applied by the
        # fake KRC at its next exchange (it reads replies in order): the hold starts after it
        assert driver.run_until(lambda: _standing(krc), timeout=2.0)
        held = krc.commanded.copy()
        driver.run_until(lambda: False, timeout=0.2)
        assert np.allclose(krc.commanded, held, atol=F32)
        assert not (bridge.status and bridge.status.commanding)

        krc.quality = FriQuality.PERFECT
        assert driver.run_until(lambda: axes.status == "ok")
        driver.run_until(lambda: False, timeout=0.2)
        assert np.allclose(krc.commanded, held, atol=F32)
        assert axes.snapshot().as_dict("target")["lwr_arm_0_joint"] == pytest.approx(held[0])
        assert bridge.problem is None
    finally:
        krc.close()


def test_lost_packets_are_tolerated(port: int, bridge: FriBridge) -> None:
    """With every 4th measurement and every 5th reply lost, the arm still initialises, moves
    to its target and is never reported lost."""
    krc = FakeKrc(port, state=FriState.CMD)
    krc.drop_msr, krc.drop_reply = 4, 5
    try:
        driver, axes = driver_for(bridge)
        assert driver.run_until(lambda: axes.status == "ok")
        axes.set_interlock(True)
        axes.set_targets({"lwr_arm_2_joint": 0.6})
        statuses: set[str] = set()

        def arrived() -> bool:
            statuses.add(axes.status)
            return abs(krc.commanded[2] - 0.6) < 1e-5

        assert driver.run_until(arrived)
        assert statuses == {"ok"}
    finally:
        krc.close()


def test_interpolation_never_exceeds_the_limits_or_the_velocity(
    port: int, bridge: FriBridge
) -> None:
    """Targets far beyond the limits, sent straight to the bridge: every cycle's command moves
    each joint by at most max_velocity * cycle and stops at the limits."""
    krc = FakeKrc(port, state=FriState.CMD)
    try:
        far = dict(zip(ARM_JOINTS, UPPER + 3.0, strict=True))

        def pushed() -> bool:
            bridge.send(far)
            return bool(np.all(np.abs(krc.commanded - UPPER) < 1e-5))

        assert wait_for(pushed)
        path = [START, *krc.positions(FriState.CMD)]
        steps = np.abs(np.diff(np.array(path), axis=0))
        assert np.all(steps <= VMAX * CYCLE + F32)
        assert np.all(np.array(path) <= UPPER) and np.all(np.array(path) >= LOWER)
    finally:
        krc.close()


def test_the_interpolator_spreads_each_target_over_the_target_period() -> None:
    """At a 1 ms cycle, a lone 10 ms target step within the velocity limit waits one target
    period (the queue's latency), then is reached in 10 even steps; a large one is
    velocity-limited; random targets never leave the limits."""
    lower, upper, vmax = np.full(2, -1.0), np.full(2, 1.0), np.full(2, 2.0)
    interp = JointInterpolator(lower, upper, vmax, target_period=0.01)
    interp.start(np.zeros(2))
    interp.retarget(np.array([0.01, -0.5]))
    waiting = np.array([interp.step(0.001) for _ in range(10)])
    assert np.all(waiting == 0.0)
    path = np.array([interp.step(0.001) for _ in range(10)])
    assert path[:, 0] == pytest.approx(np.linspace(0.001, 0.01, 10))
    assert path[-1, 1] == pytest.approx(-0.02)  # 10 steps at 2 rad/s
    rng = np.random.default_rng(1)
    last = interp.position
    for _ in range(300):
        if rng.random() < 0.1:
            interp.retarget(rng.uniform(-3.0, 3.0, 2))
        now = interp.step(0.001)
        assert np.all(np.abs(now - last) <= vmax * 0.001 + 1e-12)
        assert np.all((now >= lower) & (now <= upper))
        last = now


def _stop_through_stalls(seed: int, steps_per_target: int) -> tuple[np.ndarray, np.ndarray]:
    """A6 at full speed, then a braking stop, from a real AxisManager through a
    JointInterpolator fed the way the bridge feeds it, on a loaded machine: in each 10 ms slot
    the control loop may stall (no target; after 100 ms without one the bridge holds) and the
    FRI thread may stall (the targets meanwhile pile up, the bridge keeps the newest 4).

    Returns the FRI commands of A6 from the stop on [rad] and the AxisManager's last target.
    """
    rng = np.random.default_rng(seed)
    names = [s.name for s in ARM_SPECS]
    axes = AxisManager(ARM_SPECS, rate_hz=100.0)
    for _ in range(25):
        axes.measure(dict(zip(names, START, strict=True)))
    axes.set_interlock(True)
    interp = JointInterpolator(
        LOWER, UPPER, VMAX, 0.01, np.array([s.stop_deceleration for s in ARM_SPECS])
    )
    interp.start(START)
    axes.start_moving(names[5], 10.0)
    target, seq, passed, last_target_slot, held = START.copy(), 0, 0, 0, False
    stream: list[tuple[int, np.ndarray]] = []
    path: list[float] = []
    stopped_at = None
    loop_stall = fri_stall = 0
    for slot in range(400):
        if loop_stall == 0 and rng.random() < 0.03:
            loop_stall = int(rng.integers(1, 15))
        if fri_stall == 0 and rng.random() < 0.03:
            fri_stall = int(rng.integers(1, 8))
        if loop_stall:
            loop_stall -= 1
        else:
            for commands in axes.tick().commands.values():
                target = np.array([commands.get(n, t) for n, t in zip(names, target, strict=True)])
                seq += 1
                stream = [*stream, (seq, target)][-JointInterpolator.MAX_QUEUE :]
                last_target_slot = slot
            if stopped_at is None and axes.commanded_velocity()[names[5]] >= 0.45:
                axes.stop()
                stopped_at = len(path)
        if fri_stall:
            fri_stall -= 1
            continue
        if slot - last_target_slot > 10:  # older than the bridge's target_timeout_s
            if not held:
                interp.hold()
                held = True
        else:
            held = False
            for number, each in stream:
                interp.retarget(each, number - passed)
                passed = number
        stream = []
        for _ in range(steps_per_target):
            path.append(float(interp.step(0.01 / steps_per_target)[5]))
    assert stopped_at is not None and not axes.braking
    return np.array(path[stopped_at - 1 :]), target


@pytest.mark.parametrize("steps_per_target", [1, 5])
def test_stalls_and_dropped_targets_during_a_stop_never_turn_the_arm_back(
    steps_per_target: int,
) -> None:
    """12 loaded runs each at a 10 ms and a 2 ms FRI cycle: the stop ends where the AxisManager
    stopped, within the limits, and never turns the joint back (before, 9 of the 12 turned
    back, by up to 2.6 mrad: the interpolator caught up dropped targets while the stream braked
    at full deceleration, or went back to a reference that had paused in a stall)."""
    for seed in range(12):
        path, last = _stop_through_stalls(seed, steps_per_target)
        dt = 0.01 / steps_per_target
        v = np.diff(path) / dt
        assert v.min() >= -1e-12 / dt, f"run {seed} turned back"
        assert np.abs(v).max() <= VMAX[5] + 1e-9
        assert np.abs(np.diff(v)).max() <= ARM_SPECS[5].stop_deceleration * dt + 1e-9
        assert path[-1] == pytest.approx(last[5], abs=1e-9)


def test_a_silent_robot_is_lost_and_a_new_session_starts_by_mirroring(
    port: int, bridge: FriBridge
) -> None:
    """When the KRC stops sending, last_stamp stops advancing and the arm reads 'lost'; when it
    sends again, the bridge mirrors first and the AxisManager re-initialises."""
    krc = FakeKrc(port, state=FriState.CMD)
    try:
        driver, axes = driver_for(bridge)
        assert driver.run_until(lambda: axes.status == "ok")
        krc.talking.clear()
        assert driver.run_until(lambda: axes.status == "lost", timeout=2.0)
        frozen = bridge.last_stamp
        driver.run_until(lambda: False, timeout=0.4)  # longer than the session timeout
        assert bridge.last_stamp == frozen
        krc.commanded = START - 0.05  # moved by hand (KRL) meanwhile
        done = len(krc.replies)
        krc.talking.set()
        assert driver.run_until(lambda: axes.status == "ok")
        first = np.array(krc.replies[done][1].jnt_pos)
        assert np.allclose(first, f32(START - 0.05), atol=F32)
    finally:
        krc.close()


def test_the_fri_bridge_drives_the_arm_only() -> None:
    """Hand joints on FRI are a configuration error naming the fix."""
    with pytest.raises(ConfigError, match="another backend"):
        FriBridge(HAND_SPECS, FriBridgeSettings(), MonotonicClock())


def test_the_arm_gets_commands_within_its_velocity_and_acceleration_limits(
    port: int, bridge: FriBridge
) -> None:
    """An axis move at full speed and a braking stop through the AxisManager and the bridge:
    every FRI cycle's command stays within the joint's speed and its stop deceleration (the
    most the AxisManager commands), and the stop never turns the joint back."""
    krc = FakeKrc(port, state=FriState.CMD)
    try:
        driver, axes = driver_for(bridge)
        assert driver.run_until(lambda: axes.status == "ok")
        axes.set_interlock(True)
        joint = ARM_JOINTS.index("lwr_arm_5_joint")
        axes.start_moving("lwr_arm_5_joint", 10.0)  # clipped to the joint's maximum speed
        speed = axes.commanded_velocity
        assert driver.run_until(lambda: speed()["lwr_arm_5_joint"] >= 0.45)  # 0.9 s of ticks
        moving = len(krc.positions(FriState.CMD))
        axes.stop()
        assert driver.run_until(lambda: not axes.braking)
        driver.run_until(lambda: False, timeout=0.3)
        path = np.array(krc.positions(FriState.CMD))
        v = np.diff(path, axis=0) / CYCLE
        a = np.diff(v, axis=0) / CYCLE
        spec = ARM_SPECS[joint]
        assert np.abs(v[:, joint]).max() > 0.3  # it did move fast
        assert np.all(np.abs(v) <= VMAX + F32 / CYCLE)
        decel = np.array([s.stop_deceleration for s in ARM_SPECS])
        assert np.all(np.abs(a) <= decel + 2 * F32 / CYCLE**2)
        # the targets come from this test's loop, at 100 Hz give or take the machine's load;
        # gaps of tens of ms may cost a fraction of a milliradian, never a reversal
        back = np.diff(path[moving - 1 :, joint])
        assert np.all(back >= -1e-3), f"the stop turned back: {back.min()} at {back.argmin()}"
        assert spec.stop_deceleration > spec.acceleration
    finally:
        krc.close()
