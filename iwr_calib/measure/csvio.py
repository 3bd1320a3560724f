"""Reading and writing measurement files, and writing outputs safely.

Measurement file format (a contract: users' scripts depend on it)
------------------------------------------------------------------
A CSV file with a header line and one row per measured configuration.  Values are SI (metres,
radians) unless read with ``units="mm-deg"``.  Known columns:

==================  ==========================================================================
``q1,q2,q3,q4``     carriage joint readings (m, m, rad, rad); required
``l1..l6``          leg length readings (m); required unless ``require_legs=False``
``x,y,z``           measured tool position in the measurement frame M (m); all or none
``qx,qy,qz,qw``     measured tool orientation, unit quaternion, scalar last; all or none,
                    only together with ``x,y,z`` (absent for position-only data)
``r1..r6``          wire lengths (m), an alternative to (or companion of) the pose; all or none
==================  ==========================================================================

Any other column is kept, unconverted, in :attr:`Measurements.extra` (for instance a ``pose`` or
``set`` column).  Column order is free.  Cells may be surrounded by spaces; a UTF-8 byte order
mark, blank lines and a ``;`` or tab separator are accepted.  Column names are case-sensitive.

With ``units="mm-deg"`` (thesis style) ``q1,q2,l1..l6,x,y,z,r1..r6`` are millimetres and
``q3,q4`` degrees; they are converted to SI on reading.  Extra columns are never converted.

Rows are numbered from 1 starting at the line after the header (the header is not counted):
"row 7" is the 7th line after the header line.  Every problem in a file raises
:class:`~iwr_calib.errors.InputError` whose one-line message names the file, the row and the
column, e.g. ``data.csv: row 7, column l3: 'abc' is not a number``.

Outputs are written with :mod:`iwr_calib.files` (atomic, never over an input).
"""

from __future__ import annotations

import csv
import difflib
import hashlib
import io as _stdio
import math
import os
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Union

import numpy as np

from iwr_calib.errors import InputError
from iwr_calib.files import atomic_write_text, check_output_path, file_sha256  # noqa: F401  (re-exported)

__all__ = [
    "UNITS",
    "Measurements",
    "read_measurements",
    "write_measurements",
]

PathLike = Union[str, "os.PathLike[str]"]

#: Accepted values of the ``units`` option of :func:`read_measurements`.
UNITS: tuple[str, ...] = ("si", "mm-deg")

_Q = ("q1", "q2", "q3", "q4")
_L = ("l1", "l2", "l3", "l4", "l5", "l6")
_P = ("x", "y", "z")
_O = ("qx", "qy", "qz", "qw")
_R = ("r1", "r2", "r3", "r4", "r5", "r6")
_KNOWN = _Q + _L + _P + _O + _R
_RANGE_KEYS = _Q + _L
_ANGLES = frozenset(("q3", "q4"))

# Plausibility limits (SI) used to detect a wrong unit system.
_MAX_LEG_M = 5.0  # a leg longer than 5 m: millimetres read as metres
_MAX_LENGTH_M = 50.0  # positions, wires, linear carriage joints
_MIN_LEG_MM = 5.0  # with mm-deg, all legs shorter than 5 mm: metres read as millimetres
_MAX_ANGLE_RAD = 2.0 * math.pi  # beyond one turn: degrees read as radians

_QUAT_TOL = 1e-3  # | |q| - 1 | below this is normalized silently
_QUAT_EXACT = 8.0 * np.finfo(float).eps  # below this a quaternion is left bit-for-bit unchanged

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?", re.ASCII)
_NONFINITE = re.compile(r"[+-]?(?:nan|inf|infinity)", re.ASCII | re.IGNORECASE)
_DECIMAL_COMMA = re.compile(r"[+-]?\d+,\d+", re.ASCII)
_INTEGER = re.compile(r"[+-]?\d+", re.ASCII)
_INT64_MAX = np.iinfo(np.int64).max


def _cell(text: str, limit: int = 40) -> str:
    """``repr`` of a cell or name, shortened, for a one-line message."""
    r = repr(text)
    return r if len(r) <= limit else r[: limit - 4] + "...'"


