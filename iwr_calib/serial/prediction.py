"""A serial robot's part of ``predict``: readings files, forward kinematics, the output columns.

Columns (a contract): the joint readings, the targets (``xk,yk,zk`` and for frame targets
``qxk..qwk``; the nominal robot has one frame target, the tip), then the tip pose
``tip_x..tip_qw``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from iwr_calib.family.protocol import Prediction, Readings

TIP_COLUMNS = ["tip_x", "tip_y", "tip_z", "tip_qx", "tip_qy", "tip_qz", "tip_qw"]


def read_readings(rob, path: str, units: str = "si") -> Readings:
    """The joint readings of a serial CSV (target columns optional)."""
    from iwr_calib.serial.csvdata import read_serial_csv

    data = read_serial_csv(path, rob, units, need_targets=False)
    return Readings(readings=data.q, rows=data.rows, extra=dict(data.extra), source=str(path), wrench=data.wrench,
                    station=data.station)


def model_of(rob, cal):
    """The calibrated ``pin.Model``, else the nominal one (world frame = M)."""
    return cal.model if cal is not None else rob.perturbed_model(rob.zero())


def predict(rob, cal, readings: np.ndarray, wrench: np.ndarray | None = None) -> Prediction:
    """Target and tip poses in M (under the rows' ``wrench`` on the tip frame: at the yielded joints)."""
    from iwr_calib.calibrate.loads import has_loads

    model = model_of(rob, cal)
    if has_loads(wrench):
        from iwr_calib.serial.loads import loaded_joint_readings

        assert wrench is not None   # has_loads

        readings = loaded_joint_readings(rob, model, readings, wrench, None if cal is None else cal.stiffness)
    T = rob.target_poses(readings, model=model, tip=True)
    kinds = tuple(cal.target_kinds) if cal is not None else ("frame",)
    numbers = cal.target_numbers if cal is not None else [1]
    return Prediction(tool=T[:, -1], targets=T[:, :-1], converged=np.all(np.isfinite(T), axis=(1, 2, 3)),
                      target_names=tuple(f"target{k}" for k in numbers), target_kinds=kinds)


def prediction_columns(rob, cal, readings: np.ndarray, pred: Prediction) -> tuple[list[str], np.ndarray]:
    """The output columns and values of ``predict`` (module docstring)."""
    from iwr_calib.model import se3
    from iwr_calib.serial.csvdata import target_columns

    numbers = cal.target_numbers if cal is not None else [1]
    cols, vals = list(rob.joint_names), [readings]
    for t, kind in enumerate(pred.target_kinds):
        vals.append(pred.targets[:, t, :3, 3])
        if kind == "frame":
            vals.append(se3.matrix_to_quat(pred.targets[:, t, :3, :3]))
    cols += target_columns(list(numbers), list(pred.target_kinds)) + TIP_COLUMNS
    vals += [pred.tool[:, :3, 3], se3.matrix_to_quat(pred.tool[:, :3, :3])]
    return cols, np.concatenate(vals, axis=1)


def prediction_covariances(rob, cal, readings: np.ndarray, wrench: np.ndarray | None = None) -> dict:
    """Covariances of the predicted tip and target poses from the calibration's parameter covariance
    (:mod:`iwr_calib.calibrate.uncertainty`; keys as the IWR's :func:`iwr_calib.iwr.prediction.prediction_covariances`)."""
    from iwr_calib.calibrate.loads import LoadedPoseModel, has_loads
    from iwr_calib.calibrate.uncertainty import stored_covariance, pose_covariances, read_covariance
    from iwr_calib.serial.loads import SerialCompliance
    from iwr_calib.serial.objective import SerialPoseModel

    record = stored_covariance(cal)
    model: Any = SerialPoseModel(rob, readings, cal.base_registered)
    theta = np.asarray(cal.theta, dtype=float)
    if has_loads(wrench):
        model = LoadedPoseModel(model, np.asarray(wrench, dtype=float), SerialCompliance(rob))
        theta = np.concatenate([theta, cal.stiffness if cal.stiffness is not None else np.zeros(rob.n_joints)])
    T, G = model.target_jacobian(theta)
    C = read_covariance(record, [p.name for p in model.parameters])
    Sp, Sr = pose_covariances(T, G, C)
    Tt, Gt = _tip_twists(rob, theta, T, G)
    Sp_t, Sr_t = pose_covariances(Tt, Gt, C)
    rot = not cal.position_only
    return {"tool_position": Sp_t, "tool_rotation": Sr_t if rot else None, "target_position": Sp,
            "target_rotation": Sr if rot else None}


def _tip_twists(rob, theta: np.ndarray, T: np.ndarray, G: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The tip's poses ``(N, 4, 4)`` and local twists per parameter ``(N, 6, n)`` from target 1's ``T (N, K, 4, 4)``,
    ``G (N, K, 6, n)``: ``T_tip = T_1 X^-1`` with ``X = P_1 exp(tau_1)`` its placement, so the tip's twists are
    ``Ad(X) G_1``, none from ``tau_1``.  When the tip itself is the measured target (one target at the
    identity: :attr:`SerialRobot.tip_is_target`) the model moves the tip frame to ``X``: the tip is target 1,
    its placement parameters included."""
    from iwr_calib.model import se3

    if rob.tip_is_target:
        return T[:, 0], G[:, 0]
    X = rob.target_placements[0] @ se3.exp6(theta[rob.s_targets[0]])
    Gt = se3.adjoint(X) @ G[:, 0]
    Gt[..., rob.s_targets[0]] = 0.0
    return T[:, 0] @ se3.inv(X), Gt


def joint_yield(rob, cal, readings: np.ndarray, wrench: np.ndarray) -> np.ndarray:
    """How far each joint yields under ``wrench (N, 6)`` on the tip at set-points ``readings`` (rad, m)."""
    from iwr_calib.serial.loads import loaded_joint_readings

    q = np.asarray(readings, dtype=float)
    return loaded_joint_readings(rob, model_of(rob, cal), q, wrench, None if cal is None else cal.stiffness) - q


def reading_limits(rob) -> tuple[np.ndarray, np.ndarray]:
    """``(lower, upper)`` of the joint readings: the URDF limits (continuous joints unbounded)."""
    lo = np.array(rob.model.lowerPositionLimit[rob.idx_q], dtype=float)
    hi = np.array(rob.model.upperPositionLimit[rob.idx_q], dtype=float)
    cont = np.array([k == "continuous" for k in rob.kinds])
    lo[cont], hi[cont] = -np.inf, np.inf
    return np.where(np.isfinite(lo), lo, -np.inf), np.where(np.isfinite(hi), hi, np.inf)


# ---- iso9283: the joint covariance of several predictions
def prediction_joint_covariance(rob, cal, readings: np.ndarray) -> np.ndarray:
    """The joint covariance ``(N, 3, N, 3)`` (m^2, in M) of the predicted tip positions of ``readings (N, n_joints)``
    (unloaded), from the calibration's parameter covariance: block ``[i, :, j, :]`` is the cross-covariance
    of rows i and j (:func:`iwr_calib.calibrate.uncertainty.joint_position_covariance`; its diagonal blocks
    are :func:`prediction_covariances`' ``tool_position``)."""
    from iwr_calib.calibrate.uncertainty import stored_covariance, joint_position_covariance, read_covariance
    from iwr_calib.serial.objective import SerialPoseModel

    record = stored_covariance(cal, "a predicted uncertainty")
    model = SerialPoseModel(rob, readings, cal.base_registered)
    theta = np.asarray(cal.theta, dtype=float)
    T, G = model.target_jacobian(theta)
    C = read_covariance(record, [p.name for p in model.parameters])
    Tt, Gt = _tip_twists(rob, theta, T, G)
    return joint_position_covariance(Tt, Gt, C)
