"""`mtrc synergies build` and the committed synergies/ data: eight grasp synergies from IK
postures and PCA, in the lab's file format (seed 4.3, 5.5.3)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest

from mtrc.cli import build_parser, main
from mtrc.control.synergy import (
    N_JOINTS,
    SYNERGY_JOINTS,
    SYNERGY_TITLES,
    GraspSynergy,
    load_synergy_set,
    model_limits,
)
from mtrc.kinematics.model import RobotModel
from mtrc.offline.grasp_objects import GRASPS
from mtrc.offline.synergy_build import (
    DEFAULT_POSTURES,
    FLEXION_JOINTS,
    build_synergies,
    default_directory,
    principal_components,
)

FloatArray = npt.NDArray[np.float64]
COMMITTED = default_directory()
FILES = [f"g{k}{kind}.txt" for k in range(1, 10) for kind in ("mean", "vecs")] + ["README.md"]
STATED_SHARE = 0.90
"""The first three components explain at least this share of every grasp's variance."""
TIPS = ("fftip", "mftip", "rftip", "lftip")


@pytest.fixture(scope="module")
def committed(model: RobotModel) -> dict[str, GraspSynergy]:
    return load_synergy_set(COMMITTED, limits=model_limits(model))


def _header(path: Path, prefix: str) -> str:
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.startswith(prefix):
            return line[len(prefix) :]
    raise AssertionError(f"{path} has no line starting with {prefix!r}")


def _variances(directory: Path, name: str) -> npt.NDArray[np.float64]:
    text = _header(directory / f"{name}vecs.txt", "# component variances [deg^2]:")
    return np.array([float(v) for v in text.split()])


def _counts(directory: Path, name: str) -> tuple[int, int]:
    text = _header(directory / f"{name}vecs.txt", "# postures:")
    found = re.fullmatch(r"\s*(\d+) kept, (\d+) dropped", text)
    assert found is not None, text
    return int(found[1]), int(found[2])


def _readme_table(directory: Path) -> dict[str, list[str]]:
    """The README table's rows by grasp: title, kept, dropped, PC1 %, PC1-2 %, PC1-3 %."""
    rows = {}
    for line in (directory / "README.md").read_text(encoding="utf-8").splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 7 and re.fullmatch(r"g\d", cells[0]):
            rows[cells[0]] = cells[1:]
    return rows


def _tip_distances(model: RobotModel, posture: dict[str, float]) -> npt.NDArray[np.float64]:
    """Distances [m] of the four fingertips from the thumb tip, the arm at home."""
    q = model.q_from_dict(posture, model.home())
    thumb, _ = model.frame_pose(q, "thtip")
    return np.array([np.linalg.norm(model.frame_pose(q, tip)[0] - thumb) for tip in TIPS])


# --- the committed data ----------------------------------------------------------------------


def test_committed_files_load_as_eight_orthonormal_synergies(
    committed: dict[str, GraspSynergy],
) -> None:
    """The shipped synergies/ folder loads with the lab-format loader: g1..g8 with their grasp
    names, 21 joints each, and S's columns orthonormal (unit eigenvectors) within 1e-6."""
    assert list(committed) == list(SYNERGY_TITLES)
    for name, synergy in committed.items():
        assert synergy.title == SYNERGY_TITLES[name]
        assert synergy.mean.shape == (N_JOINTS,)
        assert synergy.vecs.shape == (N_JOINTS, N_JOINTS)
        gram = synergy.vecs.T @ synergy.vecs
        assert np.abs(gram - np.eye(N_JOINTS)).max() < 1e-6, name


def test_positive_first_amplitude_opens_the_hand(
    committed: dict[str, GraspSynergy], model: RobotModel
) -> None:
    """For every grasp, alpha1 = +50 (a wide two-finger gesture) opens the hand from the mean
    posture: the fingers' flexion (J1..J3) decreases and the fingertips move away from the
    thumb tip (the first finger's and on average), on the posture the hand is sent."""
    flexion = [SYNERGY_JOINTS.index(j) for j in FLEXION_JOINTS]
    for name, synergy in committed.items():
        assert synergy.vecs[flexion, 0].sum() < 0.0, name
        closed, opened = synergy.posture([0.0]), synergy.posture([50.0])
        assert sum(opened[j] for j in FLEXION_JOINTS) < sum(closed[j] for j in FLEXION_JOINTS)
        before, after = _tip_distances(model, closed), _tip_distances(model, opened)
        assert after[0] > before[0], name
        assert after.mean() > before.mean(), name


