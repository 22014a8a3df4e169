"""``FriBridge``: a KUKA FRI 1.x joint-position client for the LWR 4+ (arm only), over UDP.

The KRC sends a measurement datagram every FRI cycle (``desiredMsrSampleTime``, e.g. 20 ms at
TAMS); the bridge answers each with exactly one command datagram (``fri_packets``):

- header: ``reflSeqCount`` = the measurement's ``sendSeqCount``, its own ``sendSeqCount`` counts
  every reply (uint16, wrapping); ``cmdFlags = FRI_CMD_JNTPOS``.
- **Mirroring**: until the interface is in command mode with power on (and whenever the quality is
  too low, below), it commands ``cmdJntPos + cmdJntPosFriOffset``, the robot's own commanded
  position, so that switching to command mode never jumps.
- **Quality**: below ``fri.min_quality`` (OK by default) it stops commanding (mirrors), drops the
  current target and withholds joint states, so the Runtime sees the arm as lost within 200 ms
  (``state.robot`` = ``lost``), stops the AxisManager and re-initialises it from 20 fresh samples
  once the quality is back. ``problem`` and ``status`` say why.
- **Interpolation** (``JointInterpolator``): each target from the AxisManager (every
  ``target_period_s``, 10 ms at 100 Hz) is queued and the stream is played back at one target
  per target period, linearly in between, one step
  per FRI cycle, each step at most ``max_velocity * velocity_scale * cycle``, each change of
  velocity at most the joint's stop deceleration (the most the AxisManager commands) times the
  cycle, never beyond the joint limits. A target older than ``target_timeout_s`` is dropped:
  the arm comes to rest and holds still.
- Packet loss is tolerated: each measurement that arrives gets its answer. A silence longer than
  ``session_timeout_s`` ends the session; the next one mirrors again until command mode.

Joint order on the wire is A1, A2, E1, A3, A4, A5, A6 = ``lwr_arm_0_joint`` .. ``lwr_arm_6_joint``.
"""

from __future__ import annotations

import logging
import math
import socket
import threading
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt

from mtrc.bridge_settings import FriBridgeSettings
from mtrc.clock import Clock
from mtrc.errors import ConfigError
from mtrc.names import ARM_JOINTS
from mtrc.robot.axes import AxisSpec
from mtrc.robot.bridges.common import Backoff, BridgeBase, BridgeConnectionError
from mtrc.robot.bridges.fri_packets import (
    CMD_DATAGRAM_ID,
    CMD_JNTPOS,
    CMD_SIZE,
    CmdPacket,
    FriHeader,
    FriQuality,
    FriState,
    MsrPacket,
    PacketError,
)
from mtrc.robot.tracking import follow, stopping_distance

__all__ = ["FriBridge", "FriStatus", "JointInterpolator"]

_log = logging.getLogger(__name__)
FloatArray = npt.NDArray[np.float64]

_RECV_TIMEOUT_S: Final = 0.05

_QUALITY = {"bad": FriQuality.BAD, "ok": FriQuality.OK, "perfect": FriQuality.PERFECT}


