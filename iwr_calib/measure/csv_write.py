"""Writing measurement CSV files (SI, exact floats, atomic, never over an input)."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any, Union

import numpy as np

from iwr_calib.files import atomic_write_text
from iwr_calib.measure.csv_columns import _L, _O, _P, _Q, _R
from iwr_calib.measure.csv_table import column_cells, is_numeric, write_rows
from iwr_calib.measure.measurements import Measurements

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
    # whole columns at a time: the same texts as _format_value (nan written as 'nan')
    text = write_rows([name for name, _ in columns], [column_cells(col, missing=None) for _, col in columns],
                      plain=all(is_numeric(col) for _, col in columns))
    all_inputs = list(inputs) + ([meas.source] if meas.source is not None else [])
    return atomic_write_text(path, text, force=force, inputs=all_inputs)
