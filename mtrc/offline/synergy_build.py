"""``mtrc synergies build``: the nine grasp synergies from IK postures and PCA.

The lab's original g1..g8 files (Bernardino et al. 2013, seed 4.3) are not public, so mtrc makes
its own, in their format (``mtrc.control.synergy``), so that the originals drop in unchanged;
g9 (a medium wrap) adds the power grasp the eight lack.

Method, per grasp (``mtrc.offline.grasp_objects.GRASPS``):

1. **Design.** ``postures_per_grasp`` points of the grasp's parameter box (object size,
   placement, aperture), a Latin hypercube drawn with a numpy ``Generator`` seeded with
   (``DESIGN_SEED``, grasp number): reproducible, and every size stratum is sampled.
2. **Contacts.** Each point gives an object instance: link targets in the palm frame and the
   joints of the fingers outside the IK (``GraspModel.contacts``).
3. **IK.** One request per instance (``mtrc.kinematics.solver.IKSolver``): the arm at
   ``HOME_POSE`` and the wrist at 0, only the contacting fingers' joints move, the targets
   taken through the palm's home pose into the world frame, seeded at the grasp's rough
   posture, with a minimal-displacement goal, ``avoid_collisions`` and ``approximate``. A
   posture is kept when every target is within ``CONTACT_TOLERANCE`` (forward kinematics) and
   the hand is free of self-collision (``RobotModel.in_collision``); otherwise up to
   ``RETRIES`` retries (``solve(request, retry)``), then it is dropped and counted.
4. **PCA.** The kept postures' 21 synergy joints (``SYNERGY_JOINTS`` order, degrees) as rows of
   X; s0 = the column mean; the SVD of X - s0 (``numpy.linalg.svd``, full matrices, so S always
   has all 21 columns: the directions without variance complete the orthonormal basis); S's
   columns are the right singular vectors sorted by variance (singular value squared over
   n - 1). Signs: column 1 such that a positive first amplitude opens the hand, i.e. the sum
   of its J1, J2 and J3 entries of the four fingers is negative (the seed maps a wide
   two-finger gesture to alpha1 = +50); every other column such that its entry of largest
   magnitude (the first such on a tie) is positive.
5. **Files.** ``gNmean.txt`` (one line of 21 numbers) and ``gNvecs.txt`` (21 lines of 21),
   ``%.10e``, after ``#`` comment lines (the loader and the lab's parsers skip them) that name
   the grasp and hold the component variances; no dates, so the same installation writes the
   same bytes. ``README.md`` states the method, the variance explained and the objects.
"""

from __future__ import annotations

import math
import textwrap
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np
import numpy.typing as npt

import mtrc
from mtrc import names
from mtrc.control.synergy import N_JOINTS, SYNERGY_JOINTS
from mtrc.errors import MtrcError
from mtrc.kinematics.description import HOME_POSE
from mtrc.kinematics.model import RobotModel
from mtrc.kinematics.request import IKRequest
from mtrc.kinematics.solver import IKSolver
from mtrc.offline.grasp_objects import GRASPS, GraspModel, Hand

FloatArray = npt.NDArray[np.float64]

DEFAULT_POSTURES: Final = 150
"""Object instances per grasp in ``mtrc synergies build``."""
DESIGN_SEED: Final = 20130
"""Seed of the parameter design (with the grasp number)."""
CONTACT_TOLERANCE: Final = 0.003
"""Largest distance of a link from its target in a kept posture [m]."""
IK_TOLERANCE: Final = 0.0005
"""The IK requests' position tolerance [m] (the search stops there)."""
IK_TIMEOUT: Final = 0.1
"""The IK requests' timeout [s] of CPU time: sets their evaluation budget (about the 600
evaluations a request had before the budget followed their real cost)."""
RETRIES: Final = 2
"""Retries of an IK request whose answer misses a target or collides."""
FLEXION_JOINTS: Final[tuple[str, ...]] = tuple(
    f"{finger}J{j}" for finger in ("FF", "MF", "RF", "LF") for j in (1, 2, 3)
)
"""The fingers' flexion joints: a positive first amplitude decreases their sum."""
NUMBER_FORMAT: Final = "{: .10e}"


class SynergyBuildError(MtrcError):
    """The synergy build cannot go on (e.g. too few postures of a grasp were solved).

    Attributes (``data``): ``grasp`` (``g1`` ..), ``kept`` (postures kept).
    """

    code = "synergy_build_failed"