class JointInterpolator:
    """Joint positions from a stream of targets to every FRI cycle, within the velocity,
    acceleration and position limits.

    The targets (one per target period, the AxisManager's ticks) are queued and played back at
    one per ``target_period``, linearly in between, whatever their arrival jitter: the
    AxisManager's trajectory is reproduced about one target period late, with its own limits.
    Playback starts once ``PREFILL`` targets are queued or the first has waited a target period
    (so it runs about one target period behind the stream and a late target does not stop it),
    and again so after the queue ran empty (meanwhile the reference brakes along its motion at
    ``max_acceleration``, so it never passes where the stream stops); a queue that
    grows beyond ``MAX_QUEUE`` (the two clocks drift, or this thread stalled) drops its oldest
    targets. The commanded position follows that reference like the simulated robot's joints do
    (``mtrc.robot.tracking.follow``): exactly while the reference respects ``max_velocity`` and
    ``max_acceleration``, else as fast as those allow, but never so fast that it could not stop
    where the stream is sure to get to (its last target, plus how far it still goes braking at
    ``max_acceleration``), and never back to a reference that paused but is sure to come past
    it. So dropped targets, stalls and holds during a stop do not turn the joint back.

    Args:
        lower, upper: joint limits [rad].
        max_velocity: per joint [rad/s].
        target_period: the time between two targets [s].
        max_acceleration: per joint [rad/s^2]; None: unbounded (velocity limit only).
    """

    MAX_QUEUE: Final = 4
    PREFILL: Final = 2

    def __init__(
        self,
        lower: FloatArray,
        upper: FloatArray,
        max_velocity: FloatArray,
        target_period: float,
        max_acceleration: FloatArray | None = None,
    ) -> None:
        self.lower, self.upper = lower.astype(np.float64), upper.astype(np.float64)
        self._vmax = max_velocity.astype(np.float64)
        self._amax = (
            np.full(len(lower), 1e12)  # unbounded: any change within one step
            if max_acceleration is None
            else max_acceleration.astype(np.float64)
        )
        self._period = float(target_period)
        self.position: FloatArray = np.zeros(len(lower))
        self.velocity: FloatArray = np.zeros(len(lower))
        self._queue: deque[FloatArray] = deque()
        self._from = self.position.copy()
        self._to = self.position.copy()
        self._reference = self.position.copy()
        self._reference_velocity = np.zeros(len(lower))
        self._phase = self._period
        self._starved = True
        self._waited = 0.0  # [s] a starved queue's first target has waited
        self._last_target: FloatArray | None = None  # None: the stream (re)starts
        self._cycle = self._period  # [s] the last step's dt
        self._sure = self.position.copy()  # [rad] where the stream is sure to get to

    def start(self, position: FloatArray) -> None:
        """Begin at ``position`` [rad] (the robot's commanded position), at rest, and hold."""
        self.position = np.asarray(position, dtype=np.float64).copy()
        self.velocity = np.zeros(len(self.position))
        self._reference = self.position.copy()
        self._last_target = None
        self.hold()

    def hold(self) -> None:
        """Drop the queued targets; come to rest as soon as the acceleration limit allows.

        The stream may go on later where it left off: its last target is kept.
        """
        self._queue.clear()
        unit = self._amax * self._cycle**2
        brake = np.sign(self.velocity) * stopping_distance(
            np.abs(self.velocity) * self._cycle, unit
        )
        self._from = np.clip(self.position + brake, self.lower, self.upper)
        self._to = self._from.copy()
        self._reference = self._from.copy()
        self._reference_velocity = np.zeros(len(self.position))
        self._phase = self._period
        self._starved = True
        self._sure = self._from.copy()

    def retarget(self, target: FloatArray, periods: int = 1) -> None:
        """Queue ``target`` [rad] (clipped into the limits), the next of the stream.

        ``periods``: how many target periods it comes after the previous one (more than 1 when
        the sender dropped some in between).
        """
        target = np.clip(target, self.lower, self.upper)
        self._sure = self._sure_to_reach(target, periods)
        self._last_target = target
        self._queue.append(target)
        while len(self._queue) > self.MAX_QUEUE:
            self._queue.popleft()

    def _sure_to_reach(self, target: FloatArray, periods: int) -> FloatArray:
        """Where a stream that reached ``target`` [rad] ``periods`` periods after its previous
        target gets to at least, braking no harder than ``max_acceleration`` [rad].

        Its last step [rad] is at least the mean step less what braking at full deceleration
        took off it meanwhile; from there it still covers ``stopping_distance``.
        """
        if self._last_target is None:
            return target  # no motion known yet: its first target
        unit = self._amax * self._period**2
        moved = target - self._last_target
        last_step = np.abs(moved) / periods - unit * (periods - 1) / 2.0
        further = stopping_distance(np.maximum(last_step, 0.0), unit)
        return np.clip(target + np.sign(moved) * further, self.lower, self.upper)

    def step(self, dt: float) -> FloatArray:
        """Advance one cycle of ``dt`` [s]; return the position to command [rad].

        Never moves a joint faster than its ``max_velocity`` nor changes its velocity by more
        than ``max_acceleration * dt``; inside the limits it stays inside, and a joint that
        started outside only moves towards them.
        """
        self._cycle = dt
        past_end = self._phase >= self._period  # the last target reached before this step
        self._phase += dt
        self._waited = self._waited + dt if self._starved and self._queue else 0.0
        if self._starved and (
            len(self._queue) >= self.PREFILL or self._waited > self._period + dt / 2
        ):
            self._starved = False
        while self._phase >= self._period and self._queue and not self._starved:
            self._from, self._to = self._to, self._queue.popleft()
            self._phase -= self._period
        if self._phase >= self._period:
            self._phase = self._period
            self._starved = self._starved or not self._queue
        if self._starved and past_end:  # no target due: the reference brakes along its motion
            speed = np.maximum(np.abs(self._reference_velocity) - self._amax * dt, 0.0)
            reference = self._reference + np.sign(self._reference_velocity) * speed * dt
            reference = _not_past(self._sure, self._reference, reference)
            reference = np.clip(reference, self.lower, self.upper)
            self._from = self._to = reference
        else:
            alpha = self._phase / self._period
            reference = self._from + (self._to - self._from) * alpha
        self._reference_velocity = (reference - self._reference) / dt
        reference_velocity = self._reference_velocity
        self._reference = reference
        position, velocity = follow(
            self.position,
            self.velocity,
            reference,
            reference_velocity,
            self._vmax,
            self._amax,
            dt,
            self._sure,
        )
        inside = (self.position >= self.lower) & (self.position <= self.upper)
        clipped = np.clip(position, self.lower, self.upper)
        outside_towards = np.where(
            self.position < self.lower,
            np.minimum(np.maximum(position, self.position), self.upper),
            np.maximum(np.minimum(position, self.position), self.lower),
        )
        new = np.where(inside, clipped, outside_towards)
        self.velocity = np.where(new == position, velocity, (new - self.position) / dt)
        self.position = new
        return self.position.copy()