def test_first_three_components_explain_the_stated_share(
    committed: dict[str, GraspSynergy],
) -> None:
    """The first three amplitudes, the ones the controls use, explain at least 90 % of every
    grasp's posture variance (the seed reports 80-90 % for the original data), and the README
    states the smallest share."""
    shares = []
    for name in committed:
        variances = _variances(COMMITTED, name)
        assert variances.shape == (N_JOINTS,)
        assert (np.diff(variances) <= 0).all(), f"{name}: components not sorted by variance"
        share = variances[:3].sum() / variances.sum()
        assert share >= STATED_SHARE, f"{name}: {share:.3f}"
        shares.append(share)
    readme = " ".join((COMMITTED / "README.md").read_text(encoding="utf-8").split())
    assert f"the first three explain at least {100 * min(shares):.1f} %" in readme


def test_zero_amplitudes_give_the_mean_within_the_joint_limits(
    committed: dict[str, GraspSynergy], model: RobotModel
) -> None:
    """Amplitudes (0, 0, 0) (the screens' zero button) give s0 itself, a posture inside every
    joint's limits."""
    limits = model_limits(model)
    for name, synergy in committed.items():
        assert np.array_equal(synergy.to_degrees([0.0, 0.0, 0.0]), synergy.mean)
        for joint, value in zip(SYNERGY_JOINTS, synergy.mean, strict=True):
            lower, upper = limits[joint]
            assert lower - 1e-9 <= math.radians(value) <= upper + 1e-9, (name, joint, value)


def test_readme_variance_table_matches_the_files() -> None:
    """The README's table (postures kept/dropped, share of PC1, PC1-2, PC1-3) is the one the
    vecs files' headers give, for the eight grasps in order, each from the default number of
    object instances."""
    table = _readme_table(COMMITTED)
    assert list(table) == list(SYNERGY_TITLES)
    for name, (title, kept_text, dropped_text, *shares) in table.items():
        assert title == SYNERGY_TITLES[name]
        kept, dropped = int(kept_text), int(dropped_text)
        assert (kept, dropped) == _counts(COMMITTED, name)
        assert kept + dropped == DEFAULT_POSTURES
        variances = _variances(COMMITTED, name)
        for k, share in enumerate(shares, start=1):
            expected = 100 * variances[:k].sum() / variances.sum()
            assert float(share) == pytest.approx(expected, abs=0.051)


NUMBER = re.compile(r"-?\d+(?:\.\d+)?")
ACROSS_CPUS_MEAN_DEG = 1.5
"""How far a rebuilt mean posture may lie from the committed one on another CPU [deg]: the
IK's search is chaotic, and another CPU's linear-algebra kernels round differently (an AMD
EPYC rebuild of the Intel-built data differed by at most 0.65 deg)."""
ACROSS_CPUS_SHARE = 2.5
"""... and a README figure (variance shares [%], ranges [deg]): observed at most 1.4."""
ACROSS_CPUS_ANGLE_DEG = 6.0
"""... and the first synergy's direction, and two of the three directions that the first three
synergies span [deg] (their two smallest principal angles): observed at most 3.2. Single later
synergies may turn further within that space, or out of it, where neighbouring variances are
close (observed 19 deg)."""


def _principal_angles_deg(a: FloatArray, b: FloatArray) -> FloatArray:
    """The principal angles between the column spaces of orthonormal ``a`` and ``b`` [deg]."""
    cosines = np.linalg.svd(a.T @ b, compute_uv=False)
    return np.degrees(np.arccos(np.clip(cosines, -1.0, 1.0)))


def test_committed_data_are_what_the_build_makes(tmp_path: Path, model: RobotModel) -> None:
    """`mtrc synergies build` rebuilds the committed data (rebuild them when the IK or the
    objects change): the same README but for its figures, and the same synergies, each within
    a tolerance that holds across CPUs (the same machine writes the same bytes, tested below)."""
    build_synergies(tmp_path, model=model)
    fresh_text = (tmp_path / "README.md").read_text()
    shipped_text = (COMMITTED / "README.md").read_text()
    assert NUMBER.sub("#", fresh_text) == NUMBER.sub("#", shipped_text)
    fresh_numbers = [float(n) for n in NUMBER.findall(fresh_text)]
    shipped_numbers = [float(n) for n in NUMBER.findall(shipped_text)]
    assert np.abs(np.subtract(fresh_numbers, shipped_numbers)).max() <= ACROSS_CPUS_SHARE
    fresh = load_synergy_set(tmp_path)
    shipped = load_synergy_set(COMMITTED)
    for name in SYNERGY_TITLES:
        new, old = fresh[name], shipped[name]
        assert np.abs(new.mean - old.mean).max() <= ACROSS_CPUS_MEAN_DEG, name
        first = _principal_angles_deg(new.vecs[:, :1], old.vecs[:, :1])
        space = _principal_angles_deg(new.vecs[:, :3], old.vecs[:, :3])
        assert first.max() <= ACROSS_CPUS_ANGLE_DEG, name
        assert np.sort(space)[:2].max() <= ACROSS_CPUS_ANGLE_DEG, name


# --- the build -------------------------------------------------------------------------------


