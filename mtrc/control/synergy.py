"""Grasp synergies: the seed's ``GraspSynergy`` (seed 4.3, 5.5.3; robot.md 4a).

A synergy is a mean posture ``s0`` (21 joint angles) and a matrix ``S`` (21 x 21, one
eigenvector per column), both in degrees, as recorded on the C5 Shadow hand by Bernardino et al.
The joint angles for amplitudes ``alpha`` are ``theta = s0 + S[:, :n] @ alpha`` (seed eq. 4.1;
the controls pass the first three amplitudes, n = 3), converted to radians and clipped to the
hand's joint limits.

Files (``GraspSynergy.from_files``): the Matlab ``save -ascii`` format of the lab's files, read
as Norman Hendrich's Java ``GraspSynergy`` and the UHAM ``EigenspaceParser`` read them: numbers
separated by white space (or commas, as Matlab's ``load -ascii`` allows), one matrix row per
line, exponents as in ``-1.2345678e+01``; lines starting with ``#`` (or Matlab's ``%``) are
comments, as is the rest of a line after either; blank lines are skipped. The mean file holds
21 numbers, on one line or one per line; the vecs file 21 lines of 21 numbers. Anything else
raises ``SynergyFileError`` naming the file and the line.

Joint order (seed Table 5.1, robot.md 4a): ``FFJ1 FFJ2 FFJ3 FFJ4 MFJ1 .. MFJ4 RFJ1 .. RFJ4
LFJ1 .. LFJ4 THJ1 .. THJ5``. LFJ5 is not in the files: ``to_joints`` sets it to 0 (as the Java
class sends 0.0). The wrist (WRJ1, WRJ2) is not in the files either, and ``to_joints`` leaves it
out, so whoever applies the posture leaves the wrist where it is.

Safe abduction (``to_safe_abduction``; the Java class's ``toSafeAbduction``, which changes the
J4 joints only, "negative values imply finger abduction (spread)"). In the robot model
(``mtrc.kinematics.description``) each finger FF, MF, RF, LF bends (J3, J2, J1) in a plane
through its knuckle, and J4 tilts that plane sideways by the finger's lateral angle
``phi = sign * J4`` towards the thumb side (palm +x), with ``sign = -1`` for FF and MF and
``+1`` for RF and LF (their J4 axes), so spreading a finger away from the middle finger is
negative J4. Every point of a finger lies on its plane at some reach ``u`` along it (u < 0 once
the finger curls back behind its knuckle). For neighbours ``a`` (thumb side) and ``b``, a point
of ``b`` at reach ``u`` is

    d = dx cos(phi_a) + dz sin(phi_a) + u sin(phi_a - phi_b)

from ``a``'s plane, where ``dx`` = 22 mm is their knuckles' spacing across the palm and ``dz``
the height of ``b``'s knuckle over ``a``'s; any point of ``a`` is at least that far from it.
The same holds with the roles swapped. So the two fingers' axes are at least ``D`` apart,
``D`` the larger of the two bounds' minima over the reaches each finger occupies (its knuckle,
J2, J1 and tip: the minimum of a linear function of ``u`` is at an end).

The rule: the middle finger keeps the J4 the synergy gives it. Working outwards (FF from MF,
RF from MF, then LF from the new RF), each finger keeps its J4 if ``D >= CLEARANCE`` (two finger
radii and 1 mm: the fingers cannot touch), and otherwise takes the J4 within its limits nearest
to the synergy's with ``D >= CLEARANCE``. Where some finger has no such J4 (e.g. the middle
finger tilted fully towards the first, a curled ring finger following it, and the little
finger's lower knuckle leaving no room), all four J4s are scaled towards 0 by the largest factor
(to 1e-6) for which every finger has one: parallel fingers (all J4 = 0) always do, as their
planes are the 22 mm knuckle spacing apart. Only J4 values change, and they stay within their
limits. In effect: fingers may not converge, and curled fingers may not splay. The rule assumes
LFJ5 = 0, as ``to_joints`` gives; the thumb is not part of it.
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Final

import numpy as np
import numpy.typing as npt

from mtrc import names
from mtrc.errors import MtrcError, RefusedError
from mtrc.kinematics import description

if TYPE_CHECKING:
    from mtrc.kinematics.model import RobotModel

FloatArray = npt.NDArray[np.float64]
Limits = Mapping[str, tuple[float, float]]
"""Joint limits by name: (lower, upper) [rad]."""

SYNERGY_JOINTS: Final[tuple[str, ...]] = tuple(
    f"{finger}J{j}" for finger in ("FF", "MF", "RF", "LF") for j in (1, 2, 3, 4)
) + tuple(f"THJ{j}" for j in (1, 2, 3, 4, 5))
"""The synergy files' joint order (seed Table 5.1): FFJ1..FFJ4, MF, RF, LF, THJ1..THJ5."""
N_JOINTS: Final = len(SYNERGY_JOINTS)
"""Joints in a synergy (21)."""
HAND_TARGET_JOINTS: Final[tuple[str, ...]] = tuple(
    name for name in names.HAND_JOINTS if not name.startswith("WR")
)
"""The joints ``to_joints`` returns, in ``mtrc.names`` order: the synergy's 21 and LFJ5."""

