"""Closed-form registration of several tracker stations: the start of a multi-station fit.

A campaign measures the robot from several stations, each row in its own station's frame.  With
the nominal robot the tool (or target) positions are predicted in one frame; for each station its
rows' measured points and the predicted points are two point sets related by the station's pose,
found by Horn/Kabsch (:func:`register_station`).  :func:`register_stations` does it for every
station and expresses all of them in M, the frame of the reference station (the first in the file
unless named): ``T_M_station = inv(T_P_ref) @ T_P_station`` (P the frame of the predictions), and
the robot base ``T_M_P = inv(T_P_ref)``.

A station's frame is fixed by at least 3 non-collinear points; fewer rows, or rows whose points
lie (nearly) on a line, are named in a one-line :class:`~iwr_calib.errors.DataError`.  A
configuration seen from several stations is simply one row per station.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from iwr_calib.errors import DataError
from iwr_calib.model import se3

__all__ = ["register_station", "register_stations", "station_names", "StationFrames", "MIN_SPREAD"]

#: Smallest RMS distance (m) of a station's points from their best line for its frame to count as
#: fixed (relative to the points' extent, 1e-6 of it is used when larger).
MIN_SPREAD = 1e-6


def _check_geometry(points: np.ndarray, station: str, what: str) -> None:
    n = len(points)
    if n < 3:
        raise DataError(f"station {station!r}: {n} row{'s' if n != 1 else ''}, at least 3 non-collinear points are "
                        "needed to fix its frame")
    c = points - points.mean(axis=0)
    s = np.linalg.svd(c, compute_uv=False)
    spread = s[1] / np.sqrt(n)                     # RMS distance from the best line
    extent = s[0] / np.sqrt(n)
    if not spread > max(MIN_SPREAD, 1e-6 * extent):
        raise DataError(f"station {station!r}: its {n} rows' {what} points are (nearly) collinear ({spread:.3g} m rms "
                        "from a line); at least 3 non-collinear points are needed to fix its frame")


def register_station(predicted: np.ndarray, measured: np.ndarray, station: str = "station") -> np.ndarray:
    """The pose ``T_P_station (4, 4)`` of a station in the frame P of ``predicted`` (closed form).

    ``predicted (N, 3)``: points in P (m) predicted by the nominal robot for the station's rows;
    ``measured (N, 3)``: the same points as the station measured them, in its frame.  Kabsch of
    measured onto predicted: ``T`` minimises ``sum |T measured_i - predicted_i|^2``.  Rows with a
    non-finite value are left out.  :class:`DataError` naming ``station`` when fewer than 3 rows
    remain or their points are (nearly) collinear (:data:`MIN_SPREAD`).
    """
    P = np.asarray(predicted, dtype=float).reshape(-1, 3)
    Q = np.asarray(measured, dtype=float).reshape(-1, 3)
    if len(P) != len(Q):
        raise ValueError(f"{len(P)} predicted and {len(Q)} measured points")
    ok = np.all(np.isfinite(P), axis=1) & np.all(np.isfinite(Q), axis=1)
    P, Q = P[ok], Q[ok]
    _check_geometry(Q, station, "measured")
    _check_geometry(P, station, "predicted")
    return se3.rigid_fit(Q, P)


@dataclass
class StationFrames:
    """Every station's pose in M (the reference station's frame) and the robot base in M."""

    reference: str
    frames: dict = field(default_factory=dict)       # {station: T_M_station (4, 4)}; frames[reference] = I
    T_M_P: np.ndarray = field(default_factory=lambda: np.eye(4))   # the predictions' frame P (e.g. S) in M
    rows: dict = field(default_factory=dict)         # {station: number of rows used}

    def to_dict(self) -> dict:
        """JSON-ready (SI): ``{"reference", "stations": {name: {"rows", "position_m", "quaternion_xyzw"}}}``."""
        out = {}
        for name, T in self.frames.items():
            out[name] = {"rows": int(self.rows.get(name, 0)), "position_m": T[:3, 3].tolist(),
                         "quaternion_xyzw": se3.matrix_to_quat(T[:3, :3]).tolist()}
        return {"reference": self.reference, "stations": out}


def station_names(stations) -> list[str]:
    """The station labels (as text) of each row, and their order of first appearance."""
    return list(dict.fromkeys(str(s) for s in np.asarray(stations, dtype=object).ravel()))


def register_stations(predicted: np.ndarray, measured: np.ndarray, stations, reference=None) -> StationFrames:
    """Closed-form frames of every station (module docstring).

    ``predicted (N, 3)``: the nominal robot's points in its frame P for every row; ``measured (N, 3)``:
    each row's point in its station's frame; ``stations (N,)``: each row's station (integers or
    names, compared as text); ``reference``: the station defining M (default: the first row's).
    """
    labels = np.array([str(s) for s in np.asarray(stations, dtype=object).ravel()], dtype=object)
    P = np.asarray(predicted, dtype=float).reshape(-1, 3)
    Q = np.asarray(measured, dtype=float).reshape(-1, 3)
    if not (len(labels) == len(P) == len(Q)):
        raise ValueError(f"{len(labels)} stations, {len(P)} predicted and {len(Q)} measured points")
    names = station_names(labels)
    if not names:
        raise DataError("no rows: no station to register")
    ref = names[0] if reference is None else str(reference)
    if ref not in names:
        raise DataError(f"--reference-station {ref!r}: no row is measured from it (stations: {', '.join(names)})")
    T_P = {}
    rows = {}
    for name in names:
        sel = labels == name
        T_P[name] = register_station(P[sel], Q[sel], name)
        rows[name] = int(np.count_nonzero(sel & np.all(np.isfinite(P), axis=1) & np.all(np.isfinite(Q), axis=1)))
    T_M_P = se3.inv(T_P[ref])
    frames = {name: (np.eye(4) if name == ref else T_M_P @ T) for name, T in T_P.items()}
    return StationFrames(reference=ref, frames=frames, T_M_P=T_M_P, rows=rows)


def several_stations(labels) -> bool:
    """Whether rows' station labels (None: no station column) name more than one station."""
    return labels is not None and len(set(map(str, labels))) > 1


def has_stations(data) -> bool:
    """Whether a data set's rows come from more than one station."""
    return several_stations(getattr(data, "station", None))


def express_in_m(data, frames: dict):
    """``data`` with every row's measurements carried from its station's frame into M (``frames``:
    label -> ``T_M_station``): measured poses, positions and targets; the station column dropped."""
    from iwr_calib.measure.targets import TargetData

    T = np.stack([np.asarray(frames[str(s)], dtype=float) for s in data.station])          # (N, 4, 4)
    kw = {}
    if data.T_M_T is not None:
        kw["T_M_T"] = T @ data.T_M_T
    elif data.position is not None:
        kw["position"] = np.einsum("nij,nj->ni", T[:, :3, :3], data.position) + T[:, :3, 3]
    targets = None
    if data.targets is not None:
        td = data.targets
        pos = np.einsum("nij,nkj->nki", T[:, :3, :3], td.position) + T[:, None, :3, 3]
        rot = T[:, None, :3, :3] @ td.rotation
        targets = TargetData(td.targets, pos, rot)
    from iwr_calib.measure.dataset import Dataset

    return Dataset(q=data.q, legs=data.legs, rows=data.rows, source=data.source, sha256=data.sha256,
                   extra=data.extra, targets=targets, wrench=data.wrench, **kw)


def closed_form_frames(data, predicted: np.ndarray, known: dict | None = None, reference: str | None = None) -> dict:
    """Each station's frame in M: ``known`` (label -> T_M_station, e.g. a calibration's) where given, else by
    Kabsch of its measured points onto ``predicted (N, K, 3)`` (points in M of the same targets, or of
    the tool ``(N, 1, 3)``); the reference (default the first row's) is M itself unless known."""
    labels = np.array([str(s) for s in data.station], dtype=object)
    if data.targets is not None:
        measured = data.targets.position
    else:
        measured = np.asarray(data.position)[:, None]
    names = station_names(labels)
    ref = names[0] if reference is None else str(reference)
    known = dict(known or {})
    out = {}
    for name in names:
        if name in known:
            out[name] = np.asarray(known[name], dtype=float)
        elif name == ref and not known:
            out[name] = np.eye(4)
        else:
            sel = labels == name
            out[name] = register_station(np.asarray(predicted)[sel].reshape(-1, 3), measured[sel].reshape(-1, 3), name)
    return out
