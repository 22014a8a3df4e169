"""The websocket carries every client message type to the robot (real Runtime, simulated robot):
each has the effect docs/protocol.md gives it, for the controller only."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from starlette.testclient import TestClient
from test_app_harness import HELLO, Talk, make_app, stopped, targets, ws_url

from mtrc.kinematics.description import HOME_PALM_POSITION
from mtrc.names import ARM_JOINTS, HAND_JOINTS


@pytest.fixture
def client(tmp_path: Path) -> Iterator[TestClient]:
    with TestClient(make_app(tmp_path)) as test_client:
        yield test_client


def test_welcome_describes_joints_modes_and_synergies(client: TestClient) -> None:
    """A new socket is greeted as an observer with every joint, the five modes, the synergies."""
    with client.websocket_connect(ws_url()) as ws:
        welcome = Talk(ws).welcome
    assert welcome["role"] == "observer"
    assert [j["name"] for j in welcome["joints"]] == [*ARM_JOINTS, *HAND_JOINTS]
    assert welcome["modes"] == [
        "synergy_absolute",
        "synergy_relative",
        "fingertips",
        "axes",
        "arm",
    ]
    assert welcome["synergies"][:2] == ["g1", "g2"]
    assert welcome["viewer_url"] is None  # the 3D view is off in these tests


def test_control_grants_the_lease_and_state_says_so(client: TestClient) -> None:
    """`control take` makes the page the controller; `take: false` gives the lease up."""
    with client.websocket_connect(ws_url()) as ws:
        talk = Talk(ws)
        assert talk.control()["role"] == "controller"
        talk.send({"type": "control", "take": False})
        assert talk.state_where(lambda s: s["role"] == "observer")["role"] == "observer"


def test_mode_switches_the_active_screen(client: TestClient) -> None:
    """`mode` sets the state's mode."""
    with client.websocket_connect(ws_url()) as ws:
        talk = Talk(ws)
        talk.control()
        talk.send({"type": "mode", "mode": "axes"})
        assert talk.state_where(lambda s: s["mode"] == "axes")["mode"] == "axes"


def test_heartbeat_is_acknowledged_for_latency(client: TestClient) -> None:
    """The state's `ack_t` echoes the `t` of this client's latest heartbeat, observer or not."""
    with client.websocket_connect(ws_url()) as ws:
        talk = Talk(ws)
        talk.send(HELLO)
        beat = talk.send({"type": "heartbeat"})
        assert talk.state_where(lambda s: s["ack_t"] == beat)["role"] == "observer"


def test_pinch_with_interlock_moves_hand_targets(client: TestClient) -> None:
    """A two-finger pinch on the synergy screen with the interlock held moves the hand."""
    with client.websocket_connect(ws_url()) as ws:
        talk = Talk(ws)
        talk.control()
        talk.send({"type": "mode", "mode": "synergy_absolute"})
        talk.engage()
        before = talk.fresh_state()
        down = [
            {"id": 1, "phase": "down", "x": 400, "y": 300},
            {"id": 2, "phase": "down", "x": 600, "y": 320},
        ]
        talk.send({"type": "pointers", "events": down})
        talk.hold_for(0.35)  # past the gesture's settle time
        for k in range(1, 8):
            moves = [
                {"id": 1, "phase": "move", "x": 400 - 20 * k, "y": 300},
                {"id": 2, "phase": "move", "x": 600 + 20 * k, "y": 320},
            ]
            talk.send({"type": "pointers", "events": moves})
        after = talk.fresh_state()
    assert after["interlock"]
    moved = [n for n in HAND_JOINTS if targets(after)[n] != targets(before)[n]]
    assert moved, "a pinch with the interlock held moved no hand joint"
    assert all(targets(after)[n] == targets(before)[n] for n in ARM_JOINTS)
    assert after["amplitudes"] != before["amplitudes"]


