"""Forward kinematics of recorded readings to a CSV of tool poses (``iwr-calib predict``).

Output columns (SI, a contract): the readings ``q1..q4,l1..l6``, the tool pose ``x,y,z`` (m, in
the measurement frame M) and ``qx,qy,qz,qw`` (scalar last), then the input's extra columns.
Rows whose loops cannot be closed keep empty pose cells and are reported (logged).

With ``joints``, the 15 passive joints of the 25-DOF tree follow the pose (``leg{i}_u1``,
``leg{i}_u2``, ``leg1_s1..s3``, rad), so that every joint of the exported URDF / MJCF has a
column of its own name: the reading columns are the actuated joints (their values are the
readings).  Setting a model's joints to one row puts its ``tool`` frame at the row's pose.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from iwr_calib.errors import DataError
from iwr_calib.messages import warn_rows

if TYPE_CHECKING:
    from iwr_calib.serial.jobs import SerialPrediction

READINGS = ["q1", "q2", "q3", "q4", "l1", "l2", "l3", "l4", "l5", "l6"]
TOOL_POSE = ["x", "y", "z", "qx", "qy", "qz", "qw"]


from iwr_calib.measure.csv_table import csv_cell, target_columns, write_table  # noqa: E402,F401  (re-exported)


@dataclass
class Prediction:
    """Result of :func:`predict_file`: poses ``T_M_T (N, 4, 4)`` (nan where unclosed) and the rows."""

    T_M_T: np.ndarray
    converged: np.ndarray
    rows: np.ndarray
    path: Path
    q: np.ndarray | None = None
    joint_names: tuple[str, ...] = ()

    @property
    def n(self) -> int:
        return len(self.rows)

    @property
    def n_failed(self) -> int:
        return int(np.count_nonzero(~self.converged))


def predict_file(input_path: str, out: str, *, calibration: str | None = None, robot: str | None = None,
                 units: str = "si", force: bool = False, joints: bool = False,
                 tip: str | None = None) -> Prediction | SerialPrediction:
    """Predict the tool poses of the readings in ``input_path`` (nominal robot, or a calibration).

    ``joints`` adds the passive joint columns (module docstring) of the model ``iwr-calib export``
    writes for the same robot or calibration; ``Prediction.q`` then holds the full configurations
    ``(N, 25)`` in the order of ``Prediction.joint_names``.
    """
    from iwr_calib.serial.family import refuse_serial_options, robot_family

    if robot_family(robot, calibration) == "serial":     # targets and tip pose: iwr_calib.serial.jobs
        from iwr_calib.serial.jobs import predict_file as serial_predict

        return serial_predict(input_path, out, calibration=calibration, robot=robot, tip=tip, units=units, force=force)
    refuse_serial_options(tip=tip)
    from iwr_calib.calibrate.pipeline import UNCLOSED, input_files, load_calibration_file, robot_for
    from iwr_calib.files import check_output_path
    from iwr_calib.measure.csvio import read_measurements
    from iwr_calib.model import kinematics as K
    from iwr_calib.model import se3

    cal = load_calibration_file(calibration)
    rob = robot_for(robot, cal)
    inputs = input_files(rob, input_path, calibration)
    check_output_path(out, inputs=inputs, force=force)
    meas = read_measurements(input_path, units=units, ranges=rob.ranges)
    assert meas.legs is not None   # read with require_legs=True
    geom = cal.geometry if cal is not None else rob.geometry
    fk = K.tool_poses(geom, meas.q, meas.legs, raise_on_failure=False)
    bad = ~fk.converged
    warn_rows(input_path, meas.rows[bad], f"{UNCLOSED}; pose written as empty cells")
    pos = fk.T_M_T[:, :3, 3].copy()
    quat = se3.matrix_to_quat(fk.T_M_T[:, :3, :3])
    pos[bad] = np.nan
    quat[bad] = np.nan
    tcols, tvals = target_columns(geom, fk.T_M_T, bad)
    values = np.concatenate([meas.q, meas.legs, pos, quat, tvals], axis=1)
    extra = {k: v for k, v in meas.extra.items() if k not in tcols}
    columns = READINGS + TOOL_POSE + tcols
    states = None
    if joints:
        states, passive = _joint_columns(rob, cal, meas, ~bad)
        clash = sorted(set(passive) & set(extra))
        if clash:
            raise DataError(f"{input_path}: columns {clash} are joint columns of --joints; rename them")
        values = np.concatenate([values, states.q[:, [states.names.index(n) for n in passive]]], axis=1)
        columns = columns + passive
    path = write_table(out, columns, values, extra, force=force, inputs=inputs)
    T = np.array(fk.T_M_T, dtype=float)
    T[bad] = np.nan
    return Prediction(T_M_T=T, converged=np.asarray(fk.converged), rows=np.asarray(meas.rows), path=Path(path),
                      q=None if states is None else states.q, joint_names=() if states is None else states.names)


def _joint_columns(rob, cal, meas, ok: np.ndarray):
    """Joint states of the exported model (rows ``ok`` only) and the names of its passive joints."""
    from iwr_calib.deploy.export import exported_robot
    from iwr_calib.model.jointstate import joint_states

    model_robot = rob if cal is None else exported_robot(cal.geometry, cal.robot_config)
    readings = np.concatenate([meas.q, meas.legs], axis=1)
    readings[~ok] = np.nan
    states = joint_states(model_robot, readings)
    bad = ok & ~states.converged
    if np.any(bad):
        warn_rows(meas.source, meas.rows[bad],
                  "the 25-DOF tree could not be closed; joint cells written empty")
    passive = [n for n in states.names if n not in READINGS]
    return states, passive
