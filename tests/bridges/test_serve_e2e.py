"""`mtrc serve` end to end on the real robots' backends, each against the fake robot of its bridge
test: a websocket client does what the tablet page does (hello, take the lease, hold the interlock
with heartbeats every 50 ms, pick a screen, touch), commands reach the fake robot through the
bridge, its joint states come back into `state`, and a robot that falls silent reads `lost` until
it talks again.

ros1, ros2, fri and the mixed set-up run `mtrc serve` as a subprocess, as a user would (the fake
robots are a rospy node, a cyclonedds participant and a fake KRC on UDP loopback). python-can's
virtual bus connects buses of one process only, so the CAN case runs the same server in-process
(uvicorn in a thread) with the fake hand beside it.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import random
import signal
import socket
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import cantools
import pytest
import uvicorn
from bridge_harness import WAIT_S, Peer, free_port, wait_for
from cantools.database.can import Database
from readiness import uvicorn_thread, wait_healthy
from test_can_bridge import FakeHand
from test_fri_bridge import START as KRC_START
from test_fri_bridge import FakeKrc
from test_ros1_bridge import DEBIAN_PYTHON, Master
from test_ros1_bridge import PEER as ROS1_PEER
from test_ros2_bridge import LOOPBACK
from test_ros2_bridge import PEER as ROS2_PEER
from websockets.sync.client import ClientConnection, connect

from mtrc.clock import Clock
from mtrc.config import Settings, load_settings
from mtrc.names import ARM_JOINTS, HAND_JOINTS
from mtrc.robot.bridges.can import EXAMPLE_DBC
from mtrc.robot.bridges.fri_packets import FriState
from mtrc.server.app import create_app
from mtrc.server.runtime import Runtime

pytestmark = pytest.mark.filterwarnings("ignore:notifyAll:DeprecationWarning")  # rospy's

ROOT = Path(__file__).resolve().parents[2]
SYNERGIES = ROOT / "tests" / "logs" / "synergies"
TOKEN = "e2e-bridges-token"
HELLO = {"v": 1, "width": 2048, "height": 1536, "px_per_mm": 264 / 25.4, "dpr": 1}
FLEXION = [f"{f}J{j}" for f in ("FF", "MF", "RF", "LF") for j in (2, 3)]
"""The joints whose sum says how far the hand is closed [rad]."""
DOMAIN = random.SystemRandom().randrange(1, 230)
State = dict[str, Any]


# --------------------------------------------------------------------------------------------
# The server and the page


def toml(sections: dict[str, dict[str, Any]]) -> str:
    """A TOML text of flat sections (strings, numbers, bools)."""
    lines = []
    for name, keys in sections.items():
        lines.append(f"[{name}]")
        lines += [f"{key} = {json.dumps(value)}" for key, value in keys.items()]
    return "\n".join(lines) + "\n"


class Server:
    """`mtrc serve --backend BACKEND` as a subprocess on a free loopback port, with a config
    file of ``sections`` (synergies: the test data), recording under ``tmp``; its output goes
    to files there (a full pipe would block the server)."""

    def __init__(self, backend: str, sections: dict[str, dict[str, Any]], tmp: Path) -> None:
        self.port = free_port()
        config = tmp / f"mtrc-{backend}.toml"
        config.write_text(toml({"synergies": {"directory": str(SYNERGIES)}, **sections}))
        argv = [sys.executable, "-m", "mtrc.cli", "serve", "--backend", backend]
        argv += ["--host", "127.0.0.1", "--port", str(self.port), "--token", TOKEN]
        argv += ["--no-viewer", "--record", str(tmp / "logs"), "--config", str(config)]
        env = {**os.environ, "ROS_HOME": str(tmp), "ROS_IP": "127.0.0.1"}
        env.pop("ROS_HOSTNAME", None)
        self.err_path = tmp / f"mtrc-{backend}.stderr"
        with open(tmp / f"mtrc-{backend}.stdout", "w") as out, open(self.err_path, "w") as err:
            self.process = subprocess.Popen(argv, env=env, stdout=out, stderr=err)

    def wait_ready(self) -> None:
        def alive() -> None:
            assert self.process.poll() is None, "mtrc serve ended:\n" + self.stop()

        wait_healthy(self.port, alive)

    def stop(self) -> str:
        """SIGTERM (as `docker stop` does), then its stderr; killed after 30 s. Idempotent."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
        try:
            self.process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        return self.err_path.read_text()


