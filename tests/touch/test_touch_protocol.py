"""Wire models: every client message parses, round-trips and is refused with a useful sentence."""

from __future__ import annotations

import json
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mtrc.errors import BadMessageError, RefusedError
from mtrc.names import ALL_JOINTS
from mtrc.robot.axes import BrakingError, InterlockError
from mtrc.touch.protocol import (
    CLIENT_MESSAGE_ADAPTER,
    CLIENT_MESSAGE_TYPES,
    MODES,
    SYNERGY_NAMES,
    Hello,
    PointerEvent,
    Pointers,
    SpeedScale,
    dump_client_message,
    parse_client_message,
)
from mtrc.touch.server_messages import (
    ErrorFrame,
    FingertipRecord,
    GestureRecord,
    IkStatus,
    JointInfo,
    JointsState,
    SpeedScaleState,
    State,
    Welcome,
    dump_server_message,
    error_frame,
)

HELLO = {"type": "hello", "t": 0, "v": 1, "width": 1280, "height": 800, "px_per_mm": 5.2, "dpr": 2}

VALID: dict[str, dict[str, Any]] = {
    "hello": HELLO,
    "control": {"type": "control", "t": 1.5, "take": True},
    "mode": {"type": "mode", "t": 2, "mode": "fingertips"},
    "pointers": {
        "type": "pointers",
        "t": 3,
        "events": [
            {"id": 1, "phase": "down", "x": 10, "y": 20.5},
            {"id": 1, "phase": "move", "x": 11, "y": 21},
            {"id": 1, "phase": "up", "x": 11, "y": 21},
            {"id": 2, "phase": "cancel", "x": -3, "y": 900},
        ],
    },
    "interlock": {"type": "interlock", "t": 4, "engaged": False},
    "heartbeat": {"type": "heartbeat", "t": 5},
    "synergy": {"type": "synergy", "t": 6, "name": "g3"},
    "amplitudes": {"type": "amplitudes", "t": 7, "preset": "max"},
    "axis": {"type": "axis", "t": 8, "joint": "FFJ3", "velocity": -0.25},
    "stop": {"type": "stop", "t": 9},
    "all_zero": {"type": "all_zero", "t": 10, "confirm": True},
    "arm": {"type": "arm", "t": 11, "step": [0.01, 0, -0.01]},
    "plane": {"type": "plane", "t": 12, "offset": [0, 0.05, 0]},
    "speed_scale": {"type": "speed_scale", "t": 13, "value": 0.25},
    "scene_reset": {"type": "scene_reset", "t": 14},
}


def refused(obj: Any) -> BadMessageError:
    """Parse ``obj`` (dumped to JSON unless it is a string) and return the error it raises."""
    raw = obj if isinstance(obj, str) else json.dumps(obj)
    with pytest.raises(BadMessageError) as caught:
        parse_client_message(raw)
    return caught.value


def with_(kind: str, **changes: Any) -> dict[str, Any]:
    """The valid example of ``kind`` with some fields changed (None removes one)."""
    obj = dict(VALID[kind])
    for key, value in changes.items():
        if value is None:
            obj.pop(key, None)
        else:
            obj[key] = value
    return obj


def test_every_message_type_has_an_example() -> None:
    """Every client message type of docs/protocol.md is known and covered below."""
    assert set(VALID) == set(CLIENT_MESSAGE_TYPES)


@pytest.mark.parametrize("kind", sorted(VALID))
def test_every_message_type_round_trips(kind: str) -> None:
    """Each message type parses, and its dump parses back to the same message."""
    message = parse_client_message(json.dumps(VALID[kind]))
    assert message.type == kind
    again = parse_client_message(dump_client_message(message))
    assert again == message
    assert parse_client_message(json.dumps(VALID[kind]).encode()) == message


def test_arm_home_round_trips() -> None:
    """``arm`` with ``home: true`` parses and round-trips without a step."""
    message = parse_client_message(json.dumps({"type": "arm", "t": 0, "home": True}))
    assert json.loads(dump_client_message(message)) == {"t": 0.0, "type": "arm", "home": True}