SYNERGY_TITLES: Final[dict[str, str]] = {
    "g1": "Tripod",
    "g2": "Palmar pinch",
    "g3": "Lateral",
    "g4": "Writing tripod",
    "g5": "Parallel extension",
    "g6": "Adduction grip",
    "g7": "Tip pinch",
    "g8": "Lateral tripod",
    "g9": "Power disk",
}
"""The grasps by file name prefix: the eight of Bernardino et al. (robot.md 4a), and g9, a
power grasp mtrc adds (``mtrc synergies build``); a directory with only the lab's eight loads
as those eight."""


class SynergyFileError(MtrcError):
    """A synergy file or directory is missing or malformed.

    Attributes (``data``): ``path`` (the file or directory), ``line`` (1-based, or None).
    """

    code = "bad_synergy_file"


class UnknownSynergyError(RefusedError):
    """A synergy name that is not loaded. ``data``: ``name``, ``known`` (the loaded names)."""


# --- Matlab ascii files ----------------------------------------------------------------------

_COMMENT = re.compile(r"[#%].*")
_SEPARATORS = re.compile(r"[\s,]+")


def parse_matlab_ascii(text: str, source: str = "<text>") -> list[tuple[int, list[float]]]:
    """The numeric rows of a Matlab ``-ascii`` text: (line number, numbers) per data line.

    Raises:
        SynergyFileError: a token that is not a finite number.
    """
    rows: list[tuple[int, list[float]]] = []
    for number, raw in enumerate(text.splitlines(), start=1):
        line = _COMMENT.sub("", raw).strip().strip(",")
        if not line:
            continue
        values = []
        for token in _SEPARATORS.split(line):
            try:
                value = float(token)
            except ValueError:
                raise SynergyFileError(
                    f"{source} line {number}: {token!r} is not a number",
                    path=source,
                    line=number,
                ) from None
            if not math.isfinite(value):
                raise SynergyFileError(
                    f"{source} line {number}: {token!r} is not a finite number",
                    path=source,
                    line=number,
                )
            values.append(value)
        rows.append((number, values))
    return rows


def parse_mean(text: str, source: str = "<mean>") -> FloatArray:
    """The 21 mean joint angles [deg] of a mean file's text: one line of 21, or 21 lines of 1.

    Raises:
        SynergyFileError: not exactly 21 finite numbers in one of those layouts.
    """
    rows = parse_matlab_ascii(text, source)
    if not rows:
        raise SynergyFileError(f"{source}: no numbers, expected {N_JOINTS}", path=source, line=None)
    if len(rows) == 1:
        line, values = rows[0]
        if len(values) != N_JOINTS:
            raise SynergyFileError(
                f"{source} line {line}: {len(values)} numbers, expected {N_JOINTS}",
                path=source,
                line=line,
            )
        return np.array(values, dtype=np.float64)
    for line, values in rows:
        if len(values) != 1:
            raise SynergyFileError(
                f"{source} line {line}: {len(values)} numbers; a mean file holds {N_JOINTS}"
                " numbers on one line or one number per line",
                path=source,
                line=line,
            )
    if len(rows) != N_JOINTS:
        raise SynergyFileError(
            f"{source}: {len(rows)} numbers, expected {N_JOINTS}"
            f" (the last is on line {rows[-1][0]})",
            path=source,
            line=rows[-1][0] if len(rows) > N_JOINTS else None,
        )
    return np.array([values[0] for _, values in rows], dtype=np.float64)


