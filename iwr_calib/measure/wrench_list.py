"""A list of loads a user can apply (``iwr-calib plan --loads LOADS.csv``), read with the measurement files' rules.

Format: a CSV file (``,``, ``;`` or tab; UTF-8 with an optional BOM, or UTF-16 with a BOM), a header
line naming the six wrench columns ``fx,fy,fz,mx,my,mz`` (any order, no other column), then one
load per row: the force (N) and the moment about the tool (tip) frame's origin (N m), components
in that frame (the IWR's tool frame T, a serial robot's tip frame), as the ``fx..mz`` columns of a
measurement file; never unit-converted.  An all-zero row (or a row of six empty cells) is "no
load".  Rows are numbered from 1 after the header, blank lines counted, as in every input file.

Refused with one line naming the file, row and column: a missing file, no header or no rows, a
column that is not one of the six (with a hint for a near miss such as ``Fx``), a column named
twice, a missing column, a row with too few or too many cells, a cell that is not a finite number
(text, NaN, a decimal comma), a row with some cells empty, the same load twice.  The records, the
delimiter and the number cells are the measurement reader's
(:func:`iwr_calib.measure.csv_stream.records`, :func:`~iwr_calib.measure.csv_stream.sniff_delimiter`,
:func:`iwr_calib.measure.csv_cells._number`).
"""

from __future__ import annotations

import os

import numpy as np

from iwr_calib.errors import InputError
from iwr_calib.measure.csv_cells import _number
from iwr_calib.measure.csv_columns import WRENCH, _suggest
from iwr_calib.measure.csv_rows import column_index, table_rows

#: Largest loads file read (bytes).
MAX_BYTES = 4 * 2**20
#: Most loads in one list.
MAX_LOADS = 1000

__all__ = ["MAX_LOADS", "read_wrench_list"]


def read_wrench_list(path) -> np.ndarray:
    """The loads of ``path`` (format in the module docstring): ``(L, 6)`` rows ``[fx, fy, fz, mx, my, mz]``
    (N, N m), in the file's order; :class:`~iwr_calib.errors.InputError` (one line) for a bad file."""
    src = os.fsdecode(os.fspath(path))
    header_text = "fx,fy,fz,mx,my,mz"
    table = table_rows(src, header_text, limit=MAX_BYTES, what="a CSV file of loads", known=WRENCH,
                       empty="and one load per row")
    header_line, recs = table.header_line, table.rows
    names = [c.strip() for c in table.header]
    while names and not names[-1]:          # a trailing delimiter
        names.pop()
    unknown = [n for n in names if n not in WRENCH]
    if unknown:
        shown = ", ".join(repr(n) if n else f"column {names.index(n) + 1} (no name)" for n in unknown[:3])
        raise InputError(f"{src}: header: {shown} is not a load column; a loads file has exactly the columns "
                         f"{header_text} (N, N m on the tool frame){_suggest([n for n in unknown if n], WRENCH)}")
    seen = column_index(src, names)
    missing = [c for c in WRENCH if c not in seen]
    if missing:
        raise InputError(f"{src}: header: column(s) {','.join(missing)} missing; a loads file has the columns "
                         f"{header_text}")
    rows: list[list[float]] = []
    where: dict[tuple[float, ...], int] = {}
    for line, cells in recs:
        row = line - header_line
        if len(cells) < len(names) or any(c.strip() for c in cells[len(names):]):
            raise InputError(f"{src}: row {row}: {len(cells)} cells, but the header has {len(names)} columns")
        texts = [cells[seen[c]].strip() for c in WRENCH]
        if all(t == "" for t in texts):
            load = [0.0] * 6
        elif any(t == "" for t in texts):
            empty = WRENCH[[t == "" for t in texts].index(True)]
            raise InputError(f"{src}: row {row}, column {empty}: empty cell (a load is all six {header_text}; "
                             "a row of zeros is no load)")
        else:
            load = [_number(src, row, c, cells[seen[c]]) + 0.0 for c in WRENCH]     # + 0.0: -0 is 0
        key = tuple(load)
        if key in where:
            raise InputError(f"{src}: row {row}: the same load as row {where[key]}; give each load once")
        where[key] = row
        rows.append(load)
        if len(rows) > MAX_LOADS:
            raise InputError(f"{src}: more than {MAX_LOADS} loads; a plan chooses among a few")
    if not rows:
        raise InputError(f"{src}: the file has a header line but no loads")
    return np.array(rows, dtype=float)