def default_directory() -> Path:
    """The source tree's ``synergies/`` folder (beside the ``mtrc`` package)."""
    return Path(mtrc.__file__).resolve().parent.parent / "synergies"


@dataclass(frozen=True, slots=True)
class GraspResult:
    """One grasp's postures and synergy.

    Attributes:
        name, title: ``g1`` and ``Tripod`` ..
        postures: the kept postures [deg], shape (kept, 21), ``SYNERGY_JOINTS`` order.
        dropped: instances whose IK missed a target or collided, after the retries.
        retried: kept postures that needed a retry.
        mean: s0 [deg], shape (21,).
        vecs: S, shape (21, 21), unit eigenvectors as columns, sorted by variance.
        variances: the variance along each column [deg^2], shape (21,), descending.
    """

    name: str
    title: str
    postures: FloatArray
    dropped: int
    retried: int
    mean: FloatArray
    vecs: FloatArray
    variances: FloatArray

    @property
    def kept(self) -> int:
        """Postures kept."""
        return int(self.postures.shape[0])

    def explained(self, components: int) -> float:
        """The share of the variance of the first ``components`` columns (0..1)."""
        total = float(self.variances.sum())
        return float(self.variances[:components].sum()) / total if total > 0 else 1.0


# --- postures --------------------------------------------------------------------------------


def design(model: GraspModel, count: int, index: int) -> list[dict[str, float]]:
    """``count`` parameter points of ``model``: a Latin hypercube of its box, seeded with
    (``DESIGN_SEED``, ``index``)."""
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([DESIGN_SEED, index])))
    columns = []
    for _ in model.params:
        strata = rng.permutation(count)
        columns.append((strata + rng.random(count)) / count)
    return [
        {p.name: p.value(float(column[i])) for p, column in zip(model.params, columns, strict=True)}
        for i in range(count)
    ]


def _moving_joints(model: GraspModel) -> list[str]:
    return [j for j in names.HAND_JOINTS if j[:2] in model.solved and j != "LFJ5"]


class PostureSolver:
    """Solves the object instances of grasps into hand postures (one robot model, one IK)."""

    def __init__(self, model: RobotModel | None = None) -> None:
        self.model = model if model is not None else RobotModel.build()
        self.hand = Hand(self.model)
        self.ik = IKSolver(self.model, wall_clock_guard=False)

    def request(self, grasp: GraspModel, values: Mapping[str, float]) -> IKRequest:
        """The IK request of one object instance (module docstring, step 3)."""
        contacts = grasp.contacts(self.hand, values)
        seed = dict(HOME_POSE)
        seed.update({j: math.radians(v) for j, v in grasp.seed_deg.items()})
        seed.update(contacts.set_joints)
        goals = [
            {"link": link, "position": [float(c) for c in self.hand.to_world(point)]}
            for link, point in contacts.targets.items()
        ]
        return IKRequest.model_validate(
            {
                "joints": _moving_joints(grasp),
                "seed": seed,
                "timeout": IK_TIMEOUT,
                "approximate": True,
                "tolerance": {"position": IK_TOLERANCE},
                "position_goals": goals,
                "minimal_displacement": {"weight": 0.01},
                "avoid_collisions": True,
            }
        )

    def contact_error(self, request: IKRequest, q: FloatArray) -> float:
        """The largest distance of a goal's link from its target at q [m]."""
        worst = 0.0
        for goal in request.position_goals:
            position, _ = self.model.frame_pose(q, goal.link)
            worst = max(worst, float(np.linalg.norm(position - np.array(goal.position))))
        return worst

    def solve(
        self, grasp: GraspModel, values: Mapping[str, float]
    ) -> tuple[FloatArray | None, int]:
        """The posture [deg] (``SYNERGY_JOINTS`` order) of one instance, or None if dropped;
        and the retries it took."""
        request = self.request(grasp, values)
        for retry in range(RETRIES + 1):
            response = self.ik.solve(request, retry=retry)
            q = self.model.q_from_dict(response.solution)
            reached = self.contact_error(request, q) <= CONTACT_TOLERANCE
            if reached and not self.model.in_collision(q):
                degrees = np.degrees([response.solution[j] for j in SYNERGY_JOINTS])
                return np.asarray(degrees, dtype=np.float64), retry
        return None, RETRIES


# --- PCA -------------------------------------------------------------------------------------


