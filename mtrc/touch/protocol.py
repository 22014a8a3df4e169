"""The websocket's wire messages (docs/protocol.md "Websocket"): the single source of truth.

Client messages are strict: every number must be a finite JSON number (integers and decimals
both count, booleans and strings do not), every bound of docs/protocol.md is enforced, and unknown
fields are refused, so a typo in a page or a script is caught instead of silently ignored. Times
``t`` are milliseconds on the client's monotonic clock, screen coordinates are CSS pixels of the
touch area (origin top-left, y down), lengths are metres, velocities rad/s.

``parse_client_message`` turns one text frame into a model or raises ``BadMessageError`` with a
one-sentence ``detail`` naming the offending field and ``data["ref"]``: the message's ``type``
where it could be read, else None. A touch log's ``rt`` field belongs to the log layer
(``mtrc.touch.log``), not to the wire: a live frame carrying ``rt`` is refused like any other
unknown field.

Additive extensions (docs/protocol.md "Since the first version"; old clients and logs stay
valid): the client message ``speed_scale`` (``SpeedScale``) and the ``state`` field
``speed_scale`` (``SpeedScaleState``); the ``state.scene`` objects carry ``on_table`` and the
scene a ``detail`` sentence naming what fell off the table (``SceneState``).

The server's messages (``welcome``, ``state``, ``error``) are models too, in
``mtrc.touch.server_messages``.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Callable, Mapping, Sequence
from typing import Annotated, Any, Final, Literal, TypeAlias, get_args

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    Strict,
    TypeAdapter,
    ValidationError,
    field_validator,
    model_validator,
)
from pydantic_core import ErrorDetails

from mtrc.errors import BadMessageError
from mtrc.names import ALL_JOINTS

PROTOCOL_VERSION: Final = 1
"""The ``v`` of ``hello`` and ``welcome``."""

MAX_FRAME_BYTES: Final = 65536
"""Longest accepted text frame [bytes]; 200 pointer events take about 12 KiB."""

MAX_EVENTS_PER_FRAME: Final = 200
"""Most pointer events in one ``pointers`` frame (docs/protocol.md)."""

MAX_POINTERS_DOWN: Final = 10
"""Most distinct pointer ids down at once (docs/protocol.md)."""

MAX_COORDINATE_PX: Final = 1.0e6
"""Sanity bound on a pointer coordinate's magnitude [CSS px]; touch areas are <= 100000 px."""

MAX_AXIS_VELOCITY: Final = 10.0
"""Sanity bound on ``axis.velocity`` [rad/s]; the AxisManager clamps to each axis's own limit."""

MAX_ARM_STEP_M: Final = 0.1
"""Largest ``arm.step`` component [m]; the page's tele-op buttons send 0.01 m."""

MAX_PLANE_OFFSET_M: Final = 1.0
"""Largest ``plane.offset`` component [m]; larger than any safe box."""

MAX_POINTER_ID: Final = 2**53 - 1
"""Pointer ids are JavaScript integers (``PointerEvent.pointerId``); |id| stays a safe integer."""


SYNERGY_NAMES: Final[tuple[str, ...]] = tuple(f"g{i}" for i in range(1, 10))
"""The grasp synergies ``g1`` .. ``g9`` (g9: the power grasp ``mtrc synergies build`` adds to
the seed's eight); the server refuses one its synergy directory does not hold."""

Mode: TypeAlias = Literal["synergy_absolute", "synergy_relative", "fingertips", "axes", "arm"]
"""The page's screens, in tab order (seed 4.1, 5.2); each has its row in the server's
``MODE_TABLE`` (``mtrc.server.modes``)."""
MODES: Final[tuple[str, ...]] = get_args(Mode)
"""The names of ``Mode``, in tab order."""
SynergyName: TypeAlias = Literal["g1", "g2", "g3", "g4", "g5", "g6", "g7", "g8", "g9"]
Phase: TypeAlias = Literal["down", "move", "up", "cancel"]
Role: TypeAlias = Literal["controller", "observer"]

# --------------------------------------------------------------------------------------------
# Field types


def _exactly_three(value: Any) -> Any:
    """Refuse anything but a list of three items before the items are validated."""
    if not isinstance(value, list | tuple) or len(value) != 3:
        raise ValueError("must be a list of 3 numbers [dx, dy, dz] in metres")
    return tuple(value)


Millis = Annotated[float, Strict(), Field(allow_inf_nan=False, ge=0.0)]
"""A time [ms], finite and >= 0."""

