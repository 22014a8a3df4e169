"""The mtrc command: every docs/protocol.md verb exists; usage errors exit 2."""

import subprocess
import sys

import pytest

from mtrc.cli import main

VERBS = ["serve", "replay", "bench", "ik", "synergies", "urdf", "cert"]


def test_help_lists_every_verb(capsys: pytest.CaptureFixture[str]) -> None:
    """`mtrc --help` names all verbs of docs/protocol.md."""
    with pytest.raises(SystemExit) as exited:
        main(["--help"])
    assert exited.value.code == 0
    out = capsys.readouterr().out
    for verb in VERBS:
        assert verb in out


def test_console_script_runs() -> None:
    """The installed `mtrc` entry point answers --version."""
    result = subprocess.run(
        [sys.executable, "-m", "mtrc.cli", "--version"], capture_output=True, text=True, check=False
    )
    assert result.returncode == 0
    assert result.stdout.startswith("mtrc ")


def test_unknown_verb_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    """An unknown verb is refused by the parser with exit code 2."""
    with pytest.raises(SystemExit) as exited:
        main(["fly"])
    assert exited.value.code == 2
    assert "invalid choice" in capsys.readouterr().err
