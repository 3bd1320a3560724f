"""The ``iwr-calib predict`` job, for every robot family: readings in, predicted poses out (CSV).

The output's columns are each family's contract (SI; quaternions xyzw):

* the IWR: the readings ``q1..q4,l1..l6``, the tool pose ``x,y,z,qx,qy,qz,qw`` in M, the targets
  the calibration knows (``xk,yk,zk[,qxk..qwk]``), then the input's extra columns; ``--joints``
  adds the 15 passive joints of the exported 25-DOF model;
* serial robots: the joint readings, the targets (the nominal robot: one frame target, the tip),
  the tip pose ``tip_x..tip_qw``, then the input's extra columns.

Rows whose kinematics cannot be evaluated (the IWR's loops not closed) keep empty pose cells and
are named in a warning; the command then exits with status 3.

With ``uncertainty`` the covariance of each prediction follows (:mod:`iwr_calib.calibrate.uncertainty`,
from the calibration's parameter covariance): the tool's position ``cov_xx, cov_xy, cov_xz, cov_yy,
cov_yz, cov_zz`` (m^2, in M or the ``--station`` frame), each target k's ``cov_xx_k ...``, and for
calibrations that measured orientations the rotation's ``covr_xx ... covr_zz`` (rad^2, a rotation
vector in the predicted frame; ``covr_.._k`` per frame target).  A station's own frame
uncertainty is not included.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np

from iwr_calib.errors import UserError
from iwr_calib.family.protocol import Prediction, supports
from iwr_calib.jobs.common import family_of, input_files, load_calibration, station_frame
from iwr_calib.messages import warn_rows
from iwr_calib.model import se3

#: Upper-triangle entries of a 3x3 covariance, in the column order of ``--uncertainty``.
COV_ENTRIES = (("xx", 0, 0), ("xy", 0, 1), ("xz", 0, 2), ("yy", 1, 1), ("yz", 1, 2), ("zz", 2, 2))


@dataclass
class PredictionRun:
    """What :func:`predict_file` wrote: tool ``(N, 4, 4)`` and target ``(N, K, 4, 4)`` poses in M
    (NaN where not evaluated), the convergence mask, the data rows, the output path."""

    tool: np.ndarray
    targets: np.ndarray
    converged: np.ndarray
    rows: np.ndarray
    path: Path
    q: np.ndarray | None = None                  # --joints: the full configurations
    joint_names: tuple[str, ...] = ()

    @property
    def n(self) -> int:
        return len(self.rows)

    @property
    def n_failed(self) -> int:
        return int(np.count_nonzero(~self.converged))

    @property
    def T_M_T(self) -> np.ndarray:
        """The tool poses (the IWR's name)."""
        return self.tool

    @property
    def T_tip(self) -> np.ndarray:
        """The tip poses (serial robots' name)."""
        return self.tool

    @property
    def T_targets(self) -> np.ndarray:
        return self.targets


def predict_file(input_path: str, out: str, *, calibration: str | None = None, robot: str | None = None,
                 units: str = "si", force: bool = False, joints: bool = False, tip: str | None = None,
                 family=None, station: str | None = None, uncertainty: bool = False) -> PredictionRun:
    """Predict the poses of the readings in ``input_path`` (nominal robot, or a calibration); in M, or in
    the frame of tracker station ``station`` of a multi-station calibration."""
    from iwr_calib.files import check_output_path
    from iwr_calib.measure.csv_table import write_table

    fam = family_of(family, robot, calibration)
    if uncertainty and calibration is None:
        raise UserError("--uncertainty: needs --calibration (the nominal robot has no parameter covariance)")
    if joints and not supports(fam, "joint_columns"):
        raise UserError(f"--joints: the {fam.name} family has no passive joints to add (the IWR's 25-DOF model has)")
    cal = load_calibration(fam, calibration)
    frame = station_frame(fam, cal, station)
    rob = fam.robot_for(robot, tip, cal)
    inputs = input_files(fam, rob, input_path, calibration)
    check_output_path(out, inputs=inputs, force=force)
    rd = fam.read_readings(rob, input_path, units=units)
    pred = fam.predict(rob, cal, rd.readings, rd.wrench)
    if frame is not None:                    # the poses as that station sees them
        inv = se3.inv(frame)
        pred = Prediction(tool=inv @ pred.tool, targets=inv @ pred.targets, converged=pred.converged,
                          target_names=pred.target_names, target_kinds=pred.target_kinds)
    bad = ~pred.converged
    warn_rows(input_path, rd.rows[bad], f"{fam.unevaluated}; pose written as empty cells")
    columns, values = fam.prediction_columns(rob, cal, rd.readings, pred)
    if uncertainty:
        ucols, uvals = uncertainty_columns(covariances_where(fam, rob, cal, rd.readings, rd.wrench, pred.converged),
                                           pred.target_names, frame)
        uvals[bad] = np.nan
        columns, values = columns + ucols, np.concatenate([values, uvals], axis=1)
    if rd.wrench is not None:               # the loads the poses were predicted under, as given
        from iwr_calib.measure.csv_columns import WRENCH

        columns, values = columns + list(WRENCH), np.concatenate([values, rd.wrench], axis=1)
    extra = {k: v for k, v in rd.extra.items() if k not in columns}
    if rd.station is not None:
        extra["station"] = rd.station
    q, names = None, ()
    if joints:
        q, names, passive = cast(Any, fam).joint_columns(rob, cal, rd, ~bad)   # an optional capability
        clash = sorted(set(passive) & set(extra))
        if clash:
            from iwr_calib.errors import DataError

            raise DataError(f"{input_path}: columns {clash} are joint columns of --joints; rename them")
        values = np.concatenate([values, q[:, [names.index(n) for n in passive]]], axis=1)
        columns = columns + passive
    path = write_table(out, columns, values, extra, force=force, inputs=inputs)
    tool = np.array(pred.tool, dtype=float)
    tool[bad] = np.nan
    return PredictionRun(tool=tool, targets=pred.targets, converged=np.asarray(pred.converged), rows=rd.rows,
                         path=Path(path), q=q, joint_names=tuple(names))


def covariances_where(fam, rob, cal, readings: np.ndarray, wrench: np.ndarray | None, ok: np.ndarray) -> dict:
    """The family's prediction covariances (m^2, rad^2) of the rows ``ok`` (those whose pose could be
    evaluated), NaN in the other rows: an unclosable pose has no prediction, nor an uncertainty."""
    ok = np.asarray(ok, dtype=bool)
    part = fam.prediction_covariances(rob, cal, readings[ok], None if wrench is None else wrench[ok])
    out: dict[str, np.ndarray | None] = {}
    for key, value in part.items():
        if value is None:
            out[key] = None
            continue
        full = np.full((len(ok),) + value.shape[1:], np.nan)
        full[ok] = value
        out[key] = full
    return out


def uncertainty_columns(cov: dict, target_names, frame: np.ndarray | None) -> tuple[list[str], np.ndarray]:
    """The ``--uncertainty`` columns (module docstring) of a family's prediction covariances."""
    R = None if frame is None else frame[:3, :3]

    def entries(S, prefix, suffix):
        if R is not None and prefix == "cov":          # positions seen from the station: R^T S R
            S = np.swapaxes(R, 0, 1) @ S @ R
        return [f"{prefix}_{e}{suffix}" for e, _, _ in COV_ENTRIES], [S[:, i, j] for _, i, j in COV_ENTRIES]

    cols, vals = entries(cov["tool_position"], "cov", "")
    if cov.get("tool_rotation") is not None:
        c, v = entries(cov["tool_rotation"], "covr", "")
        cols, vals = cols + c, vals + v
    for k, name in enumerate(target_names):
        num = name[len("target"):] if name.startswith("target") else str(k + 1)
        c, v = entries(cov["target_position"][:, k], "cov", f"_{num}")
        cols, vals = cols + c, vals + v
        if cov.get("target_rotation") is not None:
            c, v = entries(cov["target_rotation"][:, k], "covr", f"_{num}")
            cols, vals = cols + c, vals + v
    return cols, np.column_stack(vals) if vals else np.zeros((len(cov["tool_position"]), 0))
