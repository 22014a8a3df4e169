"""The container files agree with the command line: the compose service runs `mtrc serve` on
the port it publishes, the image runs as a non-root user, and its health check (Python, as
slim images have no curl) really reports a running server as healthy."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import uvicorn
import yaml  # type: ignore[import-untyped]

from mtrc.cli import build_parser
from mtrc.config import load_settings
from mtrc.server.app import create_app

ROOT = Path(__file__).resolve().parents[2]
DOCKER = ROOT / "docker"


def _compose() -> dict[str, Any]:
    compose: dict[str, Any] = yaml.safe_load((DOCKER / "compose.yaml").read_text())
    return compose


def _service() -> dict[str, Any]:
    service: dict[str, Any] = _compose()["services"]["mtrc"]
    return service


def _dockerfile() -> list[str]:
    """The Dockerfile's instructions, continuation lines joined."""
    text = (DOCKER / "Dockerfile").read_text().replace("\\\n", " ")
    return [line.strip() for line in text.splitlines() if line.strip() and line[0] != "#"]


def _instruction(name: str) -> list[str]:
    return [line[len(name) :].strip() for line in _dockerfile() if line.startswith(name + " ")]


def _exec_form(text: str) -> list[str]:
    return list(yaml.safe_load(text))


def test_compose_runs_mtrc_serve_on_the_published_port() -> None:
    """The service's command is a valid `mtrc serve` on all interfaces, and the port it listens
    on is the one published; the image's own CMD is the same command."""
    service = _service()
    command = service["command"]
    assert command[0] == "mtrc"
    args = build_parser().parse_args(command[1:])
    assert args.verb == "serve"
    assert args.host == "0.0.0.0"
    published = {str(p).split(":")[-1] for p in service["ports"]}
    assert published == {str(args.port)}
    assert _exec_form(_instruction("CMD")[0]) == command
    assert _instruction("EXPOSE") == [str(args.port)]


def test_compose_passes_the_public_url_and_token_on_and_keeps_the_logs() -> None:
    """MTRC_SERVER__PUBLIC_URL and MTRC_SERVER__TOKEN come from the shell running compose
    (names only: unset there, unset in the container); the session logs (and the pairing
    token beside them) are on a named volume at the directory `serve` records to."""
    service = _service()
    assert set(service["environment"]) >= {"MTRC_SERVER__PUBLIC_URL", "MTRC_SERVER__TOKEN"}
    record = build_parser().parse_args(service["command"][1:]).record
    volume, target = service["volumes"][0].split(":")
    assert (volume, Path(target)) == ("mtrc-logs", record)
    assert volume in _compose()["volumes"]


def test_compose_builds_the_dockerfile_from_the_repository() -> None:
    """The build context is the repository root and every file the image copies is there and
    let through by the root .dockerignore (the one file both the classic builder and BuildKit
    read)."""
    build = _service()["build"]
    context = (DOCKER / build["context"]).resolve()
    assert context == ROOT
    assert (context / build["dockerfile"]).resolve() == DOCKER / "Dockerfile"
    kept = {
        line[1:].removesuffix("/**")
        for line in (ROOT / ".dockerignore").read_text().splitlines()
        if line.startswith("!")
    }
    for copy in _instruction("COPY"):
        *sources, _target = shlex.split(copy)
        for source in sources:
            assert (ROOT / source).exists(), f"COPY {source}: not in the repository"
            assert source.removeprefix("./") in kept, f"COPY {source}: not kept by .dockerignore"


def test_image_is_slim_pinned_and_runs_as_an_unprivileged_user() -> None:
    """The base is a slim Python image pinned to a patch release and a Debian release (a build
    argument, so that a stand-in can be given where no registry answers; compose's default is
    the same image); the server runs as a user other than root."""
    (base,) = _instruction("FROM")
    assert base == "${BASE_IMAGE}"
    (arg,) = _instruction("ARG")
    name, pinned = arg.split("=")
    assert name == "BASE_IMAGE"
    assert re.fullmatch(r"python:3\.1[1-9]\.\d+-slim-bookworm", pinned), pinned
    assert _service()["build"]["args"]["BASE_IMAGE"] == f"${{MTRC_BASE_IMAGE:-{pinned}}}"
    assert "bookworm" in (ROOT / "tools" / "docker-base.sh").read_text()
    users = _instruction("USER")
    assert users and users[-1] not in ("root", "0")


