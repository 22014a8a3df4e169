"""``Ros1Bridge``: the TAMS topics (``ros_goals``) through Debian's rospy (``ros1_msgs``).

Subscribes ``sensor_msgs/JointState`` on ``state_topics`` (default ``/joint_states``,
``/lwr/joint_states``, ``/hand/joint_states``), publishes hand goals as ``sensor_msgs/JointState``
on ``/hand/joint_goals`` and arm goals as ``ros_fri_msgs/RMLPositionInputParameters`` on
``/lwr/jointPositionGoal``. Publishers use ``queue_size=1``: rospy sends from its own thread and
a newer goal replaces an unsent one, so ``send`` never blocks; subscriber callbacks (rospy
threads) only put samples into the inbox.

**One node per process.** rospy allows ``init_node`` once per process, so every ROS 1 backend of
a process shares the node ``ros1.node_name`` (and its master); ``close`` unregisters the
bridge's topics but the node stays until the process ends. ``connect`` sets ``ROS_MASTER_URI``
and ``ROS_IP`` in the process environment from ``ros1.master_uri``/``ros1.ip`` when given (rospy
reads only the environment), and points ``ROS_PYTHON_LOG_CONFIG_FILE`` at ``ros1_logging.yaml``
unless it is set, so that rospy does not take over the root logger. Signals stay mtrc's
(``disable_signals``), ROS time is wall time (``disable_rostime``), and there is no ``/rosout``.

**Reconnection.** rospy reconnects to publishers by itself, but a restarted master no longer
knows our node. A watchdog thread asks the master every second whether it knows the node; if
it does not, it registers the topics again; while the master is unreachable it retries with
backoff (``reconnect_initial_s`` doubling to ``reconnect_max_s``). ``connect`` fails with
``BridgeConnectionError`` if the master does not answer within ``connect_timeout_s``.
"""

from __future__ import annotations

import contextlib
import http.client
import os
import threading
import time
import xmlrpc.client
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Final

from mtrc.bridge_settings import Ros1BridgeSettings
from mtrc.clock import Clock
from mtrc.errors import ConfigError
from mtrc.robot.axes import AxisSpec
from mtrc.robot.bridges.common import Backoff, BridgeBase, BridgeConnectionError
from mtrc.robot.bridges.ros1_msgs import RosModules, import_ros, rml_message_class
from mtrc.robot.bridges.ros_goals import RosGoals

__all__ = ["LOGGING_CONFIG", "Ros1Bridge", "master_knows"]

LOGGING_CONFIG: Final = Path(__file__).with_name("ros1_logging.yaml")
_WATCH_PERIOD_S: Final = 1.0
_NODE_LOCK = threading.Lock()  # rospy's node is process-wide; so is its initialisation


class _TimeoutTransport(xmlrpc.client.Transport):
    def __init__(self, timeout: float) -> None:
        super().__init__()
        self._timeout = timeout

    def make_connection(self, host: Any) -> http.client.HTTPConnection:
        connection = super().make_connection(host)
        connection.timeout = self._timeout
        return connection


def master_knows(master_uri: str, node: str, timeout: float) -> bool | None:
    """Ask the master whether it knows ``node``: True/False, or None if it does not answer."""
    proxy = xmlrpc.client.ServerProxy(master_uri, transport=_TimeoutTransport(timeout))
    try:
        answer: Any = proxy.lookupNode("/mtrc_watchdog", node)
    except (OSError, xmlrpc.client.Error, http.client.HTTPException):
        return None
    return bool(answer[0] == 1)