def test_union_adapter_agrees_with_parser() -> None:
    """The discriminated union validates the same objects the parser accepts."""
    for obj in VALID.values():
        assert CLIENT_MESSAGE_ADAPTER.validate_python(obj) == parse_client_message(json.dumps(obj))


finite = st.floats(allow_nan=False, allow_infinity=False)
coordinate = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)
event = st.builds(
    lambda i, ph, x, y: {"id": i, "phase": ph, "x": x, "y": y},
    st.integers(-(2**31), 2**31),
    st.sampled_from(["down", "move", "up", "cancel"]),
    coordinate,
    coordinate,
)


@settings(max_examples=60, deadline=None)
@given(
    t=st.floats(min_value=0, max_value=1e12),
    events=st.lists(event, max_size=30).filter(
        lambda evs: len({e["id"] for e in evs if e["phase"] == "down"}) <= 10
    ),
)
def test_pointer_frames_round_trip(t: float, events: list[dict[str, Any]]) -> None:
    """Any valid pointers frame survives dump and parse unchanged, numbers bit for bit."""
    message = parse_client_message(json.dumps({"type": "pointers", "t": t, "events": events}))
    assert isinstance(message, Pointers)
    assert [(e.id, e.phase, e.x, e.y) for e in message.events] == [
        (e["id"], e["phase"], e["x"], e["y"]) for e in events
    ]
    assert parse_client_message(dump_client_message(message)) == message


@settings(max_examples=40, deadline=None)
@given(
    width=st.floats(1, 100000),
    height=st.integers(1, 100000),
    px_per_mm=st.floats(0.5, 100),
    dpr=st.floats(0.1, 16),
    client_id=st.none() | st.text("abcdefXYZ0123456789-_.~:", min_size=1, max_size=128),
)
def test_hello_round_trips(
    width: float, height: int, px_per_mm: float, dpr: float, client_id: str | None
) -> None:
    """Any hello within docs/protocol.md's bounds is accepted and round-trips."""
    obj = with_("hello", width=width, height=height, px_per_mm=px_per_mm, dpr=dpr)
    if client_id is not None:
        obj["client_id"] = client_id
    message = parse_client_message(json.dumps(obj))
    assert isinstance(message, Hello)
    assert message.client_id == client_id
    assert parse_client_message(dump_client_message(message)) == message


