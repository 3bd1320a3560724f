"""What compensation buys a serial robot on the validation poses (the report's "compensation" page).

For each measured pose of a frame or point (desired pose = the measured pose of target 1, in M):

* the calibrated commands: joint readings by inverse kinematics of the calibrated model
  (:func:`iwr_calib.deploy.serial_ik.serial_ik`, started at the measured readings, so the same
  solution branch);
* the nominal commands: the same with the nominal model, its base registered to the data in
  closed form (the "before" of ``iwr-calib validate``);
* the predicted pose error of sending the nominal commands: forward kinematics of the calibrated
  model (the best model of the robot) at the nominal commands, against the desired pose.

:func:`serial_compensation_summary` returns a JSON-ready table (SI: m, rad) and a matplotlib figure
(mm, mdeg for revolute and continuous joints, mm for prismatic ones).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from iwr_calib.deploy.compensation_report import correction_figure, rms_max
from iwr_calib.deploy.serial_ik import serial_ik
from iwr_calib.model import se3

MM = 1e3
MDEG = np.rad2deg(1.0) * 1e3


def frame_poses(robot, model: pin.Model, q: np.ndarray, frame: str) -> np.ndarray:
    """Poses ``(N, 4, 4)`` in M of ``frame`` of ``model`` at readings ``q (N, n_joints)``."""
    return robot.frame_poses(robot.configuration(q), model, [model.getFrameId(frame)])[:, 0]


def serial_compensation_summary(robot, calibrated: pin.Model, nominal: pin.Model, q: np.ndarray, *,
                                frame: str, T_desired: np.ndarray | None = None,
                                p_desired: np.ndarray | None = None, figure: bool = True):
    """``(table, figure)``: calibrated vs nominal commands for desired poses of ``frame`` in M.

    ``q (N, n_joints)``: the measured readings (starts of the inverse kinematics); ``T_desired
    (N, 4, 4)`` or ``p_desired (N, 3)`` (m).  Both models have the world frame M and the frame
    ``frame`` (e.g. ``LoadedSerialCalibration.model`` and ``robot.perturbed_model(robot.zero(), B)``).
    ``table`` keys (SI): ``n_poses``, ``n_solved`` (rows where both inverse kinematics converged;
    the others are left out of the statistics), ``joints``, ``units`` (rad or m per joint),
    ``joint_correction_rms``/``_max`` (per joint, calibrated minus nominal command),
    ``nominal_commands_pos_rms_m``/``_max_m`` and ``nominal_commands_rot_rms_rad``/``_max_rad``
    (None for positions), and ``per_pose``: ``{pose, solved, correction, position_error_m,
    rotation_error_rad}`` (1-based poses).
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    position_only = p_desired is not None
    cal = serial_ik(robot, calibrated, T_desired, p_desired, frame=frame, q0=q)
    nom = serial_ik(robot, nominal, T_desired, p_desired, frame=frame, q0=q)
    ok = cal.converged & nom.converged
    n, nj = len(q), robot.n_joints
    corr = np.full((n, nj), np.nan)
    corr[ok] = cal.q[ok] - nom.q[ok]
    angular = np.array([k != "prismatic" for k in robot.kinds])
    corr[:, angular] = (corr[:, angular] + np.pi) % (2 * np.pi) - np.pi      # continuous joints: the short way
    dp, dr = np.full(n, np.nan), np.full(n, np.nan)
    if ok.any():
        X = frame_poses(robot, calibrated, nom.q[ok], frame)
        want = np.asarray(p_desired if position_only else np.asarray(T_desired)[:, :3, 3], dtype=float)[ok]
        dp[ok] = np.linalg.norm(X[:, :3, 3] - want, axis=1)
        if not position_only:
            Rd = np.asarray(T_desired, dtype=float)[ok, :3, :3]
            dr[ok] = se3.rotation_error(X[:, :3, :3], Rd)
    stats = [rms_max(corr[:, k]) for k in range(nj)]
    table: dict = {"n_poses": int(n), "n_solved": int(np.count_nonzero(ok)), "frame": frame,
                   "joints": list(robot.joint_names), "units": ["rad" if a else "m" for a in angular],
                   "joint_correction_rms": [s[0] for s in stats], "joint_correction_max": [s[1] for s in stats]}
    table["nominal_commands_pos_rms_m"], table["nominal_commands_pos_max_m"] = rms_max(dp)
    table["nominal_commands_rot_rms_rad"], table["nominal_commands_rot_max_rad"] = \
        (None, None) if position_only else rms_max(dr)
    table["per_pose"] = [{"pose": i + 1, "solved": bool(ok[i]),
                          "correction": [None if not np.isfinite(v) else float(v) for v in corr[i]],
                          "position_error_m": None if not np.isfinite(dp[i]) else float(dp[i]),
                          "rotation_error_rad": None if not np.isfinite(dr[i]) else float(dr[i])}
                         for i in range(n)]
    return table, (_figure(corr, dp, angular, list(robot.joint_names)) if figure else None)


def _figure(corr: np.ndarray, dp: np.ndarray, angular: np.ndarray, names: list[str]):
    nj = corr.shape[1]
    return correction_figure(dp, np.where(angular, MDEG, MM) * corr, names, [f"C{k % 10}" for k in range(nj)],
                             "joint correction (mdeg" + (", mm for prismatic)" if not angular.all() else ")"),
                             "Calibrated minus nominal joint commands")
