"""Writing result tables as CSV (predictions, commands): SI values, exact float text, empty cells for NaN.

Also the target columns of a prediction (``xk,yk,zk`` and ``qxk..qwk``), shared by the robot
families.
"""

from __future__ import annotations

import csv
import io as _stdio
from pathlib import Path

import numpy as np


def csv_cell(v) -> str:
    """CSV text of a value: shortest exact repr for floats, empty for a missing (nan) value."""
    if isinstance(v, (float, np.floating)):
        return repr(float(v)) if np.isfinite(v) else ""
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return str(v)


def column_cells(col, missing: str | None = "") -> list[str]:
    """The cells of one column, ``[csv_cell(v) for v in col]`` (``missing`` for a non-finite float:
    ``""`` as in :func:`csv_cell`, ``"nan"`` etc. with ``missing=None``), by whole columns: a float
    array is converted by ``tolist`` and ``float.__repr__`` (the same shortest exact text)."""
    arr = col if isinstance(col, np.ndarray) else None
    if arr is not None and arr.dtype.kind == "f":
        values = arr.astype(float, copy=False).tolist()
        cells = list(map(float.__repr__, values))
        if missing is not None and not np.isfinite(arr).all():
            bad = np.flatnonzero(~np.isfinite(arr))
            for i in bad.tolist():
                cells[i] = missing
        return cells
    if arr is not None and arr.dtype.kind == "b":
        return list(map(str, arr.tolist()))
    if arr is not None and arr.dtype.kind in "iu":
        return list(map(str, arr.tolist()))
    return [csv_cell(v) if missing is not None else _exact(v) for v in col]


def _exact(v) -> str:
    """``csv_cell`` without the empty cell for nan (the measurement files' rule)."""
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    return csv_cell(v)


def is_numeric(col) -> bool:
    """True for a float, integer or bool array: its cells (:func:`column_cells`) never need quotes."""
    return isinstance(col, np.ndarray) and col.dtype.kind in "fiub"


def write_rows(columns: list[str], cells: list[list[str]], plain: bool = False) -> str:
    """CSV text (``\\n`` line ends, minimal quoting) of a header and columns of cell texts.

    ``plain``: no cell contains a delimiter, quote or line break (number columns, see
    :func:`is_numeric`), so the rows are joined directly, as ``csv.writer`` would write them."""
    buf = _stdio.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    if plain and len(cells) > 1:
        buf.write("".join([",".join(row) + "\n" for row in zip(*cells)]))
    else:
        writer.writerows(zip(*cells))
    return buf.getvalue()


def write_table(path, columns: list[str], values: np.ndarray, extra: dict, *, force: bool, inputs) -> Path:
    """Write a CSV with ``columns`` from ``values (N, len(columns))`` and then the ``extra`` columns.

    Cells as :func:`csv_cell` (shortest exact float text, empty for nan), converted column by column."""
    from iwr_calib.files import atomic_write_text

    values = np.asarray(values)
    cells = [column_cells(values[:, k]) for k in range(values.shape[1])]
    cells += [column_cells(c) for c in extra.values()]
    plain = is_numeric(values) and all(is_numeric(c) for c in extra.values())
    return atomic_write_text(path, write_rows(columns + list(extra), cells, plain), force=force, inputs=inputs)


def target_columns(geom, T_M_T: np.ndarray, bad: np.ndarray) -> tuple[list[str], np.ndarray]:
    """Columns ``xk,yk,zk`` (and ``qxk..qwk`` for frame targets) of the targets ``geom`` carries, in M."""
    from iwr_calib.model import se3

    cols, vals = [], []
    for k, (name, kind) in enumerate(zip(geom.target_names, geom.target_kinds)):
        i = name[len("target"):]
        Tk = T_M_T @ geom.targets[k]
        cols += [f"x{i}", f"y{i}", f"z{i}"]
        vals.append(Tk[:, :3, 3])
        if kind == "frame":
            cols += [f"qx{i}", f"qy{i}", f"qz{i}", f"qw{i}"]
            vals.append(se3.matrix_to_quat(Tk[:, :3, :3]))
    v = np.concatenate(vals, axis=1) if vals else np.zeros((len(T_M_T), 0))
    v[bad] = np.nan
    return cols, v