def test_small_build_is_deterministic_and_loads(tmp_path: Path, model: RobotModel) -> None:
    """Two small builds (8 object instances per grasp) write identical bytes, and what they
    write loads as nine synergies with orthonormal 21 x 21 matrices."""
    first, second = tmp_path / "first", tmp_path / "second"
    build_synergies(first, postures_per_grasp=8, model=model)
    build_synergies(second, postures_per_grasp=8, model=model)
    assert sorted(p.name for p in first.iterdir()) == sorted(FILES)
    for name in FILES:
        assert (first / name).read_bytes() == (second / name).read_bytes(), name
    loaded = load_synergy_set(first)
    assert list(loaded) == list(SYNERGY_TITLES)
    for synergy in loaded.values():
        assert np.abs(synergy.vecs.T @ synergy.vecs - np.eye(N_JOINTS)).max() < 1e-6


def test_cli_build_writes_loadable_files_and_reports_progress(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`mtrc synergies build --out DIR --postures N` writes the nine datasets and README.md
    into DIR and reports each grasp's postures and variance on stderr."""
    assert main(["synergies", "build", "--out", str(tmp_path), "--postures", "4"]) == 0
    captured = capsys.readouterr()
    assert str(tmp_path) in captured.out
    for name, title in SYNERGY_TITLES.items():
        assert re.search(rf"{name} {title}: \d+ postures kept, \d+ dropped", captured.err)
    assert len(load_synergy_set(tmp_path)) == 9


def test_cli_refuses_too_few_postures(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """`--postures 1` is refused in one line (exit 2): PCA needs at least two postures."""
    assert main(["synergies", "build", "--out", str(tmp_path), "--postures", "1"]) == 2
    assert capsys.readouterr().err.strip().startswith("mtrc synergies:")
    assert not any(tmp_path.iterdir())


def test_cli_defaults_are_the_source_tree_and_the_default_design() -> None:
    """Without options, the build writes the source tree's synergies/ folder with the default
    number of object instances per grasp."""
    args = build_parser().parse_args(["synergies", "build"])
    assert args.out is None
    assert args.postures == DEFAULT_POSTURES
    assert default_directory() == Path(__file__).resolve().parents[2] / "synergies"


def test_grasp_models_are_the_nine_grasps_in_order() -> None:
    """The object models are the lab's eight grasps and the power grasp g9, named as the
    loader names them."""
    assert [(g.name, g.title) for g in GRASPS] == list(SYNERGY_TITLES.items())
    assert GRASPS[-1].name == "g9" and set(GRASPS[-1].solved) == {"TH"}


def test_the_labs_eight_files_without_g9_still_load(tmp_path: Path) -> None:
    """A directory of only g1..g8 (the lab's set) loads as those eight, in order: g9 is
    optional."""
    for name in FILES:
        if not name.startswith("g9"):
            (tmp_path / name).write_bytes((COMMITTED / name).read_bytes())
    assert list(load_synergy_set(tmp_path)) == [f"g{k}" for k in range(1, 9)]


def test_power_grasp_closes_every_finger_round_the_object() -> None:
    """The committed g9 (power disk): from alpha1 = +50 (open) to -50 (closed) every finger
    flexes at J2 (= J1) and J3, and the thumb comes round (THJ2 flexes)."""
    g9 = load_synergy_set(COMMITTED)["g9"]
    opened, closed = g9.to_joints([50.0, 0.0, 0.0]), g9.to_joints([-50.0, 0.0, 0.0])
    for finger in ("FF", "MF", "RF", "LF"):
        for joint in ("J2", "J3"):
            assert closed[finger + joint] > opened[finger + joint] + math.radians(3.0)
    assert closed["THJ2"] > opened["THJ2"]


def test_pca_sorts_signs_and_completes_the_basis() -> None:
    """From few postures, s0 is their mean, S is a full orthonormal 21 x 21 basis sorted by
    variance, its first column closes no finger when its amplitude grows (flexion sum
    negative), and every other column's largest entry is positive."""
    rng = np.random.default_rng(3)
    opening = np.zeros(N_JOINTS)
    opening[[SYNERGY_JOINTS.index(j) for j in FLEXION_JOINTS]] = 1.0  # flexes every finger
    postures = 40.0 + np.outer(rng.normal(size=5), 10 * opening) + rng.normal(size=(5, N_JOINTS))
    mean, vecs, variances = principal_components(postures)
    assert np.allclose(mean, postures.mean(axis=0))
    assert np.abs(vecs.T @ vecs - np.eye(N_JOINTS)).max() < 1e-9
    assert (np.diff(variances) <= 1e-12).all() and np.allclose(variances[5:], 0.0)
    assert vecs[:, 0] @ opening < 0
    for k in range(1, N_JOINTS):
        assert vecs[int(np.argmax(np.abs(vecs[:, k]))), k] > 0
    centred = postures - mean
    assert np.allclose(((centred @ vecs) ** 2).sum(axis=0) / 4, variances)
