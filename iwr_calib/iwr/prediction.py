"""The IWR's part of ``predict``: readings files, forward kinematics, the output columns (a contract).

Columns: the readings ``q1..q4,l1..l6``, the tool pose ``x,y,z`` (m, in M) and ``qx,qy,qz,qw``,
the targets the geometry carries (``xk,yk,zk`` and ``qxk..qwk`` for frames); a geometry without
targets (the instrument saw the tool itself) writes the tool again as target 1 (``x1,y1,z1``, and
``qx1..qw1`` unless the calibration measured positions only), as the targets contract says.  With ``--joints``
the 15 passive joints of the 25-DOF tree follow (``leg{i}_u1``, ``leg{i}_u2``, ``leg1_s1..s3``,
rad), so that every joint of the exported URDF / MJCF has a column of its own name.
"""

from __future__ import annotations


import numpy as np

from iwr_calib.family.protocol import Prediction, Readings
from iwr_calib.messages import warn_rows

READINGS = ["q1", "q2", "q3", "q4", "l1", "l2", "l3", "l4", "l5", "l6"]
TOOL_POSE = ["x", "y", "z", "qx", "qy", "qz", "qw"]


def read_readings(rob, path: str, units: str = "si") -> Readings:
    """The readings ``q1..q4,l1..l6`` of a CSV (checked against the robot's ranges)."""
    from iwr_calib.measure.csvio import read_measurements

    meas = read_measurements(path, units=units, ranges=rob.ranges)
    assert meas.legs is not None   # read with require_legs=True
    return Readings(readings=np.concatenate([meas.q, meas.legs], axis=1), rows=np.asarray(meas.rows),
                    extra=dict(meas.extra), source=meas.source or str(path), wrench=meas.wrench,
                    station=meas.station)


def geometry_of(rob, cal):
    """The calibrated geometry, else the nominal one (M = S)."""
    return cal.geometry if cal is not None else rob.geometry


def predict(rob, cal, readings: np.ndarray, wrench: np.ndarray | None = None) -> Prediction:
    """Tool and target poses in M (forward kinematics by Newton on the legs; no exception for unclosed
    rows); under the rows' ``wrench`` the joints yield with the calibration's stiffness (or the
    robot's nominal one) and the poses are the loaded ones (:mod:`iwr_calib.model.elastostatics`)."""
    from iwr_calib.calibrate.loads import has_loads
    from iwr_calib.model import kinematics as K

    geom = geometry_of(rob, cal)
    readings = np.asarray(readings, dtype=float)
    if has_loads(wrench):
        from iwr_calib.model.elastostatics import loaded_tool_poses

        assert wrench is not None   # has_loads

        s = None if cal is None else cal.stiffness
        fk = loaded_tool_poses(geom, readings[:, :4], readings[:, 4:], wrench, s, rob.stiffness,
                               raise_on_failure=False)
    else:
        fk = K.tool_poses(geom, readings[:, :4], readings[:, 4:], raise_on_failure=False)
    P = np.asarray(geom.targets)
    T = fk.T_M_T[:, None] @ P[None] if len(P) else np.zeros((len(readings), 0, 4, 4))
    return Prediction(tool=fk.T_M_T, targets=T, converged=np.asarray(fk.converged),
                      target_names=tuple(geom.target_names), target_kinds=tuple(geom.target_kinds))


def prediction_columns(rob, cal, readings: np.ndarray, pred: Prediction) -> tuple[list[str], np.ndarray]:
    """The output columns and values of ``predict`` (module docstring)."""
    from iwr_calib.measure.csv_table import target_columns
    from iwr_calib.model import se3

    geom = geometry_of(rob, cal)
    bad = ~pred.converged
    pos = pred.tool[:, :3, 3].copy()
    quat = se3.matrix_to_quat(pred.tool[:, :3, :3])
    pos[bad] = np.nan
    quat[bad] = np.nan
    tcols, tvals = target_columns(geom, pred.tool, bad)
    if not geom.n_targets:        # the measured point (or frame) is the tool: it is also target 1 (x1,y1,z1..)
        frame = cal is None or measured_rotations(cal)
        tcols = ["x1", "y1", "z1"] + (["qx1", "qy1", "qz1", "qw1"] if frame else [])
        tvals = np.concatenate([pos, quat], axis=1) if frame else pos
    return READINGS + TOOL_POSE + tcols, np.concatenate([readings, pos, quat, tvals], axis=1)


