"""Writing measurement CSV files (SI, exact floats, atomic, never over an input)."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any, Union

import numpy as np

from iwr_calib.files import atomic_write_text
from iwr_calib.measure.csv_columns import _O, _P, _R, STATION, WRENCH
from iwr_calib.measure.csv_table import column_cells, is_numeric, write_rows, write_table
from iwr_calib.measure.measurements import Measurements
from iwr_calib.measure.target_columns import is_target_column
from iwr_calib.model import se3

__all__ = ["measurement_columns", "write_measurement_csv", "write_measurements"]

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


def measurement_columns(labels: Iterable[str], kinds: Iterable[str]) -> list[str]:
    """Column names of measured targets: ``x{l},y{l},z{l}`` and, for frames, ``qx{l},qy{l},qz{l},qw{l}``
    per label ``l`` (``""``: the plain ``x,y,z[,qx..qw]`` of the tool frame itself; ``"2"``: target 2)."""
    out: list[str] = []
    for label, kind in zip(labels, kinds):
        out += [f"{c}{label}" for c in _P + (_O if kind == "frame" else ())]
    return out


def write_measurement_csv(path: PathLike, reading_names: Iterable[str], readings: np.ndarray, position: np.ndarray,
                          rotation: np.ndarray | None, labels: Iterable[str], kinds: Iterable[str], *,
                          extra: dict | None = None, force: bool = False, inputs: Iterable[PathLike] = ()) -> Path:
    """Write a measurement CSV of any robot family: the readings, then the measured targets (SI).

    ``readings (N, R)`` in the columns ``reading_names`` (the family's: the IWR's ``q1..q4,l1..l6``, a
    serial robot's joints); ``position (N, K, 3)`` (m, in M) and, for frame targets, ``rotation
    (N, K, 3, 3)`` in the columns of :func:`measurement_columns` (quaternions xyzw).  NaN (an unseen
    reading) is an empty cell; floats are written with their shortest exact text, so the readers
    give back the same values bit for bit.  ``extra``: more columns (name -> ``(N,)`` values) after
    these (e.g. a wrench per row).  Atomic, never over an input.
    """
    labels, kinds = list(labels), list(kinds)
    readings, position = np.asarray(readings, dtype=float), np.asarray(position, dtype=float)
    values = [readings]
    for k, kind in enumerate(kinds):
        values.append(position[:, k])
        if kind == "frame":
            assert rotation is not None   # a frame target has rotations
            quat = np.full((len(readings), 4), np.nan)
            ok = np.all(np.isfinite(rotation[:, k]), axis=(1, 2)) & np.all(np.isfinite(position[:, k]), axis=1)
            quat[ok] = se3.matrix_to_quat(rotation[ok, k])
            values.append(quat)
    columns = list(reading_names) + measurement_columns(labels, kinds)
    return write_table(path, columns, np.concatenate(values, axis=1), dict(extra or {}), force=force, inputs=inputs)
