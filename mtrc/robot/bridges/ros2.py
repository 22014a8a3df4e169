"""``Ros2Bridge``: the TAMS topics (``ros_goals``) over plain DDS with cyclonedds, no ROS install.

ROS 2 names on DDS: topic ``/hand/joint_goals`` is DDS topic ``rt/hand/joint_goals``, type
``sensor_msgs/msg/JointState`` is ``sensor_msgs::msg::dds_::JointState_`` (``ros2_types``). QoS
is rclpy's default profile: reliable (100 ms max blocking), keep-last 10, volatile; a
best-effort publisher (e.g. one using the sensor-data profile) would not match these readers.

Configuration (``[ros2]``): ``domain_id`` (``ROS_DOMAIN_ID``), ``cyclonedds_config`` (XML or a
``file://`` URL, e.g. one that keeps DDS on loopback; None: ``CYCLONEDDS_URI`` or Cyclone's
defaults), the topics and joint names. Reconnection is DDS discovery: a robot that restarts is
found again by Cyclone on its own, so there is nothing to redo here; ``connect`` fails only if
the participant cannot be created.

Receiving needs no thread of ours: Cyclone's threads keep each reader's history (keep-last 10),
and ``poll`` takes what is there without blocking (at most ``_TAKE`` samples per topic), stamped
with the poll's ``now``. ``send`` writes at once; with keep-last history a write never waits.

Unverified: interop with a live rclpy node (Jazzy adds a type hash to USER_DATA, which plain DDS
writers lack), see bridges.md 1a.
"""

from __future__ import annotations

import importlib
import threading
import time
from collections.abc import Sequence
from types import ModuleType
from typing import TYPE_CHECKING, Any

from mtrc.bridge_settings import Ros2BridgeSettings
from mtrc.clock import Clock
from mtrc.errors import ConfigError
from mtrc.robot.axes import AxisSpec
from mtrc.robot.backend import JointSample
from mtrc.robot.bridges.common import (
    BRIDGES_EXTRA,
    BridgeBase,
    BridgeConnectionError,
    require_module,
)
from mtrc.robot.bridges.ros_goals import RosGoals

if TYPE_CHECKING:
    from cyclonedds.domain import Domain, DomainParticipant
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader

__all__ = ["Ros2Bridge", "dds_topic", "rclpy_default_qos"]

_TAKE = 64


def dds_topic(ros_topic: str) -> str:
    """The DDS topic name of a ROS 2 topic: ``/a/b`` -> ``rt/a/b``."""
    return "rt" + ros_topic


def rclpy_default_qos() -> Any:
    """rclpy's default QoS profile: reliable, keep-last 10, volatile (a cyclonedds ``Qos``)."""
    from cyclonedds.core import Policy
    from cyclonedds.qos import Qos
    from cyclonedds.util import duration

    return Qos(
        Policy.Reliability.Reliable(duration(milliseconds=100)),
        Policy.History.KeepLast(10),
        Policy.Durability.Volatile,
    )


class _Domains:
    """Configured Cyclone domains of this process, shared by the bridges on the same id (a
    domain can be created once per process, and deleting it deletes its participants)."""

    _lock = threading.Lock()
    _held: dict[int, tuple[Domain, int, str]] = {}  # noqa: RUF012 (process-wide on purpose)

    @classmethod
    def acquire(cls, domain_id: int, config: str) -> None:
        from cyclonedds.domain import Domain

        with cls._lock:
            held = cls._held.get(domain_id)
            if held is None:
                cls._held[domain_id] = (Domain(domain_id, config), 1, config)
            elif held[2] != config:
                raise ConfigError(
                    f"DDS domain {domain_id} is already configured differently in this process",
                    domain_id=domain_id,
                )
            else:
                cls._held[domain_id] = (held[0], held[1] + 1, config)

    @classmethod
    def release(cls, domain_id: int) -> None:
        with cls._lock:
            domain, count, config = cls._held[domain_id]
            if count > 1:
                cls._held[domain_id] = (domain, count - 1, config)
            else:
                del cls._held[domain_id]  # the last reference: Cyclone deletes the domain


