"""Measurement CSV cells: numbers, extra columns, unit plausibility, quaternions.

Messages name the file, the row (1-based, after the header) and the column."""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from iwr_calib.errors import InputError
from iwr_calib.measure.csv_columns import _NONFINITE, _NUMBER, MAX_LEG_M, MAX_LENGTH_M, _cell

if TYPE_CHECKING:
    from iwr_calib.measure.reading_columns import ReadingColumns

# Plausibility limits (SI) used to detect a wrong unit system.
_MAX_LEG_M = MAX_LEG_M  # a leg longer than 5 m: millimetres read as metres (csv_columns)
_MAX_LENGTH_M = MAX_LENGTH_M  # positions, wires, linear carriage joints
_MIN_LEG_MM = 5.0  # with mm-deg, all legs shorter than 5 mm: metres read as millimetres
_MAX_ANGLE_RAD = 2.0 * math.pi  # beyond one turn: degrees read as radians

_QUAT_TOL = 1e-3  # | |q| - 1 | below this is normalized silently
_QUAT_EXACT = 8.0 * np.finfo(float).eps  # below this a quaternion is left bit-for-bit unchanged


_DECIMAL_COMMA = re.compile(r"[+-]?\d+,\d+", re.ASCII)
_INTEGER = re.compile(r"[+-]?\d+", re.ASCII)
_INT64_MAX = np.iinfo(np.int64).max



def _number(src: str, row: int, name: str, text: str) -> float:
    s = text.strip()
    if _NUMBER.fullmatch(s):
        value = float(s)
        if math.isfinite(value):
            return value
        raise InputError(f"{src}: row {row}, column {name}: {_cell(s)} is too large a number")
    if s == "":
        raise InputError(f"{src}: row {row}, column {name}: empty cell")
    if _NONFINITE.fullmatch(s):
        raise InputError(f"{src}: row {row}, column {name}: {_cell(s)} is not a finite number")
    hint = "; use '.' as the decimal separator" if _DECIMAL_COMMA.fullmatch(s) else ""
    raise InputError(f"{src}: row {row}, column {name}: {_cell(s)} is not a number{hint}")


def _extra_column(cells: list[str]) -> np.ndarray:
    if cells and all(_INTEGER.fullmatch(c) for c in cells):
        values = [int(c) for c in cells]
        if all(-_INT64_MAX <= v <= _INT64_MAX for v in values):
            return np.array(values, dtype=np.int64)
    if cells and all(_NUMBER.fullmatch(c) or _NONFINITE.fullmatch(c) for c in cells):
        return np.array([float(c) for c in cells], dtype=float)
    arr = np.empty(len(cells), dtype=object)
    arr[:] = cells
    return arr


def _first(
    mask_by_col: list[tuple[str, np.ndarray]], known: Mapping[str, int]
) -> tuple[int, str] | None:
    """(row index, column) of the first True cell in reading order, or None."""
    best: tuple[int, int, str] | None = None
    for name, mask in mask_by_col:
        hits = np.flatnonzero(mask)
        if hits.size:
            cand = (int(hits[0]), known[name], name)
            if best is None or cand < best:
                best = cand
    return None if best is None else (best[0], best[2])


def _check_units(
    src: str,
    units: str,
    si: Mapping[str, np.ndarray],
    raw: Mapping[str, np.ndarray],
    rows: np.ndarray,
    known: Mapping[str, int],
    spec: ReadingColumns,
) -> None:
    """InputError when the values look like another unit system than ``units`` (``spec``'s checks)."""
    if units == "si":
        for what, names, limit in spec.plausible:
            cols = [c for c in names if c in si]
            hit = _first([(c, np.abs(si[c]) > limit) for c in cols], known)
            if hit:
                i, c = hit
                raise InputError(
                    f"{src}: row {rows[i]}, column {c}: {raw[c][i]:.6g} m is not a plausible "
                    f"{what} (above {limit:g} m); the file looks like millimetres; "
                    "use --units mm-deg"
                )
        hit = _first([(c, np.abs(si[c]) > _MAX_ANGLE_RAD) for c in spec.turns if c in si], known)
        if hit:
            i, c = hit
            raise InputError(
                f"{src}: row {rows[i]}, column {c}: {raw[c][i]:.6g} rad is more than a turn "
                "(2*pi); the angles look like degrees (--units mm-deg reads millimetres and "
                "degrees)"
            )
        return
    legs = [c for c in spec.metre_check if c in si]
    if legs:
        largest = max(float(np.max(np.abs(raw[c]))) for c in legs)
        if largest < _MIN_LEG_MM:
            raise InputError(
                f"{src}: columns {','.join(legs)}: all leg lengths are below {_MIN_LEG_MM:g} mm "
                f"(largest {largest:.6g} mm); the file looks like metres; use --units si"
            )


def _normalize_quaternions(src: str, quat: np.ndarray, rows: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(quat, axis=1)
    cols = "columns qx,qy,qz,qw"
    zero = np.flatnonzero(norm < 1e-9)
    if zero.size:
        raise InputError(f"{src}: row {rows[zero[0]]}, {cols}: the quaternion is zero")
    bad = np.flatnonzero(np.abs(norm - 1.0) >= _QUAT_TOL)
    if bad.size:
        i = int(bad[0])
        raise InputError(
            f"{src}: row {rows[i]}, {cols}: quaternion norm {norm[i]:.6g} is not 1 "
            f"(tolerance {_QUAT_TOL:g}); give a unit quaternion, scalar last"
        )
    off = np.abs(norm - 1.0) > _QUAT_EXACT  # leave already-unit quaternions bit-for-bit intact
    quat = quat.copy()
    quat[off] /= norm[off, None]
    return quat
