"""Websocket sessions: the controller lease, observers, limits, recording, state fan-out.

``Hub`` holds every open ``Session`` and the one controller lease; it is driven from the server's
single asyncio event loop and never blocks it: frames are handled synchronously as they arrive,
and each session sends from its own task, so a slow client delays only itself.

Rules (docs/protocol.md "Websocket"):

- A session starts as an observer. ``control take`` grants the lease when no one holds it (and no
  other page's lease is kept for its reconnection); ``control`` with ``take: false`` gives it up.
- The controller's messages go to ``Runtime.handle``; an observer may send only ``hello``,
  ``control`` and ``heartbeat`` (its heartbeats only set its own ``ack_t``); anything else gets
  ``not_controller``.
- When the controller's socket closes or it gives the lease up, ``Runtime.controller_lost`` stops
  the robot at once. A controller that had sent a ``client_id`` keeps its lease for
  ``reconnect_s``: a new socket whose ``hello`` carries that id gets it back, anyone else is
  refused meanwhile.
- Each frame costs a token of the session's ``RateLimiter``; refused frames are dropped
  unread, get one ``rate_limited`` error per run and are counted (``DropTally``); a connection
  sending more than twice its rate over one second (``FloodWatch``) is closed with 1008, whatever
  its role. Frames longer than ``MAX_FRAME_BYTES`` are refused (``bad_message``); far longer
  ones (``HARD_MAX_FRAME_BYTES``) close the socket with 1009.
- Before a session's first valid ``hello``, every other message gets ``bad_message`` ("hello
  first") and changes nothing, so every recorded log starts with ``hello`` and replays.
- Every frame is recorded: valid messages as received with ``rt``, the rest (malformed, before
  ``hello``, or an observer's robot command) as ``invalid`` lines, which replay skips, so a log
  replays what the Runtime actually received; frames dropped for the rate as one ``invalid``
  summary line per second. A recording that fails (disk full) stops: the session goes on
  unrecorded, the page gets an ``error`` frame (``recording_stopped``) and ``state.recording``
  says why; the operator log says so once.

Times: ``now`` in seconds [s] on the server's clock; ``t``, ``rt`` and ``ack_t`` in ms.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import errno
import logging
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Final, Literal, Protocol

from mtrc.errors import BadMessageError, MtrcError, RefusedError
from mtrc.server import oplog
from mtrc.server.limits import FLOOD_WINDOW_S, DropTally, FloodWatch, RateLimiter
from mtrc.server.recording import Recorder
from mtrc.server.wire import StateFrame, dumps
from mtrc.touch.log import TouchLogWriter
from mtrc.touch.protocol import (
    MAX_FRAME_BYTES,
    ClientMessage,
    Control,
    Heartbeat,
    Hello,
    decode_frame,
    validate_client_object,
)
from mtrc.touch.server_messages import StateSnapshot, error_frame

_log = logging.getLogger(__name__)

HARD_MAX_FRAME_BYTES: Final = 16 * MAX_FRAME_BYTES
"""A frame longer than this [bytes] closes the socket (1009); the server's websocket layer is
configured with the same limit."""

OUTBOX_LIMIT: Final = 64
"""Error frames queued for a client that does not read; more are dropped."""

OBSERVER_TYPES: Final = frozenset({"hello", "control", "heartbeat"})
"""The messages an observer may send."""

CLOSE_POLICY: Final = 1008
CLOSE_TOO_BIG: Final = 1009
CLOSE_GOING_AWAY: Final = 1001

Role = Literal["controller", "observer"]


class NotControllerError(RefusedError):
    """A message only the controller may send, from an observer."""

    code = "not_controller"


class RateLimitedError(MtrcError):
    """A message beyond the connection's rate limit; it was dropped."""

    code = "rate_limited"


class RecordingStoppedError(MtrcError):
    """The session's touch log could not be written; the session goes on unrecorded."""

    code = "recording_stopped"