def parse_vecs(text: str, source: str = "<vecs>") -> FloatArray:
    """The 21 x 21 eigenvector matrix [deg] of a vecs file's text (one eigenvector per column).

    Raises:
        SynergyFileError: a line without 21 numbers, or not 21 such lines.
    """
    rows = parse_matlab_ascii(text, source)
    for line, values in rows:
        if len(values) != N_JOINTS:
            raise SynergyFileError(
                f"{source} line {line}: {len(values)} numbers, expected {N_JOINTS}"
                f" (one row of the {N_JOINTS} x {N_JOINTS} matrix per line)",
                path=source,
                line=line,
            )
    if len(rows) != N_JOINTS:
        where = f" (the last is on line {rows[-1][0]})" if rows else ""
        raise SynergyFileError(
            f"{source}: {len(rows)} rows, expected {N_JOINTS}{where}",
            path=source,
            line=rows[N_JOINTS][0] if len(rows) > N_JOINTS else None,
        )
    return np.array([values for _, values in rows], dtype=np.float64)


def _read(path: Path) -> str:
    try:
        return path.read_bytes().decode("utf-8-sig", errors="replace")
    except OSError as error:
        raise SynergyFileError(
            f"cannot read synergy file {path}: {error.strerror}", path=str(path), line=None
        ) from None


# --- joint limits ----------------------------------------------------------------------------


def default_limits() -> dict[str, tuple[float, float]]:
    """The hand's joint limits [rad] of ``mtrc.kinematics.description`` (the robot model's)."""
    out = {}
    for name in names.HAND_JOINTS:
        key = name if name in description.HAND_LIMITS_DEG else name[2:]
        lower, upper = description.HAND_LIMITS_DEG[key]
        out[name] = (math.radians(lower), math.radians(upper))
    return out


def model_limits(model: RobotModel) -> dict[str, tuple[float, float]]:
    """The hand's joint limits [rad] of a ``RobotModel``."""
    return {
        name: (float(model.lower[model.index(name)]), float(model.upper[model.index(name)]))
        for name in names.HAND_JOINTS
    }


# --- safe abduction --------------------------------------------------------------------------

FINGERS: Final = ("ff", "mf", "rf", "lf")
"""The four fingers, thumb side first: each is the neighbour of the next."""
CLEARANCE: Final = 2.0 * description.FINGER_RADIUS + 0.001
"""Least distance between neighbouring fingers' axes that ``to_safe_abduction`` keeps [m]."""
_SEGMENTS: Final = (
    description.PROXIMAL_LENGTH,
    description.MIDDLE_LENGTH,
    description.DISTAL_LENGTH,
)
_GRID: Final = 81
_BISECTIONS: Final = 40
_SCALINGS: Final = 20


@dataclass(frozen=True, slots=True)
class _Finger:
    sign: float
    x: float
    z: float


def _finger_geometry() -> dict[str, _Finger]:
    """Each finger's J4 sign (phi = sign * J4) and its knuckle's x, z in the palm [m]."""
    out = {}
    for finger in FINGERS:
        (x, _, z), axis = description.FINGER_BASES[finger]
        if finger == "lf":  # on the metacarpal, which LFJ5 = 0 leaves parallel to the palm
            x, z = x + description.LFJ5_ORIGIN[0], z + description.LFJ5_ORIGIN[2]
        out[finger] = _Finger(axis[1], x, z)
    return out


_GEOMETRY: Final = _finger_geometry()
_BENDS: Final = {finger: tuple(f"{finger.upper()}J{j}" for j in (3, 2, 1)) for finger in FINGERS}
"""Each finger's bending joints, knuckle first: J3, J2, J1."""
_J4: Final = {finger: f"{finger.upper()}J4" for finger in FINGERS}
"""Each finger's abduction joint."""