@pytest.mark.parametrize(
    ("obj", "where", "hint"),
    [
        (with_("hello", width=0), "hello.width", ">= 1"),
        (with_("hello", height=100001), "hello.height", "<= 100000"),
        (with_("hello", px_per_mm=0.4), "hello.px_per_mm", ">= 0.5"),
        (with_("hello", px_per_mm=101), "hello.px_per_mm", "<= 100"),
        (with_("hello", dpr=0.05), "hello.dpr", ">= 0.1"),
        (with_("hello", dpr=17), "hello.dpr", "<= 16"),
        (with_("hello", v=2), "hello.v", "must be 1"),
        (with_("hello", v=True), "hello.v", "must be 1"),
        (with_("hello", client_id=""), "hello.client_id", "1 to 128 of the characters"),
        (with_("hello", client_id="a b"), "hello.client_id", "1 to 128 of the characters"),
        (with_("hello", client_id="x" * 129), "hello.client_id", "1 to 128 of the characters"),
        (with_("hello", width=None), "hello.width", "missing"),
        (with_("heartbeat", t=-1), "heartbeat.t", ">= 0"),
        (with_("heartbeat", t=None), "heartbeat.t", "missing"),
        (with_("mode", mode="drive"), "mode.mode", "synergy_absolute"),
        (with_("synergy", name="g10"), "synergy.name", "'g9'"),
        (with_("amplitudes", preset="half"), "amplitudes.preset", "'zero'"),
        (with_("axis", joint="FFJ9"), "axis.joint", "unknown joint"),
        (with_("axis", velocity=100), "axis.velocity", "<= 10"),
        (with_("all_zero", confirm=False), "all_zero.confirm", "explicit confirm"),
        (with_("all_zero", confirm=None), "all_zero.confirm", "missing"),
        (with_("all_zero", confirm=1), "all_zero.confirm", "must be true"),
        (with_("arm", step=[0.2, 0, 0]), "arm.step[0]", "<= 0.1"),
        (with_("arm", step=[0.01, 0]), "arm.step", "3 numbers"),
        (with_("arm", step=None), "arm", "exactly one of step"),
        (with_("arm", home=True), "arm", "exactly one of step"),
        ({"type": "arm", "t": 0, "home": False}, "arm.home", "must be true"),
        (with_("plane", offset=[0, 0, 0, 0]), "plane.offset", "3 numbers"),
        (with_("plane", offset=[0, 2, 0]), "plane.offset[1]", "<= 1"),
        (with_("speed_scale", value=0), "speed_scale.value", "> 0"),
        (with_("speed_scale", value=-0.5), "speed_scale.value", "> 0"),
        (with_("speed_scale", value=1.01), "speed_scale.value", "<= 1"),
        (with_("speed_scale", value=None), "speed_scale.value", "missing"),
        (with_("control", take="yes"), "control.take", "true or false"),
        (with_("interlock", engaged=1), "interlock.engaged", "true or false"),
        (
            with_("pointers", events=[{"id": 1, "phase": "tap", "x": 0, "y": 0}]),
            "pointers.events[0].phase",
            "'down'",
        ),
        (
            with_("pointers", events=[{"id": 1.5, "phase": "down", "x": 0, "y": 0}]),
            "pointers.events[0].id",
            "integer",
        ),
        (
            with_("pointers", events=[{"id": 1, "phase": "down", "x": 2e6, "y": 0}]),
            "pointers.events[0].x",
            "<= 1000000",
        ),
        (
            with_("pointers", events=[{"id": 1, "phase": "down", "x": 0}]),
            "pointers.events[0].y",
            "missing",
        ),
        (
            with_("pointers", events=[{"id": 1, "phase": "down", "x": 0, "y": 0}] * 201),
            "pointers.events",
            "at most 200",
        ),
        (
            with_(
                "pointers",
                events=[{"id": i, "phase": "down", "x": 0, "y": 0} for i in range(11)],
            ),
            "pointers.events",
            "at most 10",
        ),
    ],
)
def test_bounds_are_enforced_with_a_helpful_message(obj: Any, where: str, hint: str) -> None:
    """A value outside docs/protocol.md's bounds is refused with a sentence naming the field and
    the bound."""
    error = refused(obj)
    assert error.code == "bad_message"
    assert error.detail.startswith(where + ": "), error.detail
    assert hint in error.detail, error.detail
    assert "\n" not in error.detail
    assert error.data["ref"] == obj["type"]


def test_ten_pointers_down_and_reused_ids_are_fine() -> None:
    """Ten pointers down at once, or many ids that go down one after another, are accepted."""
    ten = [{"id": i, "phase": "down", "x": 0, "y": 0} for i in range(10)]
    parse_client_message(json.dumps(with_("pointers", events=ten)))
    taps = []
    for i in range(40):
        taps += [
            {"id": i, "phase": "down", "x": 0, "y": 0},
            {"id": i, "phase": "up", "x": 0, "y": 0},
        ]
    parse_client_message(json.dumps(with_("pointers", events=taps)))


@pytest.mark.parametrize("token", ["NaN", "Infinity", "-Infinity"])
def test_non_finite_numbers_are_rejected(token: str) -> None:
    """NaN and Infinity tokens (which Python's json would accept) are refused, naming the field."""
    raw = (
        '{"type":"pointers","t":1,"events":[{"id":1,"phase":"down","x":1,"y":2},'
        f'{{"id":1,"phase":"move","x":3,"y":4}},{{"id":1,"phase":"move","x":5,"y":6}},'
        f'{{"id":1,"phase":"move","x":{token},"y":2}}]}}'
    )
    error = refused(raw)
    assert error.detail == f"pointers.events[3].x: must be a finite number (got {token})"
    assert error.data["ref"] == "pointers"
    assert refused(f'{{"type":"stop","t":{token}}}').detail.startswith("stop.t: must be a finite")


