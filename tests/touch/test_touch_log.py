"""Touch logs: what a session writes reads back, a crash loses nothing, bad logs name the line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mtrc.errors import BadMessageError
from mtrc.touch.log import (
    MAX_RAW_BYTES,
    LogFormatError,
    TouchLogWriter,
    cut_raw,
    read_log_header,
    read_touch_log,
)
from mtrc.touch.protocol import (
    Heartbeat,
    Hello,
    Pointers,
    decode_frame,
    parse_client_message,
    validate_client_object,
)

HELLO = '{"type":"hello","t":5,"v":1,"width":1280,"height":800,"px_per_mm":5.2,"dpr":2}'
DOWN = '{"type":"pointers","t":20,"events":[{"id":1,"phase":"down","x":10,"y":20}]}'
BAD = '{"type":"pointers","t":30,"events":[{"id":1,"phase":"move","x":NaN,"y":20}]}'
BEAT = '{"type": "heartbeat", "t": 40.5}'


def record(writer: TouchLogWriter, raw: str | bytes, rt_ms: float) -> None:
    """Log a received frame as the session hub does: the message with ``rt``, or ``invalid``
    (then raise the validation error)."""
    try:
        obj = decode_frame(raw)
        validate_client_object(obj)
    except BadMessageError as error:
        writer.write_invalid(raw, error.detail, rt_ms)
        raise
    writer.write_message(obj, rt_ms)


def write_session(path: Path) -> None:
    with TouchLogWriter(path, header={"created": "2024-01-01T00:00:00Z", "mtrc": "0.1.0"}) as w:
        record(w, HELLO, 1000.0)
        record(w, DOWN, 1016)
        with pytest.raises(BadMessageError):
            record(w, BAD, 1032.5)
        record(w, BEAT, 1050.0)


def test_written_session_reads_back(tmp_path: Path) -> None:
    """Every recorded frame reads back in order, with rt driving the time, invalid ones kept."""
    path = tmp_path / "logs" / "session.jsonl"
    write_session(path)
    entries = list(read_touch_log(path))
    assert [(e.line, e.index) for e in entries] == [(2, 0), (3, 1), (4, 2), (5, 3)]
    assert [e.time_ms for e in entries] == [1000.0, 1016.0, 1032.5, 1050.0]
    assert entries[0].message == parse_client_message(HELLO)
    assert isinstance(entries[0].message, Hello) and entries[0].rt == 1000.0
    assert isinstance(entries[1].message, Pointers)
    assert entries[2].message is None and entries[2].invalid is not None
    assert entries[2].invalid.raw == BAD
    assert entries[2].invalid.t == 1032.5
    assert entries[2].invalid.error.startswith("pointers.events[0].x: must be a finite number")
    assert isinstance(entries[3].message, Heartbeat) and entries[3].message.t == 40.5
    header = read_log_header(path)
    assert header == {"type": "log", "v": 1, "created": "2024-01-01T00:00:00Z", "mtrc": "0.1.0"}


def test_lines_are_the_frames_as_received_plus_rt(tmp_path: Path) -> None:
    """A message line is the received JSON object, keys in order, compact, with rt appended."""
    path = tmp_path / "s.jsonl"
    write_session(path)
    lines = path.read_text(encoding="utf-8").splitlines()
    assert lines[1] == HELLO[:-1] + ',"rt":1000.0}'
    assert lines[4] == '{"type":"heartbeat","t":40.5,"rt":1050.0}'
    assert json.loads(lines[3]) == {
        "type": "invalid",
        "t": 1032.5,
        "raw": BAD,
        "error": json.loads(lines[3])["error"],
    }


def test_writing_is_deterministic(tmp_path: Path) -> None:
    """The same frames at the same times give the same bytes."""
    write_session(tmp_path / "a.jsonl")
    write_session(tmp_path / "b.jsonl")
    assert (tmp_path / "a.jsonl").read_bytes() == (tmp_path / "b.jsonl").read_bytes()


def test_log_without_rt_is_driven_by_t(tmp_path: Path) -> None:
    """A hand-written log without rt and without header is driven by the messages' t."""
    path = tmp_path / "hand.jsonl"
    path.write_text(HELLO + "\n" + DOWN + "\n", encoding="utf-8")
    entries = list(read_touch_log(path))
    assert [(e.line, e.index, e.time_ms, e.rt) for e in entries] == [
        (1, 0, 5.0, None),
        (2, 1, 20.0, None),
    ]
    assert read_log_header(path) is None


def test_crash_mid_session_keeps_every_line_written(tmp_path: Path) -> None:
    """A session whose writer was never closed reads back up to its last line."""
    path = tmp_path / "crash.jsonl"
    writer = TouchLogWriter(path, header={})
    record(writer, HELLO, 1.0)
    record(writer, DOWN, 2.0)
    # No close: another reader sees every line already received.
    entries = list(read_touch_log(path))
    assert [e.time_ms for e in entries] == [1.0, 2.0]
    writer.close()


def test_torn_last_line_is_skipped(tmp_path: Path) -> None:
    """A final line cut off mid-write (no newline, not JSON) is ignored; the rest replays."""
    path = tmp_path / "torn.jsonl"
    with TouchLogWriter(path) as writer:
        record(writer, HELLO, 1.0)
        record(writer, DOWN, 2.0)
    with path.open("a", encoding="utf-8") as file:
        file.write('{"type":"pointers","t":30,"ev')
    assert [e.line for e in read_touch_log(path)] == [1, 2]


