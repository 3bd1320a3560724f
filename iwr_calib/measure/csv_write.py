"""Writing measurement CSV files (SI, exact floats, atomic, never over an input)."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any, Union

import numpy as np

from iwr_calib.files import atomic_write_text
from iwr_calib.measure.csv_columns import _O, _P, _R, STATION, WRENCH
from iwr_calib.measure.csv_table import column_cells, is_numeric, write_rows
from iwr_calib.measure.measurements import Measurements
from iwr_calib.measure.target_columns import is_target_column

__all__ = ["write_measurements"]

PathLike = Union[str, "os.PathLike[str]"]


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

    Columns: the readings (q1..q4, then l1..l6 for the IWR; ``meas.columns``' names), x,y,z,
    qx,qy,qz,qw, r1..r6, fx..mz (N, N m) and station when present, then the extra columns
    (a target column's NaN as an empty cell: not seen).  Floats are written with their shortest
    exact representation, so :func:`read_measurements` gives back the same values bit for bit.  The write is atomic
    (:func:`atomic_write_text`); ``meas.source`` counts as an input, so a file is never
    overwritten with its own data (raises :class:`~iwr_calib.errors.OutputError`).
    """
    columns: list[tuple[str, np.ndarray]] = []
    spec = meas.columns
    legs = spec.group("legs")
    groups = [(spec.q_names, meas.q), (legs.names if legs else (), meas.legs), (_P, meas.position),
              (_O, meas.quat), (_R, meas.wires), (WRENCH, meas.wrench)]
    for names, arr in groups:
        if arr is not None:
            columns += [(name, arr[:, k]) for k, name in enumerate(names)]
    if meas.station is not None:
        columns.append((STATION, meas.station))
    columns += list(meas.extra.items())
    # whole columns at a time: the same texts as _format_value (nan written as 'nan', but a target's
    # nan as an empty cell: not seen)
    cells = [column_cells(col, missing="" if is_target_column(name) else None) for name, col in columns]
    text = write_rows([name for name, _ in columns], cells,
                      plain=all(is_numeric(col) for _, col in columns))
    all_inputs = list(inputs) + ([meas.source] if meas.source is not None else [])
    return atomic_write_text(path, text, force=force, inputs=all_inputs)
