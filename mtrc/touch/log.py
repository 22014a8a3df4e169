"""Touch logs (docs/protocol.md "Touch log"): JSON Lines of the client messages a server received.

Line 1 may be a header ``{"type": "log", "v": 1, ...free metadata}``. Every other line is one
client message as received (its JSON object, keys in the order received), plus ``rt``, the
server's receive time [ms]; or, for a frame that failed validation,
``{"type": "invalid", "t": SERVER_MS, "raw": "<frame cut at 4 KiB>", "error": "<why>"}``.
Lines are compact ASCII JSON (non-ASCII characters escaped).
The first message is a ``hello`` (``invalid`` records may come before it: they are what a live
server received and refused). Lines are written compactly (``separators=(",", ":")``), one
``write`` and ``flush`` each, so a crash of the server loses nothing already written.

Reading yields one ``LogEntry`` per line but the header. Replay drives its clock from ``rt``
where present, else ``t``; those times must not go backwards (a ``LogFormatError`` names the
line). A final line without its newline that is not JSON is the remains of a torn write and is
skipped, and so are blank lines at the end of the file; any other malformed line (a blank one
included) raises ``LogFormatError`` with its 1-based line number.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import IO, Annotated, Any, Final, Literal

from pydantic import BaseModel, ConfigDict, Field, Strict, ValidationError

from mtrc.errors import BadMessageError
from mtrc.touch.protocol import (
    MAX_FRAME_BYTES,
    ClientMessage,
    Hello,
    decode_frame,
    validate_client_object,
)

LOG_VERSION: Final = 1
"""The header's ``v``."""

MAX_RAW_BYTES: Final = 4096
"""An invalid frame is kept cut to this many bytes of UTF-8 (docs/protocol.md: 4 KiB)."""

MAX_LINE_BYTES: Final = 4 * MAX_FRAME_BYTES
"""Longest line read [bytes]: a logged frame plus ``rt``, re-encoded, with room to spare."""


class LogFormatError(BadMessageError):
    """A touch-log line that cannot be replayed; ``line`` is its 1-based number.

    ``detail`` starts with ``line N:``; ``mtrc replay`` prints it and exits 2.
    """

    def __init__(self, line: int, problem: str) -> None:
        super().__init__(f"line {line}: {problem}", line=line)
        self.line = line


class InvalidRecord(BaseModel):
    """A logged frame that failed validation; replay skips it."""

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)

    type: Literal["invalid"] = "invalid"
    t: Annotated[float, Strict(), Field(allow_inf_nan=False, ge=0.0)]
    """Server receive time [ms]."""
    raw: str
    """The frame, cut at ``MAX_RAW_BYTES``."""
    error: str
    """Why it was refused."""


@dataclass(frozen=True, slots=True)
class LogEntry:
    """One line of a touch log (the header excepted).

    Attributes:
        line: 1-based line number in the file.
        index: the replay output's ``in``: lines counted from 0, the header not counted.
        message: the client message, or None for an ``invalid`` record.
        invalid: the ``invalid`` record, or None for a message.
        time_ms: the time that drives the replay clock [ms]: ``rt`` where present, else ``t``.
        rt: the server receive time [ms] where recorded.
    """

    line: int
    index: int
    message: ClientMessage | None
    invalid: InvalidRecord | None
    time_ms: float
    rt: float | None = None


def _dumps(obj: Any) -> str:
    """Compact, ASCII-only JSON (escapes keep any string, even a lone surrogate, writable)."""
    return json.dumps(obj, separators=(",", ":"), ensure_ascii=True, allow_nan=False)


def cut_raw(raw: str | bytes) -> str:
    """The frame as text (undecodable bytes replaced), cut to at most ``MAX_RAW_BYTES`` bytes of
    UTF-8, never mid-character."""
    text = raw if isinstance(raw, str) else bytes(raw).decode("utf-8", "replace")
    data = text.encode("utf-8", "surrogatepass")
    return data[:MAX_RAW_BYTES].decode("utf-8", "ignore")