class RuntimeLike(Protocol):
    """What the hub needs of ``mtrc.server.runtime.Runtime``."""

    def poll(self, now: float) -> None: ...
    def handle(self, message: ClientMessage, now: float) -> None: ...
    def controller_lost(self, now: float) -> None: ...
    def snapshot(self) -> StateSnapshot: ...
    def welcome(self) -> dict[str, Any]: ...


class Link(Protocol):
    """The socket under a session (a Starlette ``WebSocket`` fits)."""

    async def send_text(self, data: str) -> None: ...
    async def close(self, code: int = 1000, reason: str | None = None) -> None: ...


@dataclass(frozen=True)
class Limits:
    """Per-connection limits (``[server]`` settings)."""

    rate_hz: float = 400.0
    burst: int = 400
    reconnect_s: float = 10.0


@dataclass(frozen=True)
class Verdict:
    """What the socket loop must do after a frame: nothing, or close with ``code``."""

    close_code: int | None = None
    reason: str = ""


KEEP_OPEN: Final = Verdict()


class Session:
    """One websocket connection.

    Attributes:
        number: the connection's number in this server's life (1, 2, ...).
        role: ``controller`` or ``observer``.
        client_id: the page's ``client_id`` from its latest ``hello``, if any.
        hello: its latest valid ``hello``.
        ack_t: the ``t`` of its latest heartbeat [ms].
        log: its touch log, or None when recording is off.
        recording_detail: why it is not recorded (a sentence), None while it is.
        remote: the peer's address, ``host:port``, if known.
        last_seen: when its latest frame arrived [s], None before any.
    """

    def __init__(
        self,
        number: int,
        link: Link,
        log: TouchLogWriter | None,
        limits: Limits,
        *,
        remote: str | None = None,
        recording_detail: str | None = None,
    ):
        self.number = number
        self.link = link
        self.log = log
        self.remote = remote
        self.recording_detail = recording_detail
        if log is None and recording_detail is None:
            self.recording_detail = "this server does not record sessions"
        self.role: Role = "observer"
        self.client_id: str | None = None
        self.hello: Hello | None = None
        self.ack_t: float | None = None
        self.last_seen: float | None = None
        self.limiter = RateLimiter(limits.rate_hz, limits.burst)
        self.flood = FloodWatch(limits.rate_hz)
        self.dropped = DropTally()
        self.closed = False
        self._outbox: collections.deque[str] = collections.deque()
        self._state: str | None = None
        self._wake = asyncio.Event()

    # --- outgoing --------------------------------------------------------------------------

    def send(self, text: str) -> None:
        """Queue a frame that must not be dropped in favour of a newer one (welcome, errors);
        beyond ``OUTBOX_LIMIT`` unsent frames, further ones are dropped."""
        if self.closed or len(self._outbox) >= OUTBOX_LIMIT:
            return
        self._outbox.append(text)
        self._wake.set()

    def send_error(self, error: MtrcError, ref: str | None) -> None:
        """Queue an ``error`` frame for ``error`` about a message of type ``ref``."""
        self.send(error_frame(error, ref).model_dump_json())

    def offer_state(self, text: str) -> None:
        """Make ``text`` the state to send next, replacing an unsent older one."""
        if not self.closed:
            self._state = text
            self._wake.set()

    async def run_sender(self) -> None:
        """Send queued frames, then the latest state, until closed or the socket fails."""
        try:
            while not self.closed:
                await self._wake.wait()
                self._wake.clear()
                while self._outbox and not self.closed:
                    await self.link.send_text(self._outbox.popleft())
                state, self._state = self._state, None
                if state is not None and not self.closed:
                    await self.link.send_text(state)
        except asyncio.CancelledError:
            raise
        except Exception as error:  # the socket went away under us
            _log.debug("session %d: send failed: %r", self.number, error)

    def pending(self) -> int:
        """Frames queued but not sent (for tests and diagnostics)."""
        return len(self._outbox) + (self._state is not None)

    # --- recording -------------------------------------------------------------------------

    def record_message(self, obj: Mapping[str, Any], rt_ms: float) -> None:
        if self.log is not None:
            self._safely(lambda log: log.write_message(obj, rt_ms))

    def record_invalid(self, raw: str | bytes, why: str, rt_ms: float) -> None:
        if self.log is not None:
            self._safely(lambda log: log.write_invalid(raw, why, rt_ms))

    def record_dropped(self, now: float, *, final: bool = False) -> None:
        """Write the summary of the frames dropped for the rate if one is due (once per
        second), or whatever is counted when ``final`` (the session ends)."""
        if not (final or self.dropped.due(now)):
            return
        summary = self.dropped.take(now)
        if summary is not None:
            self.record_invalid(summary[0], summary[1], now * 1000.0)

    def recording(self) -> dict[str, Any]:
        """``state.recording``: ``{on, detail}``."""
        return {"on": self.log is not None, "detail": self.recording_detail}

    def close_log(self) -> None:
        """Close the touch log; a failure to write its last bytes (a full disk) is ignored."""
        log, self.log = self.log, None
        if log is not None:
            with contextlib.suppress(OSError, ValueError):
                log.close()

    def _safely(self, write: Callable[[TouchLogWriter], None]) -> None:
        """Write a line; on failure stop recording (once): the session goes on unrecorded,
        the page is told in an ``error`` frame and ``state.recording``, the operator log says
        so."""
        assert self.log is not None
        try:
            write(self.log)
        except (OSError, ValueError) as error:
            why = _why_unwritable(error)
            self.close_log()
            self.recording_detail = f"recording stopped: {why}; this session is not recorded"
            oplog.recording_stopped(self.number, why)
            self.send_error(
                RecordingStoppedError(
                    f"recording stopped ({why}); the session goes on unrecorded, "
                    "the robot is not affected"
                ),
                None,
            )