@contextlib.contextmanager
def serving(backend: str, sections: dict[str, dict[str, Any]], tmp: Path) -> Iterator[Server]:
    """A ready server; on the way out it is stopped and must have ended cleanly."""
    server = Server(backend, sections, tmp)
    try:
        server.wait_ready()
        yield server
    finally:
        err = server.stop()
    assert server.process.returncode in (0, -signal.SIGTERM), err
    assert "Traceback" not in err, err


@contextlib.contextmanager
def in_process_server(settings: Settings) -> Iterator[int]:
    """The app of `mtrc serve` on uvicorn in a thread of this process (IK inline); its port."""

    def runtime(s: Settings, clock: Clock) -> Runtime:
        return Runtime(s, clock, ik_inline=True)

    app = create_app(settings, token=TOKEN, runtime_factory=runtime)
    config = uvicorn.Config(
        app, host="127.0.0.1", port=0, ws_per_message_deflate=False, log_level="warning"
    )
    with uvicorn_thread(config) as port:
        yield port


class Page:
    """A websocket client doing what the tablet page does; ``state`` is the newest state."""

    def __init__(self, port: int) -> None:
        self.ws: ClientConnection = connect(f"ws://127.0.0.1:{port}/ws?token={TOKEN}")
        self.welcome: State = json.loads(self.ws.recv(timeout=WAIT_S))
        assert self.welcome["type"] == "welcome"
        self.state: State | None = None
        self.errors: list[State] = []
        self._lock = threading.Lock()
        self._beating = threading.Event()
        self._closed = threading.Event()
        self._threads = [
            threading.Thread(target=self._read, daemon=True),
            threading.Thread(target=self._beat, daemon=True),
        ]
        for thread in self._threads:
            thread.start()

    def send(self, kind: str, **fields: Any) -> None:
        message = {"type": kind, "t": time.monotonic() * 1000.0, **fields}
        with self._lock:
            self.ws.send(json.dumps(message))

    def _read(self) -> None:
        with contextlib.suppress(Exception):  # ends when the socket closes
            for text in self.ws:
                frame = json.loads(text)
                if frame["type"] == "state":
                    self.state = frame
                elif frame["type"] == "error":
                    self.errors.append(frame)

    def _beat(self) -> None:
        while not self._closed.wait(0.05):
            if self._beating.is_set():
                with contextlib.suppress(Exception):
                    self.send("heartbeat")

    def wait_state(self, check: Callable[[State], bool], what: str) -> State:
        """The first state (30 Hz) for which ``check`` holds, within WAIT_S."""
        seen: list[State] = []

        def holds() -> bool:
            state = self.state
            if state is None:
                return False
            seen[:] = [state]
            return check(state)

        if not wait_for(holds):
            last = {k: v for k, v in (seen or [{}])[0].items() if k not in ("joints", "gestures")}
            raise AssertionError(f"never {what}; last state {last}, errors {self.errors}")
        return seen[0]

    def take_control(self) -> State:
        """Hello and the lease; returns once the robot is initialised (`robot` ok)."""
        self.send("hello", **HELLO)
        self.send("control", take=True)
        return self.wait_state(
            lambda s: s["role"] == "controller" and s["robot"] == "ok", "controller and ok"
        )

    def engage(self) -> None:
        """Hold the interlock, and keep heartbeats coming every 50 ms from now on."""
        self.send("interlock", engaged=True)
        self._beating.set()
        self.wait_state(lambda s: s["interlock"], "interlock engaged")

    def pinch(self, start: float, end: float, frames: int = 30, down: bool = False) -> None:
        """Two level fingers around the screen's middle, their distance going from ``start`` to
        ``end`` [px] over ~1 s (``down``: they touch down first and the settle lock passes)."""
        cx, cy = HELLO["width"] / 2, HELLO["height"] / 2
        if down:
            self.send("pointers", events=fingers("down", cx, cy, start))
            time.sleep(0.4)
        for k in range(1, frames + 1):
            size = start + (end - start) * k / frames
            self.send("pointers", events=fingers("move", cx, cy, size))
            time.sleep(0.033)

    def lift(self, size: float) -> None:
        cx, cy = HELLO["width"] / 2, HELLO["height"] / 2
        self.send("pointers", events=fingers("up", cx, cy, size))

    def close(self) -> None:
        self._closed.set()
        with contextlib.suppress(Exception):
            self.ws.close()
        for thread in self._threads:
            thread.join(timeout=5)


