"""GraspSynergy: the lab's Matlab ascii files, theta = s0 + S alpha, and safe abduction
(seed 4.3, 5.5.3; robot.md 4a)."""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mtrc.control.abduction import (
    _GEOMETRY,
    CLEARANCE,
    _pair_clearance,
    default_limits,
    finger_clearance,
    model_limits,
    safe_abduction,
)
from mtrc.control.synergy import (
    HAND_TARGET_JOINTS,
    SYNERGY_TITLES,
    GraspSynergy,
    load_synergy_set,
)
from mtrc.control.synergy_files import (
    N_JOINTS,
    SYNERGY_JOINTS,
    SynergyFileError,
    parse_mean,
    parse_vecs,
)
from mtrc.kinematics.description import (
    DISTAL_LENGTH,
    HOME_POSE,
    MIDDLE_LENGTH,
    PROXIMAL_LENGTH,
)
from mtrc.kinematics.model import RobotModel

FINGERS = ("ff", "mf", "rf", "lf")
NEIGHBOURS = (("ff", "mf"), ("mf", "rf"), ("rf", "lf"))
MIN_TIP_DISTANCE = 0.015
"""Neighbouring fingertips keep at least this distance after safe abduction [m]."""


def matlab(rows: npt.ArrayLike) -> str:
    """Rows as Matlab's ``save -ascii`` writes them: ``%16.7e`` per number, one row a line."""
    array = np.atleast_2d(np.asarray(rows, dtype=float))
    return "".join("".join(f"{v:16.7e}" for v in row) + "\n" for row in array)


def synthetic(seed: int = 0) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """A mean inside the joint limits and a random 21 x 21 matrix [deg]."""
    rng = np.random.default_rng(seed)
    limits = default_limits()
    lower = np.degrees([limits[j][0] for j in SYNERGY_JOINTS])
    upper = np.degrees([limits[j][1] for j in SYNERGY_JOINTS])
    mean = lower + (upper - lower) * rng.uniform(0.3, 0.7, N_JOINTS)
    vecs = rng.normal(0.0, 0.2, (N_JOINTS, N_JOINTS))
    return mean, vecs


def write_pair(directory: Path, name: str, mean: npt.ArrayLike, vecs: npt.ArrayLike) -> None:
    (directory / f"{name}mean.txt").write_text(matlab(mean))
    (directory / f"{name}vecs.txt").write_text(matlab(vecs))


# --- files -----------------------------------------------------------------------------------


def test_loads_matlab_ascii_files(tmp_path: Path) -> None:
    """A mean file (one line of 21) and a vecs file (21 lines of 21) in Matlab's -ascii format
    load to the same numbers (to the file's 8 digits)."""
    mean, vecs = synthetic()
    write_pair(tmp_path, "g1", mean, vecs)
    synergy = GraspSynergy.from_files(tmp_path / "g1mean.txt", tmp_path / "g1vecs.txt")
    assert synergy.mean.shape == (21,) and synergy.vecs.shape == (21, 21)
    np.testing.assert_allclose(synergy.mean, mean, rtol=1e-7)
    np.testing.assert_allclose(synergy.vecs, vecs, rtol=1e-7, atol=1e-12)


def test_comments_exponents_and_layouts(tmp_path: Path) -> None:
    """'#' (and Matlab's '%') comment lines, blank lines, tabs, CRLF, exponents such as
    1.2345e+01 and a mean written one number per line all load."""
    mean, vecs = synthetic(1)
    mean_text = "# mean posture of grasp 1, degrees\r\n\r\n" + "".join(
        f"\t{v:.4e}\r\n" for v in mean
    )
    vecs_lines = ["% eigenvectors, one per column", "#"]
    vecs_lines += ["\t".join(f"{v:.16e}" for v in row) + "  # row" for row in vecs]
    (tmp_path / "m.txt").write_text(mean_text)
    (tmp_path / "v.txt").write_text("\n".join(vecs_lines) + "\n")
    synergy = GraspSynergy.from_files(tmp_path / "m.txt", tmp_path / "v.txt")
    np.testing.assert_allclose(synergy.mean, mean, rtol=1e-4)
    np.testing.assert_array_equal(synergy.vecs, vecs)
    assert parse_mean("1.2345e+01 " * 21)[0] == 12.345
    assert parse_mean("-1.0E-03," * 21)[5] == -0.001


