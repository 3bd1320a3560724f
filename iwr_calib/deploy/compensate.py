"""Compensation: leg commands that put the tool at target poses with a (calibrated) geometry.

The IWR is redundant: the carriage readings are chosen by the user (or a planner); for each
target tool pose the six leg commands follow from the exact inverse kinematics of the
calibrated geometry (thesis eq. 32 with the identified errors).  Commands outside the stroke
are reported per pose instead of being clipped silently.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iwr_calib.model import kinematics as K
from iwr_calib.errors import DataError
from iwr_calib.model.geometry import Geometry


@dataclass
class Compensation:
    """Leg commands ``legs (N, 6)`` (m) and which poses are reachable within the stroke."""

    legs: np.ndarray
    reachable: np.ndarray
    residual: np.ndarray   # forward-kinematics check: |p(FK(legs)) - p_target| (m)


def leg_commands(geom: Geometry, q: np.ndarray, T_M_T: np.ndarray, leg_range: tuple[float, float] | None = None,
                 *, strict: bool = False) -> Compensation:
    """Leg readings that place the tool at ``T_M_T (N, 4, 4)`` for carriage readings ``q (N, 4)``.

    With ``leg_range`` (m) the commands are checked against the stroke; ``strict`` raises a
    :class:`DataError` naming the unreachable poses (0-based) instead of flagging them.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    T = np.asarray(T_M_T, dtype=float).reshape(-1, 4, 4)
    if len(q) != len(T):
        raise DataError(f"{len(q)} carriage readings for {len(T)} target poses")
    legs = K.leg_lengths(geom, q, T)
    ok = np.all(np.isfinite(legs), axis=1)
    if leg_range is not None:
        ok &= np.all((legs >= leg_range[0]) & (legs <= leg_range[1]), axis=1)
    if strict and not ok.all():
        bad = np.nonzero(~ok)[0].tolist()
        raise DataError(f"target poses {bad[:10]} need leg commands outside the stroke {list(leg_range)} m")
    fk = K.tool_poses(geom, q, legs, T, raise_on_failure=False)
    res = np.linalg.norm(fk.T_M_T[:, :3, 3] - T[:, :3, 3], axis=1)
    return Compensation(legs=legs, reachable=ok, residual=res)