@pytest.mark.parametrize(
    ("obj", "where"),
    [
        (with_("axis", velocity=True), "axis.velocity"),
        (with_("heartbeat", t=False), "heartbeat.t"),
        (with_("hello", width=True), "hello.width"),
        (with_("arm", step=[True, 0, 0]), "arm.step[0]"),
        (
            with_("pointers", events=[{"id": 1, "phase": "down", "x": True, "y": 0}]),
            "pointers.events[0].x",
        ),
        (
            with_("pointers", events=[{"id": True, "phase": "down", "x": 0, "y": 0}]),
            "pointers.events[0].id",
        ),
        (with_("axis", velocity="0.5"), "axis.velocity"),
        (with_("speed_scale", value=True), "speed_scale.value"),
        (with_("speed_scale", value="0.5"), "speed_scale.value"),
        (with_("speed_scale", value=[0.5]), "speed_scale.value"),
    ],
)
def test_bools_and_strings_are_not_numbers(obj: dict[str, Any], where: str) -> None:
    """true/false or a numeric string where a number belongs is refused."""
    error = refused(obj)
    assert error.detail.startswith(where + ": must be "), error.detail


@pytest.mark.parametrize("token", ["NaN", "Infinity", "-Infinity"])
def test_speed_scale_is_a_finite_fraction(token: str) -> None:
    """``speed_scale`` takes 0 < value <= 1, as an integer or a decimal (1 and 1.0 are the
    full configured speed); NaN and infinities are refused naming the field, and an extra
    field is refused."""
    assert parse_client_message('{"type":"speed_scale","t":0,"value":1}') == SpeedScale(
        t=0.0, value=1.0
    )
    message = parse_client_message('{"type":"speed_scale","t":0,"value":0.001}')
    assert isinstance(message, SpeedScale) and message.value == 0.001
    error = refused(f'{{"type":"speed_scale","t":0,"value":{token}}}')
    assert error.detail == f"speed_scale.value: must be a finite number (got {token})"
    assert error.data["ref"] == "speed_scale"
    extra = refused(with_("speed_scale", scale=0.5))
    assert extra.detail.startswith("speed_scale.scale: is not a field"), extra.detail


def test_integers_and_decimals_are_both_numbers() -> None:
    """Numbers may be integers or decimals, including integral decimals for ids and v."""
    message = parse_client_message(
        json.dumps(with_("pointers", events=[{"id": 3.0, "phase": "down", "x": 1, "y": 2.5}]))
    )
    assert isinstance(message, Pointers)
    assert message.events[0] == PointerEvent(id=3, phase="down", x=1.0, y=2.5)
    assert isinstance(parse_client_message(json.dumps(with_("hello", v=1.0))), Hello)


def test_unknown_type_is_rejected_listing_the_known_ones() -> None:
    """A misspelt type is refused, the error names it and lists the valid types."""
    error = refused({"type": "helo", "t": 0})
    assert error.detail.startswith('unknown message type "helo"; expected one of hello, ')
    assert all(kind in error.detail for kind in CLIENT_MESSAGE_TYPES)
    assert error.data["ref"] == "helo"


@pytest.mark.parametrize(
    ("obj", "where"),
    [
        (with_("heartbeat", rt=12), "heartbeat.rt"),
        (with_("hello", widht=100), "hello.widht"),
        (
            with_("pointers", events=[{"id": 1, "phase": "down", "x": 0, "y": 0, "pressure": 1}]),
            "pointers.events[0].pressure",
        ),
    ],
)
def test_unknown_fields_are_rejected(obj: dict[str, Any], where: str) -> None:
    """A field the message does not have (a typo, or a log's rt on the wire) is refused."""
    error = refused(obj)
    assert error.detail.startswith(where + ": is not a field of this message"), error.detail


