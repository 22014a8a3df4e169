"""``CanBridge``: joint positions over CAN, laid out by a DBC file (python-can + cantools).

**The Shadow C5 hand's native CAN protocol is not public** (bridges.md 4): Shadow's CAN driver
links against an unpublished library. This bridge therefore speaks whatever a lab's DBC file
describes, as long as it has one signal per joint and direction:

- ``<joint>_cmd`` (``can.command_signal``): the commanded position [rad after scaling], PC to
  robot. Every frame carrying command signals must carry only this bridge's joint commands; it is
  sent when each of its joints has a command (the AxisManager commands all joints every tick).
  Joints without a command signal are measured only.
- ``<joint>_pos`` (``can.state_signal``): the measured position [rad after scaling], robot to PC.
  Every joint needs one. Each received frame gives one ``JointSample`` of the joints it carries.

``<joint>`` is the wire name (``can.hand_prefix``, ``can.joint_names``). Frame ids, packing and
scaling are free. ``shadow_hand_example.dbc`` beside this module is such a file for the 24 hand
joints (4 per frame, 0.1 mrad resolution): an example to copy, not the hand's protocol.

Threads: one receives (and reopens the bus with backoff after a bus error), one sends the newest
commands; ``send`` and ``poll`` only touch a slot and the inbox.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mtrc.bridge_settings import CanBridgeSettings
from mtrc.clock import Clock
from mtrc.errors import ConfigError
from mtrc.robot.axes import AxisSpec
from mtrc.robot.bridges.common import (
    BRIDGES_EXTRA,
    Backoff,
    BridgeBase,
    BridgeConnectionError,
    JointNames,
    require_module,
)

if TYPE_CHECKING:
    import can as can_module
    from cantools.database.can import Database, Message

__all__ = ["EXAMPLE_DBC", "CanBridge", "CanLayout"]

_log = logging.getLogger(__name__)

EXAMPLE_DBC = Path(__file__).with_name("shadow_hand_example.dbc")
"""An example DBC for the hand's 24 joints (not Shadow's protocol, which is not public)."""

_RX_TIMEOUT_S = 0.05
_TX_TIMEOUT_S = 0.01


@dataclass(frozen=True)
class _Frame:
    message: Message
    signals: dict[str, str]  # signal name -> mtrc joint


@dataclass(frozen=True)
class CanLayout:
    """Which DBC frames carry which joints' commands and measurements.

    Attributes:
        commands: frame id -> the command frame and its signals' joints.
        states: frame id -> the measurement frame and its signals' joints.
    """

    commands: dict[int, _Frame]
    states: dict[int, _Frame]

    @classmethod
    def from_database(
        cls, db: Database, specs: Sequence[AxisSpec], names: JointNames, cfg: CanBridgeSettings
    ) -> CanLayout:
        """Find every joint's signals; ConfigError for a joint without a measurement signal or a
        command frame that carries foreign signals."""
        cmd_sig = {cfg.command_signal.format(joint=names.wire(s.name)): s.name for s in specs}
        pos_sig = {cfg.state_signal.format(joint=names.wire(s.name)): s.name for s in specs}
        commands: dict[int, _Frame] = {}
        states: dict[int, _Frame] = {}
        for message in db.messages:
            sig_names = [sig.name for sig in message.signals]
            if ours := {n: cmd_sig[n] for n in sig_names if n in cmd_sig}:
                foreign = [n for n in sig_names if n not in cmd_sig]
                if foreign:
                    raise ConfigError(
                        f"DBC frame {message.name} carries commands of this bridge's joints and "
                        f"also signals {foreign} it cannot fill; give each its own frame",
                        frame=message.name,
                    )
                commands[message.frame_id] = _Frame(message, ours)
            if ours := {n: pos_sig[n] for n in sig_names if n in pos_sig}:
                states[message.frame_id] = _Frame(message, ours)
        measured = {j for f in states.values() for j in f.signals.values()}
        missing = [s.name for s in specs if s.name not in measured]
        if missing:
            raise ConfigError(
                f"the DBC file has no measurement signal for joints {missing} (expected signals "
                f"named like {cfg.state_signal!r})",
                joints=missing,
            )
        commanded = {j for f in commands.values() for j in f.signals.values()}
        if unused := [s.name for s in specs if s.name not in commanded]:
            _log.info("CAN: joints %s have no command signal; they are measured only", unused)
        return cls(commands=commands, states=states)


class CanBridge(BridgeBase):
    """A ``RobotBackend`` on a CAN bus (see the module docstring).

    Args:
        specs: the joints it drives (usually the hand's).
        settings: the ``[can]`` section; ``dbc`` is required.
        clock: the Runtime's clock (stamps).
        name: the backend's name.
    """

    def __init__(
        self,
        specs: Sequence[AxisSpec],
        settings: CanBridgeSettings,
        clock: Clock,
        name: str = "can",
    ) -> None:
        super().__init__(name, specs, clock)
        self._can: Any = require_module("can", "can", f"{BRIDGES_EXTRA} (python-can)")
        cantools: Any = require_module("cantools", "can", f"{BRIDGES_EXTRA} (cantools)")
        if settings.dbc is None:
            raise ConfigError(
                "can.dbc is not set: the Shadow C5 hand's native CAN protocol is not public, so "
                f"give your lab's DBC file (see {EXAMPLE_DBC.name} for the layout)"
            )
        try:
            db = cantools.database.load_file(str(settings.dbc))
        except (OSError, ValueError) as error:  # cantools' parse errors are ValueErrors
            raise ConfigError(f"cannot read DBC file {settings.dbc}: {error}") from None
        if not isinstance(db, cantools.database.can.Database):
            raise ConfigError(f"{settings.dbc} is not a CAN database (DBC, KCD, SYM, ARXML)")
        self._settings = settings
        self._names = JointNames(specs, settings)
        self.layout = CanLayout.from_database(db, self._specs, self._names, settings)
        self._bus: can_module.BusABC | None = None
        self._lock = threading.Lock()
        self._command: dict[str, float] = {}
        self._fresh = False
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []

    # ---- hooks -----------------------------------------------------------------------------

    def _open(self) -> None:
        try:
            self._bus = self._open_bus()
        except Exception as error:
            raise BridgeConnectionError(
                f"cannot open CAN bus {self._settings.interface}:{self._settings.channel}: {error}",
                interface=self._settings.interface,
                channel=self._settings.channel,
            ) from None
        self._stop.clear()
        with self._lock:
            self._command.clear()
            self._fresh = False
        self._threads = [
            threading.Thread(target=self._receive_loop, name=f"{self.name}-rx", daemon=True),
            threading.Thread(target=self._send_loop, name=f"{self.name}-tx", daemon=True),
        ]
        for thread in self._threads:
            thread.start()

    def _shutdown(self) -> None:
        self._stop.set()
        self._wake.set()
        for thread in self._threads:
            thread.join(timeout=2.0)
        self._threads = []
        with self._lock:
            bus, self._bus = self._bus, None
        if bus is not None:
            bus.shutdown()

    def _submit(self, commands: dict[str, float]) -> None:
        with self._lock:
            self._command.update(commands)
            self._fresh = True
        self._wake.set()

    # ---- threads ---------------------------------------------------------------------------

    def _open_bus(self) -> can_module.BusABC:
        cfg = self._settings
        options: dict[str, Any] = dict(cfg.bus_options)
        if cfg.bitrate is not None:
            options["bitrate"] = cfg.bitrate
        bus: can_module.BusABC = self._can.Bus(
            interface=cfg.interface, channel=cfg.channel, **options
        )
        return bus

    def _drop_bus(self, bus: can_module.BusABC, error: Exception) -> None:
        with self._lock:
            if self._bus is not bus:
                return
            self._bus = None
        self._report(f"CAN bus error ({error}); reopening")
        try:
            bus.shutdown()
        except Exception:  # a broken bus may fail to close too
            _log.debug("closing a failed CAN bus failed", exc_info=True)

    def _receive_loop(self) -> None:
        backoff = Backoff(self._settings.reconnect_initial_s, self._settings.reconnect_max_s)
        while not self._stop.is_set():
            bus = self._bus
            if bus is None:
                if self._stop.wait(backoff.next()):
                    return
                try:
                    reopened = self._open_bus()
                except Exception as error:
                    self._report(f"cannot reopen the CAN bus: {error}")
                    continue
                with self._lock:
                    self._bus = reopened
                backoff.reset()
                self._report(None)
                continue
            try:
                frame = bus.recv(timeout=_RX_TIMEOUT_S)
            except (self._can.CanError, OSError) as error:
                self._drop_bus(bus, error)
                continue
            if frame is not None:
                self._handle(frame)

    def _handle(self, frame: can_module.Message) -> None:
        known = self.layout.states.get(frame.arbitration_id)
        if known is None or frame.is_remote_frame or frame.is_error_frame:
            return
        try:
            decoded = known.message.decode(bytes(frame.data), decode_choices=False)
        except Exception as error:  # a malformed frame must not stop the receiver
            _log.debug("CAN: undecodable frame %s: %s", frame, error)
            return
        assert isinstance(decoded, dict)
        positions = {
            joint: float(value)
            for sig, joint in known.signals.items()
            if isinstance(value := decoded.get(sig), int | float)
        }
        self._inbox.put(positions)

    def _send_loop(self) -> None:
        while not self._stop.is_set():
            self._wake.wait(timeout=0.1)
            self._wake.clear()
            with self._lock:
                if not self._fresh:
                    continue
                command = dict(self._command)
                self._fresh = False
                bus = self._bus
            if bus is None:
                continue  # dropped: the AxisManager stops anyway when the states stop
            for frame in self._encode(command):
                try:
                    bus.send(frame, timeout=_TX_TIMEOUT_S)
                except (self._can.CanError, OSError) as error:
                    self._drop_bus(bus, error)
                    break

    def _encode(self, command: dict[str, float]) -> list[can_module.Message]:
        frames = []
        for frame_id, known in self.layout.commands.items():
            if not all(joint in command for joint in known.signals.values()):
                continue
            values = {}
            for sig in known.message.signals:
                value = command[known.signals[sig.name]]
                if sig.minimum is not None:
                    value = max(value, float(sig.minimum))
                if sig.maximum is not None:
                    value = min(value, float(sig.maximum))
                values[sig.name] = value
            data = known.message.encode(values, scaling=True)
            frames.append(
                self._can.Message(
                    arbitration_id=frame_id,
                    data=data,
                    is_extended_id=known.message.is_extended_frame,
                    is_fd=known.message.is_fd,
                )
            )
        return frames
