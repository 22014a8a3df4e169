"""Synergy files: the Matlab ``save -ascii`` text of a synergy's mean and eigenvectors, and
where a directory holds them (``GraspSynergy.from_files`` and ``load_synergy_set`` in
``synergy.py`` read through these).

The Matlab ``save -ascii`` format of the lab's files, read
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

"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Final

import numpy as np
import numpy.typing as npt

from mtrc.errors import MtrcError

FloatArray = npt.NDArray[np.float64]

SYNERGY_JOINTS: Final[tuple[str, ...]] = tuple(
    f"{finger}J{j}" for finger in ("FF", "MF", "RF", "LF") for j in (1, 2, 3, 4)
) + tuple(f"THJ{j}" for j in (1, 2, 3, 4, 5))
"""The synergy files' joint order (seed Table 5.1): FFJ1..FFJ4, MF, RF, LF, THJ1..THJ5."""
N_JOINTS: Final = len(SYNERGY_JOINTS)
"""Joints in a synergy (21)."""


class SynergyFileError(MtrcError):
    """A synergy file or directory is missing or malformed.

    Attributes (``data``): ``path`` (the file or directory), ``line`` (1-based, or None).
    """

    code = "bad_synergy_file"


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


def read_text(path: Path) -> str:
    """The text of a synergy file (UTF-8, a BOM dropped, undecodable bytes replaced).

    Raises:
        SynergyFileError: the file cannot be read.
    """
    try:
        return path.read_bytes().decode("utf-8-sig", errors="replace")
    except OSError as error:
        raise SynergyFileError(
            f"cannot read synergy file {path}: {error.strerror}", path=str(path), line=None
        ) from None


def find_file(directory: Path, stem: str) -> Path | None:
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