class Ros1Bridge(BridgeBase):
    """A ``RobotBackend`` on ROS 1 topics (see the module docstring).

    Args:
        specs: the joints it drives: all seven arm joints, hand joints, or both.
        settings: the ``[ros1]`` section.
        clock: the Runtime's clock (stamps).
        name: the backend's name.
    """

    def __init__(
        self,
        specs: Sequence[AxisSpec],
        settings: Ros1BridgeSettings,
        clock: Clock,
        name: str = "ros1",
    ) -> None:
        super().__init__(name, specs, clock)
        self._ros: RosModules = import_ros()
        self._rml = rml_message_class(self._ros)
        self._cfg = settings
        self._goals = RosGoals(self._specs, settings)
        self._lock = threading.Lock()
        self._subscribers: list[Any] = []
        self._hand_pub: Any = None
        self._arm_pub: Any = None
        self._master_uri = ""
        self._stop = threading.Event()
        self._watchdog: threading.Thread | None = None

    # ---- hooks -----------------------------------------------------------------------------

    def _open(self) -> None:
        cfg = self._cfg
        uri = cfg.master_uri or os.environ.get("ROS_MASTER_URI")
        if not uri:
            raise ConfigError(
                "set ros1.master_uri (or ROS_MASTER_URI), e.g. http://127.0.0.1:11311"
            )
        if master_knows(uri, "/" + cfg.node_name, cfg.connect_timeout_s) is None:
            raise BridgeConnectionError(
                f"the ROS master at {uri} does not answer; start roscore or fix ros1.master_uri",
                master_uri=uri,
            )
        self._init_node(uri)
        self._master_uri = uri
        with self._lock:
            self._register()
        self._stop.clear()
        self._watchdog = threading.Thread(
            target=self._watch, name=f"{self.name}-watch", daemon=True
        )
        self._watchdog.start()

    def _shutdown(self) -> None:
        self._stop.set()
        if self._watchdog is not None:
            self._watchdog.join(timeout=5.0)
        self._watchdog = None
        with self._lock:
            self._unregister()

    def _submit(self, commands: dict[str, float]) -> None:
        rospy, sensor_msgs = self._ros.rospy, self._ros.sensor_msgs
        stamp = rospy.Time.from_sec(time.time())
        hand = self._goals.hand_goal(commands)
        arm = self._goals.arm_goal(commands)
        if not self._lock.acquire(blocking=False):
            return  # the watchdog is registering the topics again: the next tick sends
        try:
            hand_pub, arm_pub = self._hand_pub, self._arm_pub
        finally:
            self._lock.release()
        messages = []
        if hand is not None and hand_pub is not None:
            message = sensor_msgs.JointState(name=list(hand.names), position=list(hand.positions))
            message.header.stamp = stamp
            messages.append((hand_pub, message))
        if arm is not None and arm_pub is not None:
            goal = self._rml(
                TargetPositionVector=list(arm.target_position),
                TargetVelocityVector=list(arm.target_velocity),
                MaxAccelerationVector=list(arm.max_acceleration),
                MaxVelocityVector=list(arm.max_velocity),
            )
            goal.header.stamp = stamp
            messages.append((arm_pub, goal))
        for publisher, message in messages:
            with contextlib.suppress(rospy.ROSException):  # unregistered by the watchdog
                publisher.publish(message)  # queue_size=1: handed to rospy's thread

    # ---- rospy -----------------------------------------------------------------------------

    def _init_node(self, uri: str) -> None:
        """Start the process's node once (the same master every time)."""
        rospy, cfg = self._ros.rospy, self._cfg
        with _NODE_LOCK:
            if rospy.core.is_shutdown_requested() or rospy.core.is_shutdown():
                raise BridgeConnectionError(
                    "this process's ROS node has been shut down (rospy cannot start a node "
                    "twice); restart mtrc"
                )
            if rospy.core.is_initialized():
                if self._ros.rosgraph.get_master_uri().rstrip("/") != uri.rstrip("/"):
                    raise ConfigError(
                        "this process's ROS node already talks to the master at "
                        f"{self._ros.rosgraph.get_master_uri()}; one master per process",
                        master_uri=uri,
                    )
                return
            os.environ["ROS_MASTER_URI"] = uri
            if cfg.ip is not None:
                os.environ["ROS_IP"] = cfg.ip
            os.environ.setdefault("ROS_PYTHON_LOG_CONFIG_FILE", str(LOGGING_CONFIG))
            rospy.init_node(
                cfg.node_name,
                argv=[],
                disable_signals=True,
                disable_rostime=True,
                disable_rosout=True,
            )

    def _register(self) -> None:
        rospy, cfg = self._ros.rospy, self._cfg
        joint_state = self._ros.sensor_msgs.JointState
        self._subscribers = [
            rospy.Subscriber(topic, joint_state, self._on_state, queue_size=10, tcp_nodelay=True)
            for topic in cfg.state_topics
        ]
        if self._goals.hand:
            self._hand_pub = rospy.Publisher(
                cfg.hand_goal_topic, joint_state, queue_size=1, tcp_nodelay=True
            )
        if self._goals.has_arm:
            self._arm_pub = rospy.Publisher(
                cfg.arm_goal_topic, self._rml, queue_size=1, tcp_nodelay=True
            )

    def _unregister(self) -> None:
        for handle in [*self._subscribers, self._hand_pub, self._arm_pub]:
            if handle is not None:
                handle.unregister()
        self._subscribers = []
        self._hand_pub = self._arm_pub = None

    def _on_state(self, message: Any) -> None:  # on a rospy thread
        positions = self._goals.positions(message.name, message.position)
        if positions:
            self._inbox.put(positions)

    def _watch(self) -> None:
        cfg = self._cfg
        backoff = Backoff(cfg.reconnect_initial_s, cfg.reconnect_max_s)
        node = str(self._ros.rospy.get_name())
        wait = _WATCH_PERIOD_S
        while not self._stop.wait(wait):
            known = master_knows(self._master_uri, node, cfg.connect_timeout_s)
            if known is None:
                self._report(f"the ROS master at {self._master_uri} does not answer; retrying")
                wait = backoff.next()
                continue
            if not known:
                self._report("the ROS master does not know this node (restarted?); registering")
                with self._lock:
                    if self._stop.is_set():
                        return
                    self._unregister()
                    self._register()
            self._report(None)
            backoff.reset()
            wait = _WATCH_PERIOD_S
