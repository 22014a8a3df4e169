"""One error tree for mtrc: every failure a user can cause or meet is an ``MtrcError``.

Each subclass carries its data as attributes, so the server can turn it into an ``error`` frame
(docs/protocol.md) and the CLI into a one-line message, without parsing strings.
"""

from __future__ import annotations

from typing import Any, Literal, TypeAlias

ErrorCause: TypeAlias = Literal["interlock_off", "braking"]
"""Why a refusal a page acts on was made (the ``error`` frame's ``cause``)."""


class MtrcError(Exception):
    """Root of all mtrc errors.

    Attributes:
        code: a short machine-readable code, as used in the websocket ``error`` frame.
        cause: for a refusal a page acts on, why, machine-readable (the ``error`` frame's
            ``cause``: ``interlock_off``, ``braking``), else None.
        detail: a sentence a person can act on.
        data: structured fields describing the failure.
    """

    code = "error"
    cause: ErrorCause | None = None

    def __init__(self, detail: str, **data: Any) -> None:
        super().__init__(detail)
        self.detail = detail
        self.data = data


class ConfigError(MtrcError):
    """A configuration file, environment variable or option has a bad value."""

    code = "bad_config"


class BadMessageError(MtrcError):
    """A wire message or touch-log line failed validation."""

    code = "bad_message"


class RefusedError(MtrcError):
    """A well-formed request that the current state does not allow (e.g. targets while locked)."""

    code = "refused"


class UnknownJointError(MtrcError):
    """A joint or frame name that the robot does not have."""

    code = "unknown_joint"