def _reach(joints: Mapping[str, float], finger: str) -> tuple[float, float]:
    """The least and largest reach [m] along the finger's plane of its knuckle, J2, J1, tip."""
    angle = 0.0
    u = 0.0
    low = high = 0.0
    for name, length in zip(_BENDS[finger], _SEGMENTS, strict=True):
        angle += joints[name]
        u += length * math.cos(angle)
        low, high = min(low, u), max(high, u)
    return low, high


def finger_clearance(
    a: str,
    b: str,
    phi_a: float,
    phi_b: float,
    reach_a: tuple[float, float],
    reach_b: tuple[float, float],
) -> float:
    """The lower bound ``D`` [m] on the distance between neighbouring fingers' axes (module
    docstring): ``a`` the finger on the thumb side, ``phi`` lateral angles [rad], ``reach`` as
    (least, largest) [m]. Negative when the fingers cross."""
    ga, gb = _GEOMETRY[a], _GEOMETRY[b]
    dx, dz = ga.x - gb.x, gb.z - ga.z
    tilt = math.sin(phi_a - phi_b)

    def plane(phi: float) -> float:
        return dx * math.cos(phi) + dz * math.sin(phi)

    from_a = plane(phi_a) + min(reach_b[0] * tilt, reach_b[1] * tilt)
    from_b = plane(phi_b) + min(reach_a[0] * tilt, reach_a[1] * tilt)
    return max(from_a, from_b)


def _pair_clearance(
    moving: str, fixed: str, phi_fixed: float, reaches: Mapping[str, tuple[float, float]]
) -> Callable[[float], float]:
    """``finger_clearance`` [m] of ``moving`` at a lateral angle ``phi`` [rad] and its
    neighbour ``fixed`` at ``phi_fixed`` [rad], as a function of ``phi``.

    The same arithmetic as ``finger_clearance``, in the same order (so the same floats), with
    the fixed finger's plane computed once: ``_choose`` calls it some 50 times per finger."""
    thumb_side = FINGERS.index(moving) < FINGERS.index(fixed)
    a, b = (moving, fixed) if thumb_side else (fixed, moving)
    ga, gb = _GEOMETRY[a], _GEOMETRY[b]
    dx, dz = ga.x - gb.x, gb.z - ga.z
    cos, sin = math.cos, math.sin
    fixed_plane = dx * cos(phi_fixed) + dz * sin(phi_fixed)
    near_m, far_m = reaches[moving]
    near_f, far_f = reaches[fixed]

    # min(x, y) and max(x, y) spelled out as conditional expressions (the same results, ties,
    # signed zeros and NaN included: the first argument unless the second is smaller / larger),
    # for speed
    def moving_on_thumb_side(phi: float) -> float:  # a = moving, b = fixed
        tilt = sin(phi - phi_fixed)
        x, y = near_f * tilt, far_f * tilt
        from_a = dx * cos(phi) + dz * sin(phi) + (y if y < x else x)
        x, y = near_m * tilt, far_m * tilt
        from_b = fixed_plane + (y if y < x else x)
        return from_b if from_b > from_a else from_a

    def fixed_on_thumb_side(phi: float) -> float:  # a = fixed, b = moving
        tilt = sin(phi_fixed - phi)
        x, y = near_m * tilt, far_m * tilt
        from_a = fixed_plane + (y if y < x else x)
        x, y = near_f * tilt, far_f * tilt
        from_b = dx * cos(phi) + dz * sin(phi) + (y if y < x else x)
        return from_b if from_b > from_a else from_a

    return moving_on_thumb_side if thumb_side else fixed_on_thumb_side


@functools.lru_cache(maxsize=64)
def _lateral_grid(low: float, high: float) -> tuple[float, ...]:
    """``_GRID`` lateral angles evenly from ``low`` to ``high`` [rad].

    Cached by value: ranges that differ only in the sign of a zero (equal keys) give the same
    floats, as every point is ``low`` plus a product that is +0 where it is zero."""
    return tuple(low + (high - low) * i / (_GRID - 1) for i in range(_GRID))