def test_a_21_by_22_matrix_is_refused_naming_file_and_line(tmp_path: Path) -> None:
    """A vecs file with 22 columns is refused with a message naming the file and the line."""
    _, vecs = synthetic()
    path = tmp_path / "g1vecs.txt"
    path.write_text("# comment\n" + matlab(np.hstack([vecs, np.ones((21, 1))])))
    with pytest.raises(SynergyFileError, match=r"g1vecs\.txt line 2: 22 numbers, expected 21") as e:
        parse_vecs(path.read_text(), str(path))
    assert e.value.data["line"] == 2 and e.value.data["path"] == str(path)


@pytest.mark.parametrize(
    ("kind", "text", "message"),
    [
        ("mean", "1 " * 20, r"m\.txt line 1: 20 numbers, expected 21"),
        ("mean", "1\n" * 22, r"m\.txt: 22 numbers, expected 21"),
        ("mean", "1 2\n" + "1\n" * 19, r"m\.txt line 1: 2 numbers"),
        ("mean", "# nothing\n", r"m\.txt: no numbers"),
        ("mean", "1 " * 10 + "x1 " + "1 " * 10, r"m\.txt line 1: 'x1' is not a number"),
        ("mean", "1 " * 20 + "nan", r"m\.txt line 1: 'nan' is not a finite number"),
        ("vecs", matlab(np.ones((20, 21))), r"m\.txt: 20 rows, expected 21"),
        ("vecs", matlab(np.ones((22, 21))), r"m\.txt: 22 rows, expected 21"),
        ("vecs", matlab(np.ones((21, 21))).replace("\n", "", 1), r"m\.txt line 1: 42 numbers"),
    ],
)
def test_malformed_files_are_refused_with_a_clear_message(
    tmp_path: Path, kind: str, text: str, message: str
) -> None:
    """Wrong counts, stray text and non-finite numbers are refused, naming file and line."""
    path = tmp_path / "m.txt"
    path.write_text(text)
    parse = parse_mean if kind == "mean" else parse_vecs
    with pytest.raises(SynergyFileError, match=message):
        parse(path.read_text(), str(path))


def test_missing_file_is_refused(tmp_path: Path) -> None:
    """A missing file is a SynergyFileError naming it."""
    with pytest.raises(SynergyFileError, match=r"cannot read synergy file .*nope\.txt"):
        GraspSynergy.from_files(tmp_path / "nope.txt", tmp_path / "nope.txt")


def test_arrays_of_the_wrong_shape_are_refused() -> None:
    """from_arrays checks the shapes (21,) and (21, 21)."""
    mean, vecs = synthetic()
    with pytest.raises(SynergyFileError, match=r"shape \(20,\)"):
        GraspSynergy.from_arrays(mean[:20], vecs)
    with pytest.raises(SynergyFileError, match=r"shape \(21, 22\)"):
        GraspSynergy.from_arrays(mean, np.ones((21, 22)))


def test_a_lab_directory_drops_in(tmp_path: Path) -> None:
    """The lab's files, named G1MEAN_N.txt / G1VECS_N.txt .. as its C++ parser reads them,
    load unchanged, as g1 .. g8 with the grasp names, in order."""
    for n in range(8, 0, -1):
        mean, vecs = synthetic(n)
        (tmp_path / f"G{n}MEAN_N.txt").write_text(matlab(mean))
        (tmp_path / f"G{n}VECS_N.txt").write_text(matlab(vecs))
    synergies = load_synergy_set(tmp_path)
    assert list(synergies) == [f"g{n}" for n in range(1, 9)]
    assert synergies["g1"].title == "Tripod" and synergies["g8"].title == "Lateral tripod"
    assert [s.title for s in synergies.values()] == list(SYNERGY_TITLES.values())[:8]
    np.testing.assert_allclose(synergies["g3"].mean, synthetic(3)[0], rtol=1e-7)


def test_synergy_directory_loads_seed_names_and_skips_absent_grasps(tmp_path: Path) -> None:
    """g1mean.txt/g1vecs.txt (the seed's names) load; grasps without files are left out."""
    write_pair(tmp_path, "g2", *synthetic(2))
    write_pair(tmp_path, "g5", *synthetic(5))
    assert list(load_synergy_set(tmp_path)) == ["g2", "g5"]