def test_invalid_frames_are_cut_at_4_kib(tmp_path: Path) -> None:
    """A huge or multi-byte invalid frame is kept cut to 4 KiB, never mid-character."""
    path = tmp_path / "big.jsonl"
    huge = "é" * 5000  # 10000 bytes of UTF-8
    with TouchLogWriter(path) as writer:
        record(writer, HELLO, 1.0)
        with pytest.raises(BadMessageError):
            record(writer, huge, 2.0)
        with pytest.raises(BadMessageError):
            record(writer, b"\xff\xfe{", 3.0)
    invalid = [e.invalid for e in read_touch_log(path) if e.invalid is not None]
    assert invalid[0].raw == "é" * (MAX_RAW_BYTES // 2)
    assert invalid[0].error.startswith("frame is not valid JSON")
    assert invalid[1].error == "frame is not UTF-8 text"
    assert len(cut_raw("a" * 5000)) == MAX_RAW_BYTES


def test_any_text_can_be_logged_and_read_back(tmp_path: Path) -> None:
    """Non-ASCII text in a refused frame is logged and reads back; unpaired surrogates (which
    no UTF-8 file can hold) are dropped instead of crashing the recording."""
    path = tmp_path / "text.jsonl"
    with TouchLogWriter(path) as writer:
        record(writer, HELLO, 1.0)
        with pytest.raises(BadMessageError):
            record(writer, '{"type":"héllo\ud800","t":0}', 2.0)
        writer.write_invalid("broken \ud800 text", "why", 3.0)
    assert path.read_bytes().isascii()
    invalid = [e.invalid for e in read_touch_log(path) if e.invalid is not None]
    assert invalid[0].raw == '{"type":"héllo","t":0}'  # the unpaired surrogate dropped
    assert invalid[1].raw == "broken  text"


def test_blank_lines_at_the_end_are_ignored(tmp_path: Path) -> None:
    """Trailing blank lines (an editor's doing) do not make a log unreadable."""
    path = tmp_path / "trailing.jsonl"
    path.write_text(HELLO + "\n\n\n", encoding="utf-8")
    assert [e.line for e in read_touch_log(path)] == [1]


def test_writer_refuses_what_would_make_a_bad_log(tmp_path: Path) -> None:
    """The writer refuses reserved header keys, an rt on a message and non-finite times."""
    with pytest.raises(ValueError):
        TouchLogWriter(tmp_path / "h.jsonl", header={"v": 2})
    with TouchLogWriter(tmp_path / "w.jsonl") as writer:
        with pytest.raises(ValueError):
            writer.write_message({"type": "heartbeat", "t": 0, "rt": 1}, 1.0)
        with pytest.raises(ValueError):
            writer.write_message({"type": "heartbeat", "t": 0}, float("nan"))
        with pytest.raises(ValueError):
            writer.write_invalid("x", "why", -1.0)
    with pytest.raises(ValueError):
        writer.write_invalid("x", "why", 1.0)


@pytest.mark.parametrize(
    ("lines", "line", "hint"),
    [
        ([HELLO, "{not json"], 2, "not valid JSON"),
        ([HELLO, "[1, 2]"], 2, "must be a JSON object"),
        ([HELLO, DOWN, '{"type":"helo","t":30}'], 3, 'unknown message type "helo"'),
        ([HELLO, BAD], 2, "pointers.events[0].x: must be a finite number (got NaN)"),
        ([HELLO, '{"type":"log","v":1}'], 2, "header is only allowed on line 1"),
        (['{"type":"log","v":2}', HELLO], 1, "unsupported log version"),
        ([DOWN, HELLO], 1, "first message must be a hello"),
        ([HELLO[:-1] + ',"rt":NaN}'], 1, "rt must be a finite number"),
        ([HELLO[:-1] + ',"rt":true}'], 1, "rt must be a finite number"),
        ([HELLO[:-1] + ',"rt":-3}'], 1, "rt must be >= 0"),
        ([HELLO[:-1] + ',"rt":100}', DOWN[:-1] + ',"rt":99}'], 2, "time goes backwards"),
        ([HELLO, '{"type":"invalid","t":5,"raw":"x"}'], 2, "malformed invalid record: error"),
        ([HELLO, "", DOWN], 2, "empty line"),
        ([HELLO, "", " ", DOWN], 2, "empty line"),
        ([HELLO, "{}"], 2, "no 'type'"),
    ],
)
def test_malformed_logs_name_the_line(
    tmp_path: Path, lines: list[str], line: int, hint: str
) -> None:
    """A log that cannot be replayed raises a LogFormatError naming its 1-based line."""
    path = tmp_path / "bad.jsonl"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    with pytest.raises(LogFormatError) as caught:
        list(read_touch_log(path))
    error = caught.value
    assert error.line == line and error.data["line"] == line
    assert error.detail.startswith(f"line {line}: "), error.detail
    assert hint in error.detail, error.detail
    assert "\n" not in error.detail
    assert isinstance(error, BadMessageError)


def test_invalid_records_may_precede_hello(tmp_path: Path) -> None:
    """Frames refused before the first hello are kept; the first message is still a hello."""
    path = tmp_path / "early.jsonl"
    path.write_text(
        '{"type":"invalid","t":1,"raw":"junk","error":"frame is not valid JSON"}\n'
        + HELLO[:-1]
        + ',"rt":2}\n',
        encoding="utf-8",
    )
    entries = list(read_touch_log(path))
    assert [(e.index, e.message is None) for e in entries] == [(0, True), (1, False)]