Coordinate = Annotated[
    float, Strict(), Field(allow_inf_nan=False, ge=-MAX_COORDINATE_PX, le=MAX_COORDINATE_PX)
]
"""A screen coordinate [CSS px]."""

StepComponent = Annotated[
    float, Strict(), Field(allow_inf_nan=False, ge=-MAX_ARM_STEP_M, le=MAX_ARM_STEP_M)
]
OffsetComponent = Annotated[
    float, Strict(), Field(allow_inf_nan=False, ge=-MAX_PLANE_OFFSET_M, le=MAX_PLANE_OFFSET_M)
]
Step = Annotated[
    tuple[StepComponent, StepComponent, StepComponent],
    Strict(False),
    BeforeValidator(_exactly_three),
]
"""A palm step [dx, dy, dz] [m], world frame."""
Offset = Annotated[
    tuple[OffsetComponent, OffsetComponent, OffsetComponent],
    Strict(False),
    BeforeValidator(_exactly_three),
]
"""A plane offset [dx, dy, dz] [m], world frame."""


def _integral(why: str, expected: int | None = None) -> Callable[[Any], Any]:
    """A check for an integer given as a JSON integer or an integral decimal (``3`` or ``3.0``,
    never ``true``), optionally equal to ``expected``; the value is passed on as an int."""

    def check(value: Any) -> Any:
        if isinstance(value, float) and math.isfinite(value) and value.is_integer():
            value = int(value)
        if type(value) is not int or (expected is not None and value != expected):
            raise ValueError(why)
        return value

    return check


def _must_be(expected: Any, why: str) -> Callable[[Any], Any]:
    """A check that a strictly typed value equals ``expected`` (a Literal would let 1.0 or True
    through where 1 or True is meant)."""

    def check(value: Any) -> Any:
        if type(value) is not type(expected) or value != expected:
            raise ValueError(why)
        return value

    return check


# --------------------------------------------------------------------------------------------
# Client to server


class _Strict(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)


class ClientMessageBase(_Strict):
    """What every client message has: ``type`` (in each subclass) and ``t``."""

    t: Millis
    """Client time [ms] on the page's monotonic clock (``performance.now()``)."""


class Hello(ClientMessageBase):
    """First message; sent again after a resize or calibration: the touch geometry."""

    type: Literal["hello"] = "hello"
    v: Annotated[int, BeforeValidator(_integral("must be 1 (the protocol version)", 1))] = 1
    width: Annotated[float, Strict(), Field(allow_inf_nan=False, ge=1, le=100000)]
    """Width of the touch area [CSS px]."""
    height: Annotated[float, Strict(), Field(allow_inf_nan=False, ge=1, le=100000)]
    """Height of the touch area [CSS px]."""
    px_per_mm: Annotated[float, Strict(), Field(allow_inf_nan=False, ge=0.5, le=100)]
    """CSS pixels per millimetre of the screen, as calibrated by the page."""
    dpr: Annotated[float, Strict(), Field(allow_inf_nan=False, ge=0.1, le=16)]
    """The page's ``devicePixelRatio``."""
    client_id: Annotated[str, Field(pattern=r"^[A-Za-z0-9._~:-]{1,128}$")] | None = None
    """Random per page load (e.g. ``crypto.randomUUID()``): 1..128 of ``A-Z a-z 0-9 . _ ~ : -``;
    a controller reconnecting with it within 10 s gets its lease back."""


class Control(ClientMessageBase):
    """Ask for (``take: true``) or give up (``false``) the controller lease."""

    type: Literal["control"] = "control"
    take: bool


class ModeMessage(ClientMessageBase):
    """The active screen."""

    type: Literal["mode"] = "mode"
    mode: Mode


class PointerEvent(_Strict):
    """One raw pointer event on the touch area [CSS px, origin top-left, y down]."""

    id: Annotated[
        int,
        BeforeValidator(_integral("must be an integer (the browser's pointerId)")),
        Field(ge=-MAX_POINTER_ID, le=MAX_POINTER_ID),
    ]
    """The browser's ``pointerId``."""
    phase: Phase
    x: Coordinate
    y: Coordinate


