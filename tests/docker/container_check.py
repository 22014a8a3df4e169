"""The image as a user gets it: built and started with docker/compose.yaml on a real docker
engine, then used from the host through the published port like a tablet would.

Run by ``make test-docker`` (tests/docker/run.sh starts an engine and picks the base image
first), not by ``make test``: the file name keeps pytest's collection away from it.
``MTRC_BASE_IMAGE`` names the base image to build on (default the Dockerfile's pinned one).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import socket
import subprocess
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import pytest
from websockets.sync.client import connect

ROOT = Path(__file__).resolve().parents[2]
COMPOSE_FILE = ROOT / "docker" / "compose.yaml"
PROJECT = "mtrc-test"  # its own containers, network and volume beside a user's `mtrc` project
IMAGE = "mtrc:latest"  # the compose file's image name
HELLO = {"type": "hello", "v": 1, "width": 1000, "height": 700, "px_per_mm": 4.0, "dpr": 1}
WAIT_S = 180.0  # generous bound for anything the container does while the machine is loaded


def compose_command() -> list[str]:
    """`docker compose` where the CLI has it, else compose v1 (Debian's docker-compose)."""
    probe = subprocess.run(["docker", "compose", "version"], capture_output=True, check=False)
    return ["docker", "compose"] if probe.returncode == 0 else ["docker-compose"]


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def run(command: list[str], timeout: float = 900.0, **kwargs: Any) -> str:
    """Run ``command``; its stdout, or an assertion with its output when it fails."""
    done = subprocess.run(
        command, capture_output=True, text=True, timeout=timeout, check=False, **kwargs
    )
    assert done.returncode == 0, f"{' '.join(command)}: exit {done.returncode}\n{done.stderr}"
    return str(done.stdout)


@dataclass
class Stack:
    """The compose project, started, with the host port its page is published on."""

    port: int
    env: dict[str, str]
    public_url: str

    def compose(self, *args: str) -> str:
        command = [*compose_command(), "-f", str(COMPOSE_FILE), "-p", PROJECT, *args]
        return run(command, env=self.env)

    @property
    def container(self) -> str:
        (container,) = self.compose("ps", "-q", "mtrc").split()
        return container

    def logs(self) -> str:
        done = subprocess.run(
            ["docker", "logs", self.container], capture_output=True, text=True, check=False
        )
        return done.stdout + done.stderr

    def wait_healthy(self) -> None:
        """Until docker reports the container healthy (its own health check)."""
        deadline = time.monotonic() + WAIT_S
        status = ""
        while time.monotonic() < deadline:
            status = run(["docker", "inspect", "-f", "{{.State.Health.Status}}", self.container])
            if status.strip() == "healthy":
                return
            time.sleep(1.0)
        raise AssertionError(f"not healthy in {WAIT_S:.0f} s ({status.strip()}):\n{self.logs()}")

    def token(self) -> str:
        """The pairing token kept in the volume."""
        return run(["docker", "exec", self.container, "cat", "/app/logs/pairing-token"]).strip()

    def banner_urls(self) -> list[str]:
        """The page addresses of the last banner in the container's log."""
        deadline = time.monotonic() + WAIT_S
        while time.monotonic() < deadline:
            banners = self.logs().split("mtrc is running.")
            if len(banners) > 1:
                return re.findall(r"^  (https?://\S+/\?token=\S+)$", banners[-1], re.MULTILINE)
            time.sleep(0.5)
        raise AssertionError(f"no banner within {WAIT_S:.0f} s:\n{self.logs()}")

    @property
    def base(self) -> str:
        return f"http://127.0.0.1:{self.port}"


@contextlib.contextmanager
def _litter() -> Iterator[None]:
    """A developer's byte-code in the source tree while the image builds (removed after)."""
    folder = ROOT / "mtrc" / "__pycache__"
    planted = folder / "litter.cpython-311.pyc"
    made = not folder.exists()
    folder.mkdir(exist_ok=True)
    planted.write_bytes(b"not for the image")
    try:
        yield
    finally:
        planted.unlink()
        if made:
            folder.rmdir()


@pytest.fixture(scope="module")
def stack() -> Iterator[Stack]:
    """`compose build` and `compose up -d` on a fresh volume; `down -v` afterwards."""
    port = free_port()
    env = {**os.environ, "MTRC_PORT": str(port)}
    env.pop("MTRC_SERVER__TOKEN", None)
    public_url = f"http://127.0.0.1:{port}"
    env["MTRC_SERVER__PUBLIC_URL"] = public_url
    started = Stack(port, env, public_url)
    with _litter():
        started.compose("build")
    started.compose("down", "-v")
    try:
        started.compose("up", "-d")
        started.wait_healthy()
        yield started
    finally:
        print(started.logs()[-2000:])
        started.compose("down", "-v")


def test_page_is_served_with_the_token_only(stack: Stack) -> None:
    """The tablet page comes with the volume's pairing token, a refusal without it."""
    assert httpx.get(f"{stack.base}/", timeout=30).status_code == 403
    page = httpx.get(f"{stack.base}/?token={stack.token()}", timeout=30)
    assert page.status_code == 200
    assert "<html" in page.text.lower()


def test_websocket_welcomes_and_reports_a_working_robot(stack: Stack) -> None:
    """hello is answered with welcome, then the simulated robot shows as ok in a state."""
    with connect(f"ws://127.0.0.1:{stack.port}/ws?token={stack.token()}") as ws:
        ws.send(json.dumps({**HELLO, "t": 1}))
        frames: list[dict[str, Any]] = []
        deadline = time.monotonic() + WAIT_S
        while time.monotonic() < deadline:
            frames.append(json.loads(ws.recv(timeout=WAIT_S)))
            if frames[-1]["type"] == "state" and frames[-1]["robot"] == "ok":
                break
        kinds = [frame["type"] for frame in frames]
        assert "welcome" in kinds and kinds.index("welcome") < len(kinds) - 1, kinds
        welcome = frames[kinds.index("welcome")]
        assert any(j["name"] == "lwr_arm_0_joint" for j in welcome["joints"])
        assert frames[-1]["type"] == "state" and frames[-1]["robot"] == "ok", frames[-1]
        assert "error" not in kinds, frames


def test_viewer_page_and_scene_come_through_the_published_port(stack: Stack) -> None:
    """The 3D view's page and its websocket (viser's scene) are served on the page's port."""
    token = stack.token()
    page = httpx.get(f"{stack.base}/viewer/?token={token}", timeout=30)
    assert page.status_code == 200 and "<html" in page.text.lower()
    version = re.search(r"^viser==(\S+)$", (ROOT / "constraints.txt").read_text(), re.MULTILINE)
    assert version is not None
    url = f"ws://127.0.0.1:{stack.port}/viewer?token={token}"
    with connect(url, subprotocols=[f"viser-v{version[1]}"]) as ws:  # type: ignore[list-item]
        first = ws.recv(timeout=WAIT_S)
    assert isinstance(first, bytes) and len(first) > 100


def test_server_runs_as_an_unprivileged_user(stack: Stack) -> None:
    """The container's first process is `mtrc serve`, run by uid 1000, not root."""
    command = run(["docker", "exec", stack.container, "cat", "/proc/1/cmdline"]).split("\0")
    assert any(part.endswith("/mtrc") for part in command) and "serve" in command, command
    status = run(["docker", "exec", stack.container, "cat", "/proc/1/status"])
    uids = re.search(r"^Uid:\s+(.*)$", status, re.MULTILINE)
    assert uids is not None and set(uids[1].split()) == {"1000"}, uids


def test_printed_url_opens_the_page(stack: Stack) -> None:
    """The banner's first address (the QR code's) carries the persisted token and opens the
    page; with `server.public_url` set (MTRC_SERVER__PUBLIC_URL in compose) it is that URL,
    not the container's own network address."""
    urls = stack.banner_urls()
    assert urls, stack.logs()
    token = stack.token()
    assert all(url.endswith(f"/?token={token}") for url in urls), urls
    assert urls[0] == f"{stack.public_url}/?token={token}", urls
    assert httpx.get(urls[0].replace("localhost", "127.0.0.1"), timeout=30).status_code == 200


def test_token_survives_a_new_container(stack: Stack) -> None:
    """After `compose down` and `up` (a new container on the same volume) the same address
    (token) opens the page again."""
    token = stack.token()
    old = stack.container
    stack.compose("down")
    stack.compose("up", "-d")
    assert stack.container != old
    stack.wait_healthy()
    assert stack.token() == token
    assert httpx.get(f"{stack.base}/?token={token}", timeout=30).status_code == 200
    assert all(url.endswith(f"/?token={token}") for url in stack.banner_urls())


def test_image_holds_the_package_and_no_build_litter(stack: Stack) -> None:
    """Only the files the image needs went in (the build context's .dockerignore): no tests,
    no .git, no .venv, not the byte-code planted in the source tree during the build."""
    listing = run(["docker", "run", "--rm", "--entrypoint", "ls", IMAGE, "-A", "/app"]).split()
    expected = {"README.md", "constraints.txt", "pyproject.toml", "mtrc", "web", "synergies"}
    assert set(listing) <= expected | {"urdf", "logs", "mtrc.egg-info"}, listing
    assert expected <= set(listing), listing
    found = run(["docker", "run", "--rm", "--entrypoint", "find", IMAGE, "/app", "-name", "*.pyc"])
    assert found.split() == []


def test_unwritable_log_mount_stops_the_start_with_one_line(stack: Stack) -> None:
    """A bind mount on /app/logs that the server's user cannot write: the container exits 2
    at start with one line naming the directory, and serves nothing."""
    with tempfile.TemporaryDirectory() as host_dir:
        os.chmod(host_dir, 0o555)
        done = subprocess.run(
            ["docker", "run", "--rm", "-v", f"{host_dir}:/app/logs", IMAGE],
            capture_output=True,
            text=True,
            timeout=WAIT_S,
            check=False,
        )
        assert os.listdir(host_dir) == []
    assert done.returncode == 2, done
    lines = (done.stdout + done.stderr).strip().splitlines()
    assert len(lines) == 1 and "/app/logs is not writable" in lines[0], lines


def test_the_physics_backend_steps_headless_in_the_image(stack: Stack) -> None:
    """The image's mujoco steps the robot and the five objects without a display or GL
    libraries: `mtrc bench physics --quick` in a container runs its busy session and the golden
    bottle grasp (its commands are package data), which lifts the bottle."""
    out = run(
        ["docker", "run", "--rm", "--entrypoint", "mtrc", IMAGE, "bench", "physics", "--quick"]
    )
    assert "physics_rtf: 1000 samples (10 s simulated, 31 joints, 5 objects" in out, out
    grasp = re.search(r"physics_grasp_rtf: .* lifted (\d+\.\d) cm\)", out)
    assert grasp is not None and float(grasp.group(1)) >= 5.0, out
