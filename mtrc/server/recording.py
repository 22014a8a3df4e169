"""Session recording: one touch log (docs/protocol.md "Touch log") per websocket connection.

Files are ``DIR/session-YYYYMMDD-HHMMSS-NNNN.jsonl`` (UTC, NNNN the connection's number in this
server's life), written line by line by ``mtrc.touch.log.TouchLogWriter`` so that a crash loses
nothing already received. Retention deletes only files of that name: those older than
``keep_days`` and, beyond ``keep_files``, the oldest.
"""

from __future__ import annotations

import logging
import re
import tempfile
import time
from collections.abc import Collection, Mapping
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Final

from mtrc import __version__
from mtrc.errors import ConfigError
from mtrc.touch.log import TouchLogWriter

_log = logging.getLogger(__name__)

LOG_NAME: Final = re.compile(r"^session-\d{8}-\d{6}-\d{4,}(-\d+)?\.jsonl$")
"""The names of session logs, the only files retention ever deletes."""


def check_record_dir(directory: Path) -> None:
    """Make sure session logs can be written into ``directory`` (created when missing) by
    writing and deleting a probe file there.

    Raises:
        ConfigError: it is a file, cannot be created, or is not writable (one line naming it,
            for ``mtrc serve --record``).
    """
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise ConfigError(f"--record {directory}: not a directory (session logs go into one)")
    try:
        directory.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=directory, prefix=".mtrc-probe-"):
            pass
    except OSError as error:
        why = error.strerror or str(error)
        raise ConfigError(
            f"--record {directory}: cannot write session logs there ({why})"
        ) from None


class Recorder:
    """Opens a touch log per session under ``directory`` and prunes old ones.

    Args:
        directory: where logs go (created when needed).
        keep_days: logs older than this [days] are deleted by ``prune``; 0 keeps all.
        keep_files: at most this many logs are kept by ``prune``; 0 keeps all.
        metadata: free fields for every log's header (e.g. the settings).
    """

    def __init__(
        self,
        directory: Path,
        keep_days: float = 30.0,
        keep_files: int = 1000,
        metadata: Mapping[str, Any] | None = None,
    ) -> None:
        self.directory = Path(directory)
        self.keep_days = keep_days
        self.keep_files = keep_files
        self.metadata = dict(metadata or {})
        self._count = 0

    def open(self, remote: str | None = None) -> TouchLogWriter:
        """A new log for the next session; its header carries the creation time (UTC, ISO 8601),
        mtrc's version, the session number, the peer's address and ``metadata``."""
        self._count += 1
        created = datetime.now(UTC)
        stem = f"session-{created:%Y%m%d-%H%M%S}-{self._count:04d}"
        path = self.directory / f"{stem}.jsonl"
        suffix = 1
        while path.exists():
            path = self.directory / f"{stem}-{suffix}.jsonl"
            suffix += 1
        header = {
            "created": created.isoformat(timespec="milliseconds"),
            "mtrc": __version__,
            "session": self._count,
            "remote": remote,
            **self.metadata,
        }
        return TouchLogWriter(path, header=header)

    def logs(self) -> list[Path]:
        """The session logs in ``directory``, oldest first (by modification time)."""
        if not self.directory.is_dir():
            return []
        found = [p for p in self.directory.iterdir() if p.is_file() and LOG_NAME.match(p.name)]
        return sorted(found, key=lambda p: (p.stat().st_mtime, p.name))

    def prune(self, keep: Collection[Path] = ()) -> list[Path]:
        """Delete logs beyond the retention, never those in ``keep`` (open ones); return them."""
        kept = set(keep)
        logs = [p for p in self.logs() if p not in kept]
        doomed: list[Path] = []
        if self.keep_days > 0:
            cutoff = time.time() - self.keep_days * 86400.0
            doomed = [p for p in logs if p.stat().st_mtime < cutoff]
        if self.keep_files > 0:
            alive = [p for p in logs if p not in doomed]
            excess = len(alive) + len(kept) - self.keep_files
            if excess > 0:
                doomed += alive[:excess]
        removed = []
        for path in doomed:
            try:
                path.unlink()
                removed.append(path)
            except OSError as error:
                _log.warning("cannot delete old session log %s: %s", path, error)
        return removed