def test_pinch_without_interlock_does_not_move(client: TestClient) -> None:
    """The same pinch without the interlock moves nothing (gestures are still shown)."""
    with client.websocket_connect(ws_url()) as ws:
        talk = Talk(ws)
        talk.control()
        talk.send({"type": "mode", "mode": "synergy_absolute"})
        before = talk.fresh_state()
        talk.send(
            {
                "type": "pointers",
                "events": [
                    {"id": 1, "phase": "down", "x": 400, "y": 300},
                    {"id": 2, "phase": "down", "x": 600, "y": 320},
                ],
            }
        )
        for k in range(1, 8):
            talk.send(
                {
                    "type": "pointers",
                    "events": [{"id": 2, "phase": "move", "x": 600 + 25 * k, "y": 320}],
                }
            )
        after = talk.state_where(lambda s: len(s["gestures"]) == 1)
    assert targets(after) == targets(before)
    assert not after["interlock"]


def test_synergy_and_amplitude_presets(client: TestClient) -> None:
    """`synergy` selects a synergy; `amplitudes max` puts all three amplitudes at 50 and moves
    the hand, `zero` back to 0."""
    with client.websocket_connect(ws_url()) as ws:
        talk = Talk(ws)
        talk.control()
        talk.send({"type": "mode", "mode": "synergy_absolute"})
        talk.send({"type": "synergy", "name": "g2"})
        talk.engage()
        before = talk.fresh_state()
        talk.send({"type": "amplitudes", "preset": "max"})
        high = talk.state_where(lambda s: s["amplitudes"] == [50.0, 50.0, 50.0])
        assert targets(high) != targets(before)
        talk.send({"type": "amplitudes", "preset": "zero"})
        zero = talk.state_where(lambda s: s["amplitudes"] == [0.0, 0.0, 0.0])
    assert zero["interlock"]
    assert not talk.errors


def test_axis_moves_one_joint_and_zero_velocity_stops_it(client: TestClient) -> None:
    """`axis` with a velocity moves that joint's target only; velocity 0 stops it."""
    joint = "lwr_arm_0_joint"
    with client.websocket_connect(ws_url()) as ws:
        talk = Talk(ws)
        talk.control()
        talk.send({"type": "mode", "mode": "axes"})
        start = targets(talk.engage())
        talk.send({"type": "axis", "joint": joint, "velocity": 0.2})
        talk.hold_for(0.2)
        talk.send({"type": "axis", "joint": joint, "velocity": 0})
        first = targets(talk.fresh_state())
        talk.hold_for(0.1)
        second = targets(talk.fresh_state())
    assert first[joint] > start[joint]
    assert second[joint] == first[joint]
    assert all(first[n] == start[n] for n in start if n != joint)


def test_stop_brakes_a_move_to_rest(client: TestClient) -> None:
    """`stop` ends a move: the targets become where the robot comes to rest, at once, and
    every current target gets there (docs/protocol.md "Stopping")."""
    with client.websocket_connect(ws_url()) as ws:
        talk = Talk(ws)
        talk.control()
        talk.engage()
        talk.send({"type": "axis", "joint": "lwr_arm_1_joint", "velocity": 0.5})
        talk.hold_for(0.15)
        talk.send({"type": "stop"})
        state = talk.fresh_state()
        rest = talk.rests(state)
    joints = rest["joints"]
    assert joints["target"] == joints["current_target"]


def test_all_zero_with_confirm_sets_every_target_to_zero(client: TestClient) -> None:
    """`all_zero` with `confirm: true` sends every target to 0 (within its limits)."""
    with client.websocket_connect(ws_url()) as ws:
        talk = Talk(ws)
        welcome = talk.welcome
        talk.control()
        talk.engage()
        talk.send({"type": "all_zero", "confirm": True})
        state = talk.fresh_state()
    limits = {j["name"]: (j["lower"], j["upper"]) for j in welcome["joints"]}
    for name, value in targets(state).items():
        low, high = limits[name]
        assert value == pytest.approx(min(max(0.0, low), high), abs=1e-12)


def test_moves_without_the_interlock_are_refused(client: TestClient) -> None:
    """`amplitudes`, `axis` and `all_zero` without the interlock are refused, each error frame
    saying so by its cause (a page clears such a message once the interlock is on); nothing
    moves."""
    with client.websocket_connect(ws_url()) as ws:
        talk = Talk(ws)
        talk.control()
        talk.send({"type": "mode", "mode": "synergy_absolute"})
        before = talk.fresh_state()
        for message in (
            {"type": "amplitudes", "preset": "max"},
            {"type": "axis", "joint": "FFJ3", "velocity": 1.0},
            {"type": "all_zero", "confirm": True},
        ):
            talk.send(message)
            error = talk.error()
            assert error["code"] == "refused"
            assert error["ref"] == message["type"]
            assert error["cause"] == "interlock_off"
        after = talk.fresh_state()
    assert targets(after) == targets(before)


