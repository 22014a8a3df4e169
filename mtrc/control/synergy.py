"""Grasp synergies: the seed's ``GraspSynergy`` (seed 4.3, 5.5.3; robot.md 4a).

A synergy is a mean posture ``s0`` (21 joint angles) and a matrix ``S`` (21 x 21, one
eigenvector per column), both in degrees, as recorded on the C5 Shadow hand by Bernardino et al.
The joint angles for amplitudes ``alpha`` are ``theta = s0 + S[:, :n] @ alpha`` (seed eq. 4.1;
the controls pass the first three amplitudes, n = 3), converted to radians and clipped to the
hand's joint limits.

The files' format and the joint order are in ``synergy_files.py``, the safe abduction rule in
``abduction.py``. LFJ5 is not in the files: ``to_joints`` sets it to 0 (as the Java class sends
0.0). The wrist (WRJ1, WRJ2) is not in the files either, and ``to_joints`` leaves it out, so
whoever applies the posture leaves the wrist where it is.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Final

import numpy as np
import numpy.typing as npt

from mtrc import names
from mtrc.control.abduction import Limits, default_limits, model_limits, safe_abduction
from mtrc.control.synergy_files import (
    N_JOINTS,
    SYNERGY_JOINTS,
    SynergyFileError,
    find_file,
    parse_mean,
    parse_vecs,
    read_text,
)
from mtrc.errors import RefusedError

__all__ = [
    "HAND_TARGET_JOINTS",
    "N_JOINTS",
    "SYNERGY_JOINTS",
    "SYNERGY_TITLES",
    "GraspSynergy",
    "SynergyFileError",
    "UnknownSynergyError",
    "load_synergy_set",
    "model_limits",
]

FloatArray = npt.NDArray[np.float64]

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


class UnknownSynergyError(RefusedError):
    """A synergy name that is not loaded. ``data``: ``name``, ``known`` (the loaded names)."""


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
        mean = parse_mean(read_text(mean_path), str(mean_path))
        vecs = parse_vecs(read_text(vecs_path), str(vecs_path))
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
        mean_path = find_file(directory, f"{name}mean")
        vecs_path = find_file(directory, f"{name}vecs")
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