def fingers(phase: str, cx: float, cy: float, size: float) -> list[dict[str, Any]]:
    return [
        {"id": 1, "phase": phase, "x": cx - size / 2, "y": cy},
        {"id": 2, "phase": phase, "x": cx + size / 2, "y": cy},
    ]


@contextlib.contextmanager
def page_on(port: int) -> Iterator[Page]:
    page = Page(port)
    try:
        yield page
    finally:
        page.close()


def joints(state: State, field: str = "measured") -> dict[str, float]:
    names = state["joints"]["names"]
    return dict(zip(names, state["joints"][field], strict=True))


def flexion(positions: dict[str, float], prefix: str = "") -> float:
    return sum(positions[prefix + name] for name in FLEXION)


def is_robot(status: str) -> Callable[[State], bool]:
    return lambda state: state["robot"] == status


def reinitialised(state: State) -> bool:
    """`ok`, with every target where the robot stands (initialised from its joint states; the
    fake robots' start values may lie a little outside a limit, the targets inside)."""
    if state["robot"] != "ok":
        return False
    return all(
        t is not None and m is not None and abs(t - m) < 0.05
        for t, m in zip(state["joints"]["target"], state["joints"]["measured"], strict=True)
    )


def steady(read: Callable[[], float]) -> float:
    """``read()`` once it has stopped changing (two reads 0.1 s apart agree), within WAIT_S:
    e.g. the hand's goals once the rate-limited move has arrived."""
    last = [read()]

    def same() -> bool:
        time.sleep(0.1)
        value = read()
        agree = abs(value - last[0]) < 1e-9
        last[0] = value
        return agree

    assert wait_for(same), "the value kept changing"
    return last[0]


def limits(page: Page) -> dict[str, tuple[float, float]]:
    return {j["name"]: (j["lower"], j["upper"]) for j in page.welcome["joints"]}


# --------------------------------------------------------------------------------------------
# ROS 1


@pytest.fixture(scope="module")
def rosmaster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Master]:
    home = tmp_path_factory.mktemp("ros_home_e2e")
    port = free_port()
    env = {
        "PATH": "/usr/bin:/bin",
        "HOME": str(home),
        "ROS_HOME": str(home),
        "ROS_IP": "127.0.0.1",
        "ROS_MASTER_URI": f"http://127.0.0.1:{port}",
    }
    master = Master(port, env)
    master.start()
    yield master
    master.stop()


def ros1_robot(master: Master) -> Peer:
    peer = Peer([DEBIAN_PYTHON, str(ROS1_PEER)], master.env)
    peer.wait_ready()
    return peer