def test_synergy_directory_errors(tmp_path: Path) -> None:
    """A missing or empty directory, or half a grasp, is refused with the path."""
    with pytest.raises(SynergyFileError, match="does not exist"):
        load_synergy_set(tmp_path / "absent")
    with pytest.raises(SynergyFileError, match="no synergy files"):
        load_synergy_set(tmp_path)
    mean, _ = synthetic()
    (tmp_path / "g4mean.txt").write_text(matlab(mean))
    with pytest.raises(SynergyFileError, match=r"g4 .* lacks g4vecs\.txt"):
        load_synergy_set(tmp_path)


# --- joints ----------------------------------------------------------------------------------


def test_zero_amplitudes_give_the_mean_in_radians() -> None:
    """alpha = 0 gives s0, in radians, for the 21 synergy joints; LFJ5 = 0; no wrist."""
    mean, vecs = synthetic()
    joints = GraspSynergy.from_arrays(mean, vecs).to_joints([0.0, 0.0, 0.0])
    assert tuple(joints) == HAND_TARGET_JOINTS
    assert "WRJ1" not in joints and "WRJ2" not in joints and joints["LFJ5"] == 0.0
    for name, value in zip(SYNERGY_JOINTS, mean, strict=True):
        assert joints[name] == pytest.approx(math.radians(value), abs=1e-12)


def test_amplitudes_add_the_first_three_eigenvectors() -> None:
    """theta = s0 + S[:, :3] alpha in the order of seed Table 5.1 (FFJ1 first, THJ5 last)."""
    mean = np.zeros(21)
    vecs = np.zeros((21, 21))
    vecs[0, 0] = 0.1  # FFJ1 by alpha1
    vecs[16, 1] = -0.2  # THJ1 by alpha2
    vecs[20, 2] = 0.3  # THJ5 by alpha3
    vecs[5, 3] = 1.0  # MFJ2 by alpha4: not passed
    joints = GraspSynergy.from_arrays(mean, vecs).to_joints([10.0, -20.0, 30.0])
    assert joints["FFJ1"] == pytest.approx(math.radians(1.0))
    assert joints["THJ1"] == pytest.approx(math.radians(4.0))
    assert joints["THJ5"] == pytest.approx(math.radians(9.0))
    assert joints["MFJ2"] == 0.0


def test_joints_are_clipped_to_the_limits() -> None:
    """Amplitudes that would drive a joint past its limit leave it at the limit."""
    mean = np.zeros(21)
    vecs = np.zeros((21, 21))
    vecs[1, 0] = 10.0  # FFJ2: 0..90 deg
    synergy = GraspSynergy.from_arrays(mean, vecs)
    assert synergy.to_joints([50.0])["FFJ2"] == pytest.approx(math.radians(90))
    assert synergy.to_joints([-50.0])["FFJ2"] == 0.0
    tight = GraspSynergy.from_arrays(mean, vecs, limits={"FFJ2": (0.0, 0.5)})
    assert tight.to_joints([50.0])["FFJ2"] == 0.5


def test_default_limits_are_the_robot_models(model: RobotModel) -> None:
    """Without explicit limits, a synergy clips to the robot model's hand limits."""
    assert set(default_limits()) == set(model_limits(model))
    for name, (lower, upper) in model_limits(model).items():
        assert default_limits()[name] == pytest.approx((lower, upper), abs=1e-9)


# --- safe abduction --------------------------------------------------------------------------


def tip_report(model: RobotModel, joints: Mapping[str, float]) -> tuple[float, list[str]]:
    """(least distance of neighbouring fingertips [m], colliding neighbouring finger links),
    with the arm at home."""
    q = model.q_from_dict(joints, model.q_from_dict(HOME_POSE))
    tips = {f: model.frame_pose(q, f"{f}tip")[0] for f in FINGERS}
    least = min(float(np.linalg.norm(tips[a] - tips[b])) for a, b in NEIGHBOURS)
    pairs = {frozenset(pair) for pair in NEIGHBOURS}
    colliding = [
        f"{a}-{b}" for a, b in model.colliding_pairs(q) if frozenset((a[:2], b[:2])) in pairs
    ]
    return least, colliding