def _choose(
    wanted: float, low: float, high: float, clearance: Callable[[float], float]
) -> tuple[float, bool]:
    """The lateral angle in [low, high] nearest ``wanted`` with ``clearance >= CLEARANCE`` and
    True; where there is none, the one with the largest clearance (nearest ``wanted`` on a tie)
    and False.

    Searched on a ``_GRID``-point grid, nearest points first (the first feasible one is the
    nearest; on a tie the lower), then refined by ``_BISECTIONS`` bisections towards
    ``wanted``."""
    wanted = min(max(wanted, low), high)
    if clearance(wanted) >= CLEARANCE:
        return wanted, True
    grid = _lateral_grid(low, high)
    distances = [abs(phi - wanted) for phi in grid]
    values = [0.0] * _GRID
    for i in sorted(range(_GRID), key=distances.__getitem__):  # stable: ties by grid order
        values[i] = clearance(grid[i])
        if values[i] >= CLEARANCE:
            return _boundary(grid[i], wanted, clearance), True
    best = max(values)
    nearest = min(
        (phi for phi, d in zip(grid, values, strict=True) if d == best),
        key=lambda phi: abs(phi - wanted),
    )
    return nearest, False


def _boundary(good: float, bad: float, clearance: Callable[[float], float]) -> float:
    """The feasible end of the boundary between ``good`` (with the clearance) and ``bad``
    [rad], after ``_BISECTIONS`` bisections (to about 1e-12 rad)."""
    for _ in range(_BISECTIONS):
        middle = (good + bad) / 2
        if clearance(middle) >= CLEARANCE:
            good = middle
        else:
            bad = middle
    return good


def _sweep(
    phi: Mapping[str, float],
    ranges: Mapping[str, tuple[float, float]],
    reaches: Mapping[str, tuple[float, float]],
    *,
    complete: bool = True,
) -> tuple[dict[str, float], bool]:
    """MF as given, then FF from MF, RF from MF, LF from RF (``_choose``); True if every finger
    found its clearance. With ``complete`` False the sweep ends at the first finger without
    one (the angles returned then are of no use)."""
    out = dict(phi)
    out["mf"] = min(max(out["mf"], ranges["mf"][0]), ranges["mf"][1])
    ok = True
    for moving, fixed in (("ff", "mf"), ("rf", "mf"), ("lf", "rf")):
        clearance = _pair_clearance(moving, fixed, out[fixed], reaches)
        out[moving], found = _choose(out[moving], *ranges[moving], clearance)
        ok = ok and found
        if not (ok or complete):
            break
    return out, ok


@functools.cache
def _default_limits() -> dict[str, tuple[float, float]]:
    """``default_limits()``, computed once (not to be changed)."""
    return default_limits()


def _lateral_ranges(limits: Limits | None) -> dict[str, tuple[float, float]]:
    """Each finger's lateral angle range (low, high) [rad] from its J4 limits (``limits``,
    else the robot model's)."""
    ranges = {}
    for finger in FINGERS:
        name = _J4[finger]
        lower, upper = limits[name] if limits and name in limits else _default_limits()[name]
        sign = _GEOMETRY[finger].sign
        low, high = sorted((sign * lower, sign * upper))
        ranges[finger] = (low, high)
    return ranges


def safe_abduction(joints: Mapping[str, float], limits: Limits | None = None) -> dict[str, float]:
    """``joints`` [rad] with the J4s of FF, MF, RF and LF moved so that neighbouring fingers
    keep ``CLEARANCE`` (the rule of the module docstring); everything else unchanged.

    Args:
        joints: at least J1..J4 of FF, MF, RF and LF [rad].
        limits: J4 limits [rad] by name; the robot model's when None or where missing.
    """
    reaches = {finger: _reach(joints, finger) for finger in FINGERS}
    phi = {finger: _GEOMETRY[finger].sign * joints[_J4[finger]] for finger in FINGERS}
    ranges = _lateral_ranges(limits)
    result, ok = _sweep(phi, ranges, reaches, complete=False)
    if not ok:  # scale every J4 towards 0 (parallel fingers always have the clearance)
        good, bad = 0.0, 1.0
        result, _ = _sweep({f: 0.0 for f in FINGERS}, ranges, reaches)
        for _ in range(_SCALINGS):
            middle = (good + bad) / 2
            candidate, found = _sweep(
                {f: middle * v for f, v in phi.items()}, ranges, reaches, complete=False
            )
            if found:
                good, result = middle, candidate
            else:
                bad = middle
    out = dict(joints)
    for finger in FINGERS:
        name = _J4[finger]
        value = _GEOMETRY[finger].sign * result[finger]
        out[name] = joints[name] if value == joints[name] else value
    return out


