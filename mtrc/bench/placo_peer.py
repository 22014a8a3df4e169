"""The placo peer: its own environment (``.venv-peers/``) and a worker process speaking JSON.

placo 0.10.2's wheel requires pin 3.8.0, mtrc requires pin 4, so placo cannot share mtrc's
environment. On first use the benchmark creates ``.venv-peers/`` at the repository root (or at
``$MTRC_PEERS_VENV``) with the versions locked in ``peers-constraints.txt`` beside this module,
showing pip's progress on stderr; later runs reuse it while the lock file and the Python version
are unchanged. The worker (``placo_worker.py``) runs there; it receives the same goals and seeds
as every other solver and measures its own solve times.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import numpy as np

from mtrc.bench.problems import BASE_SEED, Goals, Problem, Vector
from mtrc.bench.solvers import Answer, SolverUnavailableError, UnsupportedProblemError
from mtrc.names import ALL_JOINTS

if TYPE_CHECKING:
    from mtrc.kinematics.model import RobotModel

HERE = Path(__file__).resolve().parent
LOCK_FILE = HERE / "peers-constraints.txt"
WORKER = HERE / "placo_worker.py"
PLACO_REQUIREMENT = "placo==0.10.2"
ENV_VARIABLE = "MTRC_PEERS_VENV"
STAMP = ".mtrc-peers-stamp"
KEEP = {".lock", ".gitignore", STAMP}

Progress = Callable[[str], None]


def peers_env_dir() -> Path:
    """Where the peers' environment lives: ``$MTRC_PEERS_VENV``, else the repository root."""
    configured = os.environ.get(ENV_VARIABLE)
    if configured:
        return Path(configured)
    root = HERE.parents[1]
    if (root / "pyproject.toml").is_file():
        return root / ".venv-peers"
    return Path.home() / ".cache" / "mtrc" / "venv-peers"


def _stamp() -> str:
    digest = hashlib.sha256(LOCK_FILE.read_bytes())
    digest.update(f"{sys.version_info.major}.{sys.version_info.minor}".encode())
    digest.update(PLACO_REQUIREMENT.encode())
    return digest.hexdigest()


def env_python(directory: Path) -> Path:
    """The interpreter of the environment in ``directory``."""
    return directory / "bin" / "python"


@contextlib.contextmanager
def _locked(directory: Path) -> Iterator[None]:
    directory.mkdir(parents=True, exist_ok=True)
    with open(directory / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _run(command: list[str], progress: Progress) -> None:
    """Run ``command``, passing its output on as progress lines; raise on failure."""
    process = subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1
    )
    assert process.stdout is not None
    tail: list[str] = []
    for raw in process.stdout:
        line = raw.rstrip()
        if line and not line.startswith("WARNING: Location"):
            progress(f"  {line}")
            tail = [*tail[-4:], line]
    if process.wait() != 0:
        raise SolverUnavailableError(
            f"`{' '.join(command[:4])} ...` failed: {' | '.join(tail) or 'no output'}"
        )


def ensure_peers_env(progress: Progress, directory: Path | None = None) -> Path:
    """Create or update the peers' environment if needed; return its interpreter."""
    directory = directory if directory is not None else peers_env_dir()
    try:
        return _ensure(directory, progress)
    except OSError as error:
        raise SolverUnavailableError(
            f"cannot set up the peers' environment in {directory}: {error}"
        ) from error


def _ensure(directory: Path, progress: Progress) -> Path:
    stamp = _stamp()
    with _locked(directory):
        stamp_file = directory / STAMP
        python = env_python(directory)
        if python.exists() and stamp_file.exists() and stamp_file.read_text().strip() == stamp:
            return python
        progress(f"setting up the peers' environment in {directory} (once; about 30 s) ...")
        (directory / ".gitignore").write_text("# created by mtrc bench: not for git\n*\n")
        stamp_file.unlink(missing_ok=True)
        for entry in directory.iterdir():
            if entry.name not in KEEP:
                if entry.is_dir() and not entry.is_symlink():
                    shutil.rmtree(entry)
                else:
                    entry.unlink()
        _run([sys.executable, "-m", "venv", str(directory)], progress)
        pip = [str(python), "-m", "pip", "install", "--disable-pip-version-check"]
        _run([*pip, "-c", str(LOCK_FILE), PLACO_REQUIREMENT], progress)
        stamp_file.write_text(stamp + "\n")
        progress("peers' environment ready")
        return python


class PlacoSolver:
    """placo (Rhoban), run in the peers' environment through ``placo_worker.py``."""

    name = "placo"

    def __init__(self, model: RobotModel, progress: Progress, python: Path | None = None) -> None:
        from mtrc.kinematics.description import urdf_text

        self._stderr: IO[str] = tempfile.TemporaryFile("w+")  # noqa: SIM115 (closed in close())
        self._urdf = tempfile.NamedTemporaryFile("w", suffix=".urdf", delete=False)  # noqa: SIM115
        self._process: subprocess.Popen[str] | None = None
        try:
            interpreter = python if python is not None else ensure_peers_env(progress)
            self._urdf.write(urdf_text())
            self._urdf.close()
            self._process = subprocess.Popen(
                [str(interpreter), str(WORKER)],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=self._stderr,
                text=True,
                bufsize=1,
            )
            hello = self._call({"op": "hello", "urdf": self._urdf.name, "joints": ALL_JOINTS})
            self.versions: dict[str, str] = dict(hello.get("versions", {}))
        except BaseException:
            self.close()
            raise

    def _call(self, message: dict[str, Any]) -> dict[str, Any]:
        process = self._process
        if process is None or process.stdin is None or process.stdout is None:
            raise SolverUnavailableError("the placo worker is not running")
        try:
            process.stdin.write(json.dumps(message) + "\n")
            process.stdin.flush()
            line = process.stdout.readline()
        except (BrokenPipeError, OSError):
            line = ""
        if not line:
            self._stderr.seek(0)
            last = [s for s in self._stderr.read().strip().splitlines() if s][-1:]
            raise SolverUnavailableError(
                f"the placo worker stopped ({' '.join(last) or 'no message'})"
            )
        reply: dict[str, Any] = json.loads(line)
        if "error" in reply:  # the worker lives on: this problem fails, the next may not
            raise RuntimeError(f"the placo worker failed: {reply['error']}")
        return reply

    def prepare(self, problem: Problem) -> None:
        reply = self._call(
            {
                "op": "problem",
                "name": problem.name,
                "movable": list(problem.movable),
                "fixed": problem.fixed.tolist(),
                "goals": problem.samples[0].goals.to_json(),
                "budget_s": problem.budget_s,
                "tolerance_m": problem.tolerance_m,
                "tolerance_rad": problem.tolerance_rad,
                "seed": BASE_SEED,
            }
        )
        if "unsupported" in reply:
            raise UnsupportedProblemError(str(reply["unsupported"]))

    def solve(self, goals: Goals, seed: Vector, index: int) -> Answer:
        reply = self._call(
            {"op": "solve", "goals": goals.to_json(), "seed": seed.tolist(), "index": index}
        )
        return Answer(np.array(reply["q"], dtype=float), float(reply["ms"]), float(reply["cpu_ms"]))

    def close(self) -> None:
        process, self._process = self._process, None
        if process is not None:
            with contextlib.suppress(OSError, ValueError):
                assert process.stdin is not None
                process.stdin.write(json.dumps({"op": "quit"}) + "\n")
                process.stdin.close()
            try:
                process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
            if process.stdout is not None:
                process.stdout.close()
        self._stderr.close()
        with contextlib.suppress(OSError):
            os.unlink(self._urdf.name)