def test_ros1_a_pinch_closes_the_robots_hand_and_a_silent_robot_reads_lost(
    rosmaster: Master, tmp_path: Path
) -> None:
    """`mtrc serve --backend ros1`: with a rospy robot echoing its goals, the page's two-finger
    pinch in the absolute synergy screen arrives as /hand/joint_goals (rh_ names, inside the
    limits) that close the hand, spreading opens it, and `state` shows the robot following
    (`ok`); when the robot node stops, `state.robot` reads `lost`; a new robot node brings it
    back to `ok`, initialised afresh from the new robot's joint states."""
    robot = ros1_robot(rosmaster)
    ros1 = {"master_uri": rosmaster.uri, "ip": "127.0.0.1", "hand_prefix": "rh_"}
    try:
        with (
            serving("ros1", {"ros1": {**ros1, "node_name": "mtrc_e2e"}}, tmp_path) as server,
            page_on(server.port) as page,
        ):
            page.take_control()
            page.send("mode", mode="synergy_absolute")
            page.send("synergy", name="g1")
            page.engage()
            page.pinch(900.0, 900.0, frames=3, down=True)
            assert wait_for(lambda: bool(robot.received("hand")))
            before = len(robot.received("hand"))
            opened = hand_flexion(robot.received("hand")[-1])
            page.pinch(900.0, 250.0)
            assert wait_for(lambda: hand_flexion(robot.received("hand")[-1]) > opened + 0.5)
            closed = steady(lambda: hand_flexion(robot.received("hand")[-1]))
            state = page.wait_state(
                lambda s: abs(flexion(joints(s)) - closed) < 0.05, "measured the closed hand"
            )
            assert state["robot"] == "ok"
            page.pinch(250.0, 1100.0)
            assert wait_for(lambda: hand_flexion(robot.received("hand")[-1]) < closed - 0.5)
            page.lift(1100.0)

            bounds = limits(page)
            for goal in robot.received("hand")[before:]:
                assert all(name.startswith("rh_") for name in goal["name"])
                for name, value in zip(goal["name"], goal["position"], strict=True):
                    lower, upper = bounds[name.removeprefix("rh_")]
                    assert lower - 1e-9 <= value <= upper + 1e-9
            assert robot.received("arm"), "the arm's goals reach the robot too"

            held = joints(page.wait_state(is_robot("ok"), "ok"), "target")["FFJ3"]
            robot.stop()
            page.wait_state(is_robot("lost"), "lost after the robot stopped")
            robot = ros1_robot(rosmaster)
            state = page.wait_state(reinitialised, "ok again from the new robot's states")
            assert joints(state, "target")["FFJ3"] == pytest.approx(0.2)  # the new robot's
            assert abs(held - 0.2) > 0.05  # not the posture held when the robot went away
    finally:
        robot.stop()


def hand_flexion(goal: dict[str, Any]) -> float:
    """How far a /hand/joint_goals message closes the hand [rad] (rh_ names)."""
    return flexion(dict(zip(goal["name"], goal["position"], strict=True)), "rh_")


# --------------------------------------------------------------------------------------------
# ROS 2


def ros2_robot() -> Peer:
    env = {**os.environ, "CYCLONEDDS_URI": LOOPBACK}
    peer = Peer([sys.executable, str(ROS2_PEER), str(DOMAIN)], env)
    peer.wait_ready()
    return peer


ROS2 = {"domain_id": DOMAIN, "cyclonedds_config": LOOPBACK, "hand_prefix": "rh_"}


def test_ros2_an_axis_move_reaches_the_robot_and_a_silent_robot_reads_lost(
    tmp_path: Path,
) -> None:
    """`mtrc serve --backend ros2` (plain DDS, loopback): with a cyclonedds robot echoing its
    goals the server reaches `ok`; a constant-speed move of the first arm axis arrives as
    RMLPositionInputParameters goals whose first entry only grows, and `state` shows the arm
    following; when the robot process ends, `state.robot` reads `lost`; a new robot process is
    discovered and brings it back to `ok`."""
    robot = ros2_robot()
    try:
        with serving("ros2", {"ros2": ROS2}, tmp_path) as server, page_on(server.port) as page:
            page.take_control()
            page.engage()
            assert wait_for(lambda: bool(robot.received("arm")))
            start = robot.received("arm")[-1]["position"][0]
            page.send("axis", joint="lwr_arm_0_joint", velocity=0.3)
            assert wait_for(lambda: robot.received("arm")[-1]["position"][0] > start + 0.1)
            page.send("axis", joint="lwr_arm_0_joint", velocity=0.0)
            path = [goal["position"][0] for goal in robot.received("arm")]
            assert all(b >= a - 1e-12 for a, b in itertools.pairwise(path))
            page.wait_state(
                lambda s: joints(s)["lwr_arm_0_joint"] > start + 0.1, "measured the moved arm"
            )

            robot.stop()
            page.wait_state(is_robot("lost"), "lost after the robot process ended")
            robot = ros2_robot()
            page.wait_state(reinitialised, "ok again from the new robot's states")
    finally:
        robot.stop()