def principal_components(postures: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """s0 (21,), S (21, 21) and the variances (21,) of postures (n, 21) [deg] (module
    docstring, step 4).

    Raises:
        ValueError: fewer than 2 postures, or not 21 joints.
    """
    data = np.asarray(postures, dtype=np.float64)
    if data.ndim != 2 or data.shape[1] != N_JOINTS or data.shape[0] < 2:
        raise ValueError(f"need at least 2 postures of {N_JOINTS} joints, got {data.shape}")
    mean = data.mean(axis=0)
    _, singular, vt = np.linalg.svd(data - mean, full_matrices=True)
    variances = np.zeros(N_JOINTS)
    variances[: singular.size] = singular**2 / (data.shape[0] - 1)
    vecs = np.array(vt.T, dtype=np.float64)
    flexion = [SYNERGY_JOINTS.index(j) for j in FLEXION_JOINTS]
    for k in range(N_JOINTS):
        column = vecs[:, k]
        if k == 0:
            flip = float(column[flexion].sum()) > 0.0
        else:
            flip = float(column[int(np.argmax(np.abs(column)))]) < 0.0
        if flip:
            vecs[:, k] = -column
    return mean, vecs, variances


# --- files -----------------------------------------------------------------------------------


def _number(value: float) -> str:
    return NUMBER_FORMAT.format(float(value) + 0.0)  # + 0.0: no "-0.0"


def _row(values: Sequence[float] | FloatArray) -> str:
    return " ".join(_number(v) for v in values)


def _percent(share: float) -> str:
    return f"{100.0 * share:.1f}"


def mean_text(result: GraspResult) -> str:
    """The ``gNmean.txt`` file's text."""
    header = [
        f"# {result.name} {result.title}: mean posture s0 [deg] of `mtrc synergies build`",
        f"# joints: {' '.join(SYNERGY_JOINTS)}",
    ]
    return "\n".join([*header, _row(result.mean)]) + "\n"


def vecs_text(result: GraspResult) -> str:
    """The ``gNvecs.txt`` file's text."""
    header = [
        f"# {result.name} {result.title}: eigenvectors S of `mtrc synergies build`, one unit",
        "# column per component, sorted by variance; theta = s0 + S alpha [deg]",
        f"# rows (joints): {' '.join(SYNERGY_JOINTS)}",
        f"# postures: {result.kept} kept, {result.dropped} dropped",
        "# variance explained [%] by components 1, 1-2, 1-3: "
        + ", ".join(_percent(result.explained(k)) for k in (1, 2, 3)),
        f"# component variances [deg^2]: {_row(result.variances)}",
    ]
    return "\n".join([*header, *(_row(row) for row in result.vecs)]) + "\n"


README_WIDTH: Final = 96
"""Prose width of the README."""


def _paragraph(text: str) -> str:
    return textwrap.fill(" ".join(text.split()), width=README_WIDTH, break_on_hyphens=False)


def readme_text(results: Sequence[GraspResult], postures_per_grasp: int) -> str:
    """The ``synergies/README.md`` text."""
    joints = " ".join(SYNERGY_JOINTS)
    lowest = min(r.explained(3) for r in results)
    blocks: list[str] = [
        "# Grasp synergies",
        _paragraph(
            """Nine grasp synergies for the synergy screens (seed 4.3, 5.5.3): the eight grasps
            of the seed (g1..g8) and a power grasp, g9; for each grasp a mean posture s0
            (`gNmean.txt`) and 21 eigenvectors S (`gNvecs.txt`, one per column), so that the
            hand's joint angles are theta = s0 + S alpha (degrees); the
            controls use the first three amplitudes, alpha in [-50, 50]."""
        ),
        _paragraph(
            """Made by `mtrc synergies build` (`mtrc/offline/synergy_build.py`,
            `mtrc/offline/grasp_objects.py`); do not edit, rebuild. The build is
            deterministic: the same installation writes the same bytes."""
        ),
        "## The lab's original files drop in unchanged",
        _paragraph(
            """The seed used the synergies of Bernardino et al. (ROBIO 2013), recorded with a
            data glove on a Shadow C5 hand; those files are not public. These files have their
            names (`g1mean.txt` .. `g8vecs.txt`; the lab's `GNMEAN_N.txt` / `gNmean_n.txt` are
            found too) and their format (Matlab `save -ascii`: a mean file of 21 numbers, a
            vecs file of 21 lines of 21 numbers, degrees, the joint order below; lines starting
            with `#` are comments), so the original files replace these as they are."""
        ),
        _paragraph(
            """The lab's set has no g9: a directory of only g1..g8 loads as those eight (the
            page lists the synergies the directory holds). g9, the medium wrap (Feix et al.'s
            GRASP taxonomy: a power grasp, palm and fingers round a cylinder, the thumb
            abducted and opposing), is mtrc's addition, for the power grasp of a bottle (the
            eight are all precision or intermediate grasps); keep `g9mean.txt` and
            `g9vecs.txt` beside the lab's files to have it."""
        ),
        _paragraph(
            f"""Joint order (seed Table 5.1) of the entries of s0 and the rows of S: `{joints}`.
            LFJ5 and the wrist are not part of a synergy (the hand is sent LFJ5 = 0; these
            postures have LFJ5 = 0 and the wrist at 0). Units: degrees; amplitudes are
            unitless, and S's columns are unit vectors, so an amplitude of 50 moves the posture
            by 50 degrees (Euclidean norm over the 21 joints)."""
        ),
        "## Method",
        _paragraph(
            f"""For each grasp, {postures_per_grasp} object instances: a Latin hypercube over
            the grasp's parameters (below), numpy PCG64 seeded with ({DESIGN_SEED}, grasp
            number). For each instance the contact points on the object (palm frame) go through
            the palm's pose at the robot's home into world coordinates, and one request to
            mtrc's IK solver moves only the contacting fingers' joints (the arm at home, the
            wrist at 0, the other fingers at the rest posture the object gives them), seeded at
            a rough posture of the grasp, with a minimal-displacement goal and collision
            avoidance. A fingertip target lies 9 mm (a fingertip's radius) out from the surface
            it presses on. A posture is kept when every contact is within
            {CONTACT_TOLERANCE * 1000:g} mm and the hand is free of self-collision; otherwise
            the request is retried (at most {RETRIES} times) and then dropped. The IK couples
            each finger's J1 to its J2 (the Shadow hand's J0 tendon), so the solved fingers
            have J1 = J2; the rest postures keep J1 = J2 too. The IK takes position goals for
            frames only, so g9's wrap is given by its five fingertips on the cylinder's surface
            round its axis (each finger further round than the last); the fingers' J2 and J3
            flex as far as those fingertip positions need, the phalanges following the wrap
            (the grasp's rough posture, the IK's start, has J3 45 and J2 50 deg)."""
        ),
        _paragraph(
            """PCA: s0 is the mean of the kept postures; S holds the right singular vectors of
            the centred postures (numpy SVD), sorted by variance. The first column is signed so
            that a positive first amplitude opens the hand: the sum of its entries for the
            fingers' J1, J2 and J3 is negative (the seed maps a wide two-finger gesture to
            alpha1 = +50). Every other column is signed so that its largest-magnitude entry is
            positive. Directions without variance (joints no instance moves) complete S to an
            orthonormal 21 x 21 matrix. Each `gNvecs.txt` lists the variances of its columns
            in a comment line."""
        ),
        "## Variance explained",
        _paragraph(
            f"""Share of the postures' variance along the first 1, 2 and 3 components; the
            first three explain at least {100.0 * lowest:.1f} % for every grasp (the seed reports
            80-90 % for the original glove data):"""
        ),
    ]
    table = [
        "| grasp | name | postures kept | dropped | PC1 % | PC1-2 % | PC1-3 % |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in results:
        shares = " | ".join(_percent(r.explained(k)) for k in (1, 2, 3))
        table.append(f"| {r.name} | {r.title} | {r.kept} | {r.dropped} | {shares} |")
    blocks.append("\n".join(table))
    dominated = [
        f"{r.name} ({SYNERGY_JOINTS[int(np.argmax(np.abs(r.vecs[:, 0])))]})"
        for r in results
        if SYNERGY_JOINTS[int(np.argmax(np.abs(r.vecs[:, 0])))].startswith("TH")
    ]
    thumb = (
        f" In {', '.join(dominated)} the first component's largest entry is a thumb joint."
        if dominated
        else ""
    )
    blocks += [
        "## Limits",
        _paragraph(
            f"""These are synthetic postures, not recordings of human grasps. Each grasp varies
            along a handful of object parameters, and the fingers outside the IK follow the
            object's size deterministically, so the first components explain more of the
            variance than glove data would, and the higher components are small. The IK
            resolves the thumb's redundancy by staying near one rough posture per grasp (its
            minimal-displacement goal weights joints by 1 / their velocity limit, so the fast
            thumb moves more readily than the fingers).{thumb} The object is not part of the
            collision check (only the hand's self-collision is), and contacts are positions
            only (no contact normals or forces)."""
        ),
        "## Objects and contacts",
        _paragraph(
            """Palm frame: +z along the fingers, +x towards the thumb, -y out of the palm (the
            side the fingers flex towards). The first parameter of each grasp is the object's
            size; it also sets the flexion of the fingers outside the IK (larger objects, a
            more open hand)."""
        ),
    ]
    for r in results:
        grasp = next(g for g in GRASPS if g.name == r.name)
        text = f"{grasp.text[0].upper()}{grasp.text[1:]}. The IK moves: {_fingers(grasp)}."
        blocks.append(f"### {grasp.name} {grasp.title}")
        blocks.append(_paragraph(text))
        blocks.append("\n".join(f"- `{p.name}`: {p.text}, {p.shown()}" for p in grasp.params))
    return "\n\n".join(blocks) + "\n"


_FINGER_NAMES: Final = {"TH": "thumb", "FF": "first", "MF": "middle", "RF": "ring", "LF": "little"}


def _fingers(grasp: GraspModel) -> str:
    return ", ".join(_FINGER_NAMES[f] for f in grasp.solved)


def _write(path: Path, text: str) -> None:
    path.write_text(text, encoding="utf-8", newline="\n")


# --- the build -------------------------------------------------------------------------------


def build_grasp(
    solver: PostureSolver,
    grasp: GraspModel,
    index: int,
    postures_per_grasp: int,
) -> GraspResult:
    """Solve one grasp's instances and compute its synergy.

    Raises:
        SynergyBuildError: fewer than 2 postures were kept.
    """
    kept: list[FloatArray] = []
    dropped = retried = 0
    for values in design(grasp, postures_per_grasp, index):
        posture, retries = solver.solve(grasp, values)
        if posture is None:
            dropped += 1
        else:
            kept.append(posture)
            retried += retries > 0
    if len(kept) < 2:
        raise SynergyBuildError(
            f"synergy {grasp.name} ({grasp.title}): only {len(kept)} of {postures_per_grasp}"
            " postures were solved; at least 2 are needed",
            grasp=grasp.name,
            kept=len(kept),
        )
    postures = np.array(kept, dtype=np.float64)
    mean, vecs, variances = principal_components(postures)
    return GraspResult(grasp.name, grasp.title, postures, dropped, retried, mean, vecs, variances)


def build_synergies(
    out: str | Path | None = None,
    *,
    postures_per_grasp: int = DEFAULT_POSTURES,
    progress: Callable[[str], None] | None = None,
    model: RobotModel | None = None,
) -> list[GraspResult]:
    """Build the nine synergies and write ``g1mean.txt`` .. ``g9vecs.txt`` and ``README.md``
    into ``out`` (default: ``default_directory()``), creating it.

    Args:
        out: the directory to write.
        postures_per_grasp: object instances per grasp (at least 2).
        progress: called with one line per grasp (e.g. ``print`` to stderr).
        model: the robot model (built when None).

    Raises:
        SynergyBuildError: a grasp kept fewer than 2 postures.
        ValueError: ``postures_per_grasp`` < 2.
    """
    if postures_per_grasp < 2:
        raise ValueError(f"postures_per_grasp must be at least 2, got {postures_per_grasp}")
    directory = Path(out) if out is not None else default_directory()
    solver = PostureSolver(model)
    results = []
    for index, grasp in enumerate(GRASPS, start=1):
        t0 = time.perf_counter()
        result = build_grasp(solver, grasp, index, postures_per_grasp)
        results.append(result)
        if progress is not None:
            shares = "/".join(_percent(result.explained(k)) for k in (1, 2, 3))
            progress(
                f"{grasp.name} {grasp.title}: {result.kept} postures kept, {result.dropped}"
                f" dropped ({result.retried} retried); variance explained by PC1/1-2/1-3:"
                f" {shares} % ({time.perf_counter() - t0:.1f} s)"
            )
    directory.mkdir(parents=True, exist_ok=True)
    for result in results:
        _write(directory / f"{result.name}mean.txt", mean_text(result))
        _write(directory / f"{result.name}vecs.txt", vecs_text(result))
    _write(directory / "README.md", readme_text(results, postures_per_grasp))
    return results
