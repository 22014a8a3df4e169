"""The operator log: one INFO line per event a person running ``mtrc serve`` wants to see.

Lines go to the ``mtrc.operator`` logger; ``mtrc serve`` prints the ``mtrc`` loggers to stderr
(``configure``). What is logged (docs/operations.md, issue "an operator log"): a connection opening
and closing (client address, role), lease changes, an interlock drop and its cause, an IK failure
streak and its end, a hung IK worker, a flooding connection closed, recording problems. The
bridges' lost / back lines come from the Runtime's own logger at WARNING. Never the pairing token:
nothing here is given a URL or a query string.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Mapping
from typing import Any, Final

log = logging.getLogger("mtrc.operator")

STREAK_MIN: Final = 3
"""Failed IK answers in a row that make a streak worth a line."""

_HANDLER_NAME: Final = "mtrc-operator-stderr"


def configure(level: int = logging.INFO) -> None:
    """Print the ``mtrc`` loggers (the operator log among them) to stderr with a time stamp,
    once per process (idempotent)."""
    root = logging.getLogger("mtrc")
    if any(handler.get_name() == _HANDLER_NAME for handler in root.handlers):
        return
    handler = logging.StreamHandler(sys.stderr)
    handler.set_name(_HANDLER_NAME)
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    root.addHandler(handler)
    root.setLevel(level)


def connected(number: int, remote: str | None, role: str) -> None:
    log.info("session %d connected from %s as %s", number, remote or "an unknown address", role)


def disconnected(number: int, remote: str | None, role: str) -> None:
    log.info("session %d from %s closed (was %s)", number, remote or "an unknown address", role)


def lease(number: int, what: str) -> None:
    """A lease change of session ``number``: ``what`` says which (granted, given up, ...)."""
    log.info("controller lease: session %d %s", number, what)


def interlock_dropped(cause: str) -> None:
    """The effective interlock went from engaged to off because of ``cause``."""
    log.info("interlock dropped: %s; the robot stops", cause)


def flood_closed(number: int, frames: int, window_s: float) -> None:
    log.info(
        "session %d closed (1008): more than %d frames in %.0f s (message flood)",
        number,
        frames,
        window_s,
    )


def recording_stopped(number: int, why: str) -> None:
    log.warning("session %d: recording stopped (%s); the session goes on unrecorded", number, why)


def ik_worker_hung(seconds: float) -> None:
    log.warning(
        "IK worker did not answer a job for %.1f s: reported as failed, worker replaced", seconds
    )


class IKStreak:
    """Watches the IK outcomes (``state.ik``) and logs a streak of failures, once when it reaches
    ``STREAK_MIN`` and once when an answer succeeds again."""

    def __init__(self) -> None:
        self.failures = 0

    def note(self, status: Mapping[str, Any] | None) -> None:
        """One outcome: ``{ok, error_code, detail, ...}`` (``state.ik``)."""
        if status is None:
            return
        if status.get("ok"):
            if self.failures >= STREAK_MIN:
                log.info("IK answers again after %d failures in a row", self.failures)
            self.failures = 0
            return
        self.failures += 1
        if self.failures == STREAK_MIN:
            log.info(
                "IK failing: %d answers in a row not ok (error code %s: %s)",
                self.failures,
                status.get("error_code"),
                status.get("detail") or "no detail",
            )
