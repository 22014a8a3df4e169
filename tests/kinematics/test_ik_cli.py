"""`mtrc ik`: JSON Lines of requests in, one response per line out, in order; a bad line gets
an error line in its place and the command exits 2 naming it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from mtrc.cli import main
from mtrc.kinematics.model import RobotModel
from mtrc.kinematics.request import IKErrorCode
from mtrc.names import ALL_JOINTS, ARM_JOINTS

PROTOCOL_FIELDS = {"ok", "error_code", "solution", "ms", "position_error", "orientation_error"}


def _requests() -> list[str]:
    model = RobotModel.build()
    rng = np.random.default_rng(9)
    lines = []
    for _ in range(3):
        q = np.zeros(model.nq)
        q[:7] = rng.uniform(model.lower[:7], model.upper[:7])
        p, R = model.frame_pose(q, "lwr_arm_7_link")
        goal = {
            "link": "lwr_arm_7_link",
            "position": p.tolist(),
            "orientation": [float(v) for v in pin.Quaternion(R).coeffs()],
        }
        lines.append(json.dumps({"joints": list(ARM_JOINTS), "pose_goals": [goal]}))
    return lines


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, list[str], str]:
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.out.splitlines(), captured.err


def test_round_trip_from_a_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Each request line gets one response line, in order, with docs/protocol.md's fields plus
    `evaluations`, every joint in the solution, and the goals met."""
    path = tmp_path / "requests.jsonl"
    path.write_text("\n".join(_requests()) + "\n\n")  # a blank line is skipped
    code, out, err = _run(["ik", str(path)], capsys)
    assert code == 0 and err == ""
    assert len(out) == 3
    for line in out:
        response = json.loads(line)
        assert set(response) == PROTOCOL_FIELDS | {"evaluations"}
        assert response["ok"] is True and response["error_code"] == 0
        assert list(response["solution"]) == list(ALL_JOINTS)
        assert response["position_error"] <= 1e-5 and response["orientation_error"] <= 1e-5


def test_bad_lines_keep_the_stream_aligned(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Invalid JSON, an invalid request and an unknown link each get an error line in their
    place (documented error codes, the line number in the message); good lines are still
    answered; the command then exits 2 naming the bad lines."""
    good = _requests()[0]
    unknown = json.dumps({"position_goals": [{"link": "elbow_pad", "position": [0, 0, 1]}]})
    lines = [good, "{not json", json.dumps({"seed": {"FFJ9": 0.0}}), unknown, good]
    path = tmp_path / "requests.jsonl"
    path.write_text("\n".join(lines) + "\n")
    code, out, err = _run(["ik", str(path)], capsys)
    assert code == 2
    assert "2, 3, 4" in err and err.startswith("mtrc ik:")
    responses = [json.loads(line) for line in out]
    assert len(responses) == 5
    assert responses[0]["ok"] and responses[4]["ok"]
    assert responses[0]["solution"] == responses[4]["solution"]
    for number, response, code_expected in (
        (2, responses[1], IKErrorCode.BAD_REQUEST),
        (3, responses[2], IKErrorCode.BAD_REQUEST),
        (4, responses[3], IKErrorCode.UNKNOWN_NAME),
    ):
        assert response["ok"] is False and response["error_code"] == code_expected
        assert response["error"].startswith(f"line {number}: ")
    assert "FFJ9" in responses[2]["error"]
    assert "elbow_pad" in responses[3]["error"]


def test_missing_file_is_a_one_line_error(capsys: pytest.CaptureFixture[str]) -> None:
    """A requests file that cannot be read ends in one line on stderr and exit 2."""
    code, out, err = _run(["ik", "/nonexistent/requests.jsonl"], capsys)
    assert code == 2 and out == []
    assert err.startswith("mtrc ik: cannot read") and err.count("\n") == 1


def test_stdin_round_trip_is_reproducible() -> None:
    """`mtrc ik -` reads standard input; two runs answer with the same bits (except `ms`)."""
    text = "\n".join(_requests()) + "\n"
    runs = []
    for _ in range(2):
        result = subprocess.run(
            [sys.executable, "-m", "mtrc.cli", "ik", "-"],
            input=text,
            capture_output=True,
            text=True,
            check=True,
        )
        responses = [json.loads(line) for line in result.stdout.splitlines()]
        for response in responses:
            del response["ms"]
        runs.append(responses)
    assert len(runs[0]) == 3
    assert runs[0] == runs[1]