class Pointers(ClientMessageBase):
    """The pointer events since the last frame, in order."""

    type: Literal["pointers"] = "pointers"
    events: Annotated[list[PointerEvent], Field(max_length=MAX_EVENTS_PER_FRAME)]

    @field_validator("events")
    @classmethod
    def _at_most_ten_down(cls, events: list[PointerEvent]) -> list[PointerEvent]:
        """Within the frame alone, no more than 10 ids that went down in it are down at once.

        Pointers that went down in earlier frames are not known here; the GestureParser ignores
        any pointer beyond the tenth.
        """
        down: set[int] = set()
        for index, event in enumerate(events):
            if event.phase == "down":
                down.add(event.id)
                if len(down) > MAX_POINTERS_DOWN:
                    raise ValueError(
                        f"events[{index}] puts {len(down)} pointers down at once; "
                        f"at most {MAX_POINTERS_DOWN} are allowed"
                    )
            elif event.phase in ("up", "cancel"):
                down.discard(event.id)
        return events


class Interlock(ClientMessageBase):
    """The dead-man button pressed (``engaged: true``) or released."""

    type: Literal["interlock"] = "interlock"
    engaged: bool


class Heartbeat(ClientMessageBase):
    """Sent at least every 100 ms while the interlock is engaged."""

    type: Literal["heartbeat"] = "heartbeat"


class SynergyMessage(ClientMessageBase):
    """Select the grasp synergy."""

    type: Literal["synergy"] = "synergy"
    name: SynergyName


class Amplitudes(ClientMessageBase):
    """All three synergy amplitudes to 0 (``zero``) or to 50 (``max``)."""

    type: Literal["amplitudes"] = "amplitudes"
    preset: Literal["zero", "max"]


class Axis(ClientMessageBase):
    """Constant-speed move of one axis [rad/s]; 0 stops it."""

    type: Literal["axis"] = "axis"
    joint: str
    velocity: Annotated[
        float,
        Strict(),
        Field(allow_inf_nan=False, ge=-MAX_AXIS_VELOCITY, le=MAX_AXIS_VELOCITY),
    ]

    @field_validator("joint")
    @classmethod
    def _known_joint(cls, joint: str) -> str:
        if joint not in ALL_JOINTS:
            raise ValueError(
                "unknown joint; expected an arm joint lwr_arm_0_joint .. "
                "lwr_arm_6_joint or a hand joint such as FFJ3"
            )
        return joint


class Stop(ClientMessageBase):
    """Copy measured positions into all targets."""

    type: Literal["stop"] = "stop"


class AllZero(ClientMessageBase):
    """All targets to 0. ``confirm`` must be ``true``: without it the message is refused as a
    bad message (``bad_message``) and changes nothing, so the server needs no check of its own."""

    type: Literal["all_zero"] = "all_zero"
    confirm: Annotated[
        bool,
        BeforeValidator(
            _must_be(True, "must be true: setting all targets to 0 needs an explicit confirm")
        ),
    ]


class Arm(ClientMessageBase):
    """Move the palm target by ``step`` [m] or send it home (``home: true``); exactly one."""

    type: Literal["arm"] = "arm"
    step: Step | None = None
    home: (
        Annotated[bool, BeforeValidator(_must_be(True, "must be true when given (send home)"))]
        | None
    ) = None

    @model_validator(mode="after")
    def _exactly_one(self) -> Arm:
        if (self.step is None) == (self.home is None):
            raise ValueError("give exactly one of step [dx, dy, dz] (metres) or home: true")
        return self


class Plane(ClientMessageBase):
    """Move the fingertip-mapping plane by ``offset`` [m] (world frame)."""

    type: Literal["plane"] = "plane"
    offset: Offset


class SpeedScale(ClientMessageBase):
    """Change the live speed scale (an additive extension of docs/protocol.md): every axis's maximum
    speed becomes ``max_velocity * value`` [rad/s]. ``0 < value <= 1``; the server refuses a
    value above its configured ``axes.speed_scale`` (a page may slow the robot, never speed it
    past the configuration). Controller only; allowed with the interlock released."""

    type: Literal["speed_scale"] = "speed_scale"
    value: Annotated[float, Strict(), Field(allow_inf_nan=False, gt=0.0, le=1.0)]
    """The new speed scale, a fraction of every axis's maximum speed (0 < s <= 1)."""


class SceneReset(ClientMessageBase):
    """Put the physics backend's objects back where the scene starts them (refused on other
    backends)."""

    type: Literal["scene_reset"] = "scene_reset"