class Ros2Bridge(BridgeBase):
    """A ``RobotBackend`` on ROS 2 topics over DDS (see the module docstring).

    Args:
        specs: the joints it drives: all seven arm joints, hand joints, or both.
        settings: the ``[ros2]`` section.
        clock: the Runtime's clock.
        name: the backend's name.
    """

    def __init__(
        self,
        specs: Sequence[AxisSpec],
        settings: Ros2BridgeSettings,
        clock: Clock,
        name: str = "ros2",
    ) -> None:
        super().__init__(name, specs, clock)
        require_module("cyclonedds", "ros2", f"{BRIDGES_EXTRA} (cyclonedds)")
        self._types: ModuleType = importlib.import_module("mtrc.robot.bridges.ros2_types")
        self._cfg = settings
        self._goals = RosGoals(self._specs, settings)
        self._participant: DomainParticipant | None = None
        self._readers: list[DataReader[Any]] = []
        self._hand_writer: DataWriter[Any] | None = None
        self._arm_writer: DataWriter[Any] | None = None
        self._leased = False

    # ---- hooks -----------------------------------------------------------------------------

    def _open(self) -> None:
        from cyclonedds.core import DDSException
        from cyclonedds.domain import DomainParticipant
        from cyclonedds.pub import DataWriter
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        cfg, t = self._cfg, self._types
        qos = rclpy_default_qos()
        try:
            if cfg.cyclonedds_config is not None:
                _Domains.acquire(cfg.domain_id, cfg.cyclonedds_config)
                self._leased = True
            dp = DomainParticipant(cfg.domain_id, qos=None)
            self._participant = dp
            for ros_topic in cfg.state_topics:
                topic = Topic(dp, dds_topic(ros_topic), t.JointState_, qos=qos)
                self._readers.append(DataReader(dp, topic, qos=qos))
            if self._goals.hand:
                topic = Topic(dp, dds_topic(cfg.hand_goal_topic), t.JointState_, qos=qos)
                self._hand_writer = DataWriter(dp, topic, qos=qos)
            if self._goals.has_arm:
                arm_type = t.RMLPositionInputParameters_
                topic = Topic(dp, dds_topic(cfg.arm_goal_topic), arm_type, qos=qos)
                self._arm_writer = DataWriter(dp, topic, qos=qos)
        except DDSException as error:
            self._shutdown()
            raise BridgeConnectionError(
                f"cannot join DDS domain {cfg.domain_id}: {error}", domain_id=cfg.domain_id
            ) from None
        self._goals.reset()

    def _shutdown(self) -> None:
        # Dropping the last references deletes the entities (children before the participant).
        self._readers = []
        self._hand_writer = self._arm_writer = None
        self._participant = None
        if self._leased:
            _Domains.release(self._cfg.domain_id)
            self._leased = False

    def _submit(self, commands: dict[str, float]) -> None:
        t = self._types
        header = t.Header_(stamp=t.stamp_now(time.time()))
        hand = self._goals.hand_goal(commands)
        if hand is not None and self._hand_writer is not None:
            message = t.JointState_(
                header=header, name=list(hand.names), position=list(hand.positions)
            )
            self._hand_writer.write(message)
        arm = self._goals.arm_goal(commands)
        if arm is not None and self._arm_writer is not None:
            self._arm_writer.write(
                t.RMLPositionInputParameters_(
                    header=header,
                    target_position_vector=list(arm.target_position),
                    target_velocity_vector=list(arm.target_velocity),
                    max_acceleration_vector=list(arm.max_acceleration),
                    max_velocity_vector=list(arm.max_velocity),
                )
            )

    def _collect(self, now: float) -> list[JointSample]:
        samples: list[JointSample] = []
        for reader in self._readers:
            for message in reader.take(N=_TAKE):
                if not isinstance(message, self._types.JointState_):
                    continue  # an InvalidSample: a writer went away
                positions = self._goals.positions(message.name, message.position)
                if positions:
                    samples.append(JointSample(stamp=now, positions=positions))
        return samples