def joint_columns(rob, cal, rd: Readings, ok: np.ndarray):
    """``(q (N, 25), joint names, passive joint names)`` of the exported model (rows ``ok`` only)."""
    from iwr_calib.deploy.export import exported_robot
    from iwr_calib.model.jointstate import joint_states

    model_robot = rob if cal is None else exported_robot(cal.geometry, cal.robot_config)
    readings = np.array(rd.readings, dtype=float)
    readings[~ok] = np.nan
    states = joint_states(model_robot, readings)
    bad = ok & ~states.converged
    if np.any(bad):
        warn_rows(rd.source, rd.rows[bad], "the 25-DOF tree could not be closed; joint cells written empty")
    passive = [n for n in states.names if n not in READINGS]
    return states.q, list(states.names), passive


def measured_rotations(cal) -> bool:
    """:func:`iwr_calib.calibrate.iwr_uncertainty.measured_rotations`."""
    from iwr_calib.calibrate.iwr_uncertainty import measured_rotations as measured

    return measured(cal)


def prediction_covariances(rob, cal, readings: np.ndarray, wrench: np.ndarray | None = None) -> dict:
    """:func:`iwr_calib.calibrate.iwr_uncertainty.prediction_covariances` with ``rob``'s nominal stiffness."""
    from iwr_calib.calibrate.iwr_uncertainty import prediction_covariances as covariances

    return covariances(cal, readings, wrench, rob.stiffness)


def joint_yield(rob, cal, readings: np.ndarray, wrench: np.ndarray) -> np.ndarray:
    """How far each reading yields under ``wrench (N, 6)`` at set-points ``readings (N, 10)`` (m, rad):
    loaded minus unloaded (:func:`iwr_calib.model.elastostatics.loaded_readings`, the calibration's
    stiffness or the robot's nominal)."""
    from iwr_calib.model.elastostatics import loaded_readings

    r = np.asarray(readings, dtype=float)
    state = loaded_readings(geometry_of(rob, cal), r[:, :4], r[:, 4:], wrench,
                            None if cal is None else cal.stiffness, rob.stiffness)
    return np.hstack([state.q, state.legs]) - r


def reading_limits(rob) -> tuple[np.ndarray, np.ndarray]:
    """``(lower, upper)`` of q1..q4, l1..l6 (m, rad): the config's joint ranges and the leg stroke."""
    lo = np.array([rob.ranges[n][0] for n in READINGS], dtype=float)
    hi = np.array([rob.ranges[n][1] for n in READINGS], dtype=float)
    return lo, hi


# ---- iso9283: the joint covariance of several predictions
def prediction_joint_covariance(rob, cal, readings: np.ndarray) -> np.ndarray:
    """The joint covariance ``(N, 3, N, 3)`` (m^2, in M) of the predicted tool positions of ``readings (N, 10)``
    (unloaded), from the calibration's parameter covariance: block ``[i, :, j, :]`` is the cross-covariance
    of rows i and j (:func:`iwr_calib.calibrate.uncertainty.joint_position_covariance`; its diagonal blocks
    are :func:`prediction_covariances`' ``tool_position``)."""
    from iwr_calib.calibrate import errormodels as EM
    from iwr_calib.calibrate.iwr_poses import IWRPoseModel
    from iwr_calib.calibrate.uncertainty import stored_covariance, joint_position_covariance, read_covariance

    record = stored_covariance(cal, "a predicted uncertainty")
    em = EM.make_error_model("full", cal.geometry, cal.robot_config)
    r = np.asarray(readings, dtype=float)
    model = IWRPoseModel(em, r[:, :4], r[:, 4:], tool_only=True)
    T, G = model.target_jacobian(em.zero())
    C = read_covariance(record, [p.name for p in model.parameters])
    return joint_position_covariance(T[:, 0], G[:, 0], C)