# --------------------------------------------------------------------------------------------
# Measurements
# --------------------------------------------------------------------------------------------


def _float_array(name: str, value: Any, ncols: int) -> np.ndarray:
    arr = np.array(value, dtype=float)  # always a copy
    if arr.ndim != 2 or arr.shape[1] != ncols:
        raise ValueError(f"Measurements.{name} must have shape (N, {ncols}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"Measurements.{name} has non-finite values")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False, repr=False)
class Measurements:
    """Measured configurations, SI units (m, rad), one row per configuration.

    Attributes
    ----------
    q : (N, 4) float
        Carriage joint readings q1..q4 (m, m, rad, rad).
    legs : (N, 6) float or None
        Leg length readings l1..l6 (m); ``None`` only when read with ``require_legs=False``
        from a file without leg columns.
    position : (N, 3) float or None
        Measured tool position x, y, z in the measurement frame (m).
    quat : (N, 4) float or None
        Measured tool orientation, unit quaternions (qx, qy, qz, qw), scalar last; only
        together with ``position``.
    wires : (N, 6) float or None
        Wire lengths r1..r6 (m).
    rows : (N,) int
        Data row numbers in the source file, 1-based, the header not counted (row k is the
        k-th line after the header).  Defaults to ``1..N``.
    extra : dict[str, ndarray]
        The other columns, by header name, each of length N: int64 or float64 when every cell
        is a number, else an object array of the (stripped) strings.  Never unit-converted.
    source : str or None
        The path the data were read from.
    sha256 : str or None
        SHA-256 (hex) of the source file's bytes as read.

    Arrays are copied on construction and read-only.
    """

    q: np.ndarray
    legs: np.ndarray | None
    position: np.ndarray | None = None
    quat: np.ndarray | None = None
    wires: np.ndarray | None = None
    rows: np.ndarray | None = None
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    source: str | None = None
    sha256: str | None = None

    def __post_init__(self) -> None:
        put = object.__setattr__
        q = _float_array("q", self.q, 4)
        n = q.shape[0]
        put(self, "q", q)
        for name, ncols in (("legs", 6), ("position", 3), ("quat", 4), ("wires", 6)):
            value = getattr(self, name)
            if value is None:
                continue
            arr = _float_array(name, value, ncols)
            if arr.shape[0] != n:
                raise ValueError(f"Measurements.{name} has {arr.shape[0]} rows, q has {n}")
            put(self, name, arr)
        if self.quat is not None:
            if self.position is None:
                raise ValueError("Measurements.quat given without position")
            norm = np.linalg.norm(self.quat, axis=1)
            if np.any(norm < 1e-9):
                raise ValueError("Measurements.quat has a zero quaternion")
            off = np.abs(norm - 1.0) > _QUAT_EXACT
            if np.any(off):
                quat = np.array(self.quat)
                quat[off] /= norm[off, None]
                quat.setflags(write=False)
                put(self, "quat", quat)
        if self.rows is None:
            rows = np.arange(1, n + 1, dtype=np.int64)
        else:
            rows = np.array(self.rows, dtype=np.int64)
            if rows.shape != (n,):
                raise ValueError(f"Measurements.rows must have shape ({n},), got {rows.shape}")
        rows.setflags(write=False)
        put(self, "rows", rows)
        extra: dict[str, np.ndarray] = {}
        for key, value in dict(self.extra).items():
            if not isinstance(key, str) or key in _KNOWN:
                raise ValueError(f"Measurements.extra key {key!r} is not a free column name")
            arr = np.array(value)
            if arr.shape != (n,):
                raise ValueError(f"Measurements.extra[{key!r}] must have shape ({n},)")
            arr.setflags(write=False)
            extra[key] = arr
        put(self, "extra", extra)

    @property
    def n(self) -> int:
        """Number of configurations N."""
        return int(self.q.shape[0])

    @property
    def has_legs(self) -> bool:
        """True when leg lengths l1..l6 are present."""
        return self.legs is not None

    @property
    def has_position(self) -> bool:
        """True when measured positions x, y, z are present."""
        return self.position is not None

    @property
    def has_pose(self) -> bool:
        """True when full poses (position and orientation) are present."""
        return self.position is not None and self.quat is not None

    @property
    def has_wires(self) -> bool:
        """True when wire lengths r1..r6 are present."""
        return self.wires is not None

    def subset(self, index: Any) -> Measurements:
        """The configurations selected by ``index`` (integer array, boolean mask or slice).

        ``rows``, ``extra``, ``source`` and ``sha256`` follow, so messages about the subset
        still point at the right rows of the source file.
        """
        idx = np.atleast_1d(np.arange(self.n)[index]).reshape(-1)

        def pick(a: np.ndarray | None) -> np.ndarray | None:
            return None if a is None else a[idx]

        return Measurements(
            q=self.q[idx],
            legs=pick(self.legs),
            position=pick(self.position),
            quat=pick(self.quat),
            wires=pick(self.wires),
            rows=np.asarray(self.rows)[idx],
            extra={k: v[idx] for k, v in self.extra.items()},
            source=self.source,
            sha256=self.sha256,
        )

    def __repr__(self) -> str:
        parts = [f"n={self.n}"]
        parts += [name for name in ("legs", "position", "quat", "wires")
                  if getattr(self, name) is not None]
        if self.extra:
            parts.append("extra=[" + ", ".join(self.extra) + "]")
        if self.source is not None:
            parts.append(f"source={self.source!r}")
        return "Measurements(" + ", ".join(parts) + ")"


# --------------------------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------------------------


def _read_bytes(src: str) -> bytes:
    try:
        with open(src, "rb") as fh:
            return fh.read()
    except FileNotFoundError:
        raise InputError(f"{src}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{src}: is a directory, not a CSV file") from None
    except PermissionError:
        raise InputError(f"{src}: permission denied") from None
    except OSError as exc:
        raise InputError(f"{src}: cannot read ({exc.strerror or exc})") from None


def _decode(src: str, data: bytes) -> str:
    try:
        if data.startswith((b"\xff\xfe", b"\xfe\xff")):
            return data.decode("utf-16")
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(
            f"{src}: not UTF-8 text (undecodable byte at offset {exc.start}); "
            "save the file as UTF-8 CSV"
        ) from None


def _records(src: str, text: str, delimiter: str) -> Iterable[tuple[int, list[str]]]:
    """Yield ``(line number, cells)`` of the non-blank records of ``text``."""
    reader = csv.reader(_stdio.StringIO(text, newline=""), delimiter=delimiter)
    while True:
        try:
            cells = next(reader)
        except StopIteration:
            return
        except csv.Error as exc:
            raise InputError(f"{src}: line {reader.line_num}: not valid CSV ({exc})") from None
        if any(c.strip().strip(",;\t") for c in cells):  # a line of separators is blank
            yield reader.line_num, cells


def _sniff_delimiter(src: str, text: str) -> str:
    """Pick ',', ';' or tab: the one whose header yields most known names (ties: most cells)."""
    best, best_score = ",", (-1, -1)
    for delimiter in (",", ";", "\t"):
        try:
            first = next(iter(_records(src, text, delimiter)), None)
        except InputError:
            continue
        if first is None:
            continue
        names = [c.strip() for c in first[1]]
        score = (sum(name in _KNOWN for name in names), len(names))
        if score > best_score:
            best, best_score = delimiter, score
    return best


def _norm_name(name: str) -> str:
    return re.sub(r"[^0-9a-z]", "", name.lower())


def _suggest(unknown: list[str], wanted: Iterable[str]) -> str:
    """Hints such as "column 'l_3' is not known; did you mean 'l3'?", with a leading "; "."""
    wanted = list(wanted)
    hints = []
    for name in unknown:
        exact = [w for w in wanted if _norm_name(w) == _norm_name(name)]
        close = exact or difflib.get_close_matches(name.lower(), wanted, n=1, cutoff=0.6)
        if close:
            hints.append(f"column {_cell(name)} is not known; did you mean {close[0]!r}?")
    return ("; " + "; ".join(hints)) if hints else ""


def _map_header(
    src: str, header: list[str], line: int, require_legs: bool, rows: list[list[str]]
) -> tuple[dict[str, int], dict[str, int]]:
    """Map known names and extra names to column indices; check groups are complete."""
    names = [c.strip() for c in header]
    if all(_NUMBER.fullmatch(n) or _NONFINITE.fullmatch(n) for n in names):
        raise InputError(
            f"{src}: line {line}: the first line holds numbers, not column names; "
            "a header line (q1,q2,q3,q4,l1,...) is required"
        )
    seen: dict[str, int] = {}
    for j, name in enumerate(names):
        if name == "":
            if any(j < len(r) and r[j].strip() for r in rows):
                raise InputError(f"{src}: header: column {j + 1} has no name but holds data")
            continue
        if name in seen:
            raise InputError(
                f"{src}: header: column {_cell(name)} appears twice "
                f"(columns {seen[name] + 1} and {j + 1})"
            )
        seen[name] = j
    known = {name: j for name, j in seen.items() if name in _KNOWN}
    extra = {name: j for name, j in seen.items() if name not in _KNOWN}
    unknown = list(extra)

    def missing_message(missing: list[str], what: str) -> str:
        cols = ", ".join(missing)
        verb = "is" if len(missing) == 1 else "are"
        msg = f"{src}: header: {what} column{'s' if len(missing) > 1 else ''} {cols} {verb} missing"
        hint = _suggest(unknown, missing)
        if not hint and len(names) == 1 and len(names[0]) > 4:
            hint = (f"; the header is a single column {_cell(names[0])}: "
                    "separate the columns with ',' (or ';')")
        return msg + hint

    required = list(_Q) + (list(_L) if require_legs else [])
    missing = [c for c in required if c not in known]
    if missing:
        raise InputError(missing_message(missing, "required"))

    groups = (("leg", _L), ("position", _P), ("orientation", _O), ("wire", _R))
    for what, group in groups:
        present = [c for c in group if c in known]
        if present and len(present) < len(group):
            missing = [c for c in group if c not in known]
            msg = missing_message(missing, what)
            raise InputError(msg + f" (give all of {','.join(group)} or none)")
        if not present:
            # An absent group whose names appear with another case or punctuation ('X', 'Q_W')
            # would be dropped silently: say so instead.
            for name in unknown:
                match = [c for c in group if _norm_name(name) == c]
                if match:
                    raise InputError(
                        f"{src}: header: column {_cell(name)} is not known; did you mean "
                        f"{match[0]!r}? (column names are case-sensitive)"
                    )
    if "qx" in known and "x" not in known:
        raise InputError(
            f"{src}: header: orientation columns qx,qy,qz,qw need the position columns x,y,z"
        )
    return known, extra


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


def read_measurements(
    path: PathLike,
    *,
    units: str = "si",
    require_legs: bool = True,
    ranges: Mapping[str, tuple[float, float]] | None = None,
    range_tolerance: float = 1e-6,
) -> Measurements:
    """Read a measurement CSV file (format in the module docstring) into SI units.

    Parameters
    ----------
    path
        The CSV file; the string form is used in messages and as ``Measurements.source``.
    units
        ``"si"`` (m, rad) or ``"mm-deg"`` (q1, q2, l*, x, y, z, r* in mm; q3, q4 in deg).
    require_legs
        When False, files without l1..l6 are accepted (``legs`` is then None).
    ranges
        Allowed reading intervals ``{name: (low, high)}`` for names among q1..q4 and l1..l6,
        **always in SI** (m, rad) whatever ``units``, e.g. the leg stroke ``{"l1": (0.30,
        0.55), ...}``.  A reading outside ``[low - range_tolerance, high + range_tolerance]``
        is an error.  Keys for columns that are absent are ignored.
    range_tolerance
        Slack on ``ranges``, SI (m or rad).

    Raises
    ------
    InputError
        For anything wrong with the file; the one-line message names the file, the row
        (1-based, counted after the header) and the column.
    ValueError
        For a bad ``units`` value or a malformed ``ranges`` argument (programming errors).
    """
    if units not in UNITS:
        raise ValueError(f"units must be one of {UNITS}, got {units!r}")
    _check_ranges_arg(ranges)
    src = os.fspath(path)
    if isinstance(src, bytes):
        src = os.fsdecode(src)
    data = _read_bytes(src)
    sha = hashlib.sha256(data).hexdigest()
    text = _decode(src, data)
    if not text.strip():
        raise InputError(
            f"{src}: the file is empty; expected a header line (q1,q2,q3,q4,l1,...) and data rows"
        )
    delimiter = _sniff_delimiter(src, text)
    records = iter(_records(src, text, delimiter))
    first = next(records, None)
    if first is None:
        raise InputError(
            f"{src}: the file has no header line; expected q1,q2,q3,q4,l1,... and data rows"
        )
    header_line, header = first
    body = list(records)
    if not body:
        raise InputError(f"{src}: the file has a header line but no data rows")
    known, extra_cols = _map_header(src, header, header_line, require_legs, [c for _, c in body])

    ncols = len(header)
    order = sorted(known.items(), key=lambda item: item[1])  # file order: leftmost error first
    values: dict[str, list[float]] = {name: [] for name in known}
    extra_cells: dict[str, list[str]] = {name: [] for name in extra_cols}
    rows: list[int] = []
    for line, cells in body:
        row = line - header_line
        if len(cells) != ncols and (
            len(cells) < ncols or any(c.strip() for c in cells[ncols:])
        ):
            raise InputError(
                f"{src}: row {row}: {len(cells)} cells, but the header has {ncols} columns"
            )
        for name, j in order:
            values[name].append(_number(src, row, name, cells[j]))
        for name, j in extra_cols.items():
            extra_cells[name].append(cells[j].strip())
        rows.append(row)
    row_arr = np.array(rows, dtype=np.int64)

    raw = {name: np.array(v, dtype=float) for name, v in values.items()}
    si: dict[str, np.ndarray] = {}
    for name, v in raw.items():
        if units == "mm-deg" and name not in _O:
            v = np.deg2rad(v) if name in _ANGLES else v / 1000.0
        si[name] = v

    _check_units(src, units, si, raw, row_arr, known)
    _check_ranges(src, units, si, raw, row_arr, ranges or {}, range_tolerance)

    def stack(group: tuple[str, ...]) -> np.ndarray | None:
        if group[0] not in si:
            return None
        return np.column_stack([si[c] for c in group])

    quat = stack(_O)
    if quat is not None:
        quat = _normalize_quaternions(src, quat, row_arr)
    q = np.column_stack([si[c] for c in _Q])
    return Measurements(
        q=q,
        legs=stack(_L),
        position=stack(_P),
        quat=quat,
        wires=stack(_R),
        rows=row_arr,
        extra={name: _extra_column(cells) for name, cells in extra_cells.items()},
        source=src,
        sha256=sha,
    )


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


# --------------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------------


def _format_value(v: Any) -> str:
    """Exact text of a value: shortest repr for floats (round-trips bit-for-bit)."""
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return str(v)


def write_measurements(
    path: PathLike,
    meas: Measurements,
    *,
    force: bool = False,
    inputs: Iterable[PathLike] = (),
) -> Path:
    """Write ``meas`` as a measurement CSV file in SI units (m, rad); return the path.

    Columns: q1..q4, then l1..l6, x,y,z, qx,qy,qz,qw, r1..r6 when present, then the extra
    columns.  Floats are written with their shortest exact representation, so
    :func:`read_measurements` gives back the same values bit for bit.  The write is atomic
    (:func:`atomic_write_text`); ``meas.source`` counts as an input, so a file is never
    overwritten with its own data (raises :class:`~iwr_calib.errors.OutputError`).
    """
    columns: list[tuple[str, np.ndarray]] = []
    groups = ((_Q, meas.q), (_L, meas.legs), (_P, meas.position), (_O, meas.quat),
              (_R, meas.wires))
    for names, arr in groups:
        if arr is not None:
            columns += [(name, arr[:, k]) for k, name in enumerate(names)]
    columns += list(meas.extra.items())
    buf = _stdio.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow([name for name, _ in columns])
    for i in range(meas.n):
        writer.writerow([_format_value(col[i]) for _, col in columns])
    all_inputs = list(inputs) + ([meas.source] if meas.source is not None else [])
    return atomic_write_text(path, buf.getvalue(), force=force, inputs=all_inputs)