ClientMessage: TypeAlias = Annotated[
    Hello
    | Control
    | ModeMessage
    | Pointers
    | Interlock
    | Heartbeat
    | SynergyMessage
    | Amplitudes
    | Axis
    | Stop
    | AllZero
    | Arm
    | Plane
    | SpeedScale
    | SceneReset,
    Field(discriminator="type"),
]
"""Any client message, discriminated on ``type``."""

CLIENT_MESSAGE_TYPES: Final[dict[str, type[ClientMessageBase]]] = {
    model.model_fields["type"].default: model
    for model in (
        Hello,
        Control,
        ModeMessage,
        Pointers,
        Interlock,
        Heartbeat,
        SynergyMessage,
        Amplitudes,
        Axis,
        Stop,
        AllZero,
        Arm,
        Plane,
        SpeedScale,
        SceneReset,
    )
}
"""Each client message ``type`` and its model, in docs/protocol.md's order (then the additive
extensions: ``speed_scale``, then ``scene_reset``)."""

CLIENT_MESSAGE_ADAPTER: Final[TypeAdapter[ClientMessage]] = TypeAdapter(ClientMessage)

# --------------------------------------------------------------------------------------------
# Client messages as text


def dump_client_message(message: ClientMessageBase) -> str:
    """A client message as one compact JSON text frame (absent optional fields left out)."""
    return message.model_dump_json(exclude_none=True)


# --------------------------------------------------------------------------------------------
# Parsing


class _NonFinite:
    """Stands in for a ``NaN``/``Infinity`` token, so validation names the field it sits in."""

    __slots__ = ("token",)

    def __init__(self, token: str) -> None:
        self.token = token

    def __repr__(self) -> str:
        return self.token


def decode_frame(raw: str | bytes, *, max_bytes: int = MAX_FRAME_BYTES) -> Any:
    """Decode a text frame's JSON; ``NaN`` and ``Infinity`` tokens become markers that no field
    accepts, so validation names the field that holds one.

    Raises:
        BadMessageError: longer than ``max_bytes``, not UTF-8, not JSON, or holding an integer
            too long to convert (over 4300 digits) (``ref`` None).
    """
    if isinstance(raw, bytes | bytearray):
        if len(raw) > max_bytes:
            raise BadMessageError(
                f"frame is {len(raw)} bytes long; at most {max_bytes} are accepted", ref=None
            )
        try:
            text = bytes(raw).decode("utf-8")
        except UnicodeDecodeError:
            raise BadMessageError("frame is not UTF-8 text", ref=None) from None
    else:
        text = raw
        if len(text) > max_bytes // 4 and len(text.encode("utf-8", "surrogatepass")) > max_bytes:
            raise BadMessageError(f"frame is longer than {max_bytes} bytes", ref=None)
    try:
        return json.loads(text, parse_constant=_NonFinite)
    except json.JSONDecodeError as error:
        raise BadMessageError(
            f"frame is not valid JSON ({error.msg} at line {error.lineno} column {error.colno})",
            ref=None,
        ) from None
    except RecursionError:
        raise BadMessageError("frame is not valid JSON (nested too deeply)", ref=None) from None
    except ValueError:  # an integer of more digits than Python converts
        raise BadMessageError(
            f"frame is not valid JSON (an integer longer than {sys.get_int_max_str_digits()} "
            "digits)",
            ref=None,
        ) from None


def validate_client_object(obj: Any) -> ClientMessage:
    """Validate a decoded JSON value as a client message.

    Raises:
        BadMessageError: ``detail`` names the first problem, ``data["ref"]`` is the ``type``
            where it is a string (cut to 64 characters, non-ASCII escaped, so that it can
            always be sent back), else None.
    """
    if not isinstance(obj, dict):
        raise BadMessageError(
            f"a message must be a JSON object with a 'type', got {_json_kind(obj)}", ref=None
        )
    kind = obj.get("type")
    if kind is None:
        raise BadMessageError("message has no 'type' field", ref=None)
    if not isinstance(kind, str):
        raise BadMessageError(f"message 'type' must be a string (got {_show(kind)})", ref=None)
    ref = kind[:64].encode("ascii", "backslashreplace").decode("ascii")
    model = CLIENT_MESSAGE_TYPES.get(kind)
    if model is None:
        expected = ", ".join(CLIENT_MESSAGE_TYPES)
        raise BadMessageError(
            f"unknown message type {_show(kind)}; expected one of {expected}", ref=ref
        )
    try:
        message: ClientMessage = model.model_validate(obj)  # type: ignore[assignment]
    except ValidationError as error:
        raise BadMessageError(_describe(kind, model, error), ref=ref) from None
    return message


