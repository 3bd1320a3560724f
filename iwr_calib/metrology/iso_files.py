"""The files of an ISO 9283 test: attained positions per cycle, and the commanded positions.

Formats (a contract), CSV with a header line, parsed like a poses file
(:func:`iwr_calib.measure.csv_rows.read_table`: separators, BOM, row numbering, one-line messages):

* MEASURED.csv: ``cycle, position, x, y, z[, qx, qy, qz, qw]``, one row per attained pose: the cycle
  and the test position (whole numbers), the attained tool position in M (m) and optionally its
  orientation (unit quaternion, scalar last).  Every position needs at least 2 cycles (ISO 9283
  asks for 30) and a (cycle, position) pair appears once.
* CMD.csv: ``position, x, y, z[, qx, qy, qz, qw]`` (the plan's file: its other columns, such as the
  readings q1..q4, l1..l6 or a serial robot's joints, are ignored); each position once.
* PLAN.json (``iso9283 --plan --repeatability``, default ``<CMD stem>.json`` beside CMD.csv): the
  figures predicted before the test (:data:`PREDICTION_FORMAT`, ``"predicted": true``, the keys of
  ISO.json); :func:`read_prediction` checks that it predicts the positions of CMD.csv.

Other columns are ignored.  With ``units="mm-deg"`` positions are millimetres.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from iwr_calib.errors import InputError
from iwr_calib.measure import csvio as C
from iwr_calib.measure.csv_rows import read_table

__all__ = ["IsoPositions", "read_measured", "read_commanded", "read_prediction", "prediction_path", "is_prediction_file", "MEASURED_COLUMNS",
           "COMMANDED_COLUMNS", "PREDICTION_FORMAT", "PREDICTION_TOL"]

MEASURED_COLUMNS = "cycle,position,x,y,z[,qx,qy,qz,qw]"
COMMANDED_COLUMNS = "position,x,y,z[,qx,qy,qz,qw]"
#: The ``format`` of a prediction file.
PREDICTION_FORMAT = "iwr-calib/iso9283-prediction"
#: Largest distance (m) between a predicted position and CMD.csv's for the prediction to belong to it.
PREDICTION_TOL = 1e-9
_XYZ = ("x", "y", "z")
_QUAT = ("qx", "qy", "qz", "qw")


@dataclass
class IsoPositions:
    """Rows of an ISO file: ``position (N,)`` and ``cycle (N,)`` (int; cycle 0 in a commanded file),
    positions ``p (N, 3)`` (m), orientations ``R (N, 3, 3)`` or None, the file's rows (1-based)."""

    position: np.ndarray
    cycle: np.ndarray
    p: np.ndarray
    R: np.ndarray | None
    rows: np.ndarray
    source: str

    @property
    def has_orientation(self) -> bool:
        return self.R is not None

    def labels(self) -> list[int]:
        """The positions in numeric order."""
        return sorted({int(k) for k in self.position})


def _whole(src: str, row: int, name: str, text: str) -> int:
    v = C._number(src, row, name, text)
    if not float(v).is_integer():
        raise InputError(f"{src}: row {row}, column {name}: {v:g} is not a whole number")
    return int(v)


def _read(path, required: tuple[str, ...], expected: str, units: str) -> IsoPositions:
    if units not in C.UNITS:
        raise ValueError(f"units must be one of {C.UNITS}, got {units!r}")
    src = os.fsdecode(os.fspath(path))
    header_line, header, names, seen, body = read_table(src, expected)
    for name in required:
        if name not in seen:
            raise InputError(f"{src}: header: column {name!r} is missing (expected {expected})")
    have_q = [c for c in _QUAT if c in seen]
    if have_q and len(have_q) < 4:
        missing = ",".join(c for c in _QUAT if c not in seen)
        raise InputError(f"{src}: header: orientation columns {missing} are missing; give all of qx,qy,qz,qw "
                         "(unit quaternion, scalar last) or none")
    ints = [c for c in ("cycle", "position") if c in required]
    floats = list(_XYZ) + (list(_QUAT) if have_q else [])
    ncols = len(header)
    iv: dict[str, list[int]] = {c: [] for c in ints}
    fv: dict[str, list[float]] = {c: [] for c in floats}
    rows: list[int] = []
    for line, cells in body:
        row = line - header_line
        if len(cells) < ncols or (len(cells) > ncols and any(c.strip() for c in cells[ncols:])):
            raise InputError(f"{src}: row {row}: {len(cells)} cells, but the header has {ncols} columns")
        for name in ints:
            iv[name].append(_whole(src, row, name, cells[seen[name]]))
        for name in floats:
            fv[name].append(C._number(src, row, name, cells[seen[name]]))
        rows.append(row)
    r = np.array(rows, dtype=np.int64)
    p = np.column_stack([fv[c] for c in _XYZ])
    if units == "mm-deg":
        p = p / 1000.0
    elif np.any(np.abs(p) > C._MAX_LENGTH_M):
        i = int(np.argwhere(np.abs(p) > C._MAX_LENGTH_M)[0, 0])
        raise InputError(f"{src}: row {r[i]}: position {p[i].tolist()} m is not plausible (above "
                         f"{C._MAX_LENGTH_M:g} m); the file looks like millimetres; use --units mm-deg")
    R = None
    if have_q:
        from iwr_calib.model import se3

        R = se3.quat_to_matrix(C._normalize_quaternions(src, np.column_stack([fv[c] for c in _QUAT]), r))
    position = np.array(iv["position"], dtype=np.int64)
    cycle = np.array(iv["cycle"], dtype=np.int64) if "cycle" in iv else np.zeros(len(r), dtype=np.int64)
    return IsoPositions(position=position, cycle=cycle, p=p, R=R, rows=r, source=src)


