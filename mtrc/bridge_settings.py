"""Configuration of the bridges: one pydantic model per bridge, for the TOML sections ``[ros1]``,
``[ros2]``, ``[fri]`` and ``[can]``.

This module imports only pydantic, so ``mtrc.config`` can include the models without pulling in
any middleware or robot code (docs/architecture.md "Dependency rules": ``touch`` reads the
configuration and must not reach ``robot``). Every model is immutable and rejects unknown keys,
like the other sections.

Joint names: mtrc's are docs/protocol.md's (``lwr_arm_0_joint``, unprefixed ``FFJ3``). A bridge
maps them to the robot's names with ``arm_prefix``/``hand_prefix`` (e.g. Shadow's ``rh_``) and,
overriding both, ``joint_names`` (mtrc name -> robot name). Incoming names are mapped back the
same way; names that map to none of the bridge's joints are ignored.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

__all__ = [
    "ARM_DEFAULT_ACCELERATION",
    "BRIDGE_SETTINGS",
    "BridgeSettings",
    "CanBridgeSettings",
    "FriBridgeSettings",
    "NamedBridgeSettings",
    "Ros1BridgeSettings",
    "Ros2BridgeSettings",
    "RosTopics",
    "Vector7",
]

Vector7 = tuple[float, float, float, float, float, float, float]
"""One value per arm joint, 0..6."""

ARM_DEFAULT_ACCELERATION: Vector7 = (0.3, 0.3, 0.5, 0.5, 0.5, 0.5, 0.5)
"""The LWR's acceleration limits in TAMS ``ros_fri.launch`` [rad/s^2], joints 0..6."""

STATE_TOPICS: tuple[str, ...] = ("/joint_states", "/lwr/joint_states", "/hand/joint_states")


class BridgeSettings(BaseModel):
    """What every bridge has: how it reconnects after losing its peer."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    reconnect_initial_s: float = Field(0.1, gt=0.0, le=10.0)
    """First wait before a reconnection attempt [s]; doubled after each failure."""
    reconnect_max_s: float = Field(5.0, gt=0.0, le=60.0)
    """Longest wait between reconnection attempts [s]."""


class NamedBridgeSettings(BridgeSettings):
    """A bridge that carries joint names on the wire."""

    arm_prefix: str = ""
    """Prepended to the arm's joint names on the wire."""
    hand_prefix: str = ""
    """Prepended to the hand's joint names on the wire, e.g. ``"rh_"`` for Shadow's stack."""
    joint_names: dict[str, str] = Field(default_factory=dict)
    """mtrc joint name -> name on the wire; beats the prefixes."""


class RosTopics(NamedBridgeSettings):
    """The ROS topics of the TAMS setup (bridges.md 0), shared by ROS 1 and ROS 2."""

    state_topics: tuple[str, ...] = STATE_TOPICS
    """``sensor_msgs/JointState`` topics to subscribe; each message may carry any joints."""
    hand_goal_topic: str = "/hand/joint_goals"
    """Hand targets are published here as ``sensor_msgs/JointState`` (positions [rad])."""
    arm_goal_topic: str = "/lwr/jointPositionGoal"
    """Arm targets go here as ``ros_fri_msgs/RMLPositionInputParameters`` (7 entries each)."""
    arm_max_acceleration: Vector7 | None = None
    """``MaxAccelerationVector`` of every arm goal [rad/s^2], joints 0..6; None: each arm axis's
    stop deceleration, the most the AxisManager commands (a braking stop), so that the arm
    node's Reflexxes can follow a stop without overshooting it. ``ARM_DEFAULT_ACCELERATION``
    (ros_fri.launch) is the motion limit below it."""
    arm_max_velocity: Vector7 | None = None
    """``MaxVelocityVector`` [rad/s]; None: each arm axis's ``max_velocity``."""

    @field_validator("state_topics", "hand_goal_topic", "arm_goal_topic")
    @classmethod
    def _absolute(cls, value: str | tuple[str, ...]) -> str | tuple[str, ...]:
        for topic in (value,) if isinstance(value, str) else value:
            if not topic.startswith("/") or topic.endswith("/") or " " in topic:
                raise ValueError(f"a topic must be an absolute ROS name like /ns/name: {topic!r}")
        return value

    @field_validator("arm_max_acceleration", "arm_max_velocity")
    @classmethod
    def _positive(cls, value: tuple[float, ...] | None) -> tuple[float, ...] | None:
        if value is not None and not all(v > 0.0 for v in value):
            raise ValueError("every entry must be > 0")
        return value


