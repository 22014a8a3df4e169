"""Settings for the whole suite.

Hypothesis runs derandomised (the same examples on every run and machine, so CI's verdict does
not depend on luck), without its per-example deadline and without the "input generation is slow"
health check: both measure the machine's speed, and the suite must pass on a loaded 2-core
machine. Examples still shrink and fail as usual; a test's own ``@settings`` refines these.

Markers (registered in pyproject.toml), given here by path (``MARKS``): ``browser`` (the page in
Debian's chromium), ``bridges`` (a bridge against its loopback peer) and ``slow`` (browsers,
servers or processes started, long replays and builds: each file 15 s or more on a loaded
2-core machine). ``pytest -m "not slow"`` is the fast inner loop; ``make test`` runs them all.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Final

import pytest
from hypothesis import HealthCheck, settings

if TYPE_CHECKING:
    from mtrc.kinematics.model import RobotModel


settings.register_profile(
    "mtrc",
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    database=None,
)
settings.load_profile("mtrc")


@pytest.fixture(scope="session")
def model() -> RobotModel:
    """The robot model, built once for the whole run; a module may define its own."""
    from mtrc.kinematics.model import RobotModel

    return RobotModel.build()


TESTS: Final = Path(__file__).resolve().parent

MARKS: Final[dict[str, tuple[str, ...]]] = {
    "web/": ("browser", "slow"),
    "bridges/": ("bridges",),
    "bridges/test_serve_e2e.py": ("slow",),
    "bridges/test_serve_mujoco.py": ("slow",),
    "bridges/test_ros1_bridge.py": ("slow",),
    "bench/": ("slow",),
    "offline/test_synergy_build.py": ("slow",),
    "logs/test_replay_logs.py": ("slow",),
    "kinematics/test_ik_cli.py": ("slow",),
    "robot/test_stopping.py": ("slow",),
    "robot/test_mujoco_robot.py": ("slow",),
    "server/test_attacks.py": ("slow",),
    "server/test_ik_worker.py": ("slow",),
    "server/test_app_bad_input.py": ("slow",),
    "server/test_app_messages.py": ("slow",),
    "server/test_app_lifecycle.py": ("slow",),
    "server/test_operator_log.py": ("slow",),
    "test_cli_errors.py": ("slow",),
}
"""Test paths (a folder ends in ``/``) under tests/ and the markers of every test in them."""


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Give each test the markers of ``MARKS`` that its file falls under."""
    for item in items:
        where = item.path.resolve().relative_to(TESTS).as_posix()
        for prefix, marks in MARKS.items():
            if where == prefix or (prefix.endswith("/") and where.startswith(prefix)):
                for mark in marks:
                    item.add_marker(mark)
