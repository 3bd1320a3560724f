"""Measurement CSV cells: numbers, extra columns, unit plausibility, reading ranges, quaternions.

Messages name the file, the row (1-based, after the header) and the column."""

from __future__ import annotations

import math
import re
from collections.abc import Mapping

import numpy as np

from iwr_calib.errors import InputError
from iwr_calib.measure.csv_columns import (
    _ANGLES,
    _L,
    _NONFINITE,
    _NUMBER,
    _P,
    _R,
    _RANGE_KEYS,
    _cell,
)

# Plausibility limits (SI) used to detect a wrong unit system.
_MAX_LEG_M = 5.0  # a leg longer than 5 m: millimetres read as metres
_MAX_LENGTH_M = 50.0  # positions, wires, linear carriage joints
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


def _unit(name: str, units: str) -> str:
    if name in _ANGLES:
        return "deg" if units == "mm-deg" else "rad"
    return "mm" if units == "mm-deg" else "m"


def _to_file_units(name: str, value: float, units: str) -> float:
    if units == "si":
        return value
    return math.degrees(value) if name in _ANGLES else value * 1000.0


def _check_ranges_arg(ranges: Mapping[str, tuple[float, float]] | None) -> None:
    if ranges is None:
        return
    for key, bounds in ranges.items():
        if key not in _RANGE_KEYS:
            raise ValueError(f"ranges key {key!r} is not one of {', '.join(_RANGE_KEYS)}")
        lo, hi = bounds
        if not (lo <= hi):
            raise ValueError(f"ranges[{key!r}] = {bounds!r} is not a (low, high) pair")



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
) -> None:
    legs = [c for c in _L if c in si]
    if units == "si":
        checks = (
            ("leg length", legs, _MAX_LEG_M),
            ("position", [c for c in _P if c in si], _MAX_LENGTH_M),
            ("wire length", [c for c in _R if c in si], _MAX_LENGTH_M),
            ("carriage position", ["q1", "q2"], _MAX_LENGTH_M),
        )
        for what, cols, limit in checks:
            hit = _first([(c, np.abs(si[c]) > limit) for c in cols], known)
            if hit:
                i, c = hit
                raise InputError(
                    f"{src}: row {rows[i]}, column {c}: {raw[c][i]:.6g} m is not a plausible "
                    f"{what} (above {limit:g} m); the file looks like millimetres; "
                    "use --units mm-deg"
                )
        hit = _first([(c, np.abs(si[c]) > _MAX_ANGLE_RAD) for c in ("q3", "q4")], known)
        if hit:
            i, c = hit
            raise InputError(
                f"{src}: row {rows[i]}, column {c}: {raw[c][i]:.6g} rad is more than a turn "
                "(2*pi); the angles look like degrees (--units mm-deg reads millimetres and "
                "degrees)"
            )
    elif legs:
        largest = max(float(np.max(np.abs(raw[c]))) for c in legs)
        if largest < _MIN_LEG_MM:
            raise InputError(
                f"{src}: columns {','.join(legs)}: all leg lengths are below {_MIN_LEG_MM:g} mm "
                f"(largest {largest:.6g} mm); the file looks like metres; use --units si"
            )


def _check_ranges(
    src: str,
    units: str,
    si: Mapping[str, np.ndarray],
    raw: Mapping[str, np.ndarray],
    rows: np.ndarray,
    ranges: Mapping[str, tuple[float, float]],
    tol: float,
) -> None:
    for name in _RANGE_KEYS:  # q1..q4 then l1..l6
        if name not in ranges or name not in si:
            continue
        lo, hi = (float(b) for b in ranges[name])
        v = si[name]
        bad = np.flatnonzero((v < lo - tol) | (v > hi + tol))
        if bad.size:
            i = int(bad[0])
            unit = _unit(name, units)
            what = "the leg stroke" if name in _L else "the joint range"
            flo, fhi = _to_file_units(name, lo, units), _to_file_units(name, hi, units)
            raise InputError(
                f"{src}: row {rows[i]}, column {name}: {raw[name][i]:.6g} {unit} is outside "
                f"{what} [{flo:.6g}, {fhi:.6g}] {unit}"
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