def sweep_synergy() -> GraspSynergy:
    """A synthetic synergy whose amplitudes swing the J4s against each other while flexing:
    alpha1 turns FF and MF towards each other (and RF towards MF), alpha2 flexes every finger,
    alpha3 tilts LF towards RF and curls the distal joints."""
    mean = np.zeros(21)
    for finger in range(4):
        mean[4 * finger + 0] = 10.0  # J1
        mean[4 * finger + 1] = 20.0  # J2
        mean[4 * finger + 2] = 20.0  # J3
    vecs = np.zeros((21, 21))
    vecs[3, 0], vecs[7, 0], vecs[11, 0] = 0.4, -0.4, 0.3  # FFJ4 +, MFJ4 -, RFJ4 +
    for finger in range(4):
        vecs[4 * finger + 2, 1] = 0.9  # J3
        vecs[4 * finger + 1, 1] = 0.9  # J2
        vecs[4 * finger + 0, 2] = 0.9  # J1
    vecs[15, 2] = 0.4  # LFJ4 + (towards RF)
    return GraspSynergy.from_arrays(mean, vecs, name="sweep")


def test_safe_abduction_keeps_fingertips_apart_across_a_sweep(model: RobotModel) -> None:
    """Across a sweep of the three amplitudes, the raw synergy brings neighbouring fingers into
    contact; after the safe-abduction step, neighbouring fingertips stay >= 15 mm apart and no
    neighbouring finger links touch in the robot model."""
    synergy = sweep_synergy()
    values = (-50.0, -25.0, 0.0, 25.0, 50.0)
    raw_bad = 0
    for alphas in itertools.product(values, repeat=3):
        raw = synergy.to_joints(alphas)
        least, colliding = tip_report(model, raw)
        raw_bad += least < MIN_TIP_DISTANCE or bool(colliding)
        safe = synergy.to_safe_abduction(raw)
        least, colliding = tip_report(model, safe)
        assert least >= MIN_TIP_DISTANCE, (alphas, least)
        assert not colliding, (alphas, colliding)
    assert raw_bad > 10


@st.composite
def finger_postures(draw: st.DrawFn) -> dict[str, float]:
    """Any finger posture within the joint limits (J4..J1 of FF, MF, RF, LF) [rad]."""
    limits = default_limits()
    out = {}
    for finger in FINGERS:
        for j in (1, 2, 3, 4):
            name = f"{finger.upper()}J{j}"
            lower, upper = limits[name]
            out[name] = lower + (upper - lower) * draw(st.floats(0.0, 1.0))
    return out


@settings(max_examples=150, deadline=None)
@given(finger_postures())
def test_safe_abduction_property(model: RobotModel, joints: dict[str, float]) -> None:
    """For any finger posture, after the safe-abduction step neighbouring fingertips are
    >= 15 mm apart and no neighbouring finger links touch in the robot model; only the J4s
    change, and they stay within their limits."""
    safe = safe_abduction(joints)
    least, colliding = tip_report(model, safe)
    assert least >= MIN_TIP_DISTANCE
    assert not colliding
    limits = default_limits()
    for name, value in safe.items():
        if not name.endswith("J4"):
            assert value == joints[name]
        lower, upper = limits[name]
        assert lower <= value <= upper


@settings(max_examples=100, deadline=None)
@given(finger_postures())
def test_safe_abduction_is_idempotent(joints: dict[str, float]) -> None:
    """Applying the step twice changes nothing more than applying it once (to 1e-9 rad)."""
    once = safe_abduction(joints)
    twice = safe_abduction(once)
    for name in once:
        assert twice[name] == pytest.approx(once[name], abs=1e-9)