# --- the synergy -----------------------------------------------------------------------------


class GraspSynergy:
    """One grasp synergy: mean ``s0`` and eigenvectors ``S`` [deg], joint limits [rad].

    Build with ``from_files`` or ``from_arrays``.

    Attributes:
        name: the short name (``g1`` .. ``g8``), or "".
        title: a human name (``Tripod``), or "".
        mean: s0, shape (21,) [deg], ``SYNERGY_JOINTS`` order (read-only).
        vecs: S, shape (21, 21) [deg per amplitude], one eigenvector per column (read-only).
        limits: joint limits (lower, upper) [rad] by name, for the 22 joints of ``to_joints``.
    """

    name: str
    title: str
    mean: FloatArray
    vecs: FloatArray
    limits: dict[str, tuple[float, float]]

    def __init__(
        self,
        mean: npt.ArrayLike,
        vecs: npt.ArrayLike,
        *,
        name: str = "",
        title: str = "",
        limits: Limits | None = None,
    ) -> None:
        """Prefer ``from_arrays`` or ``from_files``.

        Raises:
            SynergyFileError: ``mean`` is not (21,) or ``vecs`` not (21, 21), or not finite.
        """
        mean_array = np.array(mean, dtype=np.float64)
        vecs_array = np.array(vecs, dtype=np.float64)
        label = name or "synergy"
        if mean_array.shape != (N_JOINTS,):
            raise SynergyFileError(
                f"{label}: the mean has shape {mean_array.shape}, expected ({N_JOINTS},)",
                path=label,
                line=None,
            )
        if vecs_array.shape != (N_JOINTS, N_JOINTS):
            raise SynergyFileError(
                f"{label}: the eigenvectors have shape {vecs_array.shape},"
                f" expected ({N_JOINTS}, {N_JOINTS})",
                path=label,
                line=None,
            )
        if not (np.isfinite(mean_array).all() and np.isfinite(vecs_array).all()):
            raise SynergyFileError(f"{label}: values must be finite", path=label, line=None)
        mean_array.flags.writeable = False
        vecs_array.flags.writeable = False
        self.name, self.title = name, title
        self.mean, self.vecs = mean_array, vecs_array
        self.limits = {**default_limits(), **(limits or {})}
        self._lower = np.array([self.limits[j][0] for j in SYNERGY_JOINTS])
        self._upper = np.array([self.limits[j][1] for j in SYNERGY_JOINTS])

    @classmethod
    def from_arrays(
        cls,
        mean: npt.ArrayLike,
        vecs: npt.ArrayLike,
        *,
        name: str = "",
        title: str = "",
        limits: Limits | None = None,
    ) -> GraspSynergy:
        """A synergy from s0 (21,) and S (21, 21) [deg]; limits [rad] (the model's by default)."""
        return cls(mean, vecs, name=name, title=title, limits=limits)

    @classmethod
    def from_files(
        cls,
        mean_path: str | Path,
        vecs_path: str | Path,
        *,
        name: str = "",
        title: str = "",
        limits: Limits | None = None,
    ) -> GraspSynergy:
        """A synergy from a mean file and a vecs file (module docstring).

        Raises:
            SynergyFileError: a file is missing or malformed (the message names file and line).
        """
        mean_path, vecs_path = Path(mean_path), Path(vecs_path)
        mean = parse_mean(_read(mean_path), str(mean_path))
        vecs = parse_vecs(_read(vecs_path), str(vecs_path))
        return cls(mean, vecs, name=name, title=title, limits=limits)

    def __repr__(self) -> str:
        return f"GraspSynergy(name={self.name!r}, title={self.title!r})"

    def to_degrees(self, alphas: Sequence[float]) -> FloatArray:
        """theta = s0 + S[:, :n] @ alpha for the first n = len(alphas) amplitudes [deg], in
        ``SYNERGY_JOINTS`` order, not clipped.

        Raises:
            ValueError: more than 21 amplitudes, or one that is not finite.
        """
        alpha = np.array(alphas, dtype=np.float64).reshape(-1)
        if alpha.size > N_JOINTS:
            raise ValueError(f"at most {N_JOINTS} amplitudes, got {alpha.size}")
        if not np.isfinite(alpha).all():
            raise ValueError(f"amplitudes must be finite, got {list(alphas)}")
        result: FloatArray = self.mean + self.vecs[:, : alpha.size] @ alpha
        return result

    def to_joints(self, alphas: Sequence[float]) -> dict[str, float]:
        """The hand posture of amplitudes ``alphas`` (seed eq. 4.1): joint name -> [rad].

        The 21 synergy joints from ``to_degrees``, in radians, clipped to ``limits``, and
        LFJ5 = 0; in ``mtrc.names`` order. The wrist is not included.
        """
        theta = np.clip(np.radians(self.to_degrees(alphas)), self._lower, self._upper)
        values = dict(zip(SYNERGY_JOINTS, theta.tolist(), strict=True))
        lfj5 = min(max(0.0, self.limits["LFJ5"][0]), self.limits["LFJ5"][1])
        values["LFJ5"] = lfj5
        return {name: values[name] for name in HAND_TARGET_JOINTS}

    def to_safe_abduction(self, joints: Mapping[str, float]) -> dict[str, float]:
        """``joints`` with the J4 spread limited so that neighbouring fingers cannot collide
        (``safe_abduction``, within this synergy's limits)."""
        return safe_abduction(joints, self.limits)

    def posture(self, alphas: Sequence[float]) -> dict[str, float]:
        """``to_safe_abduction(to_joints(alphas))`` [rad]: what the hand is sent (seed
        Listing 5.25)."""
        return self.to_safe_abduction(self.to_joints(alphas))