def _finite_ms(value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{what} must be a finite number of milliseconds, got {value!r}")
    if value < 0:
        raise ValueError(f"{what} must be >= 0 ms, got {value!r}")
    return float(value)


class TouchLogWriter:
    """Appends a session's frames to a JSONL touch log, one flushed line each.

    Args:
        path: the log file; created (with missing parent directories), or appended to.
        header: free metadata for the header line ``{"type": "log", "v": 1, ...}``; None writes
            no header. It must not contain ``type`` or ``v`` and must be JSON-serialisable.
    """

    def __init__(self, path: str | Path, header: Mapping[str, Any] | None = None) -> None:
        self.path = Path(path)
        if header is not None and ({"type", "v"} & set(header)):
            raise ValueError("header metadata must not contain 'type' or 'v'")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: IO[str] | None = self.path.open("a", encoding="utf-8", newline="\n")
        if header is not None:
            self._line({"type": "log", "v": LOG_VERSION, **header})

    def write_message(self, message: Mapping[str, Any], rt_ms: float) -> None:
        """Log a valid message's JSON object as received, with ``rt`` [ms] added at the end."""
        if "rt" in message:
            raise ValueError("a received message cannot carry 'rt'; it fails validation")
        self._line({**message, "rt": _finite_ms(rt_ms, "rt")})

    def write_invalid(self, raw: str | bytes, error: str, t_ms: float) -> None:
        """Log a frame that failed validation, received at ``t_ms`` [ms, server clock]."""
        record = {"type": "invalid", "t": _finite_ms(t_ms, "t"), "raw": cut_raw(raw)}
        self._line({**record, "error": error})

    def close(self) -> None:
        """Close the file; further writes raise ValueError."""
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> TouchLogWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def _line(self, obj: Mapping[str, Any]) -> None:
        if self._file is None:
            raise ValueError(f"touch log {self.path} is closed")
        self._file.write(_dumps(obj) + "\n")
        self._file.flush()


def read_log_header(path: str | Path) -> dict[str, Any] | None:
    """The header line's object, or None if the log has none.

    Raises:
        LogFormatError: the first line is not JSON.
        OSError: the file cannot be read.
    """
    with Path(path).open("rb") as file:
        first = file.readline()
    if not first.strip():
        return None
    try:
        obj = decode_frame(first, max_bytes=MAX_LINE_BYTES)
    except BadMessageError as error:
        raise LogFormatError(1, error.detail) from None
    return obj if isinstance(obj, dict) and obj.get("type") == "log" else None


def read_touch_log(path: str | Path) -> Iterator[LogEntry]:
    """Read a touch log line by line (lazily; errors surface when their line is reached).

    Raises:
        LogFormatError: a line is not JSON, not an object, a message of unknown type or that
            fails validation, a malformed ``invalid`` record, a header anywhere but line 1 or
            of another version, the first message is not ``hello``, an ``rt`` is not a finite
            number >= 0, or the time goes backwards.
        OSError: the file cannot be read.
    """
    index = 0
    seen_hello = False
    last_ms = -math.inf
    blank: int | None = None
    with Path(path).open("rb") as file:
        for number, data in enumerate(file, start=1):
            if not data.strip():
                blank = number if blank is None else blank
                continue
            if blank is not None:
                raise LogFormatError(blank, "empty line; every line must be one JSON object")
            entry = _read_line(number, data, index, torn_ok=not data.endswith(b"\n"))
            if entry is None:
                continue
            if entry.message is not None:
                if not seen_hello and not isinstance(entry.message, Hello):
                    raise LogFormatError(
                        number, f"the first message must be a hello, not {entry.message.type}"
                    )
                seen_hello = True
            if entry.time_ms < last_ms:
                raise LogFormatError(
                    number,
                    f"time goes backwards ({entry.time_ms} ms after {last_ms} ms); "
                    "lines must be in arrival order",
                )
            last_ms = entry.time_ms
            index += 1
            yield entry


def _read_line(number: int, data: bytes, index: int, torn_ok: bool) -> LogEntry | None:
    """One non-blank line as an entry; None for the header and a torn final line."""
    try:
        obj = decode_frame(data, max_bytes=MAX_LINE_BYTES)
    except BadMessageError as error:
        if torn_ok:
            return None
        raise LogFormatError(number, error.detail) from None
    if not isinstance(obj, dict):
        raise LogFormatError(number, "a log line must be a JSON object")
    kind = obj.get("type")
    if kind == "log":
        if number != 1:
            raise LogFormatError(number, "a log header is only allowed on line 1")
        if obj.get("v") != LOG_VERSION or type(obj.get("v")) is not int:
            raise LogFormatError(
                number, f"unsupported log version {obj.get('v')!r}; expected {LOG_VERSION}"
            )
        return None
    if kind == "invalid":
        try:
            record = InvalidRecord.model_validate(obj)
        except ValidationError as error:
            first = error.errors(include_url=False)[0]
            where = ".".join(str(part) for part in first["loc"]) or "record"
            raise LogFormatError(
                number, f"malformed invalid record: {where}: {first['msg'].lower()}"
            ) from None
        return LogEntry(number, index, None, record, record.t)
    rt: float | None = None
    if "rt" in obj:
        obj = dict(obj)
        value = obj.pop("rt")
        try:
            rt = _finite_ms(value, "rt")
        except ValueError as error:
            raise LogFormatError(number, str(error)) from None
    try:
        message = validate_client_object(obj)
    except BadMessageError as error:
        raise LogFormatError(number, error.detail) from None
    return LogEntry(number, index, message, None, rt if rt is not None else message.t, rt)