def test_interlock_release_stops_the_robot(client: TestClient) -> None:
    """Releasing the interlock stops a move at once (the robot brakes to rest and holds) and
    the state's interlock reads false."""
    with client.websocket_connect(ws_url()) as ws:
        talk = Talk(ws)
        talk.control()
        talk.engage()
        talk.send({"type": "axis", "joint": "lwr_arm_2_joint", "velocity": 0.5})
        talk.hold_for(0.1)
        talk.send({"type": "interlock", "engaged": False})
        state = talk.fresh_state()
        rest = talk.rests(state)
        talk.hold_for(0.1)
        later = talk.fresh_state()
    assert stopped(rest)
    assert targets(later) == targets(state)


def test_arm_home_and_steps_move_the_palm_target(client: TestClient) -> None:
    """`arm home` sends the palm target to the seed's home, each `arm step` moves it by the
    step [m]; `plane` moves the fingertip plane without an error."""
    with client.websocket_connect(ws_url()) as ws:
        talk = Talk(ws)
        talk.control()
        talk.send({"type": "mode", "mode": "arm"})
        talk.engage()
        talk.send({"type": "arm", "home": True})
        home = talk.state_where(lambda s: s["palm"] is not None)["palm"]
        talk.send({"type": "arm", "step": [0.01, 0, 0]})
        talk.send({"type": "arm", "step": [0, 0, -0.01]})
        stepped = talk.fresh_state()["palm"]
        talk.send({"type": "mode", "mode": "fingertips"})
        talk.send({"type": "plane", "offset": [0, 0, 0.01]})
        talk.fresh_state()
    assert home == pytest.approx(list(HOME_PALM_POSITION))
    assert stepped == pytest.approx([home[0] + 0.01, home[1], home[2] - 0.01])
    assert not talk.errors


def test_an_observers_hello_concerns_only_itself(client: TestClient) -> None:
    """An observer may say hello and send heartbeats; its robot commands are refused with
    `not_controller` and move nothing."""
    with client.websocket_connect(ws_url()) as owner, client.websocket_connect(ws_url()) as other:
        controller, observer = Talk(owner), Talk(other)
        controller.control()
        before = observer.fresh_state()
        observer.send({**HELLO, "width": 300})
        for message in (
            {"type": "mode", "mode": "axes"},
            {"type": "stop"},
            {"type": "interlock", "engaged": True},
        ):
            observer.send(message)
            error = observer.error()
            assert (error["code"], error["ref"]) == ("not_controller", message["type"])
        after = observer.fresh_state()
    assert after["role"] == "observer"
    assert targets(after) == targets(before)
    assert not after["interlock"]


def test_speed_scale_from_the_controller_only(client: TestClient) -> None:
    """The controller's `speed_scale` changes `state.speed_scale` for every page (the
    configured maximum stays); an observer's is answered with a `not_controller` error frame
    and changes nothing; a value above the maximum is refused."""
    with client.websocket_connect(ws_url()) as owner, client.websocket_connect(ws_url()) as other:
        controller, observer = Talk(owner), Talk(other)
        assert controller.control()["speed_scale"] == {"value": 1.0, "max": 1.0}
        controller.send({"type": "speed_scale", "value": 0.3})
        seen = observer.state_where(lambda s: s["speed_scale"]["value"] == 0.3)
        assert seen["speed_scale"] == {"value": 0.3, "max": 1.0}
        observer.send(HELLO)
        observer.send({"type": "speed_scale", "value": 0.05})
        error = observer.error()
        assert (error["code"], error["ref"]) == ("not_controller", "speed_scale")
        assert observer.fresh_state()["speed_scale"]["value"] == 0.3
        assert controller.fresh_state()["speed_scale"]["value"] == 0.3
        controller.send({"type": "speed_scale", "value": 1.5})
        error = controller.error()
        assert (error["code"], error["ref"]) == ("bad_message", "speed_scale")
        assert controller.fresh_state()["speed_scale"]["value"] == 0.3