# --- a directory of synergies ----------------------------------------------------------------


def _find(directory: Path, stem: str) -> Path | None:
    """``stem.txt`` in ``directory``, else ``stem_n.txt``, in any letter case."""
    by_name: dict[str, list[Path]] = {}
    for path in sorted(directory.iterdir()):
        if path.is_file():
            by_name.setdefault(path.name.lower(), []).append(path)
    for candidate in (f"{stem}.txt", f"{stem}_n.txt"):
        found = by_name.get(candidate)
        if found:
            return found[0]
    return None


def load_synergy_set(
    directory: str | Path, *, limits: Limits | None = None
) -> dict[str, GraspSynergy]:
    """The synergies ``g1`` .. ``g8`` of a directory, in that order, named as
    ``SYNERGY_TITLES``.

    Each ``gN`` is read from ``gNmean.txt`` and ``gNvecs.txt`` (seed 5.5.3); the lab's own names
    ``GNMEAN_N.txt`` / ``gNmean_n.txt`` (robot.md 4a) are found too, in any letter case. A
    grasp whose files are both absent is left out.

    Raises:
        SynergyFileError: the directory is missing, holds no synergy, holds only one of a
            grasp's two files, or a file is malformed.
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise SynergyFileError(
            f"synergy directory {directory} does not exist (run `mtrc synergies build`)",
            path=str(directory),
            line=None,
        )
    out: dict[str, GraspSynergy] = {}
    for name, title in SYNERGY_TITLES.items():
        mean_path, vecs_path = _find(directory, f"{name}mean"), _find(directory, f"{name}vecs")
        if mean_path is None and vecs_path is None:
            continue
        if mean_path is None or vecs_path is None:
            missing = f"{name}mean.txt" if mean_path is None else f"{name}vecs.txt"
            raise SynergyFileError(
                f"synergy {name} in {directory} lacks {missing}",
                path=str(directory / missing),
                line=None,
            )
        out[name] = GraspSynergy.from_files(
            mean_path, vecs_path, name=name, title=title, limits=limits
        )
    if not out:
        raise SynergyFileError(
            f"no synergy files (g1mean.txt, g1vecs.txt, ...) in {directory}",
            path=str(directory),
            line=None,
        )
    return out