def test_safe_abduction_leaves_a_safe_hand_alone(model: RobotModel) -> None:
    """Straight fingers spread away from the middle finger, or a fist with parallel fingers,
    come out unchanged."""
    straight_spread = {f"{f}J{j}": 0.0 for f in ("FF", "MF", "RF", "LF") for j in (1, 2, 3)}
    straight_spread |= {"FFJ4": -0.3, "MFJ4": 0.0, "RFJ4": -0.2, "LFJ4": -0.34}
    fist = {f"{f}J{j}": 1.4 for f in ("FF", "MF", "RF", "LF") for j in (1, 2, 3)}
    fist |= {"FFJ4": 0.0, "MFJ4": 0.0, "RFJ4": 0.0, "LFJ4": 0.0}
    for joints in (straight_spread, fist):
        assert safe_abduction(joints) == joints
        assert tip_report(model, joints)[0] >= CLEARANCE


def test_converging_fingers_are_set_parallel_not_crossed(model: RobotModel) -> None:
    """FF turned fully towards MF and MF towards FF (J4 +20 and -20 deg, straight fingers):
    the step keeps MF and brings FF back so that the two no longer cross."""
    joints = {f"{f}J{j}": 0.0 for f in ("FF", "MF", "RF", "LF") for j in (1, 2, 3, 4)}
    joints |= {"FFJ4": math.radians(20), "MFJ4": math.radians(-20)}
    _, colliding = tip_report(model, joints)
    assert colliding
    safe = safe_abduction(joints)
    assert safe["MFJ4"] == joints["MFJ4"]
    assert -math.radians(21) < safe["FFJ4"] < -math.radians(18)  # FF leans with MF
    least, colliding = tip_report(model, safe)
    assert least >= MIN_TIP_DISTANCE and not colliding


def test_no_room_for_the_little_finger_scales_the_spread(model: RobotModel) -> None:
    """MF tilted fully towards FF, a curled RF following it and LF spread away: no J4 of LF
    alone gives room (its knuckle sits lower), so all J4s are scaled towards parallel until
    every pair has its clearance."""
    joints = {f"{f}J{j}": 0.0 for f in ("FF", "MF", "RF", "LF") for j in (1, 2, 3, 4)}
    twenty, ninety = math.radians(20), math.radians(90)
    joints |= {"FFJ3": -0.26, "FFJ4": -twenty, "MFJ3": -0.26, "MFJ4": -twenty}
    joints |= {"RFJ2": ninety, "RFJ3": ninety, "RFJ4": twenty, "LFJ3": ninety, "LFJ4": -twenty}
    safe = safe_abduction(joints)
    assert abs(safe["MFJ4"]) < abs(joints["MFJ4"])
    least, colliding = tip_report(model, safe)
    assert least >= MIN_TIP_DISTANCE and not colliding


# --- the fast safe abduction is the plain one ------------------------------------------------