def _first_duplicate(keys: list, rows: np.ndarray) -> tuple[int, int, Any] | None:
    seen: dict = {}
    for key, row in zip(keys, rows.tolist()):
        if key in seen:
            return seen[key], row, key
        seen[key] = row
    return None


def read_commanded(path, *, units: str = "si") -> IsoPositions:
    """Read CMD.csv (module docstring); :class:`InputError` naming file, row and column."""
    out = _read(path, ("position", "x", "y", "z"), COMMANDED_COLUMNS, units)
    dup = _first_duplicate(out.position.tolist(), out.rows)
    if dup:
        raise InputError(f"{out.source}: rows {dup[0]} and {dup[1]}: position {dup[2]} is commanded twice")
    return out


def read_measured(path, commanded: IsoPositions | None = None, *, units: str = "si") -> IsoPositions:
    """Read MEASURED.csv (module docstring); every position must be in ``commanded`` when given.

    :class:`InputError` naming file, row and column: a missing column, text in a number cell, a
    cycle or position that is not a whole number, a (cycle, position) measured twice, a position
    with fewer than 2 cycles, a position that ``commanded`` does not have.
    """
    out = _read(path, ("cycle", "position", "x", "y", "z"), MEASURED_COLUMNS, units)
    src = out.source
    if commanded is not None:
        known = set(commanded.position.tolist())
        bad = np.flatnonzero([k not in known for k in out.position.tolist()])
        if bad.size:
            i = int(bad[0])
            have = ", ".join(map(str, commanded.labels()))
            raise InputError(f"{src}: row {out.rows[i]}, column position: position {out.position[i]} is not in "
                             f"{commanded.source} (positions {have})")
    dup = _first_duplicate(list(zip(out.cycle.tolist(), out.position.tolist())), out.rows)
    if dup:
        cyc, pos = dup[2]                                   # keys are (cycle, position) pairs
        raise InputError(f"{src}: rows {dup[0]} and {dup[1]}: cycle {cyc} of position {pos} appears twice")
    for k in out.labels():
        sel = np.flatnonzero(out.position == k)
        if len(sel) < 2:
            raise InputError(f"{src}: position {k} has 1 cycle (row {out.rows[sel[0]]}); its repeatability needs at "
                             "least 2 cycles (ISO 9283 asks for 30)")
    return out


def prediction_path(commanded_path) -> Path:
    """Where the plan's predicted figures go: ``<CMD stem>.json`` beside CMD.csv."""
    p = Path(os.fsdecode(os.fspath(commanded_path)))
    return p.with_name(p.stem + ".json")


def is_prediction_file(path) -> bool:
    """Whether ``path`` is a readable JSON file of :data:`PREDICTION_FORMAT` (no checks beyond that)."""
    import json

    try:
        d = json.loads(Path(os.fsdecode(os.fspath(path))).read_text(encoding="utf-8-sig"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return False
    return isinstance(d, dict) and d.get("format") == PREDICTION_FORMAT


def read_prediction(path, commanded: IsoPositions) -> dict:
    """A prediction file (module docstring) that belongs to ``commanded``: every position of CMD.csv predicted,
    at the same place (within :data:`PREDICTION_TOL`).  :class:`InputError` (one line) otherwise."""
    import json

    src = os.fsdecode(os.fspath(path))
    try:
        d = json.loads(Path(src).read_text(encoding="utf-8-sig"))
    except FileNotFoundError:
        raise InputError(f"{src}: prediction file not found") from None
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise InputError(f"{src}: not a readable prediction file ({err})") from None
    if not isinstance(d, dict) or d.get("format") != PREDICTION_FORMAT or d.get("predicted") is not True:
        raise InputError(f"{src}: not an ISO 9283 prediction (format {PREDICTION_FORMAT!r}, written by iso9283 --plan "
                         "--calibration CAL.json --repeatability SIGMA)")
    positions = d.get("positions")
    if not isinstance(positions, dict):
        raise InputError(f"{src}: positions: not an object of predicted positions")
    for i, k in enumerate(commanded.position.tolist()):
        f = positions.get(str(k))
        c = f.get("commanded") if isinstance(f, dict) else None
        try:
            c_arr = np.asarray(c, dtype=float).reshape(3)
        except (TypeError, ValueError):
            raise InputError(f"{src}: positions.{k}: not predicted (position {k} of {commanded.source})") from None
        gap = float(np.linalg.norm(c_arr - commanded.p[i]))
        if not gap <= PREDICTION_TOL:
            raise InputError(f"{src}: positions.{k}: predicted at {np.round(c_arr, 6).tolist()} m, but "
                             f"{commanded.source} commands it at {np.round(commanded.p[i], 6).tolist()} m "
                             f"({gap:.3g} m apart): the prediction is of another plan")
    return d