# --------------------------------------------------------------------------------------------
# KUKA FRI


def fri_section() -> dict[str, Any]:
    return {"host": "127.0.0.1", "port": free_port(socket.SOCK_DGRAM)}


def test_fri_an_axis_move_reaches_the_krc_and_a_silent_krc_reads_lost(tmp_path: Path) -> None:
    """`mtrc serve --backend fri` (the hand simulated: FRI drives the arm only): with a fake
    KRC in command mode sending measurements every 10 ms the server reaches `ok` standing where
    the arm stands; a constant-speed move of the first axis makes the KRC's commanded position
    grow; when the KRC falls silent `state.robot` reads `lost`, and when it talks again `ok`."""
    fri = fri_section()
    krc = FakeKrc(fri["port"], state=FriState.CMD)
    try:
        sections = {"robot": {"hand_backend": "sim"}, "fri": fri}
        with serving("fri", sections, tmp_path) as server, page_on(server.port) as page:
            state = page.take_control()
            assert [joints(state)[j] for j in ARM_JOINTS] == pytest.approx(KRC_START, abs=1e-6)
            page.engage()
            page.send("axis", joint="lwr_arm_0_joint", velocity=0.3)
            assert wait_for(lambda: krc.commanded[0] > KRC_START[0] + 0.1)
            page.send("axis", joint="lwr_arm_0_joint", velocity=0.0)
            page.wait_state(
                lambda s: joints(s)["lwr_arm_0_joint"] > KRC_START[0] + 0.1, "measured the move"
            )

            krc.talking.clear()
            page.wait_state(is_robot("lost"), "lost after the KRC fell silent")
            krc.talking.set()
            page.wait_state(reinitialised, "ok again from the KRC's measurements")
    finally:
        krc.close()


def test_arm_on_fri_and_hand_on_ros2_both_reach_ok_and_each_gets_its_own_goals(
    tmp_path: Path,
) -> None:
    """`mtrc serve --backend fri` with `robot.hand_backend = "ros2"`: the server reaches `ok`
    only with both robots measured; an arm axis move reaches the KRC and a hand axis move
    reaches the ROS 2 robot's /hand/joint_goals, and no arm goal goes over ROS 2."""
    fri = fri_section()
    krc = FakeKrc(fri["port"], state=FriState.CMD)
    robot = ros2_robot()
    try:
        sections = {"robot": {"hand_backend": "ros2"}, "fri": fri, "ros2": ROS2}
        with serving("fri", sections, tmp_path) as server, page_on(server.port) as page:
            state = page.take_control()
            assert joints(state)["lwr_arm_3_joint"] == pytest.approx(KRC_START[3], abs=1e-6)
            assert joints(state)["FFJ3"] == pytest.approx(0.2)  # the ROS 2 robot's hand
            page.engage()
            page.send("axis", joint="lwr_arm_0_joint", velocity=0.3)
            page.send("axis", joint="FFJ3", velocity=0.3)

            def ffj3() -> float:
                goal = robot.received("hand")[-1]
                return float(dict(zip(goal["name"], goal["position"], strict=True))["rh_FFJ3"])

            assert wait_for(lambda: bool(robot.received("hand")) and ffj3() > 0.3)
            assert wait_for(lambda: krc.commanded[0] > KRC_START[0] + 0.1)
            page.send("axis", joint="lwr_arm_0_joint", velocity=0.0)
            page.send("axis", joint="FFJ3", velocity=0.0)
            assert robot.received("arm") == []
            assert all(len(goal["name"]) == len(HAND_JOINTS) for goal in robot.received("hand"))
    finally:
        robot.stop()
        krc.close()