def test_the_image_has_the_openmp_runtime_pinocchio_needs() -> None:
    """pinocchio's wheels load libgomp.so.1, which slim images lack."""
    installs = [line for line in _instruction("RUN") if "apt-get install" in line]
    assert any("libgomp1" in line for line in installs), installs


def _entrypoint(logs: Path, command: list[str], **env: str) -> subprocess.CompletedProcess[str]:
    environment = {"PATH": os.environ["PATH"], "MTRC_LOGS": str(logs), **env}
    return subprocess.run(
        ["sh", str(DOCKER / "entrypoint.sh"), *command],
        env=environment,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )


def test_entrypoint_keeps_one_token_in_the_volume(tmp_path: Path) -> None:
    """The first start makes a token (only its owner can read the file); later starts pass the
    same one on; a token given in the environment wins and no file is written."""
    show = ["sh", "-c", "echo $MTRC_SERVER__TOKEN"]
    first = _entrypoint(tmp_path, show)
    assert first.returncode == 0, first.stderr
    token = first.stdout.strip()
    assert len(token) >= 8
    assert (tmp_path / "pairing-token").read_text().strip() == token
    assert (tmp_path / "pairing-token").stat().st_mode & 0o077 == 0
    assert _entrypoint(tmp_path, show).stdout.strip() == token
    other = tmp_path / "other"
    other.mkdir()
    given = _entrypoint(other, show, MTRC_SERVER__TOKEN="given-token-123")
    assert given.stdout.strip() == "given-token-123"
    assert list(other.iterdir()) == []


def test_entrypoint_refuses_a_log_path_that_is_not_a_directory(tmp_path: Path) -> None:
    """Not a directory: one line naming it, exit 2, and the command does not run."""
    target = tmp_path / "file"
    target.write_text("")
    done = _entrypoint(target, ["sh", "-c", "echo ran"])
    assert done.returncode == 2
    assert done.stdout == ""
    assert done.stderr.count("\n") == 1 and f"{target} is not a directory" in done.stderr


def test_healthchecks_ask_healthz_with_python() -> None:
    """Compose's and the image's health checks run Python against `/healthz` on the port the
    server listens on."""
    service = _service()
    port = build_parser().parse_args(service["command"][1:]).port
    test = service["healthcheck"]["test"]
    assert test[:2] == ["CMD", "python3"]
    assert f"127.0.0.1:{port}/healthz" in test[-1]
    image_check = _instruction("HEALTHCHECK")[0]
    assert _exec_form(image_check.split("CMD", 1)[1].strip()) == test[1:]


@pytest.fixture
def server_port(tmp_path: Path) -> Iterator[int]:
    overrides: dict[str, Any] = {"server.record_dir": tmp_path, "server.viewer": False}
    settings = load_settings(**overrides)
    server = uvicorn.Server(
        uvicorn.Config(create_app(settings), host="127.0.0.1", port=0, log_level="warning")
    )
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    for _ in range(400):
        if server.started:
            break
        time.sleep(0.05)
    try:
        yield int(server.servers[0].sockets[0].getsockname()[1])
    finally:
        server.should_exit = True
        thread.join(timeout=20)


def test_healthcheck_reports_a_running_server_healthy(server_port: int) -> None:
    """The health check's own Python exits 0 against a running server and fails when nothing
    listens."""
    code = _service()["healthcheck"]["test"][-1]
    live = code.replace("127.0.0.1:8000", f"127.0.0.1:{server_port}")
    assert subprocess.run([sys.executable, "-c", live], timeout=30, check=False).returncode == 0
    dead = code.replace("127.0.0.1:8000", "127.0.0.1:9")
    assert (
        subprocess.run(
            [sys.executable, "-c", dead], capture_output=True, timeout=30, check=False
        ).returncode
        != 0
    )
