"""Per-connection message limits: a token bucket for the rate, a flood watch and a tally of the
frames dropped for the rate (docs/protocol.md "Websocket").

- ``RateLimiter``: on average ``rate_hz`` messages per second are handled, ``burst`` at once; the
  rest are dropped (``rate_limited``), and the connection stays open.
- ``FloodWatch``: a connection that sends more than ``FLOOD_FACTOR`` x ``rate_hz`` frames within
  ``FLOOD_WINDOW_S`` is flooding and is closed (1008). Every frame counts, handled or dropped, so
  a sender far above its limit is found within one window of its excess starting, whatever the
  refill of the bucket does.
- ``DropTally``: dropped frames are counted and summarised once per ``SUMMARY_PERIOD_S``, so a
  flood costs the touch log one line per second, not one line per frame.

Time is in seconds [s] on the server's clock, as passed in; nothing here reads a clock.
"""

from __future__ import annotations

import collections
from dataclasses import dataclass, field
from typing import Final

FLOOD_FACTOR: Final = 2.0
"""A connection sending more than this many times its ``rate_hz`` is flooding."""
FLOOD_WINDOW_S: Final = 1.0
"""The window over which frames are counted for the flood watch [s]."""
SUMMARY_PERIOD_S: Final = 1.0
"""Dropped frames are summarised at most once per this period [s]."""


@dataclass
class RateLimiter:
    """A token bucket: on average ``rate_hz`` messages per second, ``burst`` at once.

    ``allow(now)`` spends one token, or refuses when the bucket is empty. ``refused_in_a_row``
    counts refusals since the last allowed message.
    """

    rate_hz: float
    burst: int
    _tokens: float = field(init=False)
    _last: float | None = field(init=False, default=None)
    refused_in_a_row: int = field(init=False, default=0)

    def __post_init__(self) -> None:
        self._tokens = float(self.burst)

    def allow(self, now: float) -> bool:
        """Spend a token for a message received at ``now`` [s]; False if none is left."""
        if self._last is not None and now > self._last:
            self._tokens = min(float(self.burst), self._tokens + (now - self._last) * self.rate_hz)
        self._last = now if self._last is None else max(self._last, now)
        if self._tokens >= 1.0:
            self._tokens -= 1.0
            self.refused_in_a_row = 0
            return True
        self.refused_in_a_row += 1
        return False


@dataclass
class FloodWatch:
    """Counts frames over the last ``FLOOD_WINDOW_S``; ``note`` says when they exceed
    ``FLOOD_FACTOR`` x ``rate_hz`` x the window (the connection is then to be closed).

    Memory stays bounded: at most one more time stamp than the limit is kept.
    """

    rate_hz: float
    _times: collections.deque[float] = field(init=False, default_factory=collections.deque)

    @property
    def limit(self) -> int:
        """The most frames a connection may send within one window."""
        return max(1, int(FLOOD_FACTOR * self.rate_hz * FLOOD_WINDOW_S))

    def note(self, now: float) -> bool:
        """Count a frame received at ``now`` [s]; True if the connection is flooding."""
        times = self._times
        times.append(now)
        while times and times[0] <= now - FLOOD_WINDOW_S:
            times.popleft()
        return len(times) > self.limit


@dataclass
class DropTally:
    """Frames dropped for the rate since the last summary.

    ``add`` counts one (keeping the first of the period as the example); ``due`` says a summary
    should be written now; ``take`` returns it and starts a new period.
    """

    count: int = 0
    first_raw: str | bytes = ""
    since: float | None = None
    total: int = 0
    """Every frame dropped on this connection."""

    def add(self, raw: str | bytes, now: float) -> None:
        """Count a frame dropped at ``now`` [s]."""
        if self.count == 0:
            self.first_raw, self.since = raw, now
        self.count += 1
        self.total += 1

    def due(self, now: float) -> bool:
        """True if dropped frames wait and their period began ``SUMMARY_PERIOD_S`` ago."""
        return self.count > 0 and self.since is not None and now - self.since >= SUMMARY_PERIOD_S

    def take(self, now: float) -> tuple[str | bytes, str] | None:
        """The summary (an example frame and a sentence) of the frames counted, or None if
        there were none; the tally starts over."""
        if self.count == 0 or self.since is None:
            return None
        since, count, raw = self.since, self.count, self.first_raw
        self.count, self.first_raw, self.since = 0, "", None
        span = max(0.0, now - since)
        noun = "frame" if count == 1 else "frames"
        return raw, f"rate_limited: {count} {noun} dropped in {span:.1f} s (this one the first)"
