"""The :class:`Measurements` of a measurement file: SI arrays, one row per configuration."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from iwr_calib.measure.csv_cells import _QUAT_EXACT
from iwr_calib.measure.csv_columns import STATION, WRENCH
from iwr_calib.measure.reading_columns import IWR_COLUMNS, ReadingColumns

__all__ = ["Measurements"]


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
    """Measured configurations, SI units (m, rad, N), one row per configuration.

    Attributes
    ----------
    q : (N, 4) float
        Carriage joint readings q1..q4 (m, m, rad, rad); for another robot family the readings of
        ``columns``' first group (a serial robot: one column per moving joint, m or rad).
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
        is a number, else an object array of the (stripped) strings.  Target columns
        (``xk..qwk``; a serial robot's plain ``x..qw`` too) are float64, NaN for an empty cell
        (not seen).  Never unit-converted.
    source : str or None
        The path the data were read from.
    sha256 : str or None
        SHA-256 (hex) of the source file's bytes as read.
    wrench : (N, 6) float or None
        The load ``fx, fy, fz, mx, my, mz`` on the tool (tip) frame T: N and N m, components in
        T, moment about T's origin, never unit-converted; a row without load is zero.  None
        when the file has no wrench columns.
    station : (N,) str or None
        The tracker station of each row (its label as written: an integer or a name), or None.
    columns : ReadingColumns
        The reading columns the file was read with (default: the IWR's,
        :data:`~iwr_calib.measure.reading_columns.IWR_COLUMNS`).

    Arrays are copied on construction and read-only.
    """

    q: np.ndarray
    legs: np.ndarray | None
    position: np.ndarray | None = None
    quat: np.ndarray | None = None
    wires: np.ndarray | None = None
    rows: np.ndarray = None  # type: ignore[assignment]  # always set by __post_init__ (1..N by default)
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    source: str | None = None
    sha256: str | None = None
    wrench: np.ndarray | None = None
    station: np.ndarray | None = None
    columns: ReadingColumns = None  # type: ignore[assignment]  # __post_init__ sets it (default: the IWR's)

    def __post_init__(self) -> None:
        put = object.__setattr__
        spec = IWR_COLUMNS if self.columns is None else self.columns
        put(self, "columns", spec)
        q = _float_array("q", self.q, len(spec.q_names))
        n = q.shape[0]
        put(self, "q", q)
        if self.legs is not None and spec.group("legs") is None:
            raise ValueError("Measurements.legs given for reading columns without legs")
        for name, ncols in (("legs", 6), ("position", 3), ("quat", 4), ("wires", 6), ("wrench", len(WRENCH))):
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
        if self.station is not None:
            station = np.array(self.station, dtype=str)
            if station.shape != (n,):
                raise ValueError(f"Measurements.station must have shape ({n},), got {station.shape}")
            if np.any(np.char.strip(station) == ""):
                raise ValueError("Measurements.station has an empty label")
            station.setflags(write=False)
            put(self, "station", station)
        reserved = spec.numbers | set(WRENCH) | {STATION}
        extra: dict[str, np.ndarray] = {}
        for key, value in dict(self.extra).items():
            if not isinstance(key, str) or key in reserved:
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

    @property
    def has_wrench(self) -> bool:
        """True when the file has the wrench columns fx..mz (a row may still be unloaded: zero)."""
        return self.wrench is not None

    def subset(self, index: Any) -> Measurements:
        """The configurations selected by ``index`` (integer array, boolean mask or slice).

        ``rows``, ``extra``, ``wrench``, ``station``, ``source`` and ``sha256`` follow, so messages about the subset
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
            wrench=pick(self.wrench),
            station=pick(self.station),
            columns=self.columns,
        )

    def __repr__(self) -> str:
        parts = [f"n={self.n}"]
        parts += [name for name in ("legs", "position", "quat", "wires", "wrench", "station")
                  if getattr(self, name) is not None]
        if self.extra:
            parts.append("extra=[" + ", ".join(self.extra) + "]")
        if self.source is not None:
            parts.append(f"source={self.source!r}")
        return "Measurements(" + ", ".join(parts) + ")"