class Ros1BridgeSettings(RosTopics):
    """``[ros1]``: a rospy node (Debian's python3-rospy)."""

    master_uri: str | None = None
    """``ROS_MASTER_URI``, e.g. ``http://127.0.0.1:11311``; None: the environment's."""
    ip: str | None = None
    """``ROS_IP`` the node advertises (and binds to, if it is a loopback address); None: the
    environment's ``ROS_IP``/``ROS_HOSTNAME``."""
    node_name: str = Field("mtrc", pattern=r"^[A-Za-z][A-Za-z0-9_]*$")
    """The ROS node's name (one node per process, shared by all ROS 1 backends)."""
    connect_timeout_s: float = Field(3.0, gt=0.0, le=60.0)
    """How long ``connect`` waits for the master [s] before it reports it unreachable."""


class Ros2BridgeSettings(RosTopics):
    """``[ros2]``: plain DDS with cyclonedds, on the names ROS 2 uses (``rt/...``)."""

    domain_id: int = Field(0, ge=0, le=232)
    """The DDS domain (``ROS_DOMAIN_ID``)."""
    cyclonedds_config: str | None = None
    """Cyclone DDS configuration: an XML string or a ``file://`` URL; None: ``CYCLONEDDS_URI``
    or Cyclone's defaults."""


class FriBridgeSettings(BridgeSettings):
    """``[fri]``: the KUKA FRI 1.x UDP joint-position client for the LWR 4+ (arm only)."""

    host: str = "0.0.0.0"
    """Address to bind (the KRC sends its measurement packets to this PC)."""
    port: int = Field(49938, ge=1, le=65535)
    """UDP port to bind (``FRI_DEFAULT_SERVER_PORT``)."""
    robot_host: str | None = None
    """Accept packets only from this address (e.g. ``192.168.0.1``); None: from anyone."""
    cycle_s: float | None = Field(None, gt=0.0, le=1.0)
    """The FRI cycle [s]; None: the robot's ``desiredCmdSampleTime`` from each packet."""
    target_period_s: float = Field(0.01, gt=0.0, le=1.0)
    """Period of the targets from the AxisManager [s] (1 / ``axes.rate_hz``): each new target
    is interpolated over this time."""
    target_timeout_s: float = Field(0.1, gt=0.0, le=10.0)
    """A target older than this [s] is dropped and the arm holds still."""
    min_quality: Literal["bad", "ok", "perfect"] = "ok"
    """Below this connection quality the bridge stops commanding and withholds joint states."""
    velocity_scale: float = Field(1.0, gt=0.0, le=1.0)
    """The interpolation moves each joint at most ``max_velocity * velocity_scale``."""
    session_timeout_s: float = Field(0.5, gt=0.0, le=60.0)
    """No packet for this long [s] ends a session: the next one starts by mirroring again."""


class CanBridgeSettings(NamedBridgeSettings):
    """``[can]``: per-joint positions over CAN, laid out by a DBC file (python-can, cantools).

    The Shadow C5 hand's native CAN protocol is not public: a lab supplies its own DBC file.
    ``mtrc/robot/bridges/shadow_hand_example.dbc`` shows the layout the bridge expects.
    """

    interface: str = "socketcan"
    """python-can interface, e.g. ``socketcan``, ``pcan``, ``virtual`` (tests)."""
    channel: str = "can0"
    """python-can channel, e.g. ``can0``."""
    bitrate: int | None = Field(None, gt=0)
    """Bus bitrate [bit/s] for interfaces that set it; None: the interface's."""
    dbc: Path | None = None
    """The DBC file describing the command and measurement frames (required)."""
    command_signal: str = "{joint}_cmd"
    """Signal carrying a joint's commanded position [rad]; ``{joint}`` is the wire name."""
    state_signal: str = "{joint}_pos"
    """Signal carrying a joint's measured position [rad]; ``{joint}`` is the wire name."""
    bus_options: dict[str, str | int | float | bool] = Field(default_factory=dict)
    """Further keyword arguments for ``can.Bus``."""

    @field_validator("command_signal", "state_signal")
    @classmethod
    def _has_joint(cls, value: str) -> str:
        if "{joint}" not in value:
            raise ValueError(f"the signal name pattern must contain {{joint}}: {value!r}")
        return value


BRIDGE_SETTINGS: dict[str, type[BridgeSettings]] = {
    "ros1": Ros1BridgeSettings,
    "ros2": Ros2BridgeSettings,
    "fri": FriBridgeSettings,
    "can": CanBridgeSettings,
}
"""Backend name -> its settings model (the TOML section of the same name)."""