def parse_client_message(raw: str | bytes) -> ClientMessage:
    """Parse one websocket text frame into a client message.

    Raises:
        BadMessageError: the frame is not JSON, not an object, of unknown type, or fails
            validation; ``detail`` is one sentence (e.g. ``pointers.events[3].x: must be a
            finite number (got NaN)``), ``data["ref"]`` the message's type or None.
    """
    return validate_client_object(decode_frame(raw))


def _json_kind(value: Any) -> str:
    if isinstance(value, list):
        return "an array"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, bool):
        return "a boolean"
    if value is None:
        return "null"
    return "a number"


def _show(value: Any) -> str:
    """A short JSON-like rendering of an offending input."""
    if isinstance(value, _NonFinite):
        return value.token
    if isinstance(value, float) and not math.isfinite(value):
        return "NaN" if math.isnan(value) else ("Infinity" if value > 0 else "-Infinity")
    if isinstance(value, dict):
        return "an object"
    if isinstance(value, list | tuple):
        return f"a list of {len(value)}"
    try:
        text = json.dumps(value, default=repr)
    except (TypeError, ValueError):
        text = repr(value)
    if isinstance(value, str) and not text.isascii():
        text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _where(kind: str, loc: Sequence[int | str]) -> str:
    path = kind
    for part in loc:
        path += f"[{part}]" if isinstance(part, int) else f".{part}"
    return path


_NUMBER_ERRORS: Final = frozenset(
    {"float_type", "finite_number", "float_parsing", "int_from_float", "decimal_type"}
)


def _explain(item: ErrorDetails, fields: Mapping[str, Any]) -> str:
    """The problem of one pydantic error, phrased as the end of 'FIELD: ...'."""
    kind = item["type"]
    value = item.get("input")
    ctx = item.get("ctx") or {}
    got = f" (got {_show(value)})"
    if kind in _NUMBER_ERRORS:
        return "must be a finite number" + got
    if kind in ("int_type", "int_parsing"):
        return "must be an integer" + got
    if kind in ("bool_type", "bool_parsing"):
        return "must be true or false" + got
    if kind in ("string_type",):
        return "must be a string" + got
    if kind == "missing":
        return "is required but missing"
    if kind == "extra_forbidden":
        names = sorted(fields, key=lambda name: (name != "type", name != "t"))
        return f"is not a field of this message (fields: {', '.join(names)})"
    if kind == "greater_than":
        return f"must be > {ctx.get('gt')}{got}"
    if kind == "greater_than_equal":
        return f"must be >= {ctx.get('ge')}{got}"
    if kind == "less_than_equal":
        return f"must be <= {ctx.get('le')}{got}"
    if kind == "too_long":
        return f"must have at most {ctx.get('max_length')} items{got}"
    if kind == "too_short":
        return f"must have at least {ctx.get('min_length')} items{got}"
    if kind == "string_too_short":
        return "must not be empty"
    if kind == "string_pattern_mismatch":
        return "must be 1 to 128 of the characters A-Z a-z 0-9 . _ ~ : -" + got
    if kind == "string_too_long":
        return f"must be at most {ctx.get('max_length')} characters long"
    if kind == "list_type":
        return "must be a list" + got
    if kind in ("model_type", "model_attributes_type", "dict_type"):
        return "must be an object" + got
    if kind == "literal_error":
        return f"must be one of {ctx.get('expected')}{got}"
    if kind == "value_error":
        message = str(ctx.get("error", item["msg"])).removeprefix("Value error, ")
        scalar = not isinstance(value, dict | list | tuple)
        return message + (got if scalar else "")
    message = item["msg"]
    return message[0].lower() + message[1:] + got


def _describe(kind: str, model: type[BaseModel], error: ValidationError) -> str:
    """One sentence for the first problem, mentioning how many more there are."""
    items = error.errors(include_url=False)
    first = items[0]
    fields = model.model_fields
    loc = first["loc"]
    sub_fields: Mapping[str, Any] = fields
    if first["type"] == "extra_forbidden" and len(loc) > 1:
        sub_fields = PointerEvent.model_fields if kind == "pointers" else {}
    sentence = f"{_where(kind, loc)}: {_explain(first, sub_fields)}"
    if len(items) > 1:
        more = len(items) - 1
        sentence += f" (and {more} more problem{'s' if more > 1 else ''})"
    return sentence