# --------------------------------------------------------------------------------------------
# CAN


@pytest.fixture
def fake_hand() -> Iterator[tuple[str, FakeHand]]:
    channel = f"mtrc-e2e-{uuid.uuid4().hex[:8]}"
    db = cantools.database.load_file(str(EXAMPLE_DBC))
    assert isinstance(db, Database)
    hand = FakeHand(channel, db)
    yield channel, hand
    hand.close()


def test_can_a_pinch_reaches_the_hand_and_a_silent_hand_reads_lost(
    fake_hand: tuple[str, FakeHand], tmp_path: Path
) -> None:
    """The server on `robot.backend = "can"` (the arm simulated), its hand on python-can's
    virtual bus with the example DBC. The virtual bus connects the buses of one process only, so
    the server runs in this process (uvicorn in a thread, as `mtrc serve` runs it) beside the
    fake hand, which echoes its commands. A pinch in the absolute synergy screen arrives as
    command frames that close the hand, and `state` shows it following (`ok`); when the hand
    falls silent `state.robot` reads `lost`, and when it talks again `ok`."""
    channel, hand = fake_hand
    settings = load_settings(
        **{
            "robot.backend": "can",
            "robot.arm_backend": "sim",
            "can.interface": "virtual",
            "can.channel": channel,
            "can.dbc": EXAMPLE_DBC,
            "synergies.directory": SYNERGIES,
            "server.record_dir": tmp_path / "logs",
            "server.viewer": False,
        }
    )
    with in_process_server(settings) as port, page_on(port) as page:
        state = page.take_control()
        assert joints(state)["FFJ3"] == pytest.approx(0.1, abs=1e-4)  # where the hand stands
        page.send("mode", mode="synergy_absolute")
        page.send("synergy", name="g1")
        page.engage()
        page.pinch(900.0, 900.0, frames=3, down=True)
        assert wait_for(lambda: set(FLEXION) <= hand.latest().keys())
        opened = flexion(hand.latest())
        page.pinch(900.0, 250.0)
        assert wait_for(lambda: flexion(hand.latest()) > opened + 0.5)
        closed = steady(lambda: flexion(hand.latest()))
        page.wait_state(
            lambda s: abs(flexion(joints(s)) - closed) < 0.05, "measured the closed hand"
        )
        page.lift(250.0)

        hand.talking.clear()
        page.wait_state(is_robot("lost"), "lost after the hand fell silent")
        hand.talking.set()
        page.wait_state(reinitialised, "ok again from the hand's positions")


# --------------------------------------------------------------------------------------------
# Start-up without the middleware


def test_serve_on_ros2_without_cyclonedds_fails_in_one_line(tmp_path: Path) -> None:
    """`mtrc serve --backend ros2` where cyclonedds is not installed (its import made to fail,
    as the registry tests do) exits with code 2 and one line saying what to install: no
    traceback, no server."""
    code = (
        "import sys; sys.modules['cyclonedds'] = None\n"
        "from mtrc.cli import main\n"
        "sys.exit(main(sys.argv[1:]))\n"
    )
    argv = [sys.executable, "-c", code, "serve", "--backend", "ros2", "--host", "127.0.0.1"]
    argv += ["--port", str(free_port()), "--no-viewer", "--record", str(tmp_path)]
    done = subprocess.run(argv, check=False, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert done.stdout == ""
    (line,) = done.stderr.splitlines()
    assert line.startswith("mtrc serve: the ros2 bridge needs")
    assert "cyclonedds" in line and "pip install" in line
