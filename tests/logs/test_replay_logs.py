"""The golden touch logs replay to their recorded outputs, and each shows the behaviour a user
would notice (the hand closes on a pinch, the robot stops when the interlock goes, ...).

The logs and goldens are written by ``make_logs.py`` (see there); the synergies they use are
the synthetic test set in ``synergies/``.
"""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mtrc.bench import physics
from mtrc.cli import main
from mtrc.config import load_settings
from mtrc.control.palm_yaw import palm_tilt
from mtrc.kinematics.model import RobotModel
from mtrc.names import ALL_JOINTS, ARM_JOINTS
from mtrc.server.replay import read_entries, replay_records
from mtrc.touch.protocol import CLIENT_MESSAGE_TYPES, MODES

HERE = Path(__file__).resolve().parent
CONFIG = HERE / "replay.toml"
LOGS = sorted(p for p in HERE.glob("*.jsonl") if not p.name.endswith(".replay.jsonl"))
GOLDEN = [p for p in LOGS if p.with_suffix(".replay.jsonl").exists()]
Record = dict[str, Any]

FLOAT_TOLERANCE = 1e-9


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return RobotModel.build()


def config_for(log: Path) -> Path:
    """A log's replay config: ``NAME.toml`` beside it if there is one, else ``replay.toml``."""
    own = log.with_suffix(".toml")
    return own if own.exists() else CONFIG


@pytest.fixture(scope="module")
def outputs(model: RobotModel) -> dict[str, list[Record]]:
    """Every golden log replayed once with its config (the replays are shared by the tests
    below)."""
    return {
        log.stem: [
            json.loads(json.dumps(r))
            for r in replay_records(read_entries(log), load_settings(config_for(log)), model)
        ]
        for log in GOLDEN
    }


