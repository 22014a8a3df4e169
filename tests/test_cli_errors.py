"""The CLI's error paths that once ended in tracebacks, NaN or silence (issue 16, item 7): each
now ends in one line naming the problem and exit 2, and nothing non-finite is ever printed. Each
runs `mtrc` as a process, as a user would."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

HUGE = "9" * 5000


def mtrc(*args: str, stdin: str | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "mtrc.cli", *args],
        input=stdin,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


def strict_json(line: str) -> Any:
    """``line`` as JSON, refusing NaN and Infinity (which strict JSON does not have)."""

    def refuse(name: str) -> Any:
        raise ValueError(f"non-finite {name} in the output")

    return json.loads(line, parse_constant=refuse)


def one_line(text: str) -> str:
    lines = text.strip().splitlines()
    assert len(lines) == 1, text
    assert "Traceback" not in text
    return lines[0]


def test_ik_refuses_far_goals_goalless_requests_and_prints_nothing_non_finite() -> None:
    """A goal at 1e308 m, one at 1e400 (infinity) and a request without goals each get
    `ok: false` with a non-zero code in strict JSON; a good line between them is answered;
    the command ends with one line naming the bad lines and exit 2."""
    far = {"position_goals": [{"link": "palm", "position": [1e308, 0.0, 1.0]}]}
    good = {
        "joints": ["lwr_arm_0_joint"],
        "position_goals": [{"link": "palm", "position": [0.1, -1.0, 1.1]}],
    }
    lines = [json.dumps(far), '{"position_goals": [{"link": "palm", "position": [1e400, 0, 1]}]}']
    lines += ["{}", json.dumps(good)]
    done = mtrc("ik", stdin="\n".join(lines) + "\n")
    answers = [strict_json(line) for line in done.stdout.splitlines()]
    assert len(answers) == 4
    for answer in answers[:3]:
        assert answer["ok"] is False and answer["error_code"] != 0
    assert "no goals" in answers[2]["error"]
    assert "solution" in answers[3]
    assert done.returncode == 2
    assert "1, 2, 3" in one_line(done.stderr)


def test_replay_of_a_line_with_a_5000_digit_integer_is_one_line_and_exit_2(
    tmp_path: Path,
) -> None:
    log = tmp_path / "huge.jsonl"
    hello = {
        "type": "hello",
        "t": 0,
        "v": 1,
        "width": 1000,
        "height": 700,
        "px_per_mm": 4,
        "dpr": 1,
    }
    log.write_text(json.dumps(hello) + '\n{"type": "heartbeat", "t": ' + HUGE + "}\n")
    done = mtrc("replay", str(log))
    assert done.returncode == 2
    assert "line 2" in one_line(done.stderr)


def test_a_binary_config_file_is_one_line_and_exit_2(tmp_path: Path) -> None:
    config = tmp_path / "mtrc.toml"
    config.write_bytes(bytes(range(256)) * 4)
    done = mtrc("serve", "--config", str(config), "--no-viewer")
    assert done.returncode == 2
    assert str(config) in one_line(done.stderr)


def test_a_busy_port_is_one_line_naming_port_and_exit_2(tmp_path: Path) -> None:
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        done = mtrc(
            "serve", "--host", "127.0.0.1", "--port", str(port), "--no-viewer",
            "--record", str(tmp_path / "logs"),
        )  # fmt: skip
    assert done.returncode == 2
    line = one_line(done.stderr)
    assert "--port" in line and str(port) in line


@pytest.mark.parametrize("where", ["a file", "below a file"])
def test_record_into_something_not_a_writable_directory_is_one_line_and_exit_2(
    tmp_path: Path, where: str
) -> None:
    file = tmp_path / "not-a-dir"
    file.write_text("x")
    target = file if where == "a file" else file / "logs"
    done = mtrc(
        "serve", "--host", "127.0.0.1", "--port", "1", "--no-viewer", "--record", str(target)
    )
    assert done.returncode == 2
    assert "--record" in one_line(done.stderr)