@pytest.mark.parametrize(
    ("raw", "hint"),
    [
        ("not json", "not valid JSON"),
        ("[1, 2]", "must be a JSON object"),
        ('"hello"', "must be a JSON object"),
        ("{}", "no 'type'"),
        ('{"type": 7, "t": 0}', "'type' must be a string"),
        (b"\xff\xfe", "not UTF-8"),
        ("[" * 100000, "longer than 65536 bytes"),
    ],
)
def test_unreadable_frames_have_no_ref(raw: str | bytes, hint: str) -> None:
    """A frame whose type cannot be read is refused with ref None and a reason."""
    with pytest.raises(BadMessageError) as caught:
        parse_client_message(raw)
    assert hint in caught.value.detail
    assert caught.value.data["ref"] is None


def test_deep_nesting_is_a_bad_message_not_a_crash() -> None:
    """A pathological frame nested deeply is refused as a bad message."""
    with pytest.raises(BadMessageError) as caught:
        parse_client_message("[" * 60000)
    assert caught.value.data["ref"] is None


def test_several_problems_are_counted() -> None:
    """With several problems the sentence names the first and counts the rest."""
    error = refused(with_("hello", width=0, height=0, dpr=0))
    assert error.detail.startswith("hello.width: must be >= 1")
    assert error.detail.endswith("(and 2 more problems)")


def test_error_frame_from_an_mtrc_error() -> None:
    """An MtrcError becomes an error frame with its code, detail, ref and cause (null but for
    the refusals a page acts on)."""
    frame = error_frame(refused({"type": "helo", "t": 0}))
    assert frame == ErrorFrame(code="bad_message", detail=frame.detail, ref="helo")
    other = error_frame(RefusedError("the lease is held"), ref="control")
    assert json.loads(dump_server_message(other)) == {
        "type": "error",
        "code": "refused",
        "detail": "the lease is held",
        "ref": "control",
        "cause": None,
    }
    interlock = error_frame(InterlockError("the interlock is not engaged"), ref="axis")
    assert (interlock.code, interlock.cause) == ("refused", "interlock_off")
    assert error_frame(BrakingError("the robot is braking")).cause == "braking"


def test_server_messages_serialise() -> None:
    """welcome and state serialise to the JSON shapes of docs/protocol.md."""
    welcome = Welcome(
        role="observer",
        joints=[
            JointInfo(
                name=name,
                group="arm" if name.startswith("lwr") else "hand",
                lower=-1.0,
                upper=1.0,
                max_velocity=1.0,
                controllable=name != "FFJ1",
            )
            for name in ALL_JOINTS
        ],
        synergies=list(SYNERGY_NAMES),
        modes=list(MODES),
        viewer_url="/viewer/",
    )
    data = json.loads(dump_server_message(welcome))
    assert data["type"] == "welcome" and data["v"] == 1 and len(data["joints"]) == 31
    state = State(
        t=10.0,
        robot="ok",
        ack_t=None,
        initialized=True,
        interlock=False,
        mode="synergy_absolute",
        role="controller",
        joints=JointsState(names=["FFJ3"], target=[0.1], current_target=[0.0], measured=[0.0]),
        gestures=[
            GestureRecord(
                id=1,
                pointers=[3, 4],
                center=(1.0, 2.0),
                size=3.0,
                orientation=0.5,
                thumb=4,
                locked=False,
            )
        ],
        amplitudes=(0.0, 0.0, 0.0),
        palm=None,
        fingertips=[FingertipRecord(link="thtip", pointer=3, present=True, world=(0, 0, 1))],
        ik=IkStatus(ok=True, ms=1.5, error_code=0),
        speed_scale=SpeedScaleState(value=0.25, max=0.5),
    )
    data = json.loads(dump_server_message(state))
    assert data["gestures"][0] == {
        "id": 1,
        "pointers": [3, 4],
        "center": [1.0, 2.0],
        "size": 3.0,
        "orientation": 0.5,
        "thumb": 4,
        "locked": False,
    }
    assert data["speed_scale"] == {"value": 0.25, "max": 0.5}
    assert State.model_validate_json(dump_server_message(state)) == state
