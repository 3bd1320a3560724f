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


def write_table(path, columns: list[str], values: np.ndarray, extra: dict, *, force: bool, inputs) -> Path:
    """Write a CSV with ``columns`` from ``values (N, len(columns))`` and then the ``extra`` columns."""
    from iwr_calib.files import atomic_write_text

    buf = _stdio.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns + list(extra))
    cols = list(extra.values())
    for j in range(len(values)):
        writer.writerow([csv_cell(v) for v in values[j]] + [csv_cell(c[j]) for c in cols])
    return atomic_write_text(path, buf.getvalue(), force=force, inputs=inputs)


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