def _not_past(point: FloatArray, before: FloatArray, after: FloatArray) -> FloatArray:
    """``after`` [rad], the position a move from ``before`` got to, but held at ``point`` where
    the move would cross it (elementwise)."""
    crossed = (before - point) * (after - point) < 0.0
    return np.where(crossed, point, after)


@dataclass(frozen=True)
class FriStatus:
    """What the last measurement said about the interface (for status displays).

    Attributes:
        state: ``FriState`` (OFF, MON, CMD).
        quality: ``FriQuality`` (UNACCEPTABLE, BAD, OK, PERFECT).
        power: the drives' power bits (0: off).
        control: ``FriControl`` of the robot's controller.
        commanding: whether the last reply carried our targets (else it mirrored).
        cycle_s: the FRI cycle the interpolation used [s].
    """

    state: int
    quality: int
    power: int
    control: int
    commanding: bool
    cycle_s: float


class FriBridge(BridgeBase):
    """A ``RobotBackend`` for the LWR 4+ over FRI 1.x (see the module docstring).

    Args:
        specs: the seven arm joints ``lwr_arm_0_joint`` .. ``lwr_arm_6_joint``.
        settings: the ``[fri]`` section.
        clock: the Runtime's clock (stamps, target ages).
        name: the backend's name.
    """

    def __init__(
        self,
        specs: Sequence[AxisSpec],
        settings: FriBridgeSettings,
        clock: Clock,
        name: str = "fri",
    ) -> None:
        super().__init__(name, specs, clock)
        if sorted(self._joints) != sorted(ARM_JOINTS):
            raise ConfigError(
                "the FRI bridge drives the arm only; put the hand on another backend, e.g. "
                '`robot.arm_backend = "fri"` with `robot.hand_backend = "sim"` (or ros1, ros2, '
                f"can), not {len(self._joints)} joints on fri",
                joints=self._joints,
            )
        wire = [self._spec[j] for j in ARM_JOINTS]
        self._cfg = settings
        self._min_quality = _QUALITY[settings.min_quality]
        self._interp = JointInterpolator(
            np.array([s.lower for s in wire]),
            np.array([s.upper for s in wire]),
            np.array([s.max_velocity * settings.velocity_scale for s in wire]),
            settings.target_period_s,
            np.array([s.stop_deceleration for s in wire]),
        )
        self._lock = threading.Lock()
        self._target: FloatArray | None = None
        self._target_stamp = -math.inf
        self._target_seq = 0
        self._passed_seq = 0  # the last target passed to the interpolator
        self._stream: list[tuple[int, FloatArray]] = []  # (seq, target) not yet passed to it
        self._sock: socket.socket | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._seq = 0
        self._last_packet = -math.inf
        self._active = False  # interpolating (command mode, good quality)
        self._held = False  # holding after a stale target
        self.status: FriStatus | None = None
        """The interface's state at the last measurement; None before the first."""
        self.exchanges = 0
        """Measurements answered so far."""

    # ---- hooks -----------------------------------------------------------------------------

    def _open(self) -> None:
        self._sock = self._bind()
        self._stop.clear()
        self._last_packet = -math.inf
        self._thread = threading.Thread(target=self._loop, name=f"{self.name}-udp", daemon=True)
        self._thread.start()

    def _shutdown(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._thread = None
        if self._sock is not None:
            self._sock.close()
        self._sock = None

    def _submit(self, commands: dict[str, float]) -> None:
        with self._lock:
            if self._target is None:
                if len(commands) < len(ARM_JOINTS):
                    return  # a partial first target: nothing to complete it with
                self._target = np.zeros(len(ARM_JOINTS))
            for i, joint in enumerate(ARM_JOINTS):
                if joint in commands:
                    self._target[i] = commands[joint]
            self._target_stamp = self._clock.now()
            self._target_seq += 1
            self._stream.append((self._target_seq, self._target.copy()))
            del self._stream[: -JointInterpolator.MAX_QUEUE]

    # ---- the UDP exchange ------------------------------------------------------------------

    def _bind(self) -> socket.socket:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind((self._cfg.host, self._cfg.port))
        except OSError as error:
            sock.close()
            raise BridgeConnectionError(
                f"cannot bind the FRI port {self._cfg.host}:{self._cfg.port}: {error.strerror}",
                host=self._cfg.host,
                port=self._cfg.port,
            ) from None
        sock.settimeout(_RECV_TIMEOUT_S)
        return sock

    def _loop(self) -> None:
        backoff = Backoff(self._cfg.reconnect_initial_s, self._cfg.reconnect_max_s)
        while not self._stop.is_set():
            sock = self._sock
            if sock is None:
                if self._stop.wait(backoff.next()):
                    return
                try:
                    self._sock = self._bind()
                    backoff.reset()
                except BridgeConnectionError as error:
                    self._report(error.detail)
                continue
            try:
                datagram, address = sock.recvfrom(2048)
            except TimeoutError:
                continue
            except OSError as error:
                self._report(f"FRI socket error ({error}); binding again")
                sock.close()
                self._sock = None
                continue
            if self._cfg.robot_host is not None and address[0] != self._cfg.robot_host:
                continue
            try:
                msr = MsrPacket.decode(datagram)
            except PacketError as error:
                _log.debug("FRI: ignored a datagram from %s: %s", address, error)
                continue
            reply = self._answer(msr)
            try:
                sock.sendto(reply.encode(), address)
            except OSError as error:
                self._report(f"FRI reply to {address[0]} failed: {error}")

    def _answer(self, msr: MsrPacket) -> CmdPacket:
        """The command for one measurement; also queues its joint state."""
        now = self._clock.now()
        if now - self._last_packet > self._cfg.session_timeout_s:
            self._new_session()
        cycle = self._cycle(msr, now)
        self._last_packet = now
        mirror = np.array(msr.cmd_jnt_pos) + np.array(msr.cmd_jnt_pos_fri_offset)
        good = msr.quality >= self._min_quality
        commanding = good and msr.state == FriState.CMD and msr.power != 0
        if good:
            self._inbox.put(dict(zip(ARM_JOINTS, msr.msr_jnt_pos, strict=True)))
        else:
            with self._lock:
                self._target = None  # never resume an old target after a bad spell
        if commanding:
            out = self._interpolate(mirror, now, cycle)
            self._report(None)
        else:
            self._active = False
            out = mirror
            self._report(self._why_mirroring(msr, good))
        self.status = FriStatus(
            msr.state, msr.quality, msr.power, msr.control, commanding, float(cycle)
        )
        header = FriHeader(self._seq, msr.header.send_seq, CMD_SIZE, CMD_DATAGRAM_ID)
        self._seq = (self._seq + 1) & 0xFFFF
        self.exchanges += 1
        jnt_pos = _float32_inside(out, self._interp.lower, self._interp.upper)
        return CmdPacket(header=header, cmd_flags=CMD_JNTPOS, jnt_pos=jnt_pos)

    def _interpolate(self, mirror: FloatArray, now: float, cycle: float) -> FloatArray:
        if not self._active:
            self._interp.start(mirror)
            self._active = True
        with self._lock:
            target, stamp = self._target, self._target_stamp
            stream, self._stream = self._stream, []
        if target is None or now - stamp > self._cfg.target_timeout_s:
            if not self._held:
                self._interp.hold()
                self._held = True
        else:
            self._held = False
            for seq, each in stream:
                self._interp.retarget(each, max(seq - self._passed_seq, 1))
                self._passed_seq = seq
        return self._interp.step(cycle)

    def _new_session(self) -> None:
        self._active = False
        with self._lock:
            self._target = None

    def _cycle(self, msr: MsrPacket, now: float) -> float:
        if self._cfg.cycle_s is not None:
            return self._cfg.cycle_s
        if msr.desired_cmd_sample_time > 0.0:
            return float(msr.desired_cmd_sample_time)
        return min(max(now - self._last_packet, 0.001), 0.1)

    def _why_mirroring(self, msr: MsrPacket, good: bool) -> str | None:
        if not good:
            return (
                f"FRI connection quality {_name(FriQuality, msr.quality)} is below "
                f"{self._min_quality.name}: holding the arm, joint states withheld"
            )
        if msr.power == 0:
            return "the LWR's drives are off: mirroring its position"
        return None  # monitor mode is the normal start, not a problem


def _name(kind: type[FriQuality], value: int) -> str:
    try:
        return kind(value).name
    except ValueError:
        return str(value)


def _float32_inside(values: FloatArray, lower: FloatArray, upper: FloatArray) -> tuple[float, ...]:
    """``values`` as float32 numbers; a value inside ``[lower, upper]`` stays inside (float32
    rounding to nearest could put a position at a limit just past it)."""
    f32 = values.astype(np.float32)
    wide = f32.astype(np.float64)
    f32 = np.where((values <= upper) & (wide > upper), np.nextafter(f32, np.float32(-np.inf)), f32)
    f32 = np.where((values >= lower) & (wide < lower), np.nextafter(f32, np.float32(np.inf)), f32)
    return tuple(float(v) for v in f32)
