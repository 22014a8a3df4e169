"""The server's websocket messages (docs/protocol.md "Server to client"): ``welcome``, ``state``
and ``error``, as pydantic models, with ``dump_server_message`` (compact JSON) and
``error_frame`` (the frame of an ``MtrcError``). The client's messages are in ``protocol.py``.

Units as on the wire: joint values [rad], velocities [rad/s], positions [m, world], times [ms].
"""

from __future__ import annotations

from typing import Annotated, Literal, TypeAlias

from pydantic import BaseModel, ConfigDict, Field

from mtrc.errors import ErrorCause, MtrcError
from mtrc.touch.protocol import Role


class _ServerModel(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class JointInfo(_ServerModel):
    """One joint as ``welcome`` describes it; limits [rad], ``max_velocity`` [rad/s]."""

    name: str
    group: Literal["arm", "hand"]
    lower: float
    upper: float
    max_velocity: float
    controllable: bool
    coupled_to: str | None = None
    """The joint this one is coupled to on the real hand (a finger's J1 to its J2, Shadow's J0
    tendon: ``mtrc.names.COUPLED_J1``), else None (additive extension); the page greys it out."""


class Welcome(_ServerModel):
    """The server's first message on a socket."""

    type: Literal["welcome"] = "welcome"
    v: Literal[1] = 1
    role: Role
    joints: list[JointInfo]
    synergies: list[str]
    modes: list[str]
    viewer_url: str | None = None


class GestureRecord(_ServerModel):
    """A gesture as ``state`` and the replay output show it (CSS px, rad)."""

    id: int
    pointers: list[int]
    """Pointer ids in the order they touched down."""
    center: tuple[float, float]
    size: float
    orientation: float
    thumb: int
    locked: bool


class FingertipRecord(_ServerModel):
    """A fingertip of direct mapping; ``world`` [m]."""

    link: str
    pointer: int | None
    present: bool
    world: tuple[float, float, float] | None


class JointsState(_ServerModel):
    """Joint values [rad], each list in ``names`` order; null where not known yet (before the
    robot's first joint states)."""

    names: list[str]
    target: list[float | None]
    current_target: list[float | None]
    measured: list[float | None]


class IkStatus(_ServerModel):
    """The last IK answer: ``ms`` solver time; ``detail`` a sentence for a person (None on
    success)."""

    ok: bool
    ms: float
    error_code: int
    detail: str | None = None


NoticeCause: TypeAlias = Literal["safe_box", "interlock_off", "braking"]
"""Why a notice was posted: a target or the plane kept inside the safe box, gestures not
applied because the interlock is off, or because a braking stop is under way."""


class Notice(_ServerModel):
    """The latest notice for the operator (additive extension): ``n`` counts notices, so a
    page shows each once; ``detail`` is the sentence (e.g. a target kept in the safe box);
    ``cause`` says why, for a page to act on without reading the sentence."""

    n: int
    detail: str
    cause: NoticeCause


class SpeedScaleState(_ServerModel):
    """The live speed scale (additive extension): ``value`` now, ``max`` the configured
    ``axes.speed_scale`` that no page may exceed; both fractions of the axes' maximum speeds."""

    value: float
    max: float


class SceneObjectState(_ServerModel):
    """One object of the physics scene: world position [m], quaternion ``[x, y, z, w]``."""

    name: str
    position: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]
    on_table: bool


class SceneState(_ServerModel):
    """``state.scene``: the objects, and a sentence naming those that fell off the table."""

    objects: list[SceneObjectState]
    detail: str | None


class RecordingState(_ServerModel):
    """``state.recording``: whether this session is recorded, and why not (a sentence)."""

    on: bool
    detail: str | None


class StateSnapshot(_ServerModel):
    """One tick's ``state``, the same for every client: every field but ``role``, ``ack_t``
    and ``recording``, in the wire's order. The Runtime builds one (``Runtime.snapshot``), the
    hub encodes it once (``mtrc.server.wire.StateFrame``) and the 3D view draws it."""

    type: Literal["state"] = "state"
    t: float
    """Server time [ms], monotonic, increasing."""
    robot: Literal["initializing", "ok", "lost"]
    robot_detail: str | None = None
    """While ``robot`` is not ``ok``: what each backend lacks or reports, as a sentence."""
    initialized: bool
    interlock: bool
    mode: str | None
    """The active screen, one of ``welcome.modes`` (``Mode`` and any mode a table row adds),
    None before the first ``mode`` message."""
    joints: JointsState
    gestures: list[GestureRecord]
    amplitudes: tuple[float, float, float]
    palm: tuple[float, float, float] | None
    palm_yaw: float | None = None
    """The palm target's yaw [rad], None without a target (additive extension)."""
    plane: list[tuple[float, float, float]] | None = None
    """The fingertip plane's corners [m, world] on the fingertip screen (additive extension)."""
    fingertips: list[FingertipRecord]
    ik: IkStatus | None
    notice: Notice | None = None
    """The latest notice (additive extension)."""
    speed_scale: SpeedScaleState
    """The live speed scale and its ceiling (additive extension of docs/protocol.md)."""
    scene: SceneState | None = None
    """The physics backend's objects; None on other backends."""


class State(StateSnapshot):
    """The server's periodic state (<= 30 Hz) as one client gets it: the snapshot completed
    with the client's ``role``, ``ack_t`` and ``recording``."""

    role: Role
    ack_t: float | None
    """The ``t`` of the last heartbeat from this client [ms]."""
    recording: RecordingState | None = None
    """Whether this session is recorded (absent where the server does not record)."""


class ErrorFrame(_ServerModel):
    """A refused message: ``detail`` is a sentence, ``ref`` the offending message's type,
    ``cause`` (additive extension) why a refusal a page acts on was made (``interlock_off``,
    ``braking``: ``MtrcError.cause``), else None."""

    type: Literal["error"] = "error"
    code: str
    detail: str
    ref: str | None = None
    cause: ErrorCause | None = None


ServerMessage: TypeAlias = Annotated[
    Welcome | State | ErrorFrame,
    Field(discriminator="type"),
]


def dump_server_message(message: Welcome | State | ErrorFrame) -> str:
    """The message as one compact JSON text frame."""
    return message.model_dump_json()


def error_frame(error: MtrcError, ref: str | None = None) -> ErrorFrame:
    """The ``error`` frame for ``error``: its code and detail, and ``ref`` (given, or the
    error's ``data["ref"]``)."""
    if ref is None:
        found = error.data.get("ref")
        ref = found if isinstance(found, str) else None
    return ErrorFrame(code=error.code, detail=error.detail, ref=ref, cause=error.cause)