def _plain_safe_abduction(
    joints: Mapping[str, float], limits: Mapping[str, tuple[float, float]] | None = None
) -> dict[str, float]:
    """``safe_abduction`` as first written, the reference for the faster one: the public
    ``finger_clearance`` for every evaluation, the whole 81-point grid evaluated, full sweeps."""
    bounds = {**default_limits(), **(limits or {})}
    segments = (PROXIMAL_LENGTH, MIDDLE_LENGTH, DISTAL_LENGTH)

    def reach(finger: str) -> tuple[float, float]:
        angle = u = low = high = 0.0
        for j, length in zip((3, 2, 1), segments, strict=True):
            angle += joints[f"{finger.upper()}J{j}"]
            u += length * math.cos(angle)
            low, high = min(low, u), max(high, u)
        return low, high

    reaches = {f: reach(f) for f in FINGERS}
    signs = {f: _GEOMETRY[f].sign for f in FINGERS}
    phi = {f: signs[f] * joints[f"{f.upper()}J4"] for f in FINGERS}
    ranges = {}
    for f in FINGERS:
        lower, upper = bounds[f"{f.upper()}J4"]
        low, high = sorted((signs[f] * lower, signs[f] * upper))
        ranges[f] = (low, high)

    def clearance(moving: str, fixed: str, value: float, fixed_value: float) -> float:
        if FINGERS.index(moving) < FINGERS.index(fixed):
            return finger_clearance(
                moving, fixed, value, fixed_value, reaches[moving], reaches[fixed]
            )
        return finger_clearance(fixed, moving, fixed_value, value, reaches[fixed], reaches[moving])

    def choose(moving: str, fixed: str, wanted: float, fixed_value: float) -> tuple[float, bool]:
        low, high = ranges[moving]
        wanted = min(max(wanted, low), high)
        if clearance(moving, fixed, wanted, fixed_value) >= CLEARANCE:
            return wanted, True
        grid = [low + (high - low) * i / 80 for i in range(81)]
        values = [clearance(moving, fixed, p, fixed_value) for p in grid]
        feasible = [p for p, d in zip(grid, values, strict=True) if d >= CLEARANCE]
        if not feasible:
            best = max(values)
            tied = (p for p, d in zip(grid, values, strict=True) if d == best)
            return min(tied, key=lambda p: abs(p - wanted)), False
        good, bad = min(feasible, key=lambda p: abs(p - wanted)), wanted
        for _ in range(40):
            middle = (good + bad) / 2
            if clearance(moving, fixed, middle, fixed_value) >= CLEARANCE:
                good = middle
            else:
                bad = middle
        return good, True

    def sweep(start: Mapping[str, float]) -> tuple[dict[str, float], bool]:
        out = dict(start)
        out["mf"] = min(max(out["mf"], ranges["mf"][0]), ranges["mf"][1])
        ok = True
        for moving, fixed in (("ff", "mf"), ("rf", "mf"), ("lf", "rf")):
            out[moving], found = choose(moving, fixed, out[moving], out[fixed])
            ok = ok and found
        return out, ok

    result, ok = sweep(phi)
    if not ok:
        good, bad = 0.0, 1.0
        result, _ = sweep({f: 0.0 for f in FINGERS})
        for _ in range(20):
            middle = (good + bad) / 2
            candidate, found = sweep({f: middle * v for f, v in phi.items()})
            if found:
                good, result = middle, candidate
            else:
                bad = middle
    out = dict(joints)
    for f in FINGERS:
        name = f"{f.upper()}J4"
        value = signs[f] * result[f]
        out[name] = joints[name] if value == joints[name] else value
    return out


@pytest.mark.parametrize("seed", range(3))
def test_safe_abduction_is_the_plain_search_to_the_bit(seed: int) -> None:
    """The faster safe abduction gives exactly (==, key order included) the J4s of the plain
    search, for hands within and beyond the limits, with other J4 limits (one of them a single
    value), including hands that need the spread scaled."""
    rng = np.random.default_rng(seed)
    limits = default_limits()
    scaled = 0
    for k in range(120):
        joints = {}
        for name in HAND_TARGET_JOINTS:
            lower, upper = limits[name]
            spare = 0.1 if k % 3 else 0.0
            joints[name] = float(rng.uniform(lower - spare, upper + spare))
        custom: dict[str, tuple[float, float]] | None = None
        if k % 5 == 0:
            custom = {}
            for f in FINGERS:
                low, high = sorted(float(v) for v in rng.uniform(-0.6, 0.6, 2))
                custom[f"{f.upper()}J4"] = (low, high)
            if k % 10 == 0:
                custom["MFJ4"] = (0.1, 0.1)
        fast, plain = safe_abduction(joints, custom), _plain_safe_abduction(joints, custom)
        assert list(fast.items()) == list(plain.items()), (joints, custom)
        scaled += abs(fast["MFJ4"]) < abs(min(max(joints["MFJ4"], -1.0), 1.0)) - 1e-12
    assert scaled > 0  # the scaling was exercised


def test_the_pair_clearance_is_finger_clearance_to_the_bit() -> None:
    """The per-pair clearance function the search evaluates is ``finger_clearance`` exactly,
    with either finger of a pair moving."""
    rng = np.random.default_rng(7)
    for _ in range(300):
        reaches = {
            f: (float(rng.uniform(-0.05, 0.0)), float(rng.uniform(0.0, 0.1))) for f in FINGERS
        }
        phi, phi_fixed = (float(v) for v in rng.uniform(-0.6, 0.6, 2))
        for a, b in (("ff", "mf"), ("mf", "rf"), ("rf", "lf")):
            expected = finger_clearance(a, b, phi, phi_fixed, reaches[a], reaches[b])
            assert _pair_clearance(a, b, phi_fixed, reaches)(phi) == expected
            expected = finger_clearance(a, b, phi_fixed, phi, reaches[a], reaches[b])
            assert _pair_clearance(b, a, phi_fixed, reaches)(phi) == expected