def _why_unwritable(error: Exception) -> str:
    """A touch-log write error in words."""
    if isinstance(error, OSError) and error.errno == errno.ENOSPC:
        return "the disk is full"
    if isinstance(error, OSError) and error.strerror:
        return error.strerror.lower()
    return str(error) or type(error).__name__


class Hub:
    """Every open session, the controller lease and the state fan-out.

    Args:
        runtime: the Runtime the controller drives.
        clock: ``now()`` [s], the server's clock (the Runtime's).
        recorder: opens a touch log per session; None records nothing.
        limits: per-connection limits and the reconnection window.
        viewer_url: ``welcome.viewer_url`` (None without a 3D view).
    """

    def __init__(
        self,
        runtime: RuntimeLike,
        now: Callable[[], float],
        recorder: Recorder | None = None,
        limits: Limits | None = None,
        viewer_url: str | None = None,
    ) -> None:
        self.runtime = runtime
        self.now = now
        self.recorder = recorder
        self.limits = limits or Limits()
        self.viewer_url = viewer_url
        self.sessions: list[Session] = []
        self.controller: Session | None = None
        self._kept: tuple[str, float] | None = None
        self._count = 0
        self.holding = False
        """Set by ``hold``: the server is shutting down and grants no lease."""

    # --- connections -----------------------------------------------------------------------

    def open(self, link: Link, remote: str | None = None) -> Session:
        """A new session (observer) for an accepted socket; its ``welcome`` is queued."""
        self._count += 1
        log = None
        detail = None
        if self.recorder is not None:
            try:
                log = self.recorder.open(remote)
                self.recorder.prune(keep=self._open_logs() | {log.path})
            except OSError as error:
                why = _why_unwritable(error)
                detail = f"cannot record this session: {why}"
                oplog.recording_stopped(self._count, why)
        session = Session(
            self._count, link, log, self.limits, remote=remote, recording_detail=detail
        )
        self.sessions.append(session)
        oplog.connected(session.number, remote, session.role)
        welcome = {
            "type": "welcome",
            **self.runtime.welcome(),
            "role": session.role,
            "viewer_url": self.viewer_url,
        }
        session.send(dumps(welcome))
        return session

    def close(self, session: Session, *, abnormal: bool = False) -> None:
        """The session's socket closed: a controller's loss stops the robot at once.

        A controller that had sent a ``client_id`` keeps its lease for ``reconnect_s``: from
        now after a closing handshake, from its last frame when the socket died without one
        (``abnormal``: a frozen page found by the keepalive pings, a reset connection), so a
        frozen page holds the lease no longer than a closed one.
        """
        if session.closed:
            return
        session.closed = True
        session._wake.set()
        if session in self.sessions:
            self.sessions.remove(session)
        now = self.now()
        role = session.role
        if self.controller is session:
            self.controller = None
            self._keep_for_reconnection(session, now, abnormal)
            self._lost(now, "the controller's socket closed")
        session.record_dropped(now, final=True)
        session.close_log()
        oplog.disconnected(session.number, session.remote, role)

    def _keep_for_reconnection(self, session: Session, now: float, abnormal: bool) -> None:
        since = now
        if abnormal and session.last_seen is not None:
            since = min(now, session.last_seen)
        until = since + self.limits.reconnect_s
        if session.client_id is None or until <= now:
            oplog.lease(session.number, "ended with its socket; the lease is free")
            return
        self._kept = (session.client_id, until)
        oplog.lease(
            session.number,
            f"ended with its socket; kept {until - now:.0f} s for its page to reconnect",
        )

    def hold(self) -> None:
        """Stop the robot (if anyone controlled it) and refuse the lease from now on: the
        server is shutting down."""
        self.holding = True
        self._kept = None
        controller, self.controller = self.controller, None
        if controller is not None:
            controller.role = "observer"
            oplog.lease(controller.number, "taken away: the server is shutting down")
            self._lost(self.now(), "the server is shutting down")

    def shutdown(self) -> None:
        """Server shutdown: the robot is held, every session ends."""
        self.hold()
        for session in list(self.sessions):
            self.close(session)

    # --- incoming --------------------------------------------------------------------------

    def receive(self, session: Session, raw: str | bytes, *, binary: bool = False) -> Verdict:
        """Handle one frame of ``session``: record it, check it, act on it."""
        if session.closed:
            return Verdict(CLOSE_GOING_AWAY, "server shutting down")
        now = self.now()
        rt_ms = now * 1000.0
        size = len(raw) if isinstance(raw, bytes) else len(raw.encode("utf-8", "surrogatepass"))
        if size > HARD_MAX_FRAME_BYTES:
            session.record_invalid(raw, f"frame of {size} bytes closed the connection", rt_ms)
            return Verdict(CLOSE_TOO_BIG, "frame too big")
        if session.flood.note(now):
            session.dropped.add(raw, now)
            oplog.flood_closed(session.number, session.flood.limit, FLOOD_WINDOW_S)
            return Verdict(CLOSE_POLICY, "message flood")
        if not session.limiter.allow(now):
            session.dropped.add(raw, now)
            session.record_dropped(now)
            if session.limiter.refused_in_a_row == 1:
                session.send_error(
                    RateLimitedError(
                        f"too many messages; at most {self.limits.rate_hz:g} per second "
                        f"(bursts of {self.limits.burst}) are handled, the rest are dropped"
                    ),
                    None,
                )
            return KEEP_OPEN
        session.last_seen = now
        session.record_dropped(now)
        try:
            if binary:
                raise BadMessageError("frames must be JSON text, not binary", ref=None)
            obj = decode_frame(raw)
            message = validate_client_object(obj)
        except BadMessageError as error:
            session.record_invalid(raw, error.detail, rt_ms)
            session.send_error(error, None)
            return KEEP_OPEN
        if session.hello is None and not isinstance(message, Hello):
            first = BadMessageError(
                f"hello first: a {message.type} before this connection's hello changes nothing",
                ref=message.type,
            )
            session.record_invalid(raw, f"bad_message: {first.detail}", rt_ms)
            session.send_error(first, message.type)
            return KEEP_OPEN
        if session is not self.controller and message.type not in OBSERVER_TYPES:
            refusal = NotControllerError(
                f"only the controller may send {message.type}; ask for the lease with "
                "control take: true"
            )
            session.record_invalid(raw, f"not_controller: {refusal.detail}", rt_ms)
            session.send_error(refusal, message.type)
            return KEEP_OPEN
        session.record_message(obj, rt_ms)
        try:
            self._dispatch(session, message, now)
        except MtrcError as error:
            session.send_error(error, message.type)
        return KEEP_OPEN

    def _dispatch(self, session: Session, message: ClientMessage, now: float) -> None:
        if isinstance(message, Hello):
            session.hello = message
            if message.client_id is not None:
                session.client_id = message.client_id
            if session is self.controller:
                self._handle(message, now)
            elif self._kept_for(session, now):
                self._grant(session, now)
        elif isinstance(message, Control):
            if message.take:
                self._take(session, now)
            elif session is self.controller:
                self.controller = None
                session.role = "observer"
                self._kept = None
                oplog.lease(session.number, "given up")
                self._lost(now, "the controller gave up the lease")
        elif isinstance(message, Heartbeat):
            session.ack_t = message.t
            if session is self.controller:
                self._handle(message, now)
        else:
            self._handle(message, now)

    def _handle(self, message: ClientMessage, now: float) -> None:
        """The controller's message to the Runtime, after everything due up to ``now``."""
        self._poll(now)
        self.runtime.handle(message, now)

    def _poll(self, now: float) -> None:
        try:
            self.runtime.poll(now)
        except Exception:  # the drive task reports poll failures; the message still counts
            _log.debug("Runtime.poll before a message failed", exc_info=True)

    # --- the lease -------------------------------------------------------------------------

    def _kept_for(self, session: Session, now: float) -> bool:
        """The lease is free and kept for this session's page (or for no one)."""
        if self.controller is not None or self.holding:
            return False
        if self._kept is None:
            return False
        client_id, until = self._kept
        if now > until:
            self._kept = None
            return False
        return session.client_id == client_id

    def _take(self, session: Session, now: float) -> None:
        if session is self.controller:
            return
        if self.holding:
            raise RefusedError("the server is shutting down; the robot is held")
        if self.controller is not None:
            raise RefusedError(
                f"another client (session {self.controller.number}) holds the controller lease; "
                "this one stays an observer"
            )
        if self._kept is not None:
            client_id, until = self._kept
            if now <= until and session.client_id != client_id:
                raise RefusedError(
                    "the controller lease is kept for a page that lost its connection; "
                    f"try again in {max(0.0, until - now):.0f} s"
                )
        self._grant(session, now)

    def _grant(self, session: Session, now: float) -> None:
        self.controller = session
        session.role = "controller"
        self._kept = None
        oplog.lease(session.number, f"granted (client {session.remote or 'unknown'})")
        if session.hello is not None:
            try:
                self._handle(session.hello, now)
            except MtrcError as error:
                session.send_error(error, "hello")

    def _lost(self, now: float, cause: str) -> None:
        """The controller is gone (``cause`` in words): the robot stops at once."""
        self._poll(now)
        try:
            engaged = self.runtime.snapshot().interlock
        except Exception:
            engaged = False
        try:
            self.runtime.controller_lost(now)
        except Exception:  # the robot must stop; a failure here is logged loudly
            _log.exception("stopping the robot after the controller left failed")
        if engaged:
            oplog.interlock_dropped(cause)

    def _open_logs(self) -> set[Any]:
        return {s.log.path for s in self.sessions if s.log is not None}

    # --- outgoing --------------------------------------------------------------------------

    def broadcast(self) -> StateFrame | None:
        """Offer every session the current state (one encoding, completed per client)."""
        if not self.sessions:
            return None
        frame = StateFrame(self.runtime.snapshot())
        for session in self.sessions:
            ack = session.ack_t if session.ack_t is None or math.isfinite(session.ack_t) else None
            session.offer_state(frame.for_client(session.role, ack, session.recording()))
        return frame
