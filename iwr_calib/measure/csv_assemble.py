"""From the columns of a measurement file to :class:`~iwr_calib.measure.measurements.Measurements`.

Units (readings, the IWR's pose and wires to SI; the wrench is N and N m in any case; targets and
extra columns are kept as written), unit plausibility, reading limits, quaternions, the wrench's
rule (a row gives all six cells or none: no load) and the station labels.  Messages name the file,
the row and the column.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from iwr_calib.errors import InputError
from iwr_calib.measure.csv_cells import _check_units, _extra_column, _normalize_quaternions
from iwr_calib.measure.csv_columns import _O, _P, _R, STATION, WRENCH
from iwr_calib.measure.measurements import Measurements
from iwr_calib.measure.reading_columns import ReadingColumns

__all__ = ["assemble"]


def _wrench(src: str, cols: Mapping[str, tuple[np.ndarray, int]], rows: np.ndarray) -> np.ndarray | None:
    """``(N, 6)`` N and N m, zero in a row whose six cells are empty; InputError for a partly empty row."""
    if WRENCH[0] not in cols:
        return None
    W = np.column_stack([cols[c][0] for c in WRENCH])
    empty = np.isnan(W)
    partial = np.flatnonzero(empty.any(axis=1) & ~empty.all(axis=1))
    if partial.size:
        i = int(partial[0])
        first = min((cols[c][1], c) for k, c in enumerate(WRENCH) if empty[i, k])[1]
        raise InputError(f"{src}: row {rows[i]}, column {first}: empty cell (this row gives a wrench: fill all of "
                         f"{','.join(WRENCH)}, or leave all six empty for no load)")
    W[empty] = 0.0
    return W


def assemble(src: str, units: str, spec: ReadingColumns, cols: Mapping[str, tuple[np.ndarray, int]],
             rows: np.ndarray, text_cells: Mapping[str, tuple[list[str], int]], sha: str) -> Measurements:
    """The :class:`Measurements` of the parsed columns ``{name: (values as written, file index)}``
    (NaN for an empty cell of a target or wrench column), ``rows`` and the text columns
    ``{name: (cells, file index)}``.  ``extra`` keeps the file's column order."""
    numbers = spec.numbers
    known = {name: j for name, (_, j) in cols.items() if name in numbers}
    raw = {name: v for name, (v, _) in cols.items() if name in numbers}
    si: dict[str, np.ndarray] = {}
    for name, v in raw.items():
        if units == "mm-deg" and name not in _O:
            v = np.deg2rad(v) if spec.is_angle(name) else v / 1000.0
        si[name] = v

    _check_units(src, units, si, raw, rows, known, spec)
    spec.check_limits(src, units, si, raw, rows)

    def stack(group: tuple[str, ...]) -> np.ndarray | None:
        if group[0] not in si:
            return None
        return np.column_stack([si[c] for c in group])

    quat = stack(_O) if spec.pose_is_tool else None
    if quat is not None:
        quat = _normalize_quaternions(src, quat, rows)
    legs_group = spec.group("legs")
    others = [(j, name, v) for name, (v, j) in cols.items() if name not in numbers and name not in WRENCH]
    others += [(j, name, _extra_column(cells)) for name, (cells, j) in text_cells.items() if name != STATION]
    extra = {name: v for _, name, v in sorted(others, key=lambda item: item[0])}
    station = text_cells[STATION][0] if STATION in text_cells else None
    q = stack(spec.q_names)
    assert q is not None   # the first group is required (map_header)
    return Measurements(
        q=q,
        legs=None if legs_group is None else stack(legs_group.names),
        position=stack(_P) if spec.pose_is_tool else None,
        quat=quat,
        wires=stack(_R) if spec.wires else None,
        rows=rows,
        extra=extra,
        source=src,
        sha256=sha,
        wrench=_wrench(src, cols, rows),
        station=None if station is None else np.array(station, dtype=str),
        columns=spec,
    )