def _same(a: Any, b: Any, where: str) -> None:
    """Equal, floats within FLOAT_TOLERANCE, everything else exactly."""
    if isinstance(a, float) or isinstance(b, float):
        assert isinstance(a, int | float) and isinstance(b, int | float), where
        assert not isinstance(a, bool) and not isinstance(b, bool), where
        assert math.isclose(a, b, rel_tol=0.0, abs_tol=FLOAT_TOLERANCE), f"{where}: {a} != {b}"
    elif isinstance(a, dict):
        assert isinstance(b, dict) and list(a) == list(b), f"{where}: keys differ"
        for key in a:
            _same(a[key], b[key], f"{where}.{key}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), f"{where}: lengths differ"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same(x, y, f"{where}[{i}]")
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


def _golden(name: str) -> list[Record]:
    text = (HERE / f"{name}.replay.jsonl").read_text()
    return [json.loads(line) for line in text.splitlines()]


def _lines(name: str) -> list[dict[str, Any]]:
    return [json.loads(line) for line in (HERE / f"{name}.jsonl").read_text().splitlines()]


def _by_type(records: list[Record], kind: str) -> list[Record]:
    return [r for r in records if r["type"] == kind]


def _flexion(record: Record, field: str = "targets") -> float:
    """The summed J2 and J3 flexion of the four fingers [rad]: larger is a more closed hand."""
    return sum(record[field][f"{f}J{j}"] for f in ("FF", "MF", "RF", "LF") for j in (2, 3))


def _palm(model: RobotModel, record: Record, field: str) -> tuple[np.ndarray, np.ndarray]:
    q = model.q_from_dict(record[field])
    return model.frame_pose(q, "palm")


# --------------------------------------------------------------------------------------------
# The set of logs


def test_there_are_at_least_ten_logs_covering_every_mode_and_message() -> None:
    """tests/logs holds at least ten replayable logs with goldens, plus a malformed one; together
    they use every screen and every client message type, and ``invalid`` records."""
    assert len(GOLDEN) >= 10
    kinds: set[str] = set()
    modes: set[str] = set()
    for log in LOGS:
        for line in _lines(log.stem):
            kinds.add(line["type"])
            if line["type"] == "mode":
                modes.add(line["mode"])
    assert set(CLIENT_MESSAGE_TYPES) <= kinds
    assert "invalid" in kinds
    assert modes == set(MODES)


def test_the_physics_bench_grasps_with_the_golden_bottle_grasp() -> None:
    """``mtrc bench physics``'s grasp session holds, sample by sample, the current targets of
    the bottle grasp's golden (its package file is what ``make_logs.py`` writes from it)."""
    golden = (HERE / "grasp_bottle.replay.jsonl").read_text()
    records = [json.loads(line) for line in golden.splitlines()]
    expected = {round((r["t"] - records[0]["t"]) / 10.0): r["current_targets"] for r in records}
    held: dict[str, float] = {}
    schedule = dict(physics.grasp_commands())
    assert max(schedule) == max(expected)
    for sample in range(max(expected) + 1):
        held = schedule.get(sample, held)
        if sample in expected:
            assert held == expected[sample], f"sample {sample}"
    assert physics.grasp_commands(physics.grasp_commands_file(golden)) == physics.grasp_commands()


@pytest.mark.parametrize("log", GOLDEN, ids=lambda p: p.stem)
def test_replay_reproduces_the_golden_output(log: Path, outputs: dict[str, list[Record]]) -> None:
    """Replaying a log gives its golden output again: floats within 1e-9, the rest exactly."""
    golden = _golden(log.stem)
    produced = outputs[log.stem]
    assert len(produced) == len(golden)
    for a, b in zip(produced, golden, strict=True):
        _same(a, b, f"{log.stem} in={b['in']}")


def test_records_follow_the_protocol(outputs: dict[str, list[Record]]) -> None:
    """Every record has docs/protocol.md's fields (and ``scene`` on the physics backend), every
    joint in targets, current targets and measured values, and counts the log's lines
    (``invalid`` lines included, header not)."""
    fields = [
        "in", "t", "type", "mode", "interlock", "gestures", "amplitudes", "palm", "fingertips",
        "targets", "current_targets", "measured",
    ]  # fmt: skip
    for name, records in outputs.items():
        lines = [line for line in _lines(name) if line["type"] != "log"]
        assert [r["in"] for r in records] == [
            i for i, line in enumerate(lines) if line["type"] != "invalid"
        ]
        physics = load_settings(config_for(HERE / f"{name}.jsonl")).robot.backend == "mujoco"
        for r in records:
            assert list(r) == ([*fields, "scene"] if physics else fields)
            for field in ("targets", "current_targets", "measured"):
                assert list(r[field]) == list(ALL_JOINTS)


# --------------------------------------------------------------------------------------------
# What each log shows


def test_pinch_closes_and_spreading_opens_the_hand(outputs: dict[str, list[Record]]) -> None:
    """Absolute synergy: pinching a two-finger gesture closes the hand's targets, spreading it
    opens them; the presets set all amplitudes to 50 and to 0."""
    records = outputs["pinch_absolute"]
    sizes = [(r, r["gestures"][0]["size"]) for r in records if r["gestures"]]
    unlocked = [(r, s) for r, s in sizes if not r["gestures"][0]["locked"]]
    first = unlocked[0][0]
    smallest_at = min(range(len(unlocked)), key=lambda i: unlocked[i][1])
    pinched = unlocked[smallest_at][0]
    spread = unlocked[-1][0]
    assert unlocked[smallest_at][1] < 0.5 * unlocked[0][1]
    assert pinched["amplitudes"][0] < first["amplitudes"][0]
    assert _flexion(pinched) > _flexion(first) + 0.5
    assert _flexion(spread) < _flexion(pinched) - 0.5
    presets = _by_type(records, "amplitudes")
    assert presets[0]["amplitudes"] == [50.0, 50.0, 50.0]
    assert presets[1]["amplitudes"] == [0.0, 0.0, 0.0]
    assert records[-1]["interlock"] is False


def test_relative_rotation_and_translation_raise_alpha3_and_alpha2(
    outputs: dict[str, list[Record]],
) -> None:
    """Relative synergy (a log without ``rt``, another screen): turning the two-finger gesture
    clockwise by 60 degrees raises alpha3 by 40 / pi per radian, moving it right raises alpha2;
    alpha1 stays (the size does not change)."""
    records = outputs["rotate_relative"]
    before = next(r for r in records if r["gestures"] and not r["gestures"][0]["locked"])
    after = [r for r in records if r["gestures"]][-1]
    d1, d2, d3 = (b - a for a, b in zip(before["amplitudes"], after["amplitudes"], strict=True))
    assert d3 == pytest.approx(40.0 / math.pi * math.radians(60.0), abs=1.5)
    assert d2 > 10.0
    assert abs(d1) < 1.0


def test_three_finger_gesture_moves_the_palm_and_the_arm(
    model: RobotModel, outputs: dict[str, list[Record]]
) -> None:
    """A three-finger gesture sets a palm target inside the safe box; the arm's targets follow
    in legs (never more than 15 degrees from the measured arm), the targets keep the palm
    facing down, and by the end the measured palm is at the target."""
    records = outputs["arm_gesture"]
    with_palm = [r for r in records if r["palm"] is not None]
    assert with_palm
    box = load_settings().arm.safe_box
    for r in with_palm:
        for value, (low, high) in zip(r["palm"], box, strict=True):
            assert low <= value <= high
    assert with_palm[-1]["palm"][0] > with_palm[0]["palm"][0] + 0.1  # moved right: +x
    for r in records:
        jump = max(abs(r["targets"][j] - r["measured"][j]) for j in ARM_JOINTS)
        assert jump <= math.radians(15.0) + 1e-9
        if r["interlock"]:  # released, the targets are wherever the arm stopped
            _, rotation = _palm(model, r, "targets")
            assert math.degrees(palm_tilt(rotation)) < 0.5
    position, _ = _palm(model, records[-2], "measured")
    assert np.linalg.norm(position - np.array(with_palm[-1]["palm"])) < 0.01


def test_count_changes_lock_the_gesture_for_the_settle_time(
    outputs: dict[str, list[Record]],
) -> None:
    """Each pointer-count change locks the gesture for 0.25 s; while locked its changes do not
    reach the amplitudes, and a three-finger gesture does not change them either."""
    records = outputs["count_changes"]
    for prev, r in itertools.pairwise(records):
        if r["gestures"] and r["gestures"][0]["locked"]:
            assert r["amplitudes"] == prev["amplitudes"]
        if r["gestures"] and len(r["gestures"][0]["pointers"]) == 3:
            assert r["amplitudes"] == prev["amplitudes"]
    counts = [len(r["gestures"][0]["pointers"]) for r in records if r["gestures"]]
    assert [c for i, c in enumerate(counts) if i == 0 or c != counts[i - 1]] == [1, 2, 3, 2]
    changes = {tuple(r["amplitudes"]) for r in records}
    assert len(changes) > 3  # the unlocked two-finger snapshots moved them


def test_fingertips_lift_and_return(outputs: dict[str, list[Record]]) -> None:
    """Direct fingertip mapping: fingers take thtip, fftip, mftip in touch-down order; the
    lifted thumb stays (not present, same goal) while later fingers are down; a finger put down
    near it takes it over; the last present finger's lift removes it; the hand moves."""
    records = outputs["fingertips_lift_return"]
    links = [[f["link"] for f in r["fingertips"]] for r in records]
    assert ["thtip", "fftip", "mftip"] in links
    absent = [r for r in records if r["fingertips"] and not r["fingertips"][0]["present"]]
    assert absent
    lifted_at = records.index(absent[0])
    held = records[lifted_at - 1]["fingertips"][0]["world"]
    assert all(r["fingertips"][0]["world"] == held for r in absent)
    back = records[records.index(absent[-1]) + 1]
    assert back["fingertips"][0]["present"] and back["fingertips"][0]["pointer"] == 9
    assert any(link == ["thtip", "fftip"] for link in links[records.index(back) :])
    assert records[-1]["fingertips"] == []
    first, last = records[0], records[-1]
    assert max(abs(last["targets"][j] - first["targets"][j]) for j in ALL_JOINTS) > 0.1


def test_interlock_release_mid_gesture_stops_the_robot(outputs: dict[str, list[Record]]) -> None:
    """Releasing the interlock mid-gesture: the hand brakes to rest (the targets become the
    rest positions at once, the current targets run on to them, never back) and stays there
    while the fingers go on; the interlock reads false; engaging again resumes nothing until
    the gesture moves."""
    records = outputs["interlock_release"]
    releases = [r for r in _by_type(records, "interlock") if not r["interlock"]]
    release = releases[0]
    at = records.index(release)
    engage = next(r for r in records[at:] if r["type"] == "interlock" and r["interlock"])
    _assert_brakes_to_rest(records[at - 1 : records.index(engage)])
    frozen = records[at : records.index(engage) + 1]
    assert all(not r["interlock"] for r in frozen[:-1])
    assert all(r["targets"] == release["targets"] for r in frozen)
    assert frozen[-2]["amplitudes"] != release["amplitudes"]  # the controls followed
    moved = [r for r in records[records.index(engage) :] if r["targets"] != release["targets"]]
    assert moved and moved[0]["type"] == "pointers"


def test_heartbeat_loss_stops_the_robot_after_250_ms(outputs: dict[str, list[Record]]) -> None:
    """When the page's heartbeats stop, the robot stops 250 ms after the last one: every
    record from then on has the interlock false and targets frozen where the robot comes to
    rest, which it reaches without turning back."""
    name = "heartbeat_loss"
    records = outputs[name]
    lines = [line for line in _lines(name) if line["type"] != "log"]
    last_beat = max(line["rt"] for line in lines if line["type"] in ("heartbeat", "interlock"))
    before = [r for r in records if r["t"] < last_beat + 250.0]
    after = [r for r in records if r["t"] >= last_beat + 250.0]
    assert before[-1]["interlock"] is True
    assert after and all(r["interlock"] is False for r in after)
    assert all(r["targets"] == after[0]["targets"] for r in after)
    assert after[0]["targets"] != before[-1]["targets"]  # the stop overwrote the gesture's
    _assert_brakes_to_rest([before[-1], *after])


def test_axis_moves_and_stop(outputs: dict[str, list[Record]]) -> None:
    """Axis screen: a move while the interlock is released is refused (nothing changes); a
    constant-speed move advances its target; ``stop`` brakes every joint to rest; a zero
    velocity ends a move where it comes to rest."""
    records = outputs["stop_axes"]
    axes = _by_type(records, "axis")
    refused = axes[0]
    assert refused["interlock"] is False
    assert refused["targets"] == records[records.index(refused) - 1]["targets"]
    ffj3 = [r["targets"]["FFJ3"] for r in records[records.index(axes[1]) : records.index(axes[2])]]
    assert ffj3[-1] > ffj3[0] + 0.1
    stop = records.index(_by_type(records, "stop")[0])
    _assert_brakes_to_rest(records[stop - 1 : records.index(axes[3])])
    end_move = axes[-1]
    later = [r for r in records[records.index(end_move) :] if r["interlock"]]
    assert len(later) > 3
    assert all(r["targets"]["MFJ3"] == end_move["targets"]["MFJ3"] for r in later)


def test_all_zero_needs_the_interlock_and_a_confirmation(
    outputs: dict[str, list[Record]],
) -> None:
    """All axes to zero: refused while the interlock is released (nothing changes); the frame
    without ``confirm`` that the server refused gets no record; confirmed, every target goes
    to 0 (within its limits) and the robot follows."""
    name = "all_zero"
    records = outputs[name]
    lines = [line for line in _lines(name) if line["type"] != "log"]
    invalid = [i for i, line in enumerate(lines) if line["type"] == "invalid"]
    assert invalid and not any(r["in"] in invalid for r in records)
    refused, confirmed = _by_type(records, "all_zero")
    assert refused["targets"] == records[records.index(refused) - 1]["targets"]
    limits = {name: (lo, hi) for name, lo, hi in _limits()}
    for joint, value in confirmed["targets"].items():
        lo, hi = limits[joint]
        assert value == min(max(0.0, lo), hi)
    end = records[-2]
    assert max(abs(end["measured"][j] - end["targets"][j]) for j in ARM_JOINTS) < 0.05


def _limits() -> list[tuple[str, float, float]]:
    model = RobotModel.build()
    return [
        (name, float(model.lower[i]), float(model.upper[i]))
        for i, name in enumerate(model.joint_names)
    ]


def _assert_brakes_to_rest(records: list[Record]) -> None:
    """A braking stop between the first two of ``records`` (docs/protocol.md "Stopping"): from the
    second on, the targets stay where they are (the rest positions); every current target runs
    on monotonically in the direction it moves (never back) to its target, and the last record
    is at rest (current targets == targets)."""
    before, stopped = records[0], records[1:]
    rest = stopped[0]["targets"]
    assert all(r["targets"] == rest for r in stopped)
    for name in rest:
        path = [before["current_targets"][name]] + [r["current_targets"][name] for r in stopped]
        direction = math.copysign(1.0, rest[name] - path[0])
        assert all(direction * (b - a) >= -1e-12 for a, b in itertools.pairwise(path)), name
    assert stopped[-1]["current_targets"] == rest


def test_arm_teleop_steps_and_home(model: RobotModel, outputs: dict[str, list[Record]]) -> None:
    """Arm tele-op: each step moves the palm target by 1 cm along its axis and the arm's
    targets with it; home puts the target at (0, y_min, z_max) and the arm goes there; a step
    while the interlock is released is refused and changes nothing."""
    records = outputs["arm_teleop"]
    arms = _by_type(records, "arm")
    steps = [[0.01, 0, 0], [0.01, 0, 0], [0, 0.01, 0], [0, 0, -0.01], [0, 0, -0.01]]
    start, _ = _palm(model, arms[0], "measured")  # the first step starts at the measured palm
    expected = np.array(start)
    for r, step in zip(arms, steps, strict=False):
        expected = expected + np.array(step)
        assert np.allclose(r["palm"], expected, atol=1e-12)
        assert r["targets"] != records[records.index(r) - 1]["targets"]
    home = arms[5]
    assert home["palm"] == [0.0, -1.2, 1.17]
    refused = arms[6]
    assert refused["interlock"] is False
    assert refused["targets"] == records[records.index(refused) - 1]["targets"]
    position, _ = _palm(model, records[records.index(refused) - 2], "measured")
    assert np.linalg.norm(position - np.array([0.0, -1.2, 1.17])) < 0.002


def test_plane_moves_the_fingertip_goals_and_is_clipped(
    outputs: dict[str, list[Record]],
) -> None:
    """Moving the fingertip plane shifts every fingertip's world goal by the offset; a move
    that would take the palm out of the safe box is clipped."""
    records = outputs["plane_fingertips"]
    planes = _by_type(records, "plane")
    offsets = [[0, 0, 0.02], [-0.01, -0.02, 0]]
    for r, offset in zip(planes, offsets, strict=False):
        before = records[records.index(r) - 1]["fingertips"]
        for a, b in zip(before, r["fingertips"], strict=True):
            assert np.allclose(np.subtract(b["world"], a["world"]), offset, atol=1e-12)
    clipped = planes[2]
    before = records[records.index(clipped) - 1]["fingertips"][0]["world"]
    moved = clipped["fingertips"][0]["world"][1] - before[1]
    assert 0.0 < moved < 0.5


def _speed(records: list[Record], joint: str, start_ms: float, end_ms: float) -> float:
    """How fast ``joint``'s current target moved between the first and the last record in
    [start_ms, end_ms] [rad/s]."""
    window = [r for r in records if start_ms <= r["t"] <= end_ms]
    first, last = window[0], window[-1]
    moved = abs(last["current_targets"][joint] - first["current_targets"][joint])
    return moved / ((last["t"] - first["t"]) / 1000.0)


def test_speed_scale_slows_the_robot_and_keeps_under_its_ceiling(
    model: RobotModel, outputs: dict[str, list[Record]]
) -> None:
    """Live speed scale under the ceiling 0.8 of ``speed_scale.toml``: a finger's
    constant-speed move goes at 0.8 of its maximum; lowered to 0.2, below that speed, the robot
    brakes to rest; 0.9, above the ceiling, is refused (nothing changes); the next move goes at
    0.2 of the maximum; back at 0.8, All Zero's arm move gets faster than 0.2 allows and brakes
    to rest when the scale is lowered again; with the interlock released a new scale moves
    nothing."""
    records = outputs["speed_scale"]
    finger, arm = "FFJ3", "lwr_arm_0_joint"
    v_max = {j: float(model.max_velocity[model.joint_names.index(j)]) for j in (finger, arm)}
    fast_move, slow_move, end_move = _by_type(records, "axis")
    lowered, refused, _restored, lowered_again, unlocked = _by_type(records, "speed_scale")
    fast = _speed(records, finger, fast_move["t"] + 250, lowered["t"])
    assert fast == pytest.approx(0.8 * v_max[finger], rel=0.02)
    at = records.index(lowered)
    _assert_brakes_to_rest(records[at - 1 : records.index(refused)])
    assert refused["targets"] == records[records.index(refused) - 1]["targets"]
    slow = _speed(records, finger, slow_move["t"] + 150, end_move["t"])
    assert slow == pytest.approx(0.2 * v_max[finger], rel=0.02)
    zero = _by_type(records, "all_zero")[0]
    assert zero["targets"][arm] == 0.0
    assert _speed(records, arm, lowered_again["t"] - 100, lowered_again["t"]) > 0.2 * v_max[arm]
    at = records.index(lowered_again)
    _assert_brakes_to_rest(records[at - 1 : records.index(unlocked) - 1])
    assert lowered_again["targets"][arm] != 0.0  # stopped on the way
    assert unlocked["interlock"] is False
    assert unlocked["targets"] == records[records.index(unlocked) - 1]["targets"]


def test_malformed_log_exits_2_naming_the_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`mtrc replay` of a log with a malformed line exits 2 with one line naming line 4, and
    writes no output."""
    out = tmp_path / "out.jsonl"
    code = main(["replay", str(HERE / "malformed.jsonl"), "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 2
    assert captured.out == ""
    assert captured.err.count("\n") == 1 and "line 4" in captured.err
    assert not out.exists()


def test_cli_replay_writes_the_golden(tmp_path: Path) -> None:
    """`mtrc replay LOG --out OUT --config FILE` writes the golden output and exits 0."""
    out = tmp_path / "out.jsonl"
    assert (
        main(["replay", str(HERE / "all_zero.jsonl"), "--out", str(out), "--config", str(CONFIG)])
        == 0
    )
    produced = [json.loads(line) for line in out.read_text().splitlines()]
    golden = _golden("all_zero")
    assert len(produced) == len(golden)
    for a, b in zip(produced, golden, strict=True):
        _same(a, b, f"all_zero in={b['in']}")


def test_physics_palm_goes_down_over_the_resting_objects(
    outputs: dict[str, list[Record]], model: RobotModel
) -> None:
    """On the physics backend: five 1 cm steps take the measured palm 5 cm down, the objects
    rest on the table all along (a reset changes nothing there), home brings the palm back."""
    records = outputs["physics_reset"]
    steps = _by_type(records, "arm")
    z = [_palm(model, r, "measured")[0][2] for r in records]
    assert min(z) == pytest.approx(1.17 - 0.05, abs=0.005)
    assert z[-1] == pytest.approx(1.17, abs=0.005)
    assert len(steps) == 6
    start = records[0]["scene"]["objects"]
    assert len(start) == 5
    for r in records:
        for a, b in zip(r["scene"]["objects"], start, strict=True):
            assert a["on_table"]
            assert math.dist(a["position"], b["position"]) < 0.001, (r["in"], a["name"])
    assert len(_by_type(records, "scene_reset")) == 2


def _object(record: Record, thing: str) -> Record:
    """``thing``'s entry in the record's ``scene.objects``."""
    found: Record = next(o for o in record["scene"]["objects"] if o["name"] == thing)
    return found


@pytest.mark.parametrize(
    ("log", "thing", "mode"),
    [
        ("grasp_cube", "cube", "arm"),
        ("grasp_bottle", "bottle", "arm"),
        ("grasp_cylinder_power", "bottle", "arm"),
        ("fingertips_cube", "cube", "fingertips"),
    ],
)
def test_physics_grasp_lifts_the_object_and_holds_it(
    outputs: dict[str, list[Record]], log: str, thing: str, mode: str
) -> None:
    """On the physics backend: a grasp lifts the object at least 5 cm off the table and it
    stays up (in the hand) for the last 2 s; the other objects stay where they are. The
    grasps: g1 (tripod) at full amplitudes around the cube, g1 pinched fully closed around
    the standing bottle and the power grasp g9 (power disk) pinched closed around it, each
    followed by palm steps up to the top of the safe box (1.17 m); and three fingers on the
    fingertip screen around the cube, lifted by the mapping plane."""
    records = outputs[log]
    rest_z = _object(records[0], thing)["position"][2]
    end_ms = records[-1]["t"]
    held = [r for r in records if r["t"] >= end_ms - 2000.0]
    assert len(held) > 30
    assert all(_object(r, thing)["position"][2] >= rest_z + 0.05 for r in held)
    assert all(_object(r, thing)["on_table"] for r in held)  # up in the hand, not fallen
    assert records[-1]["mode"] == mode
    if mode == "arm":
        palms = [r["palm"][2] for r in records if r["palm"] is not None]
        assert max(palms) == pytest.approx(1.17)
    else:
        assert max(len(r["fingertips"]) for r in records) == 3
    start = {o["name"]: o["position"] for o in records[0]["scene"]["objects"]}
    for obj in records[-1]["scene"]["objects"]:
        if obj["name"] != thing:
            assert math.dist(obj["position"], start[obj["name"]]) < 0.002, obj["name"]


def test_power_grasp_log_closes_g9_by_a_pinch(outputs: dict[str, list[Record]]) -> None:
    """``grasp_cylinder_power`` selects the power grasp g9 on the synergy screen and a
    two-finger pinch closes it (alpha1 to -50) before the palm goes up with the bottle."""
    lines = _lines("grasp_cylinder_power")
    assert [line["name"] for line in lines if line["type"] == "synergy"] == ["g9"]
    records = outputs["grasp_cylinder_power"]
    closed = [r for r in records if r["amplitudes"] is not None and r["amplitudes"][0] <= -49.0]
    assert closed and closed[0]["mode"] == "synergy_absolute"
    first_up = next(r for r in records[records.index(closed[0]) :] if r["type"] == "arm")
    rest_z = _object(records[0], "bottle")["position"][2]
    assert _object(first_up, "bottle")["position"][2] < rest_z + 0.01  # the arm lifts it


def test_physics_all_zero_lets_the_held_bottle_fall(outputs: dict[str, list[Record]]) -> None:
    """The bottle held 5 cm and more above the table (the grasp of ``grasp_bottle``), then All
    Zero: every hand target goes to 0 (the hand opens flat) and the bottle falls: it ends at
    rest low, standing or lying on the table (its centre no higher than when it stood there)
    or fallen off it."""
    records = outputs["drop_all_zero"]
    rest_z = _object(records[0], "bottle")["position"][2]
    zero = next(i for i, r in enumerate(records) if r["type"] == "all_zero")
    assert _object(records[zero], "bottle")["position"][2] >= rest_z + 0.05
    hand = [j for j in ALL_JOINTS if j not in ARM_JOINTS]
    assert all(records[-1]["targets"][j] == 0.0 for j in hand)
    last = _object(records[-1], "bottle")
    assert last["position"][2] <= rest_z + 0.005 or not last["on_table"]
    before = _object(records[-30], "bottle")["position"]
    assert math.dist(before, last["position"]) < 0.002  # at rest
